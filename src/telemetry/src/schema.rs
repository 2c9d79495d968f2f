//! The session's channels and their JSON schemas.

/// Bumped whenever a channel's payload changes incompatibly; readers accept all earlier ones.
/// 2: one `/can/rx` and one `/can/tx` message per tick (v1: one per frame), predictions at
/// f32 precision. 3: the four tick-rate topics carry one protobuf block per second of
/// session (`columns.rs`) instead of a JSON message per tick; residuals are recomputed.
pub const SESSION_SCHEMA_VERSION: u32 = 3;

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
}

impl Topic {
    pub const ALL: [Topic; 7] = [
        Topic::CanRx,
        Topic::CanTx,
        Topic::Tick,
        Topic::Prediction,
        Topic::Event,
        Topic::PointResult,
        Topic::ClearanceStep,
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
        }
    }

    /// The per-tick record's JSON schema (for v3 block topics: the unpacked form).
    pub fn schema(self) -> &'static str {
        match self {
            Topic::CanRx | Topic::CanTx => {
                r#"{"type":"object","description":"the frames one control tick received or sent","properties":{"frames":{"type":"array","items":{"type":"object","properties":{"time_ns":{"type":"integer","description":"arrival (rx) or send (tx) time"},"id":{"type":"integer"},"dlc":{"type":"integer"},"data":{"type":"string","description":"hex bytes"}},"required":["time_ns","id","dlc","data"]}}},"required":["frames"]}"#
            }
            Topic::Tick => {
                r#"{"type":"object","description":"one control tick (256 Hz); values in SI units, see channel names","properties":{"tick":{"type":"integer"},"time_ns":{"type":"integer"},"state":{"type":"string"},"phase":{"type":"string"},"segment":{"type":"integer"},"recording":{"type":"boolean"},"values":{"type":"array","items":{"type":"number"}},"airspeed_mps":{"type":"number"},"drive_speed_rev_per_s":{"type":"number"},"cylinder_angle_rad":{"type":"number"},"cmd_speed_rev_per_s":{"type":"number"}}}"#
            }
            Topic::Prediction => {
                r#"{"type":"object","description":"the predictor's values for one tick (SI units, f32 precision), residual = measured - predicted","properties":{"tick":{"type":"integer"},"late":{"type":"boolean"},"predicted":{"type":"array","items":{"type":"number"}},"residual":{"type":"array","items":{"type":"number"}},"gust_angle_rad":{"type":"number"}}}"#
            }
            Topic::Event => {
                r#"{"type":"object","properties":{"tick":{"type":"integer"},"event":{"type":"string"},"text":{"type":"string"}}}"#
            }
            Topic::PointResult => {
                r#"{"type":"object","properties":{"segment":{"type":"integer"},"label":{"type":"string"},"measured_rms":{"type":"object"},"predicted_rms":{"type":"object"}}}"#
            }
            Topic::ClearanceStep => CLEARANCE_STEP_SCHEMA,
        }
    }
}

/// `/clearance/step`: one line of the live flutter clearance (SI units; F in 1/s^4).
const CLEARANCE_STEP_SCHEMA: &str = r#"{"type":"object","description":"one flutter-clearance step: the flutter pair identified from the known gust input, the Zimmerman-Weissenburger margin, the four flutter-speed estimates and the decision on the next step","properties":{"tick":{"type":"integer"},"segment":{"type":"integer"},"step":{"type":"integer"},"airspeed_mps":{"type":"number"},"dynamic_pressure_pa":{"type":"number"},"sweeps_used":{"type":"integer"},"modes":{"type":"array","items":{"type":"object","properties":{"frequency_hz":{"type":"number"},"frequency_sigma_hz":{"type":"number"},"damping_ratio":{"type":"number"},"damping_ratio_sigma":{"type":"number"}},"required":["frequency_hz","frequency_sigma_hz","damping_ratio","damping_ratio_sigma"]}},"extra_modes":{"type":"array","description":"further modes resolved in the band besides the pair (a support mode): fitted by the model update, not by the margin","items":{"type":"object","properties":{"frequency_hz":{"type":"number"},"frequency_sigma_hz":{"type":"number"},"damping_ratio":{"type":"number"},"damping_ratio_sigma":{"type":"number"}},"required":["frequency_hz","frequency_sigma_hz","damping_ratio","damping_ratio_sigma"]}},"extra_mode_rejected":{"type":["string","null"],"description":"why a fit with one more mode was not kept"},"flutter_margin":{"type":["number","null"]},"flutter_margin_sigma":{"type":["number","null"]},"identification_error":{"type":["string","null"]},"predicted_flutter_speed_mps":{"type":["number","null"]},"predicted_flutter_speed_lower_mps":{"type":["number","null"]},"no_prediction_reason":{"type":["string","null"]},"damping_trend_flutter_speed_mps":{"type":["number","null"]},"damping_trend_warning":{"type":["string","null"]},"model_flutter_speed_mps":{"type":["number","null"]},"model_update":{"type":["object","null"],"description":"the predictor's model updated to the measured modes (fourth estimate)","properties":{"model":{"type":"string"},"candidates":{"type":"array","items":{"type":"object","properties":{"model":{"type":"string"},"chi2_per_dof":{"type":"number"},"consistent":{"type":"boolean"},"flutter_speed_mps":{"type":["number","null"]},"flutter_speed_lower_mps":{"type":["number","null"]}},"required":["model","chi2_per_dof","consistent","flutter_speed_mps","flutter_speed_lower_mps"]}},"scales":{"type":"array","items":{"type":"object","properties":{"name":{"type":"string"},"scale":{"type":"number"},"scale_sigma":{"type":"number"}},"required":["name","scale","scale_sigma"]}},"chi2_per_dof":{"type":"number"},"chi2_per_dof_initial":{"type":"number"},"flutter_speed_mps":{"type":["number","null"]},"flutter_speed_sigma_mps":{"type":["number","null"]},"flutter_speed_lower_mps":{"type":["number","null"]},"trip_damping_speed_mps":{"type":["number","null"]},"evaluations":{"type":"integer"}},"required":["model","candidates","scales","chi2_per_dof","chi2_per_dof_initial","flutter_speed_mps","flutter_speed_sigma_mps","flutter_speed_lower_mps","trip_damping_speed_mps","evaluations"]},"model_update_error":{"type":["string","null"]},"decision":{"type":"object","properties":{"action":{"enum":["step","ask","stop","trip"]},"next_airspeed_mps":{"type":["number","null"]},"stop":{"enum":["margin_rule","max_airspeed","no_identification",null]},"speed_limit_mps":{"type":["number","null"]},"reason":{"type":"string"}},"required":["action","next_airspeed_mps","stop","speed_limit_mps","reason"]}},"required":["tick","segment","step","airspeed_mps","dynamic_pressure_pa","sweeps_used","modes","extra_modes","extra_mode_rejected","flutter_margin","flutter_margin_sigma","identification_error","predicted_flutter_speed_mps","predicted_flutter_speed_lower_mps","no_prediction_reason","damping_trend_flutter_speed_mps","damping_trend_warning","model_flutter_speed_mps","model_update","model_update_error","decision"]}"#;
