//! The `/can/rx` and `/can/tx` records of a session: schema v2 writes one message per tick
//! holding that tick's frames (an MCAP message costs a 16-byte index entry and a record
//! header, more than a CAN frame); v1 wrote one message per frame. Runs write them through
//! [`can_frames_json`]; every reader goes through [`decode_can`], which takes both.

use gustrig_frames::RawFrame;
use thiserror::Error;

#[derive(Debug, Error, PartialEq, Eq)]
pub enum RecordError {
    #[error("not a CAN frame record: {0}")]
    Json(String),
    #[error("frame {index}: {what}")]
    Frame { index: usize, what: String },
}

/// One `/can/rx` or `/can/tx` message as written per tick (v3 and v4: once unpacked from
/// its block): the frames one control tick received or sent.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, schemars::JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct CanFramesRecord {
    pub frames: Vec<CanFrameRecord>,
}

/// One classic CAN frame with its own time.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, schemars::JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct CanFrameRecord {
    /// Arrival (rx) or send (tx) time, ns on the session's log-time clock.
    pub time_ns: u64,
    /// The 11-bit identifier.
    pub id: u16,
    /// The number of data bytes (0 to 8).
    pub dlc: u8,
    /// The data bytes as upper-case hex digit pairs, first byte first.
    #[schemars(with = "String")]
    pub data: HexData,
}

/// Up to eight bytes as hex digits, held inline: replay unpacks some 300 000 ticks of frames
/// per ten minutes through these records, so they must not allocate per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HexData {
    digits: [u8; 16],
    len: u8,
}

impl HexData {
    pub fn new(bytes: &[u8]) -> Self {
        let mut digits = [0u8; 16];
        let len = gustrig_frames::hex::encode(bytes, &mut digits) as u8;
        Self { digits, len }
    }

    pub fn as_str(&self) -> &str {
        // Only ASCII hex digits are ever written.
        std::str::from_utf8(&self.digits[..usize::from(self.len)]).unwrap_or_default()
    }
}

impl serde::Serialize for HexData {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// One tick's frames as one message: `{"frames":[{"time_ns":..,"id":..,"dlc":..,"data":"hex"}]}`,
/// each with its own arrival time: a [`CanFramesRecord`], written directly. Replay unpacks
/// every tick of a session through this; written through serde (a record Vec per tick, a
/// String per frame, the per-string escaping scan) `replay --verify` of the ten-minute session
/// took 2.98 s against 2.88 s. `tests/schemas_match_types.rs` and the unit test below hold the
/// bytes to the record's serde form.
pub fn can_frames_json<'a>(frames: impl IntoIterator<Item = (u64, &'a RawFrame)>) -> Vec<u8> {
    let mut out = Vec::with_capacity(160);
    out.extend_from_slice(b"{\"frames\":[");
    let mut num = itoa::Buffer::new();
    for (i, (time_ns, f)) in frames.into_iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend_from_slice(b"{\"time_ns\":");
        out.extend_from_slice(num.format(time_ns).as_bytes());
        out.extend_from_slice(b",\"id\":");
        out.extend_from_slice(num.format(f.id()).as_bytes());
        out.extend_from_slice(b",\"dlc\":");
        out.extend_from_slice(num.format(f.len()).as_bytes());
        out.extend_from_slice(b",\"data\":\"");
        out.extend_from_slice(HexData::new(f.data()).as_str().as_bytes());
        out.extend_from_slice(b"\"}");
    }
    out.extend_from_slice(b"]}");
    out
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
    let mut bytes = [0u8; 8];
    let n = gustrig_frames::hex::decode(hex.as_bytes(), &mut bytes).map_err(|e| match e {
        gustrig_frames::hex::HexError::NotHex { index } => {
            format!("data \"{hex}\": not hex at character {index}")
        }
        _ => format!("data \"{hex}\": expected 0 to 8 bytes as hex digit pairs"),
    })?;
    RawFrame::new(id, &bytes[..n]).map_err(|e| format!("id {id}: {e}"))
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
    fn written_bytes_are_the_records_serde_form() {
        let frames = [
            RawFrame::new(0x181, &[0xAB, 0x01]).expect("frame"),
            RawFrame::new(0x7FF, &[]).expect("frame"),
            RawFrame::new(0x080, &[1, 2, 3, 4, 5, 6, 7, 0xFF]).expect("frame"),
        ];
        let timed: Vec<(u64, &RawFrame)> = frames
            .iter()
            .enumerate()
            .map(|(i, f)| (u64::MAX - i as u64, f))
            .collect();
        let record = CanFramesRecord {
            frames: timed
                .iter()
                .map(|(t, f)| CanFrameRecord {
                    time_ns: *t,
                    id: f.id(),
                    dlc: f.len(),
                    data: HexData::new(f.data()),
                })
                .collect(),
        };
        assert_eq!(
            can_frames_json(timed.iter().copied()),
            serde_json::to_vec(&record).expect("json")
        );
        assert_eq!(can_frames_json(std::iter::empty()), br#"{"frames":[]}"#);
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
                what: "data \"0G\": not hex at character 1".into()
            })
        );
        let e = decode_can(br#"{"frames":[{"time_ns":1,"id":4096,"data":""}]}"#);
        assert!(
            matches!(e, Err(RecordError::Frame { index: 0, .. })),
            "{e:?}"
        );
        assert!(matches!(decode_can(b"{}"), Err(RecordError::Json(_))));
    }
}
