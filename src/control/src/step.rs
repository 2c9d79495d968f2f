//! The pure control step: frames in, frames and a TickRecord out. No I/O, no clock, no
//! allocation after construction (time is tick × 3 906 250 ns).

use gustrig_frames::{
    DriveCommand, DriveState, EmergencyStop, Frame, Heartbeat, NmtState, NodeId, RawFrame,
    StopReason, SyncTick, TunnelSetpoint, timing,
};

use super::clearance::{ClearanceStop, ClearanceVerdict};
use super::plan::{Excitation, Segment, TestPlan};
use super::record::{Event, N_CHANNELS, Phase, PreArmFailure, SupervisorState, TickRecord, Trip};
use gustrig_frames::BusEvent;

pub const TICK_NS: u64 = timing::SYNC_PERIOD_NS;
const TICK_HZ: f64 = 256.0;
/// Frames the step may emit in one tick: SYNC, drive command, heartbeat, emergency stop,
/// tunnel setpoint.
pub const MAX_TX: usize = 5;
/// The step's behaviour revision, logged in the control limits. Replay rebuilds the step of
/// the revision a session was written with, so older sessions still verify bit for bit.
/// 1: the command counter advances on every DRIVE_COMMAND frame (firmware README), so an
/// ignored command is caught within the ack deadline even while the setpoint is steady.
pub const STEP_REVISION: u32 = 1;
/// README: EMERGENCY_STOP repeats every 100 ms while its condition is latched.
const ESTOP_REPEAT_TICKS: u64 = 26;
/// How long the drive has to report its latched fault gone after the clearing enable edge.
const FAULT_CLEAR_TICKS: u64 = 64;
/// How long a recorded clearance step waits for the analysis's verdict before the margin
/// counts as unknown and the run trips (30 s; one analysis takes well under 1 s).
pub const CLEARANCE_VERDICT_TICKS: u64 = 30 * 256;

/// Limits and timeouts, resolved from the rig config before the loop starts.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControlLimits {
    pub gust_frequency_ratio: f64,
    pub max_rsc_speed_rev_per_s: f64,
    pub max_tip_accel_mps2: f64,
    pub max_root_displacement_m: f64,
    pub stale_sample_ticks: u32,
    pub heartbeat_timeout_ticks: u32,
    pub drive_ack_timeout_ticks: u32,
    pub max_consecutive_overruns: u32,
    /// Highest airspeed allowed: predicted flutter speed / margin.
    pub airspeed_limit_mps: f64,
    pub airspeed_tolerance_mps: f64,
    pub airspeed_timeout_ticks: u64,
    /// Ticks the drive has to report standstill after a trip before the controller escalates
    /// to EMERGENCY_STOP (`safety.stop_timeout_ms`).
    pub stop_timeout_ticks: u32,
    /// Below this reported speed the cylinder counts as stopped (`safety.stopped_speed_rev_per_s`).
    #[serde(default = "default_stopped_speed")]
    pub stopped_speed_rev_per_s: f64,
    /// Behaviour revision of the step that wrote a session (0: before it was recorded).
    #[serde(default)]
    pub step_revision: u32,
    /// The controller sets the tunnel speed with TUNNEL_SETPOINT (`[tunnel] speed_control =
    /// "setpoint"`); false: someone else does (the operator, or older sessions).
    #[serde(default)]
    pub send_tunnel_setpoint: bool,
}

fn default_stopped_speed() -> f64 {
    0.05
}

/// Operator commands, delivered at most one per tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OperatorCommand {
    #[default]
    None,
    Start,
    Pause,
    Resume,
    Abort,
    /// Re-arm after a trip: the pre-arm checks run first; the trip clears only if they pass.
    Rearm,
}

/// What the runner hands the step each tick.
#[derive(Debug, Clone, Copy)]
pub struct TickInputs<'a> {
    pub frames: &'a [RawFrame],
    pub bus_events: &'a [BusEvent],
    pub operator: OperatorCommand,
    /// The previous period overran its deadline (real clock only).
    pub overrun: bool,
    pub logger_failed: bool,
    /// The live flutter analysis's answer to a recorded clearance step.
    pub clearance: Option<ClearanceVerdict>,
}

#[derive(Debug, Clone, Copy)]
pub struct TickOutputs {
    pub tx: [Option<RawFrame>; MAX_TX],
    pub record: TickRecord,
    pub event: Option<Event>,
}

#[derive(Debug, Clone, Copy, Default)]
struct NodeWatch {
    last_heartbeat_tick: Option<u64>,
    state: NmtState,
    ever_operational: bool,
}

const NODES: [NodeId; 3] = [NodeId::Daq, NodeId::Drive, NodeId::Tunnel];

