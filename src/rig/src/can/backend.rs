//! The backend trait and the types every backend shares.

use std::collections::VecDeque;
use std::fmt;

pub use gustrig_frames::{BusEvent, BusState, ControllerProblem, RawFrame};

use crate::can::CanError;

/// Lifecycle of a backend, after ros2_control's hardware-interface states.
///
/// `Unconfigured --configure--> Inactive --activate--> Active`,
/// `Active --deactivate--> Inactive`, any state `--(I/O failure)--> Failed`,
/// `Failed --configure--> Inactive` (recovery is a deliberate act).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BackendState {
    Unconfigured,
    Inactive,
    Active,
    Failed,
}

impl fmt::Display for BackendState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Unconfigured => "unconfigured",
            Self::Inactive => "inactive",
            Self::Active => "active",
            Self::Failed => "failed",
        })
    }
}

impl BackendState {
    /// The state after `configure`, or why it is not allowed.
    pub fn configure(self) -> Result<Self, CanError> {
        match self {
            Self::Unconfigured | Self::Failed => Ok(Self::Inactive),
            from => Err(CanError::InvalidTransition {
                from,
                transition: "configure",
            }),
        }
    }

    pub fn activate(self) -> Result<Self, CanError> {
        match self {
            Self::Inactive => Ok(Self::Active),
            from => Err(CanError::InvalidTransition {
                from,
                transition: "activate",
            }),
        }
    }

    /// Deactivating an inactive backend is allowed so that shutdown paths
    /// need not know how far start-up got.
    pub fn deactivate(self) -> Result<Self, CanError> {
        match self {
            Self::Active | Self::Inactive => Ok(Self::Inactive),
            from => Err(CanError::InvalidTransition {
                from,
                transition: "deactivate",
            }),
        }
    }

    /// `Ok` only when a frame may be sent.
    pub fn require_active(self) -> Result<(), CanError> {
        match self {
            Self::Active => Ok(()),
            state => Err(CanError::NotActive { state }),
        }
    }
}

/// A received frame and when it arrived, on the clock the caller owns (the
/// virtual clock for simulated buses, CLOCK_MONOTONIC-like for hardware).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TimestampedFrame {
    pub frame: RawFrame,
    pub timestamp_ns: u64,
}

/// One trait for every bus.
///
/// All calls are non-blocking. Only an `Active` backend sends; a backend in
/// any other state, or whose controller is bus-off, refuses with an error so
/// that a motor command can never be silently queued behind a dead bus.
pub trait CanBackend {
    /// A human-readable name (interface, port or file) for messages and logs.
    fn name(&self) -> &str;
    fn state(&self) -> BackendState;
    fn configure(&mut self) -> Result<(), CanError>;
    fn activate(&mut self) -> Result<(), CanError>;
    fn deactivate(&mut self) -> Result<(), CanError>;
    fn send(&mut self, frame: &RawFrame) -> Result<(), CanError>;
    /// The next received frame, if any. Inactive backends discard traffic and
    /// return `Ok(None)`; unconfigured or failed ones return an error.
    fn try_recv(&mut self) -> Result<Option<TimestampedFrame>, CanError>;
    fn poll_events(&mut self) -> Option<BusEvent>;

    /// Tells the backend what time it is on the caller's clock: the iceoryx2 bus stamps what
    /// it sends with it, SocketCAN maps the kernel's arrival times onto it.
    fn advance_clock(&mut self, _now_ns: u64) {}
    /// Received frames carry the sender's time (on the sender's clock), not their arrival on
    /// ours: the iceoryx2 bus, whose peers are other processes with other clock origins.
    fn stamps_are_senders(&self) -> bool {
        false
    }
    fn bus_state(&self) -> BusState;
    /// Brings a bus-off controller back. Never called automatically: the
    /// operator or the supervisor decides.
    fn restart(&mut self) -> Result<(), CanError>;
}

/// `try_recv`'s answer for a backend that is not active.
pub(crate) fn recv_when_not_active(
    state: BackendState,
) -> Result<Option<TimestampedFrame>, CanError> {
    match state {
        BackendState::Inactive => Ok(None),
        state => Err(CanError::NotActive { state }),
    }
}

/// How many events a backend keeps before dropping the oldest.
pub const EVENT_QUEUE_CAPACITY: usize = 256;

/// A bounded event queue that tracks the bus state as events go in, so a
/// flood of error frames can neither grow memory nor hide a bus-off.
#[derive(Debug, Default)]
pub struct EventQueue {
    events: VecDeque<BusEvent>,
    bus_state: BusState,
    dropped: u32,
}

impl EventQueue {
    /// The one check every backend makes before a send: active, and not bus-off (a failed or
    /// inactive backend must refuse motor commands).
    pub fn require_sendable(&self, state: BackendState) -> Result<(), CanError> {
        state.require_active()?;
        if self.bus_state() == BusState::BusOff {
            return Err(CanError::BusOff);
        }
        Ok(())
    }

    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(&mut self, event: BusEvent) {
        self.bus_state = self.bus_state.after(event);
        if self.events.len() >= EVENT_QUEUE_CAPACITY {
            self.events.pop_front();
            self.dropped = self.dropped.saturating_add(1);
        }
        self.events.push_back(event);
    }

    /// Dropped-event reports come first so the consumer learns of the gap
    /// before it reads what followed.
    pub fn pop(&mut self) -> Option<BusEvent> {
        if self.dropped > 0 {
            let n = self.dropped;
            self.dropped = 0;
            return Some(BusEvent::EventsDropped(n));
        }
        self.events.pop_front()
    }

    #[must_use]
    pub fn bus_state(&self) -> BusState {
        self.bus_state
    }

    pub fn clear(&mut self) {
        self.events.clear();
        self.dropped = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lifecycle_transitions() {
        use BackendState::*;
        assert_eq!(Unconfigured.configure().ok(), Some(Inactive));
        assert_eq!(Failed.configure().ok(), Some(Inactive));
        assert!(Active.configure().is_err());
        assert_eq!(Inactive.activate().ok(), Some(Active));
        assert!(Unconfigured.activate().is_err());
        assert!(Failed.activate().is_err());
        assert_eq!(Active.deactivate().ok(), Some(Inactive));
        assert!(Failed.deactivate().is_err());
        assert!(Active.require_active().is_ok());
        for s in [Unconfigured, Inactive, Failed] {
            assert!(matches!(
                s.require_active(),
                Err(CanError::NotActive { state }) if state == s
            ));
        }
    }

    #[test]
    fn event_queue_keeps_bus_state_when_it_overflows() {
        let mut q = EventQueue::new();
        q.push(BusEvent::BusOff);
        for _ in 0..EVENT_QUEUE_CAPACITY {
            q.push(BusEvent::TxTimeout);
        }
        assert_eq!(q.bus_state(), BusState::BusOff);
        assert_eq!(q.pop(), Some(BusEvent::EventsDropped(1)));
        assert_eq!(q.pop(), Some(BusEvent::TxTimeout));
    }
}
