#![forbid(unsafe_code)]
//! gustrig-control: the controller without a bus.
//!
//! Test plans, the pure control step and its supervisor, the per-tick records and the
//! predictor that runs beside the loop. It depends on the frames, the model and serde only:
//! the CAN backends (`gustrig-rig`), the virtual rig, node firmware or a property test drive
//! the same step through [`TickInputs`] and [`TickOutputs`] without a CAN stack.

pub mod clearance;
pub mod plan;
pub mod predictor;
pub mod probe;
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
