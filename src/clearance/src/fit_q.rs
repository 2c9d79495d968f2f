//! Flutter margin versus dynamic pressure: weighted quadratic, zero crossing, bounds.
//!
//! Price & Lee (1993) showed that for a binary system with quasi-steady aerodynamics the
//! Zimmerman–Weissenburger margin is exactly quadratic in dynamic pressure q, so a quadratic
//! through the measured margins extrapolates to the flutter pressure q_F; in practice the
//! fit is an approximation that tightens as the steps approach flutter.

use crate::error::FitError;
use crate::prng::SplitMix64;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// One airspeed step's margin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct MarginPoint {
    /// Dynamic pressure q = rho U^2 / 2 (Pa).
    pub dynamic_pressure_pa: f64,
    /// Zimmerman–Weissenburger margin F (1/s^4).
    pub margin: f64,
    /// Standard deviation of F (1/s^4), positive.
    pub margin_sigma: f64,
}

/// Options of [`fit_margin_with`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct MarginFitOptions {
    /// The zero crossing is searched up to this multiple of the highest measured q; beyond
    /// it the quadratic says nothing trustworthy. 4 = twice the highest airspeed.
    pub max_extrapolation_factor: f64,
    /// Width of the lower bound in standard deviations (2 = one-sided 97.7 %).
    pub confidence_sigmas: f64,
    /// Monte-Carlo samples of the coefficients for the lower bound (0 = linearised only).
    pub monte_carlo_samples: usize,
    /// Seed of the deterministic sampler.
    pub seed: u64,
}

impl Default for MarginFitOptions {
    fn default() -> Self {
        Self {
            max_extrapolation_factor: 4.0,
            confidence_sigmas: 2.0,
            monte_carlo_samples: 4000,
            seed: 0x5EED_F1A7,
        }
    }
}

/// Which polynomial was fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum MarginModel {
    /// F = B2 q^2 + B1 q + B0 (3 points or more; exactly 3 interpolate).
    Quadratic,
    /// F = B1 q + B0, B2 = 0: only two points were given.
    LinearFallback,
}

/// How `predicted_flutter_speed_lower_mps` was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum LowerBoundMethod {
    /// The Phi(-k) quantile of U_F over coefficient samples from their covariance.
    MonteCarlo {
        /// Samples drawn.
        samples: usize,
        /// Seed.
        seed: u64,
    },
    /// U at q_F - k sigma_q, sigma_q by implicit differentiation of F(q_F) = 0.
    Linearised,
}

/// Result of [`fit_margin()`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct MarginFit {
    /// Polynomial fitted.
    pub model: MarginModel,
    /// [B0, B1, B2] of F(q) = B2 q^2 + B1 q + B0 (1/s^4, 1/(s^4 Pa), 1/(s^4 Pa^2)).
    pub coefficients: [f64; 3],
    /// Covariance of [B0, B1, B2] from the points' sigmas (B2 row/column zero for linear).
    pub coefficient_covariance: [[f64; 3]; 3],
    /// Weighted residual sum of squares over its degrees of freedom (None when the fit
    /// interpolates).
    pub reduced_chi_square: Option<f64>,
    /// Zero crossing q_F (Pa).
    pub flutter_dynamic_pressure_pa: Option<f64>,
    /// First-order standard deviation of q_F (Pa).
    pub flutter_dynamic_pressure_sigma_pa: Option<f64>,
    /// U_F = sqrt(2 q_F / rho) (m/s).
    pub predicted_flutter_speed_mps: Option<f64>,
    /// First-order standard deviation of U_F (m/s).
    pub predicted_flutter_speed_sigma_mps: Option<f64>,
    /// Lower confidence bound on U_F (m/s), by `lower_bound_method`.
    pub predicted_flutter_speed_lower_mps: Option<f64>,
    /// Linearised lower bound sqrt(2 (q_F - k sigma_q) / rho) (m/s), always reported.
    pub predicted_flutter_speed_lower_linearised_mps: Option<f64>,
    /// Method of `predicted_flutter_speed_lower_mps`.
    pub lower_bound_method: LowerBoundMethod,
    /// The fitted F is already non-positive at the highest measured q: q_F is then the
    /// crossing below it.
    pub already_non_positive: bool,
    /// Why there is no prediction, e.g. "no flutter predicted below 80.0 m/s ...".
    pub no_prediction_reason: Option<String>,
    /// Remarks, e.g. that only a linear fit was possible.
    pub notes: Vec<String>,
}

/// [`fit_margin_with`] with default options.
pub fn fit_margin(points: &[MarginPoint], air_density_kg_m3: f64) -> Result<MarginFit, FitError> {
    fit_margin_with(points, air_density_kg_m3, &MarginFitOptions::default())
}

fn eval(b: &[f64; 3], q: f64) -> f64 {
    (b[2] * q + b[1]) * q + b[0]
}

