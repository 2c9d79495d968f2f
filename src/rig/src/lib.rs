#![forbid(unsafe_code)]
//! gustrig-rig: the rig's I/O side.
//!
//! Every bus the controller can talk to (SocketCAN hardware, the in-process
//! deterministic virtual bus, the cross-process iceoryx2 bus, candump replay)
//! implements one trait, [`can::CanBackend`], so the pure control step never
//! knows which one it runs against.

pub mod can;

pub use can::{
    BackendState, BusEvent, BusState, CanBackend, CanError, ControllerProblem, TimestampedFrame,
};
