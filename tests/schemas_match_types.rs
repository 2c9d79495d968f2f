//! The JSON schemas a session declares describe the messages the types serialize to, field
//! for field: a field added to a type without its schema, or a schema field no message has,
//! fails here rather than in a user's Foxglove or jsonschema check.

use gustrig_control::predictor::Prediction;
use gustrig_control::{SupervisorState, TickRecord, Trip};
use gustrig_session::results::{ChannelResult, PointResult};
use gustrig_telemetry::Topic;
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

/// `v` against `s` (the subset of JSON Schema the session schemas use), and for an object
/// whose schema closes it: exactly the schema's properties, every one of them required.
fn check(s: &Value, v: &Value, path: &str) {
    if let Some(t) = s.get("type") {
        let types: Vec<&str> = match t {
            Value::String(one) => vec![one.as_str()],
            Value::Array(many) => many.iter().filter_map(Value::as_str).collect(),
            _ => panic!("{path}: type {t}"),
        };
        assert!(
            types.iter().any(|ty| type_ok(ty, v)),
            "{path}: {v} is not {types:?}"
        );
    }
    if let Some(e) = s.get("enum").and_then(Value::as_array) {
        assert!(e.contains(v), "{path}: {v} not in {e:?}");
    }
    for (k, bound) in [("minimum", 1.0), ("maximum", -1.0)] {
        if let (Some(b), Some(x)) = (s.get(k).and_then(Value::as_f64), v.as_f64()) {
            assert!((x - b) * bound >= 0.0, "{path}: {x} beyond {k} {b}");
        }
    }
    if let (Some(props), Some(obj)) = (
        s.get("properties").and_then(Value::as_object),
        v.as_object(),
    ) {
        let required: Vec<&str> = s
            .get("required")
            .and_then(Value::as_array)
            .map(|r| r.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        for r in &required {
            assert!(
                obj.contains_key(*r),
                "{path}: required {r} missing from {v}"
            );
            assert!(
                props.contains_key(*r),
                "{path}: required {r} is no property"
            );
        }
        if s.get("additionalProperties") == Some(&Value::Bool(false)) {
            let mut have: Vec<&String> = obj.keys().collect();
            let mut want: Vec<&String> = props.keys().collect();
            have.sort();
            want.sort();
            assert_eq!(have, want, "{path}: fields of the type vs the schema's");
            assert_eq!(
                required.len(),
                props.len(),
                "{path}: every field is always written, so every one is required"
            );
        }
        for (k, x) in obj {
            if let Some(ps) = props.get(k) {
                check(ps, x, &format!("{path}.{k}"));
            }
        }
    }
    if let (Some(items), Some(arr)) = (s.get("items"), v.as_array()) {
        for (k, key) in [("minItems", 1i64), ("maxItems", -1)] {
            if let Some(n) = s.get(k).and_then(Value::as_i64) {
                assert!(
                    (arr.len() as i64 - n) * key >= 0,
                    "{path}: {} items, {k} {n}",
                    arr.len()
                );
            }
        }
        for (i, x) in arr.iter().enumerate() {
            check(items, x, &format!("{path}[{i}]"));
        }
    }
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
    check(&s, &serde_json::to_value(rec).expect("json"), "tick");
    rec.state = SupervisorState::Latched;
    rec.trip = Some(Trip::EmergencyStop { source_node: 3 });
    check(&s, &serde_json::to_value(rec).expect("json"), "tick");
    // Every state the schema lists is one the type has.
    for st in s["properties"]["state"]["enum"].as_array().expect("states") {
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
    check(
        &schema(Topic::Prediction),
        &serde_json::to_value(p).expect("json"),
        "prediction",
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
    check(
        &schema(Topic::PointResult),
        &serde_json::to_value(&r).expect("json"),
        "point_result",
    );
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
    assert!(std::panic::catch_unwind(|| check(&s, &extra, "p")).is_err());
    v.as_object_mut().expect("object").remove("late");
    assert!(std::panic::catch_unwind(|| check(&s, &v, "p")).is_err());
}
