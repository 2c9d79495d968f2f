//! DRIVE_COMMAND: controller → rotating-slotted-cylinder drive, once per tick
//! after the control law has run.
//!
//! The drive latches the frame on reception and applies it at the next SYNC
//! (CANopen synchronous RPDO semantics), so the command-to-motion latency is
//! one tick regardless of where in the period the frame arrived.
//!
//! Layout (Intel): byte 0 bit 0 enable, bit 1 quick stop, bits 2-7
//! reserved; bytes 1-2 speed setpoint u16; byte 3 command counter.

use crate::error::{DecodeError, EncodeError};
use crate::ids::id;
use crate::messages::SignalVisitor;
use crate::raw::RawFrame;
use crate::signal::SignalDef;
use crate::table::{MessageDef, Timing};

pub mod signals {
    use crate::signal::SignalDef;

    /// Level-triggered; a rising edge is also what clears a latched
    /// heartbeat-lost fault.
    pub const ENABLE: SignalDef = SignalDef::flag("enable", 0);
    /// Overrides `enable`: decelerate on the quick-stop ramp and disable.
    pub const QUICK_STOP: SignalDef = SignalDef::flag("quick_stop", 1);
    /// The cylinder turns one way only, hence unsigned: 0..65.535 rev/s.
    pub const SPEED_SETPOINT: SignalDef = SignalDef {
        name: "speed_setpoint",
        start_bit: 8,
        bit_len: 16,
        little_endian: true,
        signed: false,
        factor: 0.001,
        offset: 0.0,
        min: 0.0,
        max: 65.535,
        unit: "rev/s",
    };
    /// Incremented by the controller on every frame; echoed by the drive so
    /// the controller can see which command is in force.
    pub const COMMAND_COUNTER: SignalDef = SignalDef::uint("command_counter", 24, 8, 255.0);
}

use signals as s;

pub const SIGNALS: &[SignalDef] = &[
    s::ENABLE,
    s::QUICK_STOP,
    s::SPEED_SETPOINT,
    s::COMMAND_COUNTER,
];

pub const DEF: MessageDef = MessageDef {
    name: "DRIVE_COMMAND",
    id: id::DRIVE_COMMAND,
    dlc: 4,
    transmitter: "CONTROLLER",
    timing: Timing::EverySync,
    signals: SIGNALS,
};

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveCommand {
    pub enable: bool,
    pub quick_stop: bool,
    pub speed_setpoint_rev_per_s: f64,
    pub command_counter: u8,
}

impl DriveCommand {
    pub fn encode(&self) -> Result<RawFrame, EncodeError> {
        let mut d = [0u8; 8];
        s::ENABLE.write_bool(&mut d, self.enable);
        s::QUICK_STOP.write_bool(&mut d, self.quick_stop);
        s::SPEED_SETPOINT.write_physical(&mut d, self.speed_setpoint_rev_per_s)?;
        s::COMMAND_COUNTER.write_raw(&mut d, i64::from(self.command_counter));
        Ok(DEF.frame(d))
    }

    pub fn decode(frame: &RawFrame) -> Result<Self, DecodeError> {
        let d = DEF.accept(frame)?;
        Ok(Self {
            enable: s::ENABLE.read_bool(d),
            quick_stop: s::QUICK_STOP.read_bool(d),
            speed_setpoint_rev_per_s: s::SPEED_SETPOINT.read_physical(d),
            command_counter: s::COMMAND_COUNTER.read_u8(d),
        })
    }

    pub fn visit_signals(&self, f: SignalVisitor<'_>) {
        f(&s::ENABLE, f64::from(u8::from(self.enable)));
        f(&s::QUICK_STOP, f64::from(u8::from(self.quick_stop)));
        f(&s::SPEED_SETPOINT, self.speed_setpoint_rev_per_s);
        f(&s::COMMAND_COUNTER, f64::from(self.command_counter));
    }
}
