//! A minimal controller and an event-driven runner for exercising the rig
//! on the virtual bus.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::PathBuf;

use gustrig_config::RigConfig;
use gustrig_frames::timing::SYNC_PERIOD_NS;
use gustrig_frames::{DriveCommand, Frame, Heartbeat, NmtState, NodeId, RawFrame, SyncTick};
use gustrig_rig::CanBackend;
use gustrig_rig::can::virtual_bus::{BusConfig, LogEntry, PortId, VirtualBus, VirtualPort};
use gustrig_simrig::{FaultSchedule, TruthSnapshot, VirtualRig};

pub const MS: u64 = 1_000_000;
pub const S: u64 = 1_000_000_000;

pub fn config() -> RigConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../rig-config/duke-hale.toml");
    RigConfig::load(&path).expect("duke-hale config loads")
}

pub fn faults(text: &str) -> FaultSchedule {
    FaultSchedule::from_toml_str(text).expect("valid schedule")
}

/// What the controller decided to send, changeable between runs.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    pub sync_from_ns: u64,
    pub sync_until_ns: u64,
    pub heartbeat_until_ns: u64,
    pub enable: bool,
    pub quick_stop: bool,
    pub setpoint: f64,
}

impl Default for Plan {
    fn default() -> Self {
        Self {
            sync_from_ns: 10 * MS,
            sync_until_ns: u64::MAX,
            heartbeat_until_ns: u64::MAX,
            enable: true,
            quick_stop: false,
            setpoint: 0.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub struct Rx {
    pub t: u64,
    pub frame: RawFrame,
}

impl Rx {
    pub fn decoded(&self) -> Option<Frame> {
        Frame::decode(&self.frame).ok()
    }
}

pub struct Controller {
    pub port: VirtualPort,
    pub plan: Plan,
    counter: u8,
    cmd_counter: u8,
    next_sync: u64,
    next_hb: u64,
    next_cmd: Option<u64>,
    pub rx: Vec<Rx>,
    /// Truth at each SYNC instant, with the SYNC counter.
    pub truth: Vec<(u8, u64, TruthSnapshot)>,
    pub commands: Vec<(u64, DriveCommand)>,
}

impl Controller {
    pub fn new(bus: &VirtualBus, plan: Plan) -> Self {
        Self {
            port: bus.attach_active("controller"),
            plan,
            counter: 0,
            cmd_counter: 0,
            next_sync: plan.sync_from_ns,
            next_hb: 0,
            next_cmd: None,
            rx: Vec::new(),
            truth: Vec::new(),
            commands: Vec::new(),
        }
    }

    fn next_event(&self) -> u64 {
        [Some(self.next_sync), Some(self.next_hb), self.next_cmd]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(u64::MAX)
    }

    fn step(&mut self, t: u64, rig: &VirtualRig) {
        if t == self.next_hb {
            if t < self.plan.heartbeat_until_ns {
                let hb = Heartbeat {
                    node: NodeId::Controller,
                    state: NmtState::Operational,
                };
                self.port.send(&hb.encode().unwrap()).unwrap();
            }
            self.next_hb += 50 * MS;
        }
        if t == self.next_sync {
            if t < self.plan.sync_until_ns {
                self.counter = self.counter.wrapping_add(1);
                self.truth.push((self.counter, t, rig.truth()));
                let s = SyncTick {
                    sync_counter: self.counter,
                };
                self.port.send(&s.encode().unwrap()).unwrap();
                self.next_cmd = Some(t + MS);
            }
            self.next_sync += SYNC_PERIOD_NS;
        }
        if self.next_cmd == Some(t) {
            self.cmd_counter = self.cmd_counter.wrapping_add(1);
            let c = DriveCommand {
                enable: self.plan.enable,
                quick_stop: self.plan.quick_stop,
                speed_setpoint_rev_per_s: self.plan.setpoint,
                command_counter: self.cmd_counter,
            };
            self.port.send(&c.encode().unwrap()).unwrap();
            self.commands.push((t, c));
            self.next_cmd = None;
        }
        while let Some(f) = self.port.try_recv().unwrap() {
            self.rx.push(Rx {
                t: f.timestamp_ns,
                frame: f.frame,
            });
        }
    }
}

pub struct Sim {
    pub bus: VirtualBus,
    pub rig: VirtualRig,
    pub ctrl: Controller,
    pub ports: [PortId; 3],
}

impl Sim {
    pub fn new(schedule: FaultSchedule, seed: u64, plan: Plan) -> Self {
        let cfg = config();
        let bus = VirtualBus::new(BusConfig {
            seed,
            ..BusConfig::default()
        });
        let mut rig = VirtualRig::new(&cfg, schedule, seed).expect("rig builds");
        let ports = rig.attach(&bus);
        let ctrl = Controller::new(&bus, plan);
        Self {
            bus,
            rig,
            ctrl,
            ports,
        }
    }

    /// Event-driven: jump to the next thing anyone will do.
    pub fn run_until(&mut self, end_ns: u64) {
        loop {
            let t = self
                .ctrl
                .next_event()
                .min(self.rig.next_event_ns())
                .min(self.bus.next_delivery_ns().unwrap_or(u64::MAX));
            if t > end_ns {
                break;
            }
            self.bus.advance_to(t);
            self.rig.advance_to(t).expect("rig runs");
            self.ctrl.step(t, &self.rig);
            // The controller's frames arrive at once on the ideal bus.
            self.rig.advance_to(t).expect("rig runs");
            self.ctrl.step(t, &self.rig);
        }
        self.bus.advance_to(end_ns);
        self.rig.advance_to(end_ns).expect("rig runs");
    }

    pub fn log(&self) -> Vec<LogEntry> {
        self.bus.log()
    }

    /// Received frames with one id.
    pub fn frames(&self, id: u16) -> Vec<Rx> {
        self.ctrl
            .rx
            .iter()
            .filter(|r| r.frame.id() == id)
            .copied()
            .collect()
    }

    pub fn decoded<T>(&self, id: u16, f: impl Fn(Frame) -> Option<T>) -> Vec<(u64, T)> {
        self.frames(id)
            .into_iter()
            .filter_map(|r| r.decoded().and_then(&f).map(|x| (r.t, x)))
            .collect()
    }

    pub fn drive_status(&self) -> Vec<(u64, gustrig_frames::DriveStatus)> {
        self.decoded(gustrig_frames::id::DRIVE_STATUS, |f| match f {
            Frame::DriveStatus(s) => Some(s),
            _ => None,
        })
    }

    pub fn daq_a(&self) -> Vec<(u64, gustrig_frames::DaqSampleA)> {
        self.decoded(gustrig_frames::id::DAQ_SAMPLE_A, |f| match f {
            Frame::DaqSampleA(s) => Some(s),
            _ => None,
        })
    }

    pub fn daq_b(&self) -> Vec<(u64, gustrig_frames::DaqSampleB)> {
        self.decoded(gustrig_frames::id::DAQ_SAMPLE_B, |f| match f {
            Frame::DaqSampleB(s) => Some(s),
            _ => None,
        })
    }

    pub fn heartbeats(&self, node: NodeId) -> Vec<(u64, NmtState)> {
        self.decoded(node.heartbeat_id(), |f| match f {
            Frame::Heartbeat(h) => Some(h.state),
            _ => None,
        })
    }
}
