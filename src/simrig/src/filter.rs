//! Signal pieces the nodes share: seeded Gaussian noise, a slow random
//! process for drift and turbulence, and the anti-alias low-pass.

use std::f64::consts::PI;

use gustrig_rig::can::SplitMix64;

/// Standard normal deviates from SplitMix64 (Box–Muller, both outputs
/// used), so noise depends only on the seed, never on a dependency's
/// algorithm.
#[derive(Debug, Clone)]
pub(crate) struct Gauss {
    rng: SplitMix64,
    spare: Option<f64>,
}

impl Gauss {
    pub fn new(seed: u64) -> Self {
        Self {
            rng: SplitMix64::new(seed),
            spare: None,
        }
    }

    pub fn next(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // 1 - u keeps ln() away from 0.
        let u1 = 1.0 - self.rng.next_f64();
        let u2 = self.rng.next_f64();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Ornstein–Uhlenbeck process with stationary rms `sigma` and correlation
/// time `tau_s`, discretised exactly for a fixed step.
#[derive(Debug, Clone)]
pub(crate) struct OrnsteinUhlenbeck {
    a: f64,
    b: f64,
    pub value: f64,
}

impl OrnsteinUhlenbeck {
    pub fn new(sigma: f64, tau_s: f64, dt_s: f64) -> Self {
        let a = (-dt_s / tau_s).exp();
        Self {
            a,
            b: sigma * (1.0 - a * a).sqrt(),
            value: 0.0,
        }
    }

    pub fn step(&mut self, g: &mut Gauss) -> f64 {
        self.value = self.a * self.value + self.b * g.next();
        self.value
    }
}

/// The DAQ's analogue anti-alias stage, a second-order Butterworth low-pass, fed the truth
/// the plant computes once per step. Its step is the exact solution of the analogue filter
/// over one segment of linear input (ramp invariance): s' = Φ s + Γ0 u0 + Γ1 u1 for the
/// state s = (y, y') and the segment's ends u0, u1. The truth between steps is smooth, not
/// linear: straight segments would lose sinc²(f/f_plant) of every harmonic (0.05 % at 25 Hz),
/// so both ends are lowered by a twelfth of the latest second difference, which restores the
/// curvature to second order (gain within 1e-5 in the test band). A bilinear transform at the
/// plant rate instead warps frequency: at 2048 Hz and a 100 Hz corner it leads the analogue
/// filter by 0.16° at 25 Hz, which a model fit against the analogue correction read as
/// damping (EXPERIMENTS.md, numerics revision 3).
#[derive(Debug, Clone)]
pub(crate) struct LowPass2 {
    /// None: the corner is at or above Nyquist, the filter passes its input.
    map: Option<RampMap>,
    s: [f64; 2],
    /// The last two inputs, newest first.
    x_prev: [f64; 2],
    primed: bool,
}

/// One plant step of the filter's state equations, [Φ | Γ0 | Γ1] row by row.
#[derive(Debug, Clone, Copy)]
struct RampMap {
    rows: [[f64; 4]; 2],
}

impl RampMap {
    /// The map is linear in (s, x0, x1), so its columns are the filter's response to each
    /// unit input alone, integrated with RK4 over fine substeps (error far below 1e-12 at
    /// 64 substeps of a 2048 Hz step for corners up to Nyquist).
    fn new(cutoff_hz: f64, rate_hz: f64) -> Self {
        const SUBSTEPS: usize = 64;
        let wc = 2.0 * PI * cutoff_hz;
        let h = 1.0 / (rate_hz * SUBSTEPS as f64);
        // y'' + sqrt2 wc y' + wc^2 y = wc^2 u, u linear from x0 at 0 to x1 at one step.
        let f = |s: [f64; 2], u: f64| {
            [
                s[1],
                wc * wc * (u - s[0]) - std::f64::consts::SQRT_2 * wc * s[1],
            ]
        };
        let column = |mut s: [f64; 2], x0: f64, x1: f64| {
            let u = |k: f64| x0 + (x1 - x0) * k / SUBSTEPS as f64;
            for i in 0..SUBSTEPS {
                let k = i as f64;
                let add = |s: [f64; 2], d: [f64; 2], a: f64| [s[0] + a * d[0], s[1] + a * d[1]];
                let k1 = f(s, u(k));
                let k2 = f(add(s, k1, 0.5 * h), u(k + 0.5));
                let k3 = f(add(s, k2, 0.5 * h), u(k + 0.5));
                let k4 = f(add(s, k3, h), u(k + 1.0));
                for j in 0..2 {
                    s[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
                }
            }
            s
        };
        let cols = [
            column([1.0, 0.0], 0.0, 0.0),
            column([0.0, 1.0], 0.0, 0.0),
            column([0.0, 0.0], 1.0, 0.0),
            column([0.0, 0.0], 0.0, 1.0),
        ];
        Self {
            rows: std::array::from_fn(|r| std::array::from_fn(|c| cols[c][r])),
        }
    }
}

impl LowPass2 {
    pub fn new(cutoff_hz: f64, rate_hz: f64) -> Self {
        // A cutoff at or above Nyquist cannot be represented: pass through.
        let map = (cutoff_hz > 0.0 && cutoff_hz < 0.49 * rate_hz)
            .then(|| RampMap::new(cutoff_hz, rate_hz));
        Self {
            map,
            s: [0.0; 2],
            x_prev: [0.0; 2],
            primed: false,
        }
    }

    pub fn step(&mut self, x1: f64) -> f64 {
        let Some(m) = &self.map else {
            self.s = [x1, 0.0];
            return x1;
        };
        if !self.primed {
            // Start settled on the first value instead of ringing up from 0.
            self.s = [x1, 0.0];
            self.x_prev = [x1; 2];
            self.primed = true;
        }
        let (s, [x0, xm]) = (self.s, self.x_prev);
        // A straight segment's mean over a harmonic falls short by (ωh)²/12 of its value, the
        // second difference is -(ωh)² of it: lowering the ends by d/12 gives the curve back.
        let d = (x1 - 2.0 * x0 + xm) / 12.0;
        let (u0, u1) = (x0 - d, x1 - d);
        self.s = std::array::from_fn(|r| {
            let w = &m.rows[r];
            w[0] * s[0] + w[1] * s[1] + w[2] * u0 + w[3] * u1
        });
        self.x_prev = [x1, x0];
        self.s[0]
    }

    pub fn output(&self) -> f64 {
        self.s[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lowpass_has_unit_dc_gain_and_3db_at_cutoff() {
        let rate = 2048.0;
        let mut f = LowPass2::new(100.0, rate);
        let mut y = 0.0;
        for _ in 0..2000 {
            y = f.step(1.0);
        }
        assert!((y - 1.0).abs() < 1e-9);
        let mut f = LowPass2::new(100.0, rate);
        let mut peak: f64 = 0.0;
        for i in 0..8192 {
            let y = f.step((2.0 * PI * 100.0 * i as f64 / rate).sin());
            if i > 4096 {
                peak = peak.max(y.abs());
            }
        }
        assert!(
            (peak - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.01,
            "{peak}"
        );
    }

    /// At the frequencies the wing is tested (2-40 Hz) the filter is the analogue one fed the
    /// continuous signal: gain within 2e-5, phase within 0.005° (the correction's lag, third
    /// order in ωh: 0.0045° at 40 Hz).
    #[test]
    fn lowpass_matches_the_analogue_filter_in_the_test_band() {
        let (rate, fc) = (2048.0, 100.0);
        for f in [2.0, 12.5, 25.0, 40.0] {
            let w = 2.0 * PI * f;
            let mut lp = LowPass2::new(fc, rate);
            let (mut s, mut c, mut n) = (0.0, 0.0, 0.0);
            for i in 0..(rate as usize * 8) {
                let t = i as f64 / rate;
                let y = lp.step((w * t).sin());
                if i >= rate as usize * 2 {
                    s += y * (w * t).sin();
                    c += y * (w * t).cos();
                    n += 1.0;
                }
            }
            let (gain, phase) = ((2.0 * s / n).hypot(2.0 * c / n), c.atan2(s));
            let x = f / fc;
            let analogue = 1.0 / (1.0 - x * x).hypot(std::f64::consts::SQRT_2 * x);
            let analogue_phase = -(std::f64::consts::SQRT_2 * x).atan2(1.0 - x * x);
            assert!(
                (gain / analogue - 1.0).abs() < 2e-5,
                "{f} Hz: gain {gain} / {analogue}"
            );
            assert!(
                (phase - analogue_phase).to_degrees().abs() < 5e-3,
                "{f} Hz: phase {} deg, analogue {}",
                phase.to_degrees(),
                analogue_phase.to_degrees()
            );
        }
    }

    #[test]
    fn gauss_has_unit_variance() {
        let mut g = Gauss::new(7);
        let n = 100_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let z = g.next();
            s += z;
            s2 += z * z;
        }
        let mean = s / n as f64;
        assert!(mean.abs() < 0.02);
        assert!((s2 / n as f64 - 1.0).abs() < 0.02);
    }
}
