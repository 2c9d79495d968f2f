//! Recovery and strict reading against a tiny session: every truncation point and many
//! corrupted bytes must give typed errors or partial results, never a panic.

use std::io::Cursor;
use std::path::PathBuf;

use gustrig_telemetry::{
    SessionInfo, SessionWriter, TelemetryError, Topic, read_messages, recover, recover_bytes,
};

const MESSAGES: u64 = 60;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gustrig-telemetry-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join(name)
}

/// 60 messages over 6 s of log time: the writer closes a chunk each second, so the file has
/// several chunks, an attachment and metadata, like a real session in miniature.
fn tiny_session(name: &str) -> (PathBuf, Vec<u8>) {
    let path = tmp(name);
    let mut info = SessionInfo::default();
    info.entries.insert("plan".into(), "tiny".into());
    let mut w = SessionWriter::create(&path, &info).expect("create");
    w.attach("plan.toml", "text/plain", b"[plan]\nname = \"tiny\"\n")
        .expect("attach");
    for i in 0..MESSAGES {
        let topic = if i % 3 == 0 {
            Topic::Prediction
        } else {
            Topic::Tick
        };
        let body = format!("{{\"tick\":{i},\"values\":[{i},1,2,3,4,5]}}");
        w.write(topic, i * 100_000_000, body.as_bytes())
            .expect("write");
    }
    w.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read back");
    (path, bytes)
}

fn count_messages(mcap: &[u8]) -> u64 {
    let mut n = 0;
    for m in mcap::MessageStream::new(mcap).expect("recovered output is a valid MCAP") {
        m.expect("valid message");
        n += 1;
    }
    n
}

fn try_recover(
    input: &[u8],
) -> Result<(gustrig_telemetry::RecoverReport, Vec<u8>), TelemetryError> {
    recover_bytes(input, "in", "out", Cursor::new(Vec::new())).map(|(r, c)| (r, c.into_inner()))
}

#[test]
fn intact_file_recovers_everything_without_loss() {
    let (path, bytes) = tiny_session("intact.mcap");
    let (r, out) = try_recover(&bytes).expect("recover");
    assert_eq!(r.messages_recovered, MESSAGES);
    assert_eq!(r.messages_lost_estimate, 0);
    assert!(r.complete && !r.lossy(), "{r:?}");
    assert!(r.chunks_recovered >= 5, "{r:?}");
    assert_eq!(r.attachments_recovered, 1);
    assert_eq!(r.metadata_recovered, 1);
    assert_eq!(count_messages(&out), MESSAGES);

    let fixed = tmp("intact-fixed.mcap");
    let r2 = recover(&path, &fixed).expect("recover to file");
    assert_eq!(r2, r);
    let s = read_messages(&fixed).expect("strict read of the recovered file");
    let total: usize = s.topics.values().map(Vec::len).sum();
    assert_eq!(total as u64, MESSAGES);
    assert_eq!(s.attachments.len(), 1);
    assert_eq!(s.metadata.get("plan").map(String::as_str), Some("tiny"));
}

#[test]
fn every_truncation_point_is_handled() {
    let (_, bytes) = tiny_session("truncate.mcap");
    let mut last = 0;
    for n in 0..bytes.len() {
        match try_recover(&bytes[..n]) {
            Ok((r, out)) => {
                // Only a cut inside the summary section (after the data end) loses nothing.
                if !r.lossy() {
                    assert_eq!(r.messages_recovered, MESSAGES, "cut at {n}: {r:?}");
                }
                assert!(r.messages_recovered <= MESSAGES);
                // A longer prefix never recovers less.
                assert!(r.messages_recovered >= last, "cut at {n}: {r:?}");
                last = r.messages_recovered;
                assert_eq!(count_messages(&out), r.messages_recovered, "cut at {n}");
            }
            Err(TelemetryError::NotMcap { .. }) => assert!(n < 8, "cut at {n}"),
            Err(TelemetryError::NothingRecovered { .. }) => assert_eq!(last, 0, "cut at {n}"),
            Err(e) => panic!("cut at {n}: unexpected error {e}"),
        }
    }
    assert!(
        last > MESSAGES / 2,
        "recovered only {last} from the longest cut"
    );
}

#[test]
fn corrupted_bytes_never_panic() {
    let (_, bytes) = tiny_session("flip.mcap");
    // xorshift: deterministic without a dependency.
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    for pos in 0..bytes.len() {
        let mut b = bytes.clone();
        b[pos] ^= 1 << (next() % 8);
        if let Ok((r, out)) = try_recover(&b) {
            assert!(r.messages_recovered <= MESSAGES + 1);
            assert_eq!(count_messages(&out), r.messages_recovered, "flip at {pos}");
        }
    }
    for _ in 0..300 {
        let mut b = bytes.clone();
        for _ in 0..8 {
            let i = (next() % b.len() as u64) as usize;
            b[i] = next() as u8;
        }
        let _ = try_recover(&b);
    }
}

#[test]
fn strict_reading_refuses_damaged_files() {
    let (_, bytes) = tiny_session("strict.mcap");
    let cut = tmp("strict-cut.mcap");
    // Half-way through the data section (the footer's summary_start is where it ends): a cut
    // in the summary alone leaves every message readable.
    let n = bytes.len();
    let at = n - 8 - 4 - 8 - 8;
    let summary_start = u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes")) as usize;
    assert!(summary_start > 0 && summary_start < n, "{summary_start}");
    std::fs::write(&cut, &bytes[..summary_start / 2]).expect("write");
    match read_messages(&cut) {
        Err(TelemetryError::Damaged { .. }) => {}
        other => panic!("expected Damaged, got {other:?}"),
    }
    let junk = tmp("junk.mcap");
    std::fs::write(&junk, b"not an mcap at all").expect("write");
    assert!(matches!(
        read_messages(&junk),
        Err(TelemetryError::NotMcap { .. })
    ));
    assert!(matches!(
        recover(&junk, &tmp("junk-fixed.mcap")),
        Err(TelemetryError::NotMcap { .. })
    ));
    assert!(!tmp("junk-fixed.mcap").exists());
    assert!(!tmp("junk-fixed.mcap.partial").exists());
}

/// Found by the `recover_session` fuzz target: an attachment opcode where the header record
/// belongs, with a body too short for its fields. mcap's parser slices that without a check;
/// recovery must not hand it such a record.
#[test]
fn a_short_attachment_in_the_header_slot_does_not_panic() {
    let input: [u8; 82] = [
        0x00, 0x0a, 0x00, 0x00, 0x00, 0x60, 0x00, 0x00, 0x09, 0x2f, 0x00, 0x00, 0x00, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x89, 0x4d, 0x43, 0x41,
        0x50, 0x30, 0x0d, 0x0a, 0x00, 0x00, 0x00, 0x00, 0x6f, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01,
        0x00, 0x00, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x03, 0x00, 0x00, 0x00,
    ];
    match try_recover(&input) {
        Ok(_)
        | Err(TelemetryError::NotMcap { .. })
        | Err(TelemetryError::NothingRecovered { .. }) => {}
        Err(e) => panic!("unexpected error kind: {e}"),
    }
}
