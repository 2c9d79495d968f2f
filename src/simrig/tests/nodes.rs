//! Node behaviour against firmware-interfaces/README.md.
mod common;

use common::{MS, Plan, S, Sim, faults};
use gustrig_frames::{DriveState, NmtState, NodeId};
use gustrig_simrig::FaultSchedule;

#[test]
fn boot_up_heartbeat_sequence() {
    let plan = Plan {
        sync_from_ns: 250 * MS,
        ..Plan::default()
    };
    let mut sim = Sim::new(FaultSchedule::none(), 1, plan);
    sim.run_until(600 * MS);
    for node in [NodeId::Daq, NodeId::Drive, NodeId::Tunnel] {
        let hb = sim.heartbeats(node);
        assert_eq!(hb[0].1, NmtState::BootUp, "{node:?} starts with boot-up");
        assert_eq!(hb.iter().filter(|h| h.1 == NmtState::BootUp).count(), 1);
        for w in hb.windows(2) {
            assert_eq!(w[1].0 - w[0].0, 100 * MS, "{node:?} beats every 100 ms");
        }
        for (t, s) in &hb[1..] {
            let want = if *t < 250 * MS {
                NmtState::PreOperational
            } else {
                NmtState::Operational
            };
            assert_eq!(*s, want, "{node:?} at {t} ns");
        }
    }
    // Pre-operational nodes do not answer SYNC; the first SYNC is answered.
    let a = sim.daq_a();
    assert!(a.iter().all(|(t, _)| *t >= 250 * MS));
    assert_eq!(a[0].1.sync_counter, 1);
    assert!(a[0].0 - 250 * MS <= 500_000, "answer within 500 µs");
    // Tunnel answers counters divisible by 16 only.
    let tunnel = sim.frames(gustrig_frames::id::TUNNEL_STATUS);
    assert!(!tunnel.is_empty());
}

#[test]
fn no_sync_for_100ms_returns_to_pre_operational() {
    let plan = Plan {
        sync_until_ns: 300 * MS,
        ..Plan::default()
    };
    let mut sim = Sim::new(FaultSchedule::none(), 1, plan);
    sim.run_until(700 * MS);
    let hb = sim.heartbeats(NodeId::Daq);
    let last = hb.last().expect("heartbeats");
    assert_eq!(last.1, NmtState::PreOperational);
    assert!(hb.iter().any(|h| h.1 == NmtState::Operational));
}

#[test]
fn drive_first_order_response_and_acceleration_limit() {
    // Small step: linear first-order, time constant 0.25 s (limit not hit).
    let plan = Plan {
        setpoint: 2.0,
        ..Plan::default()
    };
    let mut sim = Sim::new(FaultSchedule::none(), 3, plan);
    sim.run_until(3 * S);
    let st = sim.drive_status();
    // The command sent after the first SYNC takes effect at the second one.
    let t0 = st[1].0;
    let at = |t: u64| {
        st.iter()
            .min_by_key(|(ts, _)| ts.abs_diff(t))
            .map(|(_, s)| s.speed_rev_per_s)
            .unwrap_or(f64::NAN)
    };
    let v_tau = at(t0 + 250 * MS);
    assert!(
        (v_tau - 2.0 * (1.0 - (-1.0f64).exp())).abs() < 0.06,
        "speed at tau {v_tau}"
    );
    assert!((at(t0 + 2 * S) - 2.0).abs() < 0.02);
    assert_eq!(st.last().map(|s| s.1.state), Some(DriveState::Running));

    // Large step: the slope is the 10 rev/s^2 limit.
    let plan = Plan {
        setpoint: 20.0,
        ..Plan::default()
    };
    let mut sim = Sim::new(FaultSchedule::none(), 3, plan);
    sim.run_until(S);
    let st = sim.drive_status();
    let t0 = st[1].0;
    let v = |t: u64| {
        st.iter()
            .min_by_key(|(ts, _)| ts.abs_diff(t))
            .map(|(_, s)| s.speed_rev_per_s)
            .unwrap_or(f64::NAN)
    };
    let slope = (v(t0 + 600 * MS) - v(t0 + 100 * MS)) / 0.5;
    assert!((slope - 10.0).abs() < 0.3, "slope {slope}");
}

