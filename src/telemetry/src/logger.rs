//! The logger: owns the `SessionWriter`, fed by a bounded queue. The real-time side never
//! blocks on it: a full queue drops the item and counts it (and a drop is a logger failure
//! for the supervisor). The virtual clock may wait instead, so CI loses nothing.
//!
//! One queue, two consumers: a thread of its own ([`Logger::spawn`], for the virtual clock
//! and tools), or a task on the real-clock run's tokio shell ([`Logger::task`]). Senders are
//! the same either way and never need a runtime: `try_send` works from any thread.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;

use tokio::sync::mpsc::error::TrySendError;
use tokio::sync::mpsc::{Receiver, Sender, channel};

use crate::schema::Topic;
use crate::writer::{SessionWriter, TelemetryError};

#[derive(Debug)]
pub enum LogItem {
    Message {
        topic: Topic,
        log_time_ns: u64,
        data: Vec<u8>,
    },
    Attachment {
        name: String,
        media_type: String,
        data: Vec<u8>,
    },
    /// A metadata record written during the run (outcomes known only once it started, such
    /// as the real-time knobs); readers merge every metadata record.
    Metadata {
        name: String,
        entries: std::collections::BTreeMap<String, String>,
    },
    /// Several messages in one queue slot: a tick's frames, record and prediction travel
    /// together, which cuts the queue's synchronisation cost per message.
    Batch(Vec<(Topic, u64, Vec<u8>)>),
}

#[derive(Debug, Clone)]
pub struct LoggerHandle {
    tx: Sender<LogItem>,
    dropped: Arc<AtomicU64>,
    failed: Arc<AtomicBool>,
}

