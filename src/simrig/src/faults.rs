//! The fault schedule: `[[fault]]` entries in a TOML file.
//!
//! Read as the rig file is: serde with `deny_unknown_fields`, the path of a
//! rejected value tracked (`serde_path_to_error`) so that every rejection is a
//! [`FaultError`] naming the entry index and the field, then one checking pass
//! over the typed entries for the rules serde cannot state (ranges, which
//! target each kind takes).

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use gustrig_config::RigConfig;
use serde::Deserialize;

use crate::error::FaultError;

/// A node of the virtual rig (the controller is not ours to break).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RigNode {
    Daq,
    Drive,
    Tunnel,
}

impl RigNode {
    pub const ALL: [RigNode; 3] = [Self::Daq, Self::Drive, Self::Tunnel];

    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Daq => "daq",
            Self::Drive => "drive",
            Self::Tunnel => "tunnel",
        }
    }

    #[must_use]
    pub const fn index(self) -> usize {
        self as usize
    }

    #[must_use]
    pub const fn node_id(self) -> gustrig_frames::NodeId {
        match self {
            Self::Daq => gustrig_frames::NodeId::Daq,
            Self::Drive => gustrig_frames::NodeId::Drive,
            Self::Tunnel => gustrig_frames::NodeId::Tunnel,
        }
    }
}

impl fmt::Display for RigNode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for RigNode {
    type Err = ();
    fn from_str(s: &str) -> Result<Self, ()> {
        Self::ALL.into_iter().find(|n| n.as_str() == s).ok_or(())
    }
}

/// What goes wrong. `magnitude` (optional in the file) means, per kind:
///
/// | kind | magnitude | default |
/// | --- | --- | --- |
/// | frame-drop / frame-duplicate | probability per frame | 1 |
/// | frame-delay | extra delay, ms | 5 |
/// | sensor-noise | extra noise rms, channel unit | 10 × the channel's noise_rms |
/// | drive-ignore | >= 1: it ignores EMERGENCY_STOP as well | 0 |
/// | drive-late-ack | extra ticks before a command takes effect | 3 |
/// | drive-overspeed | runaway acceleration, rev/s² | 20 |
/// | tunnel-surge | airspeed step, m/s | 2 |
/// | flutter-onset | final negative-damping rate, 1/s | 40 |
///
/// Other kinds ignore it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// The node's transmitter goes quiet (it still hears the bus).
    NodeSilent,
    /// The node resets: silent for `duration_s` (default 50 ms), then boots.
    NodeReboot,
    FrameDrop,
    FrameDuplicate,
    /// Consecutive frames of the node swap places pairwise.
    FrameReorder,
    FrameDelay,
    /// The channel freezes at its last value; the DAQ's self-test flags it.
    SensorStuck,
    /// The channel is pinned at positive full scale, saturated bit set.
    SensorSaturate,
    SensorNoise,
    /// The drive stops latching DRIVE_COMMAND (its ack goes stale).
    DriveIgnore,
    /// Commands take effect (and are acknowledged) late.
    DriveLateAck,
    /// The motor runs away until the drive's overspeed trip stops it.
    DriveOverspeed,
    /// The drive's current limit trips (`fault_overcurrent`, latched): quick stop, state 4.
    DriveOvercurrent,
    /// The encoder fails (`fault_encoder`, latched): the speed reads 0, quick stop, state 4.
    DriveEncoder,
    /// An air-data sensor fails its self-test: TUNNEL_STATUS sets `airdata_fault`.
    AirdataFault,
    /// The node's controller is bus-off: it neither sends nor hears.
    BusOff,
    TunnelSurge,
    /// Negative damping on the first torsion mode, ramped in over 1 s.
    FlutterOnset,
    /// The controller's own loop misses its deadlines: on the virtual clock the runner reports
    /// an overrun on every tick of the window (rehearses the overrun interlock).
    LoopStall,
    /// Someone presses the node's stop button: it sends EMERGENCY_STOP (reason 1, operator
    /// button) every 100 ms while the window lasts.
    EstopButton,
    /// The controller's own CAN controller goes bus-off (reported at the window's start).
    ControllerBusOff,
    /// The controller's own CAN controller goes error-passive (reported at the window's start).
    ControllerErrorPassive,
}

