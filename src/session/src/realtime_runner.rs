//! The real-clock runner: the same control step paced at 256 Hz on absolute deadlines against
//! any CAN backend (the iceoryx2 virtual bus to a `gustrig sim-rig` process, or SocketCAN).
//! The loop thread owns only the backend: the predictor runs in its own thread behind a
//! bounded, preallocated queue fed with `try_send`, so the loop never waits for it; the I/O
//! (logger, live telemetry, candump) runs on the tokio shell (`shell.rs`) behind the
//! predictor thread. Overruns are counted and whole missed periods skipped, never burst.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::mpsc::{TrySendError, sync_channel};
use std::time::Instant;

use gustrig_config::RigConfig;
use gustrig_control::{
    ControlLimits, Controller, Event, OperatorCommand, SupervisorState, TICK_NS, TestPlan,
    TickInputs, TickRecord,
};
use gustrig_frames::RawFrame;
use gustrig_rig::can::CanBackend;
use gustrig_telemetry::{LogItem, SessionInfo, SessionWriter, Topic};

use crate::blocks::Packer;
use crate::clearance_live::{LiveClearance, StepOutcome};
use crate::end_watch::{EndWatch, Verdict};
use crate::error::SessionError;
use crate::event_log::{bus_event_json, event_json, operator_json, overrun_json, verdict_json};
use crate::live::command_of;
use crate::live_tracker::LiveTracker;
use crate::results::Results;
use crate::rt_knobs::{KnobReport, KnobRequest};
use crate::shell::{Feed, Shell, ShellEvent, ShellSpec};
use crate::virtual_runner::{Outcome, attach_session_files, log_outcome, predictor_for};

#[derive(Debug)]
pub struct RealtimeSpec<'a> {
    pub limits: ControlLimits,
    pub out: &'a Path,
    pub rig_text: Vec<u8>,
    pub plan_text: Vec<u8>,
    pub backend_name: String,
    /// Extra session metadata.
    pub metadata: Vec<(String, String)>,
    /// Real-time knobs to apply to the loop thread (outcomes recorded in the session).
    pub knobs: KnobRequest,
    /// Publish live telemetry and serve operator requests under this name.
    pub live_name: Option<String>,
    /// Also capture every frame received and sent in candump format (`candump -L`).
    pub candump: Option<std::path::PathBuf>,
    /// After a trip has latched, wait this long for the operator to re-arm (Enter at the
    /// terminal, `gustrig monitor --send rearm`) before the run ends; 0: end at the latch.
    pub rearm_window_s: f64,
    /// The loop's time source; None: the monotonic clock.
    pub clock: Option<Box<dyn crate::loop_clock::LoopClock>>,
    /// A live viewer's copy of everything logged (the binary's Foxglove server): fed by the
    /// logger task on the shell, never by the loop thread.
    pub live_tap: Option<Box<dyn gustrig_telemetry::LiveTap>>,
    /// The live status as it changes, for the same viewer (the monitor's view).
    pub status_observer: Option<crate::shell::StatusObserver>,
}

/// Lateness of the loop's wake-ups: a fixed histogram (10 µs bins up to 100 ms), so
/// recording it never allocates on the loop thread.
#[derive(Debug, Clone)]
pub struct Lateness {
    bins: Box<[u64; LATE_BINS]>,
    pub count: u64,
    pub max_ns: u64,
    pub overruns: u64,
    pub missed_periods: u64,
    /// CPU used by the loop thread as a share of one core over the run.
    pub loop_cpu_percent: Option<f64>,
    /// What the OS granted of the requested real-time knobs.
    pub knobs: Option<KnobReport>,
}

const LATE_BINS: usize = 10_000;
const LATE_BIN_NS: u64 = 10_000;

impl Default for Lateness {
    fn default() -> Self {
        Self {
            bins: Box::new([0; LATE_BINS]),
            count: 0,
            max_ns: 0,
            overruns: 0,
            missed_periods: 0,
            loop_cpu_percent: None,
            knobs: None,
        }
    }
}

