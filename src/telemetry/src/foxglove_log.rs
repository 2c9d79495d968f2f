//! `/controller/log`: every `/controller/events` record again as a `foxglove.Log` message, so
//! Foxglove's and Lichtblick's Log panel lists the run's events with their levels. Derived by
//! the writer from the event it logs, so no runner can forget one and the two never disagree.

use serde_json::{Map, Value, json};

/// Foxglove's well-known schema name; its panels look for it.
pub const SCHEMA_NAME: &str = "foxglove.Log";

/// `foxglove.Log` as a JSON schema (levels: 1 debug, 2 info, 3 warning, 4 error, 5 fatal).
pub const SCHEMA: &str = r#"{"type":"object","title":"foxglove.Log","description":"A log message (one per /controller/events record)","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"required":["sec","nsec"]},"level":{"type":"integer","enum":[0,1,2,3,4,5],"description":"0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal"},"message":{"type":"string"},"name":{"type":"string"},"file":{"type":"string"},"line":{"type":"integer","minimum":0}},"required":["timestamp","level","message","name","file","line"],"additionalProperties":false}"#;

const INFO: u8 = 2;
const WARNING: u8 = 3;
const ERROR: u8 = 4;

/// The Log message for one event record logged at `log_time_ns`; None when the record is
/// not a JSON object (the event itself is still logged as it came).
pub fn from_event(log_time_ns: u64, event: &[u8]) -> Option<Vec<u8>> {
    let Ok(Value::Object(o)) = serde_json::from_slice::<Value>(event) else {
        return None;
    };
    let (level, message) = describe(&o);
    let v = json!({
        "timestamp": {"sec": log_time_ns / 1_000_000_000, "nsec": log_time_ns % 1_000_000_000},
        "level": level,
        "message": message,
        "name": "gustrig.controller",
        "file": "",
        "line": 0,
    });
    serde_json::to_vec(&v).ok()
}

fn describe(o: &Map<String, Value>) -> (u8, String) {
    let tick = o.get("tick").and_then(Value::as_u64);
    let at = |s: String| match tick {
        Some(t) => format!("tick {t}: {s}"),
        None => s,
    };
    let text = o
        .get("text")
        .and_then(Value::as_str)
        .filter(|t| !t.is_empty());
    if let Some(op) = o.get("operator").and_then(Value::as_str) {
        return (INFO, at(format!("operator command {op}")));
    }
    if let Some(e) = o.get("bus_event").and_then(Value::as_str) {
        return (WARNING, at(format!("bus event {e}")));
    }
    if o.get("overrun").and_then(Value::as_bool) == Some(true) {
        return (WARNING, at("the loop missed its period".into()));
    }
    let kind = o.get("event").and_then(Value::as_str).unwrap_or("event");
    let level = match kind {
        "tripped" | "excitation_not_stopped" | "runtime_error" | "predictor_error" => ERROR,
        "pre_arm_refused" | "node_fault" | "node_lost" | "clearance_ask" => WARNING,
        _ => INFO,
    };
    // The fields besides the ones said above, in key order, so a trip's reason shows.
    let rest: Vec<String> = o
        .iter()
        .filter(|(k, _)| !["tick", "event", "text"].contains(&k.as_str()))
        .map(|(k, v)| match v {
            Value::String(s) => format!("{k}={s}"),
            other => format!("{k}={other}"),
        })
        .collect();
    let mut message = kind.replace('_', " ");
    if let Some(t) = text {
        message.push_str(": ");
        message.push_str(t);
    }
    if !rest.is_empty() {
        message.push_str(" (");
        message.push_str(&rest.join(", "));
        message.push(')');
    }
    (level, at(message))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(event: &str) -> Value {
        serde_json::from_slice(&from_event(1_500_000_000, event.as_bytes()).expect("a log"))
            .expect("json")
    }

    #[test]
    fn levels_and_messages_follow_the_event() {
        let l =
            log(r#"{"event":"segment_started","segment":1,"text":"harmonic 4 Hz","tick":1155}"#);
        assert_eq!(l["level"], 2);
        assert_eq!(
            l["message"],
            "tick 1155: segment started: harmonic 4 Hz (segment=1)"
        );
        assert_eq!(l["timestamp"]["sec"], 1);
        assert_eq!(l["timestamp"]["nsec"], 500_000_000);
        let trip = log(r#"{"event":"tripped","trip":{"kind":"tip_accel"},"tick":9}"#);
        assert_eq!(trip["level"], 4);
        assert!(trip["message"].as_str().expect("s").contains("tip_accel"));
        assert_eq!(log(r#"{"tick":3,"bus_event":"BusOff"}"#)["level"], 3);
        assert_eq!(
            log(r#"{"tick":3,"operator":"Start"}"#)["message"],
            "tick 3: operator command Start"
        );
        assert!(from_event(0, b"[1,2]").is_none());
        assert!(from_event(0, b"\xff").is_none());
    }
}
