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

/// Second-order Butterworth low-pass, bilinear transform with the cutoff
/// pre-warped, run at the plant rate: the DAQ's analogue anti-alias stage.
#[derive(Debug, Clone)]
pub(crate) struct LowPass2 {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
    primed: bool,
}

impl LowPass2 {
    pub fn new(cutoff_hz: f64, rate_hz: f64) -> Self {
        // A cutoff at or above Nyquist cannot be represented: pass through.
        if !(cutoff_hz > 0.0 && cutoff_hz < 0.49 * rate_hz) {
            return Self {
                b: [1.0, 0.0, 0.0],
                a: [0.0, 0.0],
                x: [0.0; 2],
                y: [0.0; 2],
                primed: false,
            };
        }
        let k = (PI * cutoff_hz / rate_hz).tan();
        let q = std::f64::consts::FRAC_1_SQRT_2;
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Self {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
            x: [0.0; 2],
            y: [0.0; 2],
            primed: false,
        }
    }

    pub fn step(&mut self, x0: f64) -> f64 {
        if !self.primed {
            // Start settled on the first value instead of ringing up from 0.
            self.x = [x0; 2];
            self.y = [x0; 2];
            self.primed = true;
        }
        let y0 = self.b[0] * x0 + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [x0, self.x[0]];
        self.y = [y0, self.y[0]];
        y0
    }

    pub fn output(&self) -> f64 {
        self.y[0]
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
