//! The numerics of the gust calibration: per dwell, the probe's first and second harmonic
//! against the cylinder's gust phase by least squares (with their standard deviations from
//! the residual), corrected for the probe channel's anti-alias filter; over the dwells, the
//! convection delay as the slope of the first harmonic's phase against frequency.

use nalgebra::{Matrix5, Vector5};

/// Normal equations of y = c + s1 sin ψ + k1 cos ψ + s2 sin 2ψ + k2 cos 2ψ, accumulated
/// sample by sample (several sessions pool into one dwell).
#[derive(Debug, Clone, Default)]
pub struct HarmonicAccumulator {
    xtx: Matrix5<f64>,
    xty: Vector5<f64>,
    yty: f64,
    n: usize,
    airspeed_sum: f64,
}

/// One dwell's fitted harmonics (rad, rad; phases of y = a sin(ψ + φ)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Harmonics {
    pub a1_rad: f64,
    pub a1_sigma_rad: f64,
    pub phase1_rad: f64,
    pub phase1_sigma_rad: f64,
    pub a2_rad: f64,
    pub a2_sigma_rad: f64,
    pub phase2_rad: f64,
    pub samples: usize,
    /// Residual RMS about the fit (rad): the probe noise plus what two harmonics miss.
    pub residual_rms_rad: f64,
    pub mean_airspeed_mps: f64,
}

fn regressors(psi: f64) -> Vector5<f64> {
    let (s1, c1) = psi.sin_cos();
    let (s2, c2) = (2.0 * psi).sin_cos();
    Vector5::new(1.0, s1, c1, s2, c2)
}

impl HarmonicAccumulator {
    pub fn push(&mut self, gust_phase_rad: f64, probe_rad: f64, airspeed_mps: f64) {
        let x = regressors(gust_phase_rad);
        self.xtx += x * x.transpose();
        self.xty += x * probe_rad;
        self.yty += probe_rad * probe_rad;
        self.n += 1;
        self.airspeed_sum += airspeed_mps;
    }

    /// The (sin, cos) coefficients of the first and second harmonic and the σ of one
    /// coefficient (the residual's, through the normal matrix); None as for [`Self::fit`].
    pub fn coefficients(&self) -> Option<([f64; 4], f64)> {
        let (b, inv, s2) = self.solve()?;
        let s = (s2 * inv[(1, 1)].max(inv[(2, 2)])).sqrt();
        Some(([b[1], b[2], b[3], b[4]], s))
    }

    /// The least-squares coefficients, the inverse normal matrix and the residual variance;
    /// None when the samples do not determine the harmonics (too few, or the phase did not
    /// turn: a cylinder at rest).
    fn solve(&self) -> Option<(Vector5<f64>, Matrix5<f64>, f64)> {
        if self.n < 16 {
            return None;
        }
        // A turning cylinder makes the regressors nearly orthogonal (X'X/n near
        // diag(1, 1/2, 1/2, 1/2, 1/2)); a cylinder at rest or a phase that barely moves makes
        // them collinear, which an inverse in floating point would not notice.
        let smallest = (self.xtx / self.n as f64)
            .symmetric_eigenvalues()
            .iter()
            .fold(f64::INFINITY, |m, v| m.min(*v));
        if smallest < 0.05 {
            return None;
        }
        let inv = self.xtx.try_inverse()?;
        let b = inv * self.xty;
        // RSS = y'y - b'X'y for the least-squares b.
        let rss = (self.yty - b.dot(&self.xty)).max(0.0);
        Some((b, inv, rss / (self.n - 5) as f64))
    }

