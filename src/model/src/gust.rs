//! Gust inputs: one interface for every source (spec §4.8). A gust is a time signal
//! alpha_G0(t) (rad) times a spanwise distribution p(x), optionally delayed by convection.

use std::f64::consts::PI;

use crate::error::ModelError;

/// Calibration of the gust generator: first and second harmonic amplitude (rad) against gust
/// frequency, per tunnel speed (paper Fig. 7). Interpolated linearly in both frequency and speed,
/// clamped at the table edges.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GustCalibration {
    /// Sorted by airspeed.
    pub curves: Vec<CalibrationCurve>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CalibrationCurve {
    pub airspeed_mps: f64,
    /// Sorted by frequency.
    pub frequency_hz: Vec<f64>,
    pub a1_rad: Vec<f64>,
    pub a2_rad: Vec<f64>,
}

impl GustCalibration {
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.curves.is_empty() {
            return Err(ModelError::Gust("calibration has no curves".into()));
        }
        for (ci, c) in self.curves.iter().enumerate() {
            if c.frequency_hz.len() < 2
                || c.frequency_hz.len() != c.a1_rad.len()
                || c.frequency_hz.len() != c.a2_rad.len()
            {
                return Err(ModelError::Gust(format!(
                    "calibration curve {ci}: frequency_hz, a1 and a2 must have the same length >= 2"
                )));
            }
            if c.frequency_hz.windows(2).any(|w| w[1] <= w[0]) {
                return Err(ModelError::Gust(format!(
                    "calibration curve {ci}: frequency_hz must increase strictly"
                )));
            }
            if ci > 0 && c.airspeed_mps <= self.curves[ci - 1].airspeed_mps {
                return Err(ModelError::Gust(
                    "calibration curves must be sorted by increasing airspeed_mps".into(),
                ));
            }
        }
        Ok(())
    }

    /// (alpha_G1, alpha_G2) in rad at the given speed and gust frequency.
    pub fn amplitudes_rad(&self, airspeed_mps: f64, frequency_hz: f64) -> (f64, f64) {
        let at = |c: &CalibrationCurve| {
            (
                interp(&c.frequency_hz, &c.a1_rad, frequency_hz),
                interp(&c.frequency_hz, &c.a2_rad, frequency_hz),
            )
        };
        let cs = &self.curves;
        if cs.len() == 1 || airspeed_mps <= cs[0].airspeed_mps {
            return at(&cs[0]);
        }
        for w in cs.windows(2) {
            if airspeed_mps <= w[1].airspeed_mps {
                let s =
                    (airspeed_mps - w[0].airspeed_mps) / (w[1].airspeed_mps - w[0].airspeed_mps);
                let (a, b) = (at(&w[0]), at(&w[1]));
                return (a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1));
            }
        }
        at(&cs[cs.len() - 1])
    }

    /// Envelope coefficients c0..c4 (rad per s^i) of a linear sweep from `f1_hz` to `f2_hz`
    /// over `period_s` at this speed: the paper's Eq. (12) quartic, least-squares fitted to the
    /// first-harmonic calibration along the sweep's instantaneous frequency
    /// f(t) = f1 + (f2 - f1) t / T, as the paper fitted it to the measured envelope.
    pub fn sweep_envelope_rad(
        &self,
        airspeed_mps: f64,
        f1_hz: f64,
        f2_hz: f64,
        period_s: f64,
    ) -> [f64; 5] {
        const SAMPLES: usize = 201;
        // Fitted in s = t / T: a Vandermonde matrix on [0, T] with T = 4 s would span 4^4.
        let a = nalgebra::DMatrix::from_fn(SAMPLES, 5, |r, c| {
            (r as f64 / (SAMPLES - 1) as f64).powi(c as i32)
        });
        let b = nalgebra::DVector::from_fn(SAMPLES, |r, _| {
            let s = r as f64 / (SAMPLES - 1) as f64;
            self.amplitudes_rad(airspeed_mps, f1_hz + (f2_hz - f1_hz) * s)
                .0
        });
        let d = a
            .svd(true, true)
            .solve(&b, 1e-12)
            .unwrap_or_else(|_| nalgebra::DVector::zeros(5));
        let mut c = [0.0; 5];
        for (i, ci) in c.iter_mut().enumerate() {
            *ci = d[i] / period_s.powi(i as i32);
        }
        c
    }
}

fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if x <= xs[0] {
        return ys[0];
    }
    for i in 1..xs.len() {
        if x <= xs[i] {
            let s = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
            return ys[i - 1] + s * (ys[i] - ys[i - 1]);
        }
    }
    ys[ys.len() - 1]
}

