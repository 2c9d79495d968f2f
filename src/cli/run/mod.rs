//! `gustrig run`: execute a test plan against a backend, logging everything to MCAP, with the
//! predictor beside the loop and a per-point summary at the end.

use std::path::PathBuf;

use anyhow::{Context, anyhow};
use clap::{Args, ValueEnum};
use gustrig_config::{RigConfig, SupportSelect};
use gustrig_rig::control::{ControlLimits, TestPlan};

use crate::exit::{CmdResult, Failure, bad_input, runtime};

#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ClockArg {
    Virtual,
    Real,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Test plan (TOML), e.g. rig-config/plans/quickstart.toml.
    #[arg(long, value_name = "FILE")]
    pub plan: PathBuf,
    #[arg(long, value_name = "FILE", default_value = "rig-config/duke-hale.toml")]
    pub rig: PathBuf,
    /// sim (in-process virtual rig), sim-ipc (virtual rig process), socketcan:IFACE.
    #[arg(long, default_value = "sim")]
    pub backend: String,
    #[arg(long, value_enum, default_value = "virtual")]
    pub clock: ClockArg,
    /// Virtual bus name for --backend sim-ipc.
    #[arg(long, default_value = "gustrig")]
    pub bus: String,
    /// Fault schedule for the virtual rig (TOML).
    #[arg(long, value_name = "FILE")]
    pub faults: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Session log.
    #[arg(long, value_name = "FILE.mcap")]
    pub out: PathBuf,
    /// Also write the researcher's report (figures, CSV, index.html) into this directory.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Skip the predicted-flutter pre-arm check (virtual rig rehearsals only).
    #[arg(long)]
    pub no_flutter_check: bool,
}

pub fn run(a: RunArgs) -> CmdResult {
    let cfg = RigConfig::load(&a.rig).map_err(bad_input)?;
    let plan = TestPlan::load(&a.plan).map_err(bad_input)?;
    for s in &plan.segments {
        if let Some(name) = &s.support {
            cfg.support(&SupportSelect::Named(name.clone()))
                .map_err(|e| {
                    bad_input(anyhow!(
                        "{}: point[{}].support: {e}",
                        plan.file,
                        s.point_index
                    ))
                })?;
        }
    }
    if a.backend == "sim-ipc" {
        // Fail early and clearly when nobody is on the bus.
        gustrig_rig::can::ipc_bus::RigPresence::check(&a.bus).map_err(|e| {
            runtime(anyhow!(
                "{e} (start `gustrig sim-rig --bus {}` in another terminal)",
                a.bus
            ))
        })?;
    }
    if a.clock != ClockArg::Virtual || a.backend != "sim" {
        return Err(runtime(anyhow!(
            "--backend {} --clock {:?}: only the in-process virtual rig on the virtual clock \
             (--backend sim --clock virtual) is implemented so far",
            a.backend,
            a.clock
        )));
    }
    let faults = match &a.faults {
        Some(p) => gustrig_simrig::FaultSchedule::load(p).map_err(bad_input)?,
        None => gustrig_simrig::FaultSchedule::none(),
    };
    let limits = limits_for(&cfg, &plan, a.no_flutter_check)?;
    let spec = gustrig_session::RunSpec {
        limits,
        faults,
        seed: a.seed,
        out: &a.out,
        rig_text: read_text(&a.rig),
        plan_text: read_text(&a.plan),
    };
    let outcome = gustrig_session::run_virtual(&cfg, &plan, spec, None)
        .context("virtual run")
        .map_err(runtime)?;
    println!("{}", outcome.table);
    println!(
        "session: {} ({} ticks, {:.1} s rig time, {:.2} s wall)",
        a.out.display(),
        outcome.ticks,
        outcome.ticks as f64 / 256.0,
        outcome.wall_s
    );
    // The log is finished and valid even after a trip: report on what was recorded.
    if let Some(dir) = &a.report {
        crate::report::run(crate::report::ReportArgs {
            session: a.out.clone(),
            out: dir.clone(),
        })?;
    }
    match outcome.trip {
        None => Ok(()),
        Some(reason) => {
            eprintln!("aborted by interlock: {reason}");
            Err(Failure::Interlock(anyhow!("interlock: {reason}")))
        }
    }
}

/// Safety limits from the rig config, and the airspeed ceiling from the predicted flutter
/// speed at every planned support (pre-arm check).
fn limits_for(
    cfg: &RigConfig,
    plan: &TestPlan,
    skip_flutter: bool,
) -> Result<ControlLimits, Failure> {
    let s = &cfg.safety;
    let ms_to_ticks = |ms: u32| ((f64::from(ms) * 0.256).ceil() as u32).max(1);
    let max_planned = plan
        .segments
        .iter()
        .filter_map(|s| s.airspeed_mps)
        .fold(0.0, f64::max);
    let mut ceiling = cfg.tunnel.max_airspeed_mps;
    if !skip_flutter {
        let mut supports: Vec<Option<String>> =
            plan.segments.iter().map(|s| s.support.clone()).collect();
        supports.dedup();
        for sup in supports {
            let sel = sup
                .map(SupportSelect::Named)
                .unwrap_or(SupportSelect::Default);
            let p = cfg.model_params(&sel).map_err(bad_input)?;
            let r = gustrig_model::flutter_sweep(&p, 0.0, 5.0, cfg.tunnel.max_airspeed_mps, 2.0)
                .map_err(crate::exit::model_error)?;
            if let Some(uf) = r.flutter_speed_mps.or(r.divergence_speed_mps) {
                ceiling = ceiling.min(uf / s.flutter_margin);
            }
        }
        if max_planned > ceiling {
            return Err(Failure::Interlock(anyhow!(
                "pre-arm: planned airspeed {max_planned} m/s exceeds the predicted flutter speed / margin = {ceiling:.1} m/s"
            )));
        }
    }
    Ok(ControlLimits {
        gust_frequency_ratio: cfg.gust_generator.frequency_ratio,
        max_rsc_speed_rev_per_s: s.max_rsc_speed_rev_per_s,
        max_tip_accel_mps2: s.max_tip_accel_mps2,
        max_root_displacement_m: s.max_root_displacement_m,
        stale_sample_ticks: s.stale_sample_periods,
        heartbeat_timeout_ticks: ms_to_ticks(s.heartbeat_timeout_ms),
        drive_ack_timeout_ticks: ms_to_ticks(s.drive_ack_timeout_ms),
        max_consecutive_overruns: s.max_consecutive_overruns,
        airspeed_limit_mps: ceiling,
        airspeed_tolerance_mps: plan.header.airspeed_tolerance_mps,
        airspeed_timeout_ticks: (plan.header.airspeed_timeout_s * 256.0) as u64,
        stop_timeout_ticks: 512,
    })
}

pub(crate) fn read_text(p: &std::path::Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_default()
}
