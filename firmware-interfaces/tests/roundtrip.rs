//! Property tests: physical → encode → decode stays within half an LSB,
//! raw → decode → encode reproduces the frame exactly, and nothing panics on
//! arbitrary input.

use std::collections::BTreeSet;
use std::f64::consts::TAU;

use gustrig_frames::messages::{
    daq_sample_a, daq_sample_b, drive_command, drive_status, tunnel_setpoint, tunnel_status,
};
use gustrig_frames::{
    ChannelStatus, DaqSampleA, DaqSampleB, DecodeError, DriveCommand, DriveFaults, DriveState,
    DriveStatus, EmergencyStop, Frame, Heartbeat, MESSAGES, MessageDef, NmtState, NodeId, RawFrame,
    SignalDef, StopReason, SyncTick, TunnelSetpoint, TunnelStatus,
};
use proptest::prelude::*;

fn phys(sig: &SignalDef) -> impl Strategy<Value = f64> + use<> {
    sig.min..=sig.max
}

fn status() -> impl Strategy<Value = ChannelStatus> {
    (any::<bool>(), any::<bool>()).prop_map(|(saturated, fault)| ChannelStatus { saturated, fault })
}

/// Half an LSB plus float noise: the most rounding to the nearest count can
/// move a value.
fn assert_within_lsb(sig: &SignalDef, sent: f64, got: f64) {
    let tol = sig.factor.abs() * 0.5 + 1e-9 * sent.abs().max(1.0);
    assert!(
        (sent - got).abs() <= tol,
        "{}: sent {sent}, got {got}",
        sig.name
    );
}

fn daq_a() -> impl Strategy<Value = DaqSampleA> {
    use daq_sample_a::signals as s;
    (
        any::<u8>(),
        (phys(&s::ROOT_DISPLACEMENT), status()),
        (phys(&s::MIDSPAN_FLAP_ACCEL), status()),
        (phys(&s::TIP_FLAP_ACCEL), status()),
    )
        .prop_map(|(sync_counter, r, m, t)| DaqSampleA {
            sync_counter,
            root_displacement_m: r.0,
            root_displacement_status: r.1,
            midspan_flap_accel_mps2: m.0,
            midspan_flap_accel_status: m.1,
            tip_flap_accel_mps2: t.0,
            tip_flap_accel_status: t.1,
        })
}

fn daq_b() -> impl Strategy<Value = DaqSampleB> {
    use daq_sample_b::signals as s;
    (
        any::<u8>(),
        (phys(&s::TIP_LAG_ACCEL), status()),
        (phys(&s::BODY_FLAP_ACCEL), status()),
        (phys(&s::GUST_ANGLE), status()),
        any::<bool>(),
    )
        .prop_map(|(sync_counter, l, b, g, present)| DaqSampleB {
            sync_counter,
            tip_lag_accel_mps2: l.0,
            tip_lag_accel_status: l.1,
            body_flap_accel_mps2: b.0,
            body_flap_accel_status: b.1,
            gust_angle_rad: g.0,
            gust_angle_status: g.1,
            gust_probe_present: present,
        })
}

fn drive_cmd() -> impl Strategy<Value = DriveCommand> {
    (
        any::<bool>(),
        any::<bool>(),
        phys(&drive_command::signals::SPEED_SETPOINT),
        any::<u8>(),
    )
        .prop_map(|(enable, quick_stop, speed, counter)| DriveCommand {
            enable,
            quick_stop,
            speed_setpoint_rev_per_s: speed,
            command_counter: counter,
        })
}

fn drive_stat() -> impl Strategy<Value = DriveStatus> {
    (
        phys(&drive_status::signals::SPEED),
        0.0..TAU,
        prop::sample::select(DriveState::ALL.to_vec()),
        any::<[bool; 4]>(),
        any::<u8>(),
        any::<u8>(),
    )
        .prop_map(|(speed, angle, state, f, ack, sync)| DriveStatus {
            speed_rev_per_s: speed,
            cylinder_angle_rad: angle,
            state,
            faults: DriveFaults {
                overspeed: f[0],
                overcurrent: f[1],
                heartbeat_lost: f[2],
                encoder: f[3],
            },
            command_counter_ack: ack,
            sync_counter: sync,
        })
}

fn tunnel() -> impl Strategy<Value = TunnelStatus> {
    use tunnel_status::signals as s;
    (
        phys(&s::AIRSPEED),
        phys(&s::DYNAMIC_PRESSURE),
        phys(&s::STATIC_PRESSURE),
        phys(&s::TEMPERATURE),
        any::<bool>(),
        0u8..=15,
    )
        .prop_map(|(v, q, p, t, fault, block)| TunnelStatus {
            airspeed_mps: v,
            dynamic_pressure_pa: q,
            static_pressure_pa: p,
            temperature_k: t,
            airdata_fault: fault,
            sync_block: block,
        })
}

fn tunnel_sp() -> impl Strategy<Value = TunnelSetpoint> {
    (
        phys(&tunnel_setpoint::signals::AIRSPEED_SETPOINT),
        any::<bool>(),
        any::<u8>(),
    )
        .prop_map(|(v, regulate, counter)| TunnelSetpoint {
            airspeed_setpoint_mps: v,
            regulate,
            setpoint_counter: counter,
        })
}

