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

    /// The per-tick record's JSON schema (for v3 block topics: the unpacked form).
    pub fn schema(self) -> &'static str {
        match self {
            Topic::CanRx | Topic::CanTx => {
                r#"{"type":"object","description":"the frames one control tick received or sent","properties":{"frames":{"type":"array","items":{"type":"object","properties":{"time_ns":{"type":"integer","description":"arrival (rx) or send (tx) time"},"id":{"type":"integer"},"dlc":{"type":"integer"},"data":{"type":"string","description":"hex bytes"}},"required":["time_ns","id","dlc","data"]}}},"required":["frames"]}"#
            }
            Topic::Tick => {
                r#"{"type":"object","description":"one control tick (256 Hz); SI units; values[i] and sample_age_ticks[i] are the channels of the session's channels metadata in order (root_displacement_m, midspan_flap_accel_mps2, tip_flap_accel_mps2, tip_lag_accel_mps2, body_flap_accel_mps2, gust_angle_rad)","properties":{"tick":{"type":"integer","minimum":0},"time_ns":{"type":"integer","minimum":0,"description":"tick x 3906250 ns since the session's start"},"state":{"enum":["safe","arming","armed","running","holding","aborting","latched","escalated","complete"]},"phase":{"type":"string"},"segment":{"type":"integer","minimum":0},"recording":{"type":"boolean"},"trip":{"type":["object","null"],"description":"the latched trip, with its kind under \"trip\""},"values":{"type":"array","items":{"type":"number"},"minItems":6,"maxItems":6},"sample_age_ticks":{"type":"array","items":{"type":"integer","minimum":0},"minItems":6,"maxItems":6,"description":"ticks since each channel's sample; 4294967295: no sample yet"},"saturated_mask":{"type":"integer","minimum":0,"maximum":255},"fault_mask":{"type":"integer","minimum":0,"maximum":255},"airspeed_mps":{"type":"number"},"target_airspeed_mps":{"type":"number"},"drive_speed_rev_per_s":{"type":"number"},"cylinder_angle_rad":{"type":"number"},"drive_state":{"type":"integer","minimum":0,"maximum":255},"gust_frequency_hz":{"type":"number"},"cmd_enable":{"type":"boolean"},"cmd_quick_stop":{"type":"boolean"},"cmd_speed_rev_per_s":{"type":"number"},"cmd_counter":{"type":"integer","minimum":0,"maximum":255},"frames_rx":{"type":"integer","minimum":0},"decode_errors":{"type":"integer","minimum":0},"overruns":{"type":"integer","minimum":0}},"required":["tick","time_ns","state","phase","segment","recording","trip","values","sample_age_ticks","saturated_mask","fault_mask","airspeed_mps","target_airspeed_mps","drive_speed_rev_per_s","cylinder_angle_rad","drive_state","gust_frequency_hz","cmd_enable","cmd_quick_stop","cmd_speed_rev_per_s","cmd_counter","frames_rx","decode_errors","overruns"],"additionalProperties":false}"#
            }
            Topic::Prediction => {
                r#"{"type":"object","description":"the predictor's values for one tick (SI units, f32 precision), residual = measured - predicted, for the first five channels of the tick record","properties":{"tick":{"type":"integer","minimum":0},"late":{"type":"boolean"},"predicted":{"type":"array","items":{"type":"number"},"minItems":5,"maxItems":5},"residual":{"type":"array","items":{"type":"number"},"minItems":5,"maxItems":5},"gust_angle_rad":{"type":"number"}},"required":["tick","late","predicted","residual","gust_angle_rad"],"additionalProperties":false}"#
            }
            Topic::Event => {
                r#"{"type":"object","description":"a supervisor event (\"event\", with its fields), an operator command (\"operator\"), a bus event (\"bus_event\"), a missed period (\"overrun\") or a clearance verdict, at its tick","properties":{"tick":{"type":"integer","minimum":0},"event":{"type":"string"},"text":{"type":"string"},"operator":{"type":"string"},"bus_event":{"type":"string"},"overrun":{"type":"boolean"},"segment":{"type":"integer","minimum":0},"step":{"type":"integer","minimum":0},"airspeed_mps":{"type":"number"}},"required":["tick"]}"#
            }
            Topic::PointResult => {
                r#"{"type":"object","description":"one plan point's RMS over its record, measured and predicted, per channel (SI units)","properties":{"segment":{"type":"integer","minimum":0},"label":{"type":"string"},"samples":{"type":"integer","minimum":0},"gust_frequency_hz":{"type":"number"},"airspeed_mps":{"type":"number"},"channels":{"type":"array","items":{"type":"object","properties":{"channel":{"type":"string"},"measured_rms":{"type":"number"},"predicted_rms":{"type":"number"},"ratio":{"type":["number","null"],"description":"measured / predicted; null when the prediction is zero"}},"required":["channel","measured_rms","predicted_rms","ratio"],"additionalProperties":false}}},"required":["segment","label","samples","gust_frequency_hz","airspeed_mps","channels"],"additionalProperties":false}"#
            }
            Topic::ClearanceStep => CLEARANCE_STEP_SCHEMA,
            Topic::Log => crate::foxglove_log::SCHEMA,
            // Protobuf: its descriptor is `signals::descriptor_set` of the session's channels.
            Topic::Signals => "",
        }
    }
}

