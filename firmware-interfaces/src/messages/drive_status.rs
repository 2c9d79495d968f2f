//! DRIVE_STATUS: drive → controller, answering every SYNC.
//!
//! Speed and angle are latched at SYNC reception, so the controller sees the
//! cylinder at the same instant the DAQ sampled the structure.
//!
//! Layout (Intel): bytes 0-1 actual speed i16; bytes 2-3 cylinder angle u16;
//! byte 4 drive state; byte 5 bits 0-3 fault bits, 4-7 reserved; byte 6
//! command counter acknowledged; byte 7 SYNC counter echo.

use core::f64::consts::TAU;

use crate::error::{DecodeError, EncodeError};
use crate::ids::id;
use crate::messages::SignalVisitor;
use crate::raw::RawFrame;
use crate::signal::SignalDef;
use crate::table::{MessageDef, Timing};

pub mod signals {
    use crate::signal::SignalDef;

    /// Signed although the cylinder turns one way: the encoder-derived
    /// estimate dithers around zero at standstill and must not wrap.
    pub const SPEED: SignalDef = SignalDef {
        name: "speed",
        start_bit: 0,
        bit_len: 16,
        little_endian: true,
        signed: true,
        factor: 0.002,
        offset: 0.0,
        min: -65.536,
        max: 65.534,
        unit: "rev/s",
    };
    /// One turn is 65536 counts; the value wraps naturally.
    pub const CYLINDER_ANGLE: SignalDef = SignalDef {
        name: "cylinder_angle",
        start_bit: 16,
        bit_len: 16,
        little_endian: true,
        signed: false,
        factor: core::f64::consts::TAU / 65536.0,
        offset: 0.0,
        min: 0.0,
        max: core::f64::consts::TAU * 65535.0 / 65536.0,
        unit: "rad",
    };
    pub const DRIVE_STATE: SignalDef = SignalDef::uint("drive_state", 32, 8, 4.0);
    pub const FAULT_OVERSPEED: SignalDef = SignalDef::flag("fault_overspeed", 40);
    pub const FAULT_OVERCURRENT: SignalDef = SignalDef::flag("fault_overcurrent", 41);
    /// Latched: cleared only by a rising edge of `enable`.
    pub const FAULT_HEARTBEAT_LOST: SignalDef = SignalDef::flag("fault_heartbeat_lost", 42);
    pub const FAULT_ENCODER: SignalDef = SignalDef::flag("fault_encoder", 43);
    pub const COMMAND_COUNTER_ACK: SignalDef = SignalDef::uint("command_counter_ack", 48, 8, 255.0);
    pub const SYNC_COUNTER: SignalDef = SignalDef::uint("sync_counter", 56, 8, 255.0);
}

use signals as s;

pub const SIGNALS: &[SignalDef] = &[
    s::SPEED,
    s::CYLINDER_ANGLE,
    s::DRIVE_STATE,
    s::FAULT_OVERSPEED,
    s::FAULT_OVERCURRENT,
    s::FAULT_HEARTBEAT_LOST,
    s::FAULT_ENCODER,
    s::COMMAND_COUNTER_ACK,
    s::SYNC_COUNTER,
];

pub const DEF: MessageDef = MessageDef {
    name: "DRIVE_STATUS",
    id: id::DRIVE_STATUS,
    dlc: 8,
    transmitter: "DRIVE",
    timing: Timing::EverySync,
    signals: SIGNALS,
};

/// Drive state machine, as reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum DriveState {
    #[default]
    Disabled = 0,
    /// Powered, holding zero speed, waiting for `enable`.
    Ready = 1,
    Running = 2,
    /// Quick-stop ramp in progress.
    Stopping = 3,
    /// At least one fault bit set; needs an `enable` edge after it clears.
    Fault = 4,
}

impl DriveState {
    pub const ALL: [DriveState; 5] = [
        Self::Disabled,
        Self::Ready,
        Self::Running,
        Self::Stopping,
        Self::Fault,
    ];

