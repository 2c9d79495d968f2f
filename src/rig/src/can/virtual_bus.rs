//! A deterministic in-process CAN bus on a virtual clock.
//!
//! Nodes of the virtual rig and the controller attach ports to one bus. Every
//! port receives every frame sent by the others, never its own (as on a real
//! bus with loopback off). Latency, loss, duplication and reordering come
//! from a seeded PRNG and the clock only moves when the owner calls
//! [`VirtualBus::advance_to`], so a seed fully determines a run.
//!
//! Single-threaded by design: the bus and its ports share state through
//! `Rc<RefCell<..>>`, and nothing here reads a wall clock.

use std::cell::RefCell;
use std::cmp::{Ordering, Reverse};
use std::collections::{BinaryHeap, VecDeque};
use std::fmt;
use std::rc::Rc;

use gustrig_frames::RawFrame;

use crate::can::backend::recv_when_not_active;
use crate::can::{
    BackendState, BusEvent, BusState, CanBackend, CanError, ControllerProblem, EventQueue,
    SplitMix64, TimestampedFrame,
};

/// How frames from one sender travel to the receivers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkConfig {
    /// Fixed delay from `send` to visibility at the receivers.
    pub latency_ns: u64,
    /// Probability in [0, 1] that a frame reaches nobody.
    pub loss: f64,
    /// Probability in [0, 1] that a frame arrives twice.
    pub duplication: f64,
    /// Each copy is delayed by a further uniform 0..=window ns, which lets
    /// frames overtake each other by at most this much.
    pub reorder_window_ns: u64,
}

impl LinkConfig {
    /// A perfect bus: no delay, no loss, no duplicates, no reordering.
    pub const IDEAL: Self = Self {
        latency_ns: 0,
        loss: 0.0,
        duplication: 0.0,
        reorder_window_ns: 0,
    };
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self::IDEAL
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusConfig {
    pub seed: u64,
    /// Applies to every sender without its own [`VirtualBus::set_sender_link`].
    pub link: LinkConfig,
    /// Frames a port buffers before it reports an rx overflow and drops.
    pub rx_queue_capacity: usize,
    /// Keep the [`VirtualBus::log`]. Off for long runs where its growth would
    /// matter.
    pub log: bool,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            link: LinkConfig::IDEAL,
            rx_queue_capacity: 1024,
            log: true,
        }
    }
}

/// Index of a port on its bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PortId(pub usize);

impl fmt::Display for PortId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "port {}", self.0)
    }
}

/// What happened to a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LogEvent {
    /// Accepted by the bus at `time_ns`.
    Sent,
    /// Dropped by the loss model; nobody will see it.
    Lost,
    /// Became visible to the receivers at `time_ns` (a duplicate shows up as
    /// a second `Delivered`).
    Delivered,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LogEntry {
    pub time_ns: u64,
    pub sender: PortId,
    pub frame: RawFrame,
    pub event: LogEvent,
}

#[derive(Debug)]
struct Port {
    name: String,
    state: BackendState,
    attached: bool,
    events: EventQueue,
    rx: VecDeque<TimestampedFrame>,
    link: Option<LinkConfig>,
}

#[derive(Debug, PartialEq, Eq)]
struct InFlight {
    deliver_ns: u64,
    // Ties at the same delivery time go in send order: stable and
    // independent of heap internals.
    seq: u64,
    sender: usize,
    frame: RawFrame,
}

impl Ord for InFlight {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.deliver_ns, self.seq).cmp(&(other.deliver_ns, other.seq))
    }
}

impl PartialOrd for InFlight {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[derive(Debug)]
struct Inner {
    now_ns: u64,
    config: BusConfig,
    rng: SplitMix64,
    seq: u64,
    ports: Vec<Port>,
    in_flight: BinaryHeap<Reverse<InFlight>>,
    log: Vec<LogEntry>,
}

impl Inner {
    fn record(&mut self, time_ns: u64, sender: usize, frame: RawFrame, event: LogEvent) {
        if self.config.log {
            self.log.push(LogEntry {
                time_ns,
                sender: PortId(sender),
                frame,
                event,
            });
        }
    }

    fn schedule(&mut self, deliver_ns: u64, sender: usize, frame: RawFrame) {
        let seq = self.seq;
        self.seq += 1;
        self.in_flight.push(Reverse(InFlight {
            deliver_ns,
            seq,
            sender,
            frame,
        }));
    }

