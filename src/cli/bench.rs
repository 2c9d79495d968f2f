//! `gustrig bench`: measured performance, reported as rates and per-step costs (never asserted
//! in tests: this machine's timing is noisy).

use std::path::PathBuf;
use std::time::Instant;

use clap::Subcommand;
use gustrig_config::RigConfig;
use gustrig_control::{Controller, TICK_NS};
use gustrig_model::{Flow, GustInput, GustSignal, Model, ModelParams};
use gustrig_session::clearance_live::LiveClearance;
use serde_json::json;

use crate::exit::{CmdResult, model_error};

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// RK4 steps of the paper configuration (6 modes, 10 strips, all ONERA states, dt 1/2048 s).
    Model {
        /// Simulated seconds per repetition.
        #[arg(long = "seconds", default_value_t = 60.0)]
        seconds: f64,
        /// Tunnel airspeed (the paper's 18.5 m/s by default).
        #[arg(long, value_name = "M_PER_S", default_value_t = 18.5)]
        airspeed_mps: f64,
        /// Root pitch: past about 9 degrees the strips stall and the ONERA stall states run.
        #[arg(long, value_name = "DEG", default_value_t = 0.0)]
        root_pitch_deg: f64,
        /// Also write the right-hand side's data, a start state, the state 2048 steps on and
        /// the measured ns per step, for `tools/model_numpy_reference.py` (the same equations
        /// in numpy: its cost and its trajectory against this build's, in one run).
        #[arg(long, value_name = "FILE.json")]
        reference_data: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// The control step alone, fed a session's logged inputs tick by tick (decode, plan,
    /// supervisor, command, record): cost per 256 Hz tick and its share of the period.
    Step {
        /// A session to take the inputs from, e.g. the README's `quickstart.mcap`.
        #[arg(long, value_name = "FILE.mcap")]
        session: PathBuf,
        /// Passes over the session; the fastest and the median are reported.
        #[arg(long, default_value_t = 10)]
        repeat: u32,
        #[arg(long)]
        json: bool,
    },
    /// The live flutter clearance's analysis per step (identification, margin fit, damping
    /// trend, model update, decision), re-run over a clearance session's ticks as the loop
    /// handed them to it: wall and CPU time per step.
    Clearance {
        /// A session of a `clearance` plan point (e.g. rig-config/plans/flutter-clearance.toml).
        #[arg(long, value_name = "FILE.mcap")]
        session: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// The full default harmonic FRF study (40 frequencies, 10 s settle + 4 s record each):
    /// wall time of its cases and of its outputs.
    Study {
        /// Rig description (TOML).
        #[arg(long, value_name = "FILE", default_value_os_t = crate::rig_args::default_rig())]
        rig: PathBuf,
        /// Worker threads (default: one per core).
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(c: BenchCommand) -> CmdResult {
    match c {
        BenchCommand::Model {
            seconds,
            airspeed_mps,
            root_pitch_deg,
            reference_data,
            json,
        } => {
            let flow = Flow {
                airspeed_mps,
                theta0_rad: root_pitch_deg.to_radians(),
            };
            model(seconds, flow, reference_data.as_deref(), json)
        }
        BenchCommand::Study { rig, threads, json } => crate::study::bench(&rig, threads, json),
        BenchCommand::Step {
            session,
            repeat,
            json,
        } => step(&session, repeat, json),
        BenchCommand::Clearance { session, json } => clearance(&session, json),
    }
}

fn clearance(session: &std::path::Path, as_json: bool) -> CmdResult {
    let name = session.display().to_string();
    let s = gustrig_session::read_session(session).map_err(crate::exit::bad_input)?;
    let inputs = crate::replay::StepInputs::read(&s, &name)?;
    let rig = crate::replay::attached(&s, &name, "rig.toml", RigConfig::from_toml_str)?;
    let mut live = LiveClearance::new(&rig, &inputs.plan).map_err(crate::exit::bad_input)?;
    if !live.any() {
        return Err(crate::exit::bad_input(anyhow::anyhow!(
            "{name}: the session's plan has no clearance point"
        )));
    }
    let mut gust = std::collections::HashMap::new();
    for (_, d) in s.topic(gustrig_telemetry::Topic::Prediction.name()) {
        if let Ok(v) = serde_json::from_slice::<serde_json::Value>(d)
            && let (Some(t), Some(g)) = (v["tick"].as_u64(), v["gust_angle_rad"].as_f64())
        {
            gust.insert(t, g);
        }
    }
    let n = s.topic(gustrig_telemetry::Topic::Tick.name()).len() as u64;
    let mut c = Controller::new(&inputs.plan, inputs.limits.clone());
    let mut per_step = Vec::new();
    for k in 0..n {
        let out = c.step(&inputs.tick(k));
        let (t0, c0) = (Instant::now(), process_cpu_s());
        let o = live.on_tick(&out.record, out.event.as_ref(), gust.get(&k).copied());
        if let Some(o) = o {
            let cpu = match (c0, process_cpu_s()) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            };
            per_step.push(json!({
                "step": o.report.step,
                "airspeed_mps": o.report.airspeed_mps,
                "wall_s": t0.elapsed().as_secs_f64(),
                "cpu_s": cpu,
                "model_evaluations": o.report.model_update.as_ref().map(|u| u.evaluations),
            }));
        }
    }
    if per_step.is_empty() {
        return Err(crate::exit::bad_input(anyhow::anyhow!(
            "{name}: no clearance step was recorded in the session"
        )));
    }
    let walls: Vec<f64> = per_step
        .iter()
        .filter_map(|v| v["wall_s"].as_f64())
        .collect();
    let worst = walls.iter().copied().fold(0.0, f64::max);
    let mean = walls.iter().sum::<f64>() / walls.len() as f64;
    if as_json {
        println!(
            "{}",
            json!({"steps": per_step, "wall_s_mean": mean, "wall_s_worst": worst})
        );
    } else {
        for v in &per_step {
            println!(
                "step {} at {:.2} m/s: {:.3} s wall, {:.2} s CPU, {} model evaluations",
                v["step"],
                v["airspeed_mps"].as_f64().unwrap_or(f64::NAN),
                v["wall_s"].as_f64().unwrap_or(f64::NAN),
                v["cpu_s"].as_f64().unwrap_or(f64::NAN),
                v["model_evaluations"].as_u64().unwrap_or(0)
            );
        }
        println!(
            "clearance analysis: {mean:.3} s per step mean, {worst:.3} s worst, over {} steps",
            walls.len()
        );
    }
    Ok(())
}

fn step(session: &std::path::Path, repeat: u32, as_json: bool) -> CmdResult {
    if repeat == 0 {
        return Err(crate::exit::bad_input(anyhow::anyhow!(
            "--repeat 0: expected at least one pass"
        )));
    }
    let s = gustrig_session::read_session(session).map_err(crate::exit::bad_input)?;
    let inputs = crate::replay::StepInputs::read(&s, &session.display().to_string())?;
    let n = s.topic(gustrig_telemetry::Topic::Tick.name()).len() as u64;
    // Looked up before the clock starts: the loop hands the step ready inputs too.
    let ticks: Vec<_> = (0..n).map(|k| inputs.tick(k)).collect();
    let mut per_tick_ns = Vec::with_capacity(repeat as usize);
    for _ in 0..repeat {
        let mut c = Controller::new(&inputs.plan, inputs.limits.clone());
        let t0 = Instant::now();
        for t in &ticks {
            std::hint::black_box(c.step(t));
        }
        per_tick_ns.push(t0.elapsed().as_secs_f64() * 1e9 / n.max(1) as f64);
    }
    per_tick_ns.sort_by(f64::total_cmp);
    let best = per_tick_ns[0];
    let median = per_tick_ns[per_tick_ns.len() / 2];
    let period_ns = TICK_NS as f64;
    if as_json {
        println!(
            "{}",
            json!({
                "ticks": n,
                "repeat": repeat,
                "ns_per_tick_best": best,
                "ns_per_tick_median": median,
                "period_share_median": median / period_ns,
            })
        );
    } else {
        println!(
            "control step: {median:.0} ns per tick median, {best:.0} ns best, over {n} ticks x {repeat}: {:.3} % of the {:.3} ms period",
            100.0 * median / period_ns,
            period_ns * 1e-6
        );
    }
    Ok(())
}

/// Steps the numpy reference integrates from the exported state (one simulated second).
const REFERENCE_STEPS: u64 = 2048;

fn model(
    seconds: f64,
    flow: Flow,
    reference: Option<&std::path::Path>,
    as_json: bool,
) -> CmdResult {
    let p = ModelParams::duke_hale();
    let dt = p.dt_s;
    let gust = GustInput::uniform(GustSignal::Harmonic {
        frequency_hz: 12.5,
        a1_rad: 1.26f64.to_radians(),
        a2_rad: 0.2f64.to_radians(),
        phase2_rad: 0.0,
    });
    let mut m = Model::new(p, flow, gust).map_err(model_error)?;
    let steps = (seconds.clamp(1.0, 3600.0) / dt) as u64;
    // Warm-up so caches and branch predictors settle.
    for _ in 0..2048 {
        m.step().map_err(model_error)?;
    }
    // The reference's start and end states, taken before the timing so the file exists
    // even if the timing is interrupted.
    let reference_start = match reference {
        Some(path) => {
            if path.exists() {
                return Err(crate::exit::bad_input(anyhow::anyhow!(
                    "{}: exists; the reference data is never written over a file",
                    path.display()
                )));
            }
            let data = m.rhs_data().ok_or_else(|| {
                crate::exit::bad_input(anyhow::anyhow!("the reference needs a harmonic gust"))
            })?;
            let mut end = m.clone();
            for _ in 0..REFERENCE_STEPS {
                end.step().map_err(model_error)?;
            }
            Some((path, data, end.state().to_vec()))
        }
        None => None,
    };
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t0 = Instant::now();
        for i in 0..steps {
            m.step().map_err(model_error)?;
            if i % 8 == 0 {
                std::hint::black_box(m.outputs());
            }
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    let sps = steps as f64 / best;
    let rtf = sps * dt;
    if let Some((path, data, x_end)) = reference_start {
        let doc = json!({
            "rhs": data,
            "steps": REFERENCE_STEPS,
            "x_end": x_end,
            "rust_ns_per_step": 1e9 / sps,
            "rust_instruction_set": m.instruction_set(),
        });
        use std::io::Write as _;
        std::fs::File::create_new(path)
            .and_then(|mut f| f.write_all(doc.to_string().as_bytes()))
            .map_err(|e| crate::exit::runtime(anyhow::anyhow!("{}: {e}", path.display())))?;
    }
    if as_json {
        println!(
            "{}",
            json!({
                "steps_per_second": sps,
                "real_time_factor": rtf,
                "ns_per_step": 1e9 / sps,
                "steps": steps,
                "state_len": m.state_len(),
                "instruction_set": m.instruction_set(),
            })
        );
    } else {
        println!(
            "model: {:.0} steps/s, {:.0} ns/step, {:.0}x real time ({} states, outputs every 8th step, {} instructions)",
            sps,
            1e9 / sps,
            rtf,
            m.state_len(),
            m.instruction_set()
        );
    }
    Ok(())
}

/// CPU time (user + system, all threads) this process has used, from /proc (Linux); None
/// elsewhere. Benchmarks report it beside wall time because the machine is shared.
pub fn process_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // USER_HZ is 100 on every Linux configuration we run on.
    Some((utime + stime) / 100.0)
}
