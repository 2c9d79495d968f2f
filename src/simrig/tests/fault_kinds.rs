//! Every fault kind, as the controller sees it on the bus.
mod common;

use common::{MS, Plan, S, Sim, faults};
use gustrig_frames::{DriveState, Frame, NmtState, NodeId, id};

const AT: u64 = S;
const UNTIL: u64 = S + 200 * MS;

fn run(schedule: &str, end: u64) -> Sim {
    let plan = Plan {
        setpoint: 5.0,
        ..Plan::default()
    };
    let mut sim = Sim::new(faults(schedule), 11, plan);
    sim.run_until(end);
    sim
}

fn entry(kind: &str, target: &str, extra: &str) -> String {
    format!("[[fault]]\nat_s = 1.0\nduration_s = 0.2\nkind = \"{kind}\"\n{target}\n{extra}\n")
}

fn inside(t: u64) -> bool {
    (AT + 5 * MS..UNTIL).contains(&t)
}

/// Frames of `id` received inside and after the fault window.
fn count(sim: &Sim, id: u16) -> (usize, usize) {
    let f = sim.frames(id);
    (
        f.iter().filter(|r| inside(r.t)).count(),
        f.iter().filter(|r| r.t > UNTIL + 10 * MS).count(),
    )
}

#[test]
fn node_silent() {
    let sim = run(&entry("node-silent", "node = \"daq\"", ""), 1500 * MS);
    assert_eq!(count(&sim, id::DAQ_SAMPLE_A).0, 0);
    assert_eq!(count(&sim, id::HEARTBEAT_DAQ).0, 0);
    assert!(
        count(&sim, id::DAQ_SAMPLE_A).1 > 50,
        "back after the window"
    );
    assert!(
        count(&sim, id::DRIVE_STATUS).0 > 40,
        "other nodes unaffected"
    );
}

#[test]
fn node_reboot() {
    let sim = run(
        "[[fault]]\nat_s = 1.0\nduration_s = 0.08\nkind = \"node-reboot\"\nnode = \"tunnel\"\n",
        1500 * MS,
    );
    let hb = sim.heartbeats(NodeId::Tunnel);
    let boots: Vec<u64> = hb
        .iter()
        .filter(|h| h.1 == NmtState::BootUp)
        .map(|h| h.0)
        .collect();
    assert_eq!(boots.len(), 2, "{hb:?}");
    assert_eq!(boots[1], AT + 80 * MS);
    let silent = sim
        .frames(id::HEARTBEAT_TUNNEL)
        .iter()
        .chain(sim.frames(id::TUNNEL_STATUS).iter())
        .filter(|r| r.t > AT && r.t < AT + 80 * MS)
        .count();
    assert_eq!(silent, 0);
    // Pre-operational after boot, operational again at the next SYNC.
    let after: Vec<NmtState> = hb.iter().filter(|h| h.0 > boots[1]).map(|h| h.1).collect();
    assert_eq!(after.first(), Some(&NmtState::Operational));
}

#[test]
fn frame_drop() {
    let sim = run(&entry("frame-drop", "node = \"daq\"", ""), 1500 * MS);
    assert_eq!(count(&sim, id::DAQ_SAMPLE_A).0, 0);
    assert_eq!(count(&sim, id::DAQ_SAMPLE_B).0, 0);
    assert!(count(&sim, id::DAQ_SAMPLE_A).1 > 50);
}

#[test]
fn frame_duplicate() {
    let sim = run(&entry("frame-duplicate", "node = \"drive\"", ""), 1500 * MS);
    let st = sim.drive_status();
    let inside: Vec<u8> = st
        .iter()
        .filter(|s| inside(s.0))
        .map(|s| s.1.sync_counter)
        .collect();
    assert!(inside.len() > 40);
    for c in &inside {
        assert_eq!(
            inside.iter().filter(|x| *x == c).count(),
            2,
            "counter {c} twice"
        );
    }
}

#[test]
fn frame_reorder() {
    let sim = run(&entry("frame-reorder", "node = \"daq\"", ""), 1500 * MS);
    // DAQ_SAMPLE_B overtakes DAQ_SAMPLE_A of the same SYNC.
    let daq: Vec<(u64, u16, u8)> = sim
        .ctrl
        .rx
        .iter()
        .filter(|r| inside(r.t))
        .filter_map(|r| match r.decoded()? {
            Frame::DaqSampleA(a) => Some((r.t, id::DAQ_SAMPLE_A, a.sync_counter)),
            Frame::DaqSampleB(b) => Some((r.t, id::DAQ_SAMPLE_B, b.sync_counter)),
            _ => None,
        })
        .collect();
    let swapped = daq
        .windows(2)
        .filter(|w| w[0].1 == id::DAQ_SAMPLE_B && w[1].1 == id::DAQ_SAMPLE_A && w[0].2 == w[1].2)
        .count();
    assert!(swapped > 20, "swapped pairs: {swapped}");
}