/// Real roots of B2 q^2 + B1 q + B0, ascending (cancellation-free quadratic formula).
fn real_roots(b: &[f64; 3]) -> Vec<f64> {
    let (c, bb, a) = (b[0], b[1], b[2]);
    if a == 0.0 {
        return if bb != 0.0 { vec![-c / bb] } else { vec![] };
    }
    let disc = bb * bb - 4.0 * a * c;
    if disc < 0.0 {
        return vec![];
    }
    let t = -0.5 * (bb + bb.signum() * disc.sqrt());
    let mut r = if t != 0.0 {
        vec![t / a, c / t]
    } else {
        vec![0.0, 0.0]
    };
    r.sort_by(f64::total_cmp);
    r
}

/// Where the fitted margin first reaches zero going up from `q_max` (and whether it is
/// already non-positive at `q_max`, then the crossing below it).
fn crossing(b: &[f64; 3], q_max: f64, q_limit: f64) -> Option<(f64, bool)> {
    let roots = real_roots(b);
    if eval(b, q_max) > 0.0 {
        roots
            .into_iter()
            .find(|&r| r > q_max && r <= q_limit)
            .map(|r| (r, false))
    } else {
        roots
            .into_iter()
            .rev()
            .find(|&r| r > 0.0 && r <= q_max)
            .map(|r| (r, true))
            .or(Some((0.0, true)))
    }
}