/// The controller's whole state. Clone it to fork a replay.
#[derive(Debug, Clone)]
pub struct Controller {
    limits: ControlLimits,
    segments: Vec<Segment>,
    tick: u64,
    sync_counter: u8,
    state: SupervisorState,
    phase: Phase,
    segment: usize,
    phase_tick: u64,
    values: [f64; N_CHANNELS],
    sample_tick: [Option<u64>; N_CHANNELS],
    saturated_mask: u8,
    fault_mask: u8,
    airspeed_mps: f64,
    airspeed_tick: Option<u64>,
    airdata_fault: bool,
    drive_speed: f64,
    cylinder_angle: f64,
    drive_state: DriveState,
    drive_fault: bool,
    drive_ack: u8,
    cmd: DriveCommand,
    /// Tick at which each command counter value was issued: the ack deadline runs from the
    /// oldest command the drive has not acknowledged yet.
    cmd_sent_tick: [u64; 256],
    nodes: [NodeWatch; 3],
    consecutive_overruns: u32,
    overruns: u32,
    trip: Option<Trip>,
    stop_tick: u64,
    pending_event: Option<Event>,
    /// A second event of the same tick (a segment finished and the next one's prompt
    /// began), reported in the next tick instead of lost.
    deferred_event: Option<Event>,
    /// Arming: where the request came from (Safe or Latched), when, and whether the drive's
    /// fault has been seen cleared.
    arm_from: SupervisorState,
    arm_tick: u64,
    fault_cleared: bool,
    /// EMERGENCY_STOP being broadcast: its reason and when it was last sent.
    estop_reason: Option<StopReason>,
    estop_sent_tick: u64,
    /// Idle watch: what has already been reported, so each idle fault is one event.
    idle_drive_fault: bool,
    idle_lost: [bool; 3],
    /// The airspeed the plan asks of the tunnel (the last point's while holding).
    tunnel_target_mps: Option<f64>,
    tunnel_counter: u8,
    /// Clearance: the current step, its airspeed, the step an `Ask` verdict offers, whether
    /// the clearance has ended, and the highest airspeed any clearance step was cleared to.
    clearance_step: u32,
    clearance_airspeed_mps: f64,
    clearance_offer_mps: Option<f64>,
    clearance_done: bool,
    cleared_airspeed_mps: f64,
}

fn node_slot(n: NodeId) -> Option<usize> {
    NODES.iter().position(|x| *x == n)
}

impl Controller {
    pub fn new(plan: &TestPlan, limits: ControlLimits) -> Self {
        Self {
            limits,
            segments: plan.segments.clone(),
            tick: 0,
            sync_counter: 0,
            state: SupervisorState::Safe,
            phase: Phase::Idle,
            segment: 0,
            phase_tick: 0,
            values: [0.0; N_CHANNELS],
            sample_tick: [None; N_CHANNELS],
            saturated_mask: 0,
            fault_mask: 0,
            airspeed_mps: 0.0,
            airspeed_tick: None,
            airdata_fault: false,
            drive_speed: 0.0,
            cylinder_angle: 0.0,
            drive_state: DriveState::Disabled,
            drive_fault: false,
            drive_ack: 0,
            cmd: DriveCommand {
                enable: false,
                quick_stop: false,
                speed_setpoint_rev_per_s: 0.0,
                command_counter: 0,
            },
            cmd_sent_tick: [0; 256],
            nodes: [NodeWatch::default(); 3],
            consecutive_overruns: 0,
            overruns: 0,
            trip: None,
            stop_tick: 0,
            pending_event: None,
            deferred_event: None,
            arm_from: SupervisorState::Safe,
            arm_tick: 0,
            fault_cleared: false,
            estop_reason: None,
            estop_sent_tick: 0,
            idle_drive_fault: false,
            idle_lost: [false; 3],
            tunnel_target_mps: None,
            tunnel_counter: 0,
            clearance_step: 0,
            clearance_airspeed_mps: 0.0,
            clearance_offer_mps: None,
            clearance_done: false,
            cleared_airspeed_mps: 0.0,
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }
    /// The clearance step the controller is at (0 outside a clearance).
    pub fn clearance_step(&self) -> u32 {
        self.clearance_step
    }

    /// The airspeed the current segment asks of the tunnel: a clearance's current step, or
    /// the point's airspeed (None for holds).
    fn target_airspeed(&self) -> Option<f64> {
        let seg = self.segments.get(self.segment)?;
        if seg.clearance.is_some() {
            Some(self.clearance_airspeed_mps)
        } else {
            seg.airspeed_mps
        }
    }

    pub fn limits(&self) -> &ControlLimits {
        &self.limits
    }
    pub fn state(&self) -> SupervisorState {
        self.state
    }
    pub fn tick(&self) -> u64 {
        self.tick
    }
    /// The plan segment the controller is at (= the number of segments when complete).
    pub fn segment_index(&self) -> usize {
        self.segment
    }
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }
    pub fn trip(&self) -> Option<Trip> {
        self.trip
    }

