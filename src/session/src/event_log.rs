//! The `/controller/events` records both runners write. One shape for both, because replay
//! reads the operator commands, bus events and overruns back from them as the step's inputs.

use gustrig_control::{Event, OperatorCommand};
use gustrig_rig::BusEvent;

pub(crate) fn operator_json(tick: u64, op: OperatorCommand) -> Vec<u8> {
    serde_json::json!({"tick": tick, "operator": format!("{op:?}")})
        .to_string()
        .into_bytes()
}

pub(crate) fn bus_event_json(tick: u64, e: BusEvent) -> Vec<u8> {
    serde_json::json!({"tick": tick, "bus_event": format!("{e:?}")})
        .to_string()
        .into_bytes()
}

/// The run's last event when it failed at run time: the log still finishes, saying why.
pub(crate) fn runtime_error_json(tick: u64, message: &str) -> Vec<u8> {
    serde_json::json!({"tick": tick, "event": "runtime_error", "text": message})
        .to_string()
        .into_bytes()
}

/// A predictor failure on the real clock: the run goes on, the point results of the ticks
/// without a prediction are left out, and the log says so.
pub(crate) fn predictor_error_json(tick: u64, message: &str) -> Vec<u8> {
    serde_json::json!({"tick": tick, "event": "predictor_error", "text": message})
        .to_string()
        .into_bytes()
}

pub(crate) fn overrun_json(tick: u64) -> Vec<u8> {
    serde_json::json!({"tick": tick, "overrun": true})
        .to_string()
        .into_bytes()
}

/// A supervisor event with its tick and, where the runner has one, a human-readable text.
pub(crate) fn event_json(
    tick: u64,
    ev: &Event,
    text: Option<&str>,
) -> Result<Vec<u8>, serde_json::Error> {
    let mut v = serde_json::to_value(ev)?;
    if let Some(o) = v.as_object_mut() {
        o.insert("tick".into(), serde_json::json!(tick));
        if let Some(t) = text {
            o.insert("text".into(), serde_json::json!(t));
        }
    }
    serde_json::to_vec(&v)
}
