//! Feeds arbitrary bytes to the strict session readers. Neither may panic or allocate what a
//! size field claims; a damaged file is an error that names its byte offset; and the two
//! readers agree: both accept a file or both refuse it, with the same messages per topic.
#![no_main]

use std::collections::BTreeMap;

use gustrig_telemetry::{TelemetryError, read_messages_bytes, read_summary_bytes};
use libfuzzer_sys::fuzz_target;

fn check_error(e: &TelemetryError) {
    match e {
        TelemetryError::NotMcap { .. } => {}
        TelemetryError::Damaged { message, .. } => {
            assert!(message.contains("at byte "), "no offset in: {message}")
        }
        other => panic!("unexpected error kind: {other}"),
    }
}

fuzz_target!(|input: &[u8]| {
    let summary = read_summary_bytes(input, "fuzz");
    let messages = read_messages_bytes(input, "fuzz");
    match (&summary, &messages) {
        (Ok(s), Ok(m)) => {
            let mut per_topic: BTreeMap<&str, u64> = BTreeMap::new();
            for c in &s.channels {
                *per_topic.entry(c.topic.as_str()).or_default() += c.messages;
            }
            per_topic.retain(|_, n| *n > 0);
            let read: BTreeMap<&str, u64> = m
                .topics
                .iter()
                .map(|(t, v)| (t.as_str(), v.len() as u64))
                .collect();
            assert_eq!(per_topic, read);
            assert_eq!(s.attachments.len(), m.attachments.len());
        }
        (Err(a), Err(b)) => {
            check_error(a);
            check_error(b);
        }
        _ => panic!(
            "the readers disagree: summary {:?}, messages {:?}",
            summary.as_ref().err(),
            messages.as_ref().err()
        ),
    }
});