    fn event(&mut self, e: Event) {
        // One event per tick; a trip always wins over bookkeeping events.
        match self.pending_event {
            None => self.pending_event = Some(e),
            Some(_) if matches!(e, Event::Tripped { .. }) => self.pending_event = Some(e),
            // A second bookkeeping event (the next segment's start or prompt) comes a tick
            // later rather than never: the operator must see a prompt.
            Some(_) => {
                if self.deferred_event.is_none() {
                    self.deferred_event = Some(e);
                }
            }
        }
    }

    fn trip_now(&mut self, t: Trip) {
        if matches!(
            self.state,
            SupervisorState::Aborting | SupervisorState::Latched
        ) {
            return;
        }
        self.trip = Some(t);
        self.state = SupervisorState::Aborting;
        self.stop_tick = self.tick;
        self.event(Event::Tripped { trip: t });
        // README: a lost DAQ or drive is stopped by EMERGENCY_STOP as well as the quick stop,
        // since the drive may not be hearing DRIVE_COMMAND any more.
        if let Trip::HeartbeatLost { node } = t
            && (node == NodeId::Daq as u8 || node == NodeId::Drive as u8)
        {
            self.start_estop(StopReason::HeartbeatLost);
        }
    }

    fn start_estop(&mut self, reason: StopReason) {
        if self.estop_reason.is_none() {
            self.estop_reason = Some(reason);
            // Sent this very tick: the repeat runs from one period before now.
            self.estop_sent_tick = self.tick.wrapping_sub(ESTOP_REPEAT_TICKS);
        }
    }

    fn running_plan(&self) -> bool {
        matches!(
            self.state,
            SupervisorState::Running | SupervisorState::Holding | SupervisorState::Armed
        )
    }

    fn drive_stopped(&self) -> bool {
        self.drive_speed.abs() < self.limits.stopped_speed_rev_per_s
            && matches!(
                self.drive_state,
                DriveState::Disabled | DriveState::Ready | DriveState::Fault
            )
    }

    fn ingest(&mut self, frames: &[RawFrame]) -> u16 {
        let mut errors = 0u16;
        let expected_sync = self.sync_counter.wrapping_sub(1);
        for raw in frames {
            let Ok(frame) = Frame::decode(raw) else {
                errors = errors.saturating_add(1);
                continue;
            };
            match frame {
                Frame::DaqSampleA(a) => {
                    if let Some(at) = self.sampled_at(expected_sync, a.sync_counter) {
                        self.put(0, a.root_displacement_m, a.root_displacement_status, at);
                        self.put(
                            1,
                            a.midspan_flap_accel_mps2,
                            a.midspan_flap_accel_status,
                            at,
                        );
                        self.put(2, a.tip_flap_accel_mps2, a.tip_flap_accel_status, at);
                    }
                }
                Frame::DaqSampleB(b) => {
                    if let Some(at) = self.sampled_at(expected_sync, b.sync_counter) {
                        self.put(3, b.tip_lag_accel_mps2, b.tip_lag_accel_status, at);
                        self.put(4, b.body_flap_accel_mps2, b.body_flap_accel_status, at);
                        if b.gust_probe_present {
                            self.put(5, b.gust_angle_rad, b.gust_angle_status, at);
                        }
                    }
                }
                Frame::DriveStatus(d) => {
                    self.drive_speed = d.speed_rev_per_s;
                    self.cylinder_angle = d.cylinder_angle_rad;
                    self.drive_state = d.state;
                    self.drive_ack = d.command_counter_ack;
                    self.drive_fault = d.state == DriveState::Fault;
                }
                Frame::TunnelStatus(t) => {
                    self.airspeed_mps = t.airspeed_mps;
                    self.airspeed_tick = Some(self.tick);
                    self.airdata_fault = t.airdata_fault;
                }
                Frame::Heartbeat(h) => self.heartbeat(h),
                Frame::EmergencyStop(EmergencyStop { source_node, .. }) => {
                    self.trip_now(Trip::EmergencyStop { source_node });
                }
                // Samples of another SYNC (late or duplicated) are not this tick's sample.
                _ => {}
            }
        }
        errors
    }

    /// The tick a sample stands for, by the SYNC it echoes. From step revision 1 a late sample
    /// still counts while it is younger than `stale_sample_ticks` periods, so that the stale
    /// interlock means what its name says (no sample of the last N SYNCs) instead of tripping
    /// on a few milliseconds of DAQ delay; before, only the previous SYNC's answer counted.
    fn sampled_at(&self, expected_sync: u8, echoed: u8) -> Option<u64> {
        let late = u64::from(expected_sync.wrapping_sub(echoed));
        let allowed = if self.limits.step_revision >= 1 {
            u64::from(self.limits.stale_sample_ticks).min(64)
        } else {
            0
        };
        (late <= allowed && late <= self.tick).then(|| self.tick - late)
    }

