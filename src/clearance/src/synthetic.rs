//! Test-support generators: exactly discretised modal systems driven by a gust-like sweep
//! or random input, with seeded sensor noise, and a binary aeroelastic section.
//!
//! Public so that other crates' tests can use the same signals. Nothing here is used by
//! the identification itself.

use crate::margin::PolePair;
use crate::prng::SplitMix64;
use nalgebra::{Complex, DMatrix, DVector, Matrix2};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// What an output channel measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum OutputKind {
    /// Acceleration (m/s^2): has a feed-through from the input.
    Acceleration,
    /// Displacement (m).
    Displacement,
}

/// One mode of a [`ModalSystem`]: q'' + 2 zeta w q' + w^2 q = gain * alpha_g.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SyntheticMode {
    /// Natural frequency (Hz).
    pub frequency_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// Modal force per rad of gust angle (1/s^2 per rad, unit modal mass).
    pub input_gain: f64,
    /// Mode shape value at each output channel (output unit per unit modal coordinate).
    pub shape: Vec<f64>,
}

/// A linear continuous-time system of uncoupled modes seen by several sensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ModalSystem {
    /// Modes.
    pub modes: Vec<SyntheticMode>,
    /// Kind of each output channel (same length as every mode's `shape`).
    pub outputs: Vec<OutputKind>,
}

/// Exact zero-order-hold discretisation: `x[k+1] = phi x[k] + gamma u[k]`, `y = c x + d u`.
#[derive(Debug, Clone)]
pub struct DiscreteSystem {
    /// State transition e^{A T}.
    pub phi: DMatrix<f64>,
    /// Input matrix int_0^T e^{A s} ds B.
    pub gamma: DVector<f64>,
    /// Output matrix.
    pub c: DMatrix<f64>,
    /// Feed-through.
    pub d: DVector<f64>,
    /// Sample rate (Hz).
    pub sample_rate_hz: f64,
}

impl ModalSystem {
    /// Continuous (A, B, C, D) with state (q_1..q_n, q'_1..q'_n).
    pub fn state_space(&self) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>, DVector<f64>) {
        let n = self.modes.len();
        let n_out = self.outputs.len();
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        let mut b = DVector::zeros(2 * n);
        let mut c = DMatrix::zeros(n_out, 2 * n);
        let mut d = DVector::zeros(n_out);
        for (r, m) in self.modes.iter().enumerate() {
            let w = 2.0 * PI * m.frequency_hz;
            a[(r, n + r)] = 1.0;
            a[(n + r, r)] = -w * w;
            a[(n + r, n + r)] = -2.0 * m.damping_ratio * w;
            b[n + r] = m.input_gain;
            for (o, kind) in self.outputs.iter().enumerate() {
                let phi = m.shape.get(o).copied().unwrap_or(0.0);
                match kind {
                    OutputKind::Acceleration => {
                        c[(o, r)] = -phi * w * w;
                        c[(o, n + r)] = -phi * 2.0 * m.damping_ratio * w;
                        d[o] += phi * m.input_gain;
                    }
                    OutputKind::Displacement => c[(o, r)] = phi,
                }
            }
        }
        (a, b, c, d)
    }

    /// Exact ZOH discretisation by the matrix exponential of [[A, B], [0, 0]] T.
    pub fn discretise(&self, sample_rate_hz: f64) -> DiscreteSystem {
        let (a, b, c, d) = self.state_space();
        let ns = a.nrows();
        let dt = 1.0 / sample_rate_hz;
        let mut aug = DMatrix::zeros(ns + 1, ns + 1);
        aug.view_mut((0, 0), (ns, ns)).copy_from(&(&a * dt));
        aug.view_mut((0, ns), (ns, 1)).copy_from(&(&b * dt));
        let e = aug.exp();
        DiscreteSystem {
            phi: e.view((0, 0), (ns, ns)).into_owned(),
            gamma: e.view((0, ns), (ns, 1)).column(0).into_owned(),
            c,
            d,
            sample_rate_hz,
        }
    }

    /// Continuous-time FRF of each output at `frequency_hz`.
    pub fn frf(&self, frequency_hz: f64) -> Vec<Complex<f64>> {
        let s = Complex::new(0.0, 2.0 * PI * frequency_hz);
        (0..self.outputs.len())
            .map(|o| {
                self.modes
                    .iter()
                    .map(|m| {
                        let w = 2.0 * PI * m.frequency_hz;
                        let q = m.input_gain / (s * s + s * (2.0 * m.damping_ratio * w) + w * w);
                        let phi = m.shape.get(o).copied().unwrap_or(0.0);
                        match self.outputs[o] {
                            OutputKind::Acceleration => q * s * s * phi,
                            OutputKind::Displacement => q * phi,
                        }
                    })
                    .sum()
            })
            .collect()
    }
}

