use super::*;

use std::collections::BTreeMap;

use gustrig_control::record::{Phase, SupervisorState, Trip};
use proptest::prelude::*;

fn record(tick: u64) -> TickRecord {
    let mut r = TickRecord {
        tick,
        time_ns: tick * TICK_NS,
        state: SupervisorState::Running,
        phase: Phase::Record,
        segment: 2,
        recording: true,
        airspeed_mps: 18.47,
        target_airspeed_mps: 18.5,
        drive_speed_rev_per_s: 7.5 + tick as f64 * 1e-3,
        cylinder_angle_rad: (tick as f64 * 0.37).sin(),
        gust_frequency_hz: 15.0,
        cmd_enable: true,
        cmd_speed_rev_per_s: 7.5,
        cmd_counter: (tick % 256) as u8,
        frames_rx: 3,
        ..TickRecord::default()
    };
    for c in 0..N_CHANNELS {
        r.values[c] = ((tick as i64 * 37 + c as i64 * 11) % 2000 - 1000) as f64 * 1e-6;
    }
    r
}

fn frame(id: u16, tick: u64) -> RawFrame {
    let t = tick as u8;
    RawFrame::new(id, &[t, 0x0A, t.wrapping_mul(3), 0xF8, 0xFF, 0x0E, 0, 0]).expect("frame")
}

fn prediction(tick: u64, rec: &TickRecord) -> Prediction {
    let predicted = std::array::from_fn(|c| rec.values[c] * 0.9 + 1e-7 * c as f64);
    Prediction {
        tick,
        predicted,
        residual: std::array::from_fn(|c| rec.values[c] - predicted[c]),
        gust_angle_rad: (tick as f64 * 0.1).sin() * 0.01,
        late: tick.is_multiple_of(7),
    }
}

/// Packs ticks `range` (prediction missing where `drop(tick)`): the block messages.
fn pack(range: std::ops::Range<u64>, drop: &dyn Fn(u64) -> bool) -> Vec<BlockMessage> {
    let mut all = pack_all(range, drop);
    all.retain(|(t, _, _)| *t != Topic::Signals);
    all
}

/// Every message the packer emits: blocks and each tick's signals.
fn pack_all(range: std::ops::Range<u64>, drop: &dyn Fn(u64) -> bool) -> Vec<BlockMessage> {
    let mut p = Packer::new();
    let mut out = Vec::new();
    for k in range {
        let rec = record(k);
        let rx = [frame(0x190, k), frame(0x290, k), frame(0x1A0, k)];
        let tx = [RawFrame::new(0x80, &[]).expect("sync")];
        let pred = prediction(k, &rec);
        p.push(
            &rec,
            rx.iter().map(|f| (k * TICK_NS - 1000, f)),
            tx.iter().map(|f| (k * TICK_NS, f)),
            (!drop(k)).then_some(&pred),
            &mut out,
        );
    }
    p.finish(&mut out);
    out
}

#[test]
fn blocks_align_to_seconds_and_unpack_to_the_v2_records() {
    let msgs = pack(100..700, &|k| k % 50 == 3);
    // 100..256, 256..512, 512..700: three blocks of four topics.
    assert_eq!(msgs.len(), 12);
    assert_eq!(msgs[2].0, Topic::Tick);
    assert_eq!(msgs[2].1, 255 * TICK_NS);
    let mut u = crate::Unpacker::default();
    let mut ticks = Vec::new();
    let mut preds = Vec::new();
    let mut rx = Vec::new();
    for (t, lt, d) in &msgs {
        u.unpack(t.name(), *lt, d, &mut |lt, d| match t {
            Topic::Tick => ticks.push((lt, d.to_vec())),
            Topic::Prediction => preds.push((lt, d.to_vec())),
            Topic::CanRx => rx.push((lt, d.to_vec())),
            _ => {}
        })
        .expect("unpacks");
    }
    assert_eq!(ticks.len(), 600);
    for (i, (lt, d)) in ticks.iter().enumerate() {
        let rec = record(100 + i as u64);
        assert_eq!(*lt, rec.time_ns);
        assert_eq!(
            d,
            &serde_json::to_vec(&rec).expect("json"),
            "tick {}",
            rec.tick
        );
    }
    assert_eq!(preds.len(), 600 - 12);
    let (_, first) = &preds[0];
    let rec = record(100);
    let want = crate::prediction_record::prediction_json(&prediction(100, &rec), 3, &rec.values)
        .expect("json");
    assert_eq!(first, &want);
    let late: Vec<u64> = preds
        .iter()
        .filter_map(|(_, d)| serde_json::from_slice::<serde_json::Value>(d).ok())
        .filter(|v| v["late"] == true)
        .filter_map(|v| v["tick"].as_u64())
        .collect();
    assert_eq!(late.first(), Some(&105));
    assert!(late.iter().all(|t| t.is_multiple_of(7)));
    let (lt, d) = &rx[5];
    assert_eq!(*lt, 105 * TICK_NS);
    let frames = gustrig_telemetry::decode_can(d).expect("frames");
    assert_eq!(frames[1], (105 * TICK_NS - 1000, frame(0x290, 105)));
}

