//! The virtual-clock runner: the in-process virtual rig on the deterministic virtual bus, the
//! pure control step, the predictor and the logger, advanced tick by tick as fast as the
//! machine allows. The virtual operator starts the plan, sets the tunnel speed each point asks
//! for and acknowledges prompts.

use std::path::Path;
use std::time::Instant;

use gustrig_config::{RigConfig, SupportSelect};
use gustrig_control::predictor::Predictor;
use gustrig_control::record::Phase;
use gustrig_control::{
    ControlLimits, Controller, Event, OperatorCommand, SupervisorState, TICK_NS, TestPlan,
    TickInputs, TickRecord,
};
use gustrig_frames::RawFrame;
use gustrig_rig::can::BusEvent;
use gustrig_rig::can::CanBackend;
use gustrig_rig::can::virtual_bus::{BusConfig, VirtualBus};
use gustrig_simrig::{FaultKind, FaultSchedule, SimOptions, VirtualRig};
use gustrig_telemetry::{LogItem, Logger, LoggerHandle, SessionInfo, SessionWriter, Topic};

use crate::blocks::Packer;
use crate::clearance_live::{LiveClearance, StepOutcome};
use crate::end_watch::{EndWatch, Verdict};
use crate::error::SessionError;
use crate::event_log::{
    bus_event_json, event_json, operator_json, overrun_json, runtime_error_json, verdict_json,
};
use crate::results::Results;

#[derive(Debug)]
pub struct Outcome {
    pub ticks: u64,
    pub wall_s: f64,
    pub trip: Option<String>,
    pub table: String,
    pub results: Results,
    pub final_state: SupervisorState,
    /// False when a trip's stop was never confirmed by the drive (escalated to
    /// EMERGENCY_STOP and still not reported at standstill): the cylinder may be turning.
    pub stop_confirmed: bool,
    /// Every trip of the run, re-armed ones included, as sentences.
    pub trips: Vec<String>,
    pub rearms: u32,
    /// The session log failed during the run, which tripped it (`trip` says so); the file
    /// holds what was written before and `gustrig recover` rebuilds it.
    pub log_error: Option<String>,
    /// Every analysed flutter-clearance step, in order.
    pub clearance: Vec<StepOutcome>,
}

/// A log that failed during a run tripped the supervisor: then the trip is the run's outcome
/// and the log's error its cause. A log that fails only at `finish`, after a clean run, is an
/// error of the run.
pub(crate) fn log_outcome<T, E: Into<SessionError>>(
    finished: Result<T, E>,
    trip: &Option<String>,
) -> Result<Option<String>, SessionError> {
    match finished {
        Ok(_) => Ok(None),
        Err(e) if trip.is_some() => Ok(Some(e.into().to_string())),
        Err(e) => Err(e.into()),
    }
}

/// Everything a virtual run needs besides the plan and rig.
#[derive(Debug)]
pub struct RunSpec<'a> {
    pub limits: ControlLimits,
    pub faults: FaultSchedule,
    pub seed: u64,
    pub out: &'a Path,
    /// Raw text of the rig and plan files, attached to the session.
    pub rig_text: Vec<u8>,
    pub plan_text: Vec<u8>,
    /// The virtual operator re-arms this long after a trip has latched (and again every
    /// second while a re-arm is refused, for 10 s); None: a trip ends the run.
    pub rearm_after_s: Option<f64>,
    /// Set by a signal (Ctrl-C, SIGTERM, SIGHUP): an operator abort at the next tick.
    pub stop: Option<&'a std::sync::atomic::AtomicBool>,
    /// The session's start on the Unix epoch (ns), to line its log times up with a tunnel
    /// log; None: the wall clock at the start. Log times are it plus tick time, exactly.
    pub start_time_unix_ns: Option<u64>,
    /// A live viewer's copy of everything logged (the binary's Foxglove server).
    pub live_tap: Option<Box<dyn gustrig_telemetry::LiveTap>>,
}

