//! SYNC: the controller's tick, 256 Hz.

use crate::error::{DecodeError, EncodeError};
use crate::ids::id;
use crate::messages::SignalVisitor;
use crate::raw::RawFrame;
use crate::signal::SignalDef;
use crate::table::{MessageDef, Timing};

pub mod signals {
    use crate::signal::SignalDef;

    /// Wraps 255 → 0. CANopen limits its counter to 1..=240; the full byte
    /// is used here so that "every 16th SYNC" stays in phase across the wrap.
    pub const SYNC_COUNTER: SignalDef = SignalDef::uint("sync_counter", 0, 8, 255.0);
}

pub const SIGNALS: &[SignalDef] = &[signals::SYNC_COUNTER];

pub const DEF: MessageDef = MessageDef {
    name: "SYNC",
    id: id::SYNC,
    dlc: 1,
    transmitter: "CONTROLLER",
    timing: Timing::EverySync,
    signals: SIGNALS,
};

/// One controller tick. Named `SyncTick` so it does not shadow `core::marker::Sync`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SyncTick {
    pub sync_counter: u8,
}

impl SyncTick {
    pub fn encode(&self) -> Result<RawFrame, EncodeError> {
        let mut d = [0u8; 8];
        signals::SYNC_COUNTER.write_raw(&mut d, i64::from(self.sync_counter));
        Ok(DEF.frame(d))
    }

    pub fn decode(frame: &RawFrame) -> Result<Self, DecodeError> {
        let d = DEF.accept(frame)?;
        Ok(Self {
            sync_counter: signals::SYNC_COUNTER.read_u8(d),
        })
    }

    pub fn visit_signals(&self, f: SignalVisitor<'_>) {
        f(&signals::SYNC_COUNTER, f64::from(self.sync_counter));
    }

    /// The tick after this one.
    #[must_use]
    pub const fn next(self) -> Self {
        Self {
            sync_counter: self.sync_counter.wrapping_add(1),
        }
    }

    /// Whether the tunnel node answers this SYNC.
    #[must_use]
    pub const fn is_tunnel_tick(self) -> bool {
        self.sync_counter
            .is_multiple_of(crate::timing::TUNNEL_SYNC_DIVIDER)
    }
}