    fn send(&mut self, sender: usize, frame: RawFrame) -> Result<(), CanError> {
        let port = &self.ports[sender];
        port.events.require_sendable(port.state)?;
        let link = port.link.unwrap_or(self.config.link);
        // Always four draws per frame, so changing one probability does not
        // shift the random stream seen by the others.
        let lost = self.rng.next_f64() < link.loss;
        let jitter = self.rng.up_to(link.reorder_window_ns);
        let duplicate = self.rng.next_f64() < link.duplication;
        let dup_jitter = self.rng.up_to(link.reorder_window_ns);

        let now = self.now_ns;
        self.record(now, sender, frame, LogEvent::Sent);
        if lost {
            self.record(now, sender, frame, LogEvent::Lost);
            return Ok(());
        }
        let base = now.saturating_add(link.latency_ns);
        self.schedule(base.saturating_add(jitter), sender, frame);
        if duplicate {
            self.schedule(base.saturating_add(dup_jitter), sender, frame);
        }
        Ok(())
    }

    fn deliver_due(&mut self) {
        while let Some(Reverse(next)) = self.in_flight.peek() {
            if next.deliver_ns > self.now_ns {
                break;
            }
            let Some(Reverse(item)) = self.in_flight.pop() else {
                break;
            };
            let capacity = self.config.rx_queue_capacity;
            for (index, port) in self.ports.iter_mut().enumerate() {
                // A port that is off the bus or not listening loses the
                // frame, as a real controller would.
                let listening = port.attached
                    && port.state == BackendState::Active
                    && port.events.bus_state() != BusState::BusOff;
                if index == item.sender || !listening {
                    continue;
                }
                if port.rx.len() >= capacity {
                    port.events
                        .push(BusEvent::ControllerProblem(ControllerProblem::RxOverflow));
                    continue;
                }
                port.rx.push_back(TimestampedFrame {
                    frame: item.frame,
                    timestamp_ns: item.deliver_ns,
                });
            }
            self.record(
                item.deliver_ns,
                item.sender,
                item.frame,
                LogEvent::Delivered,
            );
        }
    }
}

/// The bus. Cloning gives another handle to the same bus.
#[derive(Debug, Clone)]
pub struct VirtualBus {
    inner: Rc<RefCell<Inner>>,
}

impl VirtualBus {
    #[must_use]
    pub fn new(config: BusConfig) -> Self {
        Self {
            inner: Rc::new(RefCell::new(Inner {
                now_ns: 0,
                config,
                rng: SplitMix64::new(config.seed),
                seq: 0,
                ports: Vec::new(),
                in_flight: BinaryHeap::new(),
                log: Vec::new(),
            })),
        }
    }

    /// Attaches a new node. Its port starts `Unconfigured`.
    pub fn attach(&self, name: &str) -> VirtualPort {
        let mut inner = self.inner.borrow_mut();
        let index = inner.ports.len();
        inner.ports.push(Port {
            name: name.to_owned(),
            state: BackendState::Unconfigured,
            attached: true,
            events: EventQueue::new(),
            rx: VecDeque::new(),
            link: None,
        });
        VirtualPort {
            bus: Rc::clone(&self.inner),
            index,
            name: name.to_owned(),
        }
    }

    /// Attaches a node whose port is already configured and active.
    pub fn attach_active(&self, name: &str) -> VirtualPort {
        let port = self.attach(name);
        self.inner.borrow_mut().ports[port.index].state = BackendState::Active;
        port
    }

    /// Moves the virtual clock forward and makes every frame due by then
    /// visible, stamped with its exact delivery time (not `now_ns`), so the
    /// step size of the caller never shows up in the timestamps. The clock
    /// never goes back: an earlier `now_ns` is ignored.
    pub fn advance_to(&self, now_ns: u64) {
        let mut inner = self.inner.borrow_mut();
        inner.now_ns = inner.now_ns.max(now_ns);
        inner.deliver_due();
    }

    #[must_use]
    pub fn now_ns(&self) -> u64 {
        self.inner.borrow().now_ns
    }

    /// When the next frame in flight becomes visible, so an event-driven
    /// runner can jump straight there.
    #[must_use]
    pub fn next_delivery_ns(&self) -> Option<u64> {
        self.inner
            .borrow()
            .in_flight
            .peek()
            .map(|Reverse(f)| f.deliver_ns)
    }

    #[must_use]
    pub fn in_flight(&self) -> usize {
        self.inner.borrow().in_flight.len()
    }

    /// Changes the default link for all senders from now on; frames already
    /// in flight keep their delivery time.
    pub fn set_link(&self, link: LinkConfig) {
        self.inner.borrow_mut().config.link = link;
    }

