//! What one control tick produces: the TickRecord (logged, replayed, compared bit for bit) and
//! events. Plain `Copy` data so the step can emit it without allocating.

use serde::{Deserialize, Serialize};

use super::clearance::ClearanceStop;

/// Channels of the DAQ node, in record order.
pub const CHANNELS: [&str; 6] = [
    "root_displacement_m",
    "midspan_flap_accel_mps2",
    "tip_flap_accel_mps2",
    "tip_lag_accel_mps2",
    "body_flap_accel_mps2",
    "gust_angle_rad",
];
pub const N_CHANNELS: usize = CHANNELS.len();

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Default, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum SupervisorState {
    /// Excitation off, waiting for the operator to start (pre-arm checks run here).
    #[default]
    Safe,
    /// Start requested with the drive in its latched fault state: the controller sends the
    /// enable edge the firmware README prescribes to clear it and waits for the drive to
    /// report the fault gone before it re-runs the pre-arm checks.
    Arming,
    /// Start requested and pre-arm checks passed; the plan begins on the next tick.
    Armed,
    Running,
    /// Operator pause or prompt: excitation off, plan position kept.
    Holding,
    /// A trip: quick-stop commanded, waiting for the drive to stop.
    Aborting,
    /// Stopped after a trip, confirmed by the drive; only a re-arm (which re-runs the pre-arm
    /// checks) leaves it.
    Latched,
    /// A trip whose stop the drive did not confirm within `stop_timeout_ticks`:
    /// EMERGENCY_STOP is broadcast every 100 ms until the drive reports standstill (then
    /// Latched). The operator must act on the rig itself.
    Escalated,
    /// The plan completed.
    Complete,
}

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Default, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    #[default]
    Idle,
    WaitAirspeed,
    Settle,
    Record,
    Prompt,
    /// A clearance step is recorded; excitation off at its airspeed until the live analysis
    /// answers (or, after `Ask`, the operator).
    Verdict,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "trip")]
pub enum Trip {
    ChannelStale {
        channel: u8,
    },
    /// The DAQ's self-test flags a channel an interlock watches (root displacement, tip
    /// acceleration): that interlock is blind.
    SensorFault {
        channel: u8,
    },
    /// The tunnel's air data failed its self-test: the flutter-margin interlock is blind.
    AirdataFault,
    HeartbeatLost {
        node: u8,
    },
    UnexpectedBootUp {
        node: u8,
    },
    DriveAckTimeout,
    DriveFault,
    BusOff,
    ErrorPassive,
    TipAccelLimit,
    RootDisplacementLimit,
    RscOverspeed,
    AirspeedAboveFlutterMargin,
    AirspeedTimeout,
    LoopOverruns,
    LoggerFailure,
    OperatorAbort,
    EmergencyStop {
        source_node: u8,
    },
    /// A clearance step's measured damping fell below `safety.min_damping_ratio`.
    ClearanceDampingLow {
        step: u32,
    },
    /// The clearance analysis gave no verdict in time: the margin is unknown.
    ClearanceNoVerdict {
        step: u32,
    },
}

impl Trip {
    pub fn describe(&self) -> String {
        match self {
            Trip::ChannelStale { channel } => format!(
                "channel {} stale",
                CHANNELS.get(usize::from(*channel)).copied().unwrap_or("?")
            ),
            Trip::SensorFault { channel } => format!(
                "channel {} flagged faulty by the DAQ",
                CHANNELS.get(usize::from(*channel)).copied().unwrap_or("?")
            ),
            Trip::AirdataFault => "tunnel air data failed its self-test".into(),
            Trip::HeartbeatLost { node } => format!("heartbeat of node 0x{node:02X} lost"),
            Trip::UnexpectedBootUp { node } => format!("node 0x{node:02X} rebooted"),
            Trip::DriveAckTimeout => "drive did not acknowledge the command in time".into(),
            Trip::DriveFault => "drive reports a fault".into(),
            Trip::BusOff => "CAN bus-off".into(),
            Trip::ErrorPassive => "CAN error-passive".into(),
            Trip::TipAccelLimit => "tip acceleration over its hard limit".into(),
            Trip::RootDisplacementLimit => "root displacement over its hard limit".into(),
            Trip::RscOverspeed => "RSC speed over its limit".into(),
            Trip::AirspeedAboveFlutterMargin => {
                "airspeed above the allowed fraction of the predicted flutter speed".into()
            }
            Trip::AirspeedTimeout => "tunnel did not reach the point's airspeed in time".into(),
            Trip::LoopOverruns => "too many consecutive loop overruns".into(),
            Trip::LoggerFailure => "logger failure (no record means no valid test)".into(),
            Trip::OperatorAbort => "operator abort".into(),
            Trip::EmergencyStop { source_node } => {
                format!("emergency stop from node 0x{source_node:02X}")
            }
            Trip::ClearanceDampingLow { step } => {
                format!("clearance step {step}: measured damping below safety.min_damping_ratio")
            }
            Trip::ClearanceNoVerdict { step } => {
                format!("clearance step {step}: the flutter analysis gave no verdict in time")
            }
        }
    }
}