/// How close to a sample a time counts as that sample, s: far below any sample spacing, far
/// above the rounding of a session's times.
const AT_SAMPLE_S: f64 = 1e-9;

/// A time series pushed sample by sample (the live rig feeds this). Fixed capacity, allocated
/// once, so pushing and reading never allocate.
#[derive(Debug, Clone)]
pub struct SampledGust {
    times_s: Vec<f64>,
    angles_rad: Vec<f64>,
    head: usize,
    len: usize,
}

impl SampledGust {
    pub fn with_capacity(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Self {
            times_s: vec![0.0; capacity],
            angles_rad: vec![0.0; capacity],
            head: 0,
            len: 0,
        }
    }

    /// Appends a sample; samples older than the capacity are forgotten. Out-of-order samples
    /// are rejected so interpolation stays well defined.
    pub fn push(&mut self, time_s: f64, angle_rad: f64) -> Result<(), ModelError> {
        if !time_s.is_finite() || !angle_rad.is_finite() {
            return Err(ModelError::Gust(format!(
                "non-finite gust sample ({time_s}, {angle_rad})"
            )));
        }
        if let Some((t_last, _)) = self.last()
            && time_s <= t_last
        {
            return Err(ModelError::Gust(format!(
                "gust sample at {time_s} s is not after the previous one at {t_last} s"
            )));
        }
        let cap = self.times_s.len();
        let slot = (self.head + self.len) % cap;
        self.times_s[slot] = time_s;
        self.angles_rad[slot] = angle_rad;
        if self.len < cap {
            self.len += 1;
        } else {
            self.head = (self.head + 1) % cap;
        }
        Ok(())
    }

    fn at(&self, i: usize) -> (f64, f64) {
        let s = (self.head + i) % self.times_s.len();
        (self.times_s[s], self.angles_rad[s])
    }

    pub fn last(&self) -> Option<(f64, f64)> {
        (self.len > 0).then(|| self.at(self.len - 1))
    }