fn sync_time(sim: &Sim, counter: u8, before: u64) -> u64 {
    sim.ctrl
        .truth
        .iter()
        .rev()
        .find(|(c, t, _)| *c == counter && *t <= before)
        .map_or(0, |x| x.1)
}

#[test]
fn frame_delay() {
    let sim = run(
        &entry("frame-delay", "node = \"drive\"", "magnitude = 5.0"),
        1500 * MS,
    );
    for (t, s) in sim.drive_status() {
        let latency = t - sync_time(&sim, s.sync_counter, t);
        if inside(t) && t > AT + 10 * MS {
            assert!(latency >= 5 * MS, "latency {latency}");
        } else if t > UNTIL + 10 * MS {
            assert!(latency <= 500_000, "latency {latency}");
        }
    }
}

#[test]
fn sensor_stuck() {
    let sim = run(
        &entry("sensor-stuck", "channel = \"tip_flap_accel\"", ""),
        1500 * MS,
    );
    let v: Vec<_> = sim
        .daq_a()
        .into_iter()
        .filter(|s| inside(s.0))
        .map(|s| s.1)
        .collect();
    assert!(v.len() > 40);
    assert!(
        v.iter()
            .all(|s| s.tip_flap_accel_mps2 == v[0].tip_flap_accel_mps2)
    );
    assert!(v.iter().all(|s| s.tip_flap_accel_status.fault));
    assert!(v.iter().all(|s| s.midspan_flap_accel_status.is_ok()));
    let after: Vec<_> = sim
        .daq_a()
        .into_iter()
        .filter(|s| s.0 > UNTIL + 10 * MS)
        .collect();
    assert!(after.iter().all(|s| !s.1.tip_flap_accel_status.fault));
}

#[test]
fn sensor_saturate() {
    let sim = run(
        &entry("sensor-saturate", "channel = \"root_displacement\"", ""),
        1500 * MS,
    );
    let v: Vec<_> = sim
        .daq_a()
        .into_iter()
        .filter(|s| inside(s.0))
        .map(|s| s.1)
        .collect();
    assert!(v.len() > 40);
    for s in &v {
        assert!(s.root_displacement_status.saturated);
        assert!(
            (s.root_displacement_m - 0.05).abs() < 2e-6,
            "{}",
            s.root_displacement_m
        );
    }
}

#[test]
fn sensor_noise() {
    let sim = run(
        &entry(
            "sensor-noise",
            "channel = \"tip_flap_accel\"",
            "magnitude = 2.0",
        ),
        1500 * MS,
    );
    let resid = |range: std::ops::Range<u64>| {
        let r: Vec<f64> = sim
            .daq_a()
            .into_iter()
            .filter(|s| range.contains(&s.0))
            .filter_map(|(t, s)| {
                let tr = sim
                    .ctrl
                    .truth
                    .iter()
                    .rev()
                    .find(|(c, ts, _)| *c == s.sync_counter && *ts <= t)?;
                Some(s.tip_flap_accel_mps2 - tr.2.anti_aliased[2])
            })
            .collect();
        gustrig_model::signal::rms(&r)
    };
    let before = resid(500 * MS..AT);
    let during = resid(AT + 5 * MS..UNTIL);
    assert!(before < 0.07, "{before}");
    assert!((during - 2.0).abs() < 0.4, "{during}");
}

#[test]
fn drive_ignore() {
    let sim = run(&entry("drive-ignore", "", ""), 1500 * MS);
    let acks: Vec<u8> = sim
        .drive_status()
        .into_iter()
        .filter(|s| inside(s.0) && s.0 > AT + 10 * MS)
        .map(|s| s.1.command_counter_ack)
        .collect();
    assert!(acks.len() > 40);
    assert!(acks.iter().all(|a| *a == acks[0]), "ack frozen");
    let last = sim.drive_status().last().map(|s| s.1).expect("status");
    assert_eq!(
        last.command_counter_ack,
        last.sync_counter.wrapping_sub(1),
        "tracks again"
    );
}

#[test]
fn drive_late_ack() {
    let sim = run(
        &entry("drive-late-ack", "node = \"drive\"", "magnitude = 3"),
        1500 * MS,
    );
    for (t, s) in sim.drive_status() {
        if inside(t) {
            assert_eq!(
                s.command_counter_ack,
                s.sync_counter.wrapping_sub(4),
                "at {t}"
            );
        }
    }
}

#[test]
fn drive_overspeed() {
    let sim = run(
        "[[fault]]\nat_s = 1.0\nduration_s = 0.6\nkind = \"drive-overspeed\"\nmagnitude = 100\n",
        2500 * MS,
    );
    let st = sim.drive_status();
    let trip = st
        .iter()
        .find(|s| s.1.faults.overspeed)
        .expect("overspeed tripped");
    assert!(trip.1.speed_rev_per_s > 25.0);
    assert_eq!(trip.1.state, DriveState::Fault);
    let end = st.last().expect("status").1;
    assert!(end.speed_rev_per_s < 0.05, "stopped after the trip");
    assert!(end.faults.overspeed, "latched");
}

