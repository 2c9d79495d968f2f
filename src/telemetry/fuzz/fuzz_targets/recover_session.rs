//! Feeds arbitrary bytes to recovery. It must not panic; what it writes must be a finished
//! session the strict reader accepts, holding exactly the messages the report counts.
#![no_main]

use std::io::Cursor;

use gustrig_telemetry::{TelemetryError, read_messages_bytes, recover_bytes};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    match recover_bytes(input, "fuzz", "out", Cursor::new(Vec::new())) {
        Ok((report, sink)) => {
            let out = sink.into_inner();
            let m = read_messages_bytes(&out, "out").expect("recovered output reads strictly");
            let n: u64 = m.topics.values().map(|v| v.len() as u64).sum();
            assert_eq!(n, report.messages_recovered);
            assert!(!report.lossy() || !report.notes.is_empty(), "{report:?}");
        }
        Err(TelemetryError::NotMcap { .. } | TelemetryError::NothingRecovered { .. }) => {}
        Err(e) => panic!("unexpected error kind: {e}"),
    }
});
