//! Feeds arbitrary bytes to the frame decoder: 2 bytes id (little-endian),
//! 1 byte length, then up to 8 data bytes. Decoding must never panic, and a
//! frame that decodes must re-encode and decode to the same value.
#![no_main]

use gustrig_frames::{Frame, RawFrame};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    let [id_lo, id_hi, len, rest @ ..] = input else {
        return;
    };
    let mut data = [0u8; 8];
    let n = rest.len().min(8);
    data[..n].copy_from_slice(&rest[..n]);
    // Invalid ids and lengths are rejected here, which is part of what is
    // being exercised.
    let Ok(raw) = RawFrame::from_parts(u16::from_le_bytes([*id_lo, *id_hi]), *len, data) else {
        return;
    };
    if let Ok(frame) = Frame::decode(&raw) {
        let again = frame.encode().expect("decoded values re-encode");
        assert_eq!(Frame::decode(&again).ok(), Some(frame));
    }
});