impl DiscreteSystem {
    /// Response from rest to `input`, one series per output.
    pub fn simulate(&self, input: &[f64]) -> Vec<Vec<f64>> {
        let n_out = self.c.nrows();
        let mut x = DVector::<f64>::zeros(self.phi.nrows());
        let mut out = vec![Vec::with_capacity(input.len()); n_out];
        for &u in input {
            let y = &self.c * &x + &self.d * u;
            for (o, series) in out.iter_mut().enumerate() {
                series.push(y[o]);
            }
            x = &self.phi * &x + &self.gamma * u;
        }
        out
    }

    /// Discrete-time FRF C (zI - phi)^-1 gamma + D at z = e^{i w T}.
    pub fn frf(&self, frequency_hz: f64) -> Vec<Complex<f64>> {
        let ns = self.phi.nrows();
        let z = Complex::new(0.0, 2.0 * PI * frequency_hz / self.sample_rate_hz).exp();
        let m = DMatrix::<Complex<f64>>::from_fn(ns, ns, |i, j| {
            let id = if i == j { z } else { Complex::new(0.0, 0.0) };
            id - Complex::new(self.phi[(i, j)], 0.0)
        });
        let g = DVector::<Complex<f64>>::from_fn(ns, |i, _| Complex::new(self.gamma[i], 0.0));
        let Some(x) = m.lu().solve(&g) else {
            return vec![Complex::new(f64::NAN, f64::NAN); self.c.nrows()];
        };
        (0..self.c.nrows())
            .map(|o| (0..ns).map(|j| x[j] * self.c[(o, j)]).sum::<Complex<f64>>() + self.d[o])
            .collect()
    }
}

/// The rotating-slotted-cylinder gust as a repeated linear sweep: within each period the
/// cylinder's rotation frequency goes linearly from `start_hz` to `end_hz`, and the gust
/// angle is a1 sin(phi) + a2 sin(2 phi) (first and second harmonic of the rotation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RscSweep {
    /// Rotation frequency at the start of each period (Hz).
    pub start_hz: f64,
    /// Rotation frequency at the end of each period (Hz).
    pub end_hz: f64,
    /// Sweep period (s).
    pub period_s: f64,
    /// First-harmonic gust amplitude (rad).
    pub first_harmonic_rad: f64,
    /// Second-harmonic gust amplitude (rad).
    pub second_harmonic_rad: f64,
}

impl Default for RscSweep {
    /// 15-40 Hz in 4 s (110 whole cycles per period, so phase-continuous), 0.01 rad and
    /// 0.003 rad.
    fn default() -> Self {
        Self {
            start_hz: 15.0,
            end_hz: 40.0,
            period_s: 4.0,
            first_harmonic_rad: 0.01,
            second_harmonic_rad: 0.003,
        }
    }
}

impl RscSweep {
    /// Gust angle (rad) at time `t_s`.
    pub fn angle_rad(&self, t_s: f64) -> f64 {
        let tau = t_s.rem_euclid(self.period_s);
        let phase = 2.0
            * PI
            * (self.start_hz * tau
                + (self.end_hz - self.start_hz) * tau * tau / (2.0 * self.period_s));
        self.first_harmonic_rad * phase.sin() + self.second_harmonic_rad * (2.0 * phase).sin()
    }

    /// `n` samples at `sample_rate_hz` from t = 0.
    pub fn samples(&self, sample_rate_hz: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| self.angle_rad(k as f64 / sample_rate_hz))
            .collect()
    }
}

/// Sensor noise: white Gaussian then quantisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SensorNoise {
    /// Standard deviation of the white noise (output unit).
    pub white_sigma: f64,
    /// Quantisation step (output unit), 0 for none.
    pub quantum: f64,
}

impl SensorNoise {
    /// No noise at all.
    pub const NONE: SensorNoise = SensorNoise {
        white_sigma: 0.0,
        quantum: 0.0,
    };
    /// The rig's accelerometers: 0.005 m/s^2 quantisation plus 0.02 m/s^2 white noise.
    pub const ACCELEROMETER: SensorNoise = SensorNoise {
        white_sigma: 0.02,
        quantum: 0.005,
    };

