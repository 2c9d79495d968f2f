//! Every session reader against a small session cut at every byte offset and corrupted by a
//! seeded byte-flip loop: `read_summary`, `read_messages` (strict) and `recover` (tolerant,
//! through the shared scan) must each return a typed error or a consistent partial result,
//! and never panic. Panics are caught per case so one run lists every offending input.

use std::io::Cursor;
use std::panic::{AssertUnwindSafe, catch_unwind};

use gustrig_telemetry::{
    SessionInfo, SessionWriter, TelemetryError, Topic, read_messages_bytes, read_summary_bytes,
    recover_bytes,
};

/// Messages per topic: with every topic and ten log-time seconds the writer closes a chunk
/// about every second, so the file has several chunks and stays some tens of KB.
const PER_TOPIC: u64 = 8;
const MESSAGES: u64 = PER_TOPIC * Topic::ALL.len() as u64;

/// A session in miniature: every topic, two attachments, the session metadata, a summary
/// (most of its bytes are the topics' generated JSON schemas).
/// `tag` keeps the files of tests running in parallel apart.
fn small_session(tag: &str) -> Vec<u8> {
    let dir = std::env::temp_dir().join(format!("gustrig-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(format!("{tag}.mcap"));
    let mut info = SessionInfo::default();
    info.entries.insert("plan".into(), "robustness".into());
    let mut w = SessionWriter::create(&path, &info).expect("create");
    w.attach(
        "plan.toml",
        "text/plain",
        b"[plan]\nname = \"robustness\"\n",
    )
    .expect("attach plan");
    w.attach("rig.toml", "text/plain", b"[rig]\nname = \"tiny\"\n")
        .expect("attach rig");
    for i in 0..PER_TOPIC {
        // `/controller/log` is derived from each event: every topic ends up with PER_TOPIC.
        for (k, topic) in Topic::SOURCES.into_iter().enumerate() {
            let t = (i * Topic::ALL.len() as u64 + k as u64) * 250_000_000;
            let body = format!("{{\"tick\":{i},\"values\":[{i},{k},0.5,-1.25]}}");
            w.write(topic, t, body.as_bytes()).expect("write");
        }
    }
    w.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read back");
    assert!(
        (2_000..48_000).contains(&bytes.len()),
        "the session should be some tens of KB, is {} bytes",
        bytes.len()
    );
    bytes
}

/// Where the data section ends (the end of the data-end record), framed by hand so the test
/// does not trust the code under test.
fn data_end_end(bytes: &[u8]) -> usize {
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let end = pos + 9 + usize::try_from(len).expect("length fits");
        if bytes[pos] == 0x0F {
            return end;
        }
        pos = end;
    }
    panic!("no data-end record in the intact session");
}

/// A typed error, and one that says where a damaged file went wrong.
fn typed(e: &TelemetryError) -> bool {
    if let TelemetryError::Damaged { message, .. } = e {
        return message.contains("at byte ");
    }
    matches!(
        e,
        TelemetryError::Mcap { .. }
            | TelemetryError::NotMcap { .. }
            | TelemetryError::Damaged { .. }
            | TelemetryError::Format { .. }
            | TelemetryError::NothingRecovered { .. }
    )
}

/// Runs one reader, turning a panic into a failure message for `case`.
fn guarded<T>(
    failures: &mut Vec<String>,
    case: &str,
    reader: &str,
    f: impl FnOnce() -> T,
) -> Option<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => Some(v),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            failures.push(format!("{case}: {reader} panicked: {msg}"));
            None
        }
    }
}

/// What the readers made of one input.
struct Outcome {
    summary_ok: bool,
    strict_messages: Option<u64>,
    recovered: Option<u64>,
}