/// Weighted least-squares fit of F(q) and the flutter speed where it reaches zero.
pub fn fit_margin_with(
    points: &[MarginPoint],
    air_density_kg_m3: f64,
    options: &MarginFitOptions,
) -> Result<MarginFit, FitError> {
    if !(air_density_kg_m3.is_finite() && air_density_kg_m3 > 0.0) {
        return Err(FitError::BadDensity { air_density_kg_m3 });
    }
    if points.len() < 2 {
        return Err(FitError::TooFewPoints {
            points: points.len(),
        });
    }
    for (index, p) in points.iter().enumerate() {
        let reason = if !(p.dynamic_pressure_pa.is_finite() && p.dynamic_pressure_pa > 0.0) {
            Some(format!(
                "dynamic pressure {} Pa; expected a positive finite value",
                p.dynamic_pressure_pa
            ))
        } else if !p.margin.is_finite() {
            Some(format!("margin {}; expected a finite value", p.margin))
        } else if !(p.margin_sigma.is_finite() && p.margin_sigma > 0.0) {
            Some(format!(
                "margin sigma {}; expected a positive finite value",
                p.margin_sigma
            ))
        } else {
            None
        };
        if let Some(reason) = reason {
            return Err(FitError::BadPoint { index, reason });
        }
    }
    let mut qs: Vec<f64> = points.iter().map(|p| p.dynamic_pressure_pa).collect();
    qs.sort_by(f64::total_cmp);
    qs.dedup();
    let distinct = qs.len();
    let q_max = qs[distinct - 1];
    let (model, n_par) = if points.len() >= 3 {
        (MarginModel::Quadratic, 3)
    } else {
        (MarginModel::LinearFallback, 2)
    };
    if distinct < n_par {
        return Err(FitError::Singular { distinct });
    }
    // Fit in x = q / q_max so that the normal matrix is well scaled.
    let mut normal = Matrix3::<f64>::zeros();
    let mut rhs = Vector3::<f64>::zeros();
    for p in points {
        let x = p.dynamic_pressure_pa / q_max;
        let w = 1.0 / (p.margin_sigma * p.margin_sigma);
        let row = [1.0, x, x * x];
        for i in 0..n_par {
            rhs[i] += w * row[i] * p.margin;
            for j in 0..n_par {
                normal[(i, j)] += w * row[i] * row[j];
            }
        }
    }
    if n_par == 2 {
        normal[(2, 2)] = 1.0;
    }
    let inv = normal
        .try_inverse()
        .ok_or(FitError::Singular { distinct })?;
    let scaled = inv * rhs;
    let scale = [1.0, 1.0 / q_max, 1.0 / (q_max * q_max)];
    let mut coefficients = [0.0; 3];
    let mut cov = [[0.0; 3]; 3];
    for i in 0..n_par {
        coefficients[i] = scaled[i] * scale[i];
        for j in 0..n_par {
            cov[i][j] = inv[(i, j)] * scale[i] * scale[j];
        }
    }
    let dof = points.len() - n_par;
    let reduced_chi_square = (dof > 0).then(|| {
        points
            .iter()
            .map(|p| {
                ((eval(&coefficients, p.dynamic_pressure_pa) - p.margin) / p.margin_sigma).powi(2)
            })
            .sum::<f64>()
            / dof as f64
    });
    let mut notes = Vec::new();
    if model == MarginModel::LinearFallback {
        notes.push(
            "only two points: F(q) was fitted as a straight line, not the quadratic of Price & Lee; \
             the prediction is cruder and has no curvature term"
                .to_string(),
        );
    }
    let rho = air_density_kg_m3;
    let speed = |q: f64| (2.0 * q.max(0.0) / rho).sqrt();
    let q_limit = q_max * options.max_extrapolation_factor.max(1.0);
    let k = options.confidence_sigmas;
    let mc_method = if options.monte_carlo_samples > 0 {
        LowerBoundMethod::MonteCarlo {
            samples: options.monte_carlo_samples,
            seed: options.seed,
        }
    } else {
        LowerBoundMethod::Linearised
    };
    let mut fit = MarginFit {
        model,
        coefficients,
        coefficient_covariance: cov,
        reduced_chi_square,
        flutter_dynamic_pressure_pa: None,
        flutter_dynamic_pressure_sigma_pa: None,
        predicted_flutter_speed_mps: None,
        predicted_flutter_speed_sigma_mps: None,
        predicted_flutter_speed_lower_mps: None,
        predicted_flutter_speed_lower_linearised_mps: None,
        lower_bound_method: mc_method,
        already_non_positive: false,
        no_prediction_reason: None,
        notes,
    };
    let Some((q_f, already)) = crossing(&coefficients, q_max, q_limit) else {
        fit.no_prediction_reason = Some(format!(
            "no flutter predicted below {:.1} m/s (q = {:.0} Pa, {} times the highest measured \
             dynamic pressure): the fitted margin stays positive there",
            speed(q_limit),
            q_limit,
            options.max_extrapolation_factor
        ));
        return Ok(fit);
    };
    fit.already_non_positive = already;
    if already {
        fit.notes.push(format!(
            "the fitted margin is already non-positive at the highest measured dynamic pressure \
             ({q_max:.1} Pa): the crossing reported is below it"
        ));
    }
    // Implicit differentiation of F(q_F; B) = 0: dq_F/dB_j = -q_F^j / F'(q_F).
    let slope = coefficients[1] + 2.0 * coefficients[2] * q_f;
    let sigma_q = if slope != 0.0 {
        let g = [-1.0 / slope, -q_f / slope, -q_f * q_f / slope];
        let mut v = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                v += g[i] * cov[i][j] * g[j];
            }
        }
        v.max(0.0).sqrt()
    } else {
        f64::INFINITY
    };
    let u_f = speed(q_f);
    fit.flutter_dynamic_pressure_pa = Some(q_f);
    fit.flutter_dynamic_pressure_sigma_pa = Some(sigma_q);
    fit.predicted_flutter_speed_mps = Some(u_f);
    // dU/dq = 1 / (rho U).
    fit.predicted_flutter_speed_sigma_mps = Some(if u_f > 0.0 {
        sigma_q / (rho * u_f)
    } else {
        f64::INFINITY
    });
    let linear_lower = speed(q_f - k * sigma_q);
    fit.predicted_flutter_speed_lower_linearised_mps = Some(linear_lower);
    fit.predicted_flutter_speed_lower_mps = Some(match mc_method {
        LowerBoundMethod::Linearised => linear_lower,
        LowerBoundMethod::MonteCarlo { samples, seed } => monte_carlo_lower(
            &coefficients,
            &cov,
            n_par,
            q_max,
            q_limit,
            k,
            samples,
            seed,
            rho,
        ),
    });
    Ok(fit)
}

/// Phi(-k), the one-sided tail of the standard normal, for the bound's quantile.
fn lower_tail_probability(k: f64) -> f64 {
    // erfc by the Chebyshev-fitted exponential of Numerical Recipes (erfcc), relative
    // error below 1.2e-7: ample for picking a sample index.
    let x = k / std::f64::consts::SQRT_2;
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    let erfc = if x >= 0.0 { r } else { 2.0 - r };
    0.5 * erfc
}