impl Lateness {
    fn record(&mut self, ns: u64) {
        let b = ((ns / LATE_BIN_NS) as usize).min(LATE_BINS - 1);
        self.bins[b] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Upper edge of the bin holding the p-th percentile.
    pub fn percentile_ns(&self, p: f64) -> u64 {
        let target = ((p / 100.0) * self.count as f64).ceil() as u64;
        let mut seen = 0;
        for (i, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= target.max(1) {
                return (i as u64 + 1) * LATE_BIN_NS;
            }
        }
        self.max_ns
    }
}

/// What the loop hands the consumer thread each tick: fixed size, so the bounded channel
/// moves it without allocating.
#[derive(Debug, Clone, Copy)]
struct LoopItem {
    rec: TickRecord,
    event: Option<Event>,
    now_ns: u64,
    rx: [(u64, Option<RawFrame>); MAX_RX],
    tx: [Option<RawFrame>; gustrig_control::step::MAX_TX],
    /// Replay feeds these back: the operator command and the bus events of this tick.
    operator: OperatorCommand,
    bus_events: [Option<gustrig_rig::BusEvent>; 4],
    overrun: bool,
    clearance: Option<gustrig_control::ClearanceVerdict>,
}

/// Rig time a real-clock run may take beyond the plan's nominal length (tunnel changes,
/// prompts) before it is called stuck; the log's disk estimate includes it.
const REALTIME_ALLOWANCE_S: f64 = 300.0;

/// Frames per tick the loop consumes (normal traffic is 4–6); the rest wait for the next tick,
/// so what the step saw and what the log holds are always the same frames.
const MAX_RX: usize = 64;

/// CPU time (user + system) the calling thread has used, from /proc (Linux); None elsewhere.
/// Read only at the start and end of a run, never inside the loop.
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // USER_HZ is 100 on every Linux configuration we run on.
    Some((utime + stime) / 100.0)
}