/// Sees every tick (record and event) as the loop produces it: the simulation tests' checkers.
pub type TickObserver<'a> = &'a mut dyn FnMut(&TickRecord, Option<&Event>);

pub(crate) const DBC: &str = include_str!("../../../firmware-interfaces/gustrig.dbc");

/// Extra rig time each segment may take beyond its nominal length (airspeed changes, settling)
/// before the virtual run is declared stuck.
const SEGMENT_ALLOWANCE_S: f64 = 30.0;

/// Rig time beyond the plan's nominal length a virtual run may take (start-up and the
/// per-segment allowance): the stuck-run bound and the log's disk estimate both use it.
fn allowance_s(plan: &TestPlan) -> f64 {
    120.0 + plan.segments.len() as f64 * SEGMENT_ALLOWANCE_S
}

/// The longest a virtual run of this plan can last in rig time (nominal plus the stuck-run
/// allowance): a fault scheduled later can never fire.
#[must_use]
pub fn max_rig_time_s(plan: &TestPlan) -> f64 {
    plan.nominal_duration_s() + allowance_s(plan)
}

/// The first segment that sets an airspeed and the support it names: where the truth plant
/// and the predictor start.
fn first_condition(
    plan: &TestPlan,
) -> Result<(&gustrig_control::plan::Segment, SupportSelect), SessionError> {
    let first = plan
        .segments
        .iter()
        .find(|s| s.airspeed_mps.is_some())
        .ok_or_else(|| SessionError::NoAirspeed {
            file: plan.file.clone(),
        })?;
    let support = first
        .support
        .clone()
        .map(SupportSelect::Named)
        .unwrap_or(SupportSelect::Default);
    Ok((first, support))
}

/// The files that make a session self-describing: rig, plan and the CAN database.
pub(crate) fn attach_session_files(h: &LoggerHandle, rig_text: Vec<u8>, plan_text: Vec<u8>) {
    for (name, media, data) in [
        ("rig.toml", "application/toml", rig_text),
        ("plan.toml", "application/toml", plan_text),
        ("gustrig.dbc", "text/plain", DBC.as_bytes().to_vec()),
    ] {
        h.log_blocking(LogItem::Attachment {
            name: name.into(),
            media_type: media.into(),
            data,
        });
    }
}

/// Messages of the current tick, sent to the logger as one batch.
pub(crate) type Batch = Vec<(Topic, u64, Vec<u8>)>;

pub(crate) fn log(b: &mut Batch, topic: Topic, t: u64, data: Vec<u8>) {
    b.push((topic, t, data));
}

pub(crate) fn flush_batch(h: &LoggerHandle, b: &mut Batch) {
    if !b.is_empty() {
        h.log_blocking(LogItem::Batch(std::mem::take(b)));
    }
}

/// The predictor as every run and replay builds it: the predictor's model parameters for the
/// plan's first support and root pitch, the generator calibration and frequency ratio.
pub fn predictor_for(cfg: &RigConfig, plan: &TestPlan) -> Result<Predictor, SessionError> {
    let (first, support) = first_condition(plan)?;
    let predictor = Predictor::new(
        cfg.model_params(&support)?,
        cfg.gust_calibration(),
        cfg.gust_generator.frequency_ratio,
        first.theta0_deg.to_radians(),
    )?;
    // Each (support, root pitch) of the plan, the first point's first.
    let per_config = plan.configurations();
    let first_key = (first.support.clone(), first.theta0_deg);
    let mut keys: Vec<(Option<String>, f64)> = vec![first_key];
    let mut per_segment = Vec::with_capacity(per_config.len());
    let mut seen = false;
    for (seg, c) in plan.segments.iter().zip(per_config) {
        // Holds before the first point run at the first point's configuration.
        seen |= seg.airspeed_mps.is_some();
        if !seen {
            per_segment.push(0);
            continue;
        }
        let k = match keys
            .iter()
            .position(|k| k.0 == c.0 && k.1.to_bits() == c.1.to_bits())
        {
            Some(k) => k,
            None => {
                keys.push(c);
                keys.len() - 1
            }
        };
        per_segment.push(k);
    }
    if keys.len() == 1 {
        return Ok(predictor);
    }
    let mut configs = Vec::with_capacity(keys.len());
    for (support, theta0_deg) in keys {
        let sel = support
            .map(SupportSelect::Named)
            .unwrap_or(SupportSelect::Default);
        configs.push((cfg.model_params(&sel)?, theta0_deg.to_radians()));
    }
    Ok(predictor.with_schedule(configs, per_segment))
}