    /// Adds the noise to every series, seeded.
    pub fn apply(&self, outputs: &mut [Vec<f64>], seed: u64) {
        let mut g = SplitMix64::new(seed);
        for series in outputs.iter_mut() {
            for v in series.iter_mut() {
                let mut y = *v + self.white_sigma * g.normal();
                if self.quantum > 0.0 {
                    y = (y / self.quantum).round() * self.quantum;
                }
                *v = y;
            }
        }
    }
}

/// A generated record: the known input and the noisy outputs.
#[derive(Debug, Clone)]
pub struct SyntheticRecord {
    /// Gust angle (rad) per sample.
    pub input: Vec<f64>,
    /// Output series.
    pub outputs: Vec<Vec<f64>>,
}

impl SyntheticRecord {
    /// The outputs as slices, as [`crate::identify()`] takes them.
    pub fn output_slices(&self) -> Vec<&[f64]> {
        self.outputs.iter().map(Vec::as_slice).collect()
    }
}

/// Simulates `system` under `input` from rest, drops the first `settle_samples` (so that
/// a periodic input has reached steady state) and adds `noise`.
pub fn record(
    system: &ModalSystem,
    sample_rate_hz: f64,
    input: &[f64],
    settle_samples: usize,
    noise: &SensorNoise,
    seed: u64,
) -> SyntheticRecord {
    let mut outputs = system.discretise(sample_rate_hz).simulate(input);
    let start = settle_samples.min(input.len());
    for s in outputs.iter_mut() {
        s.drain(..start);
    }
    noise.apply(&mut outputs, seed);
    SyntheticRecord {
        input: input[start..].to_vec(),
        outputs,
    }
}

/// `n_sweeps` periods of `sweep` after `settle_sweeps` periods of settling, with noise.
pub fn sweep_record(
    system: &ModalSystem,
    sweep: &RscSweep,
    sample_rate_hz: f64,
    settle_sweeps: usize,
    n_sweeps: usize,
    noise: &SensorNoise,
    seed: u64,
) -> SyntheticRecord {
    let per = (sweep.period_s * sample_rate_hz).round() as usize;
    let input = sweep.samples(sample_rate_hz, per * (settle_sweeps + n_sweeps));
    record(
        system,
        sample_rate_hz,
        &input,
        per * settle_sweeps,
        noise,
        seed,
    )
}

/// White Gaussian gust input of standard deviation `sigma_rad`, seeded.
pub fn random_input(sigma_rad: f64, n: usize, seed: u64) -> Vec<f64> {
    let mut g = SplitMix64::new(seed ^ 0xA5A5_5A5A_DEAD_BEEF);
    (0..n).map(|_| sigma_rad * g.normal()).collect()
}

/// A two-mode wing-like system in the 18-36 Hz band with four accelerometers (tip flap,
/// mid-span flap, slender-body flap, tip lag), optionally with out-of-band modes at 3 Hz
/// and 45 Hz. The gains put the resonant tip response at a few m/s^2 for 0.01 rad of gust.
pub fn wing_pair(
    flap_hz: f64,
    flap_zeta: f64,
    torsion_hz: f64,
    torsion_zeta: f64,
    out_of_band_modes: bool,
) -> ModalSystem {
    let gain = 40.0;
    let mut modes = vec![
        SyntheticMode {
            frequency_hz: flap_hz,
            damping_ratio: flap_zeta,
            input_gain: gain,
            shape: vec![1.0, 0.45, 0.2, 0.1],
        },
        SyntheticMode {
            frequency_hz: torsion_hz,
            damping_ratio: torsion_zeta,
            input_gain: 0.6 * gain,
            shape: vec![0.7, -0.3, 0.5, 0.05],
        },
    ];
    if out_of_band_modes {
        modes.push(SyntheticMode {
            frequency_hz: 3.0,
            damping_ratio: 0.03,
            input_gain: gain,
            shape: vec![0.8, 0.4, 0.3, 0.2],
        });
        modes.push(SyntheticMode {
            frequency_hz: 45.0,
            damping_ratio: 0.02,
            input_gain: gain,
            shape: vec![0.5, -0.4, 0.3, 0.1],
        });
    }
    ModalSystem {
        modes,
        outputs: vec![OutputKind::Acceleration; 4],
    }
}

