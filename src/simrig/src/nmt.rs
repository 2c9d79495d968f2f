//! Boot-up, heartbeat and NMT state of one node (README "All nodes").

use gustrig_frames::timing::NODE_HEARTBEAT_PERIOD_MS;
use gustrig_frames::{Heartbeat, NmtState, NodeId};

pub(crate) const HEARTBEAT_PERIOD_NS: u64 = NODE_HEARTBEAT_PERIOD_MS as u64 * 1_000_000;
/// Without SYNC for this long a node falls back to pre-operational.
pub(crate) const SYNC_TIMEOUT_NS: u64 = 100_000_000;

#[derive(Debug, Clone)]
pub(crate) struct Nmt {
    node: NodeId,
    state: NmtState,
    /// Before this instant the node is in reset: deaf and mute.
    boot_at_ns: u64,
    next_heartbeat_ns: u64,
    last_sync_ns: Option<u64>,
}

impl Nmt {
    pub fn new(node: NodeId, boot_at_ns: u64) -> Self {
        Self {
            node,
            state: NmtState::BootUp,
            boot_at_ns,
            next_heartbeat_ns: boot_at_ns,
            last_sync_ns: None,
        }
    }

    /// Reset now; the node comes back (boot-up heartbeat) at `boot_at_ns`.
    pub fn reboot(&mut self, boot_at_ns: u64) {
        *self = Self::new(self.node, boot_at_ns);
    }

    pub fn state(&self) -> NmtState {
        self.state
    }

    /// In reset, or booted but its boot-up heartbeat not yet out.
    pub fn is_down(&self, now_ns: u64) -> bool {
        now_ns < self.boot_at_ns || self.state == NmtState::BootUp
    }

    pub fn is_operational(&self) -> bool {
        self.state == NmtState::Operational
    }

    /// A SYNC arrived; `true` if the node answers it. The first SYNC after
    /// boot makes it operational and is answered already.
    pub fn on_sync(&mut self, now_ns: u64) -> bool {
        if self.is_down(now_ns) {
            return false;
        }
        self.last_sync_ns = Some(now_ns);
        if self.state == NmtState::PreOperational {
            self.state = NmtState::Operational;
        }
        self.state == NmtState::Operational
    }

    pub fn tick(&mut self, now_ns: u64) {
        if self.state == NmtState::Operational
            && let Some(t) = self.last_sync_ns
            && now_ns.saturating_sub(t) > SYNC_TIMEOUT_NS
        {
            self.state = NmtState::PreOperational;
        }
    }

    pub fn next_heartbeat_ns(&self) -> u64 {
        self.next_heartbeat_ns
    }

    /// The heartbeat due at `next_heartbeat_ns`. The boot-up beat goes out
    /// exactly once; the schedule is absolute so beats never drift.
    pub fn take_heartbeat(&mut self) -> Heartbeat {
        let hb = Heartbeat {
            node: self.node,
            state: self.state,
        };
        if self.state == NmtState::BootUp {
            self.state = NmtState::PreOperational;
        }
        self.next_heartbeat_ns += HEARTBEAT_PERIOD_NS;
        hb
    }
}