    fn put(&mut self, ch: usize, v: f64, st: gustrig_frames::ChannelStatus, at: u64) {
        // A late frame never replaces a newer sample.
        if self.sample_tick[ch].is_some_and(|t| t > at) {
            return;
        }
        self.values[ch] = v;
        self.sample_tick[ch] = Some(at);
        let bit = 1u8 << ch;
        self.saturated_mask = (self.saturated_mask & !bit) | if st.saturated { bit } else { 0 };
        self.fault_mask = (self.fault_mask & !bit) | if st.fault { bit } else { 0 };
    }

    fn heartbeat(&mut self, h: Heartbeat) {
        let Some(i) = node_slot(h.node) else { return };
        let w = &mut self.nodes[i];
        w.last_heartbeat_tick = Some(self.tick);
        let rebooted = w.ever_operational && h.state == NmtState::BootUp;
        let left_operational = w.state == NmtState::Operational && h.state != NmtState::Operational;
        w.state = h.state;
        if h.state == NmtState::Operational {
            w.ever_operational = true;
        }
        if self.running_plan() {
            if rebooted {
                self.trip_now(Trip::UnexpectedBootUp { node: h.node as u8 });
            }
        } else if left_operational {
            // Noticed now, not at the next arming.
            self.event(Event::NodeFault {
                node: h.node as u8,
                state: h.state as u8,
            });
        }
    }

    fn pre_arm(&self) -> Result<(), PreArmFailure> {
        for (i, n) in NODES.iter().enumerate() {
            let w = &self.nodes[i];
            let alive = w
                .last_heartbeat_tick
                .is_some_and(|t| self.tick - t <= u64::from(self.limits.heartbeat_timeout_ticks));
            if !alive || w.state != NmtState::Operational {
                return Err(PreArmFailure::NodeNotOperational { node: *n as u8 });
            }
        }
        if self.sample_tick[..5].iter().any(|t| t.is_none()) {
            return Err(PreArmFailure::NoFreshSamples);
        }
        for ch in [0u8, 2] {
            if self.fault_mask & (1 << ch) != 0 {
                return Err(PreArmFailure::SensorFault { channel: ch });
            }
        }
        // An interlock that would trip the moment the plan runs refuses arming instead.
        let over = [
            self.values[0].abs() > self.limits.max_root_displacement_m,
            false,
            self.values[2].abs() > self.limits.max_tip_accel_mps2,
        ];
        for ch in [0u8, 2] {
            if self.saturated_mask & (1 << ch) != 0 || over[usize::from(ch)] {
                return Err(PreArmFailure::OverLimit { channel: ch });
            }
        }
        if self.airdata_fault {
            return Err(PreArmFailure::AirdataFault);
        }
        if self.drive_fault {
            return Err(PreArmFailure::NodeFaulted {
                node: NodeId::Drive as u8,
                state: self.drive_state as u8,
            });
        }
        Ok(())
    }

    /// Faults that arise while no plan runs are reported at once, one event each.
    fn watch_idle(&mut self) {
        if self.running_plan() {
            self.idle_drive_fault = self.drive_fault;
            self.idle_lost = [false; 3];
            return;
        }
        if self.drive_fault && !self.idle_drive_fault && self.state != SupervisorState::Arming {
            self.event(Event::NodeFault {
                node: NodeId::Drive as u8,
                state: self.drive_state as u8,
            });
        }
        self.idle_drive_fault = self.drive_fault;
        for (i, n) in NODES.iter().enumerate() {
            let lost = self.nodes[i]
                .last_heartbeat_tick
                .is_some_and(|t| self.tick - t > u64::from(self.limits.heartbeat_timeout_ticks));
            if lost && !self.idle_lost[i] {
                self.event(Event::NodeLost { node: *n as u8 });
            }
            self.idle_lost[i] = lost;
        }
    }

