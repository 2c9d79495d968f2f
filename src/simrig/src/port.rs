//! One node's connection to the bus, with the transmit queue where frame
//! faults (drop, duplicate, reorder, delay) and node silence act.

use gustrig_frames::RawFrame;
use gustrig_rig::can::SplitMix64;
use gustrig_rig::can::ipc_bus::IpcBus;
use gustrig_rig::can::virtual_bus::VirtualPort;
use gustrig_rig::{CanBackend, CanError};

/// A reordered frame is never held longer than this waiting for a partner.
const REORDER_HOLD_NS: u64 = 1_000_000;

/// The bus a node is on.
#[derive(Debug)]
pub(crate) enum Link {
    /// Deterministic in-process bus: frames carry their exact delivery time.
    Virtual(VirtualPort),
    /// Cross-process bus: timestamps are the sender's clock, so received
    /// frames are stamped with our own time of reception instead.
    Ipc(IpcBus),
}

/// Frame faults in force when a frame is queued.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct FrameFaults {
    pub drop_p: f64,
    pub duplicate_p: f64,
    pub delay_ns: u64,
    pub reorder: bool,
}

#[derive(Debug)]
struct Queued {
    due_ns: u64,
    seq: u64,
    frame: RawFrame,
}

#[derive(Debug)]
pub(crate) struct NodePort {
    link: Option<Link>,
    queue: Vec<Queued>,
    held: Option<Queued>,
    seq: u64,
    rng: SplitMix64,
    pub sent: u64,
    pub tx_full: u64,
}

impl NodePort {
    pub fn new(seed: u64) -> Self {
        Self {
            link: None,
            queue: Vec::new(),
            held: None,
            seq: 0,
            rng: SplitMix64::new(seed),
            sent: 0,
            tx_full: 0,
        }
    }

    pub fn connect(&mut self, link: Link) {
        self.link = Some(link);
    }

    fn push(&mut self, due_ns: u64, frame: RawFrame) {
        let seq = self.seq;
        self.seq += 1;
        // Sorted by (due, seq): a stable order for frames due together.
        let pos = self
            .queue
            .partition_point(|q| (q.due_ns, q.seq) <= (due_ns, seq));
        self.queue.insert(pos, Queued { due_ns, seq, frame });
    }

    /// Queues a frame for `due_ns` through the faults in force.
    pub fn queue(&mut self, due_ns: u64, frame: RawFrame, f: FrameFaults) {
        // Two draws per frame whatever the faults, so a fault on one node
        // never shifts another's random stream or the no-fault schedule.
        let drop = self.rng.next_f64() < f.drop_p;
        let dup = self.rng.next_f64() < f.duplicate_p;
        if drop {
            return;
        }
        let due = due_ns.saturating_add(f.delay_ns);
        if f.reorder {
            match self.held.take() {
                None => {
                    self.held = Some(Queued {
                        due_ns: due,
                        seq: 0,
                        frame,
                    });
                    return;
                }
                Some(h) => {
                    self.push(due, frame);
                    if dup {
                        self.push(due, frame);
                    }
                    self.push(due.max(h.due_ns), h.frame);
                    return;
                }
            }
        }
        self.push(due, frame);
        if dup {
            self.push(due, frame);
        }
    }

    fn release_held(&mut self, now_ns: u64, reorder: bool) {
        if let Some(h) = &self.held
            && (!reorder || now_ns >= h.due_ns.saturating_add(REORDER_HOLD_NS))
            && let Some(h) = self.held.take()
        {
            self.push(now_ns.max(h.due_ns), h.frame);
        }
    }

    /// When the next queued frame is due.
    pub fn next_due_ns(&self) -> Option<u64> {
        let held = self
            .held
            .as_ref()
            .map(|h| h.due_ns.saturating_add(REORDER_HOLD_NS));
        match (self.queue.first().map(|q| q.due_ns), held) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Sends everything due by `now_ns`; a mute node (silent, bus-off,
    /// rebooting) loses what was due.
    pub fn send_due(&mut self, now_ns: u64, mute: bool, reorder: bool) -> Result<(), CanError> {
        self.release_held(now_ns, reorder);
        let n = self.queue.partition_point(|q| q.due_ns <= now_ns);
        let due: Vec<Queued> = self.queue.drain(..n).collect();
        if mute {
            return Ok(());
        }
        let Some(link) = &mut self.link else {
            return Ok(());
        };
        for q in due {
            let r = match link {
                Link::Virtual(p) => p.send(&q.frame),
                Link::Ipc(b) => {
                    b.advance_to(now_ns);
                    b.send(&q.frame)
                }
            };
            match r {
                Ok(()) => self.sent += 1,
                // A full transmit queue loses the frame, as on hardware.
                Err(CanError::TxQueueFull { .. }) => self.tx_full += 1,
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// Everything received so far, stamped with its arrival time.
    pub fn receive(&mut self, now_ns: u64, out: &mut Vec<(u64, RawFrame)>) -> Result<(), CanError> {
        let Some(link) = &mut self.link else {
            return Ok(());
        };
        loop {
            let got = match link {
                Link::Virtual(p) => p.try_recv()?.map(|f| (f.timestamp_ns, f.frame)),
                Link::Ipc(b) => match b.try_recv() {
                    Ok(f) => f.map(|f| (now_ns, f.frame)),
                    // Another process's garbage is not our failure.
                    Err(CanError::MalformedIpcFrame { .. }) => continue,
                    Err(e) => return Err(e),
                },
            };
            match got {
                Some(x) => out.push(x),
                None => return Ok(()),
            }
        }
    }
}

impl NodePort {
    /// Frames queued before a reset never go out.
    pub fn clear(&mut self) {
        self.queue.clear();
        self.held = None;
    }

    /// Puts the node's CAN controller off the bus, or brings it back,
    /// through the backend's own fault-confinement state.
    pub fn set_bus_off(
        &mut self,
        off: bool,
        bus: Option<&gustrig_rig::can::virtual_bus::VirtualBus>,
    ) {
        match &mut self.link {
            Some(Link::Virtual(p)) => {
                if let Some(bus) = bus {
                    if off {
                        bus.inject_bus_off(p.id());
                    } else {
                        bus.restart(p.id());
                    }
                }
            }
            Some(Link::Ipc(b)) => {
                if off {
                    b.inject_event(gustrig_rig::BusEvent::BusOff);
                } else {
                    // Restart only clears the injected state; it cannot fail.
                    let _ = b.restart();
                }
            }
            None => {}
        }
    }
}
