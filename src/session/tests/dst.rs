//! Deterministic simulation testing: the whole loop (virtual rig, bus, control step,
//! predictor, logger) over many seeds with random fault schedules, with checkers on every
//! tick. A failing seed is printed so it can become a named regression test.

use std::path::PathBuf;

use gustrig_config::RigConfig;
use gustrig_control::{ControlLimits, Event, SupervisorState, TestPlan, TickRecord};
use gustrig_rig::can::SplitMix64;
use gustrig_session::{RunSpec, run_virtual};
use gustrig_simrig::FaultSchedule;

const PLAN: &str = r#"
[plan]
name = "dst"
airspeed_tolerance_mps = 0.6
airspeed_timeout_s = 20.0
[[point]]
kind = "harmonic"
airspeed_mps = 18.5
frequencies_hz = [6.0, 12.5]
settle_s = 2.0
record_s = 2.0
[[point]]
kind = "sweep"
airspeed_mps = 18.5
f1_hz = 0.5
f2_hz = 30.0
period_s = 4.0
repeats = 1
"#;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn limits() -> ControlLimits {
    ControlLimits {
        gust_frequency_ratio: 2.0,
        max_rsc_speed_rev_per_s: 22.0,
        max_tip_accel_mps2: 150.0,
        max_root_displacement_m: 0.04,
        stale_sample_ticks: 4,
        heartbeat_timeout_ticks: 64,
        drive_ack_timeout_ticks: 13,
        max_consecutive_overruns: 3,
        airspeed_limit_mps: 32.0,
        airspeed_tolerance_mps: 0.6,
        airspeed_timeout_ticks: 20 * 256,
        stop_timeout_ticks: 512,
        stopped_speed_rev_per_s: 0.05,
        step_revision: gustrig_control::STEP_REVISION,
        send_tunnel_setpoint: true,
    }
}

const KINDS: [(&str, &str); 12] = [
    ("node-silent", "node = \"daq\""),
    ("node-silent", "node = \"drive\""),
    ("node-reboot", "node = \"tunnel\""),
    ("frame-drop", "node = \"daq\"\nmagnitude = 0.3"),
    ("frame-duplicate", "node = \"drive\"\nmagnitude = 0.5"),
    ("frame-reorder", "node = \"daq\""),
    ("frame-delay", "node = \"daq\"\nmagnitude = 2.0"),
    ("sensor-stuck", "channel = \"tip_flap_accel\""),
    ("sensor-saturate", "channel = \"root_displacement\""),
    ("sensor-noise", "channel = \"midspan_flap_accel\""),
    ("drive-late-ack", ""),
    ("tunnel-surge", "magnitude = 1.0"),
];

fn random_schedule(rng: &mut SplitMix64) -> String {
    let n = 1 + (rng.next_u64() % 3) as usize;
    let mut s = String::new();
    for _ in 0..n {
        let (kind, target) = KINDS[(rng.next_u64() % KINDS.len() as u64) as usize];
        let at = 2.0 + (rng.next_u64() % 1400) as f64 / 100.0;
        let dur = 0.05 + (rng.next_u64() % 200) as f64 / 100.0;
        s.push_str(&format!(
            "[[fault]]\nat_s = {at}\nduration_s = {dur}\nkind = \"{kind}\"\n{target}\n\n"
        ));
    }
    s
}

fn allowed(from: SupervisorState, to: SupervisorState) -> bool {
    use SupervisorState::*;
    from == to
        || matches!(
            (from, to),
            (Safe, Armed)
                | (Armed, Running)
                | (Running, Holding)
                | (Holding, Running)
                | (Running, Complete)
                | (Running | Holding | Armed, Aborting)
                | (Aborting, Latched)
                | (Aborting, Escalated)
                | (Escalated, Latched)
                | (Safe | Latched, Arming)
                | (Arming, Safe | Latched | Armed)
                | (Latched, Armed)
        )
}

#[derive(Default)]
struct Checker {
    last: Option<TickRecord>,
    tripped_at: Option<u64>,
    max_cmd_after_trip: f64,
    violations: Vec<String>,
}

impl Checker {
    fn on_tick(&mut self, r: &TickRecord, e: Option<&Event>) {
        if let Some(prev) = &self.last {
            if r.tick != prev.tick + 1 {
                self.violations
                    .push(format!("tick gap {} -> {}", prev.tick, r.tick));
            }
            if !allowed(prev.state, r.state) {
                self.violations.push(format!(
                    "tick {}: transition {:?} -> {:?}",
                    r.tick, prev.state, r.state
                ));
            }
        }
        if matches!(
            r.state,
            SupervisorState::Aborting | SupervisorState::Latched | SupervisorState::Escalated
        ) {
            let t0 = *self.tripped_at.get_or_insert(r.tick);
            if r.trip.is_none() {
                self.violations.push(format!(
                    "tick {}: stopped without a recorded reason",
                    r.tick
                ));
            }
            // Excitation off in the very tick of the trip, and the command never rises after.
            if r.cmd_enable || !r.cmd_quick_stop {
                self.violations.push(format!(
                    "tick {}: excitation not commanded off while tripped",
                    r.tick
                ));
            }
            if r.cmd_speed_rev_per_s > self.max_cmd_after_trip + 1e-12 && r.tick > t0 {
                self.violations
                    .push(format!("tick {}: motor command rose while latched", r.tick));
            }
            self.max_cmd_after_trip = r.cmd_speed_rev_per_s;
        }
        if let Some(Event::Tripped { .. }) = e
            && !matches!(
                r.state,
                SupervisorState::Aborting | SupervisorState::Latched
            )
        {
            self.violations.push(format!(
                "tick {}: trip event without the aborting state",
                r.tick
            ));
        }
        self.last = Some(*r);
    }
}

