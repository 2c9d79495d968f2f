//! gustrig-session: one test-plan run, end to end. Wires a backend (today: the in-process
//! virtual rig on the virtual bus), the pure control step, the predictor and the MCAP logger,
//! and collects the per-point results. The binary and the simulation tests share it.

pub mod blocks;
pub mod clearance_live;
pub mod end_watch;
mod error;
pub mod event_log;
pub mod flutter_model;
pub mod live;
pub mod live_tracker;
pub mod loop_clock;
pub mod prediction_record;
pub mod preflight;
pub mod realtime_runner;
pub mod results;
pub mod rt_knobs;
pub mod session_file;
mod shell;
pub mod virtual_runner;
pub mod wall_clock;

pub use error::SessionError;

/// Session metadata key of the model's numerics identity (`gustrig_model::numerics_identity`)
/// that wrote the predictions: replay compares predictions bit for bit only under the same.
pub const MODEL_NUMERICS_KEY: &str = "model_numerics";
/// Session metadata key saying when the predictor took each tick's samples; value
/// [`PREDICTOR_TIME_SYNC`]: at the time of the tick's SYNC frame in `/can/tx` (real-clock
/// runs). Without it, at tick × period.
pub const PREDICTOR_TIME_KEY: &str = "predictor_sample_time";
pub const PREDICTOR_TIME_SYNC: &str = "sync_tx";
pub use realtime_runner::{Lateness, RealtimeSpec, run_realtime};
pub use results::{PointResult, Results};
pub use session_file::{
    ReadError, SessionItem, Unpacker, read_session, read_session_records, unpack_session,
    visit_session_items,
};
pub use shell::StatusObserver;
pub use virtual_runner::{
    Outcome, RunSpec, TickObserver, max_rig_time_s, predictor_for, run_virtual,
};

/// The source revision this build was made from (`git rev-parse`, "-modified" when the work
/// tree had uncommitted changes), or "unknown" outside a git checkout.
pub const GIT_HASH: &str = match option_env!("GUSTRIG_GIT_HASH") {
    Some(h) => h,
    None => "unknown",
};
