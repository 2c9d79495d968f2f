//! The real-clock runner on an injected clock (deterministic): the in-process virtual rig as
//! its backend, and a clock that stalls 20 times for 10 periods (200 missed periods). The
//! predictor, fed each tick's SYNC time, must give the same measured/predicted RMS per point
//! as the virtual-clock run of the same plan; the stalls are counted as overruns and missed
//! periods, and the log says when each tick's samples were taken.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8};

use gustrig_config::{RigConfig, SupportSelect};
use gustrig_control::{TICK_NS, TestPlan};
use gustrig_rig::can::virtual_bus::{BusConfig, VirtualBus};
use gustrig_session::loop_clock::StallingClock;
use gustrig_session::rt_knobs::KnobRequest;
use gustrig_session::{RealtimeSpec, RunSpec, run_realtime, run_virtual};
mod common;
use common::{SimBackend, limits, root};
use gustrig_simrig::{FaultSchedule, SimOptions, VirtualRig};

const PLAN: &str = r#"
[plan]
name = "stalls"
airspeed_tolerance_mps = 0.6
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [12.5, 25.0]
settle_s = 3.0
record_s = 6.0
"#;

fn tip_ratios(results: &gustrig_session::Results) -> Vec<f64> {
    results
        .done
        .iter()
        .filter(|p| p.label.contains("harmonic"))
        .map(|p| p.channels[2].measured_rms / p.channels[2].predicted_rms)
        .collect()
}

#[test]
fn two_hundred_missed_periods_leave_the_prediction_as_on_the_virtual_clock() {
    let cfg = RigConfig::load(&root().join("rig-config/duke-hale.toml")).expect("rig");
    let plan = TestPlan::from_toml_str(PLAN, "stalls.toml").expect("plan");
    let dir = std::env::temp_dir().join(format!("gustrig-rtclock-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");

    let virtual_run = run_virtual(
        &cfg,
        &plan,
        RunSpec {
            limits: limits(),
            faults: FaultSchedule::none(),
            seed: 5,
            out: &dir.join("virtual.mcap"),
            rig_text: Vec::new(),
            plan_text: Vec::new(),
            rearm_after_s: None,
            stop: None,
            start_time_unix_ns: None,
            live_tap: None,
        },
        None,
    )
    .expect("virtual run");

    let bus = VirtualBus::new(BusConfig {
        seed: 5,
        log: false,
        ..BusConfig::default()
    });
    let opts = SimOptions {
        airspeed_mps: 18.5,
        support: SupportSelect::Default,
        ..SimOptions::default()
    };
    let mut rig = VirtualRig::with_options(&cfg, FaultSchedule::none(), 5, &opts).expect("rig");
    rig.attach(&bus);
    let port = bus.attach_active("controller");
    let mut backend = SimBackend {
        bus,
        port,
        rig,
        now_ns: 0,
    };
    // 20 stalls of 10⅓ periods, one every 0.5 s from 4 s on, through both recorded dwells.
    let stalls: Vec<(u64, u64)> = (0..20)
        .map(|i| ((1024 + 128 * i) * TICK_NS, 10 * TICK_NS + TICK_NS / 3))
        .collect();
    let out = dir.join("stalled.mcap");
    let _ = std::fs::remove_file(&out);
    let (outcome, late) = run_realtime(
        &cfg,
        &plan,
        RealtimeSpec {
            limits: limits(),
            out: &out,
            rig_text: std::fs::read(root().join("rig-config/duke-hale.toml")).expect("rig"),
            plan_text: PLAN.as_bytes().to_vec(),
            backend_name: "sim-in-process".into(),
            metadata: Vec::new(),
            knobs: KnobRequest {
                sched_fifo_priority: 0,
                lock_memory: false,
                cpu_affinity: Vec::new(),
            },
            live_name: None,
            candump: None,
            rearm_window_s: 0.0,
            clock: Some(Box::new(StallingClock::new(stalls, 8.0))),
            live_tap: None,
            status_observer: None,
        },
        &mut backend,
        &AtomicBool::new(false),
        Arc::new(AtomicU8::new(0)),
    )
    .expect("real-clock run");
    assert!(outcome.trip.is_none(), "{:?}", outcome.trip);
    assert_eq!(late.overruns, 20);
    assert_eq!(late.missed_periods, 200);
    let (v, r) = (
        tip_ratios(&virtual_run.results),
        tip_ratios(&outcome.results),
    );
    eprintln!("measured/predicted tip RMS: virtual clock {v:?}, 200 missed periods {r:?}");
    let s = gustrig_session::read_session(&out).expect("the log reads");
    assert_eq!(
        s.metadata
            .get(gustrig_session::PREDICTOR_TIME_KEY)
            .map(String::as_str),
        Some(gustrig_session::PREDICTOR_TIME_SYNC)
    );
    assert_eq!(s.topic("/controller/tick").len() as u64, outcome.ticks);
    assert_eq!(v.len(), 2);
    assert_eq!(r.len(), 2);
    for (a, b) in v.iter().zip(&r) {
        assert!(
            (b / a - 1.0).abs() < 0.05,
            "measured/predicted tip RMS: virtual {v:?}, with 200 missed periods {r:?}"
        );
    }
}
