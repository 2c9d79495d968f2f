//! The live flutter clearance's answer to one recorded airspeed step, as the control step
//! takes it. The analysis (identification, margin fit, step rule) runs beside the loop; the
//! step only checks that a verdict is for the step it waits at and inside the schedule, so a
//! late, stale or corrupt verdict can never move the tunnel. Replay feeds the logged verdicts
//! back at their ticks.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "verdict")]
pub enum ClearanceVerdict {
    /// The step is cleared: go on to `next_airspeed_mps`.
    Step { step: u32, next_airspeed_mps: f64 },
    /// The measured and model flutter estimates disagree: hold at the current speed, the
    /// operator decides (resume: take the step; abort: trip).
    Ask { step: u32, next_airspeed_mps: f64 },
    /// The clearance ends here; the plan goes on with its next point.
    Stop { step: u32, reason: ClearanceStop },
    /// The step's measured damping is below `safety.min_damping_ratio`.
    Trip { step: u32 },
}

impl ClearanceVerdict {
    pub fn step(&self) -> u32 {
        match self {
            ClearanceVerdict::Step { step, .. }
            | ClearanceVerdict::Ask { step, .. }
            | ClearanceVerdict::Stop { step, .. }
            | ClearanceVerdict::Trip { step } => *step,
        }
    }
}

/// Why a clearance ended without a trip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ClearanceStop {
    /// The next step would exceed the flutter estimate's lower bound / `clearance_margin`.
    MarginRule,
    /// The schedule's `max_airspeed_mps` was cleared.
    MaxAirspeed,
    /// The step could not be identified: without a measured margin no step is taken.
    NoIdentification,
    /// The verdict asked for a speed outside the schedule (below the current step, above the
    /// ceiling, or not finite): refused, and the clearance ends.
    InvalidVerdict,
}

impl ClearanceStop {
    pub fn describe(&self) -> &'static str {
        match self {
            ClearanceStop::MarginRule => {
                "the next step would pass the flutter estimate's lower bound / clearance margin"
            }
            ClearanceStop::MaxAirspeed => "the schedule's maximum airspeed is cleared",
            ClearanceStop::NoIdentification => {
                "the step could not be identified, so no further step is cleared"
            }
            ClearanceStop::InvalidVerdict => {
                "the analysis asked for an airspeed outside the schedule; refused"
            }
        }
    }
}