    /// Gives one sender its own link (e.g. a slow node).
    pub fn set_sender_link(&self, port: PortId, link: LinkConfig) {
        if let Some(p) = self.inner.borrow_mut().ports.get_mut(port.0) {
            p.link = Some(link);
        }
    }

    /// The port's controller goes bus-off: it gets [`BusEvent::BusOff`],
    /// its sends fail and it hears nothing until [`VirtualBus::restart`].
    pub fn inject_bus_off(&self, port: PortId) {
        self.inject_event(port, BusEvent::BusOff);
    }

    /// Reports any bus event to a port (error-passive, tx timeout, ...); its
    /// bus state follows the event.
    pub fn inject_event(&self, port: PortId, event: BusEvent) {
        if let Some(p) = self.inner.borrow_mut().ports.get_mut(port.0) {
            p.events.push(event);
        }
    }

    /// Restarts a port's controller: [`BusEvent::Restarted`], error-active.
    pub fn restart(&self, port: PortId) {
        self.inject_event(port, BusEvent::Restarted);
    }

    #[must_use]
    pub fn port_name(&self, port: PortId) -> Option<String> {
        self.inner
            .borrow()
            .ports
            .get(port.0)
            .map(|p| p.name.clone())
    }

    /// A copy of everything the bus did, in the order it happened.
    #[must_use]
    pub fn log(&self) -> Vec<LogEntry> {
        self.inner.borrow().log.clone()
    }

    pub fn clear_log(&self) {
        self.inner.borrow_mut().log.clear();
    }
}

/// One node's connection to a [`VirtualBus`].
#[derive(Debug)]
pub struct VirtualPort {
    bus: Rc<RefCell<Inner>>,
    index: usize,
    name: String,
}

impl VirtualPort {
    #[must_use]
    pub fn id(&self) -> PortId {
        PortId(self.index)
    }

    /// Frames waiting in this port's receive queue.
    #[must_use]
    pub fn pending(&self) -> usize {
        self.bus.borrow().ports[self.index].rx.len()
    }

    fn set_state(&self, next: BackendState) {
        let mut inner = self.bus.borrow_mut();
        let port = &mut inner.ports[self.index];
        // Whatever queued up while the node was not listening is stale.
        if next != BackendState::Active || port.state != BackendState::Active {
            port.rx.clear();
        }
        port.state = next;
    }
}

impl CanBackend for VirtualPort {
    fn name(&self) -> &str {
        &self.name
    }

    fn state(&self) -> BackendState {
        self.bus.borrow().ports[self.index].state
    }

    fn configure(&mut self) -> Result<(), CanError> {
        let next = self.state().configure()?;
        self.set_state(next);
        Ok(())
    }

    fn activate(&mut self) -> Result<(), CanError> {
        let next = self.state().activate()?;
        self.set_state(next);
        Ok(())
    }

    fn deactivate(&mut self) -> Result<(), CanError> {
        let next = self.state().deactivate()?;
        self.set_state(next);
        Ok(())
    }

    fn send(&mut self, frame: &RawFrame) -> Result<(), CanError> {
        let mut inner = self.bus.borrow_mut();
        inner.send(self.index, *frame)?;
        // Zero-latency frames become visible without another advance.
        inner.deliver_due();
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<TimestampedFrame>, CanError> {
        let mut inner = self.bus.borrow_mut();
        let state = inner.ports[self.index].state;
        if state != BackendState::Active {
            return recv_when_not_active(state);
        }
        inner.deliver_due();
        Ok(inner.ports[self.index].rx.pop_front())
    }

    fn poll_events(&mut self) -> Option<BusEvent> {
        self.bus.borrow_mut().ports[self.index].events.pop()
    }

    fn bus_state(&self) -> BusState {
        self.bus.borrow().ports[self.index].events.bus_state()
    }

    fn restart(&mut self) -> Result<(), CanError> {
        self.bus.borrow_mut().ports[self.index]
            .events
            .push(BusEvent::Restarted);
        Ok(())
    }
}

impl Drop for VirtualPort {
    fn drop(&mut self) {
        // Port slots are never reused, so PortIds in old log entries stay
        // meaningful; a dropped port just stops listening.
        if let Ok(mut inner) = self.bus.try_borrow_mut() {
            let port = &mut inner.ports[self.index];
            port.attached = false;
            port.state = BackendState::Unconfigured;
            port.rx.clear();
        }
    }
}