/// Runs the plan against `backend` in real time until it completes, trips or `stop` is set
/// (Ctrl-C: an operator abort that stops the excitation, never a kill). `operator` carries a
/// command from the shell (a monitor's request, Enter at a prompt) as its wire code
/// (`live::command_code`); the loop takes it at the next tick.
pub fn run_realtime(
    cfg: &RigConfig,
    plan: &TestPlan,
    spec: RealtimeSpec<'_>,
    backend: &mut dyn CanBackend,
    stop: &AtomicBool,
    operator_cmd: Arc<AtomicU8>,
) -> Result<(Outcome, Lateness), SessionError> {
    let wall = Instant::now();
    crate::preflight::check(spec.out, plan, REALTIME_ALLOWANCE_S)?;
    let mut clock = spec
        .clock
        .unwrap_or_else(|| Box::new(crate::loop_clock::MonotonicLoopClock::new()));
    listen_before_talk(backend, clock.as_mut(), &spec.backend_name)?;
    // Log times are the loop clock's (each tick's SYNC time, so missed periods show as
    // gaps) on the Unix epoch: the clock's zero read on the wall clock now. The candump
    // capture stamps with the same origin, so the two line up.
    let origin_unix_ns = crate::wall_clock::unix_now_ns().saturating_sub(clock.now_ns());
    let mut info = SessionInfo::starting_at(origin_unix_ns);
    for (k, v) in [
        ("gustrig_version", env!("CARGO_PKG_VERSION").to_string()),
        ("git_hash", crate::GIT_HASH.to_string()),
        (
            "host",
            std::fs::read_to_string("/proc/sys/kernel/hostname")
                .map(|h| h.trim().to_string())
                .unwrap_or_else(|_| "unknown".into()),
        ),
        (
            crate::MODEL_NUMERICS_KEY,
            gustrig_model::numerics_identity(),
        ),
        ("backend", spec.backend_name.clone()),
        ("clock", "real".to_string()),
        ("plan", plan.header.name.clone()),
        ("rig", cfg.rig.name.clone()),
        ("tick_period_ns", TICK_NS.to_string()),
        ("control_limits", serde_json::to_string(&spec.limits)?),
        (
            crate::PREDICTOR_TIME_KEY,
            crate::PREDICTOR_TIME_SYNC.to_string(),
        ),
    ] {
        info.entries.insert(k.to_string(), v);
    }
    for (k, v) in &spec.metadata {
        info.entries.insert(k.clone(), v.clone());
    }
    let (k, v) = crate::blocks::signal_channels_entry();
    info.entries.insert(k, v);
    let mut writer = SessionWriter::create(spec.out, &info)?;
    if let Some(tap) = spec.live_tap {
        writer = writer.with_tap(tap);
    }
    let (shell, feed) = Shell::start(ShellSpec {
        writer,
        log_capacity: 1 << 14,
        live_name: spec.live_name.clone(),
        candump: spec.candump.clone(),
        iface: spec.backend_name.clone(),
        origin_unix_ns,
        operator: operator_cmd.clone(),
        status_observer: spec.status_observer,
    })?;
    let h = feed.log.clone();
    attach_session_files(&h, spec.rig_text, spec.plan_text);

    // Predictor thread: consumes records, encodes the log records, runs the predictor and the
    // point results, and feeds the shell.
    let (ptx, prx) = sync_channel::<LoopItem>(1024);
    let mut predictor = predictor_for(cfg, plan)?;
    let segments = plan.segments.clone();
    let mut tracker = LiveTracker::new(plan);
    let clearance = LiveClearance::new(cfg, plan)?;
    let (vtx, vrx) = std::sync::mpsc::channel();
    // The clearance's analysis (identification, margin fit, model update: about a second of
    // CPU per step) runs on its own thread: on the predictor's it would stall the records
    // behind it, and a full queue is a logger failure.
    let (ctx, crx) = std::sync::mpsc::channel::<ClearanceTick>();
    let (otx, orx) = std::sync::mpsc::channel::<(u64, StepOutcome)>();
    let cthread = clearance
        .any()
        .then(|| {
            std::thread::Builder::new()
                .name("gustrig-clearance".into())
                .spawn(move || clearance_worker(clearance, crx, otx, vtx))
        })
        .transpose()
        .map_err(|e| SessionError::Thread(e.to_string()))?;
    let ctx = cthread.is_some().then_some(ctx);
    let want_capture = spec.candump.is_some();
    let pthread = std::thread::Builder::new()
        .name("gustrig-predictor".into())
        .spawn(move || {
            let mut results = Results::default();
            let mut packer = Packer::new();
            let mut blocks = Vec::with_capacity(4);
            let mut predictor_errors = 0u64;
            let mut steps = Vec::new();
            let mut last_time_ns = 0;
            for item in prx {
                let rec = item.rec;
                last_time_ns = item.now_ns;
                let events = log_batch(&item);
                if !events.is_empty() {
                    feed.log.try_log(LogItem::Batch(events));
                }
                if want_capture {
                    // candump's 6 fractional digits (can-utils reads no more), each received
                    // frame at its own arrival time so that latency after SYNC shows.
                    let us = |t: u64| t - t % 1000;
                    let rx = item.rx.iter().filter_map(|(t, f)| f.map(|f| (us(*t), f)));
                    let tx = item.tx.iter().flatten().map(|f| (us(item.now_ns), *f));
                    feed.capture(rx.chain(tx).collect());
                }
                // The tick's samples were taken when its SYNC went out (now_ns, logged as the
                // SYNC frame's time, so replay feeds the same).
                let pred = match predictor.on_tick_at(&rec, item.now_ns) {
                    Ok(p) => Some(p),
                    Err(e) => {
                        predictor_errors += 1;
                        if predictor_errors == 1 || predictor_errors.is_power_of_two() {
                            let text = format!(
                                "predictor failed at tick {} ({predictor_errors} so far): {e}",
                                rec.tick
                            );
                            feed.log.try_log(LogItem::Message {
                                topic: Topic::Event,
                                log_time_ns: item.now_ns,
                                data: crate::event_log::predictor_error_json(rec.tick, &text),
                            });
                            feed.event(ShellEvent {
                                tick: rec.tick,
                                text,
                                prompt: None,
                            });
                        }
                        None
                    }
                };
                // The clearance's worker gets the tick; the loop takes its verdict at
                // whichever tick it arrives (logged, so replay feeds the same).
                // Only recorded ticks and events concern it (samples, record start and end).
                if let Some(c) = ctx
                    .as_ref()
                    .filter(|_| rec.recording || item.event.is_some())
                {
                    let _ = c.send(ClearanceTick {
                        rec,
                        event: item.event,
                        gust_angle_rad: pred.as_ref().map(|p| p.gust_angle_rad),
                    });
                }
                while let Ok((tick, o)) = orx.try_recv() {
                    log_clearance_step(&feed, tick, item.now_ns, &o);
                    tracker.on_clearance(&o);
                    steps.push(o);
                }
                let status = tracker.on_tick(&rec, pred.as_ref());
                if rec.tick.is_multiple_of(8) || item.event.is_some() {
                    feed.status.send_replace(*status);
                }
                for e in shell_events(&item, &segments) {
                    feed.event(e);
                }
                // Each frame keeps its arrival time, to the microsecond as SocketCAN stamps
                // them: the host's nanoseconds past that are scheduling noise, and were a
                // tenth of the log. Replay feeds frames by tick, never by time.
                let rx = item
                    .rx
                    .iter()
                    .filter_map(|(t, f)| f.as_ref().map(|f| (*t - *t % 1000, f)));
                let tx = item.tx.iter().flatten().map(|f| (item.now_ns, f));
                packer.stamp(item.now_ns);
                packer.push(&rec, rx, tx, pred.as_ref(), &mut blocks);
                if !blocks.is_empty() {
                    feed.log
                        .try_log(LogItem::Batch(std::mem::take(&mut blocks)));
                }
                let Some(pred) = pred else {
                    continue;
                };
                results.on_tick(&rec, Some(&pred));
                if let Some(Event::SegmentFinished { segment }) = item.event {
                    let label = segments
                        .get(segment as usize)
                        .map(|s| s.label.clone())
                        .unwrap_or_default();
                    if let Some(r) = results.finish_segment(segment, &label)
                        && let Ok(data) = serde_json::to_vec(r)
                    {
                        feed.log.try_log(LogItem::Message {
                            topic: Topic::PointResult,
                            log_time_ns: item.now_ns,
                            data,
                        });
                    }
                }
            }
            packer.finish(&mut blocks);
            if !blocks.is_empty() {
                feed.log.try_log(LogItem::Batch(blocks));
            }
            // A step the loop ended before its analysis came back is still logged.
            drop(ctx);
            if let Some(t) = cthread {
                let _ = t.join();
            }
            for (tick, o) in orx.try_iter() {
                log_clearance_step(&feed, tick, last_time_ns, &o);
                steps.push(o);
            }
            (results, steps)
        })
        .map_err(|e| SessionError::Thread(e.to_string()))?;

    // After the helper threads exist, so that they keep the normal policy and any CPU.
    let knobs = crate::rt_knobs::apply(&spec.knobs);
    let mut entries = std::collections::BTreeMap::new();
    entries.insert("realtime_knobs_applied".to_string(), knobs.to_string());
    h.try_log(LogItem::Metadata {
        name: "realtime".into(),
        entries,
    });

    let mut controller = Controller::new(plan, spec.limits.clone());
    let mut frames: Vec<RawFrame> = Vec::with_capacity(256);
    let mut events = Vec::with_capacity(16);
    let mut late = Lateness::default();
    let mut predictions_dropped = 0u64;
    let mut arrivals = Arrivals::default();
    let cpu_start = thread_cpu_s();
    let loop_start_ns = clock.now_ns();
    let mut slot = 0u64; // deadline index on the 256 Hz grid
    let mut tick = 0u64;
    let mut overrun_pending = false;
    let mut trip = None;
    let mut stop_confirmed = true;
    let mut end = EndWatch::new((spec.rearm_window_s.max(0.0) * 256.0).round() as u64);
    let mut stop_sent = false;
    let max_ticks = ((plan.nominal_duration_s() + REALTIME_ALLOWANCE_S) * 256.0) as u64;
    loop {
        let deadline_ns = loop_start_ns + slot * TICK_NS;
        clock.sleep_until(deadline_ns);
        let now_ns = clock.now_ns();
        let lateness = now_ns.saturating_sub(deadline_ns);
        late.record(lateness);
        if lateness > TICK_NS {
            // Skip the whole periods we missed instead of bursting to catch up.
            let missed = lateness / TICK_NS;
            late.missed_periods += missed;
            late.overruns += 1;
            slot += missed;
            overrun_pending = true;
        }
        backend.advance_clock(now_ns);
        frames.clear();
        let mut rx = [(0u64, None); MAX_RX];
        let mut n_rx = 0;
        while n_rx < MAX_RX {
            let Ok(Some(f)) = backend.try_recv() else {
                break;
            };
            rx[n_rx] = (f.timestamp_ns, Some(f.frame));
            n_rx += 1;
            frames.push(f.frame);
        }
        arrivals.map(&mut rx[..n_rx], now_ns, backend.stamps_are_senders());
        events.clear();
        while let Some(e) = backend.poll_events() {
            events.push(e);
        }
        let shell_cmd = command_of(operator_cmd.swap(0, Ordering::Relaxed));
        let operator = if stop.load(Ordering::Relaxed) && !stop_sent {
            stop_sent = true;
            OperatorCommand::Abort
        } else if let Some(c) = shell_cmd {
            // Enter at the terminal answers what the run waits for: a prompt, or a re-arm.
            match (c, controller.state()) {
                (OperatorCommand::Resume, SupervisorState::Latched) => OperatorCommand::Rearm,
                _ => c,
            }
        } else {
            match controller.state() {
                SupervisorState::Safe if tick >= 128 && tick.is_multiple_of(64) => {
                    OperatorCommand::Start
                }
                _ => OperatorCommand::None,
            }
        };
        let logger_failed = h.failed() || predictions_dropped > 0;
        let verdict = vrx.try_recv().ok();
        let outputs = controller.step(&TickInputs {
            frames: &frames,
            bus_events: &events,
            operator,
            overrun: overrun_pending,
            logger_failed,
            clearance: verdict,
        });
        let overrun = overrun_pending;
        overrun_pending = false;
        for f in outputs.tx.iter().flatten() {
            // A send failure is the backend's state (bus-off, inactive): the supervisor sees
            // it through the bus events and the missing acknowledgements.
            let _ = backend.send(f);
        }
        let mut bus_events = [None; 4];
        for (slot, e) in bus_events.iter_mut().zip(&events) {
            *slot = Some(*e);
        }
        let item = LoopItem {
            rec: outputs.record,
            event: outputs.event,
            now_ns,
            rx,
            tx: outputs.tx,
            operator,
            bus_events,
            overrun,
            clearance: verdict,
        };
        match ptx.try_send(item) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                predictions_dropped += 1;
            }
        }
        match end.after_tick(&controller, operator) {
            Verdict::Continue => {}
            Verdict::Complete => break,
            Verdict::Tripped {
                reason,
                stop_confirmed: confirmed,
            } => {
                trip = Some(reason);
                stop_confirmed = confirmed;
                break;
            }
        }
        tick += 1;
        slot += 1;
        if tick > max_ticks + end.waited_ticks {
            return Err(SessionError::Incomplete {
                max_ticks,
                state: format!("{:?}", controller.state()).to_lowercase(),
                prearm: "none".into(),
            });
        }
    }
    let loop_wall_s = (clock.now_ns() - loop_start_ns) as f64 * 1e-9;
    if let (Some(a), Some(b)) = (cpu_start, thread_cpu_s()) {
        late.loop_cpu_percent = Some(100.0 * (b - a) / loop_wall_s.max(1e-9));
    }
    late.knobs = Some(knobs);
    drop(ptx);
    let (results, clearance) = pthread
        .join()
        .map_err(|_| SessionError::Thread("the predictor thread panicked".into()))?;
    drop(h);
    let log_error = log_outcome(shell.finish(), &trip)?;
    if predictions_dropped > 0 {
        eprintln!(
            "warning: {predictions_dropped} ticks could not be handed to the logger/predictor"
        );
    }
    Ok((
        Outcome {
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
        },
        late,
    ))
}

