//! EMERGENCY_STOP: any node → all, on the highest-priority id.
//!
//! Receivers must stop on *any* frame with this id, even one that fails to
//! decode: a corrupted stop request is still a stop request. The decoder
//! therefore accepts every reason code (unknown ones as `Other`) and only
//! rejects a wrong length, which callers should treat as a stop as well
//! (`DecodeError::id()` tells them it was this id).

use crate::error::{DecodeError, EncodeError};
use crate::ids::id;
use crate::messages::SignalVisitor;
use crate::raw::RawFrame;
use crate::signal::SignalDef;
use crate::table::{MessageDef, Timing};
use crate::timing::EMERGENCY_STOP_REPEAT_MS;

pub mod signals {
    use crate::signal::SignalDef;

    /// Node id of the sender (see `ids::node`); unknown ids are kept as-is.
    pub const SOURCE_NODE: SignalDef = SignalDef::uint("source_node", 0, 8, 255.0);
    pub const REASON: SignalDef = SignalDef::uint("reason", 8, 8, 255.0);
}

pub const SIGNALS: &[SignalDef] = &[signals::SOURCE_NODE, signals::REASON];

pub const DEF: MessageDef = MessageDef {
    name: "EMERGENCY_STOP",
    id: id::EMERGENCY_STOP,
    dlc: 2,
    transmitter: "Vector__XXX",
    timing: Timing::Event {
        min_interval_ms: EMERGENCY_STOP_REPEAT_MS as u16,
    },
    signals: SIGNALS,
};

/// Why the stop was requested.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    Unspecified,
    /// Hardware stop button on the rig or in the control room.
    OperatorButton,
    /// A structural reading exceeded its limit (displacement, acceleration).
    StructuralLimit,
    DriveFault,
    /// A node lost a heartbeat it depends on.
    HeartbeatLost,
    SensorFault,
    TunnelFault,
    /// A code this build does not know; still a stop.
    Other(u8),
}

impl StopReason {
    #[must_use]
    pub const fn from_u8(raw: u8) -> Self {
        match raw {
            0 => Self::Unspecified,
            1 => Self::OperatorButton,
            2 => Self::StructuralLimit,
            3 => Self::DriveFault,
            4 => Self::HeartbeatLost,
            5 => Self::SensorFault,
            6 => Self::TunnelFault,
            other => Self::Other(other),
        }
    }

    #[must_use]
    pub const fn as_u8(self) -> u8 {
        match self {
            Self::Unspecified => 0,
            Self::OperatorButton => 1,
            Self::StructuralLimit => 2,
            Self::DriveFault => 3,
            Self::HeartbeatLost => 4,
            Self::SensorFault => 5,
            Self::TunnelFault => 6,
            Self::Other(raw) => raw,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmergencyStop {
    pub source_node: u8,
    pub reason: StopReason,
}

impl EmergencyStop {
    pub fn encode(&self) -> Result<RawFrame, EncodeError> {
        let mut d = [0u8; 8];
        signals::SOURCE_NODE.write_raw(&mut d, i64::from(self.source_node));
        signals::REASON.write_raw(&mut d, i64::from(self.reason.as_u8()));
        Ok(DEF.frame(d))
    }

    pub fn decode(frame: &RawFrame) -> Result<Self, DecodeError> {
        let d = DEF.accept(frame)?;
        Ok(Self {
            source_node: signals::SOURCE_NODE.read_u8(d),
            reason: StopReason::from_u8(signals::REASON.read_u8(d)),
        })
    }

    pub fn visit_signals(&self, f: SignalVisitor<'_>) {
        f(&signals::SOURCE_NODE, f64::from(self.source_node));
        f(&signals::REASON, f64::from(self.reason.as_u8()));
    }
}