    fn supervise(&mut self, inp: &TickInputs<'_>) {
        for ev in inp.bus_events {
            match ev {
                BusEvent::BusOff => self.trip_now(Trip::BusOff),
                BusEvent::ErrorPassive => self.trip_now(Trip::ErrorPassive),
                _ => {}
            }
        }
        if inp.logger_failed {
            self.trip_now(Trip::LoggerFailure);
        }
        if inp.overrun {
            self.consecutive_overruns += 1;
            self.overruns += 1;
        } else {
            self.consecutive_overruns = 0;
        }
        if !self.running_plan() {
            self.watch_idle();
            return;
        }
        if self.consecutive_overruns > self.limits.max_consecutive_overruns {
            self.trip_now(Trip::LoopOverruns);
        }
        for (i, n) in NODES.iter().enumerate() {
            let late = match self.nodes[i].last_heartbeat_tick {
                Some(t) => self.tick - t > u64::from(self.limits.heartbeat_timeout_ticks),
                None => true,
            };
            if late {
                self.trip_now(Trip::HeartbeatLost { node: *n as u8 });
            }
        }
        for ch in 0..5 {
            let stale = match self.sample_tick[ch] {
                Some(t) => self.tick - t > u64::from(self.limits.stale_sample_ticks),
                None => true,
            };
            if stale {
                self.trip_now(Trip::ChannelStale { channel: ch as u8 });
            }
        }
        if self.values[2].abs() > self.limits.max_tip_accel_mps2 || self.saturated_mask & 0b100 != 0
        {
            self.trip_now(Trip::TipAccelLimit);
        }
        if self.values[0].abs() > self.limits.max_root_displacement_m
            || self.saturated_mask & 1 != 0
        {
            self.trip_now(Trip::RootDisplacementLimit);
        }
        // Channels 0 and 2 feed the displacement and acceleration interlocks above.
        for ch in [0u8, 2] {
            if self.fault_mask & (1 << ch) != 0 {
                self.trip_now(Trip::SensorFault { channel: ch });
            }
        }
        if self.airdata_fault {
            self.trip_now(Trip::AirdataFault);
        }
        if self.drive_speed.abs() > self.limits.max_rsc_speed_rev_per_s {
            self.trip_now(Trip::RscOverspeed);
        }
        // A clearance's steps go past the static rule only as far as they were cleared live.
        let limit = if self.cleared_airspeed_mps > 0.0 {
            self.limits
                .airspeed_limit_mps
                .max(self.cleared_airspeed_mps + 2.0 * self.limits.airspeed_tolerance_mps)
        } else {
            self.limits.airspeed_limit_mps
        };
        if self.airspeed_tick.is_some() && self.airspeed_mps > limit {
            self.trip_now(Trip::AirspeedAboveFlutterMargin);
        }
        if self.drive_fault && self.cmd.enable {
            self.trip_now(Trip::DriveFault);
        }
        let oldest_unacked = self.drive_ack.wrapping_add(1);
        if self.cmd.command_counter != self.drive_ack
            && self.tick - self.cmd_sent_tick[usize::from(oldest_unacked)]
                > u64::from(self.limits.drive_ack_timeout_ticks)
        {
            self.trip_now(Trip::DriveAckTimeout);
        }
    }

    /// Gust frequency the excitation wants now (0 = off).
    fn excitation_hz(&self) -> f64 {
        if self.state != SupervisorState::Running {
            return 0.0;
        }
        let Some(seg) = self.segments.get(self.segment) else {
            return 0.0;
        };
        if !matches!(self.phase, Phase::Settle | Phase::Record) {
            return 0.0;
        }
        match seg.excitation {
            Excitation::Off => 0.0,
            Excitation::Harmonic { frequency_hz } => frequency_hz,
            Excitation::Sweep {
                f1_hz,
                f2_hz,
                period_s,
            } => {
                let t = self.phase_tick as f64 / TICK_HZ;
                let tl = t % period_s;
                f1_hz + (f2_hz - f1_hz) * tl / period_s
            }
        }
    }

    fn start_segment(&mut self) {
        self.phase_tick = 0;
        match self.segments.get(self.segment) {
            None => {
                self.state = SupervisorState::Complete;
                self.phase = Phase::Idle;
                self.event(Event::PlanComplete);
            }
            Some(seg) => {
                if seg.clearance.is_some() {
                    let u = seg.airspeed_mps.unwrap_or(0.0);
                    self.clearance_step = 0;
                    self.clearance_airspeed_mps = u;
                    self.clearance_offer_mps = None;
                    self.clearance_done = false;
                    self.cleared_airspeed_mps = self.cleared_airspeed_mps.max(u);
                }
                self.phase = if seg.prompt.is_some() {
                    Phase::Prompt
                } else if seg.airspeed_mps.is_some() {
                    Phase::WaitAirspeed
                } else {
                    Phase::Record
                };
                if self.phase == Phase::Prompt {
                    self.state = SupervisorState::Holding;
                    self.event(Event::PromptWaiting {
                        segment: self.segment as u32,
                    });
                } else {
                    self.event(Event::SegmentStarted {
                        segment: self.segment as u32,
                    });
                }
            }
        }
    }

