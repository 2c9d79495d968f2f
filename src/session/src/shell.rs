//! The tokio shell around a real-clock run. Everything the run does besides the CAN backend
//! and the arithmetic — the MCAP logger's writes, live telemetry for `gustrig monitor`
//! (iceoryx2 status, events and operator requests), the candump capture and the operator's
//! terminal lines — runs as tasks on one current-thread runtime on a thread of its own.
//!
//! Nothing here is on the loop's path: the loop hands each tick to the predictor thread
//! through a preallocated ring, the predictor thread feeds the shell with `try_send` (a full
//! queue drops and counts, it never waits), and an operator command comes back to the loop
//! as one atomic byte. iceoryx2 ports are `!Send` and have no async API, so they live in a
//! `LocalSet` task on the shell's thread and are polled on a timer.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use gustrig_frames::RawFrame;
use gustrig_rig::can::candump::{LogRecord, write_record};
use gustrig_telemetry::{Logger, LoggerHandle, SessionWriter, Topic};
use tokio::io::AsyncWriteExt;
use tokio::sync::{mpsc, watch};

use crate::error::SessionError;
use crate::live::{LiveServer, LiveStatus, command_code, text_of};

type Counts = std::collections::BTreeMap<Topic, u64>;

/// Operator requests are looked for this often: well under a human's reaction time, and
/// about once per control tick.
const REQUEST_POLL: Duration = Duration::from_millis(4);

/// Sees the live status each time it changes (about 32 Hz), on the shell's runtime: the
/// binary's Foxglove server publishes it beside the file's channels.
pub struct StatusObserver(pub Box<dyn FnMut(&LiveStatus) + Send>);

impl std::fmt::Debug for StatusObserver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StatusObserver")
    }
}

#[derive(Debug)]
pub(crate) struct ShellSpec {
    pub writer: SessionWriter,
    pub log_capacity: usize,
    pub live_name: Option<String>,
    pub candump: Option<PathBuf>,
    /// The interface name candump lines carry.
    pub iface: String,
    /// The loop clock's zero on the Unix epoch (ns), as the session log's: candump stamps
    /// are it plus the loop's time, so capture and log line up.
    pub origin_unix_ns: u64,
    /// Where a monitor's request is handed to the loop (`live::command_code`).
    pub operator: Arc<AtomicU8>,
    pub status_observer: Option<StatusObserver>,
}

/// Something for the operator: published to monitors and, for prompts, printed.
#[derive(Debug, Clone)]
pub(crate) struct ShellEvent {
    pub tick: u64,
    pub text: String,
    /// The instruction of an operator prompt, printed on the run's terminal.
    pub prompt: Option<(u32, String)>,
}

/// What the predictor thread feeds the shell with. Every send is `try_send`: the shell is
/// never a reason for the run to wait.
#[derive(Debug)]
pub(crate) struct Feed {
    pub log: LoggerHandle,
    pub status: watch::Sender<LiveStatus>,
    events: mpsc::Sender<ShellEvent>,
    capture: Option<mpsc::Sender<Vec<(u64, RawFrame)>>>,
    capture_dropped: Arc<AtomicU64>,
}

impl Feed {
    pub fn event(&self, e: ShellEvent) {
        // Events are for people; a monitor that misses one still sees the status.
        let _ = self.events.try_send(e);
    }

