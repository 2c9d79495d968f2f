//! MCAP session writer.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use thiserror::Error;

use crate::live_tap::{LiveChannel, LiveTap};
use crate::schema::{SESSION_SCHEMA_VERSION, Topic};

#[derive(Debug, Error)]
pub enum TelemetryError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: MCAP: {}", with_causes(source))]
    Mcap {
        path: String,
        #[source]
        source: mcap::McapError,
    },
    #[error("{path}: the writer failed earlier and refuses further writes")]
    Failed { path: String },
    #[error("{path}: {message}")]
    Format { path: String, message: String },
    #[error("{path}: not an MCAP file (bad magic)")]
    NotMcap { path: String },
    #[error("{path}: damaged or incomplete session ({message}); try `gustrig recover`")]
    Damaged { path: String, message: String },
    #[error("{path}: nothing could be recovered ({message})")]
    NothingRecovered { path: String, message: String },
}

/// An error and its causes on one line: mcap's I/O error says only "I/O error from writing",
/// and the operator needs the OS's reason (a full disk, a vanished mount).
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cause = c.source();
    }
    s
}

/// Session metadata written into the file (so it is self-describing years later).
#[derive(Debug, Clone, Default)]
pub struct SessionInfo {
    pub entries: BTreeMap<String, String>,
    /// The session's start on the Unix epoch (ns): `write` takes session time and logs it
    /// plus this, and the metadata records it. None: times are logged as given (tools that
    /// copy a session's messages, keeping its metadata).
    pub log_time_origin_unix_ns: Option<u64>,
}

impl SessionInfo {
    /// A session whose log times are session time plus `origin_unix_ns`.
    pub fn starting_at(origin_unix_ns: u64) -> Self {
        Self {
            entries: BTreeMap::new(),
            log_time_origin_unix_ns: Some(origin_unix_ns),
        }
    }
}

pub struct SessionWriter {
    path: String,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: BTreeMap<Topic, u16>,
    sequence: u32,
    counts: BTreeMap<Topic, u64>,
    last_flush_ns: u64,
    failed: bool,
    origin_ns: u64,
    /// Every channel as declared, for a live tap attached later.
    declared: Vec<LiveChannel>,
    tap: Option<Box<dyn LiveTap>>,
}

impl std::fmt::Debug for SessionWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionWriter")
            .field("path", &self.path)
            .field("counts", &self.counts)
            .field("failed", &self.failed)
            .finish()
    }
}

/// Closed chunks survive a crash; one per second of log time bounds the loss to about 1 s.
/// The chunk closes after a prediction block, the last of a second's four blocks, so that a
/// second's blocks share a chunk; any message two seconds on closes one too.
const FLUSH_EVERY_NS: u64 = 1_000_000_000;

impl SessionWriter {
    /// A session in this build's layout: the tick-rate topics as one block per second.
    pub fn create(path: &Path, info: &SessionInfo) -> Result<Self, TelemetryError> {
        Self::create_with(path, info, true)
    }

    /// A session with every topic as a JSON message per tick (the records a block unpacks
    /// to): some six times larger, but each value plottable over time in Foxglove or
    /// Lichtblick. `gustrig mcap unpack` writes these; readers take both.
    pub fn create_per_tick(path: &Path, info: &SessionInfo) -> Result<Self, TelemetryError> {
        Self::create_with(path, info, false)
    }