    fn advance_plan(&mut self) {
        if self.state != SupervisorState::Running {
            return;
        }
        let Some(seg) = self.segments.get(self.segment) else {
            return;
        };
        let (settle, record, clearance) = (seg.settle_ticks, seg.record_ticks, seg.clearance);
        let target = self.target_airspeed();
        self.phase_tick += 1;
        match self.phase {
            Phase::WaitAirspeed => {
                let u = target.unwrap_or(self.airspeed_mps);
                if (self.airspeed_mps - u).abs() <= self.limits.airspeed_tolerance_mps
                    && self.airspeed_tick.is_some()
                {
                    self.phase = Phase::Settle;
                    self.phase_tick = 0;
                } else if self.phase_tick > self.limits.airspeed_timeout_ticks {
                    self.trip_now(Trip::AirspeedTimeout);
                }
            }
            Phase::Settle => {
                if self.phase_tick >= settle {
                    self.phase = Phase::Record;
                    self.phase_tick = 0;
                    self.event(Event::RecordStarted {
                        segment: self.segment as u32,
                    });
                }
            }
            Phase::Record if clearance.is_some() => {
                if self.phase_tick >= record {
                    self.phase = Phase::Verdict;
                    self.phase_tick = 0;
                    self.event(Event::ClearanceStepRecorded {
                        segment: self.segment as u32,
                        step: self.clearance_step,
                        airspeed_mps: self.airspeed_mps,
                    });
                }
            }
            Phase::Verdict => {
                // Not in the tick of the verdict's own event: the segment's end and the next
                // segment's start need the event slots.
                if self.clearance_done && self.pending_event.is_none() {
                    self.finish_segment();
                } else if self.phase_tick > CLEARANCE_VERDICT_TICKS {
                    self.trip_now(Trip::ClearanceNoVerdict {
                        step: self.clearance_step,
                    });
                }
            }
            Phase::Record => {
                if self.phase_tick >= record {
                    self.finish_segment();
                }
            }
            Phase::Prompt | Phase::Idle => {}
        }
    }

    fn finish_segment(&mut self) {
        self.event(Event::SegmentFinished {
            segment: self.segment as u32,
        });
        self.segment += 1;
        self.start_segment();
    }

    /// A verdict counts only for the step the controller waits at, and only inside the
    /// schedule: the analysis can end a clearance or trip it, never push the tunnel past the
    /// ceiling or back down.
    fn take_verdict(&mut self, v: Option<ClearanceVerdict>) {
        let Some(v) = v else { return };
        let waiting = self.phase == Phase::Verdict
            && !self.clearance_done
            && self.clearance_offer_mps.is_none()
            && matches!(
                self.state,
                SupervisorState::Running | SupervisorState::Holding
            );
        let Some(spec) = self.segments.get(self.segment).and_then(|s| s.clearance) else {
            return;
        };
        if !waiting || v.step() != self.clearance_step {
            return;
        }
        let inside = |u: f64| {
            u.is_finite() && u > self.clearance_airspeed_mps && u <= spec.max_airspeed_mps + 1e-9
        };
        match v {
            ClearanceVerdict::Step {
                next_airspeed_mps, ..
            } if inside(next_airspeed_mps) => self.clearance_next(next_airspeed_mps),
            ClearanceVerdict::Ask {
                next_airspeed_mps, ..
            } if inside(next_airspeed_mps) => {
                self.clearance_offer_mps = Some(next_airspeed_mps);
                self.state = SupervisorState::Holding;
                self.event(Event::ClearanceAsk {
                    segment: self.segment as u32,
                    step: self.clearance_step,
                    airspeed_mps: next_airspeed_mps,
                });
            }
            ClearanceVerdict::Step { .. } | ClearanceVerdict::Ask { .. } => {
                self.clearance_end(ClearanceStop::InvalidVerdict)
            }
            ClearanceVerdict::Stop { reason, .. } => self.clearance_end(reason),
            ClearanceVerdict::Trip { step } => {
                self.trip_now(Trip::ClearanceDampingLow { step });
            }
        }
    }

    fn clearance_next(&mut self, u: f64) {
        self.clearance_step += 1;
        self.clearance_airspeed_mps = u;
        self.cleared_airspeed_mps = self.cleared_airspeed_mps.max(u);
        self.phase = Phase::WaitAirspeed;
        self.phase_tick = 0;
        self.event(Event::ClearanceStepStarted {
            segment: self.segment as u32,
            step: self.clearance_step,
            airspeed_mps: u,
        });
    }

    fn clearance_end(&mut self, reason: ClearanceStop) {
        self.clearance_done = true;
        self.event(Event::ClearanceEnded {
            segment: self.segment as u32,
            step: self.clearance_step,
            reason,
        });
    }

