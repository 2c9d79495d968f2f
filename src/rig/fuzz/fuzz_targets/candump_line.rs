//! Feeds arbitrary bytes to the candump line parser. Parsing must never
//! panic, an error must point inside the line (or just past its end), and a
//! line that parses must format and parse back to the same record.
#![no_main]

use gustrig_rig::can::candump::{format_record, parse_line_bytes};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    match parse_line_bytes(input) {
        Ok(record) => {
            let line = format_record(&record).expect("parsed records format");
            assert_eq!(parse_line_bytes(line.as_bytes()).ok(), Some(record));
        }
        Err(e) => assert!(e.column >= 1 && e.column <= input.len() + 1),
    }
});
