//! The controller: test plans, the pure control step and its supervisor.

pub mod plan;
pub mod record;
pub mod step;

pub use plan::{PlanError, TestPlan};
pub use record::{CHANNELS, Event, N_CHANNELS, Phase, SupervisorState, TickRecord, Trip};
pub use step::{ControlLimits, Controller, OperatorCommand, TICK_NS, TickInputs, TickOutputs};
