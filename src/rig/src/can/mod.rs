//! CAN backends behind one lifecycle trait.

mod backend;
pub mod candump;
mod candump_backend;
mod clock;
mod error;
#[cfg(feature = "ipc")]
pub mod ipc_bus;
mod prng;
#[cfg(feature = "socketcan")]
pub mod socketcan_backend;
pub mod virtual_bus;

pub use backend::{
    BackendState, BusEvent, BusState, CanBackend, ControllerProblem, EVENT_QUEUE_CAPACITY,
    EventQueue, TimestampedFrame,
};
pub use candump_backend::{CandumpPlayback, CandumpRecorder};
pub use clock::{Clock, MonotonicClock};
pub use error::CanError;
pub use prng::SplitMix64;