    /// The dwell's harmonics with their σ; None as for [`Self::coefficients`].
    pub fn fit(&self) -> Option<Harmonics> {
        let (b, inv, s2) = self.solve()?;
        let cov = inv * s2;
        let amp = |i: usize, j: usize| {
            let (s, k) = (b[i], b[j]);
            let a = s.hypot(k);
            // a = |(s, k)|, φ = atan2(k, s): first-order σ from the 2x2 covariance.
            let (vs, vk, c) = (cov[(i, i)], cov[(j, j)], cov[(i, j)]);
            let (sa, sp) = if a > 0.0 {
                (
                    ((s * s * vs + k * k * vk + 2.0 * s * k * c) / (a * a)).sqrt(),
                    ((k * k * vs + s * s * vk - 2.0 * s * k * c) / (a * a * a * a)).sqrt(),
                )
            } else {
                (vs.max(vk).sqrt(), f64::INFINITY)
            };
            (a, sa, k.atan2(s), sp)
        };
        let (a1, sa1, p1, sp1) = amp(1, 2);
        let (a2, sa2, p2, _) = amp(3, 4);
        Some(Harmonics {
            a1_rad: a1,
            a1_sigma_rad: sa1,
            phase1_rad: p1,
            phase1_sigma_rad: sp1,
            a2_rad: a2,
            a2_sigma_rad: sa2,
            phase2_rad: p2,
            samples: self.n,
            residual_rms_rad: s2.sqrt(),
            mean_airspeed_mps: self.airspeed_sum / self.n as f64,
        })
    }
}

/// The probe channel's anti-alias filter (second-order Butterworth low-pass at
/// `cutoff_hz`, as the DAQ's `anti_alias_hz`): gain and phase (rad, negative = lag) at `f`.
pub fn butterworth2(f_hz: f64, cutoff_hz: f64) -> (f64, f64) {
    if !(cutoff_hz > 0.0 && cutoff_hz.is_finite()) {
        return (1.0, 0.0);
    }
    let x = f_hz / cutoff_hz;
    let (re, im) = (1.0 - x * x, std::f64::consts::SQRT_2 * x);
    (1.0 / re.hypot(im), -im.atan2(re))
}

impl Harmonics {
    /// The gust at the probe before its filter: each harmonic divided by the filter's gain
    /// and its lag added back.
    pub fn unfiltered(mut self, f_hz: f64, cutoff_hz: f64) -> Self {
        let (g1, p1) = butterworth2(f_hz, cutoff_hz);
        let (g2, p2) = butterworth2(2.0 * f_hz, cutoff_hz);
        self.a1_rad /= g1;
        self.a1_sigma_rad /= g1;
        self.phase1_rad -= p1;
        self.a2_rad /= g2;
        self.a2_sigma_rad /= g2;
        self.phase2_rad -= p2;
        self
    }
}

