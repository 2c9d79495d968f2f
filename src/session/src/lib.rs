//! gustrig-session: one test-plan run, end to end. Wires a backend (today: the in-process
//! virtual rig on the virtual bus), the pure control step, the predictor and the MCAP logger,
//! and collects the per-point results. The binary and the simulation tests share it.

mod error;
pub mod results;
pub mod virtual_runner;

pub use error::SessionError;
pub use results::{PointResult, Results};
pub use virtual_runner::{Outcome, RunSpec, TickObserver, predictor_for, run_virtual};
