//! The JSON schemas a session declares describe the messages the types serialize to, field
//! for field: a field added to a type without its schema, or a schema field no message has,
//! fails here rather than in a user's Foxglove or jsonschema check.

use gustrig_control::predictor::Prediction;
use gustrig_control::{ClearanceStop, ClearanceVerdict, Event, SupervisorState, TickRecord, Trip};
use gustrig_session::event_log::{EventKind, EventRecord, FailureKind};
use gustrig_session::prediction_record::prediction_json;
use gustrig_session::results::{ChannelResult, PointResult};
use gustrig_telemetry::{SESSION_SCHEMA_VERSION, Topic, can_frames_json};
use serde_json::Value;

fn schema(topic: Topic) -> Value {
    serde_json::from_str(topic.schema()).unwrap_or_else(|e| panic!("{topic:?} schema: {e}"))
}

fn type_ok(ty: &str, v: &Value) -> bool {
    match ty {
        "null" => v.is_null(),
        "boolean" => v.is_boolean(),
        "integer" => v.is_u64() || v.is_i64(),
        "number" => v.is_number(),
        "string" => v.is_string(),
        "array" => v.is_array(),
        "object" => v.is_object(),
        _ => false,
    }
}

/// `v` against `s` (the subset of JSON Schema the session schemas use: type, enum, const,
/// bounds, properties, required, closed objects, items, anyOf/oneOf), and for an object whose
/// schema closes it: exactly the schema's properties, every one of them required.
fn check(s: &Value, v: &Value, path: &str) -> Result<(), String> {
    if let Some(t) = s.get("type") {
        let types: Vec<&str> = match t {
            Value::String(one) => vec![one.as_str()],
            Value::Array(many) => many.iter().filter_map(Value::as_str).collect(),
            _ => return Err(format!("{path}: type {t}")),
        };
        if !types.iter().any(|ty| type_ok(ty, v)) {
            return Err(format!("{path}: {v} is not {types:?}"));
        }
    }
    if let Some(e) = s.get("enum").and_then(Value::as_array)
        && !e.contains(v)
    {
        return Err(format!("{path}: {v} not in {e:?}"));
    }
    if let Some(c) = s.get("const")
        && c != v
    {
        return Err(format!("{path}: {v} is not {c}"));
    }
    for key in ["anyOf", "oneOf"] {
        if let Some(branches) = s.get(key).and_then(Value::as_array) {
            let passing = branches
                .iter()
                .filter(|b| check(b, v, path).is_ok())
                .count();
            if passing == 0 || (key == "oneOf" && passing > 1) {
                return Err(format!(
                    "{path}: {v} matches {passing} of the {key} branches"
                ));
            }
        }
    }
    for (k, bound) in [("minimum", 1.0), ("maximum", -1.0)] {
        if let (Some(b), Some(x)) = (s.get(k).and_then(Value::as_f64), v.as_f64())
            && (x - b) * bound < 0.0
        {
            return Err(format!("{path}: {x} beyond {k} {b}"));
        }
    }
    if let Some(obj) = v.as_object() {
        let props = s.get("properties").and_then(Value::as_object);
        let required: Vec<&str> = s
            .get("required")
            .and_then(Value::as_array)
            .map(|r| r.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        for r in &required {
            if !obj.contains_key(*r) {
                return Err(format!("{path}: required {r} missing from {v}"));
            }
        }
        if let Some(props) = props {
            if s.get("additionalProperties") == Some(&Value::Bool(false)) {
                let mut have: Vec<&String> = obj.keys().collect();
                let mut want: Vec<&String> = props.keys().collect();
                have.sort();
                want.sort();
                if have != want {
                    return Err(format!("{path}: fields {have:?}, schema {want:?}"));
                }
                if required.len() != props.len() {
                    return Err(format!(
                        "{path}: every field is always written, so every one is required"
                    ));
                }
            }
            for (k, x) in obj {
                if let Some(ps) = props.get(k) {
                    check(ps, x, &format!("{path}.{k}"))?;
                }
            }
        }
    }
    if let (Some(items), Some(arr)) = (s.get("items"), v.as_array()) {
        for (k, key) in [("minItems", 1i64), ("maxItems", -1)] {
            if let Some(n) = s.get(k).and_then(Value::as_i64)
                && (arr.len() as i64 - n) * key < 0
            {
                return Err(format!("{path}: {} items, {k} {n}", arr.len()));
            }
        }
        for (i, x) in arr.iter().enumerate() {
            check(items, x, &format!("{path}[{i}]"))?;
        }
    }
    Ok(())
}

fn holds(topic: Topic, v: &Value) {
    if let Err(e) = check(&schema(topic), v, topic.name()) {
        panic!("{e}");
    }
}

/// Every string an enum schema allows, through its oneOf/anyOf branches.
fn enum_values(s: &Value) -> Vec<Value> {
    let mut out: Vec<Value> = s
        .get("enum")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    out.extend(s.get("const").cloned());
    for key in ["anyOf", "oneOf"] {
        for b in s.get(key).and_then(Value::as_array).into_iter().flatten() {
            out.extend(enum_values(b));
        }
    }
    out
}

#[test]
fn tick_records_match_their_schema_with_and_without_a_trip() {
    let s = schema(Topic::Tick);
    let mut rec = TickRecord {
        tick: 7,
        time_ns: 7 * 3_906_250,
        state: SupervisorState::Running,
        segment: 2,
        recording: true,
        sample_age_ticks: [0, 1, 2, 3, 4, u32::MAX],
        ..TickRecord::default()
    };
    holds(Topic::Tick, &serde_json::to_value(rec).expect("json"));
    rec.state = SupervisorState::Latched;
    rec.trip = Some(Trip::EmergencyStop { source_node: 3 });
    holds(Topic::Tick, &serde_json::to_value(rec).expect("json"));
    // Every state the schema lists is one the type has, and all nine are listed.
    let states = enum_values(&s["properties"]["state"]);
    assert_eq!(states.len(), 9, "{states:?}");
    for st in &states {
        serde_json::from_value::<SupervisorState>(st.clone())
            .unwrap_or_else(|e| panic!("schema state {st}: {e}"));
    }
}

#[test]
fn predictions_match_their_schema() {
    let p = Prediction {
        tick: 3,
        predicted: [1e-3, 2.0, 3.0, 0.5, 4.0],
        residual: [1e-5, -0.1, 0.2, 0.0, 0.3],
        gust_angle_rad: 0.02,
        late: true,
    };
    // What a session of this build writes (f32, the residual recomputed), not the type.
    let written = prediction_json(&p, SESSION_SCHEMA_VERSION, &[1e-3, 2.0, 3.0, 0.5, 4.0, 0.0])
        .expect("json");
    holds(
        Topic::Prediction,
        &serde_json::from_slice(&written).expect("json"),
    );
}

#[test]
fn point_results_match_their_schema() {
    let r = PointResult {
        segment: 1,
        label: "harmonic 25 Hz at 18.5 m/s".into(),
        samples: 2560,
        gust_frequency_hz: 25.0,
        airspeed_mps: 18.5,
        channels: vec![
            ChannelResult {
                channel: "tip_flap_accel_mps2",
                measured_rms: 30.0,
                predicted_rms: 29.0,
                ratio: Some(30.0 / 29.0),
            },
            ChannelResult {
                channel: "root_displacement_m",
                measured_rms: 1e-5,
                predicted_rms: 0.0,
                ratio: None,
            },
        ],
    };
    holds(Topic::PointResult, &serde_json::to_value(&r).expect("json"));
}

/// The checker itself fails on drift: a field the schema lacks, and a schema field missing.
#[test]
fn a_field_out_of_step_with_the_schema_is_caught() {
    let s = schema(Topic::Prediction);
    let mut v = serde_json::to_value(Prediction {
        tick: 0,
        predicted: [0.0; 5],
        residual: [0.0; 5],
        gust_angle_rad: 0.0,
        late: false,
    })
    .expect("json");
    let extra = {
        let mut e = v.clone();
        e["confidence"] = Value::from(0.5);
        e
    };
    assert!(check(&s, &v, "p").is_ok());
    assert!(check(&s, &extra, "p").is_err());
    v.as_object_mut().expect("object").remove("late");
    assert!(check(&s, &v, "p").is_err());
}

#[test]
fn every_kind_of_event_record_matches_its_schema() {
    let at = |kind| serde_json::to_value(EventRecord { tick: 12, kind }).expect("json");
    let kinds = [
        EventKind::Supervisor {
            event: Event::Tripped {
                trip: Trip::EmergencyStop { source_node: 3 },
            },
            text: Some("TRIP: emergency stop".into()),
        },
        EventKind::Supervisor {
            event: Event::ClearanceEnded {
                segment: 1,
                step: 4,
                reason: ClearanceStop::MarginRule,
            },
            text: None,
        },
        EventKind::Supervisor {
            event: Event::Armed,
            text: None,
        },
        EventKind::Operator {
            operator: "Rearm".into(),
        },
        EventKind::Bus {
            bus_event: "BusOff".into(),
        },
        EventKind::Overrun { overrun: true },
        EventKind::ClearanceVerdict {
            clearance_verdict: ClearanceVerdict::Step {
                step: 2,
                next_airspeed_mps: 21.5,
            },
        },
        EventKind::Failure {
            event: FailureKind::PredictorError,
            text: "diverged".into(),
        },
    ];
    for kind in kinds {
        holds(Topic::Event, &at(kind));
    }
    // A record without its tick, or of no kind, is not an event.
    let s = schema(Topic::Event);
    assert!(check(&s, &serde_json::json!({"operator": "Start"}), "e").is_err());
    assert!(check(&s, &serde_json::json!({"tick": 1, "colour": "red"}), "e").is_err());
}

#[test]
fn can_frame_records_match_their_schema() {
    let frames = [
        gustrig_frames::RawFrame::new(0x181, &[1, 2, 3]).expect("frame"),
        gustrig_frames::RawFrame::new(0x080, &[]).expect("frame"),
    ];
    let json = can_frames_json(frames.iter().enumerate().map(|(i, f)| (i as u64 * 10, f)));
    let v: Value = serde_json::from_slice(&json).expect("json");
    assert_eq!(v["frames"][0]["data"], "010203");
    holds(Topic::CanRx, &v);
}
