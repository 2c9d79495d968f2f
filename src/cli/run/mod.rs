//! `gustrig run`: execute a test plan against a backend, logging everything to MCAP, with the
//! predictor beside the loop and a per-point summary at the end.

pub mod plan_check;

use std::path::PathBuf;

use anyhow::{Context, anyhow};
use clap::{Args, ValueEnum};
use gustrig_config::{RigConfig, SupportSelect};
use gustrig_control::{ControlLimits, TestPlan};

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
    #[arg(long, value_name = "FILE", default_value_os_t = crate::rig_args::default_rig())]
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
    /// Real clock: publish live telemetry under this name for `gustrig monitor --name NAME`.
    #[arg(long, value_name = "NAME", default_value = "gustrig")]
    pub live_name: String,
    /// Real clock: publish no live telemetry.
    #[arg(long)]
    pub no_live: bool,
    /// Real clock: also capture the bus (every frame received and sent) in candump format.
    #[arg(long, value_name = "FILE.log")]
    pub candump: Option<PathBuf>,
    /// Replace an existing --out (or --candump) file. An input is never replaced.
    #[arg(long)]
    pub force: bool,
    /// Virtual clock: the virtual operator re-arms this many seconds after a trip latches
    /// (retrying every second for 10 s while the pre-arm checks refuse).
    #[arg(long, value_name = "S")]
    pub rearm_after_s: Option<f64>,
    /// Virtual clock: the session's start on the Unix epoch, RFC 3339 (2026-12-21T14:00:00Z)
    /// or Unix seconds; log times are it plus tick time. Default: now. The real clock logs
    /// the wall clock's time always.
    #[arg(long, value_name = "TIME", value_parser = gustrig_telemetry::utc::parse)]
    pub start_time: Option<u64>,
    /// Real clock: after a trip latches, wait this long for a re-arm (Enter, or `gustrig
    /// monitor --send rearm`) before the run ends; 0 ends the run at the latch.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub rearm_window_s: f64,
    /// Serve the run's channels live over Foxglove's WebSocket protocol (open the connection
    /// in Foxglove or Lichtblick). Loopback, port 8765, unless an address is given; port 0
    /// takes a free one. A viewer that falls behind drops its own backlog, never the log.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = crate::foxglove_live::DEFAULT_ADDR)]
    pub foxglove: Option<String>,
}