/// Runs the plan on the in-process virtual rig, on the virtual clock, as fast as possible.
pub fn run_virtual(
    cfg: &RigConfig,
    plan: &TestPlan,
    spec: RunSpec<'_>,
    observer: Option<TickObserver<'_>>,
) -> Result<Outcome, SessionError> {
    let RunSpec {
        limits,
        faults,
        seed,
        out,
        rig_text,
        plan_text,
        rearm_after_s,
        stop,
        start_time_unix_ns,
        live_tap,
    } = spec;
    let rearm_after = rearm_after_s.map(|s| (s.max(0.0) * 256.0).round() as u64);
    let mut end = EndWatch::new(rearm_after.map_or(0, |t| t + 10 * 256 + 1));
    let mut stop_sent = false;
    let mut observer = observer;
    let wall = Instant::now();
    crate::preflight::check(out, plan, allowance_s(plan))?;
    let (first, support) = first_condition(plan)?;
    let start_u = first.airspeed_mps.unwrap_or(0.0);

    let bus = VirtualBus::new(BusConfig {
        seed,
        log: false,
        ..BusConfig::default()
    });
    let opts = SimOptions {
        airspeed_mps: start_u,
        support: support.clone(),
        theta0_rad: first.theta0_deg.to_radians(),
        ..SimOptions::default()
    };
    let mut rig = VirtualRig::with_options(cfg, faults, seed, &opts)?;
    rig.attach(&bus);
    let mut port = bus.attach_active("controller");

    let mut info =
        SessionInfo::starting_at(start_time_unix_ns.unwrap_or_else(crate::wall_clock::unix_now_ns));
    for (k, v) in [
        ("gustrig_version", env!("CARGO_PKG_VERSION").to_string()),
        ("git_hash", crate::GIT_HASH.to_string()),
        (
            crate::MODEL_NUMERICS_KEY,
            gustrig_model::numerics_identity(),
        ),
        ("backend", "sim".to_string()),
        ("clock", "virtual".to_string()),
        ("seed", seed.to_string()),
        ("plan", plan.header.name.clone()),
        ("rig", cfg.rig.name.clone()),
        (
            "realtime",
            "virtual clock: no real-time knobs requested".to_string(),
        ),
        ("tick_period_ns", TICK_NS.to_string()),
        (
            "airspeed_limit_mps",
            format!("{:.3}", limits.airspeed_limit_mps),
        ),
        // Replay rebuilds the controller from exactly these.
        ("control_limits", serde_json::to_string(&limits)?),
    ] {
        info.entries.insert(k.to_string(), v);
    }
    let (k, v) = crate::blocks::signal_channels_entry();
    info.entries.insert(k, v);
    let mut writer = SessionWriter::create(out, &info)?;
    if let Some(tap) = live_tap {
        writer = writer.with_tap(tap);
    }
    let logger = Logger::spawn(writer, 8192)?;
    let h = logger.handle();
    attach_session_files(&h, rig_text, plan_text);

    let mut controller = Controller::new(plan, limits);
    let (stage, verdicts) = PredictorStage::spawn(
        predictor_for(cfg, plan)?,
        LiveClearance::new(cfg, plan)?,
        h.clone(),
    )?;
    let mut verdict = None;
    let mut stage_ticks: Vec<StageTick> = Vec::with_capacity(33);
    let mut frames: Vec<RawFrame> = Vec::with_capacity(256);
    let mut arrivals: Vec<u64> = Vec::with_capacity(256);
    let mut events = Vec::with_capacity(16);
    let mut tunnel_setpoint = start_u;
    let mut prompt_since: Option<u64> = None;
    let configs = plan.configurations();
    let mut rig_config = configs
        .iter()
        .zip(&plan.segments)
        .find(|(_, s)| s.airspeed_mps.is_some())
        .map(|(c, _)| c.clone());
    let mut last_prearm = None;
    // Nominal plan time plus generous room for airspeed waits and start-up.
    let max_ticks = ((plan.nominal_duration_s() + allowance_s(plan)) * 256.0) as u64;
    let mut trip = None;
    let mut stop_confirmed = true;
    let mut tick = 0u64;
    let mut batch: Batch = Vec::with_capacity(256);
    // A failure inside the loop still finishes the log, with the failure as its last event.
    let run: Result<(), SessionError> = 'run: loop {
        macro_rules! tri {
            ($e:expr) => {
                match $e {
                    Ok(v) => v,
                    Err(e) => break 'run Err(e.into()),
                }
            };
        }
        let now = tick * TICK_NS;
        bus.advance_to(now);
        tri!(rig.advance_to(now));
        bus.advance_to(now);
        frames.clear();
        arrivals.clear();
        while let Some(f) = tri!(port.try_recv()) {
            arrivals.push(f.timestamp_ns);
            frames.push(f.frame);
        }
        events.clear();
        // `controller-bus-off` / `controller-error-passive`: our own CAN controller reports
        // the state change once, at the window's start, as the SocketCAN backend would.
        for (kind, event) in [
            (FaultKind::ControllerBusOff, BusEvent::BusOff),
            (FaultKind::ControllerErrorPassive, BusEvent::ErrorPassive),
        ] {
            if rig
                .schedule()
                .active(kind, now)
                .any(|e| e.start_ns() > now.saturating_sub(TICK_NS))
            {
                bus.inject_event(port.id(), event);
            }
        }
        while let Some(e) = port.poll_events() {
            // Replay must feed the same bus events to the step.
            log(&mut batch, Topic::Event, now, bus_event_json(tick, e));
            events.push(e);
        }
        let aborted = stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed));
        let operator = match controller.state() {
            _ if aborted && !stop_sent => {
                stop_sent = true;
                OperatorCommand::Abort
            }
            SupervisorState::Safe if tick >= 128 && tick.is_multiple_of(64) => {
                OperatorCommand::Start
            }
            SupervisorState::Latched => match (rearm_after, end.latched_for(tick)) {
                (Some(after), Some(t)) if t >= after && (t - after).is_multiple_of(256) => {
                    OperatorCommand::Rearm
                }
                _ => OperatorCommand::None,
            },
            SupervisorState::Holding => {
                let since = *prompt_since.get_or_insert(tick);
                if tick - since >= 256 {
                    prompt_since = None;
                    // The virtual operator does what the prompt asks: the configuration of
                    // the next point (support, root pitch) goes onto the virtual rig. (A
                    // clearance asking about its next step is answered by resuming.)
                    let next = configs.get(controller.segment_index() + 1);
                    if let Some(c) = next
                        && controller.phase() == Phase::Prompt
                        && Some(c) != rig_config.as_ref()
                    {
                        let sel =
                            c.0.clone()
                                .map(SupportSelect::Named)
                                .unwrap_or(SupportSelect::Default);
                        tri!(rig.change_configuration(cfg, &sel, c.1.to_radians()));
                        rig_config = Some(c.clone());
                    }
                    OperatorCommand::Resume
                } else {
                    OperatorCommand::None
                }
            }
            _ => OperatorCommand::None,
        };
        if operator != OperatorCommand::None {
            log(&mut batch, Topic::Event, now, operator_json(tick, operator));
        }
        // A `loop-stall` fault rehearses missed deadlines; logged like a real overrun so that
        // replay feeds it back.
        let overrun = rig
            .schedule()
            .active(FaultKind::LoopStall, now)
            .next()
            .is_some();
        if overrun {
            log(&mut batch, Topic::Event, now, overrun_json(tick));
        }
        if let Some(v) = &verdict {
            log(&mut batch, Topic::Event, now, verdict_json(tick, v));
        }
        let outputs = controller.step(&TickInputs {
            frames: &frames,
            bus_events: &events,
            operator,
            overrun,
            logger_failed: h.failed(),
            clearance: verdict.take(),
        });
        for f in outputs.tx.iter().flatten() {
            // As on the real clock: a refused send is the backend's state (bus-off), which
            // the supervisor sees through the bus events and the missing answers.
            let _ = port.send(f);
        }
        let rec = outputs.record;
        // Without TUNNEL_SETPOINT on the bus the virtual operator sets the tunnel speed.
        if !controller.limits().send_tunnel_setpoint
            && rec.phase == Phase::WaitAirspeed
            && (rec.target_airspeed_mps - tunnel_setpoint).abs() > 1e-9
        {
            tunnel_setpoint = rec.target_airspeed_mps;
            rig.set_tunnel_setpoint_mps(tunnel_setpoint);
        }
        let mut finished = None;
        if let Some(obs) = observer.as_mut() {
            obs(&rec, outputs.event.as_ref());
        }
        if let Some(ev) = outputs.event {
            let text = match ev {
                Event::Tripped { trip: t } => t.describe(),
                Event::PreArmRefused { reason } => reason.describe(),
                Event::SegmentStarted { segment }
                | Event::RecordStarted { segment }
                | Event::SegmentFinished { segment }
                | Event::PromptWaiting { segment } => controller
                    .segments()
                    .get(segment as usize)
                    .map(|s| s.label.clone())
                    .unwrap_or_default(),
                _ => String::new(),
            };
            if let Event::PreArmRefused { reason } = ev {
                last_prearm = Some(reason);
            }
            let d = tri!(event_json(tick, &ev, Some(&text)));
            log(&mut batch, Topic::Event, now, d);
            if let Event::SegmentFinished { segment } = ev {
                let label = controller
                    .segments()
                    .get(segment as usize)
                    .map(|s| s.label.clone())
                    .unwrap_or_default();
                finished = Some((segment, label));
            }
        }
        stage_ticks.push(StageTick {
            rec,
            event: outputs.event,
            finished,
            rx: arrivals
                .iter()
                .copied()
                .zip(frames.iter().copied())
                .collect(),
            tx: outputs.tx.iter().flatten().map(|f| (now, *f)).collect(),
        });
        // A batch every 32 ticks (125 ms of rig time): each hand-over wakes a thread, and
        // at 8 ticks the wake-ups showed in the profile.
        let analyse = matches!(outputs.event, Some(Event::ClearanceStepRecorded { .. }));
        if tick.is_multiple_of(32) || analyse {
            tri!(stage.send(std::mem::take(&mut batch), std::mem::take(&mut stage_ticks)));
        }
        if analyse {
            // The virtual clock waits for the analysis: its verdict reaches the step at the
            // next tick, every run alike.
            match verdicts.recv() {
                Ok(v) => verdict = Some(v),
                Err(_) => {
                    break 'run Err(SessionError::Thread(
                        "the predictor stage stopped before the clearance verdict".into(),
                    ));
                }
            }
        }
        match end.after_tick(&controller, operator) {
            Verdict::Continue => {}
            Verdict::Complete => break Ok(()),
            Verdict::Tripped {
                reason,
                stop_confirmed: confirmed,
            } => {
                trip = Some(reason);
                stop_confirmed = confirmed;
                break Ok(());
            }
        }
        tick += 1;
        if tick > max_ticks + end.waited_ticks {
            break Err(SessionError::Incomplete {
                max_ticks,
                state: format!("{:?}", controller.state()).to_lowercase(),
                prearm: last_prearm.map_or("none".into(), |r| r.describe()),
            });
        }
    };
    if let Err(e) = &run {
        log(
            &mut batch,
            Topic::Event,
            tick * TICK_NS,
            runtime_error_json(tick, &e.to_string()),
        );
    }
    let sent = stage.send(batch, stage_ticks);
    let finished_stage = stage.finish();
    drop(h);
    let finished = logger.finish();
    run?;
    sent?;
    let (results, clearance) = finished_stage?;
    let log_error = log_outcome(finished, &trip)?;
    Ok(Outcome {
        ticks: tick + 1,
        wall_s: wall.elapsed().as_secs_f64(),
        trip,
        table: results.table(),
        results,
        final_state: controller.state(),
        stop_confirmed,
        trips: end.trips,
        rearms: end.rearms,
        log_error,
        clearance,
    })
}

