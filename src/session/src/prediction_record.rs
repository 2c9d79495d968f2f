//! Prediction records as each session schema version stores them. v2 keeps predicted,
//! residual and gust angle at f32 precision: seven digits, more than the model is good for,
//! where f64 digits were half of a v1 file. Runs write this build's version; replay encodes
//! its predictions as the session it verifies did, so that bit-for-bit still means bytes.
//! TickRecords stay f64 in every version: replay compares them bit for bit.

use gustrig_rig::predictor::{PREDICTED_CHANNELS, Prediction};
use gustrig_telemetry::FIRST_SCHEMA_VERSION;
use serde::Serialize;

#[derive(Serialize)]
struct PredictionV2 {
    tick: u64,
    predicted: [f32; PREDICTED_CHANNELS],
    residual: [f32; PREDICTED_CHANNELS],
    gust_angle_rad: f32,
    late: bool,
}

/// A prediction record as a session of `schema_version` stores it.
pub fn prediction_json(p: &Prediction, schema_version: u32) -> Result<Vec<u8>, serde_json::Error> {
    let mut out = Vec::with_capacity(256);
    write_prediction_json(&mut out, p, schema_version)?;
    Ok(out)
}

/// As [`prediction_json`], appended to `out` (a buffer reused per tick by replay).
pub fn write_prediction_json(
    out: &mut Vec<u8>,
    p: &Prediction,
    schema_version: u32,
) -> Result<(), serde_json::Error> {
    if schema_version <= FIRST_SCHEMA_VERSION {
        return serde_json::to_writer(out, p);
    }
    serde_json::to_writer(
        out,
        &PredictionV2 {
            tick: p.tick,
            predicted: p.predicted.map(|x| x as f32),
            residual: p.residual.map(|x| x as f32),
            gust_angle_rad: p.gust_angle_rad as f32,
            late: p.late,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v2_predictions_are_f32_and_v1_stay_f64() {
        let p = Prediction {
            tick: 3,
            predicted: [0.1, 0.2, 0.3, 0.4, 1.0 / 3.0],
            residual: [0.0; PREDICTED_CHANNELS],
            gust_angle_rad: -0.010733079590543341,
            late: false,
        };
        let v1 = String::from_utf8(prediction_json(&p, 1).expect("v1")).expect("utf8");
        let v2 = String::from_utf8(prediction_json(&p, 2).expect("v2")).expect("utf8");
        assert!(v1.contains("0.3333333333333333"), "{v1}");
        assert!(
            v2.contains("0.33333334") && !v2.contains("0.3333333333"),
            "{v2}"
        );
        assert!(v2.starts_with("{\"tick\":3,\"predicted\":["), "{v2}");
        let back: serde_json::Value = serde_json::from_str(&v2).expect("json");
        assert_eq!(
            back["gust_angle_rad"].as_f64().map(|x| x as f32),
            Some(-0.010733079_f32)
        );
    }
}