pub fn run(a: RunArgs) -> CmdResult {
    if a.clock == ClockArg::Real && a.start_time.is_some() {
        return Err(bad_input(anyhow::anyhow!(
            "--start-time is for the virtual clock; a real-clock session starts when it runs"
        )));
    }
    let mut inputs = vec![("--plan", a.plan.as_path()), ("--rig", a.rig.as_path())];
    if let Some(f) = &a.faults {
        inputs.push(("--faults", f.as_path()));
    }
    crate::outputs::guard("--out", &a.out, &inputs, a.force)?;
    if let Some(c) = &a.candump {
        inputs.push(("--out", a.out.as_path()));
        crate::outputs::guard("--candump", c, &inputs, a.force)?;
    }
    for (flag, v) in [
        ("--rearm-after-s", a.rearm_after_s.unwrap_or(0.0)),
        ("--rearm-window-s", a.rearm_window_s),
    ] {
        if !(v.is_finite() && (0.0..=86_400.0).contains(&v)) {
            return Err(bad_input(anyhow!(
                "{flag} {v}: expected a number of seconds in [0, 86400]"
            )));
        }
    }
    let cfg = RigConfig::load(&a.rig).map_err(bad_input)?;
    let plan = plan_for_rig(TestPlan::load(&a.plan).map_err(bad_input)?, &cfg);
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
    if a.backend != "sim" {
        return run_real(&a, &cfg, &plan);
    }
    if a.clock != ClockArg::Virtual {
        return Err(bad_input(anyhow!(
            "--backend sim runs on the virtual clock; use --backend sim-ipc with `gustrig sim-rig` for real time"
        )));
    }
    if a.candump.is_some() {
        return Err(bad_input(anyhow!(
            "--candump captures a real-clock bus; on the virtual clock the session log's /can/rx and /can/tx topics hold every frame"
        )));
    }
    let faults = match &a.faults {
        Some(p) => load_faults(p, &cfg, &plan)?,
        None => gustrig_simrig::FaultSchedule::none(),
    };
    let limits = limits_for(&cfg, &plan, a.no_flutter_check)?;
    let (_live, live_tap) = foxglove_server(&a)?.unzip();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    crate::signals::watch_stop_signals(stop.clone());
    let spec = gustrig_session::RunSpec {
        limits,
        faults,
        seed: a.seed,
        out: &a.out,
        rig_text: read_text(&a.rig),
        plan_text: read_text(&a.plan),
        rearm_after_s: a.rearm_after_s,
        stop: Some(&stop),
        start_time_unix_ns: a.start_time,
        live_tap,
    };
    // Points done and rig seconds on a terminal: an hour's plan takes half a minute here.
    let rig_s = plan.nominal_duration_s().ceil().max(1.0) as usize;
    let bar = crate::progress::Progress::new(&plan.header.name, rig_s, "s of rig time");
    let mut show = |rec: &gustrig_control::TickRecord, _: Option<&gustrig_control::Event>| {
        if rec.tick.is_multiple_of(256) {
            bar.set((rec.time_ns / 1_000_000_000) as usize);
        }
    };
    let outcome = gustrig_session::run_virtual(&cfg, &plan, spec, Some(&mut show));
    bar.finish();
    let outcome = outcome.context("virtual run").map_err(runtime)?;
    println!("{}", outcome.table);
    print_clearance(&outcome);
    println!(
        "session: {} ({} ticks, {:.1} s rig time, {:.2} s wall)",
        a.out.display(),
        outcome.ticks,
        outcome.ticks as f64 / 256.0,
        outcome.wall_s
    );
    let log_failed = log_failure(&outcome, &a.out);
    if log_failed && a.report.is_some() {
        eprintln!("no report: the session log is incomplete");
    }
    // The log is finished and valid even after a trip: report on what was recorded.
    if let Some(dir) = &a.report
        && !log_failed
    {
        crate::report::run(crate::report::ReportArgs {
            session: a.out.clone(),
            out: dir.clone(),
            model_fit: None,
        })?;
    }
    run_exit(&outcome)
}

/// The plan as this rig runs it: with `[tunnel] speed_control = "operator"` every change of
/// airspeed is an operator prompt. Runs and replays expand it alike.
pub(crate) fn plan_for_rig(plan: TestPlan, cfg: &RigConfig) -> TestPlan {
    match cfg.tunnel.speed_control {
        gustrig_config::SpeedControl::Setpoint => plan,
        gustrig_config::SpeedControl::Operator => plan.with_airspeed_prompts(),
    }
}

/// A fault schedule checked like a plan: every error names the file and the entry's key; a
/// channel must be one of the rig's sensors and a fault must start before the run can end.
fn load_faults(
    path: &std::path::Path,
    cfg: &RigConfig,
    plan: &TestPlan,
) -> Result<gustrig_simrig::FaultSchedule, Failure> {
    let file = path.display();
    let faults = gustrig_simrig::FaultSchedule::load(path)
        .and_then(|f| f.check_against(cfg).map(|()| f))
        .map_err(|e| bad_input(anyhow!("{file}: {e}")))?;
    let last_s = gustrig_session::max_rig_time_s(plan);
    for (i, e) in faults.entries.iter().enumerate() {
        let at_s = e.start_ns() as f64 * 1e-9;
        if at_s > last_s {
            return Err(bad_input(anyhow!(
                "{file}: fault[{i}].at_s = {at_s}: expected a time within the run: plan {} \
                 lasts {:.1} s nominal and at most {last_s:.1} s of rig time",
                plan.file,
                plan.nominal_duration_s()
            )));
        }
    }
    Ok(faults)
}

