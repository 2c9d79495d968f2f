#![forbid(unsafe_code)]
//! gustrig-simrig: the virtual rig.
//!
//! Simulated DAQ, RSC drive and tunnel air-data nodes that speak the real CAN
//! frames of `gustrig-frames` and behave as `firmware-interfaces/README.md`
//! specifies, around a truth aeroelastic plant (`gustrig-model` with the
//! config's `[truth]` parameters) driven by the gust the simulated cylinder
//! actually makes. Faults come from a TOML schedule.
//!
//! In process, everything runs on the virtual clock the caller advances, so a
//! seed and a schedule fully determine the frame log. [`run_realtime`] runs
//! the same rig paced by the monotonic clock over the iceoryx2 bus.

mod daq;
mod drive;
mod error;
mod faults;
mod filter;
mod nmt;
mod plant;
mod port;
mod realtime;
mod rig;
mod tunnel;

pub use drive::DriveParams;
pub use error::{FaultError, SimError};
pub use faults::{FaultEntry, FaultKind, FaultSchedule, FaultTarget, RigNode};
pub use realtime::{RealtimeReport, run_realtime, run_realtime_with};
pub use rig::{NodeTiming, SimOptions, TruthSnapshot, VirtualRig};