    /// This tick's frames for the candump capture, stamped with the loop's time.
    pub fn capture(&self, frames: Vec<(u64, RawFrame)>) {
        if let Some(c) = &self.capture
            && c.try_send(frames).is_err()
        {
            self.capture_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

#[derive(Debug)]
pub(crate) struct Shell {
    thread: JoinHandle<Result<Counts, SessionError>>,
}

impl Shell {
    /// Starts the shell thread and waits until the live services and the capture are open,
    /// so that a refusal (another run under this name, an unwritable capture) comes before
    /// the loop starts.
    pub fn start(spec: ShellSpec) -> Result<(Shell, Feed), SessionError> {
        let (log, log_task) = Logger::task(spec.writer, spec.log_capacity);
        let (status, status_rx) = watch::channel(LiveStatus::default());
        let (events, events_rx) = mpsc::channel(1024);
        let (capture, capture_rx) = match spec.candump {
            Some(_) => {
                let (tx, rx) = mpsc::channel(4096);
                (Some(tx), Some(rx))
            }
            None => (None, None),
        };
        let capture_dropped = Arc::new(AtomicU64::new(0));
        let dropped = capture_dropped.clone();
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
        let thread = std::thread::Builder::new()
            .name("gustrig-shell".into())
            .spawn(move || {
                let rt = match tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                {
                    Ok(rt) => rt,
                    Err(e) => {
                        let e = SessionError::Thread(format!("the shell's runtime: {e}"));
                        let _ = ready_tx.send(Err(e));
                        return Ok(Counts::new());
                    }
                };
                let local = tokio::task::LocalSet::new();
                local.block_on(&rt, async move {
                    let opened = open(spec.live_name.as_deref(), spec.candump.as_deref()).await;
                    let (live, capture_file) = match opened {
                        Ok(x) => {
                            let _ = ready_tx.send(Ok(()));
                            x
                        }
                        Err(e) => {
                            let _ = ready_tx.send(Err(e));
                            return Ok(Counts::new());
                        }
                    };
                    let log = tokio::task::spawn_local(log_task);
                    let terminal = tokio::task::spawn_local(terminal(status_rx.clone()));
                    let observer = spec.status_observer.map(|mut o| {
                        let mut rx = status_rx.clone();
                        tokio::task::spawn_local(async move {
                            while rx.changed().await.is_ok() {
                                let s = *rx.borrow_and_update();
                                (o.0)(&s);
                            }
                        })
                    });
                    let operator = tokio::task::spawn_local(operator_side(
                        live,
                        status_rx,
                        events_rx,
                        spec.operator,
                    ));
                    let capture = match (capture_file, capture_rx) {
                        (Some((path, file)), Some(rx)) => Some(tokio::task::spawn_local(
                            capture_task(path, file, rx, spec.iface, spec.origin_unix_ns, dropped),
                        )),
                        _ => None,
                    };
                    let _ = terminal.await;
                    let _ = operator.await;
                    if let Some(o) = observer {
                        let _ = o.await;
                    }
                    if let Some(c) = capture {
                        let _ = c.await;
                    }
                    match log.await {
                        Ok(r) => r.map_err(SessionError::from),
                        Err(e) => Err(SessionError::Thread(format!("the logger task: {e}"))),
                    }
                })
            })
            .map_err(|e| SessionError::Thread(e.to_string()))?;
        let ready = ready_rx
            .recv()
            .unwrap_or_else(|_| Err(SessionError::Thread("the shell thread ended".into())));
        let feed = Feed {
            log,
            status,
            events,
            capture,
            capture_dropped,
        };
        if let Err(e) = ready {
            drop(feed);
            let _ = thread.join();
            return Err(e);
        }
        Ok((Shell { thread }, feed))
    }

    /// Waits for the shell to drain once every `Feed` and logger handle is dropped, and
    /// surfaces the logger's `finish()`.
    pub fn finish(self) -> Result<Counts, SessionError> {
        self.thread
            .join()
            .unwrap_or_else(|_| Err(SessionError::Thread("the shell thread panicked".into())))
    }
}

type Opened = (Option<LiveServer>, Option<(PathBuf, tokio::fs::File)>);

async fn open(live_name: Option<&str>, candump: Option<&Path>) -> Result<Opened, SessionError> {
    let live = live_name.map(LiveServer::open).transpose()?;
    let capture = match candump {
        Some(path) => {
            let file = tokio::fs::File::create(path)
                .await
                .map_err(|e| SessionError::PreArm {
                    path: path.display().to_string(),
                    what: format!("the candump capture cannot be created: {e}"),
                })?;
            Some((path.to_path_buf(), file))
        }
        None => None,
    };
    Ok((live, capture))
}

/// The monitors' side: status as it changes (the predictor thread updates it at 32 Hz and
/// on every event), events as they come, operator requests on a timer. Without live
/// telemetry it still drains the events, so the feed never fills.
async fn operator_side(
    live: Option<LiveServer>,
    mut status: watch::Receiver<LiveStatus>,
    mut events: mpsc::Receiver<ShellEvent>,
    pending: Arc<AtomicU8>,
) {
    let mut poll = tokio::time::interval(REQUEST_POLL);
    poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut status_open = true;
    loop {
        tokio::select! {
            changed = status.changed(), if status_open => {
                if changed.is_err() {
                    status_open = false;
                    continue;
                }
                if let Some(l) = &live {
                    l.publish_status(&status.borrow_and_update());
                }
            }
            e = events.recv() => {
                let Some(e) = e else { break };
                if let Some((segment, prompt)) = &e.prompt {
                    eprintln!(
                        "PROMPT (point {}): {prompt} -- press Enter here, or `gustrig monitor --send resume`",
                        segment + 1
                    );
                }
                if let Some(l) = &live {
                    l.publish_event(e.tick, &e.text);
                }
            }
            _ = poll.tick() => {
                let Some(l) = &live else { continue };
                let (tick, state) = {
                    let s = status.borrow();
                    (s.tick, text_of(&s.state))
                };
                if let Some(cmd) = l.poll_request(&state)
                    && let Some(code) = command_code(cmd)
                {
                    pending.store(code, Ordering::Relaxed);
                    l.publish_event(tick, &format!("monitor requested {cmd:?}"));
                }
            }
        }
    }
    if let Some(l) = &live {
        // The final state (Complete, Latched) for a monitor still attached.
        l.publish_status(&status.borrow());
    }
}

/// The operator's progress line on stderr: at each new point and every 10 s of rig time.
async fn terminal(mut status: watch::Receiver<LiveStatus>) {
    let mut progress = Progress::default();
    while status.changed().await.is_ok() {
        let s = *status.borrow_and_update();
        progress.show(&s);
    }
}

#[derive(Debug, Default)]
struct Progress {
    segment: Option<(u32, String)>,
    last_tick: u64,
}

impl Progress {
    fn show(&mut self, s: &LiveStatus) {
        let state = text_of(&s.state);
        if !matches!(state.as_str(), "Running" | "Holding") {
            return;
        }
        let key = (s.segment, text_of(&s.label));
        let new_point = self.segment.as_ref() != Some(&key);
        if !new_point && s.tick < self.last_tick + 2560 {
            return;
        }
        self.last_tick = s.tick;
        let eta = s.eta_s.max(0.0);
        eprintln!(
            "[{:7.1} s] point {}/{} {}: {:4.1} % of the plan, ETA {}:{:02}",
            s.time_ns as f64 * 1e-9,
            s.segment + 1,
            s.segments,
            key.1,
            100.0 * s.progress,
            (eta / 60.0) as u64,
            (eta % 60.0) as u64
        );
        self.segment = Some(key);
    }
}

/// candump capture of the bus beside the MCAP log. Stamps are wall-clock (as candump's): the
/// loop clock's zero on the epoch plus the loop's time the frame arrived or was sent.
async fn capture_task(
    path: PathBuf,
    file: tokio::fs::File,
    mut rx: mpsc::Receiver<Vec<(u64, RawFrame)>>,
    iface: String,
    origin_unix_ns: u64,
    dropped: Arc<AtomicU64>,
) {
    // To the microsecond: candump logs carry 6 fractional digits, the most can-utils reads.
    let epoch_ns = origin_unix_ns - origin_unix_ns % 1000;
    let mut out = tokio::io::BufWriter::new(file);
    let mut line = Vec::with_capacity(64 * 32);
    let mut error = None;
    while let Some(frames) = rx.recv().await {
        if error.is_some() {
            continue;
        }
        line.clear();
        for (t, frame) in frames {
            let record = LogRecord {
                timestamp_ns: epoch_ns + t,
                iface: iface.clone(),
                frame,
                direction: None,
            };
            if let Err(e) = write_record(&mut line, &record) {
                error = Some(e);
            }
        }
        if let Err(e) = out.write_all(&line).await {
            error = Some(e);
        }
    }
    let flushed = out.flush().await;
    let lost = dropped.load(Ordering::Relaxed);
    if let Some(e) = error.or(flushed.err()) {
        eprintln!(
            "warning: candump capture {} incomplete: {e}",
            path.display()
        );
    } else if lost > 0 {
        eprintln!(
            "warning: candump capture {} misses the frames of {lost} ticks (the capture fell behind)",
            path.display()
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::LiveClient;
    use gustrig_control::OperatorCommand;
    use gustrig_telemetry::{LogItem, SessionInfo};

    fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
        let t0 = std::time::Instant::now();
        while !done() {
            assert!(t0.elapsed() < Duration::from_secs(10), "never: {what}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The whole shell without a loop: log writes, status and events to a monitor, an
    /// operator request handed back as the loop's byte, the candump capture, a second run
    /// under the same name refused before it starts, and `finish` surfacing the counts.
    #[test]
    fn the_shell_serves_log_live_and_capture_and_drains_on_drop() {
        let dir = std::env::temp_dir().join(format!("gustrig-shell-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let name = format!("shell-test-{}", std::process::id());
        let operator = Arc::new(AtomicU8::new(0));
        let spec = |file: &str| ShellSpec {
            writer: SessionWriter::create(&dir.join(file), &SessionInfo::default())
                .expect("writer"),
            log_capacity: 16,
            live_name: Some(name.clone()),
            candump: Some(dir.join("bus.log")),
            iface: "vcan9".into(),
            origin_unix_ns: 0,
            operator: operator.clone(),
            status_observer: None,
        };
        let (shell, feed) = Shell::start(spec("a.mcap")).expect("shell");
        let second = Shell::start(spec("b.mcap"));
        assert!(
            matches!(second, Err(SessionError::Live { .. })),
            "a second run under the same name must be refused: {second:?}"
        );

        let client = LiveClient::attach(&name).expect("monitor attaches");
        let mut st = LiveStatus {
            tick: 7,
            ..LiveStatus::default()
        };
        st.set_state("Running");
        // A new subscriber is served on the next change: publish until it has one.
        let mut seen = None;
        wait_until("status reaches the monitor", || {
            st.tick += 1;
            feed.status.send_replace(st);
            seen = client.latest_status().expect("status");
            seen.is_some()
        });
        assert_eq!(text_of(&seen.expect("seen").state), "Running");

        feed.event(ShellEvent {
            tick: 9,
            text: "segment 1 finished".into(),
            prompt: None,
        });
        let mut texts = Vec::new();
        wait_until("event reaches the monitor", || {
            texts.extend(
                client
                    .events()
                    .expect("events")
                    .iter()
                    .map(|e| text_of(&e.text)),
            );
            texts.iter().any(|t| t == "segment 1 finished")
        });

        let reply = client
            .request(OperatorCommand::Pause, Duration::from_secs(10))
            .expect("reply");
        assert_eq!(reply.accepted, 1);
        assert_eq!(text_of(&reply.state), "Running");
        let pause = command_code(OperatorCommand::Pause);
        wait_until("the request reaches the loop's byte", || {
            Some(operator.load(Ordering::Relaxed)) == pause
        });

        let frame = RawFrame::new(0x190, &[1, 2, 3, 4]).expect("frame");
        feed.capture(vec![(1_000_000, frame)]);
        assert!(feed.log.try_log(LogItem::Message {
            topic: Topic::Event,
            log_time_ns: 5,
            data: b"{}".to_vec(),
        }));
        drop(feed);
        let counts = shell.finish().expect("finish");
        assert_eq!(counts.get(&Topic::Event), Some(&1));
        let dump = std::fs::read_to_string(dir.join("bus.log")).expect("capture");
        assert!(dump.contains("vcan9 190#01020304"), "{dump}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