/// Says what became of a session log that failed during the run; true if it did.
/// A clearance's steps in a line each, and how it ended: the operator's record of the envelope
/// cleared (`gustrig clearance` prints the full table).
fn print_clearance(outcome: &gustrig_session::Outcome) {
    for o in &outcome.clearance {
        println!("{}", gustrig_session::clearance_live::summary(o));
    }
    if let Some(last) = outcome.clearance.last() {
        let top = outcome
            .clearance
            .iter()
            .map(|o| o.report.airspeed_mps)
            .fold(0.0, f64::max);
        println!(
            "clearance: highest step {top:.2} m/s; {:?} after step {}: {}",
            last.report.decision.action, last.report.step, last.report.decision.reason
        );
    }
}

fn log_failure(outcome: &gustrig_session::Outcome, out: &std::path::Path) -> bool {
    let Some(e) = &outcome.log_error else {
        return false;
    };
    eprintln!(
        "session log failed during the run: {e}\n  {} holds what was written before the \
         failure: `gustrig recover {} -o FIXED.mcap` rebuilds it",
        out.display(),
        out.display()
    );
    true
}

/// Exit 0 for a completed plan (re-armed trips are listed), 3 for a trip that ended it;
/// a stop the drive never confirmed is said loudly.
fn run_exit(outcome: &gustrig_session::Outcome) -> CmdResult {
    if outcome.rearms > 0 {
        eprintln!(
            "{} trip(s) re-armed during the run: {}",
            outcome.rearms,
            outcome.trips.join("; ")
        );
    }
    match &outcome.trip {
        None => Ok(()),
        Some(reason) if !outcome.stop_confirmed => {
            eprintln!(
                "\n!!! EXCITATION NOT STOPPED !!!\nThe drive never reported the cylinder at \
                 standstill after the trip ({reason}), although EMERGENCY_STOP was broadcast \
                 every 100 ms. Cut the drive's power and check the rig before anyone enters \
                 the test section.\n"
            );
            Err(Failure::Interlock(anyhow!(
                "interlock: {reason}; the stop was NOT confirmed by the drive"
            )))
        }
        Some(reason) => {
            eprintln!("aborted by interlock: {reason}");
            Err(Failure::Interlock(anyhow!("interlock: {reason}")))
        }
    }
}

/// The `--foxglove` server, when asked for: started before the run so a viewer can connect
/// first; the address is said on stderr (port 0 takes a free one).
fn foxglove_server(a: &RunArgs) -> Result<Option<crate::foxglove_live::Started>, Failure> {
    let Some(addr) = &a.foxglove else {
        return Ok(None);
    };
    let addr = crate::foxglove_live::parse_addr(addr).map_err(bad_input)?;
    let (server, tap) = crate::foxglove_live::start(addr).map_err(runtime)?;
    eprintln!(
        "foxglove: serving the run live on ws://{} (Foxglove: Open connection)",
        server.addr
    );
    Ok(Some((server, tap)))
}