#[test]
fn gust_frequency_is_ratio_times_rotation_rate() {
    let plan = Plan {
        setpoint: 6.25,
        ..Plan::default()
    };
    let mut sim = Sim::new(FaultSchedule::none(), 4, plan);
    sim.run_until(5 * S);
    let truth = sim.ctrl.truth.last().expect("truth").2;
    assert!((truth.drive_speed_rev_per_s - 6.25).abs() < 1e-3);
    assert!((truth.gust_frequency_hz - 12.5).abs() < 2e-3);
    // The probe sees the gust at 12.5 Hz with the calibrated amplitude.
    let b = sim.daq_b();
    let g: Vec<f64> = b[b.len() - 512..]
        .iter()
        .map(|(_, s)| s.gust_angle_rad)
        .collect();
    let f = gustrig_model::signal::dominant_frequency_hz(&g, 256.0);
    assert!((f - 12.5).abs() < 0.6, "dominant {f} Hz");
    let amp = gustrig_model::signal::amplitude_at(&g, 256.0, 12.5);
    let cfg = common::config();
    let (a1, _) = cfg.truth_gust_calibration().amplitudes_rad(18.5, 12.5);
    // The anti-alias filter at 100 Hz passes 12.5 Hz almost unchanged.
    assert!((amp - a1).abs() < 0.1 * a1, "amplitude {amp} vs {a1}");
    // Cylinder angle in DRIVE_STATUS advances by 2 pi x speed per SYNC.
    let st = sim.drive_status();
    let (a0, a1s) = (
        st[st.len() - 2].1.cylinder_angle_rad,
        st[st.len() - 1].1.cylinder_angle_rad,
    );
    let step = (a1s - a0).rem_euclid(std::f64::consts::TAU);
    assert!(
        (step - std::f64::consts::TAU * 6.25 / 256.0).abs() < 1e-3,
        "angle step {step}"
    );
}

#[test]
fn lost_controller_heartbeat_stops_the_drive_and_latches() {
    let plan = Plan {
        setpoint: 10.0,
        heartbeat_until_ns: 2 * S,
        ..Plan::default()
    };
    let mut sim = Sim::new(FaultSchedule::none(), 5, plan);
    sim.run_until(3 * S);
    let last_hb = (0..)
        .map(|k| k * 50 * MS)
        .take_while(|t| *t < 2 * S)
        .last()
        .expect("beat");
    let st = sim.drive_status();
    let first_fault = st
        .iter()
        .find(|(_, s)| s.faults.heartbeat_lost)
        .expect("heartbeat fault reported");
    assert!(
        first_fault.0 > last_hb + 100 * MS,
        "not before the 100 ms timeout"
    );
    assert!(
        first_fault.0 <= last_hb + 150 * MS,
        "quick stop within 150 ms"
    );
    assert_eq!(first_fault.1.state, DriveState::Fault);
    let end = st.last().expect("status").1;
    assert!(
        end.speed_rev_per_s.abs() < 0.02,
        "stopped: {}",
        end.speed_rev_per_s
    );
    assert_eq!(end.state, DriveState::Fault);
    // Decelerating at the quick-stop ramp, not coasting.
    let after = |dt: u64| {
        st.iter()
            .find(|(t, _)| *t >= first_fault.0 + dt)
            .map(|s| s.1.speed_rev_per_s)
            .unwrap_or(f64::NAN)
    };
    assert!(after(0) - after(200 * MS) > 4.0);

    // Heartbeat back: still latched until an enable rising edge.
    sim.ctrl.plan.heartbeat_until_ns = u64::MAX;
    sim.run_until(3 * S + 300 * MS);
    assert!(
        sim.drive_status()
            .last()
            .expect("status")
            .1
            .faults
            .heartbeat_lost
    );
    sim.ctrl.plan.enable = false;
    sim.run_until(3 * S + 320 * MS);
    sim.ctrl.plan.enable = true;
    sim.run_until(4 * S);
    let end = sim.drive_status().last().expect("status").1;
    assert!(!end.faults.any(), "cleared by the rising edge");
    assert_eq!(end.state, DriveState::Running);
    assert!(end.speed_rev_per_s > 1.0);
}

#[test]
fn command_ack_echoes_the_command_in_force() {
    let mut sim = Sim::new(FaultSchedule::none(), 6, Plan::default());
    sim.run_until(200 * MS);
    let st = sim.drive_status();
    // Command k is sent after SYNC k and applied at SYNC k + 1.
    for (_, s) in &st[1..] {
        assert_eq!(s.command_counter_ack, s.sync_counter.wrapping_sub(1));
    }
}

