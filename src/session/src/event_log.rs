//! The `/controller/events` records both runners write. One shape for both, because replay
//! reads the operator commands, bus events and overruns back from them as the step's inputs.
//! The records are typed so that the topic's JSON schema is generated from them
//! (`tests/schemas_generated.rs`) and cannot drift from what is written.

use gustrig_control::{ClearanceVerdict, Event, OperatorCommand};
use gustrig_rig::BusEvent;
use serde::Serialize;

/// One `/controller/events` message: a supervisor event, an operator command, a bus event, a
/// missed period, a clearance verdict fed to the step, or a run-time failure, at its tick.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct EventRecord {
    /// The control tick (256 Hz) it happened at.
    pub tick: u64,
    #[serde(flatten)]
    pub kind: EventKind,
}

/// What an event record says, told apart by its keys.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum EventKind {
    /// A supervisor event: its kind under `event`, its fields, and the operator's sentence.
    Supervisor {
        #[serde(flatten)]
        event: Event,
        #[serde(skip_serializing_if = "Option::is_none")]
        text: Option<String>,
    },
    /// An operator command the step was given (`Start`, `Pause`, `Resume`, `Abort`, `Rearm`).
    Operator { operator: String },
    /// A bus or controller event (`BusOff`, `ErrorPassive`, `Restarted`, ...).
    Bus { bus_event: String },
    /// The loop missed its period at this tick (always true).
    Overrun { overrun: bool },
    /// The flutter-clearance verdict the step was fed (replay feeds it back).
    ClearanceVerdict { clearance_verdict: ClearanceVerdict },
    /// The run failed, or its predictor did, with the error's sentence.
    Failure { event: FailureKind, text: String },
}

/// What failed: the run (its last event), or the predictor (the run goes on without it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    RuntimeError,
    PredictorError,
}

impl EventRecord {
    /// The record's bytes. Every field is a number, a string or a closed enum: serialising
    /// cannot fail.
    fn at(tick: u64, kind: EventKind) -> Vec<u8> {
        serde_json::to_vec(&EventRecord { tick, kind }).unwrap_or_default()
    }
}

pub(crate) fn operator_json(tick: u64, op: OperatorCommand) -> Vec<u8> {
    EventRecord::at(
        tick,
        EventKind::Operator {
            operator: format!("{op:?}"),
        },
    )
}

pub(crate) fn bus_event_json(tick: u64, e: BusEvent) -> Vec<u8> {
    EventRecord::at(
        tick,
        EventKind::Bus {
            bus_event: format!("{e:?}"),
        },
    )
}

/// The `/controller/events` record of a verdict fed to the step (replay feeds it back).
pub(crate) fn verdict_json(tick: u64, v: &ClearanceVerdict) -> Vec<u8> {
    EventRecord::at(
        tick,
        EventKind::ClearanceVerdict {
            clearance_verdict: *v,
        },
    )
}

/// The run's last event when it failed at run time: the log still finishes, saying why.
pub(crate) fn runtime_error_json(tick: u64, message: &str) -> Vec<u8> {
    EventRecord::at(
        tick,
        EventKind::Failure {
            event: FailureKind::RuntimeError,
            text: message.to_string(),
        },
    )
}

/// A predictor failure on the real clock: the run goes on, the point results of the ticks
/// without a prediction are left out, and the log says so.
pub(crate) fn predictor_error_json(tick: u64, message: &str) -> Vec<u8> {
    EventRecord::at(
        tick,
        EventKind::Failure {
            event: FailureKind::PredictorError,
            text: message.to_string(),
        },
    )
}

pub(crate) fn overrun_json(tick: u64) -> Vec<u8> {
    EventRecord::at(tick, EventKind::Overrun { overrun: true })
}

/// A supervisor event with its tick and, where the runner has one, a human-readable text.
pub(crate) fn event_json(
    tick: u64,
    ev: &Event,
    text: Option<&str>,
) -> Result<Vec<u8>, serde_json::Error> {
    serde_json::to_vec(&EventRecord {
        tick,
        kind: EventKind::Supervisor {
            event: *ev,
            text: text.map(str::to_string),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{Value, json};

    fn v(b: Vec<u8>) -> Value {
        serde_json::from_slice(&b).expect("json")
    }

    /// Replay and the Log panel read these keys back: the shapes are the ones v4 wrote.
    #[test]
    fn records_keep_the_keys_replay_reads() {
        assert_eq!(
            v(operator_json(4, OperatorCommand::Rearm)),
            json!({"tick": 4, "operator": "Rearm"})
        );
        assert_eq!(
            v(bus_event_json(5, BusEvent::BusOff)),
            json!({"tick": 5, "bus_event": "BusOff"})
        );
        assert_eq!(v(overrun_json(6)), json!({"tick": 6, "overrun": true}));
        assert_eq!(
            v(runtime_error_json(7, "disk full")),
            json!({"tick": 7, "event": "runtime_error", "text": "disk full"})
        );
        let ev = event_json(8, &Event::SegmentStarted { segment: 2 }, Some("go")).expect("json");
        assert_eq!(
            v(ev),
            json!({"tick": 8, "event": "segment_started", "segment": 2, "text": "go"})
        );
        let ev = event_json(9, &Event::Paused, None).expect("json");
        assert_eq!(v(ev), json!({"tick": 9, "event": "paused"}));
        let vd = verdict_json(10, &ClearanceVerdict::Trip { step: 3 });
        assert_eq!(
            v(vd),
            json!({"tick": 10, "clearance_verdict": {"verdict": "trip", "step": 3}})
        );
    }
}