/// The channel fields of one `gustrig.Signals` message: field number to (field, value bits).
fn signal_channels(d: &[u8]) -> BTreeMap<u32, Vec<(u32, u64)>> {
    use gustrig_telemetry::wire::{Reader, Value};
    let mut out = BTreeMap::new();
    let mut r = Reader::new(d, 0);
    while let Some((f, v, _)) = r.next_field().expect("field") {
        if let Value::Len(b) = v
            && f >= 32
        {
            let mut fields = Vec::new();
            let mut c = Reader::new(b, 0);
            while let Some((g, w, _)) = c.next_field().expect("channel field") {
                let bits = match w {
                    Value::Varint(x) | Value::Fixed64(x) => x,
                    Value::Fixed32(x) => u64::from(x),
                    Value::Len(_) => u64::MAX,
                };
                fields.push((g, bits));
            }
            out.insert(f, fields);
        }
    }
    out
}

#[test]
fn every_tick_has_its_signals_message_with_the_prediction_where_there_is_one() {
    let all = pack_all(100..400, &|k| k == 150);
    let sig: Vec<&BlockMessage> = all
        .iter()
        .filter(|(t, _, _)| *t == Topic::Signals)
        .collect();
    assert_eq!(sig.len(), 300);
    // Each tick's message comes before the block that holds the tick.
    let first_block = all
        .iter()
        .position(|(t, _, _)| *t == Topic::CanRx)
        .expect("a block");
    assert_eq!(first_block, 156, "ticks 100..=255 then their blocks");
    for (k, (_, lt, d)) in (100u64..).zip(&sig) {
        assert_eq!(*lt, k * TICK_NS);
        let rec = record(k);
        let ch = signal_channels(d);
        assert_eq!(ch.len(), N_CHANNELS, "tick {k}");
        let root = &ch[&32];
        let f32_of = |field: u32| {
            root.iter()
                .find(|(g, _)| *g == field)
                .map(|(_, b)| f32::from_bits(*b as u32))
        };
        // Plotting precision: 14 significant bits, 11 for the residual.
        let near = |got: Option<f32>, want: f64, bits: i32| {
            let g = f64::from(got.expect("present"));
            assert!(
                (g - want).abs() <= want.abs() * 2f64.powi(-bits),
                "{g} against {want}"
            );
        };
        near(f32_of(1), rec.values[0], 13);
        if k == 150 {
            assert_eq!(f32_of(2), None, "no prediction: absent, not zero");
            assert_eq!(f32_of(3), None);
        } else {
            let p = prediction(k, &rec);
            near(f32_of(2), p.predicted[0], 13);
            near(f32_of(3), rec.values[0] - p.predicted[0], 10);
        }
    }
}