#[test]
fn bus_off() {
    let sim = run(&entry("bus-off", "node = \"drive\"", ""), 1500 * MS);
    assert_eq!(count(&sim, id::DRIVE_STATUS).0, 0);
    assert_eq!(count(&sim, id::HEARTBEAT_DRIVE).0, 0);
    assert!(count(&sim, id::DRIVE_STATUS).1 > 50, "restarted");
    // Deaf while off: it missed the controller's heartbeat and latched.
    let last = sim.drive_status().last().expect("status").1;
    assert!(last.faults.heartbeat_lost);
    assert_eq!(last.state, DriveState::Fault);
}

fn airspeeds(sim: &Sim, range: std::ops::Range<u64>) -> f64 {
    let v: Vec<f64> = sim
        .decoded(id::TUNNEL_STATUS, |f| match f {
            Frame::TunnelStatus(s) => Some(s.airspeed_mps),
            _ => None,
        })
        .into_iter()
        .filter(|s| range.contains(&s.0))
        .map(|s| s.1)
        .collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn tunnel_surge() {
    let sim = run(
        "[[fault]]\nat_s = 1.0\nduration_s = 1.0\nkind = \"tunnel-surge\"\nmagnitude = 3.0\n",
        2000 * MS,
    );
    let before = airspeeds(&sim, 200 * MS..AT);
    let during = airspeeds(&sim, AT + 500 * MS..2 * S);
    assert!((before - 18.5).abs() < 0.3, "{before}");
    assert!((during - before - 3.0).abs() < 0.4, "{during}");
}

#[test]
fn flutter_onset() {
    let sim = run(
        "[[fault]]\nat_s = 0.5\nkind = \"flutter-onset\"\nmagnitude = 40\n",
        1400 * MS,
    );
    // Torsion shows at the tip body's accelerometer, ahead of the elastic axis.
    let rms = |range: std::ops::Range<u64>| {
        let v: Vec<f64> = sim
            .daq_b()
            .into_iter()
            .filter(|s| range.contains(&s.0))
            .map(|s| s.1.body_flap_accel_mps2)
            .collect();
        gustrig_model::signal::rms(&gustrig_model::signal::detrend_mean(&v))
    };
    let before = rms(250 * MS..500 * MS);
    let late = rms(1250 * MS..1400 * MS);
    assert!(late > 5.0 * before, "body accel rms {before} -> {late}");
}

#[test]
fn drive_overcurrent() {
    let sim = run(&entry("drive-overcurrent", "", ""), 2500 * MS);
    let st = sim.drive_status();
    let first = st
        .iter()
        .find(|s| s.1.faults.overcurrent)
        .expect("overcurrent reported");
    assert!(inside(first.0) || first.0 >= AT, "at {}", first.0);
    assert_eq!(first.1.state, DriveState::Fault);
    assert!(
        st.iter()
            .filter(|s| s.0 < AT)
            .all(|s| !s.1.faults.overcurrent)
    );
    let end = st.last().expect("status").1;
    assert!(end.faults.overcurrent, "latched after the window");
    assert!(end.speed_rev_per_s < 0.05, "quick-stopped");
}

#[test]
fn drive_encoder() {
    let sim = run(&entry("drive-encoder", "", ""), 2500 * MS);
    let st = sim.drive_status();
    let during: Vec<_> = st.iter().filter(|s| inside(s.0)).collect();
    assert!(!during.is_empty());
    assert!(
        during
            .iter()
            .all(|s| s.1.faults.encoder && s.1.speed_rev_per_s == 0.0)
    );
    assert!(during.iter().all(|s| s.1.state == DriveState::Fault));
    let before = st.iter().rfind(|s| s.0 < AT).expect("before").1;
    assert!(before.speed_rev_per_s > 1.0, "was turning: {before:?}");
    assert!(st.last().expect("status").1.faults.encoder, "latched");
}

#[test]
fn airdata_fault() {
    let sim = run(&entry("airdata-fault", "", ""), 1500 * MS);
    let flags = sim.decoded(id::TUNNEL_STATUS, |f| match f {
        Frame::TunnelStatus(s) => Some(s.airdata_fault),
        _ => None,
    });
    assert!(flags.iter().filter(|s| inside(s.0)).all(|s| s.1));
    assert!(flags.iter().filter(|s| inside(s.0)).count() > 2);
    assert!(
        flags
            .iter()
            .filter(|s| s.0 < AT || s.0 > UNTIL + 10 * MS)
            .all(|s| !s.1)
    );
}
