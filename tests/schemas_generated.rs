//! The JSON schemas a session declares are generated from the record types the runners
//! write (schemars, describing what serde serializes), and committed under
//! `src/telemetry/schemas/` where the writer takes them from. A type changed without its
//! schema fails here; `GUSTRIG_BLESS_SCHEMAS=1 cargo test --test schemas_generated` writes
//! the generated schemas over the committed ones (then review the diff, e.g. with `jq`).

use std::path::PathBuf;

use gustrig_control::TickRecord;
use gustrig_session::PointResult;
use gustrig_session::clearance_live::ClearanceStepRecord;
use gustrig_session::event_log::EventRecord;
use gustrig_session::prediction_record::PredictionRecord;
use gustrig_telemetry::{CanFramesRecord, Topic};
use schemars::JsonSchema;
use schemars::generate::SchemaSettings;

/// Draft 7 (what Foxglove and Python's jsonschema read), every subschema inline (no `$ref`
/// for a reader to resolve), describing the serialized form: a field always written is
/// required, an `Option` is `null` when absent.
fn generated<T: JsonSchema + ?Sized>() -> String {
    let schema = SchemaSettings::draft07()
        .for_serialize()
        .with(|s| s.inline_subschemas = true)
        .into_generator()
        .into_root_schema_for::<T>();
    // Compact: every session carries each schema twice (data and summary sections).
    let mut text = serde_json::to_string(&schema).expect("a schema serializes");
    text.push('\n');
    text
}

fn expected() -> Vec<(Topic, String)> {
    vec![
        (Topic::CanRx, generated::<CanFramesRecord>()),
        (Topic::Tick, generated::<TickRecord>()),
        (Topic::Prediction, generated::<PredictionRecord>()),
        (Topic::Event, generated::<EventRecord>()),
        (Topic::PointResult, generated::<PointResult>()),
        (
            Topic::ClearanceStep,
            generated::<ClearanceStepRecord<'static>>(),
        ),
    ]
}

#[test]
fn committed_schemas_are_the_generated_ones() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src/telemetry/schemas");
    let bless = std::env::var_os("GUSTRIG_BLESS_SCHEMAS").is_some();
    let mut stale = Vec::new();
    for (topic, want) in expected() {
        let file = dir.join(topic.schema_file().expect("a JSON topic has a schema file"));
        if bless {
            // The build compiled in the old files: the next run checks the new ones.
            std::fs::write(&file, &want).expect("write schema");
            continue;
        }
        // The writer's copy (compiled in) must be this build's generated schema.
        if topic.schema() != want {
            stale.push(file.display().to_string());
        }
    }
    assert!(
        stale.is_empty(),
        "schemas out of date with their types: {stale:?}; regenerate with \
         GUSTRIG_BLESS_SCHEMAS=1 cargo test --test schemas_generated and review the diff"
    );
}

/// Both CAN topics share one record type, so one schema file.
#[test]
fn both_can_topics_declare_the_frames_schema() {
    assert_eq!(Topic::CanRx.schema(), Topic::CanTx.schema());
    assert_eq!(Topic::CanRx.schema_file(), Topic::CanTx.schema_file());
}