/// Runs the three readers on `input` and checks what holds for any input: typed errors, a
/// strict read never holding more messages than were written, recovery lossless only when it
/// has them all, and a recovered file the strict reader accepts. Recovery may turn each
/// changed byte into at most one phantom record (an index whose opcode became a message's),
/// hence `changed`.
fn read_all(input: &[u8], changed: u64, case: &str, failures: &mut Vec<String>) -> Outcome {
    let mut out = Outcome {
        summary_ok: false,
        strict_messages: None,
        recovered: None,
    };
    match guarded(failures, case, "read_summary", || {
        read_summary_bytes(input, "in")
    }) {
        Some(Ok(s)) => {
            out.summary_ok = true;
            let per_channel: u64 = s.channels.iter().map(|c| c.messages).sum();
            if per_channel != s.messages {
                failures.push(format!(
                    "{case}: read_summary channel counts add to {per_channel}, total says {}",
                    s.messages
                ));
            }
        }
        Some(Err(e)) if !typed(&e) => failures.push(format!("{case}: read_summary: {e}")),
        _ => {}
    }
    match guarded(failures, case, "read_messages", || {
        read_messages_bytes(input, "in")
    }) {
        Some(Ok(m)) => {
            out.strict_messages = Some(m.topics.values().map(|v| v.len() as u64).sum());
        }
        Some(Err(e)) if !typed(&e) => failures.push(format!("{case}: read_messages: {e}")),
        _ => {}
    }
    let recovered = guarded(failures, case, "recover", || {
        recover_bytes(input, "in", "out", Cursor::new(Vec::new()))
    });
    match recovered {
        Some(Ok((r, sink))) => {
            out.recovered = Some(r.messages_recovered);
            if !r.lossy() && r.messages_recovered != MESSAGES {
                failures.push(format!(
                    "{case}: recovery claims no loss with {} of {MESSAGES} messages",
                    r.messages_recovered
                ));
            }
            if r.messages_recovered > MESSAGES + changed {
                failures.push(format!(
                    "{case}: recovered {} of {MESSAGES} messages",
                    r.messages_recovered
                ));
            }
            let fixed = sink.into_inner();
            match guarded(
                failures,
                case,
                "read_messages of the recovered file",
                || read_messages_bytes(&fixed, "out"),
            ) {
                Some(Ok(m)) => {
                    let n: u64 = m.topics.values().map(|v| v.len() as u64).sum();
                    if n != r.messages_recovered {
                        failures.push(format!(
                            "{case}: recovered file holds {n} messages, report says {}",
                            r.messages_recovered
                        ));
                    }
                }
                Some(Err(e)) => {
                    failures.push(format!("{case}: recovered file is not a session: {e}"))
                }
                None => {}
            }
        }
        Some(Err(e)) if !typed(&e) => failures.push(format!("{case}: recover: {e}")),
        _ => {}
    }
    if let Some(n) = out.strict_messages.filter(|&n| n > MESSAGES) {
        failures.push(format!(
            "{case}: strict read found {n} of {MESSAGES} messages"
        ));
    }
    out
}

