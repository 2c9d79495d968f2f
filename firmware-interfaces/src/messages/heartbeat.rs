//! HEARTBEAT_*: CANopen-style NMT heartbeat, one per node on 0x700 + node id.
//!
//! The controller's heartbeat is the drive's dead-man switch; see the README
//! for the timeouts.

use crate::error::{DecodeError, EncodeError};
use crate::ids::{NodeId, id};
use crate::messages::SignalVisitor;
use crate::raw::RawFrame;
use crate::signal::SignalDef;
use crate::table::{MessageDef, Timing};
use crate::timing::{CONTROLLER_HEARTBEAT_PERIOD_MS, NODE_HEARTBEAT_PERIOD_MS};

pub mod signals {
    use crate::signal::SignalDef;

    /// The whole byte is the state: bit 7 (CANopen's node-guarding toggle)
    /// is never used on this bus.
    pub const NMT_STATE: SignalDef = SignalDef::uint("nmt_state", 0, 8, 127.0);
}

pub const SIGNALS: &[SignalDef] = &[signals::NMT_STATE];

const fn def(
    name: &'static str,
    can_id: u16,
    transmitter: &'static str,
    period: u32,
) -> MessageDef {
    MessageDef {
        name,
        id: can_id,
        dlc: 1,
        transmitter,
        timing: Timing::Periodic {
            period_ms: period as u16,
        },
        signals: SIGNALS,
    }
}

pub const DEF_CONTROLLER: MessageDef = def(
    "HEARTBEAT_CONTROLLER",
    id::HEARTBEAT_CONTROLLER,
    "CONTROLLER",
    CONTROLLER_HEARTBEAT_PERIOD_MS,
);
pub const DEF_DAQ: MessageDef = def(
    "HEARTBEAT_DAQ",
    id::HEARTBEAT_DAQ,
    "DAQ",
    NODE_HEARTBEAT_PERIOD_MS,
);
pub const DEF_DRIVE: MessageDef = def(
    "HEARTBEAT_DRIVE",
    id::HEARTBEAT_DRIVE,
    "DRIVE",
    NODE_HEARTBEAT_PERIOD_MS,
);
pub const DEF_TUNNEL: MessageDef = def(
    "HEARTBEAT_TUNNEL",
    id::HEARTBEAT_TUNNEL,
    "TUNNEL",
    NODE_HEARTBEAT_PERIOD_MS,
);

/// CANopen NMT state codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum NmtState {
    /// Sent exactly once, first thing after reset.
    #[default]
    BootUp = 0,
    Stopped = 4,
    Operational = 5,
    PreOperational = 127,
}

impl NmtState {
    pub const ALL: [NmtState; 4] = [
        Self::BootUp,
        Self::Stopped,
        Self::Operational,
        Self::PreOperational,
    ];

    #[must_use]
    pub const fn from_u8(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::BootUp),
            4 => Some(Self::Stopped),
            5 => Some(Self::Operational),
            127 => Some(Self::PreOperational),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heartbeat {
    pub node: NodeId,
    pub state: NmtState,
}

impl Heartbeat {
    #[must_use]
    pub const fn def_for(node: NodeId) -> &'static MessageDef {
        match node {
            NodeId::Controller => &DEF_CONTROLLER,
            NodeId::Daq => &DEF_DAQ,
            NodeId::Drive => &DEF_DRIVE,
            NodeId::Tunnel => &DEF_TUNNEL,
        }
    }

    pub fn encode(&self) -> Result<RawFrame, EncodeError> {
        let mut d = [0u8; 8];
        signals::NMT_STATE.write_raw(&mut d, i64::from(self.state as u8));
        Ok(Self::def_for(self.node).frame(d))
    }

    pub fn decode(frame: &RawFrame) -> Result<Self, DecodeError> {
        let node = frame
            .id()
            .checked_sub(id::HEARTBEAT_BASE)
            .and_then(|n| u8::try_from(n).ok())
            .and_then(NodeId::from_u8)
            .ok_or(DecodeError::UnknownId { id: frame.id() })?;
        let def = Self::def_for(node);
        let d = def.accept(frame)?;
        let raw = signals::NMT_STATE.read_u8(d);
        let state = NmtState::from_u8(raw)
            .ok_or_else(|| def.invalid(&signals::NMT_STATE, i64::from(raw)))?;
        Ok(Self { node, state })
    }

    pub fn visit_signals(&self, f: SignalVisitor<'_>) {
        f(&signals::NMT_STATE, f64::from(self.state as u8));
    }
}