/// A frame for `def` built from in-range raw values of every signal, i.e.
/// what a correct transmitter can put on the bus (reserved bits zero).
fn raw_frame(def: &'static MessageDef) -> impl Strategy<Value = RawFrame> {
    let per_signal: Vec<_> = def
        .signals
        .iter()
        .map(|s| {
            let (lo, hi) = s.raw_limits();
            lo..=hi
        })
        .collect();
    per_signal.prop_map(move |raws| {
        let mut d = [0u8; 8];
        for (s, raw) in def.signals.iter().zip(raws) {
            s.write_raw(&mut d, raw);
        }
        RawFrame::from_parts(def.id, def.dlc, d).expect("table ids and DLCs are valid")
    })
}

fn any_table_frame() -> impl Strategy<Value = RawFrame> {
    let all: Vec<_> = MESSAGES.iter().map(raw_frame).collect();
    prop::strategy::Union::new(all)
}

fn encode_decode(frame: Frame) -> Frame {
    let raw = frame.encode().expect("in-range values encode");
    assert_eq!(raw.id(), frame.id());
    assert_eq!(raw.len(), frame.def().dlc);
    Frame::decode(&raw).expect("own frames decode")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn daq_a_physical_roundtrip(m in daq_a()) {
        use daq_sample_a::signals as s;
        let Frame::DaqSampleA(got) = encode_decode(Frame::DaqSampleA(m)) else { panic!("wrong type") };
        prop_assert_eq!(got.sync_counter, m.sync_counter);
        assert_within_lsb(&s::ROOT_DISPLACEMENT, m.root_displacement_m, got.root_displacement_m);
        assert_within_lsb(&s::MIDSPAN_FLAP_ACCEL, m.midspan_flap_accel_mps2, got.midspan_flap_accel_mps2);
        assert_within_lsb(&s::TIP_FLAP_ACCEL, m.tip_flap_accel_mps2, got.tip_flap_accel_mps2);
        prop_assert_eq!(got.root_displacement_status, m.root_displacement_status);
        prop_assert_eq!(got.midspan_flap_accel_status, m.midspan_flap_accel_status);
        prop_assert_eq!(got.tip_flap_accel_status, m.tip_flap_accel_status);
        // In range, the saturating encoder must agree with the checked one.
        prop_assert_eq!(m.encode_saturating(), m.encode().expect("in range"));
    }

    #[test]
    fn daq_b_physical_roundtrip(m in daq_b()) {
        use daq_sample_b::signals as s;
        let Frame::DaqSampleB(got) = encode_decode(Frame::DaqSampleB(m)) else { panic!("wrong type") };
        prop_assert_eq!(got.sync_counter, m.sync_counter);
        assert_within_lsb(&s::TIP_LAG_ACCEL, m.tip_lag_accel_mps2, got.tip_lag_accel_mps2);
        assert_within_lsb(&s::BODY_FLAP_ACCEL, m.body_flap_accel_mps2, got.body_flap_accel_mps2);
        assert_within_lsb(&s::GUST_ANGLE, m.gust_angle_rad, got.gust_angle_rad);
        prop_assert_eq!(got.tip_lag_accel_status, m.tip_lag_accel_status);
        prop_assert_eq!(got.body_flap_accel_status, m.body_flap_accel_status);
        prop_assert_eq!(got.gust_angle_status, m.gust_angle_status);
        prop_assert_eq!(got.gust_probe_present, m.gust_probe_present);
        prop_assert_eq!(m.encode_saturating(), m.encode().expect("in range"));
    }

    #[test]
    fn drive_command_physical_roundtrip(m in drive_cmd()) {
        let Frame::DriveCommand(got) = encode_decode(Frame::DriveCommand(m)) else { panic!("wrong type") };
        prop_assert_eq!(got.enable, m.enable);
        prop_assert_eq!(got.quick_stop, m.quick_stop);
        prop_assert_eq!(got.command_counter, m.command_counter);
        assert_within_lsb(&drive_command::signals::SPEED_SETPOINT, m.speed_setpoint_rev_per_s, got.speed_setpoint_rev_per_s);
    }

    #[test]
    fn drive_status_physical_roundtrip(m in drive_stat()) {
        use drive_status::signals as s;
        let Frame::DriveStatus(got) = encode_decode(Frame::DriveStatus(m)) else { panic!("wrong type") };
        assert_within_lsb(&s::SPEED, m.speed_rev_per_s, got.speed_rev_per_s);
        // Angles compare on the circle: just below 2π comes back as 0.
        let diff = (m.cylinder_angle_rad - got.cylinder_angle_rad).rem_euclid(TAU);
        let circular = diff.min(TAU - diff);
        prop_assert!(circular <= s::CYLINDER_ANGLE.factor * 0.5 + 1e-12, "angle {} -> {}", m.cylinder_angle_rad, got.cylinder_angle_rad);
        prop_assert!((0.0..TAU).contains(&got.cylinder_angle_rad));
        prop_assert_eq!(got.state, m.state);
        prop_assert_eq!(got.faults, m.faults);
        prop_assert_eq!(got.command_counter_ack, m.command_counter_ack);
        prop_assert_eq!(got.sync_counter, m.sync_counter);
    }

    #[test]
    fn tunnel_physical_roundtrip(m in tunnel()) {
        use tunnel_status::signals as s;
        let Frame::TunnelStatus(got) = encode_decode(Frame::TunnelStatus(m)) else { panic!("wrong type") };
        assert_within_lsb(&s::AIRSPEED, m.airspeed_mps, got.airspeed_mps);
        assert_within_lsb(&s::DYNAMIC_PRESSURE, m.dynamic_pressure_pa, got.dynamic_pressure_pa);
        assert_within_lsb(&s::STATIC_PRESSURE, m.static_pressure_pa, got.static_pressure_pa);
        assert_within_lsb(&s::TEMPERATURE, m.temperature_k, got.temperature_k);
        prop_assert_eq!(got.airdata_fault, m.airdata_fault);
        prop_assert_eq!(got.sync_block, m.sync_block);
        prop_assert_eq!(got.sync_counter(), m.sync_block * 16);
    }

    #[test]
    fn tunnel_setpoint_physical_roundtrip(m in tunnel_sp()) {
        let Frame::TunnelSetpoint(got) = encode_decode(Frame::TunnelSetpoint(m)) else { panic!("wrong type") };
        assert_within_lsb(&tunnel_setpoint::signals::AIRSPEED_SETPOINT, m.airspeed_setpoint_mps, got.airspeed_setpoint_mps);
        prop_assert_eq!(got.regulate, m.regulate);
        prop_assert_eq!(got.setpoint_counter, m.setpoint_counter);
        // Reserved bits 17-23 and the unused bytes go out as zero.
        let raw = m.encode().expect("in range");
        prop_assert_eq!(raw.data()[2] & 0xFE, 0);
        prop_assert_eq!(raw.data().len(), 4);
    }

    #[test]
    fn discrete_messages_roundtrip_exactly(
        counter in any::<u8>(),
        node in prop::sample::select(NodeId::ALL.to_vec()),
        state in prop::sample::select(NmtState::ALL.to_vec()),
        source in any::<u8>(),
        reason in any::<u8>(),
    ) {
        let sync = Frame::Sync(SyncTick { sync_counter: counter });
        prop_assert_eq!(encode_decode(sync), sync);
        let hb = Frame::Heartbeat(Heartbeat { node, state });
        prop_assert_eq!(encode_decode(hb), hb);
        prop_assert_eq!(hb.id(), node.heartbeat_id());
        // Built through from_u8, so a known code is never wrapped in Other.
        let stop = Frame::EmergencyStop(EmergencyStop { source_node: source, reason: StopReason::from_u8(reason) });
        prop_assert_eq!(encode_decode(stop), stop);
    }

    /// Every frame a correct transmitter can send decodes, re-encodes to the
    /// identical bytes, and reports through `visit_signals` exactly what the
    /// table-driven codec reads from those bytes.
    #[test]
    fn raw_decode_encode_is_exact(raw in any_table_frame()) {
        match Frame::decode(&raw) {
            Ok(frame) => {
                prop_assert_eq!(frame.encode().expect("decoded values re-encode"), raw);
                let def = frame.def();
                let mut seen = Vec::new();
                frame.visit_signals(&mut |sig, value| seen.push((sig.name, value)));
                let names: BTreeSet<_> = seen.iter().map(|(n, _)| *n).collect();
                let table: BTreeSet<_> = def.signals.iter().map(|s| s.name).collect();
                prop_assert_eq!(seen.len(), def.signals.len(), "a signal visited twice");
                prop_assert_eq!(names, table);
                for (name, value) in seen {
                    let sig = def.signal(name).expect("visited signals are in the table");
                    prop_assert_eq!(value, sig.read_physical(raw.padded_data()), "{}", name);
                }
            }
            // Heartbeat state is a sparse enum, so only some raw bytes are valid.
            Err(DecodeError::InvalidValue { signal: "nmt_state", raw: state, .. }) => {
                prop_assert!(NmtState::from_u8(state as u8).is_none());
            }
            Err(e) => prop_assert!(false, "unexpected {e}"),
        }
    }

    /// Arbitrary bus traffic never panics, and whatever decodes survives a
    /// re-encode and decodes to the same value (reserved bits may differ).
    #[test]
    fn arbitrary_frames_never_panic(
        id in prop_oneof![
            prop::sample::select(MESSAGES.iter().map(|m| m.id).collect::<Vec<_>>()),
            any::<u16>(),
        ],
        len in any::<u8>(),
        data in any::<[u8; 8]>(),
    ) {
        let Ok(raw) = RawFrame::from_parts(id, len, data) else {
            prop_assert!(id > 0x7FF || len > 8);
            return Ok(());
        };
        if let Ok(frame) = Frame::decode(&raw) {
            let again = frame.encode().expect("decoded values re-encode");
            prop_assert_eq!(Frame::decode(&again).expect("re-encoded frame decodes"), frame);
        }
    }
}