    fn create_with(path: &Path, info: &SessionInfo, blocks: bool) -> Result<Self, TelemetryError> {
        let p = path.display().to_string();
        let file = File::create(path).map_err(|source| TelemetryError::Io {
            path: p.clone(),
            source,
        })?;
        let mcap_err = |source| TelemetryError::Mcap {
            path: p.clone(),
            source,
        };
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Level 9 takes some 1.5 % off the default's size for a few percent more logger
            // CPU (higher levels gain nothing on these columns).
            .compression_level(9)
            .chunk_size(Some(1 << 20))
            .emit_message_indexes(false)
            .profile("gustrig")
            .library(concat!("gustrig/", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let mut channels = BTreeMap::new();
        let descriptor = crate::columns::descriptor_set();
        let signal_channels: Vec<&str> = info
            .entries
            .get(crate::schema::SIGNAL_CHANNELS_KEY)
            .map(|c| c.split(',').filter(|n| !n.is_empty()).collect())
            .unwrap_or_default();
        let mut declared = Vec::with_capacity(Topic::ALL.len());
        for t in Topic::ALL {
            let (schema_name, schema_encoding, schema_data, encoding) = if t == Topic::Signals {
                let d = crate::signals::descriptor_set(&signal_channels);
                (t.schema_name(), "protobuf", d, "protobuf")
            } else if blocks && t.is_block() {
                (
                    crate::columns::BLOCK_SCHEMA_NAME,
                    "protobuf",
                    descriptor.clone(),
                    "protobuf",
                )
            } else {
                (
                    t.schema_name(),
                    "jsonschema",
                    t.schema().as_bytes().to_vec(),
                    "json",
                )
            };
            let sid = w
                .add_schema(schema_name, schema_encoding, &schema_data)
                .map_err(mcap_err)?;
            let cid = w
                .add_channel(sid, t.name(), encoding, &BTreeMap::new())
                .map_err(mcap_err)?;
            channels.insert(t, cid);
            declared.push(LiveChannel {
                topic: t,
                message_encoding: encoding,
                schema_name: schema_name.to_string(),
                schema_encoding,
                schema_data,
            });
        }
        let mut meta = info.entries.clone();
        meta.insert(
            "session_schema_version".into(),
            SESSION_SCHEMA_VERSION.to_string(),
        );
        if let Some(o) = info.log_time_origin_unix_ns {
            meta.insert(crate::schema::LOG_TIME_ORIGIN_KEY.into(), o.to_string());
        }
        meta.insert(
            "session_layout".into(),
            if blocks { "blocks" } else { "per-tick" }.into(),
        );
        w.write_metadata(&mcap::records::Metadata {
            name: "session".into(),
            metadata: meta,
        })
        .map_err(mcap_err)?;
        Ok(Self {
            path: p,
            writer: Some(w),
            channels,
            sequence: 0,
            counts: BTreeMap::new(),
            last_flush_ns: 0,
            failed: false,
            origin_ns: info.log_time_origin_unix_ns.unwrap_or(0),
            declared,
            tap: None,
        })
    }

    /// Also hands every channel, and from now on every message written, to `tap`.
    pub fn with_tap(mut self, mut tap: Box<dyn LiveTap>) -> Self {
        for c in &self.declared {
            tap.advertise(c);
        }
        self.tap = Some(tap);
        self
    }

    fn fail<E>(&mut self, e: E) -> TelemetryError
    where
        E: Into<mcap::McapError>,
    {
        self.failed = true;
        TelemetryError::Mcap {
            path: self.path.clone(),
            source: e.into(),
        }
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, TelemetryError> {
        if self.failed {
            return Err(TelemetryError::Failed {
                path: self.path.clone(),
            });
        }
        self.writer.as_mut().ok_or_else(|| TelemetryError::Failed {
            path: self.path.clone(),
        })
    }

    /// Writes one message at `session_time_ns` (logged plus the origin); flushes (closes the
    /// chunk) once per second, after the second's prediction block. An event is followed by
    /// its `/controller/log` line; copying tools leave the input's log lines out, since these
    /// are derived again.
    pub fn write(
        &mut self,
        topic: Topic,
        session_time_ns: u64,
        data: &[u8],
    ) -> Result<(), TelemetryError> {
        let stamp = self.origin_ns.saturating_add(session_time_ns);
        let channel_id = self.channels[&topic];
        let sequence = self.sequence;
        let res = self.writer()?.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence,
                log_time: stamp,
                publish_time: stamp,
            },
            data,
        );
        if let Err(e) = res {
            return Err(self.fail(e));
        }
        self.sequence = self.sequence.wrapping_add(1);
        *self.counts.entry(topic).or_default() += 1;
        if let Some(tap) = self.tap.as_mut() {
            tap.publish(topic, stamp, data);
        }
        if topic == Topic::Event
            && let Some(log) = crate::foxglove_log::from_event(stamp, data)
        {
            self.write(Topic::Log, session_time_ns, &log)?;
        }
        let due = session_time_ns >= self.last_flush_ns + FLUSH_EVERY_NS;
        if (due && topic == Topic::Prediction)
            || session_time_ns >= self.last_flush_ns + 2 * FLUSH_EVERY_NS
        {
            self.last_flush_ns = session_time_ns;
            self.flush()?;
        }
        Ok(())
    }

    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        data: &[u8],
    ) -> Result<(), TelemetryError> {
        let res = self.writer()?.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: name.into(),
            media_type: media_type.into(),
            data: std::borrow::Cow::Borrowed(data),
        });
        res.map_err(|e| self.fail(e))
    }

    pub fn metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), TelemetryError> {
        let r = self.writer()?.write_metadata(&mcap::records::Metadata {
            name: name.to_owned(),
            metadata,
        });
        r.map_err(|e| self.fail(e))
    }

    pub fn flush(&mut self) -> Result<(), TelemetryError> {
        let res = self.writer()?.flush();
        res.map_err(|e| self.fail(e))
    }

    pub fn counts(&self) -> &BTreeMap<Topic, u64> {
        &self.counts
    }

    /// Writes the summary and index. Must be called: dropping the writer would swallow the
    /// final error.
    pub fn finish(mut self) -> Result<BTreeMap<Topic, u64>, TelemetryError> {
        let mut w = self.writer.take().ok_or_else(|| TelemetryError::Failed {
            path: self.path.clone(),
        })?;
        if self.failed {
            return Err(TelemetryError::Failed { path: self.path });
        }
        w.finish().map_err(|source| TelemetryError::Mcap {
            path: self.path.clone(),
            source,
        })?;
        let inner = w.into_inner();
        inner.into_inner().map_err(|e| TelemetryError::Io {
            path: self.path.clone(),
            source: e.into_error(),
        })?;
        Ok(self.counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    type Seen = Arc<Mutex<(Vec<LiveChannel>, Vec<(Topic, u64, Vec<u8>)>)>>;

    #[derive(Debug)]
    struct Recording(Seen);

    impl LiveTap for Recording {
        fn advertise(&mut self, channel: &LiveChannel) {
            if let Ok(mut s) = self.0.lock() {
                s.0.push(channel.clone());
            }
        }
        fn publish(&mut self, topic: Topic, log_time_unix_ns: u64, data: &[u8]) {
            if let Ok(mut s) = self.0.lock() {
                s.1.push((topic, log_time_unix_ns, data.to_vec()));
            }
        }
    }

    #[test]
    fn a_tap_sees_every_channel_and_every_message_as_written() {
        let path = std::env::temp_dir().join(format!("gustrig-tap-{}.mcap", std::process::id()));
        let seen: Seen = Arc::default();
        let mut w = SessionWriter::create(&path, &SessionInfo::starting_at(1_000))
            .expect("writer")
            .with_tap(Box::new(Recording(seen.clone())));
        let event = br#"{"tick":3,"event":"plan_complete"}"#;
        w.write(Topic::Event, 500, event).expect("event");
        w.write(Topic::PointResult, 600, b"{}").expect("point");
        let counts = w.finish().expect("finish");
        let (channels, messages) = &*seen.lock().expect("lock");
        assert_eq!(channels.len(), Topic::ALL.len());
        let signals = channels
            .iter()
            .find(|c| c.topic == Topic::Signals)
            .expect("signals channel");
        assert_eq!(
            (signals.message_encoding, signals.schema_encoding),
            ("protobuf", "protobuf")
        );
        // The event, its derived Log line, the point: the file's order and log times.
        let order: Vec<(Topic, u64)> = messages.iter().map(|m| (m.0, m.1)).collect();
        assert_eq!(
            order,
            [
                (Topic::Event, 1_500),
                (Topic::Log, 1_500),
                (Topic::PointResult, 1_600)
            ]
        );
        assert_eq!(messages[0].2, event);
        assert_eq!(counts.values().sum::<u64>(), 3);
        let _ = std::fs::remove_file(&path);
    }
}
