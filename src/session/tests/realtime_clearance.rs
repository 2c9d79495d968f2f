//! The live flutter clearance on the real-clock runner (an injected clock 16x faster than the
//! wall, the in-process virtual rig as backend): the analysis runs on the predictor thread
//! and its verdicts cross back to the loop through a non-blocking receive, so they arrive at
//! whichever tick they arrive; every verdict is logged as an input at the tick the step took
//! it, each cleared step starts at the verdict's airspeed, and the clearance ends by its rule.
//! A monitor attached over iceoryx2 sees each step's estimates and decision in the live status.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8};

use gustrig_config::{RigConfig, SupportSelect};
use gustrig_control::TestPlan;
use gustrig_session::loop_clock::StallingClock;
use gustrig_session::rt_knobs::KnobRequest;
use gustrig_session::{RealtimeSpec, run_realtime};
use gustrig_simrig::SimOptions;
use serde_json::Value;

mod common;
use common::{SimBackend, limits, root};

const PLAN: &str = r#"
[plan]
name = "short-clearance"
airspeed_tolerance_mps = 0.6
[[point]]
kind = "clearance"
start_airspeed_mps = 20.0
max_airspeed_mps = 26.0
step_mps = 3.0
min_step_mps = 0.5
support = "l-29.7cm"
f1_hz = 15.0
f2_hz = 38.0
period_s = 4.0
settle_periods = 1
record_periods = 2
band_low_hz = 18.0
band_high_hz = 36.0
"#;

#[test]
fn verdicts_cross_from_the_predictor_thread_and_are_logged_at_the_tick_they_were_taken() {
    let cfg = RigConfig::load(&root().join("rig-config/duke-hale.toml")).expect("rig");
    let plan = TestPlan::from_toml_str(PLAN, "short-clearance.toml").expect("plan");
    let dir = std::env::temp_dir().join(format!("gustrig-rtclear-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let out = dir.join("clearance.mcap");
    let _ = std::fs::remove_file(&out);
    let opts = SimOptions {
        airspeed_mps: 20.0,
        support: SupportSelect::Named("l-29.7cm".into()),
        ..SimOptions::default()
    };
    let mut backend = SimBackend::new(&cfg, 3, &opts);
    let live = format!("rtclear-{}", std::process::id());
    let live_name = live.clone();
    // The monitor's view, on its own thread: the latest status, polled until the run ends.
    let done = Arc::new(AtomicBool::new(false));
    let done_m = done.clone();
    let monitor = std::thread::spawn(move || {
        let mut seen: Option<gustrig_session::live::LiveStatus> = None;
        let mut client = None;
        while !done_m.load(std::sync::atomic::Ordering::Relaxed) {
            if client.is_none() {
                client = gustrig_session::live::LiveClient::attach(&live).ok();
            }
            if let Some(c) = &client
                && let Ok(Some(st)) = c.latest_status()
                && st.clearance_step != u32::MAX
            {
                seen = Some(st);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        seen
    });
    let run = run_realtime(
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
            live_name: Some(live_name),
            candump: None,
            rearm_window_s: 0.0,
            clock: Some(Box::new(StallingClock::new(Vec::new(), 16.0))),
            live_tap: None,
            status_observer: None,
        },
        &mut backend,
        &AtomicBool::new(false),
        Arc::new(AtomicU8::new(0)),
    );
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let seen = monitor.join().expect("monitor thread");
    let (outcome, _) = run.expect("real-clock run");
    let st = seen.expect("the live status carried a clearance step");
    assert!(
        st.clearance_step >= 1,
        "latest step seen {}",
        st.clearance_step
    );
    assert!(
        st.clearance_airspeed_mps > 22.0,
        "{}",
        st.clearance_airspeed_mps
    );
    assert!(
        st.clearance_model_mps > 30.0,
        "the model's estimate: {}",
        st.clearance_model_mps
    );
    assert!(!gustrig_session::live::text_of(&st.clearance_decision).is_empty());
    assert!(outcome.trip.is_none(), "{:?}", outcome.trip);
    // 20 -> 23 -> 26 m/s, then the ceiling is cleared (or the margin rule stops earlier).
    assert!(outcome.clearance.len() >= 2, "{:?}", outcome.clearance);
    let s = gustrig_session::read_session(&out).expect("the log reads");
    let steps = s.topic("/clearance/step");
    assert_eq!(steps.len(), outcome.clearance.len());
    let mut recorded_at = Vec::new();
    let mut verdicts = Vec::new();
    let mut started = Vec::new();
    for (_, d) in s.topic("/controller/events") {
        let v: Value = serde_json::from_slice(d).expect("event JSON");
        let tick = v["tick"].as_u64().expect("tick");
        if let Some(c) = v.get("clearance_verdict") {
            verdicts.push((tick, c.clone()));
        }
        match v["event"].as_str() {
            Some("clearance_step_recorded") => recorded_at.push(tick),
            Some("clearance_step_started") => started.push((tick, v["airspeed_mps"].clone())),
            _ => {}
        }
    }
    assert_eq!(verdicts.len(), outcome.clearance.len(), "{verdicts:?}");
    assert_eq!(recorded_at.len(), verdicts.len());
    for ((rec, (vt, v)), o) in recorded_at.iter().zip(&verdicts).zip(&outcome.clearance) {
        // Taken after the step was recorded, within the verdict timeout.
        assert!(
            vt > rec && vt - rec < 30 * 256,
            "recorded {rec}, verdict {vt}"
        );
        let logged: gustrig_control::ClearanceVerdict =
            serde_json::from_value(v.clone()).expect("a verdict");
        assert_eq!(logged, o.verdict);
    }
    // Each cleared step started at its verdict's tick and airspeed.
    for (tick, u) in &started {
        let (_, v) = verdicts
            .iter()
            .find(|(t, _)| t == tick)
            .expect("a verdict at the step's start");
        assert_eq!(&v["next_airspeed_mps"], u);
    }
    let last = outcome.clearance.last().expect("a step");
    assert!(
        matches!(last.verdict, gustrig_control::ClearanceVerdict::Stop { .. }),
        "{:?}",
        last.verdict
    );
}