/// `/clearance/step`: one line of the live flutter clearance (SI units; F in 1/s^4).
const CLEARANCE_STEP_SCHEMA: &str = r#"{"type":"object","description":"one flutter-clearance step: the flutter pair identified from the known gust input, the Zimmerman-Weissenburger margin, the four flutter-speed estimates and the decision on the next step","properties":{"tick":{"type":"integer"},"segment":{"type":"integer"},"step":{"type":"integer"},"airspeed_mps":{"type":"number"},"dynamic_pressure_pa":{"type":"number"},"sweeps_used":{"type":"integer"},"modes":{"type":"array","items":{"type":"object","properties":{"frequency_hz":{"type":"number"},"frequency_sigma_hz":{"type":"number"},"damping_ratio":{"type":"number"},"damping_ratio_sigma":{"type":"number"}},"required":["frequency_hz","frequency_sigma_hz","damping_ratio","damping_ratio_sigma"]}},"extra_modes":{"type":"array","description":"further modes resolved in the band besides the pair (a support mode): fitted by the model update, not by the margin","items":{"type":"object","properties":{"frequency_hz":{"type":"number"},"frequency_sigma_hz":{"type":"number"},"damping_ratio":{"type":"number"},"damping_ratio_sigma":{"type":"number"}},"required":["frequency_hz","frequency_sigma_hz","damping_ratio","damping_ratio_sigma"]}},"extra_mode_rejected":{"type":["string","null"],"description":"why a fit with one more mode was not kept"},"flutter_margin":{"type":["number","null"]},"flutter_margin_sigma":{"type":["number","null"]},"identification_error":{"type":["string","null"]},"predicted_flutter_speed_mps":{"type":["number","null"]},"predicted_flutter_speed_lower_mps":{"type":["number","null"]},"no_prediction_reason":{"type":["string","null"]},"damping_trend_flutter_speed_mps":{"type":["number","null"]},"damping_trend_warning":{"type":["string","null"]},"model_flutter_speed_mps":{"type":["number","null"]},"model_update":{"type":["object","null"],"description":"the predictor's model updated to the measured modes (fourth estimate)","properties":{"model":{"type":"string"},"candidates":{"type":"array","items":{"type":"object","properties":{"model":{"type":"string"},"chi2_per_dof":{"type":"number"},"consistent":{"type":"boolean"},"flutter_speed_mps":{"type":["number","null"]},"flutter_speed_lower_mps":{"type":["number","null"]}},"required":["model","chi2_per_dof","consistent","flutter_speed_mps","flutter_speed_lower_mps"]}},"scales":{"type":"array","items":{"type":"object","properties":{"name":{"type":"string"},"scale":{"type":"number"},"scale_sigma":{"type":"number"}},"required":["name","scale","scale_sigma"]}},"chi2_per_dof":{"type":"number"},"chi2_per_dof_initial":{"type":"number"},"flutter_speed_mps":{"type":["number","null"]},"flutter_speed_sigma_mps":{"type":["number","null"]},"flutter_speed_lower_mps":{"type":["number","null"]},"trip_damping_speed_mps":{"type":["number","null"]},"trip_damping_speed_lower_mps":{"type":["number","null"]},"evaluations":{"type":"integer"}},"required":["model","candidates","scales","chi2_per_dof","chi2_per_dof_initial","flutter_speed_mps","flutter_speed_sigma_mps","flutter_speed_lower_mps","trip_damping_speed_mps","trip_damping_speed_lower_mps","evaluations"]},"model_update_error":{"type":["string","null"]},"decision":{"type":"object","properties":{"action":{"enum":["step","ask","stop","trip"]},"next_airspeed_mps":{"type":["number","null"]},"stop":{"enum":["margin_rule","max_airspeed","no_identification",null]},"speed_limit_mps":{"type":["number","null"]},"reason":{"type":"string"}},"required":["action","next_airspeed_mps","stop","speed_limit_mps","reason"]}},"required":["tick","segment","step","airspeed_mps","dynamic_pressure_pa","sweeps_used","modes","extra_modes","extra_mode_rejected","flutter_margin","flutter_margin_sigma","identification_error","predicted_flutter_speed_mps","predicted_flutter_speed_lower_mps","no_prediction_reason","damping_trend_flutter_speed_mps","damping_trend_warning","model_flutter_speed_mps","model_update","model_update_error","decision"]}"#;
