//! Damping ratio versus airspeed, extrapolated to zero: the classical second estimate.
//!
//! Damping extrapolation is what flight-flutter practice used before the margin; Lind &
//! Brenner found it converges only close to flutter, and for a hump mode (damping rising,
//! then falling steeply, as the torsion-like mode of this wing does around 26 m/s) a fit over
//! the rising branch predicts no flutter at all, and a fit over the falling branch is very
//! sensitive to which steps it uses. Use it beside the margin, never alone.

use crate::error::TrendError;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Why damping extrapolation can mislead, attached to every result.
pub const DAMPING_EXTRAPOLATION_CAVEAT: &str = "damping extrapolation is unreliable for hump modes \
(the torsion-like mode's damping rises and then falls steeply before flutter): a fit over the rising \
branch predicts no flutter, one over the falling branch depends on the steps chosen; prefer the \
flutter margin fitted against dynamic pressure";

/// One step's damping estimate for one mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct DampingPoint {
    /// Airspeed (m/s).
    pub airspeed_mps: f64,
    /// Damping ratio zeta.
    pub damping_ratio: f64,
    /// Standard deviation of zeta, positive.
    pub damping_ratio_sigma: f64,
}

/// Options of [`damping_trend()`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TrendOptions {
    /// Fit only the `last_n` highest-airspeed points (at least 2).
    pub last_n: usize,
    /// Also fit a quadratic when at least 3 points are used.
    pub quadratic: bool,
    /// Search the zero crossing up to this multiple of the highest airspeed used.
    pub max_extrapolation_factor: f64,
}

impl Default for TrendOptions {
    fn default() -> Self {
        Self {
            last_n: 4,
            quadratic: true,
            max_extrapolation_factor: 1.5,
        }
    }
}

/// One polynomial fit of zeta(U).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TrendFit {
    /// Coefficients c_0, c_1, ... of zeta(U) = sum c_j U^j (U in m/s).
    pub coefficients: Vec<f64>,
    /// Their covariance from the points' sigmas.
    pub covariance: Vec<Vec<f64>>,
    /// Airspeed where the fitted damping first reaches zero above the last point (m/s).
    pub zero_damping_speed_mps: Option<f64>,
    /// Why there is no crossing, when there is none.
    pub no_crossing_reason: Option<String>,
}

/// Result of [`damping_trend()`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct DampingTrend {
    /// Weighted straight line over the points used.
    pub linear: TrendFit,
    /// Weighted quadratic over the points used, when asked for and possible.
    pub quadratic: Option<TrendFit>,
    /// Points used (the highest airspeeds).
    pub points_used: usize,
    /// Set when the damping over all points rises and then falls (a hump mode).
    pub hump_warning: Option<String>,
    /// Always [`DAMPING_EXTRAPOLATION_CAVEAT`].
    pub caveat: String,
}

fn poly_fit(
    points: &[DampingPoint],
    degree: usize,
    limit_mps: f64,
) -> Result<TrendFit, TrendError> {
    let n_par = degree + 1;
    // Scale U by the highest airspeed for conditioning.
    let u_s = points
        .iter()
        .fold(0.0_f64, |a, p| a.max(p.airspeed_mps.abs()));
    let mut normal = DMatrix::<f64>::zeros(n_par, n_par);
    let mut rhs = DMatrix::<f64>::zeros(n_par, 1);
    for p in points {
        let x = p.airspeed_mps / u_s;
        let w = 1.0 / (p.damping_ratio_sigma * p.damping_ratio_sigma);
        let row: Vec<f64> = (0..n_par).map(|j| x.powi(j as i32)).collect();
        for i in 0..n_par {
            rhs[(i, 0)] += w * row[i] * p.damping_ratio;
            for j in 0..n_par {
                normal[(i, j)] += w * row[i] * row[j];
            }
        }
    }
    let inv = normal.try_inverse().ok_or(TrendError::Singular)?;
    let c = &inv * rhs;
    let coefficients: Vec<f64> = (0..n_par).map(|j| c[(j, 0)] / u_s.powi(j as i32)).collect();
    let covariance: Vec<Vec<f64>> = (0..n_par)
        .map(|i| {
            (0..n_par)
                .map(|j| inv[(i, j)] / (u_s.powi(i as i32) * u_s.powi(j as i32)))
                .collect()
        })
        .collect();
    let u_last = points.iter().fold(f64::MIN, |a, p| a.max(p.airspeed_mps));
    let roots: Vec<f64> = match degree {
        1 if coefficients[1] != 0.0 => vec![-coefficients[0] / coefficients[1]],
        2 => {
            let (c0, c1, c2) = (coefficients[0], coefficients[1], coefficients[2]);
            let disc = c1 * c1 - 4.0 * c2 * c0;
            if c2 == 0.0 {
                if c1 != 0.0 { vec![-c0 / c1] } else { vec![] }
            } else if disc >= 0.0 {
                let t = -0.5 * (c1 + c1.signum() * disc.sqrt());
                if t != 0.0 {
                    vec![t / c2, c0 / t]
                } else {
                    vec![0.0]
                }
            } else {
                vec![]
            }
        }
        _ => vec![],
    };
    let value_at_last: f64 = coefficients
        .iter()
        .enumerate()
        .map(|(j, c)| c * u_last.powi(j as i32))
        .sum();
    let crossing = if value_at_last <= 0.0 {
        None
    } else {
        roots
            .into_iter()
            .filter(|&r| r > u_last && r <= limit_mps)
            .min_by(f64::total_cmp)
    };
    let no_crossing_reason = crossing.is_none().then(|| {
        if value_at_last <= 0.0 {
            format!("the fitted damping is already non-positive at {u_last:.1} m/s")
        } else {
            format!("no zero damping predicted below {limit_mps:.1} m/s: the fitted damping stays positive there")
        }
    });
    Ok(TrendFit {
        coefficients,
        covariance,
        zero_damping_speed_mps: crossing,
        no_crossing_reason,
    })
}

