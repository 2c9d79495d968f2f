//! The rotating-slotted-cylinder drive (README "Drive (0x20)").

use std::collections::VecDeque;
use std::f64::consts::TAU;

use gustrig_config::RigConfig;
use gustrig_frames::timing::CONTROLLER_HEARTBEAT_TIMEOUT_MS;
use gustrig_frames::{DriveCommand, DriveFaults, DriveState, DriveStatus};

use crate::filter::Gauss;

const HEARTBEAT_TIMEOUT_NS: u64 = CONTROLLER_HEARTBEAT_TIMEOUT_MS as u64 * 1_000_000;
/// README: 100 ms without SYNC counts as a dead control loop.
const SYNC_TIMEOUT_NS: u64 = 100_000_000;
/// Commands kept for `drive-late-ack`.
const COMMAND_HISTORY: usize = 32;

/// Motor and protection parameters. The config has only the speed limit
/// and the gust ratio; the rest are the drive's own tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParams {
    /// Speed loop: first-order response to the setpoint.
    pub time_constant_s: f64,
    /// Torque limit expressed as an acceleration limit.
    pub max_accel_rev_per_s2: f64,
    /// Quick-stop ramp.
    pub quick_stop_decel_rev_per_s2: f64,
    /// Setpoints are clamped here (`gust_generator.max_speed_rev_per_s`).
    pub max_speed_rev_per_s: f64,
    /// Above this the drive trips `fault_overspeed`.
    pub overspeed_trip_rev_per_s: f64,
    /// Gust cycles per revolution (`gust_generator.frequency_ratio`).
    pub frequency_ratio: f64,
    /// Encoder speed-estimate noise, the dither around 0 at standstill.
    pub encoder_noise_rev_per_s: f64,
    /// Below this the cylinder counts as stopped.
    pub standstill_rev_per_s: f64,
}

impl DriveParams {
    #[must_use]
    pub fn from_config(cfg: &RigConfig) -> Self {
        let max = cfg.gust_generator.max_speed_rev_per_s;
        Self {
            time_constant_s: 0.25,
            max_accel_rev_per_s2: 10.0,
            quick_stop_decel_rev_per_s2: 25.0,
            max_speed_rev_per_s: max,
            overspeed_trip_rev_per_s: max * 1.1,
            frequency_ratio: cfg.gust_generator.frequency_ratio,
            encoder_noise_rev_per_s: 0.002,
            standstill_rev_per_s: 0.01,
        }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Drive {
    pub p: DriveParams,
    /// True motor speed, rev/s.
    pub speed: f64,
    /// Unwrapped cylinder angle, rad, so a non-integer gust ratio keeps its
    /// phase across revolutions.
    pub angle: f64,
    latched: Option<DriveCommand>,
    history: VecDeque<Option<DriveCommand>>,
    in_force: DriveCommand,
    prev_enable: bool,
    state: DriveState,
    faults: DriveFaults,
    estop: bool,
    last_heartbeat_ns: Option<u64>,
    last_sync_ns: Option<u64>,
    /// The encoder is broken now (a fault window is open): the speed reads 0.
    encoder_broken: bool,
    noise: Gauss,
}

/// Hardware failures the fault schedule injects into the drive this step.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DriveFailures {
    /// The speed loop has failed: the motor accelerates at this rate (rev/s^2).
    pub runaway_accel: Option<f64>,
    pub overcurrent: bool,
    pub encoder: bool,
}

impl Drive {
    pub fn new(p: DriveParams, seed: u64) -> Self {
        Self {
            p,
            speed: 0.0,
            angle: 0.0,
            latched: None,
            history: VecDeque::new(),
            in_force: DriveCommand::default(),
            prev_enable: false,
            state: DriveState::Disabled,
            faults: DriveFaults::default(),
            estop: false,
            last_heartbeat_ns: None,
            last_sync_ns: None,
            encoder_broken: false,
            noise: Gauss::new(seed),
        }
    }

    /// The drive electronics reset; the cylinder keeps turning and coasts.
    pub fn reboot(&mut self) {
        let (speed, angle, p) = (self.speed, self.angle, self.p);
        let noise = self.noise.clone();
        *self = Self::new(p, 0);
        self.noise = noise;
        self.speed = speed;
        self.angle = angle;
    }

    pub fn state(&self) -> DriveState {
        self.state
    }

    pub fn on_controller_heartbeat(&mut self, now_ns: u64) {
        self.last_heartbeat_ns = Some(now_ns);
    }

    /// Latched now, applied at the next SYNC (synchronous RPDO).
    pub fn on_command(&mut self, cmd: DriveCommand) {
        self.latched = Some(cmd);
    }

    pub fn on_emergency_stop(&mut self) {
        self.estop = true;
    }

