//! The airspeed step rule: how far the next step may go given the flutter estimate.
//!
//! The clearance limit is `estimate_lower_mps / clearance_margin` (e.g. 1.15 for the usual
//! 15 % flutter margin on airspeed). Steps are fixed while far from it and shrink to half
//! the remaining distance as it approaches, so that each step adds a margin point where the
//! extrapolation is most sensitive, but never below a minimum step (below which the step
//! adds no information over the identification's scatter): then the rule holds.

use serde::{Deserialize, Serialize};

/// Whether a proposed airspeed is inside the clearance limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct StepDecision {
    /// The step may be taken.
    pub allowed: bool,
    /// `estimate_lower_mps / clearance_margin`, when there is an estimate (m/s).
    pub speed_limit_mps: Option<f64>,
    /// Why, in a sentence.
    pub reason: String,
}

/// Decides whether `next_airspeed_mps` is allowed: it must not exceed the lower bound of
/// the flutter speed estimate divided by `clearance_margin` (a factor >= 1). With no
/// estimate (no flutter predicted in range) the step is allowed and the reason says so.
pub fn next_step_allowed(
    next_airspeed_mps: f64,
    clearance_margin: f64,
    estimate_lower_mps: Option<f64>,
) -> StepDecision {
    if !(next_airspeed_mps.is_finite() && clearance_margin.is_finite() && clearance_margin >= 1.0) {
        return StepDecision {
            allowed: false,
            speed_limit_mps: None,
            reason: format!(
                "next airspeed {next_airspeed_mps} m/s or clearance margin {clearance_margin} is invalid; expected a finite airspeed and a margin factor >= 1"
            ),
        };
    }
    match estimate_lower_mps {
        None => StepDecision {
            allowed: true,
            speed_limit_mps: None,
            reason: "no flutter speed is predicted in the extrapolation range; the step is limited only by the schedule".into(),
        },
        Some(lower) if !lower.is_finite() || lower <= 0.0 => StepDecision {
            allowed: false,
            speed_limit_mps: None,
            reason: format!("the flutter speed lower bound {lower} m/s is not a positive finite speed; expected a usable estimate"),
        },
        Some(lower) => {
            let limit = lower / clearance_margin;
            let allowed = next_airspeed_mps <= limit;
            StepDecision {
                allowed,
                speed_limit_mps: Some(limit),
                reason: if allowed {
                    format!(
                        "{next_airspeed_mps:.2} m/s is within the clearance limit {limit:.2} m/s (lower bound {lower:.2} m/s / {clearance_margin})"
                    )
                } else {
                    format!(
                        "{next_airspeed_mps:.2} m/s exceeds the clearance limit {limit:.2} m/s (lower bound {lower:.2} m/s / {clearance_margin})"
                    )
                },
            }
        }
    }
}

/// Parameters of [`shrink_step`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct StepRule {
    /// Step while the margin is comfortable (m/s).
    pub nominal_step_mps: f64,
    /// Smallest step worth taking (m/s).
    pub min_step_mps: f64,
    /// Clearance factor on the lower bound (>= 1; 1.15 = 15 %).
    pub clearance_margin: f64,
}

impl Default for StepRule {
    fn default() -> Self {
        Self {
            nominal_step_mps: 3.0,
            min_step_mps: 0.5,
            clearance_margin: 1.15,
        }
    }
}

/// The proposed next airspeed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct StepProposal {
    /// Next airspeed (m/s); equal to the current one when holding.
    pub next_airspeed_mps: f64,
    /// Step (m/s); 0 when holding.
    pub step_mps: f64,
    /// The rule says stop stepping up.
    pub hold: bool,
    /// Why, in a sentence.
    pub reason: String,
}

/// Proposes the next airspeed: the nominal step, or half the distance to the clearance
/// limit when that is smaller, never below `min_step_mps`; holds when even the minimum
/// step would cross the limit.
pub fn shrink_step(
    current_airspeed_mps: f64,
    estimate_lower_mps: Option<f64>,
    rule: &StepRule,
) -> StepProposal {
    let hold = |reason: String| StepProposal {
        next_airspeed_mps: current_airspeed_mps,
        step_mps: 0.0,
        hold: true,
        reason,
    };
    if !(current_airspeed_mps.is_finite()
        && rule.nominal_step_mps.is_finite()
        && rule.min_step_mps > 0.0
        && rule.nominal_step_mps >= rule.min_step_mps
        && rule.clearance_margin >= 1.0)
    {
        return hold(format!(
            "invalid step rule or airspeed ({current_airspeed_mps} m/s, {rule:?}); expected a finite airspeed, 0 < min step <= nominal step and a margin factor >= 1"
        ));
    }
    let Some(lower) = estimate_lower_mps.filter(|l| l.is_finite() && *l > 0.0) else {
        if estimate_lower_mps.is_some() {
            return hold("the flutter speed lower bound is not a positive finite speed; hold until a usable estimate".into());
        }
        return StepProposal {
            next_airspeed_mps: current_airspeed_mps + rule.nominal_step_mps,
            step_mps: rule.nominal_step_mps,
            hold: false,
            reason: "no flutter predicted in range: nominal step".into(),
        };
    };
    let limit = lower / rule.clearance_margin;
    let distance = limit - current_airspeed_mps;
    if distance < rule.min_step_mps {
        return hold(format!(
            "the clearance limit {limit:.2} m/s is within the minimum step {:.2} m/s of {current_airspeed_mps:.2} m/s: hold",
            rule.min_step_mps
        ));
    }
    let step = (0.5 * distance).clamp(rule.min_step_mps, rule.nominal_step_mps);
    StepProposal {
        next_airspeed_mps: current_airspeed_mps + step,
        step_mps: step,
        hold: false,
        reason: if step < rule.nominal_step_mps {
            format!(
                "step shrunk to {step:.2} m/s: half the {distance:.2} m/s left to the clearance limit {limit:.2} m/s"
            )
        } else {
            format!("nominal step: {distance:.2} m/s left to the clearance limit {limit:.2} m/s")
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decision_against_limit() {
        assert!(next_step_allowed(30.0, 1.15, Some(40.0)).allowed);
        assert!(!next_step_allowed(35.0, 1.15, Some(40.0)).allowed);
        assert!(next_step_allowed(35.0, 1.15, None).allowed);
        assert!(!next_step_allowed(35.0, 0.9, Some(40.0)).allowed);
        assert!(!next_step_allowed(f64::NAN, 1.15, Some(40.0)).allowed);
    }

    #[test]
    fn steps_shrink_towards_the_limit_and_hold() {
        let rule = StepRule::default();
        let far = shrink_step(10.0, Some(46.0), &rule);
        assert_eq!(far.step_mps, 3.0);
        // Limit 40 m/s: 4 m/s left, step 2.
        let near = shrink_step(36.0, Some(46.0), &rule);
        assert!((near.step_mps - 2.0).abs() < 1e-12);
        let nearer = shrink_step(39.2, Some(46.0), &rule);
        assert!((nearer.step_mps - 0.5).abs() < 1e-12);
        let at = shrink_step(39.8, Some(46.0), &rule);
        assert!(at.hold);
        assert_eq!(at.next_airspeed_mps, 39.8);
        assert!(!shrink_step(39.8, None, &rule).hold);
    }
}
