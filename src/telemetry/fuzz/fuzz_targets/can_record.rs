//! A `/can/rx` or `/can/tx` payload of any schema version: frames or an error naming the
//! frame, never a panic; whatever decodes re-encodes to frames that decode the same.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(frames) = gustrig_telemetry::decode_can(data) {
        let again = gustrig_telemetry::can_frames_json(frames.iter().map(|(t, f)| (*t, f)));
        assert_eq!(gustrig_telemetry::decode_can(&again).ok(), Some(frames));
    }
});