#[test]
fn a_trip_and_every_state_survive_the_dictionary() {
    let mut p = Packer::new();
    let mut out = Vec::new();
    let states = [SupervisorState::Aborting, SupervisorState::Latched];
    for k in 0..10u64 {
        let mut r = record(k);
        r.state = states[(k % 2) as usize];
        r.trip = (k > 4).then_some(Trip::EmergencyStop { source_node: 0x21 });
        p.push(&r, [], [], None, &mut out);
    }
    p.finish(&mut out);
    out.retain(|(t, _, _)| *t != Topic::Signals);
    let b = Block::decode(&out[2].2).expect("block");
    let recs = unpack_ticks(&b).expect("ticks");
    assert_eq!(
        recs[7].trip,
        Some(Trip::EmergencyStop { source_node: 0x21 })
    );
    assert_eq!(recs[3].state, SupervisorState::Latched);
    assert!(b.dictionary.len() <= 6, "{:?}", b.dictionary);
}

#[test]
fn a_damaged_block_is_an_error_naming_the_column() {
    let msgs = pack(0..10, &|_| false);
    let mut b = Block::decode(&msgs[2].2).expect("block");
    b.count = 11;
    let e = unpack_ticks(&b).expect_err("short");
    assert!(e.to_string().contains("column \"tick\""), "{e}");
    let mut f = Block::decode(&msgs[0].2).expect("block");
    f.columns.retain(|c| c.name != "data");
    assert_eq!(
        unpack_frames(&f).expect_err("no data").to_string(),
        "block: no column \"data\""
    );
}

#[test]
fn a_second_of_ticks_packs_small() {
    let msgs = pack(0..256, &|_| false);
    let bytes: usize = msgs.iter().map(|m| m.2.len()).sum();
    // Uncompressed: about 1 000 bytes of JSON a tick in v2.
    assert!(bytes < 256 * 120, "{bytes} bytes");
}

proptest! {
    #[test]
    fn arbitrary_frames_round_trip(
        frames in prop::collection::vec(
            (0u32..20, 0u16..=0x7FF, prop::collection::vec(any::<u8>(), 0..=8), -5000i64..5000),
            0..60,
        ),
    ) {
        let mut frames = frames;
        frames.sort_by_key(|f| f.0);
        let raw: Vec<(u32, u64, RawFrame)> = frames
            .iter()
            .map(|(i, id, d, off)| {
                let t = ((1000 + u64::from(*i)) * TICK_NS).wrapping_add_signed(*off);
                (*i, t, RawFrame::new(*id, d).expect("frame"))
            })
            .collect();
        let b = Block::decode(&frames_block(1000, 20, &raw).encode()).expect("block");
        let back: Vec<(u32, u64, RawFrame)> = unpack_frames(&b)
            .expect("frames")
            .into_iter()
            .flat_map(|(tick, fs)| fs.into_iter().map(move |(t, f)| ((tick - 1000) as u32, t, f)))
            .collect();
        prop_assert_eq!(back, raw);
    }

    #[test]
    fn arbitrary_block_bytes_never_panic(data in prop::collection::vec(any::<u8>(), 0..600)) {
        if let Ok(b) = Block::decode(&data) {
            let ticks = unpack_ticks(&b).unwrap_or_default();
            let _ = unpack_frames(&b);
            let _ = unpack_predictions(&b, &ticks);
        }
    }
}

#[test]
fn typed_items_are_the_records_the_json_spells() {
    let msgs = pack(0..300, &|k| k == 7);
    let (mut typed, mut json) = (Vec::new(), Vec::new());
    let (mut u, mut v) = (crate::Unpacker::default(), crate::Unpacker::default());
    for (t, lt, d) in &msgs {
        u.unpack_items(t.name(), *lt, d, &mut |item| match item {
            crate::SessionItem::Tick(r) => {
                typed.push((r.time_ns, serde_json::to_vec(r).expect("json")));
            }
            crate::SessionItem::Prediction(p) => {
                assert_eq!(p.measured[..], record(p.tick).values[..PREDICTED_CHANNELS]);
                typed.push((p.time_ns, p.json().expect("json")));
            }
            crate::SessionItem::Message(m) => typed.push((m.log_time_ns, m.data.to_vec())),
        })
        .expect("typed");
        v.unpack(t.name(), *lt, d, &mut |lt, d| json.push((lt, d.to_vec())))
            .expect("json");
    }
    assert_eq!(typed.len(), 300 * 4 - 1);
    assert_eq!(typed, json);
}
