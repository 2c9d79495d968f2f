//! Holds `gustrig.dbc` (the source of truth) and the Rust message table to
//! each other, field by field and in both directions.

use std::collections::BTreeSet;

use can_dbc::{ByteOrder, Dbc, MessageId, NumericValue, ValueType};
use gustrig_frames::{DriveState, MESSAGES, NmtState, StopReason, message_by_id};

fn load() -> Dbc {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/gustrig.dbc"))
        .expect("gustrig.dbc is readable");
    Dbc::try_from(text.as_str()).expect("gustrig.dbc parses")
}

fn standard_id(id: MessageId) -> u16 {
    match id {
        MessageId::Standard(id) => id,
        MessageId::Extended(id) => panic!("extended id {id:#x} on a classic 11-bit bus"),
    }
}

fn numeric(v: &NumericValue) -> f64 {
    match *v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

// The DBC writes decimals; the table computes some bounds (e.g. 32767 * 2e-6),
// so equality is checked to a relative 1e-12 rather than bit for bit.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-12)
}

#[test]
fn every_dbc_message_is_in_the_table_and_matches() {
    let dbc = load();
    assert!(!dbc.messages.is_empty());
    for m in &dbc.messages {
        let id = standard_id(m.id);
        let def =
            message_by_id(id).unwrap_or_else(|| panic!("{} ({id:#x}) not in MESSAGES", m.name));
        assert_eq!(def.name, m.name, "name of {id:#x}");
        assert_eq!(u64::from(def.dlc), m.size, "{}: DLC", m.name);
        let tx = m.transmitter.as_deref().unwrap_or("Vector__XXX");
        assert_eq!(def.transmitter, tx, "{}: transmitter", m.name);

        let dbc_names: BTreeSet<_> = m.signals.iter().map(|s| s.name.as_str()).collect();
        let rust_names: BTreeSet<_> = def.signals.iter().map(|s| s.name).collect();
        assert_eq!(dbc_names, rust_names, "{}: signal sets differ", m.name);

        for s in &m.signals {
            let r = def.signal(&s.name).expect("present, checked above");
            let what = format!("{}.{}", m.name, s.name);
            assert_eq!(u64::from(r.start_bit), s.start_bit, "{what}: start bit");
            assert_eq!(u64::from(r.bit_len), s.size, "{what}: length");
            assert_eq!(
                s.byte_order,
                ByteOrder::LittleEndian,
                "{what}: must be Intel"
            );
            assert!(r.little_endian, "{what}: table must say Intel");
            let signed = s.value_type == ValueType::Signed;
            assert_eq!(r.signed, signed, "{what}: signedness");
            assert!(
                close(r.factor, s.factor),
                "{what}: factor {} vs {}",
                r.factor,
                s.factor
            );
            assert!(
                close(r.offset, s.offset),
                "{what}: offset {} vs {}",
                r.offset,
                s.offset
            );
            assert!(
                close(r.min, numeric(&s.min)),
                "{what}: min {} vs {:?}",
                r.min,
                s.min
            );
            assert!(
                close(r.max, numeric(&s.max)),
                "{what}: max {} vs {:?}",
                r.max,
                s.max
            );
            assert_eq!(r.unit, s.unit, "{what}: unit");
        }
    }
}

#[test]
fn every_table_message_is_in_the_dbc() {
    let dbc = load();
    let dbc_ids: BTreeSet<u16> = dbc.messages.iter().map(|m| standard_id(m.id)).collect();
    let rust_ids: BTreeSet<u16> = MESSAGES.iter().map(|m| m.id).collect();
    assert_eq!(rust_ids, dbc_ids);
    assert_eq!(
        dbc.messages.len(),
        MESSAGES.len(),
        "duplicate ids in the DBC"
    );
}

#[test]
fn dbc_nodes_are_the_transmitters() {
    let dbc = load();
    let nodes: BTreeSet<_> = dbc.nodes.iter().map(|n| n.0.as_str()).collect();
    for m in MESSAGES {
        assert!(
            m.transmitter == "Vector__XXX" || nodes.contains(m.transmitter),
            "{}: transmitter {} is not a DBC node",
            m.name,
            m.transmitter
        );
    }
}

/// The value tables in the DBC must list exactly the codes the Rust enums
/// accept, or cantools users and Rust users would disagree on what a code
/// means.
#[test]
fn value_tables_match_enums() {
    let dbc = load();
    let codes = |id: u16, signal: &str| -> BTreeSet<i64> {
        dbc.value_descriptions_for_signal(MessageId::Standard(id), signal)
            .unwrap_or_else(|| panic!("no VAL_ for {id:#x} {signal}"))
            .iter()
            .map(|v| v.id)
            .collect()
    };
    let drive: BTreeSet<i64> = DriveState::ALL.iter().map(|s| *s as i64).collect();
    assert_eq!(
        codes(gustrig_frames::id::DRIVE_STATUS, "drive_state"),
        drive
    );
    let nmt: BTreeSet<i64> = NmtState::ALL.iter().map(|s| *s as i64).collect();
    for id in [
        gustrig_frames::id::HEARTBEAT_CONTROLLER,
        gustrig_frames::id::HEARTBEAT_DAQ,
        gustrig_frames::id::HEARTBEAT_DRIVE,
        gustrig_frames::id::HEARTBEAT_TUNNEL,
    ] {
        assert_eq!(codes(id, "nmt_state"), nmt);
    }
    let reasons = codes(gustrig_frames::id::EMERGENCY_STOP, "reason");
    for code in 0..=255u8 {
        let known = !matches!(StopReason::from_u8(code), StopReason::Other(_));
        assert_eq!(
            known,
            reasons.contains(&i64::from(code)),
            "reason code {code}"
        );
    }
}
