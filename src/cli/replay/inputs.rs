//! What the control step was fed, read back from a session: the plan and limits it ran
//! under and, per tick, the frames it drained, the bus events, the operator's commands and
//! the overruns. Replay and `gustrig bench step` drive the step from it.

use std::collections::{BTreeMap, BTreeSet};

use anyhow::anyhow;
use gustrig_control::{
    ClearanceVerdict, ControlLimits, OperatorCommand, TICK_NS, TestPlan, TickInputs,
};
use gustrig_frames::RawFrame;
use gustrig_rig::BusEvent;
use gustrig_telemetry::{SessionMessages, Topic, decode_can};
use serde_json::Value;

use crate::exit::{Failure, bad_input};

/// The session's attached `file` (rig.toml, plan.toml) parsed by `parse(text, label)`;
/// errors name the session and the file.
pub(crate) fn attached<T, E: Into<anyhow::Error>>(
    s: &SessionMessages,
    name: &str,
    file: &str,
    parse: impl FnOnce(&str, &str) -> Result<T, E>,
) -> Result<T, Failure> {
    let data = s
        .attachments
        .iter()
        .find(|(n, _)| n == file)
        .map(|(_, d)| d.as_slice())
        .ok_or_else(|| bad_input(anyhow!("{name}: no {file} attachment")))?;
    parse(&String::from_utf8_lossy(data), &format!("{name}:{file}")).map_err(bad_input)
}

/// A topic's frames by the tick that took them, each with its arrival time.
pub(crate) fn frames_of(
    s: &SessionMessages,
    topic: Topic,
    name: &str,
) -> Result<BTreeMap<u64, Vec<(u64, RawFrame)>>, Failure> {
    let mut by_tick: BTreeMap<u64, Vec<(u64, RawFrame)>> = BTreeMap::new();
    let origin = gustrig_telemetry::log_time_origin_of(&s.metadata);
    for (t, data) in s.topic(topic.name()) {
        let frames = decode_can(data)
            .map_err(|e| bad_input(anyhow!("{name}: {} at {t} ns: {e}", topic.name())))?;
        // Logged at the tick that took them (v2), or at arrival (v1): a frame delivered at
        // time t was drained by the first tick at or after t.
        by_tick
            .entry(t.saturating_sub(origin).div_ceil(TICK_NS))
            .or_default()
            .extend(frames);
    }
    Ok(by_tick)
}

#[derive(Debug)]
pub struct StepInputs {
    pub plan: TestPlan,
    pub limits: ControlLimits,
    /// Received frames by tick, with their arrival times (rewritten as logged by `--out`).
    pub rx: BTreeMap<u64, Vec<(u64, RawFrame)>>,
    frames: BTreeMap<u64, Vec<RawFrame>>,
    ops: BTreeMap<u64, OperatorCommand>,
    overruns: BTreeSet<u64>,
    bus_events: BTreeMap<u64, Vec<BusEvent>>,
    verdicts: BTreeMap<u64, ClearanceVerdict>,
}

impl StepInputs {
    /// `name` labels errors (the session's path).
    pub fn read(s: &SessionMessages, name: &str) -> Result<Self, Failure> {
        let plan = attached(s, name, "plan.toml", TestPlan::from_toml_str)?;
        // The run expanded the plan for its rig's tunnel speed control; so does replay.
        let rig = attached(
            s,
            name,
            "rig.toml",
            gustrig_config::RigConfig::from_toml_str,
        )?;
        let plan = crate::run::plan_for_rig(plan, &rig);
        let limits: ControlLimits =
            serde_json::from_str(s.metadata.get("control_limits").ok_or_else(|| {
                bad_input(anyhow!("{name}: session metadata has no control_limits"))
            })?)
            .map_err(|e| bad_input(anyhow!("{name}: control_limits: {e}")))?;
        let rx = frames_of(s, Topic::CanRx, name)?;
        let frames = rx
            .iter()
            .map(|(k, fs)| (*k, fs.iter().map(|(_, f)| *f).collect()))
            .collect();
        let mut inputs = Self {
            plan,
            limits,
            rx,
            frames,
            ops: BTreeMap::new(),
            overruns: BTreeSet::new(),
            bus_events: BTreeMap::new(),
            verdicts: BTreeMap::new(),
        };
        for (_, data) in s.topic(Topic::Event.name()) {
            // Events that are not step inputs (segment changes, trips) are outputs.
            let Ok(v) = serde_json::from_slice::<Value>(data) else {
                continue;
            };
            let Some(tick) = v.get("tick").and_then(Value::as_u64) else {
                continue;
            };
            if v.get("overrun").and_then(Value::as_bool) == Some(true) {
                inputs.overruns.insert(tick);
            }
            if let Some(c) = v.get("clearance_verdict") {
                let verdict = serde_json::from_value(c.clone()).map_err(|e| {
                    bad_input(anyhow!(
                        "{name}: /controller/events: clearance_verdict at tick {tick}: {e}"
                    ))
                })?;
                inputs.verdicts.insert(tick, verdict);
            }
            if let Some(o) = v.get("operator").and_then(Value::as_str) {
                inputs.ops.insert(tick, operator(o));
            }
            if let Some(e) = v
                .get("bus_event")
                .and_then(Value::as_str)
                .and_then(bus_event)
            {
                inputs.bus_events.entry(tick).or_default().push(e);
            }
        }
        Ok(inputs)
    }

    /// The step's inputs at tick `k`; the logger never failed in a replay.
    pub fn tick(&self, k: u64) -> TickInputs<'_> {
        TickInputs {
            frames: self.frames.get(&k).map(Vec::as_slice).unwrap_or(&[]),
            bus_events: self.bus_events.get(&k).map(Vec::as_slice).unwrap_or(&[]),
            operator: self.ops.get(&k).copied().unwrap_or_default(),
            overrun: self.overruns.contains(&k),
            logger_failed: false,
            clearance: self.verdicts.get(&k).copied(),
        }
    }
}

fn bus_event(name: &str) -> Option<BusEvent> {
    match name {
        "BusOff" => Some(BusEvent::BusOff),
        "ErrorPassive" => Some(BusEvent::ErrorPassive),
        "ErrorWarning" => Some(BusEvent::ErrorWarning),
        "ErrorActive" => Some(BusEvent::ErrorActive),
        "Restarted" => Some(BusEvent::Restarted),
        _ => None,
    }
}

fn operator(name: &str) -> OperatorCommand {
    match name {
        "Start" => OperatorCommand::Start,
        "Pause" => OperatorCommand::Pause,
        "Resume" => OperatorCommand::Resume,
        "Abort" => OperatorCommand::Abort,
        "Rearm" => OperatorCommand::Rearm,
        _ => OperatorCommand::None,
    }
}