/// One tick as the predictor stage needs it (it packs the tick's blocks too).
struct StageTick {
    rec: TickRecord,
    event: Option<Event>,
    rx: Vec<(u64, RawFrame)>,
    tx: Vec<(u64, RawFrame)>,
    /// The point that ended at this tick, with its label.
    finished: Option<(u32, String)>,
}

/// The predictor on its own thread, so that on two cores the truth plant and the predictor
/// (the two models) run side by side. It receives every 8 ticks the loop's messages and
/// records, appends predictions and point results, and hands the batch to the logger: one
/// producer in tick order, so the log's message order stays deterministic.
struct PredictorStage {
    tx: std::sync::mpsc::SyncSender<(Batch, Vec<StageTick>)>,
    thread: std::thread::JoinHandle<Result<(Results, Vec<StepOutcome>), SessionError>>,
}

type VerdictRx = std::sync::mpsc::Receiver<gustrig_control::ClearanceVerdict>;

impl PredictorStage {
    fn spawn(
        mut predictor: Predictor,
        mut clearance: LiveClearance,
        h: LoggerHandle,
    ) -> Result<(Self, VerdictRx), SessionError> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<(Batch, Vec<StageTick>)>(64);
        let (vtx, vrx) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("gustrig-predictor".into())
            .spawn(move || {
                let mut results = Results::default();
                let mut packer = Packer::new();
                let mut last = Batch::new();
                let mut steps = Vec::new();
                for (mut batch, ticks) in rx {
                    for t in ticks {
                        let pred = predictor.on_tick(&t.rec)?;
                        let now = t.rec.time_ns;
                        let rx = t.rx.iter().map(|(a, f)| (*a, f));
                        let tx = t.tx.iter().map(|(a, f)| (*a, f));
                        packer.push(&t.rec, rx, tx, Some(&pred), &mut batch);
                        results.on_tick(&t.rec, Some(&pred));
                        if let Some((segment, label)) = t.finished
                            && let Some(r) = results.finish_segment(segment, &label)
                        {
                            log(&mut batch, Topic::PointResult, now, serde_json::to_vec(r)?);
                        }
                        if let Some(o) =
                            clearance.on_tick(&t.rec, t.event.as_ref(), Some(pred.gust_angle_rad))
                        {
                            log(&mut batch, Topic::ClearanceStep, now, o.json(t.rec.tick)?);
                            // The loop waits on it; a loop that has ended no longer does.
                            let _ = vtx.send(o.verdict);
                            steps.push(o);
                        }
                    }
                    flush_batch(&h, &mut batch);
                }
                packer.finish(&mut last);
                flush_batch(&h, &mut last);
                Ok((results, steps))
            })
            .map_err(|e| SessionError::Thread(e.to_string()))?;
        Ok((Self { tx, thread }, vrx))
    }

    /// A closed channel means the stage failed: its error comes out of `finish`.
    fn send(&self, batch: Batch, ticks: Vec<StageTick>) -> Result<(), SessionError> {
        if self.tx.send((batch, ticks)).is_err() {
            return Err(SessionError::Thread(
                "the predictor stage stopped (its error follows at the end of the run)".into(),
            ));
        }
        Ok(())
    }

    fn finish(self) -> Result<(Results, Vec<StepOutcome>), SessionError> {
        drop(self.tx);
        self.thread
            .join()
            .map_err(|_| SessionError::Thread("the predictor thread panicked".into()))?
    }
}
