//! The tick-rate records of the session log: how schema version 2 writes CAN frames and
//! predictions, and how every version reads them back. Runs write them; replay reads the
//! frames and writes predictions exactly as the session it verifies did.
//!
//! Version 2 differs from 1 where the bytes went (`tools/log_layout_study.py`): one
//! `/can/rx` and one `/can/tx` message per tick instead of one per frame (each MCAP message
//! costs a 16-byte index entry and a record header, more than a CAN frame), and predictions
//! at f32 precision (seven digits; the model is not good to more, and f64 digits were half
//! of a v1 file). TickRecords stay f64: replay compares them bit for bit.

use std::fmt::Write as _;

use gustrig_frames::RawFrame;
use gustrig_rig::predictor::{PREDICTED_CHANNELS, Prediction};
use serde::Serialize;
use thiserror::Error;

/// The schema version of sessions written before it was recorded in the metadata.
pub const FIRST_SCHEMA_VERSION: u32 = 1;

#[derive(Debug, Error, PartialEq, Eq)]
pub enum RecordError {
    #[error("not a CAN frame record: {0}")]
    Json(String),
    #[error("frame {index}: {what}")]
    Frame { index: usize, what: String },
}

/// One tick's frames as one message: `{"frames":[{"time_ns":..,"id":..,"dlc":..,"data":"hex"}]}`,
/// each with its own arrival time.
pub fn can_frames_json<'a>(frames: impl IntoIterator<Item = (u64, &'a RawFrame)>) -> Vec<u8> {
    let mut s = String::with_capacity(160);
    s.push_str("{\"frames\":[");
    for (i, (t, f)) in frames.into_iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        push_frame(&mut s, t, f);
    }
    s.push_str("]}");
    s.into_bytes()
}

fn push_frame(s: &mut String, time_ns: u64, f: &RawFrame) {
    // Writing into a String cannot fail.
    let _ = write!(
        s,
        "{{\"time_ns\":{time_ns},\"id\":{},\"dlc\":{},\"data\":\"",
        f.id(),
        f.len()
    );
    for b in f.data() {
        let _ = write!(s, "{b:02X}");
    }
    s.push_str("\"}");
}

#[derive(Debug, serde::Deserialize)]
struct FrameRecord<'a> {
    time_ns: u64,
    id: u64,
    #[serde(borrow)]
    data: std::borrow::Cow<'a, str>,
}

/// Schema v2: a tick's frames.
#[derive(Debug, serde::Deserialize)]
struct Batch<'a> {
    #[serde(borrow)]
    frames: Vec<FrameRecord<'a>>,
}

/// The frames of a `/can/rx` or `/can/tx` message of any schema version, each with its
/// arrival time in ns.
pub fn decode_can(payload: &[u8]) -> Result<Vec<(u64, RawFrame)>, RecordError> {
    // Tried in turn rather than as an untagged enum, which would buffer every message
    // into an intermediate tree first (replay reads some 300 000 of them per 10 minutes).
    let frames = match serde_json::from_slice::<Batch<'_>>(payload) {
        Ok(b) => b.frames,
        Err(v2) => match serde_json::from_slice::<FrameRecord<'_>>(payload) {
            Ok(one) => vec![one],
            Err(_) => return Err(RecordError::Json(v2.to_string())),
        },
    };
    frames
        .iter()
        .enumerate()
        .map(|(index, f)| {
            let frame = parse_frame(f).map_err(|what| RecordError::Frame { index, what })?;
            Ok((f.time_ns, frame))
        })
        .collect()
}

fn parse_frame(f: &FrameRecord<'_>) -> Result<RawFrame, String> {
    let id = u16::try_from(f.id).map_err(|_| format!("id {} is not an 11-bit CAN id", f.id))?;
    let hex: &str = &f.data;
    if !hex.len().is_multiple_of(2) || hex.len() > 16 {
        return Err(format!(
            "data \"{hex}\": expected 0 to 8 bytes as hex digit pairs"
        ));
    }
    let bytes = (0..hex.len())
        .step_by(2)
        .map(|i| {
            hex.get(i..i + 2)
                .and_then(|p| u8::from_str_radix(p, 16).ok())
                .ok_or_else(|| format!("data \"{hex}\": not hex at character {i}"))
        })
        .collect::<Result<Vec<u8>, String>>()?;
    RawFrame::new(id, &bytes).map_err(|e| format!("id {id}: {e}"))
}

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
    if schema_version <= FIRST_SCHEMA_VERSION {
        return serde_json::to_vec(p);
    }
    serde_json::to_vec(&PredictionV2 {
        tick: p.tick,
        predicted: p.predicted.map(|x| x as f32),
        residual: p.residual.map(|x| x as f32),
        gust_angle_rad: p.gust_angle_rad as f32,
        late: p.late,
    })
}

/// The schema version a session's metadata declares (version 1 did not always say).
pub fn schema_version_of(metadata: &std::collections::BTreeMap<String, String>) -> u32 {
    metadata
        .get("session_schema_version")
        .and_then(|v| v.parse().ok())
        .unwrap_or(FIRST_SCHEMA_VERSION)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Any tick's frames survive the v2 encoding, in order, with their times.
        #[test]
        fn frames_round_trip(frames in proptest::collection::vec(
            (any::<u64>(), 0u16..0x800, proptest::collection::vec(any::<u8>(), 0..=8)), 0..12)
        ) {
            let raw: Vec<(u64, RawFrame)> = frames
                .iter()
                .map(|(t, id, d)| (*t, RawFrame::new(*id, d).expect("valid frame")))
                .collect();
            let json = can_frames_json(raw.iter().map(|(t, f)| (*t, f)));
            prop_assert_eq!(decode_can(&json).expect("decodes"), raw);
        }

        /// Arbitrary bytes are an error or frames, never a panic.
        #[test]
        fn any_bytes_decode_or_fail_cleanly(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode_can(&bytes);
        }
    }

    #[test]
    fn reads_v1_single_frames_and_names_what_is_wrong() {
        let v1 = br#"{"time_ns":3691406250,"id":656,"dlc":8,"data":"B00300F7FF4E0040"}"#;
        let got = decode_can(v1).expect("v1 frame");
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, 3_691_406_250);
        assert_eq!(got[0].1.id(), 656);
        assert_eq!(
            got[0].1.data(),
            &[0xB0, 0x03, 0x00, 0xF7, 0xFF, 0x4E, 0x00, 0x40]
        );
        let bad =
            br#"{"frames":[{"time_ns":1,"id":1,"data":"00"},{"time_ns":2,"id":1,"data":"0G"}]}"#;
        assert_eq!(
            decode_can(bad),
            Err(RecordError::Frame {
                index: 1,
                what: "data \"0G\": not hex at character 0".into()
            })
        );
        let e = decode_can(br#"{"frames":[{"time_ns":1,"id":4096,"data":""}]}"#);
        assert!(
            matches!(e, Err(RecordError::Frame { index: 0, .. })),
            "{e:?}"
        );
        assert!(matches!(decode_can(b"{}"), Err(RecordError::Json(_))));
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
