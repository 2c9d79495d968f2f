#![forbid(unsafe_code)]
#![no_std]
//! gustrig-frames: the rig's CAN protocol.
//!
//! `gustrig.dbc` next to this crate is the source of truth; [`MESSAGES`]
//! mirrors it and the tests hold the two (and `include/gustrig_can.h`) in
//! step. Every message has a typed struct with physical values in SI units,
//! `encode` (errors instead of wrapping out-of-range values) and `decode`;
//! [`Frame`] dispatches on the id.
//!
//! No `std`, no allocation, no `unsafe`: the same code runs in the
//! controller, the virtual rig and, if wanted, node firmware.

#[cfg(test)]
extern crate std;

pub mod bus;
pub mod busload;
pub mod error;
pub mod frame;
pub mod hex;
pub mod ids;
pub mod messages;
pub mod raw;
pub mod signal;
pub mod table;
pub mod timing;

pub use bus::{BusEvent, BusState, ControllerProblem};
pub use error::{DecodeError, EncodeError, RawFrameError};
pub use frame::Frame;
pub use ids::{NodeId, id, node};
pub use messages::daq::ChannelStatus;
pub use messages::daq_sample_a::DaqSampleA;
pub use messages::daq_sample_b::DaqSampleB;
pub use messages::drive_command::DriveCommand;
pub use messages::drive_status::{DriveFaults, DriveState, DriveStatus};
pub use messages::emergency_stop::{EmergencyStop, StopReason};
pub use messages::heartbeat::{Heartbeat, NmtState};
pub use messages::sync::SyncTick;
pub use messages::tunnel_setpoint::TunnelSetpoint;
pub use messages::tunnel_status::TunnelStatus;
pub use raw::RawFrame;
pub use signal::SignalDef;
pub use table::{MESSAGES, MessageDef, Timing, message_by_id, message_by_name};