/// One controller per bus: before sending anything, listen for three of its heartbeat
/// periods (50 ms) for another controller's SYNC or heartbeat. Two controllers would both
/// command the drive, and the nodes answer both SYNC streams.
fn listen_before_talk(
    backend: &mut dyn CanBackend,
    clock: &mut dyn crate::loop_clock::LoopClock,
    bus: &str,
) -> Result<(), SessionError> {
    use gustrig_frames::id;
    let until = clock.now_ns() + 150_000_000;
    while clock.now_ns() < until {
        let now = clock.now_ns();
        backend.advance_clock(now);
        while let Ok(Some(f)) = backend.try_recv() {
            let fid = f.frame.id();
            if fid == id::SYNC || fid == id::HEARTBEAT_CONTROLLER {
                return Err(SessionError::BusTaken {
                    bus: bus.to_string(),
                    frame_id: fid,
                });
            }
        }
        clock.sleep_until(now + 2_000_000);
    }
    Ok(())
}

/// The tick's events, as one batch for the logger (its frames and record go into blocks).
/// Received frames' times on the loop's clock, never after the drain that took them and
/// never running backwards. A peer process stamps with its own clock (the iceoryx2 bus): the
/// offset to ours is estimated as the least (drain − stamp) seen so far, which converges on
/// the clock offset plus the shortest send-to-drain delay (microseconds on one machine), so
/// each frame keeps its own time and order.
#[derive(Debug, Default)]
struct Arrivals {
    sender_offset_ns: Option<i128>,
    last_ns: u64,
}