/// Real clock against the iceoryx2 virtual bus or SocketCAN.
fn run_real(a: &RunArgs, cfg: &RigConfig, plan: &TestPlan) -> CmdResult {
    if a.clock != ClockArg::Real {
        return Err(bad_input(anyhow!(
            "--backend {} needs --clock real",
            a.backend
        )));
    }
    let mut backend: Box<dyn gustrig_rig::CanBackend> = if a.backend == "sim-ipc" {
        // Fail early and clearly when nobody is on the bus.
        gustrig_rig::can::ipc_bus::RigPresence::check(&a.bus)
            .map_err(|e| runtime(anyhow!("{e} (with --bus {})", a.bus)))?;
        Box::new(gustrig_rig::can::ipc_bus::IpcBus::open_active(&a.bus).map_err(runtime)?)
    } else if let Some(iface) = a.backend.strip_prefix("socketcan:") {
        let mut b = gustrig_rig::can::socketcan_backend::SocketCanBackend::open(
            iface,
            gustrig_rig::can::MonotonicClock::new(),
        )
        .map_err(runtime)?;
        gustrig_rig::CanBackend::activate(&mut b).map_err(runtime)?;
        Box::new(b)
    } else {
        return Err(bad_input(anyhow!(
            "--backend {}: expected sim, sim-ipc or socketcan:IFACE",
            a.backend
        )));
    };
    let limits = limits_for(cfg, plan, a.no_flutter_check)?;
    let (live, live_tap) = foxglove_server(a)?.unzip();
    let status_observer = live.as_ref().and_then(|s| {
        s.status_observer(
            crate::monitor::STATUS_SCHEMA,
            crate::monitor::status_json_bytes,
        )
        .map_err(|e| eprintln!("foxglove: no live status: {e:#}"))
        .ok()
    });
    let rt = &cfg.realtime;
    let knobs = gustrig_session::rt_knobs::KnobRequest {
        sched_fifo_priority: rt.sched_fifo_priority,
        lock_memory: rt.lock_memory,
        cpu_affinity: rt.cpu_affinity.clone(),
    };
    let requested = format!(
        "requested sched_fifo_priority={} lock_memory={} cpu_affinity={:?}",
        rt.sched_fifo_priority, rt.lock_memory, rt.cpu_affinity
    );
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    crate::signals::watch_stop_signals(stop.clone());
    let operator = std::sync::Arc::new(std::sync::atomic::AtomicU8::new(0));
    crate::signals::enter_resumes(operator.clone());
    let spec = gustrig_session::RealtimeSpec {
        limits,
        out: &a.out,
        rig_text: read_text(&a.rig),
        plan_text: read_text(&a.plan),
        backend_name: a.backend.clone(),
        metadata: vec![("realtime".into(), requested)],
        knobs,
        live_name: (!a.no_live).then(|| a.live_name.clone()),
        candump: a.candump.clone(),
        rearm_window_s: a.rearm_window_s,
        clock: None,
        live_tap,
        status_observer,
    };
    if !a.no_live {
        eprintln!(
            "live telemetry: `gustrig monitor --name {}` (pause, resume, abort)",
            a.live_name
        );
    }
    let (outcome, late) =
        gustrig_session::run_realtime(cfg, plan, spec, backend.as_mut(), &stop, operator)
            .context("real-time run")
            .map_err(runtime)?;
    if let Some(k) = &late.knobs {
        println!(
            "real-time knobs: {k}{}",
            if k.all_applied() {
                ""
            } else {
                " (the run went on without them)"
            }
        );
    }
    println!("{}", outcome.table);
    print_clearance(&outcome);
    if let Some(cpu) = late.loop_cpu_percent {
        println!("control loop thread CPU: {cpu:.2} % of one core");
    }
    println!(
        "session: {} ({} ticks, {:.2} s wall); tick lateness p50 {:.3} ms, p99 {:.3} ms, p99.9 {:.3} ms, max {:.3} ms; {} overruns, {} missed periods",
        a.out.display(),
        outcome.ticks,
        outcome.wall_s,
        late.percentile_ns(50.0) as f64 * 1e-6,
        late.percentile_ns(99.0) as f64 * 1e-6,
        late.percentile_ns(99.9) as f64 * 1e-6,
        late.max_ns as f64 * 1e-6,
        late.overruns,
        late.missed_periods
    );
    log_failure(&outcome, &a.out);
    run_exit(&outcome)
}

/// Safety limits from the rig config, and the airspeed ceiling from the predicted flutter
/// speed at every planned support and root pitch (pre-arm check); the plan is checked
/// against the rig first (`plan_check`).
fn limits_for(
    cfg: &RigConfig,
    plan: &TestPlan,
    skip_flutter: bool,
) -> Result<ControlLimits, Failure> {
    let s = &cfg.safety;
    let ms_to_ticks = |ms: u32| ((f64::from(ms) * 0.256).ceil() as u32).max(1);
    let ceiling = plan_check::check(cfg, plan, !skip_flutter)?.airspeed_ceiling_mps;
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
        stop_timeout_ticks: ms_to_ticks(s.stop_timeout_ms),
        stopped_speed_rev_per_s: s.stopped_speed_rev_per_s,
        step_revision: gustrig_control::STEP_REVISION,
        send_tunnel_setpoint: cfg.tunnel.speed_control == gustrig_config::SpeedControl::Setpoint,
    })
}

pub(crate) fn read_text(p: &std::path::Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_default()
}