    fn operator(&mut self, c: OperatorCommand) {
        match c {
            OperatorCommand::None => {}
            OperatorCommand::Start | OperatorCommand::Rearm => match self.state {
                SupervisorState::Safe | SupervisorState::Latched => self.request_arm(),
                SupervisorState::Escalated | SupervisorState::Aborting => {
                    self.event(Event::PreArmRefused {
                        reason: PreArmFailure::StopUnconfirmed,
                    });
                }
                _ => {}
            },
            OperatorCommand::Pause => {
                if self.state == SupervisorState::Running {
                    self.state = SupervisorState::Holding;
                    self.event(Event::Paused);
                }
            }
            OperatorCommand::Resume => {
                if self.state == SupervisorState::Holding {
                    self.state = SupervisorState::Running;
                    if self.phase == Phase::Verdict {
                        // An offered step is the operator's to take; otherwise the clearance
                        // goes on waiting for (or finishing after) its verdict.
                        if let Some(u) = self.clearance_offer_mps.take() {
                            self.clearance_next(u);
                        } else {
                            self.phase_tick = 0;
                        }
                    } else if self.phase == Phase::Prompt {
                        self.phase = Phase::Record;
                        self.phase_tick = 0;
                    } else {
                        // The excitation stopped while holding: settle again before recording.
                        self.phase = Phase::WaitAirspeed;
                        self.phase_tick = 0;
                    }
                    self.event(Event::Resumed);
                }
            }
            OperatorCommand::Abort => self.trip_now(Trip::OperatorAbort),
        }
    }

    /// Start or re-arm: the checks that need no drive run first; a faulted drive is then
    /// given the enable edge that clears it (Arming). A trip stays latched, with its reason,
    /// until every check has passed.
    fn request_arm(&mut self) {
        let checks = self.pre_arm();
        match checks {
            Ok(()) => self.arm(),
            Err(PreArmFailure::NodeFaulted { .. }) => {
                self.arm_from = self.state;
                self.arm_tick = self.tick;
                self.fault_cleared = false;
                self.state = SupervisorState::Arming;
            }
            Err(reason) => self.event(Event::PreArmRefused { reason }),
        }
    }

    fn arm(&mut self) {
        // Re-arming after a trip restarts the interrupted segment.
        self.trip = None;
        self.estop_reason = None;
        // A clearance step interrupted by the trip is recorded again from its start.
        self.clearance_offer_mps = None;
        self.state = SupervisorState::Armed;
        self.event(Event::Armed);
    }

    /// Arming: wait for the drive to report its fault gone, then re-run every check.
    fn arming(&mut self) {
        if self.state != SupervisorState::Arming {
            return;
        }
        if !self.drive_fault {
            if !self.fault_cleared {
                self.fault_cleared = true;
                self.event(Event::FaultCleared {
                    node: NodeId::Drive as u8,
                });
                return;
            }
            self.state = self.arm_from;
            self.request_arm();
            if self.state == SupervisorState::Arming {
                self.state = self.arm_from;
            }
        } else if self.tick - self.arm_tick > FAULT_CLEAR_TICKS {
            self.state = self.arm_from;
            self.event(Event::PreArmRefused {
                reason: PreArmFailure::NodeFaulted {
                    node: NodeId::Drive as u8,
                    state: self.drive_state as u8,
                },
            });
        }
    }

    /// After a trip: the stop counts once the drive reports standstill; otherwise escalate.
    fn confirm_stop(&mut self) {
        match self.state {
            // Not in the trip's own tick: its one event is the trip.
            SupervisorState::Aborting | SupervisorState::Escalated
                if self.drive_stopped() && self.tick > self.stop_tick =>
            {
                self.state = SupervisorState::Latched;
                if self.estop_reason == Some(StopReason::DriveFault) {
                    // The escalation's condition is gone; a lost node's stop keeps repeating.
                    self.estop_reason = None;
                }
                self.event(Event::ExcitationStopped);
            }
            SupervisorState::Aborting
                if self.tick - self.stop_tick > u64::from(self.limits.stop_timeout_ticks) =>
            {
                self.state = SupervisorState::Escalated;
                self.start_estop(StopReason::DriveFault);
                self.event(Event::ExcitationNotStopped);
            }
            _ => {}
        }
    }

    fn command(&mut self) {
        let f = self.excitation_hz();
        let aborting = matches!(
            self.state,
            SupervisorState::Aborting | SupervisorState::Latched | SupervisorState::Escalated
        );
        let want = DriveCommand {
            // Arming: the rising edge of enable (at zero speed) clears a latched drive fault.
            enable: (f > 0.0 || self.state == SupervisorState::Arming) && !aborting,
            quick_stop: aborting,
            speed_setpoint_rev_per_s: if aborting {
                0.0
            } else {
                (f / self.limits.gust_frequency_ratio).min(self.limits.max_rsc_speed_rev_per_s)
            },
            command_counter: self.cmd.command_counter,
        };
        let changed = want.enable != self.cmd.enable
            || want.quick_stop != self.cmd.quick_stop
            || (want.speed_setpoint_rev_per_s - self.cmd.speed_setpoint_rev_per_s).abs() > 1e-9;
        if changed || self.limits.step_revision >= 1 {
            let counter = self.cmd.command_counter.wrapping_add(1);
            self.cmd_sent_tick[usize::from(counter)] = self.tick;
            self.cmd = DriveCommand {
                command_counter: counter,
                ..want
            };
        }
    }