#[test]
fn sensors_agree_with_truth_within_noise() {
    let plan = Plan {
        setpoint: 1.0,
        ..Plan::default()
    };
    let mut sim = Sim::new(FaultSchedule::none(), 9, plan);
    sim.run_until(4 * S);
    let cfg = common::config();
    let a = sim.daq_a();
    let truth = &sim.ctrl.truth;
    let mut res = [Vec::new(), Vec::new(), Vec::new()];
    let mut raw_res = Vec::new();
    let mut signal = Vec::new();
    for (t, s) in a.iter().skip(256) {
        // Counters wrap every second: pair by time, the latest SYNC before.
        let Some((_, _, tr)) = truth
            .iter()
            .rev()
            .find(|(c, ts, _)| *c == s.sync_counter && ts <= t)
        else {
            continue;
        };
        // Against the truth seen through the anti-alias stage, what is left
        // is exactly noise and quantisation.
        res[0].push(s.root_displacement_m - tr.anti_aliased[0]);
        res[1].push(s.midspan_flap_accel_mps2 - tr.anti_aliased[1]);
        res[2].push(s.tip_flap_accel_mps2 - tr.anti_aliased[2]);
        raw_res.push(s.root_displacement_m - tr.outputs.root_displacement_m);
        signal.push(tr.outputs.root_displacement_m);
        assert!(s.root_displacement_status.is_ok());
    }
    for (r, name, lsb) in [
        (&res[0], "root_displacement", 2e-6),
        (&res[1], "midspan_flap_accel", 0.005),
        (&res[2], "tip_flap_accel", 0.005),
    ] {
        let noise = cfg.channel(name).expect("channel").noise_rms;
        let expected = (noise * noise + lsb * lsb / 12.0).sqrt();
        let rms = gustrig_model::signal::rms(r);
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        assert!(
            rms < 1.3 * expected && rms > 0.8 * expected,
            "{name}: residual rms {rms} vs {expected}"
        );
        assert!(
            mean.abs() < 4.0 * expected / (r.len() as f64).sqrt() + lsb,
            "{name}: bias {mean}"
        );
    }
    // Against the raw plant the 100 Hz filter's ~2 ms lag adds a few per
    // cent of a 2 Hz signal, nothing more.
    let (raw, sig) = (
        gustrig_model::signal::rms(&raw_res),
        gustrig_model::signal::rms(&signal),
    );
    assert!(sig > 1e-4, "the wing moves: {sig}");
    assert!(
        raw < 0.04 * sig + 2e-5,
        "raw residual {raw} vs signal {sig}"
    );
}

#[test]
fn unknown_kinds_fields_and_targets_are_rejected_with_index_and_field() {
    use gustrig_simrig::FaultError;
    let bad_kind = "[[fault]]\nat_s = 1\nkind = \"node-silent\"\nnode = \"daq\"\n[[fault]]\nat_s = 2\nkind = \"wing-falls-off\"\n";
    match FaultSchedule::from_toml_str(bad_kind) {
        Err(FaultError::Entry {
            index: 1,
            field: "kind",
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let bad_field = "[[fault]]\nat_s = 1\nkind = \"node-silent\"\nnode = \"daq\"\nnodes = \"x\"\n";
    match FaultSchedule::from_toml_str(bad_field) {
        Err(FaultError::UnknownField { index: 0, field }) => assert_eq!(field, "nodes"),
        other => panic!("{other:?}"),
    }
    let bad_node = "[[fault]]\nat_s = 1\nkind = \"bus-off\"\nnode = \"controller\"\n";
    assert!(matches!(
        FaultSchedule::from_toml_str(bad_node),
        Err(FaultError::Entry {
            index: 0,
            field: "node",
            ..
        })
    ));
    let wrong_node = "[[fault]]\nat_s = 1\nkind = \"drive-ignore\"\nnode = \"daq\"\n";
    assert!(matches!(
        FaultSchedule::from_toml_str(wrong_node),
        Err(FaultError::Entry {
            index: 0,
            field: "node",
            ..
        })
    ));
    let no_at = "[[fault]]\nkind = \"flutter-onset\"\n";
    assert!(matches!(
        FaultSchedule::from_toml_str(no_at),
        Err(FaultError::Entry {
            index: 0,
            field: "at_s",
            ..
        })
    ));
    let unknown_channel =
        faults("[[fault]]\nat_s = 1\nkind = \"sensor-stuck\"\nchannel = \"nose_probe\"\n");
    let err = gustrig_simrig::VirtualRig::new(&common::config(), unknown_channel, 0)
        .expect_err("unknown channel");
    assert!(err.to_string().contains("fault[0].channel"), "{err}");
    let top = "[faults]\nat_s = 1\n";
    assert!(matches!(
        FaultSchedule::from_toml_str(top),
        Err(FaultError::UnknownTopLevel { .. })
    ));
}

#[test]
fn example_schedule_parses_and_runs() {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../rig-config/faults/example.toml");
    let s = FaultSchedule::load(&path).expect("example schedule");
    assert!(!s.entries.is_empty());
    gustrig_simrig::VirtualRig::new(&common::config(), s, 0).expect("accepted by the rig");
}
