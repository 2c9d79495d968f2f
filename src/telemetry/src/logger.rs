//! The logger thread: owns the `SessionWriter`, fed by a bounded queue. The real-time side
//! never blocks on it: a full queue drops the item and counts it (and a drop is a logger
//! failure for the supervisor). The virtual clock may wait instead, so CI loses nothing.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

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
    tx: SyncSender<LogItem>,
    dropped: Arc<AtomicU64>,
    failed: Arc<AtomicBool>,
}

impl LoggerHandle {
    /// Never blocks; false (and a counted drop) when the queue is full or the logger died.
    pub fn try_log(&self, item: LogItem) -> bool {
        match self.tx.try_send(item) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Waits for room (virtual clock only).
    pub fn log_blocking(&self, item: LogItem) -> bool {
        if self.tx.send(item).is_err() {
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
    thread: JoinHandle<Result<std::collections::BTreeMap<Topic, u64>, TelemetryError>>,
}

impl Logger {
    pub fn spawn(writer: SessionWriter, capacity: usize) -> Result<Self, TelemetryError> {
        let (tx, rx) = sync_channel(capacity.max(1));
        let failed = Arc::new(AtomicBool::new(false));
        let f2 = failed.clone();
        let thread = std::thread::Builder::new()
            .name("gustrig-logger".into())
            .spawn(move || run(writer, rx, f2))
            .map_err(|source| TelemetryError::Io {
                path: "logger thread".into(),
                source,
            })?;
        Ok(Self {
            handle: LoggerHandle {
                tx,
                dropped: Arc::new(AtomicU64::new(0)),
                failed,
            },
            thread,
        })
    }

    pub fn handle(&self) -> LoggerHandle {
        self.handle.clone()
    }

    /// Closes the queue, waits for the thread and surfaces `finish()`'s result.
    pub fn finish(self) -> Result<std::collections::BTreeMap<Topic, u64>, TelemetryError> {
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

fn run(
    mut w: SessionWriter,
    rx: Receiver<LogItem>,
    failed: Arc<AtomicBool>,
) -> Result<std::collections::BTreeMap<Topic, u64>, TelemetryError> {
    let mut first_error = None;
    for item in rx {
        if first_error.is_some() {
            continue;
        }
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
            failed.store(true, Ordering::Relaxed);
            first_error = Some(e);
        }
    }
    if let Some(e) = first_error {
        return Err(e);
    }
    w.finish()
}
