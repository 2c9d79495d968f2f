//! `gustrig bench`: measured performance, reported as rates and per-step costs (never asserted
//! in tests: this machine's timing is noisy).

use std::path::PathBuf;
use std::time::Instant;

use clap::Subcommand;
use gustrig_model::{Flow, GustInput, GustSignal, Model, ModelParams};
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
    }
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