fn assert_none(failures: &[String], cases: usize) {
    assert!(
        failures.is_empty(),
        "{} problem(s) in {cases} inputs, the first ones:\n{}",
        failures.len(),
        failures
            .iter()
            .take(20)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[test]
fn every_truncation_gives_a_typed_error_or_a_partial_result() {
    let bytes = small_session("cut");
    let data_end = data_end_end(&bytes);
    let mut failures = Vec::new();
    let mut last_recovered = 0;
    for n in 0..=bytes.len() {
        let case = format!("cut at {n} of {}", bytes.len());
        let o = read_all(&bytes[..n], 0, &case, &mut failures);
        // The strict reader needs the whole data section, and then it has everything.
        match o.strict_messages {
            Some(m) if n < data_end || m != MESSAGES => failures.push(format!(
                "{case}: strict read accepted {m} messages (data section ends at {data_end})"
            )),
            None if n >= data_end => {
                failures.push(format!("{case}: strict read refused a whole data section"))
            }
            _ => {}
        }
        // So does the summary reader.
        if o.summary_ok != (n >= data_end) {
            failures.push(format!("{case}: read_summary ok = {}", o.summary_ok));
        }
        // A longer prefix never recovers less.
        let r = o.recovered.unwrap_or(0);
        if r < last_recovered {
            failures.push(format!("{case}: recovered {r} after {last_recovered}"));
        }
        last_recovered = r;
    }
    assert_none(&failures, bytes.len() + 1);
    assert_eq!(last_recovered, MESSAGES);
}

/// Starts of the top-level records, framed by hand.
fn record_starts(bytes: &[u8]) -> Vec<usize> {
    let mut v = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        v.push(pos);
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes"));
        pos += 9 + usize::try_from(len).expect("length fits");
    }
    v
}

/// A flipped opcode bit turns a chunk into a footer, a data end, an index or an unknown
/// record, each of which a scan would skip or stop at: the strict readers must notice (via
/// the data section CRC or the footer's position) instead of returning fewer messages.
#[test]
fn every_flipped_opcode_bit_is_noticed_by_the_strict_readers() {
    let bytes = small_session("opcode");
    let data_end = data_end_end(&bytes);
    let mut failures = Vec::new();
    let mut cases = 0;
    for start in record_starts(&bytes).into_iter().filter(|&p| p < data_end) {
        for bit in 0..8 {
            cases += 1;
            let mut b = bytes.clone();
            b[start] ^= 1 << bit;
            let case = format!(
                "opcode 0x{:02x} at byte {start} -> 0x{:02x}",
                bytes[start], b[start]
            );
            let o = read_all(&b, 1, &case, &mut failures);
            if let Some(m) = o.strict_messages.filter(|&m| m != MESSAGES) {
                failures.push(format!(
                    "{case}: strict read silently returned {m} of {MESSAGES}"
                ));
            }
            if o.summary_ok && o.strict_messages.is_none() {
                failures.push(format!(
                    "{case}: read_summary accepted what read_messages refused"
                ));
            }
        }
    }
    assert_none(&failures, cases);
}

#[test]
fn flipped_bytes_give_a_typed_error_or_a_partial_result() {
    let bytes = small_session("flip");
    // xorshift: deterministic without a dependency.
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let mut failures = Vec::new();
    const CASES: usize = 600;
    for case in 0..CASES {
        let mut b = bytes.clone();
        // Mostly single bit flips (bit rot), some bursts of random bytes (torn sectors).
        let flips = if case % 4 == 0 { 1 + next() % 8 } else { 1 };
        let mut what = Vec::new();
        for _ in 0..flips {
            let at = (next() % b.len() as u64) as usize;
            if case % 4 == 0 {
                b[at] = next() as u8;
            } else {
                b[at] ^= 1 << (next() % 8);
            }
            what.push(at);
        }
        let case = format!("case {case}, bytes {what:?} changed");
        let o = read_all(&b, flips, &case, &mut failures);
        // The strict reader either has every message or says the file is damaged.
        if let Some(m) = o.strict_messages.filter(|&m| m != MESSAGES) {
            failures.push(format!(
                "{case}: strict read silently returned {m} of {MESSAGES}"
            ));
        }
    }
    assert_none(&failures, CASES);
}

/// Appends one record: opcode, little-endian length, body.
fn record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    out.push(opcode);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

/// Found by the `read_session` fuzz target: a message whose channel was never defined made
/// the strict readers fail without saying where. Built by hand (the writer cannot make it):
/// header, one unchunked message on channel 7, data end, footer.
#[test]
fn a_message_on_an_undefined_channel_is_damage_at_its_offset() {
    let magic = b"\x89MCAP0\r\n";
    let mut b = magic.to_vec();
    record(&mut b, 0x01, &[0; 8]);
    let at = b.len();
    let mut msg = 7u16.to_le_bytes().to_vec();
    msg.extend_from_slice(&0u32.to_le_bytes());
    msg.extend_from_slice(&[0; 16]);
    msg.extend_from_slice(b"{}");
    record(&mut b, 0x05, &msg);
    record(&mut b, 0x0F, &[0; 4]);
    record(&mut b, 0x02, &[0; 20]);
    b.extend_from_slice(magic);
    let want = format!("the first on channel 7 in the record at byte {at}");
    for (reader, r) in [
        ("read_summary", read_summary_bytes(&b, "in").map(|_| ())),
        ("read_messages", read_messages_bytes(&b, "in").map(|_| ())),
    ] {
        match r {
            Err(TelemetryError::Damaged { message, .. }) => {
                assert!(message.contains(&want), "{reader}: {message}")
            }
            other => panic!("{reader}: expected Damaged, got {other:?}"),
        }
    }
}