    fn heartbeat_present(&self, now_ns: u64) -> bool {
        self.last_heartbeat_ns
            .is_some_and(|t| now_ns.saturating_sub(t) <= HEARTBEAT_TIMEOUT_NS)
    }

    /// SYNC reception: apply the latched command (`late_ticks` SYNCs late
    /// under `drive-late-ack`), then latch speed and angle for the answer.
    pub fn on_sync(&mut self, now_ns: u64, sync_counter: u8, late_ticks: usize) -> DriveStatus {
        self.last_sync_ns = Some(now_ns);
        self.history.push_back(self.latched.take());
        while self.history.len() > COMMAND_HISTORY {
            self.history.pop_front();
        }
        let idx = self.history.len().checked_sub(1 + late_ticks);
        if let Some(Some(cmd)) = idx.and_then(|i| self.history.get(i)).copied() {
            self.apply(cmd, now_ns);
        }
        let noise = self.p.encoder_noise_rev_per_s * self.noise.next();
        let measured = if self.encoder_broken {
            0.0
        } else {
            self.speed + noise
        };
        DriveStatus {
            // The frame's i16 range is far above any real speed; clamp
            // rather than fail on a runaway.
            speed_rev_per_s: measured.clamp(-65.5, 65.5),
            cylinder_angle_rad: self.angle.rem_euclid(TAU),
            state: self.state,
            faults: self.faults,
            command_counter_ack: self.in_force.command_counter,
            sync_counter,
        }
    }

    fn apply(&mut self, cmd: DriveCommand, now_ns: u64) {
        let rising = cmd.enable && !self.prev_enable;
        self.prev_enable = cmd.enable;
        self.in_force = cmd;
        if rising && self.heartbeat_present(now_ns) && self.speed < self.p.overspeed_trip_rev_per_s
        {
            self.faults = DriveFaults::default();
            self.estop = false;
        }
        self.update_state();
    }

    /// One plant step: protections, speed dynamics, angle integration.
    pub fn step(&mut self, now_ns: u64, dt_s: f64, failures: DriveFailures) {
        let runaway_accel = failures.runaway_accel;
        // Both latch like the other faults: they clear on an enable edge once gone.
        self.faults.overcurrent |= failures.overcurrent;
        self.faults.encoder |= failures.encoder;
        self.encoder_broken = failures.encoder;
        let armed_lost =
            |t: Option<u64>, limit: u64| t.is_some_and(|t| now_ns.saturating_sub(t) > limit);
        if armed_lost(self.last_heartbeat_ns, HEARTBEAT_TIMEOUT_NS)
            || armed_lost(self.last_sync_ns, SYNC_TIMEOUT_NS)
        {
            self.faults.heartbeat_lost = true;
        }
        if self.speed > self.p.overspeed_trip_rev_per_s {
            self.faults.overspeed = true;
        }
        self.update_state();

        let p = &self.p;
        let accel = match (runaway_accel, self.state) {
            // The speed loop has failed: the motor accelerates whatever it
            // is told, until the overspeed trip cuts the power.
            (Some(a), _) if !self.faults.overspeed => a,
            (_, DriveState::Fault | DriveState::Stopping) => -p.quick_stop_decel_rev_per_s2,
            (_, DriveState::Disabled) => {
                // No torque: the cylinder coasts down on bearing and air drag.
                -(self.speed / (4.0 * p.time_constant_s))
            }
            _ => {
                let target = self
                    .in_force
                    .speed_setpoint_rev_per_s
                    .clamp(0.0, p.max_speed_rev_per_s);
                ((target - self.speed) / p.time_constant_s)
                    .clamp(-p.max_accel_rev_per_s2, p.max_accel_rev_per_s2)
            }
        };
        let mut next = self.speed + accel * dt_s;
        if accel < 0.0 && runaway_accel.is_none() {
            // Ramps end at standstill; the cylinder turns one way only.
            next = next.max(0.0);
        }
        self.angle += TAU * 0.5 * (self.speed + next) * dt_s;
        self.speed = next;
        self.update_state();
    }

    fn update_state(&mut self) {
        let moving = self.speed > self.p.standstill_rev_per_s;
        self.state = if self.faults.any() {
            DriveState::Fault
        } else if self.estop || self.in_force.quick_stop {
            if moving {
                DriveState::Stopping
            } else {
                DriveState::Disabled
            }
        } else if !self.in_force.enable {
            DriveState::Disabled
        } else if self.in_force.speed_setpoint_rev_per_s > 0.0 || moving {
            DriveState::Running
        } else {
            DriveState::Ready
        };
    }

    /// Gust frequency the cylinder makes at its current speed.
    pub fn gust_frequency_hz(&self) -> f64 {
        self.p.frequency_ratio * self.speed.max(0.0)
    }

    /// Gust phase: `frequency_ratio` gust cycles per revolution.
    pub fn gust_phase_rad(&self) -> f64 {
        self.p.frequency_ratio * self.angle
    }
}
