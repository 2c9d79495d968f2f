//! Zimmerman–Weissenburger flutter margin of a coupled pair of modes.
//!
//! The pair's poles lambda = -beta_i +/- i omega_i (beta_i > 0 the decay rates) are the
//! roots of lambda^4 + A3 lambda^3 + A2 lambda^2 + A1 lambda + A0. Routh–Hurwitz: stable iff
//! every A_i > 0 and F = A2 (A1/A3) - (A1/A3)^2 - A0 > 0. F is the flutter margin
//! (units 1/s^4): it falls to zero at flutter, and for a binary system with quasi-steady
//! aerodynamics it is a quadratic in dynamic pressure (Price & Lee 1993), which is what
//! makes it extrapolable where the damping ratio is not.
//!
//! The closed form of Zimmerman & Weissenburger (1964), checked symbolically here against
//! the polynomial route, is
//!
//! F = [(w2^2 - w1^2)/2 + (b2^2 - b1^2)/2]^2 + 4 b1 b2 [(w2^2 + w1^2)/2 + 2 ((b2 + b1)/2)^2]
//!     - [((b2 - b1)/(b2 + b1)) (w2^2 - w1^2)/2 + 2 ((b2 + b1)/2)^2]^2
//!
//! (the squared last bracket holds (w2^2 - w1^2)/2 only, not the beta^2 term of the first
//! bracket; with it the two routes differ). Both reduce to the factorised form
//! F = b1 b2 [(b1 + b2)^2 + (w1 - w2)^2] [(b1 + b2)^2 + (w1 + w2)^2] / (b1 + b2)^2,
//! which is used for the gradient.

use crate::error::MarginError;
use crate::identify::Identification;
use serde::{Deserialize, Serialize};

/// The two modes' pole parameters: decay rates beta_i = zeta_i omega_ni (1/s, positive when
/// stable) and damped frequencies omega_i (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PolePair {
    /// beta_1 (1/s).
    pub decay_1_per_s: f64,
    /// omega_1 (rad/s).
    pub omega_1_rad_s: f64,
    /// beta_2 (1/s).
    pub decay_2_per_s: f64,
    /// omega_2 (rad/s).
    pub omega_2_rad_s: f64,
}

impl PolePair {
    fn check(&self) -> Result<(), MarginError> {
        for (name, value) in [
            ("decay_1_per_s", self.decay_1_per_s),
            ("omega_1_rad_s", self.omega_1_rad_s),
            ("decay_2_per_s", self.decay_2_per_s),
            ("omega_2_rad_s", self.omega_2_rad_s),
        ] {
            if !value.is_finite() {
                return Err(MarginError::NonFinite { name, value });
            }
        }
        let sum_per_s = self.decay_1_per_s + self.decay_2_per_s;
        if sum_per_s == 0.0 {
            return Err(MarginError::ZeroDecaySum { sum_per_s });
        }
        Ok(())
    }

    /// Coefficients (A3, A2, A1, A0) of the monic quartic whose roots are the four poles.
    pub fn characteristic_coefficients(&self) -> [f64; 4] {
        let (b1, w1, b2, w2) = self.parts();
        let p1 = b1 * b1 + w1 * w1;
        let p2 = b2 * b2 + w2 * w2;
        [
            2.0 * (b1 + b2),
            p1 + p2 + 4.0 * b1 * b2,
            2.0 * (b1 * p2 + b2 * p1),
            p1 * p2,
        ]
    }

    fn parts(&self) -> (f64, f64, f64, f64) {
        (
            self.decay_1_per_s,
            self.omega_1_rad_s,
            self.decay_2_per_s,
            self.omega_2_rad_s,
        )
    }
}

/// F from the Routh array of the characteristic polynomial (1/s^4).
pub fn flutter_margin_polynomial(pair: &PolePair) -> Result<f64, MarginError> {
    pair.check()?;
    let [a3, a2, a1, a0] = pair.characteristic_coefficients();
    let r = a1 / a3;
    Ok(a2 * r - r * r - a0)
}

