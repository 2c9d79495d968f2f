//! `gustrig bench`: measured performance, reported as rates and per-step costs (never asserted
//! in tests: this machine's timing is noisy).

use std::path::PathBuf;
use std::time::Instant;

use clap::Subcommand;
use gustrig_model::{Flow, GustInput, GustSignal, Model, ModelParams};
use gustrig_rig::control::{Controller, TICK_NS};
use serde_json::json;

use crate::exit::{CmdResult, model_error};

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// RK4 steps of the paper configuration (6 modes, 10 strips, all ONERA states, dt 1/2048 s).
    Model {
        /// Simulated seconds per repetition.
        #[arg(long = "seconds", default_value_t = 60.0)]
        seconds: f64,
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
    /// The full default harmonic FRF study (40 frequencies, 10 s settle + 4 s record each):
    /// wall time of its cases and of its outputs.
    Study {
        /// Rig description (TOML).
        #[arg(long, value_name = "FILE", default_value = "rig-config/duke-hale.toml")]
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
        BenchCommand::Model { seconds, json } => model(seconds, json),
        BenchCommand::Study { rig, threads, json } => crate::study::bench(&rig, threads, json),
        BenchCommand::Step {
            session,
            repeat,
            json,
        } => step(&session, repeat, json),
    }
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

fn model(seconds: f64, as_json: bool) -> CmdResult {
    let p = ModelParams::duke_hale();
    let dt = p.dt_s;
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 0.0,
    };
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
    if as_json {
        println!(
            "{}",
            json!({
                "steps_per_second": sps,
                "real_time_factor": rtf,
                "ns_per_step": 1e9 / sps,
                "steps": steps,
                "state_len": m.state_len(),
            })
        );
    } else {
        println!(
            "model: {:.0} steps/s, {:.0} ns/step, {:.0}x real time ({} states, outputs every 8th step)",
            sps,
            1e9 / sps,
            rtf,
            m.state_len()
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