/// The convection delay τ (s) and a constant phase φ0 (rad) with their σ, from first-harmonic
/// phases φ1(f) = φ0 - 2π f τ (weighted by 1/σ²), each phase unwrapped onto the line of the
/// ones below it in frequency. None with fewer than two dwells.
pub fn delay_fit(points: &[(f64, f64, f64)]) -> Option<(f64, f64, f64, f64)> {
    let mut pts: Vec<(f64, f64, f64)> = points
        .iter()
        .copied()
        .filter(|(f, p, s)| f.is_finite() && p.is_finite() && s.is_finite() && *s > 0.0)
        .collect();
    if pts.len() < 2 {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let tau = std::f64::consts::TAU;
    // Unwrap: each phase to within π of the previous one.
    for i in 1..pts.len() {
        let prev = pts[i - 1].1;
        let mut p = pts[i].1;
        while p - prev > std::f64::consts::PI {
            p -= tau;
        }
        while p - prev < -std::f64::consts::PI {
            p += tau;
        }
        pts[i].1 = p;
    }
    // Weighted line p = φ0 + m f, m = -2π τ.
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (f, p, s) in &pts {
        let w = 1.0 / (s * s);
        sw += w;
        sx += w * f;
        sy += w * p;
        sxx += w * f * f;
        sxy += w * f * p;
    }
    let det = sw * sxx - sx * sx;
    if det.abs() < 1e-300 {
        return None;
    }
    let m = (sw * sxy - sx * sy) / det;
    let p0 = (sxx * sy - sx * sxy) / det;
    let var_m = sw / det;
    let var_p0 = sxx / det;
    // Scale by the reduced chi-square when the phases scatter more than their σ say.
    let chi2: f64 = pts
        .iter()
        .map(|(f, p, s)| ((p - p0 - m * f) / s).powi(2))
        .sum::<f64>()
        / (pts.len() as f64 - 2.0).max(1.0);
    let scale = chi2.max(1.0);
    Some((
        -m / tau,
        (var_m * scale).sqrt() / tau,
        p0,
        (var_p0 * scale).sqrt(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn harmonics_and_their_sigma_are_recovered_from_a_noisy_dwell() {
        // a1 = 0.022 rad lagging 0.3 rad, a2 = 0.0035 rad, noise 5e-4 rad, 20 Hz for 4 s.
        let mut acc = HarmonicAccumulator::default();
        let mut seed = 7u64;
        let mut errs = Vec::new();
        for _trial in 0..40 {
            acc = HarmonicAccumulator::default();
            for k in 0..1024 {
                let psi = std::f64::consts::TAU * 20.0 * k as f64 / 256.0;
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u1 = ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u2 = ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
                let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                let y = 0.001 + 0.022 * (psi - 0.3).sin() + 0.0035 * (2.0 * psi + 0.1).sin();
                acc.push(psi, y + 5e-4 * z, 18.5);
            }
            let h = acc.fit().expect("determined");
            errs.push((h.a1_rad - 0.022) / h.a1_sigma_rad);
            assert!(
                (h.phase1_rad + 0.3).abs() < 5.0 * h.phase1_sigma_rad,
                "{h:?}"
            );
            assert!((h.a2_rad - 0.0035).abs() < 5.0 * h.a2_sigma_rad, "{h:?}");
            assert!((h.residual_rms_rad - 5e-4).abs() < 1e-4, "{h:?}");
        }
        // The stated σ is the scatter's: about 95 % within 2σ.
        let within = errs.iter().filter(|e| e.abs() < 2.0).count();
        assert!(within >= 34, "{within}/40 within 2 sigma: {errs:?}");
        assert_eq!(acc.fit().expect("fit").samples, 1024);
    }

    #[test]
    fn a_cylinder_at_rest_determines_nothing() {
        let mut acc = HarmonicAccumulator::default();
        for _ in 0..500 {
            acc.push(0.7, 0.01, 18.5);
        }
        assert!(acc.fit().is_none());
    }

    #[test]
    fn the_delay_is_the_phase_slope_and_survives_wrapping() {
        let tau_s = 0.0123;
        let pts: Vec<(f64, f64, f64)> = (1..=16)
            .map(|i| {
                let f = 2.5 * i as f64;
                let p = 0.05 - std::f64::consts::TAU * f * tau_s;
                // Wrapped into (-π, π] as atan2 returns it.
                (f, p.sin().atan2(p.cos()), 1e-3)
            })
            .collect();
        let (t, st, p0, _) = delay_fit(&pts).expect("fit");
        assert!((t - tau_s).abs() < 1e-9, "{t}");
        assert!(st < 1e-4);
        assert!((p0 - 0.05).abs() < 1e-9, "{p0}");
        assert!(delay_fit(&pts[..1]).is_none());
    }

    #[test]
    fn the_filter_correction_undoes_a_butterworth() {
        let (g, p) = butterworth2(100.0, 100.0);
        assert!((g - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        assert!((p + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let h = Harmonics {
            a1_rad: 0.02 * g,
            a1_sigma_rad: 1e-5,
            phase1_rad: p,
            phase1_sigma_rad: 1e-3,
            a2_rad: 0.0,
            a2_sigma_rad: 1e-5,
            phase2_rad: 0.0,
            samples: 1024,
            residual_rms_rad: 5e-4,
            mean_airspeed_mps: 18.5,
        }
        .unfiltered(100.0, 100.0);
        assert!((h.a1_rad - 0.02).abs() < 1e-12 && h.phase1_rad.abs() < 1e-12);
    }
}