/// A two-degree-of-freedom aeroelastic section M x'' + U C_a x' + (K + q K_a) x = 0 with
/// quasi-steady aerodynamics: damping proportional to airspeed U, aerodynamic stiffness
/// proportional to dynamic pressure q = rho U^2 / 2, and no structural damping.
///
/// Those are exactly the conditions under which the Zimmerman–Weissenburger margin is a
/// quadratic in q: A3 and A1 are then both proportional to U so A1/A3 is linear in q,
/// A2 is linear and A0 quadratic in q, hence F = A2 (A1/A3) - (A1/A3)^2 - A0 is quadratic
/// (Price & Lee 1993). Structural damping adds a constant to A3 and breaks it.
#[derive(Debug, Clone, PartialEq)]
pub struct BinarySection {
    /// Mass matrix (kg, kg m, kg m^2).
    pub mass: Matrix2<f64>,
    /// Structural stiffness.
    pub stiffness: Matrix2<f64>,
    /// Aerodynamic damping per unit airspeed (damping = U * this).
    pub aero_damping_per_mps: Matrix2<f64>,
    /// Aerodynamic stiffness per pascal of dynamic pressure (stiffness = q * this).
    pub aero_stiffness_per_pa: Matrix2<f64>,
    /// Air density (kg/m^3).
    pub air_density_kg_m3: f64,
}

impl BinarySection {
    /// The flexural-torsional binary wing of Wright & Cooper (2007, ch. 11): 7.5 m
    /// semi-span, 2 m chord, flexural axis at 48 % chord, 100 kg/m^2, EI 2e7 N m^2,
    /// GJ 2e6 N m^2, lift slope 2 pi, M_theta_dot = -1.2, sea-level density.
    pub fn wright_cooper() -> Self {
        let (s, c, m, xf) = (7.5, 2.0, 100.0, 0.48 * 2.0);
        let (ei, gj, aw, mthdot, rho) = (2e7, 2e6, 2.0 * PI, -1.2, 1.225);
        let e = xf / c - 0.25;
        let m12 = m * s / 4.0 * (c * c / 2.0 - c * xf);
        let mass = Matrix2::new(
            m * s * c / 5.0,
            m12,
            m12,
            m * s / 3.0 * (c * c * c / 3.0 - c * c * xf + c * xf * xf),
        );
        let stiffness = Matrix2::new(4.0 * ei / (s * s * s), 0.0, 0.0, gj / s);
        let aero_damping_per_mps = Matrix2::new(
            c * s * aw / 10.0,
            0.0,
            -c * c * s * e * aw / 8.0,
            -c * c * c * s * mthdot / 24.0,
        ) * rho;
        // rho U^2 = 2 q.
        let aero_stiffness_per_pa =
            Matrix2::new(0.0, c * s * aw / 8.0, 0.0, -c * c * s * e * aw / 6.0) * 2.0;
        Self {
            mass,
            stiffness,
            aero_damping_per_mps,
            aero_stiffness_per_pa,
            air_density_kg_m3: rho,
        }
    }

    /// Dynamic pressure at `airspeed_mps` (Pa).
    pub fn dynamic_pressure_pa(&self, airspeed_mps: f64) -> f64 {
        0.5 * self.air_density_kg_m3 * airspeed_mps * airspeed_mps
    }

    /// The four eigenvalues of the first-order system at `airspeed_mps`.
    pub fn eigenvalues(&self, airspeed_mps: f64) -> Vec<Complex<f64>> {
        let q = self.dynamic_pressure_pa(airspeed_mps);
        let Some(minv) = self.mass.try_inverse() else {
            return vec![];
        };
        let k = minv * (self.stiffness + self.aero_stiffness_per_pa * q);
        let c = minv * (self.aero_damping_per_mps * airspeed_mps);
        let a = DMatrix::<f64>::from_fn(4, 4, |i, j| match (i, j) {
            (0, 2) | (1, 3) => 1.0,
            (2..=3, 0..=1) => -k[(i - 2, j)],
            (2..=3, 2..=3) => -c[(i - 2, j - 2)],
            _ => 0.0,
        });
        a.complex_eigenvalues().iter().copied().collect()
    }