/// Fits zeta(U) over the highest-airspeed points and extrapolates it to zero.
pub fn damping_trend(
    points: &[DampingPoint],
    options: &TrendOptions,
) -> Result<DampingTrend, TrendError> {
    for (index, p) in points.iter().enumerate() {
        let reason = if !(p.airspeed_mps.is_finite() && p.airspeed_mps > 0.0) {
            Some(format!(
                "airspeed {} m/s; expected a positive finite value",
                p.airspeed_mps
            ))
        } else if !p.damping_ratio.is_finite() {
            Some(format!(
                "damping ratio {}; expected a finite value",
                p.damping_ratio
            ))
        } else if !(p.damping_ratio_sigma.is_finite() && p.damping_ratio_sigma > 0.0) {
            Some(format!(
                "damping ratio sigma {}; expected a positive finite value",
                p.damping_ratio_sigma
            ))
        } else {
            None
        };
        if let Some(reason) = reason {
            return Err(TrendError::BadPoint { index, reason });
        }
    }
    let needed = 2;
    if points.len() < needed || options.last_n < needed {
        return Err(TrendError::TooFewPoints {
            points: points.len().min(options.last_n),
            needed,
        });
    }
    let mut sorted = points.to_vec();
    sorted.sort_by(|a, b| a.airspeed_mps.total_cmp(&b.airspeed_mps));
    let used = &sorted[sorted.len().saturating_sub(options.last_n)..];
    let u_last = used[used.len() - 1].airspeed_mps;
    let limit = u_last * options.max_extrapolation_factor.max(1.0);
    let linear = poly_fit(used, 1, limit)?;
    let quadratic = if options.quadratic && used.len() >= 3 {
        Some(poly_fit(used, 2, limit)?)
    } else {
        None
    };
    // A hump: the largest damping is at an interior step and the last step is clearly
    // (2 sigma combined) below it.
    let (i_max, p_max) = sorted
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.damping_ratio.total_cmp(&b.1.damping_ratio))
        .map(|(i, p)| (i, *p))
        .ok_or(TrendError::TooFewPoints { points: 0, needed })?;
    let last = sorted[sorted.len() - 1];
    let drop = p_max.damping_ratio - last.damping_ratio;
    let sigma = (p_max.damping_ratio_sigma.powi(2) + last.damping_ratio_sigma.powi(2)).sqrt();
    let hump_warning = (i_max + 1 < sorted.len() && i_max > 0 && drop > 2.0 * sigma).then(|| {
        format!(
            "hump mode: the damping ratio rose to {:.4} at {:.1} m/s and fell to {:.4} at {:.1} m/s; {}",
            p_max.damping_ratio, p_max.airspeed_mps, last.damping_ratio, last.airspeed_mps, DAMPING_EXTRAPOLATION_CAVEAT
        )
    });
    Ok(DampingTrend {
        linear,
        quadratic,
        points_used: used.len(),
        hump_warning,
        caveat: DAMPING_EXTRAPOLATION_CAVEAT.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(data: &[(f64, f64)]) -> Vec<DampingPoint> {
        data.iter()
            .map(|&(u, z)| DampingPoint {
                airspeed_mps: u,
                damping_ratio: z,
                damping_ratio_sigma: 0.001,
            })
            .collect()
    }

    #[test]
    fn torsion_hump_mode_is_flagged_and_extrapolated() {
        // The model's torsion-like mode, 5-38 m/s.
        let p = pts(&[
            (5.0, 0.0081),
            (14.0, 0.0112),
            (20.0, 0.0145),
            (26.0, 0.0162),
            (32.0, 0.0121),
            (35.0, 0.0072),
            (38.0, 0.0016),
        ]);
        let t = damping_trend(&p, &TrendOptions::default()).expect("valid points");
        assert!(t.hump_warning.is_some());
        let u_lin = t
            .linear
            .zero_damping_speed_mps
            .expect("falling branch crosses");
        assert!(u_lin > 38.0 && u_lin < 41.0, "{u_lin}");
        let u_quad = t
            .quadratic
            .as_ref()
            .and_then(|q| q.zero_damping_speed_mps)
            .expect("quadratic crosses");
        assert!(u_quad > 38.0 && u_quad < 41.0, "{u_quad}");
    }

    #[test]
    fn rising_branch_predicts_no_flutter() {
        let p = pts(&[
            (5.0, 0.0081),
            (14.0, 0.0112),
            (20.0, 0.0145),
            (26.0, 0.0162),
        ]);
        let t = damping_trend(
            &p,
            &TrendOptions {
                quadratic: false,
                ..TrendOptions::default()
            },
        )
        .expect("valid points");
        assert!(t.linear.zero_damping_speed_mps.is_none());
        assert!(t.linear.no_crossing_reason.is_some());
        assert!(t.hump_warning.is_none());
    }

    #[test]
    fn malformed_points_are_errors() {
        assert!(matches!(
            damping_trend(&pts(&[(5.0, 0.01)]), &TrendOptions::default()),
            Err(TrendError::TooFewPoints { .. })
        ));
        assert!(matches!(
            damping_trend(
                &pts(&[(5.0, 0.01), (f64::NAN, 0.01)]),
                &TrendOptions::default()
            ),
            Err(TrendError::BadPoint { index: 1, .. })
        ));
        assert!(matches!(
            damping_trend(&pts(&[(5.0, 0.01), (5.0, 0.02)]), &TrendOptions::default()),
            Err(TrendError::Singular)
        ));
    }
}