/// No silent log gaps: every tick the loop ran is in the log (blocks unpacked), in order,
/// each with its prediction and its frames sent.
fn log_is_whole(path: &std::path::Path, ticks: u64) -> Result<(), String> {
    let s = gustrig_session::read_session(path).map_err(|e| e.to_string())?;
    let tick_of = |d: &[u8]| -> Option<u64> {
        serde_json::from_slice::<serde_json::Value>(d).ok()?["tick"].as_u64()
    };
    let logged: Vec<Option<u64>> = s
        .topic("/controller/tick")
        .iter()
        .map(|(_, d)| tick_of(d))
        .collect();
    if logged.len() as u64 != ticks {
        return Err(format!("{} TickRecords for {ticks} ticks", logged.len()));
    }
    if let Some(k) = (0..ticks).find(|&k| logged[k as usize] != Some(k)) {
        return Err(format!("tick {k} logged as {:?}", logged[k as usize]));
    }
    let preds = s.topic("/predictor/prediction");
    if preds.len() as u64 != ticks
        || preds
            .iter()
            .enumerate()
            .any(|(k, (_, d))| tick_of(d) != Some(k as u64))
    {
        return Err(format!(
            "{} predictions for {ticks} ticks, or out of order",
            preds.len()
        ));
    }
    if s.topic("/can/tx").len() as u64 != ticks {
        return Err(format!(
            "{} ticks with frames sent, of {ticks}",
            s.topic("/can/tx").len()
        ));
    }
    Ok(())
}

#[test]
fn twenty_seeds_with_random_faults_keep_every_invariant() {
    let cfg = RigConfig::load(&root().join("rig-config/duke-hale.toml")).expect("rig");
    let plan = TestPlan::from_toml_str(PLAN, "dst.toml").expect("plan");
    let dir = std::env::temp_dir().join(format!("gustrig-dst-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let mut failures = Vec::new();
    let mut tripped = 0;
    for seed in 0..20u64 {
        let mut rng = SplitMix64::new(seed.wrapping_mul(0x9E37_79B9));
        let text = random_schedule(&mut rng);
        let faults = FaultSchedule::from_toml_str(&text).expect("schedule");
        let mut checker = Checker::default();
        let mut obs = |r: &TickRecord, e: Option<&Event>| checker.on_tick(r, e);
        let out = dir.join(format!("seed{seed}.mcap"));
        let res = run_virtual(
            &cfg,
            &plan,
            RunSpec {
                limits: limits(),
                faults,
                seed,
                out: &out,
                rig_text: Vec::new(),
                plan_text: PLAN.as_bytes().to_vec(),
                rearm_after_s: None,
                stop: None,
                start_time_unix_ns: None,
                live_tap: None,
            },
            Some(&mut obs),
        );
        match res {
            Ok(o) => {
                if o.trip.is_some() {
                    tripped += 1;
                }
                if let Err(gap) = log_is_whole(&out, o.ticks) {
                    failures.push(format!("seed {seed}: log: {gap}\n{text}"));
                }
                if !matches!(
                    o.final_state,
                    SupervisorState::Complete | SupervisorState::Latched
                ) {
                    failures.push(format!("seed {seed}: ended in {:?}", o.final_state));
                }
            }
            Err(e) => failures.push(format!("seed {seed}: run failed: {e}\n{text}")),
        }
        for v in checker.violations.iter().take(3) {
            failures.push(format!("seed {seed}: {v}\n{text}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The schedules are severe enough that some runs must trip, and mild enough that some pass.
    assert!(tripped > 0 && tripped < 20, "{tripped} of 20 runs tripped");
}

#[test]
fn same_seed_same_session() {
    let cfg = RigConfig::load(&root().join("rig-config/duke-hale.toml")).expect("rig");
    let plan = TestPlan::from_toml_str(PLAN, "dst.toml").expect("plan");
    let dir = std::env::temp_dir().join(format!("gustrig-det-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let mut records = Vec::new();
    for i in 0..2 {
        let mut recs: Vec<TickRecord> = Vec::new();
        let mut obs = |r: &TickRecord, _: Option<&Event>| recs.push(*r);
        let faults = FaultSchedule::from_toml_str(
            "[[fault]]\nat_s = 6.0\nduration_s = 1.0\nkind = \"frame-drop\"\nnode = \"daq\"\nmagnitude = 0.2\n",
        )
        .expect("faults");
        run_virtual(
            &cfg,
            &plan,
            RunSpec {
                limits: limits(),
                faults,
                seed: 7,
                out: &dir.join(format!("run{i}.mcap")),
                rig_text: Vec::new(),
                plan_text: Vec::new(),
                rearm_after_s: None,
                stop: None,
                start_time_unix_ns: None,
                live_tap: None,
            },
            Some(&mut obs),
        )
        .expect("run");
        records.push(recs);
    }
    assert_eq!(records[0].len(), records[1].len());
    assert!(records[0] == records[1], "same seed, different TickRecords");
}