    /// Linear interpolation; holds the end values outside the stored window. The rate is the
    /// slope of the segment the time lies on; at a sample, of the segment on `side` of it:
    /// an integration step between two samples must see one segment at all its stages, its
    /// first stage the segment starting there and its last the segment ending there, so
    /// that the step is the same whether later samples are already in (the predictor feeds
    /// a tick's samples ahead) or not (the truth plant feeds one per step). A time at the
    /// newest sample has no segment after it and takes the one before, not the hold's zero:
    /// a zero there dropped a sixth of the gust-rate forces of every truth-plant step
    /// (EXPERIMENTS.md, numerics revision 3). "At a sample" allows `AT_SAMPLE_S` of rounding:
    /// a step's time (steps × dt) and a sample's stamp may differ by an ulp.
    pub fn eval_side(&self, t: f64, side: Side) -> (f64, f64) {
        if self.len == 0 {
            return (0.0, 0.0);
        }
        let (t0, a0) = self.at(0);
        if self.len == 1 || t < t0 - AT_SAMPLE_S {
            return (a0, 0.0);
        }
        let (tn, an) = self.at(self.len - 1);
        if t > tn + AT_SAMPLE_S {
            return (an, 0.0);
        }
        // lo: the last sample at or before t, within the allowance and taken as the segment's
        // end when approached from the left; never the newest (the segment before it applies).
        let probe = match side {
            Side::Right => t + AT_SAMPLE_S,
            Side::Left => t - AT_SAMPLE_S,
        };
        let (mut lo, mut hi) = (0, self.len - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.at(mid).0 <= probe {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (ta, aa) = self.at(lo);
        let (tb, ab) = self.at(hi);
        let rate = (ab - aa) / (tb - ta);
        (aa + rate * (t - ta), rate)
    }

    /// `eval_side` from the right: a time at a sample starts the segment after it.
    pub fn eval(&self, t: f64) -> (f64, f64) {
        self.eval_side(t, Side::Right)
    }
}

/// Which segment of a piecewise signal a time at one of its samples belongs to: `Left`, the
/// one ending there (the last stage of a step, and sensor readings after it); `Right`, the one
/// starting there (a step's first stage). Only sampled signals have such points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// The time signal alpha_G0(t).
#[derive(Debug, Clone)]
pub enum GustSignal {
    None,
    /// Paper Eq. (10): a1 sin(w t) + a2 sin(2 w t + dphi).
    Harmonic {
        frequency_hz: f64,
        a1_rad: f64,
        a2_rad: f64,
        phase2_rad: f64,
    },
    /// Paper Eqs. (11)-(12), corrected grouping: abar(t) sin([w1 + (w2 - w1) t / (2T)] t),
    /// repeated every period; abar a quartic in the time within the sweep.
    Sweep {
        f1_hz: f64,
        f2_hz: f64,
        period_s: f64,
        envelope_rad: [f64; 5],
    },
    Sampled(SampledGust),
}

impl GustSignal {
    /// Harmonic gust whose amplitudes come from the generator calibration.
    pub fn calibrated_harmonic(
        cal: &GustCalibration,
        airspeed_mps: f64,
        frequency_hz: f64,
    ) -> Self {
        let (a1, a2) = cal.amplitudes_rad(airspeed_mps, frequency_hz);
        GustSignal::Harmonic {
            frequency_hz,
            a1_rad: a1,
            a2_rad: a2,
            phase2_rad: 0.0,
        }
    }

    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |m: &str| Err(ModelError::Gust(m.to_string()));
        match self {
            GustSignal::Harmonic {
                frequency_hz,
                a1_rad,
                a2_rad,
                phase2_rad,
            } => {
                if !(frequency_hz.is_finite() && *frequency_hz >= 0.0) {
                    return bad("harmonic f-hz must be a finite frequency >= 0");
                }
                if !(a1_rad.is_finite() && a2_rad.is_finite() && phase2_rad.is_finite()) {
                    return bad("harmonic amplitudes and phase must be finite");
                }
                if a1_rad.abs() > 0.5 || a2_rad.abs() > 0.5 {
                    return bad("harmonic amplitudes above 0.5 rad (28.6 deg) are not a gust");
                }
                Ok(())
            }
            GustSignal::Sweep {
                f1_hz,
                f2_hz,
                period_s,
                envelope_rad,
            } => {
                if !(*period_s > 0.0 && period_s.is_finite()) {
                    return bad("sweep period-s must be > 0");
                }
                if !(f1_hz.is_finite() && f2_hz.is_finite() && *f1_hz >= 0.0 && *f2_hz >= 0.0) {
                    return bad("sweep frequencies must be finite and >= 0");
                }
                if envelope_rad.iter().any(|c| !c.is_finite()) {
                    return bad("sweep envelope coefficients must be finite");
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// (angle rad, rate rad/s) at time t.
    pub fn eval(&self, t: f64) -> (f64, f64) {
        self.eval_side(t, Side::Right)
    }

    /// As `eval`, a time at a sample of a sampled signal taken from `side`.
    pub fn eval_side(&self, t: f64, side: Side) -> (f64, f64) {
        match self {
            GustSignal::None => (0.0, 0.0),
            GustSignal::Harmonic {
                frequency_hz,
                a1_rad,
                a2_rad,
                phase2_rad,
            } => {
                let w = 2.0 * PI * frequency_hz;
                // One sin_cos for both harmonics (double-angle), since this runs in every
                // right-hand-side evaluation of the predictor.
                let (s1, c1) = (w * t).sin_cos();
                let (s2, c2) = (2.0 * s1 * c1, c1 * c1 - s1 * s1);
                let (s2, c2) = if *phase2_rad == 0.0 {
                    (s2, c2)
                } else {
                    let (sp, cp) = phase2_rad.sin_cos();
                    (s2 * cp + c2 * sp, c2 * cp - s2 * sp)
                };
                (
                    a1_rad * s1 + a2_rad * s2,
                    a1_rad * w * c1 + a2_rad * 2.0 * w * c2,
                )
            }
            GustSignal::Sweep {
                f1_hz,
                f2_hz,
                period_s,
                envelope_rad,
            } => {
                let tl = if t < 0.0 { 0.0 } else { t % period_s };
                let (w1, w2) = (2.0 * PI * f1_hz, 2.0 * PI * f2_hz);
                let k = (w2 - w1) / (2.0 * period_s);
                let phase = (w1 + k * tl) * tl;
                let dphase = w1 + 2.0 * k * tl;
                let c = envelope_rad;
                let env = c[0] + tl * (c[1] + tl * (c[2] + tl * (c[3] + tl * c[4])));
                let denv = c[1] + tl * (2.0 * c[2] + tl * (3.0 * c[3] + tl * 4.0 * c[4]));
                (
                    env * phase.sin(),
                    denv * phase.sin() + env * dphase * phase.cos(),
                )
            }
            GustSignal::Sampled(s) => s.eval_side(t, side),
        }
    }
}

/// Spanwise shape p(x) of the gust (paper §V.C).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum SpanDistribution {
    Uniform,
    /// Normal density with centre and width as span fractions. Normalised numerically on the
    /// strip grid so that the strip mean of p is exactly 1: the paper's sigma values cannot be
    /// reproduced by any quadrature (spec §11 item 11).
    Normal {
        center: f64,
        sigma: f64,
    },
}

impl SpanDistribution {
    pub fn validate(&self) -> Result<(), ModelError> {
        if let SpanDistribution::Normal { center, sigma } = *self {
            if !(0.0..=1.0).contains(&center) {
                return Err(ModelError::param(
                    "gust.center",
                    center,
                    "a span fraction in [0, 1]",
                ));
            }
            if !(sigma > 0.0 && sigma.is_finite()) {
                return Err(ModelError::param(
                    "gust.sigma",
                    sigma,
                    "a positive span fraction",
                ));
            }
        }
        Ok(())
    }

    /// Weights at the strip centres plus the value at the tip (for the tip body), normalised
    /// so the strip mean is 1.
    pub fn weights(&self, strip_centres: &[f64]) -> (Vec<f64>, f64) {
        match *self {
            SpanDistribution::Uniform => (vec![1.0; strip_centres.len()], 1.0),
            SpanDistribution::Normal { center, sigma } => {
                let p = |x: f64| (-(x - center).powi(2) / (2.0 * sigma * sigma)).exp();
                let raw: Vec<f64> = strip_centres.iter().map(|&x| p(x)).collect();
                let mean = raw.iter().sum::<f64>() / raw.len().max(1) as f64;
                let mean = if mean > 0.0 { mean } else { 1.0 };
                (raw.iter().map(|v| v / mean).collect(), p(1.0) / mean)
            }
        }
    }
}

/// Everything the model needs to know about the gust.
#[derive(Debug, Clone)]
pub struct GustInput {
    pub signal: GustSignal,
    pub distribution: SpanDistribution,
    /// Pure delay from the reference point (RSC or probe) to the wing.
    pub convection_delay_s: f64,
}

impl GustInput {
    pub fn none() -> Self {
        Self {
            signal: GustSignal::None,
            distribution: SpanDistribution::Uniform,
            convection_delay_s: 0.0,
        }
    }

    pub fn uniform(signal: GustSignal) -> Self {
        Self {
            signal,
            distribution: SpanDistribution::Uniform,
            convection_delay_s: 0.0,
        }
    }

    pub fn validate(&self) -> Result<(), ModelError> {
        self.signal.validate()?;
        self.distribution.validate()?;
        if !(self.convection_delay_s >= 0.0 && self.convection_delay_s < 10.0) {
            return Err(ModelError::param(
                "gust.convection_delay_s",
                self.convection_delay_s,
                "a delay in [0, 10) s",
            ));
        }
        Ok(())
    }

    pub fn eval(&self, t: f64) -> (f64, f64) {
        self.signal.eval(t - self.convection_delay_s)
    }

    pub fn eval_side(&self, t: f64, side: Side) -> (f64, f64) {
        self.signal.eval_side(t - self.convection_delay_s, side)
    }

    /// Whether `eval_side` can differ between the sides of one time: only a sampled signal's
    /// samples are ends of segments. Lets the model reuse a step's last gust for the next
    /// step's first stage.
    pub fn depends_on_side(&self) -> bool {
        matches!(self.signal, GustSignal::Sampled(_))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn harmonic_rate_is_the_derivative() {
        let g = GustSignal::Harmonic {
            frequency_hz: 12.5,
            a1_rad: 0.02,
            a2_rad: 0.003,
            phase2_rad: 0.4,
        };
        let h = 1e-6;
        for &t in &[0.0, 0.013, 0.37] {
            let fd = (g.eval(t + h).0 - g.eval(t - h).0) / (2.0 * h);
            assert!((fd - g.eval(t).1).abs() < 1e-6);
        }
    }

    #[test]
    fn sweep_instantaneous_frequency_and_rate() {
        let g = GustSignal::Sweep {
            f1_hz: 0.0,
            f2_hz: 40.0,
            period_s: 4.0,
            envelope_rad: [0.01, 0.001, 0.0, 0.0, 0.0],
        };
        let h = 1e-6;
        for &t in &[0.1, 1.3, 3.9, 5.2] {
            let fd = (g.eval(t + h).0 - g.eval(t - h).0) / (2.0 * h);
            assert!((fd - g.eval(t).1).abs() < 1e-5 * fd.abs().max(1.0), "t={t}");
        }
    }

    #[test]
    fn normal_distribution_has_unit_strip_mean() {
        let xs: Vec<f64> = (0..10).map(|l| (l as f64 + 0.5) / 10.0).collect();
        for c in [0.25, 0.5, 0.75] {
            let (w, _) = SpanDistribution::Normal {
                center: c,
                sigma: 0.1,
            }
            .weights(&xs);
            let mean: f64 = w.iter().sum::<f64>() / 10.0;
            assert!((mean - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn sampled_gust_interpolates_and_rejects_disorder() {
        let mut s = SampledGust::with_capacity(4);
        for i in 0..6 {
            s.push(i as f64 * 0.1, i as f64).expect("push");
        }
        // Capacity 4: samples 2..5 remain.
        let (a, r) = s.eval(0.35);
        assert!((a - 3.5).abs() < 1e-12 && (r - 10.0).abs() < 1e-9);
        assert!(s.push(0.2, 0.0).is_err());
        assert!(s.push(f64::NAN, 0.0).is_err());
    }

    /// A step between two samples must see that segment's slope at both ends: at the newest
    /// sample (the step's last stage, and where sensors are read) the last segment's, not
    /// zero; a time an ulp off a sample must not take the neighbouring segment.
    #[test]
    fn sampled_gust_rate_is_the_segment_of_the_step_at_both_ends() {
        let mut s = SampledGust::with_capacity(8);
        let h = 1.0 / 2048.0;
        // Slopes 1, 3, 5, ... per segment: a wrong segment is off by 2/h.
        let mut a = 0.0;
        for i in 0..5 {
            s.push(i as f64 * h, a).expect("push");
            a += (2 * i + 1) as f64 * h;
        }
        let tn = 4.0 * h;
        assert_eq!(s.eval(tn), (s.last().expect("last").1, 7.0));
        let ulp = |t: f64| f64::from_bits(t.to_bits() + 1) - t;
        for (i, slope) in [(1, 3.0), (2, 5.0), (3, 7.0)] {
            let t = i as f64 * h;
            for tt in [t - ulp(t), t, t + ulp(t)] {
                let (_, r) = s.eval(tt);
                assert!((r - slope).abs() < 1e-6, "t {tt}: rate {r}, want {slope}");
            }
        }
        assert!((s.eval(tn - ulp(tn)).1 - 7.0).abs() < 1e-6);
        // From the left an interior sample ends the segment before it, an ulp either way.
        let t2 = 2.0 * h;
        for tt in [t2 - ulp(t2), t2, t2 + ulp(t2)] {
            let (_, r) = s.eval_side(tt, Side::Left);
            assert!((r - 3.0).abs() < 1e-6, "left of {tt}: rate {r}");
        }
        // Beyond the data, by more than rounding: held.
        assert_eq!(s.eval(tn + 1e-6).1, 0.0);
        assert_eq!(s.eval(-1e-6).1, 0.0);
    }

    #[test]
    fn sweep_envelope_follows_the_calibration() {
        let cal = GustCalibration {
            curves: vec![CalibrationCurve {
                airspeed_mps: 25.0,
                frequency_hz: vec![0.0, 20.0, 40.0],
                a1_rad: vec![0.0, 0.02, 0.03],
                a2_rad: vec![0.0, 0.0, 0.0],
            }],
        };
        let c = cal.sweep_envelope_rad(25.0, 0.0, 40.0, 4.0);
        let env = |t: f64| c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * c[4])));
        // A quartic through a two-segment line: within 1 mrad of the knot-free parts.
        for (t, want) in [(0.0, 0.0), (1.0, 0.01), (3.0, 0.025), (4.0, 0.03)] {
            assert!((env(t) - want).abs() < 1e-3, "t {t}: {} vs {want}", env(t));
        }
    }

    #[test]
    fn calibration_passes_through_its_points() {
        let cal = GustCalibration {
            curves: vec![CalibrationCurve {
                airspeed_mps: 18.5,
                frequency_hz: vec![0.0, 12.5, 40.0],
                a1_rad: vec![0.0, 1.26f64.to_radians(), 1.0f64.to_radians()],
                a2_rad: vec![0.0, 0.2f64.to_radians(), 0.1f64.to_radians()],
            }],
        };
        cal.validate().expect("valid");
        let (a1, a2) = cal.amplitudes_rad(18.5, 12.5);
        assert!((a1.to_degrees() - 1.26).abs() < 1e-12 && (a2.to_degrees() - 0.2).abs() < 1e-12);
    }
}