/// F from the Zimmerman–Weissenburger closed form in (omega_1, omega_2, beta_1, beta_2).
pub fn flutter_margin_closed_form(pair: &PolePair) -> Result<f64, MarginError> {
    pair.check()?;
    let (b1, w1, b2, w2) = pair.parts();
    let half_dw2 = (w2 * w2 - w1 * w1) / 2.0;
    let half_db2 = (b2 * b2 - b1 * b1) / 2.0;
    let mean_b = (b2 + b1) / 2.0;
    let ratio = (b2 - b1) / (b2 + b1);
    let first = half_dw2 + half_db2;
    let last = ratio * half_dw2 + 2.0 * mean_b * mean_b;
    Ok(
        first * first + 4.0 * b1 * b2 * ((w2 * w2 + w1 * w1) / 2.0 + 2.0 * mean_b * mean_b)
            - last * last,
    )
}

/// dF/d(beta_1, omega_1, beta_2, omega_2), from the factorised form.
pub fn flutter_margin_gradient(pair: &PolePair) -> Result<[f64; 4], MarginError> {
    pair.check()?;
    let (b1, w1, b2, w2) = pair.parts();
    let s = b1 + b2;
    let p = s * s + (w1 - w2) * (w1 - w2);
    let q = s * s + (w1 + w2) * (w1 + w2);
    let pq = p * q;
    // d(PQ)/d beta_i = 2 s (P + Q) for both i, since P and Q depend on beta only via s.
    let dpq_db = 2.0 * s * (p + q);
    let common = b1 * b2 / (s * s);
    let d_b1 = b2 * pq / (s * s) + common * dpq_db - 2.0 * b1 * b2 * pq / (s * s * s);
    let d_b2 = b1 * pq / (s * s) + common * dpq_db - 2.0 * b1 * b2 * pq / (s * s * s);
    let d_w1 = common * (2.0 * (w1 - w2) * q + 2.0 * (w1 + w2) * p);
    let d_w2 = common * (-2.0 * (w1 - w2) * q + 2.0 * (w1 + w2) * p);
    Ok([d_b1, d_w1, d_b2, d_w2])
}

/// A flutter margin with its first-order standard deviation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct MarginEstimate {
    /// F (1/s^4).
    pub margin: f64,
    /// First-order standard deviation of F, sqrt(g^T C g) (1/s^4).
    pub margin_sigma: f64,
    /// dF/d(beta_1, omega_1, beta_2, omega_2).
    pub gradient: [f64; 4],
    /// Routh coefficients (A3, A2, A1, A0).
    pub routh_coefficients: [f64; 4],
    /// Every A_i > 0 and F > 0.
    pub stable: bool,
}

/// F and sigma_F of `pair` with `covariance` the 4x4 covariance of
/// (beta_1, omega_1, beta_2, omega_2), row-major.
pub fn flutter_margin_with_covariance(
    pair: &PolePair,
    covariance: &[[f64; 4]; 4],
) -> Result<MarginEstimate, MarginError> {
    let margin = flutter_margin_polynomial(pair)?;
    let gradient = flutter_margin_gradient(pair)?;
    let mut var = 0.0;
    for i in 0..4 {
        for j in 0..4 {
            var += gradient[i] * covariance[i][j] * gradient[j];
        }
    }
    let routh_coefficients = pair.characteristic_coefficients();
    Ok(MarginEstimate {
        margin,
        margin_sigma: var.max(0.0).sqrt(),
        gradient,
        routh_coefficients,
        stable: margin > 0.0 && routh_coefficients.iter().all(|a| *a > 0.0),
    })
}

