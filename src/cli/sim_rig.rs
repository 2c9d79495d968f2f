//! `gustrig sim-rig`: the virtual rig as its own process in real time on the iceoryx2 bus, so
//! that a controller in another process drives it exactly like hardware.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::anyhow;
use clap::Args;
use gustrig_config::{RigConfig, SupportSelect};
use gustrig_simrig::{FaultSchedule, SimOptions};

use crate::exit::{CmdResult, bad_input, runtime};
use crate::rig_args::check_range;

#[derive(Debug, Args)]
pub struct SimRigArgs {
    #[arg(long, value_name = "FILE", default_value_os_t = crate::rig_args::default_rig())]
    pub rig: PathBuf,
    #[arg(long, value_name = "FILE")]
    pub faults: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Name of the virtual bus (several rigs can run side by side on different buses).
    #[arg(long, default_value = "gustrig")]
    pub bus: String,
    /// Tunnel airspeed the virtual operator holds.
    #[arg(long = "airspeed-mps", default_value_t = 18.5)]
    pub airspeed_mps: f64,
    #[arg(long)]
    pub support: Option<String>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long = "duration-s")]
    pub duration_s: Option<f64>,
}

pub fn run(a: SimRigArgs) -> CmdResult {
    let cfg = RigConfig::load(&a.rig).map_err(bad_input)?;
    let faults = match &a.faults {
        Some(p) => FaultSchedule::load(p).map_err(bad_input)?,
        None => FaultSchedule::none(),
    };
    let u = check_range(
        "--airspeed-mps",
        a.airspeed_mps,
        0.0,
        cfg.tunnel.max_airspeed_mps,
        "an airspeed",
    )?;
    let opts = SimOptions {
        airspeed_mps: u,
        support: a
            .support
            .clone()
            .map(SupportSelect::Named)
            .unwrap_or(SupportSelect::Default),
        ..SimOptions::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    crate::signals::watch_stop_signals(stop.clone());
    if let Some(d) = a.duration_s {
        let d = check_range("--duration-s", d, 0.01, 1.0e6, "a duration in s")?;
        let s2 = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_secs_f64(d));
            s2.store(true, Ordering::SeqCst);
        });
    }
    // Hardware is never starved by a compiler on the same machine; the stand-in should not be
    // either. One priority below the controller's loop, on any CPU.
    let rt = &cfg.realtime;
    let knobs = gustrig_session::rt_knobs::apply(&gustrig_session::rt_knobs::KnobRequest {
        sched_fifo_priority: rt.sched_fifo_priority.saturating_sub(1),
        lock_memory: rt.lock_memory,
        cpu_affinity: Vec::new(),
    });
    eprintln!("virtual rig real-time knobs: {knobs}");
    eprintln!("virtual rig on bus `{}` (Ctrl-C stops it)", a.bus);
    let report = gustrig_simrig::run_realtime_with(&cfg, faults, a.seed, &opts, &a.bus, &stop)
        .map_err(|e| runtime(anyhow!("{e}")))?;
    eprintln!(
        "virtual rig stopped after {:.1} s: {} frames sent, {} overruns, max lateness {:.3} ms",
        report.ran_ns as f64 * 1e-9,
        report.frames_sent,
        report.overruns,
        report.max_lateness_ns as f64 * 1e-6
    );
    Ok(())
}
