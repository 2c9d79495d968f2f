//! A schema-v3 block message (`gustrig.Block`, protobuf) from a file: a block or an error
//! naming the byte or column, never a panic; columns decode or name what is wrong; whatever
//! decodes re-encodes to the same block.
#![no_main]

use gustrig_telemetry::Block;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(b) = Block::decode(data) else { return };
    for c in &b.columns {
        let n = c.delta.len();
        let _ = c.to_ints(n);
        let _ = c.to_f64s(n);
        let _ = c.to_f32s(n);
    }
    for i in [-1, 0, 1, i64::MAX] {
        let _ = b.word(i);
    }
    assert_eq!(Block::decode(&b.encode()).ok(), Some(b));
});
