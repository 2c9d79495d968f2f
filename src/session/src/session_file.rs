//! Reading a session whatever schema version wrote it: v3 block messages are unpacked into
//! the per-tick messages v2 logged (blocks.rs), so replay and reports see one form. A block
//! is told from a JSON message by its first byte (`{` for JSON; a protobuf field tag for a
//! block), so mixed or recovered files read too.

use std::collections::BTreeMap;
use std::path::Path;

use gustrig_control::TickRecord;
use gustrig_telemetry::{
    Block, BlockError, MessageRef, SessionMessages, TelemetryError, Topic, read_messages,
    visit_messages,
};
use thiserror::Error;

use crate::blocks::{
    BLOCK_TICKS, StoredPrediction, frames_message, unpack_frames, unpack_prediction_values,
    unpack_ticks,
};

#[derive(Debug, Error)]
pub enum ReadError {
    #[error(transparent)]
    Telemetry(#[from] TelemetryError),
    #[error("{path}: {topic} message at {log_time_ns} ns: {source}")]
    Block {
        path: String,
        topic: String,
        log_time_ns: u64,
        source: BlockError,
    },
}

fn is_block(data: &[u8]) -> bool {
    data.first().is_some_and(|&b| b != b'{')
}

/// One per-tick item for a typed visitor: what a block holds, without the detour through
/// JSON; anything else (events, results, per-tick JSON of any version) as logged.
#[derive(Debug, Clone, Copy)]
pub enum SessionItem<'a> {
    Message(MessageRef<'a>),
    Tick(&'a TickRecord),
    Prediction(&'a StoredPrediction),
}

/// Unpacks one message into per-tick ones; holds the last blocks' tick records, which the
/// prediction blocks (logged after their tick block) need for their residuals.
#[derive(Debug, Default)]
pub struct Unpacker {
    ticks: BTreeMap<u64, Vec<TickRecord>>,
    origin_ns: u64,
}

impl Unpacker {
    /// An unpacker for a session whose log times start at `origin_ns` on the Unix epoch
    /// (`log_time_origin_of` its metadata; 0 before v4): a block's per-tick messages are
    /// logged at the origin plus their tick's time, as a run logs any other message.
    pub fn with_origin(origin_ns: u64) -> Self {
        Self {
            ticks: BTreeMap::new(),
            origin_ns,
        }
    }

    /// Calls `emit(log_time_ns, data)` for each per-tick message `m` stands for (itself when
    /// it is not a block).
    pub fn unpack(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        data: &[u8],
        emit: &mut dyn FnMut(u64, &[u8]),
    ) -> Result<(), BlockError> {
        let mut failed = None;
        let origin = self.origin_ns;
        self.unpack_items(topic, log_time_ns, data, &mut |item| {
            let json = match item {
                SessionItem::Message(m) => return emit(m.log_time_ns, m.data),
                SessionItem::Tick(r) => serde_json::to_vec(r)
                    .map(|j| (origin.saturating_add(r.time_ns), j))
                    .map_err(|e| BlockError::Column {
                        column: "tick".into(),
                        what: e.to_string(),
                    }),
                SessionItem::Prediction(p) => {
                    p.json().map(|j| (origin.saturating_add(p.time_ns), j))
                }
            };
            match json {
                Ok((t, j)) => emit(t, &j),
                Err(e) => failed = Some(e),
            }
        })?;
        failed.map_or(Ok(()), Err)
    }

    /// As [`Unpacker::unpack`], handing block contents over typed.
    pub fn unpack_items(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        data: &[u8],
        emit: &mut dyn FnMut(SessionItem<'_>),
    ) -> Result<(), BlockError> {
        let t = Topic::ALL
            .into_iter()
            .find(|t| t.is_block() && t.name() == topic);
        let (Some(t), true) = (t, is_block(data)) else {
            emit(SessionItem::Message(MessageRef {
                topic,
                log_time_ns,
                data,
            }));
            return Ok(());
        };
        let b = Block::decode(data)?;
        match t {
            Topic::Tick => {
                let recs = unpack_ticks(&b)?;
                for r in &recs {
                    emit(SessionItem::Tick(r));
                }
                self.ticks.insert(b.first_tick, recs);
                // Predictions trail their ticks by one block at most; keep a few.
                let keep_from = b.first_tick.saturating_sub(8 * BLOCK_TICKS);
                self.ticks = self.ticks.split_off(&keep_from);
            }
            Topic::Prediction => {
                let recs = self.ticks.get(&b.first_tick).map_or(&[][..], Vec::as_slice);
                for p in &unpack_prediction_values(&b, recs)? {
                    emit(SessionItem::Prediction(p));
                }
            }
            _ => {
                for (tick, frames) in unpack_frames(&b)? {
                    let data = frames_message(&frames);
                    emit(SessionItem::Message(MessageRef {
                        topic,
                        log_time_ns: self
                            .origin_ns
                            .saturating_add(tick.wrapping_mul(gustrig_control::TICK_NS)),
                        data: &data,
                    }));
                }
            }
        }
        Ok(())
    }
}

/// A whole session in memory, grouped by topic, blocks unpacked.
pub fn read_session(path: &Path) -> Result<SessionMessages, ReadError> {
    let mut s = read_messages(path)?;
    unpack_session(&mut s, &path.display().to_string())?;
    Ok(s)
}

/// As [`read_session`] without the topics derived for viewing (`/controller/signals`,
/// `/controller/log`): what replay and re-analysis read.
pub fn read_session_records(path: &Path) -> Result<SessionMessages, ReadError> {
    let viewing = [Topic::Signals.name(), Topic::Log.name()];
    let mut s = gustrig_telemetry::read_messages_where(path, &|t| !viewing.contains(&t))?;
    unpack_session(&mut s, &path.display().to_string())?;
    Ok(s)
}

/// Unpacks the blocks of a session read with `read_messages` (`name` labels errors).
pub fn unpack_session(s: &mut SessionMessages, name: &str) -> Result<(), ReadError> {
    let mut u = Unpacker::with_origin(gustrig_telemetry::log_time_origin_of(&s.metadata));
    let mut take = |t: Topic| s.topics.remove(t.name()).unwrap_or_default();
    let (rx, tx, ticks, preds) = (
        take(Topic::CanRx),
        take(Topic::CanTx),
        take(Topic::Tick),
        take(Topic::Prediction),
    );
    // Tick and prediction blocks in log-time order, a tick block before the prediction
    // block of its second (as the file has them), so the unpacker's window of tick records
    // is all a prediction block needs, however long the session.
    let mut order: Vec<(u64, u8, Topic, usize)> = Vec::with_capacity(ticks.len() + preds.len());
    order.extend(
        ticks
            .iter()
            .enumerate()
            .map(|(i, m)| (m.0, 0, Topic::Tick, i)),
    );
    order.extend(
        preds
            .iter()
            .enumerate()
            .map(|(i, m)| (m.0, 1, Topic::Prediction, i)),
    );
    order.sort_by_key(|&(lt, rank, _, i)| (lt, rank, i));
    let mut out: BTreeMap<Topic, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut unpack = |u: &mut Unpacker, t: Topic, (lt, data): &(u64, Vec<u8>)| {
        let sink = out.entry(t).or_default();
        u.unpack(t.name(), *lt, data, &mut |lt, d| {
            sink.push((lt, d.to_vec()))
        })
        .map_err(|source| ReadError::Block {
            path: name.to_owned(),
            topic: t.name().to_owned(),
            log_time_ns: *lt,
            source,
        })
    };
    for (_, _, t, i) in order {
        let m = if t == Topic::Tick {
            &ticks[i]
        } else {
            &preds[i]
        };
        unpack(&mut u, t, m)?;
    }
    for (t, msgs) in [(Topic::CanRx, &rx), (Topic::CanTx, &tx)] {
        for m in msgs {
            unpack(&mut u, t, m)?;
        }
    }
    for (t, msgs) in out {
        s.topics.insert(t.name().to_owned(), msgs);
    }
    Ok(())
}

/// Calls `visit` for every per-tick item on `topics` of a complete session: block contents
/// typed as they are unpacked (no JSON detour; blocks of other topics are not even decoded),
/// any other message as logged. `progress(done, total)` gets the bytes scanned; returns the
/// session metadata. Predictions need their tick blocks: asking for `Prediction` unpacks
/// `Tick` too.
pub fn visit_session_items(
    path: &Path,
    topics: &[Topic],
    visit: &mut dyn FnMut(SessionItem<'_>),
    progress: &mut dyn FnMut(u64, u64),
) -> Result<BTreeMap<String, String>, ReadError> {
    let wanted: Vec<&str> = topics.iter().map(|t| t.name()).collect();
    let needed = |topic: &str| {
        wanted.contains(&topic)
            || (topic == Topic::Tick.name() && wanted.contains(&Topic::Prediction.name()))
    };
    let mut u = Unpacker::default();
    let mut failed: Option<ReadError> = None;
    let name = path.display().to_string();
    let metadata = visit_messages(
        path,
        &mut |m| {
            if failed.is_some() || !needed(m.topic) {
                return;
            }
            let topic = m.topic;
            let deliver = wanted.contains(&topic);
            let r = u.unpack_items(topic, m.log_time_ns, m.data, &mut |item| {
                if deliver {
                    visit(item)
                }
            });
            if let Err(source) = r {
                failed = Some(ReadError::Block {
                    path: name.clone(),
                    topic: topic.to_owned(),
                    log_time_ns: m.log_time_ns,
                    source,
                });
            }
        },
        progress,
    )?;
    match failed {
        Some(e) => Err(e),
        None => Ok(metadata),
    }
}