impl Arrivals {
    fn map(&mut self, rx: &mut [(u64, Option<RawFrame>)], now_ns: u64, senders_stamps: bool) {
        if senders_stamps {
            for (t, _) in rx.iter() {
                let d = i128::from(now_ns) - i128::from(*t);
                self.sender_offset_ns = Some(self.sender_offset_ns.map_or(d, |o| o.min(d)));
            }
        }
        for (t, _) in rx.iter_mut() {
            let on_ours = match self.sender_offset_ns {
                Some(o) if senders_stamps => {
                    u64::try_from((i128::from(*t) + o).max(0)).unwrap_or(now_ns)
                }
                _ => *t,
            };
            *t = on_ours.clamp(self.last_ns.min(now_ns), now_ns);
            self.last_ns = *t;
        }
    }
}

/// What the clearance's worker needs of one tick.
struct ClearanceTick {
    rec: gustrig_control::TickRecord,
    event: Option<Event>,
    gust_angle_rad: Option<f64>,
}

/// The clearance's thread: collects the recorded steps and analyses each as its record ends;
/// the outcome goes to the predictor thread (log, monitor) and the verdict to the loop.
fn clearance_worker(
    mut clearance: LiveClearance,
    ticks: std::sync::mpsc::Receiver<ClearanceTick>,
    outcomes: std::sync::mpsc::Sender<(u64, StepOutcome)>,
    verdicts: std::sync::mpsc::Sender<gustrig_control::ClearanceVerdict>,
) {
    for t in ticks {
        if let Some(o) = clearance.on_tick(&t.rec, t.event.as_ref(), t.gust_angle_rad) {
            let _ = verdicts.send(o.verdict);
            let _ = outcomes.send((t.rec.tick, o));
        }
    }
}