    /// The two oscillatory modes as a pole pair (lower frequency first), or None if the
    /// eigenvalues are not two complex-conjugate pairs (e.g. past divergence).
    pub fn pole_pair(&self, airspeed_mps: f64) -> Option<PolePair> {
        let mut upper: Vec<Complex<f64>> = self
            .eigenvalues(airspeed_mps)
            .into_iter()
            .filter(|l| l.im > 0.0)
            .collect();
        if upper.len() != 2 {
            return None;
        }
        upper.sort_by(|a, b| a.im.total_cmp(&b.im));
        Some(PolePair {
            decay_1_per_s: -upper[0].re,
            omega_1_rad_s: upper[0].im,
            decay_2_per_s: -upper[1].re,
            omega_2_rad_s: upper[1].im,
        })
    }

    /// Largest real part of the eigenvalues (1/s).
    pub fn max_real_part(&self, airspeed_mps: f64) -> f64 {
        self.eigenvalues(airspeed_mps)
            .iter()
            .fold(f64::NEG_INFINITY, |a, l| a.max(l.re))
    }

    /// Flutter speed by bisection on the largest real part between `low_mps` (stable) and
    /// `high_mps` (unstable); None if they do not bracket a sign change.
    pub fn flutter_speed_bisection(&self, low_mps: f64, high_mps: f64) -> Option<f64> {
        let (mut lo, mut hi) = (low_mps, high_mps);
        if !(self.max_real_part(lo) < 0.0 && self.max_real_part(hi) > 0.0) {
            return None;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.max_real_part(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-14 * hi {
                break;
            }
        }
        Some(0.5 * (lo + hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discretisation_matches_continuous_poles_and_frf_shape() {
        let sys = wing_pair(25.2, 0.044, 30.1, 0.0145, false);
        let d = sys.discretise(256.0);
        let eig = d.phi.complex_eigenvalues();
        for m in &sys.modes {
            let w = 2.0 * PI * m.frequency_hz;
            let lambda = Complex::new(
                -m.damping_ratio * w,
                w * (1.0 - m.damping_ratio.powi(2)).sqrt(),
            );
            let z = (lambda / 256.0).exp();
            assert!(
                eig.iter().any(|e| (e - z).norm() < 1e-10),
                "pole {z} missing"
            );
        }
        // The simulation in steady state matches the discrete FRF at a DFT line.
        let f = 25.0;
        let n = 256 * 20;
        let u: Vec<f64> = (0..n)
            .map(|k| (2.0 * PI * f * k as f64 / 256.0).cos())
            .collect();
        let y = d.simulate(&u);
        let h = d.frf(f);
        let tail = n - 1024;
        let dft = |x: &[f64]| -> Complex<f64> {
            x.iter()
                .enumerate()
                .map(|(k, v)| Complex::new(0.0, -2.0 * PI * 100.0 * k as f64 / 1024.0).exp() * *v)
                .sum()
        };
        let uk = dft(&u[tail..]);
        for (o, series) in y.iter().enumerate() {
            let ratio = dft(&series[tail..]) / uk;
            assert!(
                (ratio - h[o]).norm() < 1e-8 * h[o].norm(),
                "{ratio} vs {}",
                h[o]
            );
        }
        // ... and is close to the continuous FRF delayed by half a sample.
        let hc = sys.frf(f);
        let delay = Complex::new(0.0, -PI * f / 256.0).exp();
        for (a, b) in h.iter().zip(&hc) {
            assert!(
                (a - b * delay).norm() < 0.1 * b.norm(),
                "{a} vs {}",
                b * delay
            );
        }
    }

    #[test]
    fn sweep_is_phase_continuous_and_periodic() {
        let s = RscSweep::default();
        let x = s.samples(256.0, 2048);
        for k in 0..1024 {
            assert!((x[k] - x[k + 1024]).abs() < 1e-9);
        }
        let jump = (x[1024] - x[1023]).abs();
        let typical = (x[1023] - x[1022]).abs();
        assert!(jump < 3.0 * typical + 1e-3);
    }

    #[test]
    fn wright_cooper_section_flutters() {
        let b = BinarySection::wright_cooper();
        assert!(b.max_real_part(20.0) < 0.0);
        let uf = b
            .flutter_speed_bisection(20.0, 400.0)
            .expect("flutter in range");
        assert!(uf > 60.0 && uf < 120.0, "{uf}");
        // Flutter, not divergence: both modes are still oscillatory on either side.
        assert!(b.pole_pair(0.99 * uf).is_some());
        assert!(b.pole_pair(1.01 * uf).is_some());
    }
}
