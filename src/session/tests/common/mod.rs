//! Shared by the session crate's real-clock tests: the repository root and the control
//! limits they run under.

#![allow(dead_code)]

use std::path::PathBuf;

use gustrig_control::ControlLimits;
use gustrig_frames::RawFrame;
use gustrig_rig::can::virtual_bus::{VirtualBus, VirtualPort};
use gustrig_rig::can::{BackendState, BusEvent, BusState, CanBackend, CanError, TimestampedFrame};
use gustrig_simrig::VirtualRig;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn limits() -> ControlLimits {
    ControlLimits {
        gust_frequency_ratio: 2.0,
        max_rsc_speed_rev_per_s: 22.0,
        max_tip_accel_mps2: 150.0,
        max_root_displacement_m: 0.04,
        stale_sample_ticks: 4,
        heartbeat_timeout_ticks: 64,
        drive_ack_timeout_ticks: 13,
        max_consecutive_overruns: 3,
        airspeed_limit_mps: 30.0,
        airspeed_tolerance_mps: 0.6,
        airspeed_timeout_ticks: 30 * 256,
        stop_timeout_ticks: 512,
        stopped_speed_rev_per_s: 0.05,
        step_revision: gustrig_control::STEP_REVISION,
        send_tunnel_setpoint: true,
    }
}

/// The virtual rig as a real-clock backend: advancing the clock advances bus and rig.
pub struct SimBackend {
    pub bus: VirtualBus,
    pub port: VirtualPort,
    pub rig: VirtualRig,
    pub now_ns: u64,
}

impl std::fmt::Debug for SimBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SimBackend")
    }
}

impl CanBackend for SimBackend {
    fn name(&self) -> &str {
        "sim-in-process"
    }
    fn state(&self) -> BackendState {
        self.port.state()
    }
    fn configure(&mut self) -> Result<(), CanError> {
        self.port.configure()
    }
    fn activate(&mut self) -> Result<(), CanError> {
        self.port.activate()
    }
    fn deactivate(&mut self) -> Result<(), CanError> {
        self.port.deactivate()
    }
    fn send(&mut self, frame: &RawFrame) -> Result<(), CanError> {
        self.port.send(frame)
    }
    fn try_recv(&mut self) -> Result<Option<TimestampedFrame>, CanError> {
        self.port.try_recv()
    }
    fn poll_events(&mut self) -> Option<BusEvent> {
        self.port.poll_events()
    }
    fn advance_clock(&mut self, now_ns: u64) {
        if now_ns <= self.now_ns {
            return;
        }
        self.now_ns = now_ns;
        self.bus.advance_to(now_ns);
        self.rig.advance_to(now_ns).expect("virtual rig");
        self.bus.advance_to(now_ns);
    }
    fn bus_state(&self) -> BusState {
        self.port.bus_state()
    }
    fn restart(&mut self) -> Result<(), CanError> {
        self.port.restart()
    }
}

impl SimBackend {
    /// The virtual rig of `cfg` on a fresh virtual bus, starting at `opts`.
    pub fn new(
        cfg: &gustrig_config::RigConfig,
        seed: u64,
        opts: &gustrig_simrig::SimOptions,
    ) -> Self {
        let bus = VirtualBus::new(gustrig_rig::can::virtual_bus::BusConfig {
            seed,
            log: false,
            ..Default::default()
        });
        let mut rig =
            VirtualRig::with_options(cfg, gustrig_simrig::FaultSchedule::none(), seed, opts)
                .expect("virtual rig");
        rig.attach(&bus);
        let port = bus.attach_active("controller");
        Self {
            bus,
            port,
            rig,
            now_ns: 0,
        }
    }
}