/// The `/clearance/step` message (with the tick the step's record ended at) and the
/// operator's line.
fn log_clearance_step(feed: &Feed, tick: u64, log_time_ns: u64, o: &StepOutcome) {
    if let Ok(data) = o.json(tick) {
        feed.log.try_log(LogItem::Message {
            topic: Topic::ClearanceStep,
            log_time_ns,
            data,
        });
    }
    feed.event(ShellEvent {
        tick,
        text: crate::clearance_live::summary(o),
        prompt: None,
    });
}

fn log_batch(item: &LoopItem) -> Vec<(Topic, u64, Vec<u8>)> {
    let rec = &item.rec;
    let mut batch = Vec::new();
    if item.overrun {
        batch.push((Topic::Event, item.now_ns, overrun_json(rec.tick)));
    }
    if item.operator != OperatorCommand::None {
        batch.push((
            Topic::Event,
            item.now_ns,
            operator_json(rec.tick, item.operator),
        ));
    }
    if let Some(v) = &item.clearance {
        batch.push((Topic::Event, item.now_ns, verdict_json(rec.tick, v)));
    }
    for e in item.bus_events.iter().flatten() {
        batch.push((Topic::Event, item.now_ns, bus_event_json(rec.tick, *e)));
    }
    if let Some(e) = item.event {
        let text = match e {
            Event::Tripped { trip: t } => Some(t.describe()),
            Event::PreArmRefused { reason } => Some(reason.describe()),
            _ => None,
        };
        if let Ok(d) = event_json(rec.tick, &e, text.as_deref()) {
            batch.push((Topic::Event, item.now_ns, d));
        }
    }
    batch
}