/// Discrete happenings of a tick (at most one per tick; the record carries the state anyway).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum Event {
    Armed,
    PreArmRefused {
        reason: PreArmFailure,
    },
    SegmentStarted {
        segment: u32,
    },
    RecordStarted {
        segment: u32,
    },
    SegmentFinished {
        segment: u32,
    },
    PromptWaiting {
        segment: u32,
    },
    Paused,
    Resumed,
    Tripped {
        trip: Trip,
    },
    /// The drive reported standstill after a trip: the stop is confirmed.
    ExcitationStopped,
    /// The drive did not confirm the stop in time: escalated to EMERGENCY_STOP.
    ExcitationNotStopped,
    PlanComplete,
    /// A node faulted or left operational while no plan was running (state: the drive's
    /// DRIVE_STATUS state, or the node's NMT state).
    NodeFault {
        node: u8,
        state: u8,
    },
    /// A node's heartbeat stopped while no plan was running.
    NodeLost {
        node: u8,
    },
    /// The drive's latched fault was cleared by the enable edge at arming.
    FaultCleared {
        node: u8,
    },
    /// A clearance step is recorded: the live analysis starts on it.
    ClearanceStepRecorded {
        segment: u32,
        step: u32,
        airspeed_mps: f64,
    },
    /// The verdict cleared the next step: the tunnel goes to its airspeed.
    ClearanceStepStarted {
        segment: u32,
        step: u32,
        airspeed_mps: f64,
    },
    /// The verdict asks the operator (estimates disagree): resume takes the step.
    ClearanceAsk {
        segment: u32,
        step: u32,
        airspeed_mps: f64,
    },
    /// The clearance ended without a trip (the plan goes on).
    ClearanceEnded {
        segment: u32,
        step: u32,
        reason: ClearanceStop,
    },
}