    #[must_use]
    pub const fn from_u8(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::Disabled),
            1 => Some(Self::Ready),
            2 => Some(Self::Running),
            3 => Some(Self::Stopping),
            4 => Some(Self::Fault),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DriveFaults {
    pub overspeed: bool,
    pub overcurrent: bool,
    pub heartbeat_lost: bool,
    pub encoder: bool,
}

impl DriveFaults {
    #[must_use]
    pub const fn any(self) -> bool {
        self.overspeed || self.overcurrent || self.heartbeat_lost || self.encoder
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveStatus {
    pub speed_rev_per_s: f64,
    /// In [0, 2π), latched at SYNC.
    pub cylinder_angle_rad: f64,
    pub state: DriveState,
    pub faults: DriveFaults,
    /// `command_counter` of the command currently in force.
    pub command_counter_ack: u8,
    pub sync_counter: u8,
}

impl DriveStatus {
    pub fn encode(&self) -> Result<RawFrame, EncodeError> {
        let mut d = [0u8; 8];
        s::SPEED.write_physical(&mut d, self.speed_rev_per_s)?;
        s::CYLINDER_ANGLE.write_raw(&mut d, angle_counts(self.cylinder_angle_rad)?);
        s::DRIVE_STATE.write_raw(&mut d, i64::from(self.state as u8));
        s::FAULT_OVERSPEED.write_bool(&mut d, self.faults.overspeed);
        s::FAULT_OVERCURRENT.write_bool(&mut d, self.faults.overcurrent);
        s::FAULT_HEARTBEAT_LOST.write_bool(&mut d, self.faults.heartbeat_lost);
        s::FAULT_ENCODER.write_bool(&mut d, self.faults.encoder);
        s::COMMAND_COUNTER_ACK.write_raw(&mut d, i64::from(self.command_counter_ack));
        s::SYNC_COUNTER.write_raw(&mut d, i64::from(self.sync_counter));
        Ok(DEF.frame(d))
    }

    pub fn decode(frame: &RawFrame) -> Result<Self, DecodeError> {
        let d = DEF.accept(frame)?;
        let state_raw = s::DRIVE_STATE.read_u8(d);
        let state = DriveState::from_u8(state_raw)
            .ok_or_else(|| DEF.invalid(&s::DRIVE_STATE, i64::from(state_raw)))?;
        Ok(Self {
            speed_rev_per_s: s::SPEED.read_physical(d),
            cylinder_angle_rad: s::CYLINDER_ANGLE.read_physical(d),
            state,
            faults: DriveFaults {
                overspeed: s::FAULT_OVERSPEED.read_bool(d),
                overcurrent: s::FAULT_OVERCURRENT.read_bool(d),
                heartbeat_lost: s::FAULT_HEARTBEAT_LOST.read_bool(d),
                encoder: s::FAULT_ENCODER.read_bool(d),
            },
            command_counter_ack: s::COMMAND_COUNTER_ACK.read_u8(d),
            sync_counter: s::SYNC_COUNTER.read_u8(d),
        })
    }

    pub fn visit_signals(&self, f: SignalVisitor<'_>) {
        let flag = |b: bool| f64::from(u8::from(b));
        f(&s::SPEED, self.speed_rev_per_s);
        f(&s::CYLINDER_ANGLE, self.cylinder_angle_rad);
        f(&s::DRIVE_STATE, f64::from(self.state as u8));
        f(&s::FAULT_OVERSPEED, flag(self.faults.overspeed));
        f(&s::FAULT_OVERCURRENT, flag(self.faults.overcurrent));
        f(&s::FAULT_HEARTBEAT_LOST, flag(self.faults.heartbeat_lost));
        f(&s::FAULT_ENCODER, flag(self.faults.encoder));
        f(&s::COMMAND_COUNTER_ACK, f64::from(self.command_counter_ack));
        f(&s::SYNC_COUNTER, f64::from(self.sync_counter));
    }
}

/// Angles within half a count below 2π are the same position as 0, so they
/// encode as 0 rather than being rejected; anything outside [0, 2π) is an
/// error because the caller has forgotten to normalise.
fn angle_counts(angle_rad: f64) -> Result<i64, EncodeError> {
    let sig = &s::CYLINDER_ANGLE;
    if angle_rad.is_finite() && angle_rad >= TAU - sig.factor / 2.0 && angle_rad < TAU {
        return Ok(0);
    }
    sig.physical_to_raw(angle_rad).map_err(|e| match e {
        EncodeError::OutOfRange { signal, value, .. } => EncodeError::OutOfRange {
            signal,
            value,
            min: 0.0,
            max: TAU,
        },
        other => other,
    })
}