    /// TUNNEL_SETPOINT at 16 Hz, half-way between TUNNEL_STATUS answers: the current point's
    /// airspeed while a plan runs; after it (complete or tripped) the tunnel is released to
    /// hold its speed, as it is before the plan starts.
    fn tunnel_setpoint(&mut self) -> Option<RawFrame> {
        if !self.limits.send_tunnel_setpoint
            || self.sync_counter % 16 != timing::TUNNEL_SETPOINT_SYNC_PHASE
        {
            return None;
        }
        if self.running_plan()
            && let Some(u) = self.target_airspeed()
        {
            self.tunnel_target_mps = Some(u);
        }
        let regulate = self.running_plan() && self.tunnel_target_mps.is_some();
        self.tunnel_counter = self.tunnel_counter.wrapping_add(1);
        TunnelSetpoint {
            airspeed_setpoint_mps: if regulate {
                self.tunnel_target_mps.unwrap_or(0.0)
            } else {
                self.airspeed_mps.clamp(0.0, 655.35)
            },
            regulate,
            setpoint_counter: self.tunnel_counter,
        }
        .encode()
        .ok()
    }

    /// One tick. `inputs.frames` are the frames received since the previous tick.
    pub fn step(&mut self, inputs: &TickInputs<'_>) -> TickOutputs {
        self.pending_event = self.deferred_event.take();
        let decode_errors = self.ingest(inputs.frames);
        // Armed lasts one whole tick (visible in the record) before the plan starts.
        let was_armed = self.state == SupervisorState::Armed;
        self.operator(inputs.operator);
        self.take_verdict(inputs.clearance);
        if was_armed && self.state == SupervisorState::Armed {
            self.state = SupervisorState::Running;
            if self.phase == Phase::Idle || self.segment >= self.segments.len() {
                self.segment = self.segment.min(self.segments.len());
                self.start_segment();
            } else {
                self.phase = Phase::WaitAirspeed;
                self.phase_tick = 0;
            }
        } else {
            self.advance_plan();
        }
        self.supervise(inputs);
        self.arming();
        self.confirm_stop();
        self.command();

        let mut tx = [None; MAX_TX];
        tx[0] = SyncTick {
            sync_counter: self.sync_counter,
        }
        .encode()
        .ok();
        tx[1] = self.cmd.encode().ok();
        // 50 ms controller heartbeat: every 12.8 ticks, so every 12th tick (46.9 ms).
        if self.tick.is_multiple_of(12) {
            tx[2] = Heartbeat {
                node: NodeId::Controller,
                state: NmtState::Operational,
            }
            .encode()
            .ok();
        }
        if let Some(reason) = self.estop_reason
            && self.tick.wrapping_sub(self.estop_sent_tick) >= ESTOP_REPEAT_TICKS
        {
            self.estop_sent_tick = self.tick;
            tx[3] = EmergencyStop {
                source_node: NodeId::Controller as u8,
                reason,
            }
            .encode()
            .ok();
        }
        tx[4] = self.tunnel_setpoint();
        let mut rec = TickRecord {
            tick: self.tick,
            time_ns: self.tick * TICK_NS,
            state: self.state,
            phase: self.phase,
            segment: self.segment as u32,
            recording: self.state == SupervisorState::Running && self.phase == Phase::Record,
            trip: self.trip,
            values: self.values,
            sample_age_ticks: [u32::MAX; N_CHANNELS],
            saturated_mask: self.saturated_mask,
            fault_mask: self.fault_mask,
            airspeed_mps: self.airspeed_mps,
            target_airspeed_mps: self.target_airspeed().unwrap_or(self.airspeed_mps),
            drive_speed_rev_per_s: self.drive_speed,
            cylinder_angle_rad: self.cylinder_angle,
            drive_state: self.drive_state as u8,
            gust_frequency_hz: self.drive_speed * self.limits.gust_frequency_ratio,
            cmd_enable: self.cmd.enable,
            cmd_quick_stop: self.cmd.quick_stop,
            cmd_speed_rev_per_s: self.cmd.speed_setpoint_rev_per_s,
            cmd_counter: self.cmd.command_counter,
            frames_rx: inputs.frames.len().min(u16::MAX as usize) as u16,
            decode_errors,
            overruns: self.overruns,
        };
        for (age, t) in rec.sample_age_ticks.iter_mut().zip(self.sample_tick) {
            if let Some(t) = t {
                *age = (self.tick - t).min(u64::from(u32::MAX)) as u32;
            }
        }
        self.tick += 1;
        self.sync_counter = self.sync_counter.wrapping_add(1);
        TickOutputs {
            tx,
            record: rec,
            event: self.pending_event,
        }
    }
}