impl Event {
    /// A sentence for the operator (segment numbers from 0; the runners add the labels).
    pub fn describe(&self) -> String {
        match self {
            Event::Armed => "armed: pre-arm checks passed".into(),
            Event::PreArmRefused { reason } => format!("arming refused: {}", reason.describe()),
            Event::SegmentStarted { segment } => format!("point segment {segment} started"),
            Event::RecordStarted { segment } => format!("recording segment {segment}"),
            Event::SegmentFinished { segment } => format!("segment {segment} finished"),
            Event::PromptWaiting { segment } => {
                format!("segment {segment} waits for the operator")
            }
            Event::Paused => "paused by the operator".into(),
            Event::Resumed => "resumed by the operator".into(),
            Event::Tripped { trip } => format!("TRIP: {}", trip.describe()),
            Event::ExcitationStopped => "excitation stopped: the drive reports standstill".into(),
            Event::ExcitationNotStopped => "EXCITATION NOT STOPPED: the drive did not report \
                standstill in time; EMERGENCY_STOP is being broadcast"
                .into(),
            Event::PlanComplete => "plan complete".into(),
            Event::NodeFault { node, state } => {
                format!("node 0x{node:02X} reports state {state} while idle")
            }
            Event::NodeLost { node } => format!("heartbeat of node 0x{node:02X} lost while idle"),
            Event::FaultCleared { node } => {
                format!("node 0x{node:02X}: latched fault cleared by the enable edge")
            }
            Event::ClearanceStepRecorded {
                step, airspeed_mps, ..
            } => format!("clearance step {step} recorded at {airspeed_mps:.2} m/s: analysing"),
            Event::ClearanceStepStarted {
                step, airspeed_mps, ..
            } => format!("clearance step {step}: cleared to {airspeed_mps:.2} m/s"),
            Event::ClearanceAsk {
                step, airspeed_mps, ..
            } => format!(
                "clearance step {step}: measured and model flutter estimates disagree; \
                 resume to step to {airspeed_mps:.2} m/s, or abort"
            ),
            Event::ClearanceEnded { step, reason, .. } => {
                format!("clearance ended after step {step}: {}", reason.describe())
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PreArmFailure {
    NodeNotOperational {
        node: u8,
    },
    NoFreshSamples,
    /// An interlock channel is flagged faulty by the DAQ.
    SensorFault {
        channel: u8,
    },
    AirdataFault,
    Latched,
    /// A node stays faulted after the clearing protocol (drive: DRIVE_STATUS state 4).
    NodeFaulted {
        node: u8,
        state: u8,
    },
    /// The previous trip's stop was never confirmed by the drive: it may still be turning.
    StopUnconfirmed,
    /// An interlock channel reads over its hard limit or saturated: arming would trip at once.
    OverLimit {
        channel: u8,
    },
}

impl PreArmFailure {
    /// A sentence for the operator and the event log.
    pub fn describe(&self) -> String {
        match self {
            PreArmFailure::NodeNotOperational { node } => format!(
                "node 0x{node:02X} is not operational (no heartbeat, or not in NMT state 5)"
            ),
            PreArmFailure::NoFreshSamples => {
                "the DAQ has not delivered a sample of every channel yet".into()
            }
            PreArmFailure::SensorFault { channel } => format!(
                "channel {} is flagged faulty by the DAQ",
                CHANNELS.get(usize::from(*channel)).copied().unwrap_or("?")
            ),
            PreArmFailure::AirdataFault => "the tunnel's air data fails its self-test".into(),
            PreArmFailure::Latched => "a trip is latched".into(),
            PreArmFailure::NodeFaulted { node, state } => format!(
                "node 0x{node:02X} stays faulted (reported state {state}) after the enable edge \
                 that clears a latched drive fault"
            ),
            PreArmFailure::OverLimit { channel } => format!(
                "channel {} reads over its hard limit or saturated",
                CHANNELS.get(usize::from(*channel)).copied().unwrap_or("?")
            ),
            PreArmFailure::StopUnconfirmed => "the previous trip's stop was never confirmed by \
                the drive: check that the cylinder is at rest before re-arming"
                .into(),
        }
    }
}

/// Everything the loop decided in one tick (256 Hz), SI units. Replay recomputes these and
/// compares them bit for bit, so every field is a deterministic function of the inputs.
/// `values[i]` and `sample_age_ticks[i]` are the channels of the session's `channels`
/// metadata in order (root_displacement_m, midspan_flap_accel_mps2, tip_flap_accel_mps2,
/// tip_lag_accel_mps2, body_flap_accel_mps2, gust_angle_rad); `/controller/signals` carries
/// them by name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default, schemars::JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct TickRecord {
    pub tick: u64,
    /// tick x 3906250 ns since the session's start.
    pub time_ns: u64,
    pub state: SupervisorState,
    pub phase: Phase,
    /// The plan segment (point) the tick belongs to.
    pub segment: u32,
    /// The point's record window is open: its samples count in its results.
    pub recording: bool,
    /// The latched trip, with its kind under `trip`.
    pub trip: Option<Trip>,
    /// Latest value per channel (SI units, see CHANNELS) and the tick it was sampled at.
    pub values: [f64; N_CHANNELS],
    /// Ticks since each channel's sample; 4294967295: no sample yet.
    pub sample_age_ticks: [u32; N_CHANNELS],
    /// Bit i: channel i saturated.
    pub saturated_mask: u8,
    /// Bit i: channel i flagged faulty by the DAQ.
    pub fault_mask: u8,
    pub airspeed_mps: f64,
    pub target_airspeed_mps: f64,
    /// The RSC drive's reported speed.
    pub drive_speed_rev_per_s: f64,
    /// The RSC cylinder's reported angle.
    pub cylinder_angle_rad: f64,
    /// The drive's DRIVE_STATUS state.
    pub drive_state: u8,
    /// The gust frequency the drive makes: its speed times the rig's gust_frequency_ratio.
    pub gust_frequency_hz: f64,
    /// The drive command sent this tick: enable, quick stop, speed and rolling counter.
    pub cmd_enable: bool,
    pub cmd_quick_stop: bool,
    pub cmd_speed_rev_per_s: f64,
    pub cmd_counter: u8,
    /// Frames received this tick, and those that failed to decode.
    pub frames_rx: u16,
    pub decode_errors: u16,
    /// Missed periods so far.
    pub overruns: u32,
}