/// F of modes `mode_a` and `mode_b` of an identification, with the joint covariance of
/// their poles (cross-covariances between the two modes included: they come from one fit).
pub fn flutter_margin(
    identification: &Identification,
    mode_a: usize,
    mode_b: usize,
) -> Result<MarginEstimate, MarginError> {
    let n = identification.modes.len();
    let cov = &identification.covariance_decay_omega;
    if mode_a >= n || mode_b >= n || mode_a == mode_b || cov.len() != 2 * n {
        return Err(MarginError::CovarianceShape {
            len: cov.len() * cov.first().map_or(0, Vec::len),
            expected: 4 * n * n,
        });
    }
    let a = &identification.modes[mode_a];
    let b = &identification.modes[mode_b];
    let pair = PolePair {
        decay_1_per_s: a.decay_rate_per_s(),
        omega_1_rad_s: a.pole_imag_rad_s,
        decay_2_per_s: b.decay_rate_per_s(),
        omega_2_rad_s: b.pole_imag_rad_s,
    };
    let idx = [2 * mode_a, 2 * mode_a + 1, 2 * mode_b, 2 * mode_b + 1];
    let mut c4 = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            let row = cov.get(idx[i]).ok_or(MarginError::CovarianceShape {
                len: cov.len(),
                expected: 2 * n,
            })?;
            c4[i][j] = *row.get(idx[j]).ok_or(MarginError::CovarianceShape {
                len: row.len(),
                expected: 2 * n,
            })?;
        }
    }
    flutter_margin_with_covariance(&pair, &c4)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prng::SplitMix64;

    fn random_pair(g: &mut SplitMix64) -> PolePair {
        PolePair {
            decay_1_per_s: 0.05 + 20.0 * g.uniform(),
            omega_1_rad_s: 50.0 + 200.0 * g.uniform(),
            decay_2_per_s: 0.05 + 20.0 * g.uniform(),
            omega_2_rad_s: 50.0 + 200.0 * g.uniform(),
        }
    }

    #[test]
    fn closed_form_equals_polynomial_route() {
        let mut g = SplitMix64::new(11);
        for _ in 0..10_000 {
            let p = random_pair(&mut g);
            let a = flutter_margin_polynomial(&p).expect("finite pair");
            let b = flutter_margin_closed_form(&p).expect("finite pair");
            assert!((a - b).abs() <= 1e-9 * a.abs(), "{a} vs {b} for {p:?}");
        }
    }

    #[test]
    fn stable_pairs_have_positive_margin_and_one_unstable_mode_negative() {
        let mut g = SplitMix64::new(3);
        for _ in 0..1000 {
            let mut p = random_pair(&mut g);
            assert!(flutter_margin_polynomial(&p).expect("finite") > 0.0);
            p.decay_2_per_s = -0.5 * p.decay_1_per_s;
            assert!(flutter_margin_polynomial(&p).expect("finite") < 0.0);
            p.decay_2_per_s = 0.0;
            assert!(flutter_margin_closed_form(&p).expect("finite").abs() < 1e-6);
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut g = SplitMix64::new(5);
        for _ in 0..200 {
            let p = random_pair(&mut g);
            let grad = flutter_margin_gradient(&p).expect("finite");
            let x = [
                p.decay_1_per_s,
                p.omega_1_rad_s,
                p.decay_2_per_s,
                p.omega_2_rad_s,
            ];
            for i in 0..4 {
                let h = 1e-6 * x[i].abs().max(1.0);
                let mut xp = x;
                let mut xm = x;
                xp[i] += h;
                xm[i] -= h;
                let mk = |v: [f64; 4]| PolePair {
                    decay_1_per_s: v[0],
                    omega_1_rad_s: v[1],
                    decay_2_per_s: v[2],
                    omega_2_rad_s: v[3],
                };
                let fd = (flutter_margin_polynomial(&mk(xp)).expect("finite")
                    - flutter_margin_polynomial(&mk(xm)).expect("finite"))
                    / (2.0 * h);
                assert!(
                    (fd - grad[i]).abs()
                        <= 1e-5
                            * grad[i]
                                .abs()
                                .max(1e-3 * grad.iter().fold(0.0, |a: f64, b| a.max(b.abs())))
                );
            }
        }
    }

    #[test]
    fn zero_decay_sum_is_an_error() {
        let p = PolePair {
            decay_1_per_s: 1.0,
            omega_1_rad_s: 100.0,
            decay_2_per_s: -1.0,
            omega_2_rad_s: 150.0,
        };
        assert!(matches!(
            flutter_margin_polynomial(&p),
            Err(MarginError::ZeroDecaySum { .. })
        ));
        let q = PolePair {
            decay_1_per_s: f64::NAN,
            ..p
        };
        assert!(matches!(
            flutter_margin_closed_form(&q),
            Err(MarginError::NonFinite { .. })
        ));
    }
}