/// What the operator hears of one tick: its controller event and any operator command.
fn shell_events(
    item: &LoopItem,
    segments: &[gustrig_control::plan::Segment],
) -> impl Iterator<Item = ShellEvent> {
    let tick = item.rec.tick;
    let event = item.event.map(|e| {
        let mut prompt = None;
        let text = match e {
            Event::Tripped { trip } => format!("TRIP: {}", trip.describe()),
            // Estimates disagree: the operator decides, as at a prompt.
            Event::ClearanceAsk {
                segment,
                step,
                airspeed_mps,
            } => {
                let p = format!(
                    "flutter clearance step {step}: the measured and model flutter speeds \
                     disagree; resume to step to {airspeed_mps:.2} m/s, or abort"
                );
                let text = format!("PROMPT: {p}");
                prompt = Some((segment, p));
                text
            }
            Event::PromptWaiting { segment } => {
                let p = segments
                    .get(segment as usize)
                    .and_then(|s| s.prompt.clone())
                    .unwrap_or_default();
                let text = format!("PROMPT: {p}");
                prompt = Some((segment, p));
                text
            }
            other => other.describe(),
        };
        ShellEvent { tick, text, prompt }
    });
    let operator = (item.operator != OperatorCommand::None).then(|| ShellEvent {
        tick,
        text: format!(
            "operator: {}",
            format!("{:?}", item.operator).to_lowercase()
        ),
        prompt: None,
    });
    event.into_iter().chain(operator)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Option<RawFrame> {
        RawFrame::new(0x190, &[1]).ok()
    }

    #[test]
    fn a_peers_stamps_land_on_our_clock_in_order_and_never_after_the_drain() {
        let mut a = Arrivals::default();
        // The peer's clock runs 5 s ahead of ours; its frames were sent 300 and 100 µs
        // before our drain at 1 ms.
        let mut rx = [(5_000_700_000, frame()), (5_000_900_000, frame())];
        a.map(&mut rx, 1_000_000, true);
        assert_eq!((rx[0].0, rx[1].0), (800_000, 1_000_000));
        // Next tick, a frame sent 50 µs before the drain tightens the offset by 50 µs.
        let mut rx = [(5_004_856_250, frame())];
        a.map(&mut rx, 4_906_250, true);
        assert_eq!(rx[0].0, 4_906_250);
        let mut rx = [(5_008_000_000, frame())];
        a.map(&mut rx, 8_812_500, true);
        assert_eq!(rx[0].0, 8_812_500 - (8_812_500 - 8_000_000 - 50_000));
        // Own-clock stamps pass, but never after the drain nor before the last one.
        let mut rx = [
            (9_000_000, frame()),
            (8_000_000, frame()),
            (99_000_000, frame()),
        ];
        a.map(&mut rx, 12_718_750, false);
        assert_eq!(
            (rx[0].0, rx[1].0, rx[2].0),
            (9_000_000, 9_000_000, 12_718_750)
        );
    }
}
