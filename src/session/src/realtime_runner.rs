//! The real-clock runner: the same control step paced at 256 Hz on absolute deadlines against
//! any CAN backend (the iceoryx2 virtual bus to a `gustrig sim-rig` process, or SocketCAN).
//! The loop thread owns only the backend: the predictor runs in its own thread behind a
//! bounded queue, and the logger behind another; both are fed with `try_send`, so the loop
//! never waits for them. Overruns are counted and whole missed periods skipped, never burst.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{TrySendError, sync_channel};
use std::time::{Duration, Instant};

use gustrig_config::RigConfig;
use gustrig_frames::RawFrame;
use gustrig_rig::can::CanBackend;
use gustrig_rig::control::{
    ControlLimits, Controller, Event, OperatorCommand, SupervisorState, TICK_NS, TestPlan,
    TickInputs, TickRecord,
};
use gustrig_telemetry::{LogItem, Logger, SessionInfo, SessionWriter, Topic};

use crate::error::SessionError;
use crate::results::Results;
use crate::virtual_runner::{Outcome, attach_session_files, frame_json, predictor_for};

#[derive(Debug)]
pub struct RealtimeSpec<'a> {
    pub limits: ControlLimits,
    pub out: &'a Path,
    pub rig_text: Vec<u8>,
    pub plan_text: Vec<u8>,
    pub backend_name: String,
    /// Extra session metadata (real-time knobs requested and their outcome).
    pub metadata: Vec<(String, String)>,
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
    tx: [Option<RawFrame>; 4],
    /// Replay feeds these back: the operator command and the bus events of this tick.
    operator: OperatorCommand,
    bus_events: [Option<gustrig_rig::BusEvent>; 4],
    overrun: bool,
}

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
/// (Ctrl-C: an operator abort that stops the excitation, never a kill).
pub fn run_realtime(
    cfg: &RigConfig,
    plan: &TestPlan,
    spec: RealtimeSpec<'_>,
    backend: &mut dyn CanBackend,
    stop: &AtomicBool,
) -> Result<(Outcome, Lateness), SessionError> {
    let wall = Instant::now();
    let mut info = SessionInfo::default();
    for (k, v) in [
        ("gustrig_version", env!("CARGO_PKG_VERSION").to_string()),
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
    ] {
        info.entries.insert(k.to_string(), v);
    }
    for (k, v) in &spec.metadata {
        info.entries.insert(k.clone(), v.clone());
    }
    let logger = Logger::spawn(SessionWriter::create(spec.out, &info)?, 1 << 14)?;
    let h = logger.handle();
    attach_session_files(&h, spec.rig_text, spec.plan_text);

    // Predictor thread: consumes records, logs predictions, accumulates the point results.
    let (ptx, prx) = sync_channel::<LoopItem>(1024);
    let mut predictor = predictor_for(cfg, plan)?;
    let ph = h.clone();
    let segments = plan.segments.clone();
    let pthread = std::thread::Builder::new()
        .name("gustrig-predictor".into())
        .spawn(move || {
            let mut results = Results::default();
            for item in prx {
                let (rec, ev) = (item.rec, item.event);
                let mut batch = Vec::with_capacity(12);
                for (t, f) in &item.rx {
                    if let Some(f) = f {
                        // log_time is the tick that consumed the frame (replay feeds it to
                        // that tick); the payload keeps the arrival time.
                        batch.push((Topic::CanRx, rec.time_ns, frame_json(*t, f)));
                    }
                }
                for f in item.tx.iter().flatten() {
                    batch.push((Topic::CanTx, item.now_ns, frame_json(item.now_ns, f)));
                }
                if let Ok(d) = serde_json::to_vec(&rec) {
                    batch.push((Topic::Tick, rec.time_ns, d));
                }
                if item.overrun {
                    let v = serde_json::json!({"tick": rec.tick, "overrun": true});
                    batch.push((Topic::Event, rec.time_ns, v.to_string().into_bytes()));
                }
                if item.operator != OperatorCommand::None {
                    let v = serde_json::json!({"tick": rec.tick, "operator": format!("{:?}", item.operator)});
                    batch.push((Topic::Event, rec.time_ns, v.to_string().into_bytes()));
                }
                for e in item.bus_events.iter().flatten() {
                    let v = serde_json::json!({"tick": rec.tick, "bus_event": format!("{e:?}")});
                    batch.push((Topic::Event, rec.time_ns, v.to_string().into_bytes()));
                }
                if let Some(e) = ev
                    && let Ok(mut v) = serde_json::to_value(e)
                {
                    if let Some(o) = v.as_object_mut() {
                        o.insert("tick".into(), serde_json::json!(rec.tick));
                        if let Event::Tripped { trip: t } = e {
                            o.insert("text".into(), serde_json::json!(t.describe()));
                        }
                    }
                    if let Ok(d) = serde_json::to_vec(&v) {
                        batch.push((Topic::Event, rec.time_ns, d));
                    }
                }
                ph.try_log(LogItem::Batch(batch));
                let Ok(pred) = predictor.on_tick(&rec) else {
                    continue;
                };
                if let Ok(data) = serde_json::to_vec(&pred) {
                    ph.try_log(LogItem::Message {
                        topic: Topic::Prediction,
                        log_time_ns: rec.time_ns,
                        data,
                    });
                }
                results.on_tick(&rec, Some(&pred));
                if let Some(Event::SegmentFinished { segment }) = ev {
                    let label = segments
                        .get(segment as usize)
                        .map(|s| s.label.clone())
                        .unwrap_or_default();
                    if let Some(r) = results.finish_segment(segment, &label)
                        && let Ok(data) = serde_json::to_vec(r)
                    {
                        ph.try_log(LogItem::Message {
                            topic: Topic::PointResult,
                            log_time_ns: rec.time_ns,
                            data,
                        });
                    }
                }
            }
            results
        })
        .map_err(|e| SessionError::Thread(e.to_string()))?;

    let mut controller = Controller::new(plan, spec.limits.clone());
    let mut frames: Vec<RawFrame> = Vec::with_capacity(256);
    let mut events = Vec::with_capacity(16);
    let mut late = Lateness::default();
    let mut predictions_dropped = 0u64;
    let period = Duration::from_nanos(TICK_NS);
    let cpu_start = thread_cpu_s();
    let start = Instant::now();
    let mut slot = 0u64; // deadline index on the 256 Hz grid
    let mut tick = 0u64;
    let mut overrun_pending = false;
    let mut trip = None;
    let mut stop_sent = false;
    let max_ticks = ((plan.nominal_duration_s() + 300.0) * 256.0) as u64;
    loop {
        let deadline = start + period * u32::try_from(slot).unwrap_or(u32::MAX);
        let now = Instant::now();
        if now < deadline {
            std::thread::sleep(deadline - now);
        }
        let woke = Instant::now();
        let lateness = woke.saturating_duration_since(deadline);
        late.record(lateness.as_nanos() as u64);
        if lateness > period {
            // Skip the whole periods we missed instead of bursting to catch up.
            let missed = (lateness.as_nanos() / period.as_nanos()) as u64;
            late.missed_periods += missed;
            late.overruns += 1;
            slot += missed;
            overrun_pending = true;
        }
        let now_ns = woke.duration_since(start).as_nanos() as u64;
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
        events.clear();
        while let Some(e) = backend.poll_events() {
            events.push(e);
        }
        let operator = if stop.load(Ordering::Relaxed) && !stop_sent {
            stop_sent = true;
            OperatorCommand::Abort
        } else {
            match controller.state() {
                SupervisorState::Safe if tick >= 128 && tick.is_multiple_of(64) => {
                    OperatorCommand::Start
                }
                _ => OperatorCommand::None,
            }
        };
        let logger_failed = h.failed() || predictions_dropped > 0;
        let outputs = controller.step(&TickInputs {
            frames: &frames,
            bus_events: &events,
            operator,
            overrun: overrun_pending,
            logger_failed,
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
        };
        match ptx.try_send(item) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                predictions_dropped += 1;
            }
        }
        match controller.state() {
            SupervisorState::Complete => break,
            SupervisorState::Latched => {
                trip = controller.trip().map(|t| t.describe());
                break;
            }
            _ => {}
        }
        tick += 1;
        slot += 1;
        if tick > max_ticks {
            return Err(SessionError::Incomplete {
                max_ticks,
                state: format!("{:?}", controller.state()),
                prearm: String::new(),
            });
        }
    }
    let loop_wall_s = start.elapsed().as_secs_f64();
    if let (Some(a), Some(b)) = (cpu_start, thread_cpu_s()) {
        late.loop_cpu_percent = Some(100.0 * (b - a) / loop_wall_s.max(1e-9));
    }
    drop(ptx);
    let results = pthread
        .join()
        .map_err(|_| SessionError::Thread("the predictor thread panicked".into()))?;
    drop(h);
    logger.finish()?;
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
        },
        late,
    ))
}
