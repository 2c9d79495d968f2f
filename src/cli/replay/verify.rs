//! What `replay --verify` demands of a session, which may come from an older build.
//!
//! TickRecords: the control step is deterministic integer-and-IEEE code with no model inside,
//! so they must equal the log bit for bit whatever build wrote it. Predictions: bit for bit
//! only when the session records the running build's model numerics identity; under other
//! numerics (a reformulated right-hand side, another target) the last bits may legitimately
//! differ, so the largest difference per channel is reported instead, with the reason.

use std::collections::BTreeMap;

use gustrig_control::predictor::{PREDICTED_CHANNELS, Prediction};
use gustrig_session::MODEL_NUMERICS_KEY;
use gustrig_session::prediction_record::v3_stored;
use serde_json::Value;

/// How logged predictions are checked.
#[derive(Debug, Clone, PartialEq)]
pub enum PredictionCheck {
    Bitwise,
    /// Why not bit for bit.
    Closeness(String),
}

pub fn prediction_check(metadata: &BTreeMap<String, String>) -> PredictionCheck {
    let running = gustrig_model::numerics_identity();
    match metadata.get(MODEL_NUMERICS_KEY) {
        Some(logged) if *logged == running => PredictionCheck::Bitwise,
        Some(logged) => PredictionCheck::Closeness(format!(
            "the session was written by {logged:?}, this build is {running:?}"
        )),
        None => PredictionCheck::Closeness(format!(
            "the session records no model numerics identity (written before it was \
             recorded), this build is {running:?}"
        )),
    }
}

/// Largest |logged - replayed| prediction per channel, beside the largest |logged| value
/// for scale. Compared at the precision the session stored (f32 from schema v2, a grid
/// finer than the sensor from v3), so that storage rounding is not reported as a model
/// difference.
#[derive(Debug, Clone, Default)]
pub struct PredictionDiff {
    /// The session's schema version: how it stored predictions.
    version: u32,
    max_diff: [f64; PREDICTED_CHANNELS],
    max_logged: [f64; PREDICTED_CHANNELS],
    compared: u64,
    /// Logged predictions without a full numeric `predicted` array.
    unreadable: u64,
}

impl PredictionDiff {
    pub fn for_schema(version: u32) -> Self {
        Self {
            version,
            ..Self::default()
        }
    }

    pub fn add(&mut self, logged: &[u8], replayed: &Prediction) {
        let values: Option<Vec<f64>> = serde_json::from_slice::<Value>(logged).ok().and_then(|v| {
            v.get("predicted")?
                .as_array()?
                .iter()
                .map(Value::as_f64)
                .collect()
        });
        let Some(values) = values.filter(|v| v.len() == PREDICTED_CHANNELS) else {
            self.unreadable += 1;
            return;
        };
        self.compared += 1;
        for (c, (&old, &new)) in values.iter().zip(&replayed.predicted).enumerate() {
            // Logged f32 values read back as the f64 nearest their shortest decimal: `as
            // f32` recovers the stored bits.
            let (old, new) = match self.version {
                v if v <= gustrig_telemetry::FIRST_SCHEMA_VERSION => (old, new),
                2 => (f64::from(old as f32), f64::from(new as f32)),
                _ => (f64::from(old as f32), f64::from(v3_stored(c, new))),
            };
            // Identical bits count as no difference even for infinities.
            let d = if old.to_bits() == new.to_bits() {
                0.0
            } else {
                (old - new).abs()
            };
            if d.is_nan() {
                self.max_diff[c] = f64::INFINITY;
            } else if d > self.max_diff[c] {
                self.max_diff[c] = d;
            }
            self.max_logged[c] = self.max_logged[c].max(old.abs());
        }
    }

    /// Lines for the operator, channel names with their units.
    pub fn report(&self, names: &[&str]) -> String {
        let mut s = format!(
            "largest |logged - replayed| prediction over {} ticks (largest |logged| for scale):",
            self.compared
        );
        for c in 0..PREDICTED_CHANNELS {
            s.push_str(&format!(
                "\n  {:<26} {:>11.4e} (of {:.4e})",
                names.get(c).copied().unwrap_or("?"),
                self.max_diff[c],
                self.max_logged[c]
            ));
        }
        if self.unreadable > 0 {
            s.push_str(&format!(
                "\n  {} logged prediction(s) had no numeric `predicted` array and were skipped",
                self.unreadable
            ));
        }
        s
    }
}

/// First key whose value differs between two JSON objects (for the --verify message).
pub fn first_difference(a: &Value, b: &Value) -> String {
    match (a.as_object(), b.as_object()) {
        (Some(x), Some(y)) => x
            .iter()
            .find(|(k, v)| y.get(*k) != Some(*v))
            .map(|(k, v)| {
                format!(
                    "{k}: logged {v}, replayed {}",
                    y.get(k).unwrap_or(&Value::Null)
                )
            })
            .unwrap_or_else(|| "(same fields, different bytes)".into()),
        _ => "(not JSON objects)".into(),
    }
}
