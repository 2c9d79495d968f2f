//! Message iteration for readers (reports, replay): a visitor over every message of a
//! finished session, with byte progress for long files.

use std::collections::BTreeMap;
use std::path::Path;

use crate::scan::{self, Item, UnknownChannels};
use crate::writer::TelemetryError;

/// One message as handed to a visitor.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    pub topic: &'a str,
    pub log_time_ns: u64,
    pub data: &'a [u8],
}

/// Everything in a session, grouped by topic, in file order (log time order for our writer).
#[derive(Debug, Clone, Default)]
pub struct SessionMessages {
    pub topics: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
    pub attachments: Vec<(String, Vec<u8>)>,
    /// Each attachment's media type as recorded, by name.
    pub attachment_media_types: BTreeMap<String, String>,
    pub metadata: BTreeMap<String, String>,
}

impl SessionMessages {
    pub fn topic(&self, name: &str) -> &[(u64, Vec<u8>)] {
        self.topics.get(name).map(Vec::as_slice).unwrap_or(&[])
    }

    /// The media type an attachment was recorded with, so that a rewritten file keeps it
    /// (application/octet-stream when none was recorded).
    pub fn media_type_of(&self, attachment: &str) -> &str {
        self.attachment_media_types
            .get(attachment)
            .map(String::as_str)
            .filter(|m| !m.is_empty())
            .unwrap_or("application/octet-stream")
    }
}

fn read_file(path: &Path) -> Result<Vec<u8>, TelemetryError> {
    std::fs::read(path).map_err(|source| TelemetryError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// Calls `visit` for every message of a complete session and `progress(done, total)` with the
/// bytes scanned. A truncated or damaged file is an error (after the intact part was visited)
/// so that a report never silently describes half a session.
pub fn visit_messages(
    path: &Path,
    visit: &mut dyn FnMut(MessageRef<'_>),
    progress: &mut dyn FnMut(u64, u64),
) -> Result<BTreeMap<String, String>, TelemetryError> {
    visit_all(path, visit, &mut |_, _, _| {}, progress)
}

fn visit_all(
    path: &Path,
    visit: &mut dyn FnMut(MessageRef<'_>),
    attachment: &mut dyn FnMut(String, String, Vec<u8>),
    progress: &mut dyn FnMut(u64, u64),
) -> Result<BTreeMap<String, String>, TelemetryError> {
    let bytes = read_file(path)?;
    visit_bytes(
        &bytes,
        &path.display().to_string(),
        visit,
        attachment,
        progress,
    )
}

fn visit_bytes(
    bytes: &[u8],
    name: &str,
    visit: &mut dyn FnMut(MessageRef<'_>),
    attachment: &mut dyn FnMut(String, String, Vec<u8>),
    progress: &mut dyn FnMut(u64, u64),
) -> Result<BTreeMap<String, String>, TelemetryError> {
    let p = name.to_string();
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut metadata = BTreeMap::new();
    let mut unknown = UnknownChannels::default();
    let st = scan::scan(
        bytes,
        &mut |item| match item {
            Item::Channel(c) => {
                topics.entry(c.id).or_insert(c.topic);
            }
            Item::Message {
                header,
                data,
                record_at,
            } => match topics.get(&header.channel_id) {
                Some(topic) => visit(MessageRef {
                    topic,
                    log_time_ns: header.log_time,
                    data: &data,
                }),
                None => unknown.note(header.channel_id, record_at),
            },
            Item::Metadata(m) => metadata.extend(m.metadata),
            Item::Attachment { header, data } => {
                attachment(header.name, header.media_type, data.into_owned())
            }
            _ => {}
        },
        progress,
    )
    .map_err(|_| TelemetryError::NotMcap { path: p.clone() })?;
    if let Some(message) = st.damage(&unknown) {
        return Err(TelemetryError::Damaged { path: p, message });
    }
    Ok(metadata)
}

/// Reads a whole complete session into memory, grouped by topic.
pub fn read_messages(path: &Path) -> Result<SessionMessages, TelemetryError> {
    let bytes = read_file(path)?;
    read_messages_bytes(&bytes, &path.display().to_string())
}

/// As [`read_messages`], keeping only the topics `keep` accepts (the others are still
/// scanned and checked, not stored): replay has no use for the per-tick plotting topic.
pub fn read_messages_where(
    path: &Path,
    keep: &dyn Fn(&str) -> bool,
) -> Result<SessionMessages, TelemetryError> {
    let bytes = read_file(path)?;
    read_bytes_where(&bytes, &path.display().to_string(), keep)
}

/// The in-memory core of [`read_messages`]: `name` labels errors.
pub fn read_messages_bytes(bytes: &[u8], name: &str) -> Result<SessionMessages, TelemetryError> {
    read_bytes_where(bytes, name, &|_| true)
}

fn read_bytes_where(
    bytes: &[u8],
    name: &str,
    keep: &dyn Fn(&str) -> bool,
) -> Result<SessionMessages, TelemetryError> {
    let mut topics: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut attachments = Vec::new();
    let mut attachment_media_types = BTreeMap::new();
    let metadata = visit_bytes(
        bytes,
        name,
        &mut |m| {
            if keep(m.topic) {
                topics
                    .entry(m.topic.to_string())
                    .or_default()
                    .push((m.log_time_ns, m.data.to_vec()));
            }
        },
        &mut |name, media_type, data| {
            attachment_media_types.insert(name.clone(), media_type);
            attachments.push((name, data));
        },
        &mut |_, _| {},
    )?;
    Ok(SessionMessages {
        topics,
        attachments,
        attachment_media_types,
        metadata,
    })
}
