//! The session's channels and their JSON schemas.

/// Bumped whenever a channel's payload changes incompatibly; readers accept all earlier ones.
/// 2: one `/can/rx` and one `/can/tx` message per tick (v1: one per frame), predictions at
/// f32 precision. 3: the four tick-rate topics carry one protobuf block per second of
/// session (`columns.rs`) instead of a JSON message per tick; residuals are recomputed.
/// 4: `log_time` is nanoseconds since the Unix epoch (the session's start, metadata
/// `log_time_origin_unix_ns`, plus session time), every JSON schema complete with its
/// required fields, `/controller/log` carries the events as `foxglove.Log` and
/// `/controller/signals` every tick's values by name (`signals.rs`). Other payloads are v3's.
pub const SESSION_SCHEMA_VERSION: u32 = 4;

/// The metadata key of the session's start on the Unix epoch (ns): log times are it plus
/// session time. Sessions before v4 lack it (their log times are session time).
pub const LOG_TIME_ORIGIN_KEY: &str = "log_time_origin_unix_ns";

/// The metadata key listing the sensor channels (comma-separated, in order) that
/// `/controller/signals` names: the writer builds the topic's descriptor from it.
pub const SIGNAL_CHANNELS_KEY: &str = "signal_channels";

/// The start on the Unix epoch a session's metadata declares (0 before v4: log time is
/// session time).
pub fn log_time_origin_of(metadata: &std::collections::BTreeMap<String, String>) -> u64 {
    metadata
        .get(LOG_TIME_ORIGIN_KEY)
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// The version of sessions written before it was recorded in the metadata.
pub const FIRST_SCHEMA_VERSION: u32 = 1;

/// The schema version a session's metadata declares (early v1 files did not say).
pub fn schema_version_of(metadata: &std::collections::BTreeMap<String, String>) -> u32 {
    metadata
        .get("session_schema_version")
        .and_then(|v| v.parse().ok())
        .unwrap_or(FIRST_SCHEMA_VERSION)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    CanRx,
    CanTx,
    Tick,
    Prediction,
    Event,
    PointResult,
    /// One flutter-clearance step: identification, estimates, decision.
    ClearanceStep,
    /// The events again as `foxglove.Log`, for the Log panel (derived by the writer).
    Log,
    /// One `gustrig.Signals` (protobuf) per tick: every quantity by name, for plotting.
    Signals,
}

impl Topic {
    pub const ALL: [Topic; 9] = [
        Topic::CanRx,
        Topic::CanTx,
        Topic::Tick,
        Topic::Prediction,
        Topic::Event,
        Topic::PointResult,
        Topic::ClearanceStep,
        Topic::Log,
        Topic::Signals,
    ];

    /// The topics a writer is given: every one but `/controller/log`, which the writer
    /// derives from the events (copying tools write these and get the log again).
    pub const SOURCES: [Topic; 8] = [
        Topic::CanRx,
        Topic::CanTx,
        Topic::Tick,
        Topic::Prediction,
        Topic::Event,
        Topic::PointResult,
        Topic::ClearanceStep,
        Topic::Signals,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Topic::CanRx => "/can/rx",
            Topic::CanTx => "/can/tx",
            Topic::Tick => "/controller/tick",
            Topic::Prediction => "/predictor/prediction",
            Topic::Event => "/controller/events",
            Topic::PointResult => "/controller/point_results",
            Topic::ClearanceStep => "/clearance/step",
            Topic::Log => "/controller/log",
            Topic::Signals => "/controller/signals",
        }
    }

    /// Carried as blocks (`gustrig.Block`, protobuf) from schema v3.
    pub fn is_block(self) -> bool {
        matches!(
            self,
            Topic::CanRx | Topic::CanTx | Topic::Tick | Topic::Prediction
        )
    }

    /// The name of the per-tick record's JSON schema (what a block unpacks to).
    pub fn schema_name(self) -> &'static str {
        match self {
            Topic::CanRx | Topic::CanTx => "gustrig.CanFrames",
            Topic::Tick => "gustrig.TickRecord",
            Topic::Prediction => "gustrig.Prediction",
            Topic::Event => "gustrig.Event",
            Topic::PointResult => "gustrig.PointResult",
            Topic::ClearanceStep => "gustrig.ClearanceStep",
            Topic::Log => crate::foxglove_log::SCHEMA_NAME,
            Topic::Signals => crate::signals::SCHEMA_NAME,
        }
    }

    /// The topic's JSON schema file under `schemas/` and its text, named once (None:
    /// `/controller/log` is Foxglove's own `foxglove.Log`, `/controller/signals` protobuf).
    /// Generated from the record types the runners write (`tests/schemas_generated.rs` holds
    /// the files to them), so a schema cannot drift from its messages.
    fn json_schema(self) -> Option<(&'static str, &'static str)> {
        macro_rules! in_schemas {
            ($name:literal) => {
                Some(($name, include_str!(concat!("../schemas/", $name))))
            };
        }
        match self {
            Topic::CanRx | Topic::CanTx => in_schemas!("can_frames.json"),
            Topic::Tick => in_schemas!("tick_record.json"),
            Topic::Prediction => in_schemas!("prediction.json"),
            Topic::Event => in_schemas!("event.json"),
            Topic::PointResult => in_schemas!("point_result.json"),
            Topic::ClearanceStep => in_schemas!("clearance_step.json"),
            Topic::Log | Topic::Signals => None,
        }
    }

    /// The file under `schemas/` holding the topic's JSON schema.
    pub fn schema_file(self) -> Option<&'static str> {
        self.json_schema().map(|(name, _)| name)
    }

    /// The per-tick record's JSON schema (for v3 block topics: the unpacked form).
    pub fn schema(self) -> &'static str {
        if let Some((_, text)) = self.json_schema() {
            return text;
        }
        match self {
            Topic::Log => crate::foxglove_log::SCHEMA,
            // `/controller/signals` is protobuf: its descriptor is `signals::descriptor_set`
            // of the session's channels.
            _ => "",
        }
    }
}