impl FaultKind {
    pub const ALL: [FaultKind; 22] = [
        Self::NodeSilent,
        Self::NodeReboot,
        Self::FrameDrop,
        Self::FrameDuplicate,
        Self::FrameReorder,
        Self::FrameDelay,
        Self::SensorStuck,
        Self::SensorSaturate,
        Self::SensorNoise,
        Self::DriveIgnore,
        Self::DriveLateAck,
        Self::DriveOverspeed,
        Self::DriveOvercurrent,
        Self::DriveEncoder,
        Self::AirdataFault,
        Self::BusOff,
        Self::TunnelSurge,
        Self::FlutterOnset,
        Self::LoopStall,
        Self::EstopButton,
        Self::ControllerBusOff,
        Self::ControllerErrorPassive,
    ];

    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::NodeSilent => "node-silent",
            Self::NodeReboot => "node-reboot",
            Self::FrameDrop => "frame-drop",
            Self::FrameDuplicate => "frame-duplicate",
            Self::FrameReorder => "frame-reorder",
            Self::FrameDelay => "frame-delay",
            Self::SensorStuck => "sensor-stuck",
            Self::SensorSaturate => "sensor-saturate",
            Self::SensorNoise => "sensor-noise",
            Self::DriveIgnore => "drive-ignore",
            Self::DriveLateAck => "drive-late-ack",
            Self::DriveOverspeed => "drive-overspeed",
            Self::DriveOvercurrent => "drive-overcurrent",
            Self::DriveEncoder => "drive-encoder",
            Self::AirdataFault => "airdata-fault",
            Self::BusOff => "bus-off",
            Self::TunnelSurge => "tunnel-surge",
            Self::FlutterOnset => "flutter-onset",
            Self::LoopStall => "loop-stall",
            Self::EstopButton => "estop-button",
            Self::ControllerBusOff => "controller-bus-off",
            Self::ControllerErrorPassive => "controller-error-passive",
        }
    }

    fn target_rule(self) -> TargetRule {
        use FaultKind::*;
        match self {
            NodeSilent | NodeReboot | FrameDrop | FrameDuplicate | FrameReorder | FrameDelay
            | BusOff | EstopButton => TargetRule::AnyNode,
            SensorStuck | SensorSaturate | SensorNoise => TargetRule::Channel,
            DriveIgnore | DriveLateAck | DriveOverspeed | DriveOvercurrent | DriveEncoder => {
                TargetRule::Fixed(RigNode::Drive)
            }
            TunnelSurge | AirdataFault => TargetRule::Fixed(RigNode::Tunnel),
            FlutterOnset => TargetRule::Plant,
            LoopStall | ControllerBusOff | ControllerErrorPassive => TargetRule::Controller,
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

enum TargetRule {
    /// `node` required.
    AnyNode,
    /// `channel` required.
    Channel,
    /// `node` optional but, if given, must be this one.
    Fixed(RigNode),
    /// Neither `node` nor `channel`.
    Plant,
    /// Neither: the controller's host, which the runner (not the rig) acts out.
    Controller,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum FaultTarget {
    Node(RigNode),
    /// A `[[sensors.channel]]` name.
    Channel(String),
    /// The truth plant itself.
    Plant,
    /// The controller's loop (acted out by the runner).
    Controller,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FaultEntry {
    pub at_s: f64,
    /// `None`: active until the end of the run.
    pub duration_s: Option<f64>,
    pub kind: FaultKind,
    pub target: FaultTarget,
    pub magnitude: Option<f64>,
}

impl FaultEntry {
    #[must_use]
    pub fn start_ns(&self) -> u64 {
        secs_to_ns(self.at_s)
    }

    /// `u64::MAX` for a fault that never ends.
    #[must_use]
    pub fn end_ns(&self) -> u64 {
        match self.duration_s {
            Some(d) => self.start_ns().saturating_add(secs_to_ns(d)),
            None => u64::MAX,
        }
    }

    #[must_use]
    pub fn active_at(&self, t_ns: u64) -> bool {
        t_ns >= self.start_ns() && t_ns < self.end_ns()
    }

    #[must_use]
    pub fn magnitude_or(&self, default: f64) -> f64 {
        self.magnitude.unwrap_or(default)
    }
}

fn secs_to_ns(s: f64) -> u64 {
    // Validated finite and >= 0; `as` saturates beyond u64.
    (s * 1e9).round() as u64
}

/// All faults of one run, in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultSchedule {
    pub entries: Vec<FaultEntry>,
}

const FIELDS: [&str; 6] = ["at_s", "duration_s", "kind", "node", "channel", "magnitude"];

impl FaultSchedule {
    /// No faults.
    #[must_use]
    pub fn none() -> Self {
        Self::default()
    }

    pub fn load(path: &Path) -> Result<Self, FaultError> {
        let text = std::fs::read_to_string(path).map_err(|source| FaultError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_str(&text)
    }

    pub fn from_toml_str(text: &str) -> Result<Self, FaultError> {
        let de = toml::Deserializer::parse(text).map_err(|e| FaultError::Syntax(e.to_string()))?;
        let file: FaultFile = serde_path_to_error::deserialize(de).map_err(schema_error)?;
        let entries = file
            .fault
            .iter()
            .enumerate()
            .map(|(index, e)| check_entry(index, e))
            .collect::<Result<_, _>>()?;
        Ok(Self { entries })
    }

    /// Channel targets must name a configured sensor; checked separately
    /// because a schedule can be parsed before the config is known.
    pub fn check_against(&self, cfg: &RigConfig) -> Result<(), FaultError> {
        for (index, e) in self.entries.iter().enumerate() {
            if let FaultTarget::Channel(name) = &e.target
                && cfg.channel(name).is_none()
            {
                let names: Vec<&str> = cfg
                    .sensors
                    .channel
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect();
                return Err(FaultError::Entry {
                    index,
                    field: "channel",
                    message: format!(
                        "{name:?} is not a configured sensor channel (one of {})",
                        names.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }

    /// Active entries of one kind at `t_ns`.
    pub fn active(&self, kind: FaultKind, t_ns: u64) -> impl Iterator<Item = &FaultEntry> {
        self.entries
            .iter()
            .filter(move |e| e.kind == kind && e.active_at(t_ns))
    }

    /// The first active entry of `kind` aimed at `target`.
    #[must_use]
    pub fn active_for(
        &self,
        kind: FaultKind,
        target: &FaultTarget,
        t_ns: u64,
    ) -> Option<&FaultEntry> {
        self.active(kind, t_ns).find(|e| &e.target == target)
    }

    /// Start and end instants, sorted, so a runner can wake up for them.
    #[must_use]
    pub fn boundaries_ns(&self) -> Vec<u64> {
        let mut v: Vec<u64> = self
            .entries
            .iter()
            .flat_map(|e| [e.start_ns(), e.end_ns()])
            .filter(|&t| t != u64::MAX)
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// The file as written. `at_s` and `kind` are optional here so that their absence is
/// reported by [`check_entry`] with the entry's index, as every other rule is.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultFile {
    #[serde(default)]
    fault: Vec<RawEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEntry {
    at_s: Option<f64>,
    duration_s: Option<f64>,
    kind: Option<String>,
    node: Option<String>,
    channel: Option<String>,
    magnitude: Option<f64>,
}

/// serde's rejection, at the path it was inside, as the error naming entry and field.
fn schema_error(e: serde_path_to_error::Error<toml::de::Error>) -> FaultError {
    let path = e.path().to_string();
    let message = e.inner().message().trim().to_owned();
    let unknown = message
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next())
        .map(str::to_owned);
    // "fault[3]" or "fault[3].at_s".
    let entry = path.strip_prefix("fault[").and_then(|r| {
        let (i, rest) = r.split_once(']')?;
        Some((i.parse::<usize>().ok()?, rest.strip_prefix('.')))
    });
    // The path of an unknown key ends in the key itself.
    match (entry, unknown) {
        (None, Some(key)) if path == "." || path == key => FaultError::UnknownTopLevel { key },
        (None, _) if path == "fault" => FaultError::NotAnArray,
        (Some((index, _)), Some(field)) => FaultError::UnknownField { index, field },
        (Some((index, Some(name))), _) => match FIELDS.iter().find(|f| **f == name) {
            Some(field) => FaultError::Entry {
                index,
                field,
                message: message.replace("f64", "a number"),
            },
            None => FaultError::Syntax(format!("{path}: {message}")),
        },
        _ => FaultError::Syntax(format!("{path}: {message}")),
    }
}

fn check_entry(index: usize, t: &RawEntry) -> Result<FaultEntry, FaultError> {
    let err = |field: &'static str, message: String| FaultError::Entry {
        index,
        field,
        message,
    };
    let at_s = t
        .at_s
        .ok_or_else(|| err("at_s", "missing (seconds from the start of the run)".into()))?;
    if !(at_s.is_finite() && at_s >= 0.0) {
        return Err(err(
            "at_s",
            format!("{at_s}: expected a finite time >= 0 s"),
        ));
    }
    let duration_s = t.duration_s;
    if let Some(d) = duration_s
        && !(d.is_finite() && d > 0.0)
    {
        return Err(err(
            "duration_s",
            format!("{d}: expected a finite duration > 0 s"),
        ));
    }
    let magnitude = t.magnitude;
    if let Some(m) = magnitude
        && !(m.is_finite() && m >= 0.0)
    {
        return Err(err(
            "magnitude",
            format!("{m}: expected a finite number >= 0"),
        ));
    }
    let kind_str = t
        .kind
        .as_deref()
        .ok_or_else(|| err("kind", "missing".into()))?;
    let kind = FaultKind::ALL
        .into_iter()
        .find(|k| k.as_str() == kind_str)
        .ok_or_else(|| {
            let names: Vec<&str> = FaultKind::ALL.iter().map(|k| k.as_str()).collect();
            err(
                "kind",
                format!(
                    "unknown kind {kind_str:?}; expected one of {}",
                    names.join(", ")
                ),
            )
        })?;
    let node = match t.node.as_deref() {
        None => None,
        Some(s) => Some(s.parse::<RigNode>().map_err(|()| {
            err(
                "node",
                format!("unknown node {s:?}; expected one of daq, drive, tunnel"),
            )
        })?),
    };
    let channel = t.channel.as_deref();
    if matches!(kind, FaultKind::FrameDrop | FaultKind::FrameDuplicate)
        && let Some(p) = magnitude
        && p > 1.0
    {
        return Err(err(
            "magnitude",
            format!("{p}: a probability must be in [0, 1]"),
        ));
    }

    let rule = kind.target_rule();
    let target = match rule {
        TargetRule::AnyNode => {
            if channel.is_some() {
                return Err(err(
                    "channel",
                    format!("{kind} targets a node, not a channel"),
                ));
            }
            FaultTarget::Node(node.ok_or_else(|| {
                err(
                    "node",
                    format!("{kind} needs node = \"daq\" | \"drive\" | \"tunnel\""),
                )
            })?)
        }
        TargetRule::Channel => {
            if node.is_some() {
                return Err(err(
                    "node",
                    format!("{kind} targets a sensor channel, not a node"),
                ));
            }
            let c = channel.ok_or_else(|| {
                err(
                    "channel",
                    format!("{kind} needs channel = \"<sensor name>\""),
                )
            })?;
            FaultTarget::Channel(c.to_owned())
        }
        TargetRule::Fixed(only) => {
            if channel.is_some() {
                return Err(err(
                    "channel",
                    format!("{kind} targets the {only} node, not a channel"),
                ));
            }
            if let Some(n) = node
                && n != only
            {
                return Err(err(
                    "node",
                    format!("{kind} only applies to node \"{only}\", not {n:?}"),
                ));
            }
            FaultTarget::Node(only)
        }
        TargetRule::Plant | TargetRule::Controller => {
            let on = if matches!(rule, TargetRule::Plant) {
                "the truth plant"
            } else {
                "the controller's loop"
            };
            if node.is_some() {
                return Err(err("node", format!("{kind} acts on {on}; remove `node`")));
            }
            if channel.is_some() {
                return Err(err(
                    "channel",
                    format!("{kind} acts on {on}; remove `channel`"),
                ));
            }
            if matches!(rule, TargetRule::Plant) {
                FaultTarget::Plant
            } else {
                FaultTarget::Controller
            }
        }
    };
    Ok(FaultEntry {
        at_s,
        duration_s,
        kind,
        target,
        magnitude,
    })
}