impl LoggerHandle {
    /// Never blocks; false (and a counted drop) when the queue is full or the logger died.
    pub fn try_log(&self, item: LogItem) -> bool {
        match self.tx.try_send(item) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Closed(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Waits for room (virtual clock only; never from inside an async task).
    pub fn log_blocking(&self, item: LogItem) -> bool {
        if self.tx.blocking_send(item).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        true
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The writer reported an error: no record means no valid test.
    pub fn failed(&self) -> bool {
        self.failed.load(Ordering::Relaxed) || self.dropped() > 0
    }
}

#[derive(Debug)]
pub struct Logger {
    handle: LoggerHandle,
    thread: JoinHandle<Result<Counts, TelemetryError>>,
}

type Counts = std::collections::BTreeMap<Topic, u64>;

fn queue(capacity: usize) -> (LoggerHandle, Receiver<LogItem>) {
    let (tx, rx) = channel(capacity.max(1));
    let handle = LoggerHandle {
        tx,
        dropped: Arc::new(AtomicU64::new(0)),
        failed: Arc::new(AtomicBool::new(false)),
    };
    (handle, rx)
}

impl Logger {
    /// The logger on a thread of its own.
    pub fn spawn(writer: SessionWriter, capacity: usize) -> Result<Self, TelemetryError> {
        let (handle, mut rx) = queue(capacity);
        let failed = handle.failed.clone();
        let thread = std::thread::Builder::new()
            .name("gustrig-logger".into())
            .spawn(move || {
                let mut sink = Sink::new(writer, failed);
                while let Some(item) = rx.blocking_recv() {
                    sink.take(item);
                }
                sink.finish()
            })
            .map_err(|source| TelemetryError::Io {
                path: "logger thread".into(),
                source,
            })?;
        Ok(Self { handle, thread })
    }

    /// The logger as a task for an async shell: the future ends, with `finish()`'s result,
    /// once every handle is dropped. Chunk compression runs in the task, so a shell that
    /// must stay responsive gives it a runtime of its own or accepts millisecond pauses.
    pub fn task(
        writer: SessionWriter,
        capacity: usize,
    ) -> (
        LoggerHandle,
        impl Future<Output = Result<Counts, TelemetryError>>,
    ) {
        let (handle, mut rx) = queue(capacity);
        let failed = handle.failed.clone();
        let fut = async move {
            let mut sink = Sink::new(writer, failed);
            while let Some(item) = rx.recv().await {
                sink.take(item);
            }
            sink.finish()
        };
        (handle, fut)
    }

    pub fn handle(&self) -> LoggerHandle {
        self.handle.clone()
    }

    /// Closes the queue, waits for the thread and surfaces `finish()`'s result.
    pub fn finish(self) -> Result<Counts, TelemetryError> {
        let Logger { handle, thread } = self;
        drop(handle);
        thread.join().unwrap_or_else(|_| {
            Err(TelemetryError::Format {
                path: "logger thread".into(),
                message: "the logger thread panicked".into(),
            })
        })
    }
}

/// The writer and the first error it reported; after an error the rest is discarded (the
/// writer refuses further writes) and `finish` returns that error.
struct Sink {
    w: SessionWriter,
    failed: Arc<AtomicBool>,
    first_error: Option<TelemetryError>,
}

impl Sink {
    fn new(w: SessionWriter, failed: Arc<AtomicBool>) -> Self {
        Self {
            w,
            failed,
            first_error: None,
        }
    }

    fn take(&mut self, item: LogItem) {
        if self.first_error.is_some() {
            return;
        }
        let w = &mut self.w;
        let r = match item {
            LogItem::Message {
                topic,
                log_time_ns,
                data,
            } => w.write(topic, log_time_ns, &data),
            LogItem::Attachment {
                name,
                media_type,
                data,
            } => w.attach(&name, &media_type, &data),
            LogItem::Metadata { name, entries } => w.metadata(&name, entries),
            LogItem::Batch(items) => items
                .into_iter()
                .try_for_each(|(topic, t, data)| w.write(topic, t, &data)),
        };
        if let Err(e) = r {
            self.failed.store(true, Ordering::Relaxed);
            self.first_error = Some(e);
        }
    }

    fn finish(self) -> Result<Counts, TelemetryError> {
        match self.first_error {
            Some(e) => Err(e),
            None => self.w.finish(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::writer::SessionInfo;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("gustrig-logger-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        dir.join(name)
    }

    fn items() -> Vec<LogItem> {
        (0..600u64)
            .map(|k| {
                LogItem::Batch(vec![(
                    Topic::Tick,
                    k * 3_906_250,
                    format!("{{\"tick\":{k}}}").into_bytes(),
                )])
            })
            .collect()
    }

    /// The thread and the task are two consumers of one queue: the same items make the same
    /// file, byte for byte.
    #[test]
    fn thread_and_task_write_the_same_file() {
        let (a, b) = (scratch("thread.mcap"), scratch("task.mcap"));
        let info = SessionInfo::default();
        let logger = Logger::spawn(SessionWriter::create(&a, &info).expect("a"), 4).expect("spawn");
        let h = logger.handle();
        for item in items() {
            assert!(h.log_blocking(item));
        }
        drop(h);
        let counts = logger.finish().expect("thread finish");
        assert_eq!(counts.get(&Topic::Tick), Some(&600));

        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .expect("runtime");
        let (h, task) = Logger::task(SessionWriter::create(&b, &info).expect("b"), 1024);
        for item in items() {
            assert!(h.try_log(item), "room for all 600 before the task runs");
        }
        drop(h);
        assert_eq!(rt.block_on(task).expect("task finish"), counts);
        let (fa, fb) = (std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"));
        assert!(
            fa == fb,
            "files differ ({} vs {} bytes)",
            fa.len(),
            fb.len()
        );
    }

    /// A full queue never blocks the sender: the item is dropped, counted, and the handle
    /// reports a failure (no record means no valid test).
    #[test]
    fn a_full_queue_drops_counts_and_fails_without_blocking() {
        let path = scratch("full.mcap");
        let (h, task) = Logger::task(
            SessionWriter::create(&path, &SessionInfo::default()).expect("writer"),
            2,
        );
        let mut items = items().into_iter();
        for item in items.by_ref().take(2) {
            assert!(h.try_log(item));
        }
        assert!(!h.failed());
        assert!(!h.try_log(items.next().expect("third")));
        assert_eq!(h.dropped(), 1);
        assert!(h.failed());
        drop(h);
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .expect("runtime");
        let counts = rt.block_on(task).expect("what was queued is written");
        assert_eq!(counts.get(&Topic::Tick), Some(&2));
    }

    /// A device that takes no bytes fails at `create`, before a logger exists, with the
    /// path and the OS's reason: a run never starts on a log it cannot write.
    #[test]
    fn a_full_device_is_refused_at_create_with_its_path() {
        let full = std::path::Path::new("/dev/full");
        if !full.exists() {
            return;
        }
        let e = SessionWriter::create(full, &SessionInfo::default()).expect_err("refused");
        let text = e.to_string();
        assert!(
            text.contains("/dev/full") && text.contains("No space"),
            "{text}"
        );
    }
}
