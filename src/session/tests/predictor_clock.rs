//! The predictor on the real clock: when the loop misses periods its tick counter runs behind
//! physical time, but the cylinder angle in each record is the one measured at its SYNC.
//! Fed the SYNC's time (`on_tick_at`), the predicted gust keeps its phase and frequency and
//! the predicted response stays right; fed tick × period it does not. Deterministic: the
//! real-clock record stream is made from a virtual run by dropping 200 periods, exactly what
//! the real-time runner's records look like after a 0.78 s stall.

use gustrig_config::RigConfig;
use gustrig_control::{Event, TICK_NS, TestPlan, TickRecord};
use gustrig_session::{RunSpec, predictor_for, run_virtual};
mod common;
use common::{limits, root};
use gustrig_simrig::FaultSchedule;

const PLAN: &str = r#"
[plan]
name = "clock"
airspeed_tolerance_mps = 0.6
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [25.0]
settle_s = 3.0
record_s = 12.0
"#;

const MISSED: u64 = 200;

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

#[test]
fn missed_periods_do_not_shift_the_predicted_gust() {
    let cfg = RigConfig::load(&root().join("rig-config/duke-hale.toml")).expect("rig");
    let plan = TestPlan::from_toml_str(PLAN, "clock.toml").expect("plan");
    let dir = std::env::temp_dir().join(format!("gustrig-predclock-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let mut recs: Vec<TickRecord> = Vec::new();
    let mut obs = |r: &TickRecord, _: Option<&Event>| recs.push(*r);
    run_virtual(
        &cfg,
        &plan,
        RunSpec {
            limits: limits(),
            faults: FaultSchedule::none(),
            seed: 3,
            out: &dir.join("v.mcap"),
            rig_text: Vec::new(),
            plan_text: Vec::new(),
            rearm_after_s: None,
            stop: None,
            start_time_unix_ns: None,
            live_tap: None,
        },
        Some(&mut obs),
    )
    .expect("virtual run");
    // Stalls: 20 of 10 periods each, every 0.25 s through the recorded dwell (200 missed
    // periods, as in the rehearsal that showed the drift). The controller's ticks stay
    // contiguous; the samples are those of physical time.
    let first_rec = recs.iter().position(|r| r.recording).expect("records");
    let start = first_rec + 2 * 256;
    let missed =
        |i: usize| i >= start && i < start + 20 * 64 && (i - start) % 64 < (MISSED / 20) as usize;
    let stream: Vec<(TickRecord, u64)> = recs
        .iter()
        .enumerate()
        .filter(|(i, _)| !missed(*i))
        .enumerate()
        .map(|(k, (i, r))| {
            let mut r = *r;
            r.tick = k as u64;
            r.time_ns = k as u64 * TICK_NS;
            (r, i as u64 * TICK_NS)
        })
        .collect();
    let kept_before = start;
    let measured: Vec<f64> = stream.iter().map(|(r, _)| r.values[2]).collect();
    let mut by_sync = predictor_for(&cfg, &plan).expect("predictor");
    let mut by_tick = predictor_for(&cfg, &plan).expect("predictor");
    let mut p_sync = Vec::new();
    let mut p_tick = Vec::new();
    for (r, t) in &stream {
        p_sync.push(by_sync.on_tick_at(r, *t).expect("step").predicted[2]);
        p_tick.push(by_tick.on_tick(r).expect("step").predicted[2]);
    }
    // Before the stalls both are the virtual clock's prediction, bit for bit.
    let before = |p: &[f64]| rms(&p[first_rec + 256..kept_before]);
    let m0 = before(&measured);
    let base = before(&p_sync) / m0;
    assert!((base - 1.0).abs() < 0.05, "before the stalls: ratio {base}");
    assert_eq!(before(&p_sync).to_bits(), before(&p_tick).to_bits());
    // Through the stalls (the 1000 kept ticks after the first), measured vs predicted.
    let during = |p: &[f64]| rms(&p[kept_before + 64..kept_before + 1000]);
    let m = during(&measured);
    let (s, t) = (during(&p_sync) / m, during(&p_tick) / m);
    assert!(
        (s / base - 1.0).abs() < 0.05,
        "SYNC-timed ratio {s} through the stalls, {base} before"
    );
    // Sample by sample: the tick-timed model's gust jumps in phase at every stall and its
    // clock falls behind, so its prediction drifts off the measurement; the SYNC-timed one
    // stays as close as before the stalls.
    let resid = |p: &[f64], a: usize, b: usize| {
        rms(&p[a..b]
            .iter()
            .zip(&measured[a..b])
            .map(|(x, y)| x - y)
            .collect::<Vec<_>>())
    };
    let r0 = resid(&p_sync, first_rec + 256, kept_before);
    let (rs, rt) = (
        resid(&p_sync, kept_before + 64, kept_before + 1000),
        resid(&p_tick, kept_before + 64, kept_before + 1000),
    );
    assert!(
        rs < 1.05 * r0 && rt > 1.1 * rs,
        "residual rms before {r0}, through the stalls: SYNC-timed {rs}, tick-timed {rt} \
         (rms ratios {s}, {t})"
    );
}
