//! Prediction records as each session schema version stores them. v2 keeps predicted,
//! residual and gust angle at f32 precision: seven digits, more than the model is good for,
//! where f64 digits were half of a v1 file. Runs write this build's version; replay encodes
//! its predictions as the session it verifies did, so that bit-for-bit still means bytes.
//! TickRecords stay f64 in every version: replay compares them bit for bit.
//!
//! v3 (blocks.rs) stores each prediction on a grid of 1/64 of its channel's sensor
//! resolution (the DBC factor of the signal it predicts), as integers: a 1.5 % LSB step,
//! 0.5 % of an LSB rms, far below the measurement's own quantisation, where f32 mantissas
//! were the largest part of a v2 file. The value is then that grid point as f32. It stores
//! no residuals: a v3 residual is `measured − predicted` with the stored prediction, in f64,
//! rounded to f32, recomputed when unpacked. Replay re-runs the predictor bit for bit, so the
//! log's copy of the predictions is for plotting and reports.

use gustrig_control::predictor::{PREDICTED_CHANNELS, Prediction};
use gustrig_frames::messages::{daq_sample_a, daq_sample_b};
use gustrig_telemetry::FIRST_SCHEMA_VERSION;
use serde::Serialize;

/// One `/predictor/prediction` record as v2 and later write it per tick (v3 and v4: once
/// unpacked from its block): the predictor's values for the tick, SI units at f32 precision,
/// for the first five channels of the tick record (root_displacement_m,
/// midspan_flap_accel_mps2, tip_flap_accel_mps2, tip_lag_accel_mps2, body_flap_accel_mps2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct PredictionRecord {
    pub tick: u64,
    /// The predicted value per channel.
    pub predicted: [f32; PREDICTED_CHANNELS],
    /// Measured minus predicted, per channel.
    pub residual: [f32; PREDICTED_CHANNELS],
    /// The gust angle the predictor was fed (reconstructed from the drive's cylinder angle).
    pub gust_angle_rad: f32,
    /// The prediction arrived after its tick's deadline.
    pub late: bool,
}

/// A prediction record as a session of `schema_version` spells it per tick (v3: once
/// unpacked from its block); `measured` are the tick's values.
pub fn prediction_json(
    p: &Prediction,
    schema_version: u32,
    measured: &[f64],
) -> Result<Vec<u8>, serde_json::Error> {
    let mut out = Vec::with_capacity(256);
    write_prediction_json(&mut out, p, schema_version, measured)?;
    Ok(out)
}

/// As [`prediction_json`], appended to `out` (a buffer reused per tick by replay).
pub fn write_prediction_json(
    out: &mut Vec<u8>,
    p: &Prediction,
    schema_version: u32,
    measured: &[f64],
) -> Result<(), serde_json::Error> {
    if schema_version <= FIRST_SCHEMA_VERSION {
        return serde_json::to_writer(out, p);
    }
    if schema_version >= 3 {
        let predicted = std::array::from_fn(|c| v3_stored(c, p.predicted[c]));
        return v3_prediction_json(
            out,
            p.tick,
            &predicted,
            v3_stored(PREDICTED_CHANNELS, p.gust_angle_rad),
            p.late,
            measured,
        );
    }
    serde_json::to_writer(
        out,
        &PredictionRecord {
            tick: p.tick,
            predicted: p.predicted.map(|x| x as f32),
            residual: p.residual.map(|x| x as f32),
            gust_angle_rad: p.gust_angle_rad as f32,
            late: p.late,
        },
    )
}

/// v3 grid points per sensor LSB.
pub const V3_GRID_PER_LSB: f64 = 64.0;

/// The v3 grid step of predicted channel `c` (0..5 as `PREDICTED_CHANNELS`, 5 the gust angle).
pub fn v3_quantum(c: usize) -> f64 {
    let lsb = match c {
        0 => daq_sample_a::signals::ROOT_DISPLACEMENT.factor,
        1 => daq_sample_a::signals::MIDSPAN_FLAP_ACCEL.factor,
        2 => daq_sample_a::signals::TIP_FLAP_ACCEL.factor,
        3 => daq_sample_b::signals::TIP_LAG_ACCEL.factor,
        4 => daq_sample_b::signals::BODY_FLAP_ACCEL.factor,
        _ => daq_sample_b::signals::GUST_ANGLE.factor,
    };
    lsb / V3_GRID_PER_LSB
}

/// The grid count of a prediction (predictions are finite: a diverging model is an error
/// upstream; a saturating cast keeps this total anyway).
pub fn v3_count(c: usize, x: f64) -> i64 {
    (x / v3_quantum(c)).round() as i64
}

/// The stored value of grid count `k`.
pub fn v3_value(c: usize, k: i64) -> f32 {
    (k as f64 * v3_quantum(c)) as f32
}

/// A prediction as v3 stores it.
pub fn v3_stored(c: usize, x: f64) -> f32 {
    v3_value(c, v3_count(c, x))
}

/// The v3 per-tick record: v2's fields, the residual recomputed from the stored prediction.
pub fn v3_prediction_json(
    out: &mut Vec<u8>,
    tick: u64,
    predicted: &[f32; PREDICTED_CHANNELS],
    gust_angle_rad: f32,
    late: bool,
    measured: &[f64],
) -> Result<(), serde_json::Error> {
    let residual = std::array::from_fn(|c| {
        (measured.get(c).copied().unwrap_or(0.0) - f64::from(predicted[c])) as f32
    });
    serde_json::to_writer(
        out,
        &PredictionRecord {
            tick,
            predicted: *predicted,
            residual,
            gust_angle_rad,
            late,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v3_predictions_sit_on_a_sixty_fourth_of_the_sensor_lsb() {
        // Root displacement: 2 µm counts, so a 31.25 nm grid.
        assert!((v3_quantum(0) - 3.125e-8).abs() < 1e-20);
        assert!((v3_quantum(1) - 0.005 / 64.0).abs() < 1e-18);
        assert!((v3_quantum(5) - 1e-5 / 64.0).abs() < 1e-20);
        for (c, x) in [(0, 0.012345678), (2, -12.3456789), (5, 0.0123456)] {
            let err = (f64::from(v3_stored(c, x)) - x).abs();
            assert!(
                err <= 0.5 * v3_quantum(c) * 1.001,
                "{c}: {x} -> error {err}"
            );
        }
    }

    #[test]
    fn v2_predictions_are_f32_and_v1_stay_f64() {
        let p = Prediction {
            tick: 3,
            predicted: [0.1, 0.2, 0.3, 0.4, 1.0 / 3.0],
            residual: [0.0; PREDICTED_CHANNELS],
            gust_angle_rad: -0.010733079590543341,
            late: false,
        };
        let v1 = String::from_utf8(prediction_json(&p, 1, &[]).expect("v1")).expect("utf8");
        let v2 = String::from_utf8(prediction_json(&p, 2, &[]).expect("v2")).expect("utf8");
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