#[allow(clippy::too_many_arguments)]
fn monte_carlo_lower(
    b: &[f64; 3],
    cov: &[[f64; 3]; 3],
    n_par: usize,
    q_max: f64,
    q_limit: f64,
    k: f64,
    samples: usize,
    seed: u64,
    rho: f64,
) -> f64 {
    // Cholesky of the coefficient covariance in the scaled variable (well conditioned).
    let scale = [1.0, q_max, q_max * q_max];
    let mut c = Matrix3::<f64>::identity();
    for i in 0..n_par {
        for j in 0..n_par {
            c[(i, j)] = cov[i][j] * scale[i] * scale[j];
        }
    }
    let Some(chol) = c.cholesky() else {
        return f64::NAN;
    };
    let l = chol.l();
    let mut g = SplitMix64::new(seed);
    let mut speeds: Vec<f64> = Vec::with_capacity(samples);
    for _ in 0..samples {
        let z = Vector3::new(
            g.normal(),
            g.normal(),
            if n_par == 3 { g.normal() } else { 0.0 },
        );
        let d = l * z;
        let s = [
            b[0] + d[0] / scale[0],
            b[1] + d[1] / scale[1],
            b[2] + if n_par == 3 { d[2] / scale[2] } else { 0.0 },
        ];
        // A sample whose margin never reaches zero in range predicts no flutter there.
        let u = match crossing(&s, q_max, q_limit) {
            Some((q, _)) => (2.0 * q / rho).sqrt(),
            None => f64::INFINITY,
        };
        speeds.push(u);
    }
    speeds.sort_by(f64::total_cmp);
    let idx = ((lower_tail_probability(k) * samples as f64).floor() as usize).min(samples - 1);
    speeds[idx]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tail_probability_of_two_sigma() {
        assert!((lower_tail_probability(2.0) - 0.022_750_13).abs() < 1e-6);
        assert!((lower_tail_probability(0.0) - 0.5).abs() < 1e-6);
    }

    #[test]
    fn three_points_interpolate_and_root_is_found() {
        let b = [1000.0, -0.5, -0.001];
        let pts: Vec<MarginPoint> = [100.0, 200.0, 300.0]
            .iter()
            .map(|&q| MarginPoint {
                dynamic_pressure_pa: q,
                margin: eval(&b, q),
                margin_sigma: 10.0,
            })
            .collect();
        let fit = fit_margin(&pts, 1.2).expect("valid points");
        assert_eq!(fit.model, MarginModel::Quadratic);
        for i in 0..3 {
            assert!((fit.coefficients[i] - b[i]).abs() < 1e-9 * b[i].abs().max(1e-3));
        }
        let q_true = real_roots(&b)
            .into_iter()
            .find(|r| *r > 0.0)
            .expect("a positive root");
        let q_f = fit.flutter_dynamic_pressure_pa.expect("crossing");
        assert!((q_f - q_true).abs() < 1e-9 * q_true);
        let u = fit.predicted_flutter_speed_mps.expect("speed");
        assert!((u - (2.0 * q_true / 1.2).sqrt()).abs() < 1e-9 * u);
        let lower = fit.predicted_flutter_speed_lower_mps.expect("lower bound");
        assert!(lower < u);
        let lin = fit
            .predicted_flutter_speed_lower_linearised_mps
            .expect("lower bound");
        assert!(lin < u);
    }

    #[test]
    fn two_points_fall_back_to_linear_and_say_so() {
        let pts = [
            MarginPoint {
                dynamic_pressure_pa: 100.0,
                margin: 900.0,
                margin_sigma: 10.0,
            },
            MarginPoint {
                dynamic_pressure_pa: 200.0,
                margin: 600.0,
                margin_sigma: 10.0,
            },
        ];
        let fit = fit_margin(&pts, 1.2).expect("valid points");
        assert_eq!(fit.model, MarginModel::LinearFallback);
        assert!(!fit.notes.is_empty());
        let q_f = fit.flutter_dynamic_pressure_pa.expect("crossing");
        assert!((q_f - 400.0).abs() < 1e-9);
    }

    #[test]
    fn rising_margin_gives_no_prediction_with_reason() {
        let pts: Vec<MarginPoint> = [100.0, 200.0, 300.0, 400.0]
            .iter()
            .map(|&q| MarginPoint {
                dynamic_pressure_pa: q,
                margin: 100.0 + 0.5 * q + 0.001 * q * q,
                margin_sigma: 1.0,
            })
            .collect();
        let fit = fit_margin(&pts, 1.2).expect("valid points");
        assert!(fit.predicted_flutter_speed_mps.is_none());
        let reason = fit.no_prediction_reason.expect("a reason");
        assert!(reason.starts_with("no flutter predicted below"), "{reason}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        let good = MarginPoint {
            dynamic_pressure_pa: 100.0,
            margin: 1.0,
            margin_sigma: 1.0,
        };
        assert!(matches!(
            fit_margin(&[good], 1.2),
            Err(FitError::TooFewPoints { .. })
        ));
        assert!(matches!(
            fit_margin(&[good, good], 0.0),
            Err(FitError::BadDensity { .. })
        ));
        assert!(matches!(
            fit_margin(&[good, good], 1.2),
            Err(FitError::Singular { .. })
        ));
        let bad = MarginPoint {
            margin_sigma: 0.0,
            ..good
        };
        assert!(matches!(
            fit_margin(&[good, bad], 1.2),
            Err(FitError::BadPoint { index: 1, .. })
        ));
        let nan = MarginPoint {
            margin: f64::NAN,
            ..good
        };
        assert!(matches!(
            fit_margin(&[nan, good], 1.2),
            Err(FitError::BadPoint { index: 0, .. })
        ));
    }
}
