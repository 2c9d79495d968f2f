//! The controller: test plans, the pure control step and its supervisor.

pub mod clearance;
pub mod plan;
pub mod record;
pub mod step;

pub use clearance::{ClearanceStop, ClearanceVerdict};
pub use plan::{PlanError, TestPlan};
pub use record::{
    CHANNELS, Event, N_CHANNELS, Phase, PreArmFailure, SupervisorState, TickRecord, Trip,
};
pub use step::{
    ControlLimits, Controller, OperatorCommand, STEP_REVISION, TICK_NS, TickInputs, TickOutputs,
};
