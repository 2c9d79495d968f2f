//! Session summary (`gustrig mcap info`): channels with their schemas, message counts and time
//! ranges, attachments and metadata, from one linear pass of the tolerant scan. It trusts no
//! size field (so a corrupted file is an error, never a huge allocation or a panic) and needs
//! no summary section, but it refuses a damaged file rather than summarising part of it.

use std::collections::BTreeMap;
use std::path::Path;

use crate::scan::{self, Item, UnknownChannels};
use crate::writer::TelemetryError;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    /// Empty for a schemaless channel.
    pub schema: String,
    pub schema_encoding: String,
    pub schema_bytes: u64,
    pub message_encoding: String,
    pub messages: u64,
    /// None while the channel has no message.
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SessionSummary {
    pub file_bytes: u64,
    /// From the session metadata; None for a file this crate did not write.
    pub session_schema_version: Option<u32>,
    /// Every channel the file defines, by id, including those without messages.
    pub channels: Vec<ChannelInfo>,
    pub messages: u64,
    pub attachments: Vec<String>,
    pub metadata: BTreeMap<String, String>,
}

/// Reads the whole file; see [`read_summary_bytes`].
pub fn read_summary(path: &Path) -> Result<SessionSummary, TelemetryError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| TelemetryError::Io {
        path: p.clone(),
        source,
    })?;
    read_summary_bytes(&bytes, &p)
}

/// One attachment's bytes (None when the file has no attachment of that name), through the
/// summary's attachment index when the file has one, so a report needs the rig file of an
/// hour-long session without decompressing its chunks; a file without a summary (recovered,
/// cut off) is walked instead.
pub fn read_attachment(path: &Path, name: &str) -> Result<Option<Vec<u8>>, TelemetryError> {
    Ok(read_attachments(path, &[name])?.pop().flatten())
}

/// Several attachments from one read of the file, in the order of `names`.
pub fn read_attachments(
    path: &Path,
    names: &[&str],
) -> Result<Vec<Option<Vec<u8>>>, TelemetryError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| TelemetryError::Io {
        path: p.clone(),
        source,
    })?;
    if let Ok(Some(summary)) = mcap::Summary::read(&bytes)
        && !summary.attachment_indexes.is_empty()
    {
        return names
            .iter()
            .map(
                |name| match summary.attachment_indexes.iter().find(|a| a.name == *name) {
                    Some(index) => mcap::read::attachment(&bytes, index)
                        .map(|a| Some(a.data.into_owned()))
                        .map_err(|source| TelemetryError::Mcap {
                            path: p.clone(),
                            source,
                        }),
                    None => Ok(None),
                },
            )
            .collect();
    }
    let mut found: Vec<Option<Vec<u8>>> = vec![None; names.len()];
    scan::scan(
        &bytes,
        &mut |item| {
            if let Item::Attachment { header, data } = item
                && let Some(i) = names.iter().position(|n| *n == header.name)
                && found[i].is_none()
            {
                found[i] = Some(data.into_owned());
            }
        },
        &mut |_, _| {},
    )
    .map_err(|_| TelemetryError::NotMcap { path: p })?;
    Ok(found)
}

struct SchemaInfo {
    name: String,
    encoding: String,
    bytes: u64,
}

/// The in-memory core of [`read_summary`]: `name` labels errors. A file that is cut off or
/// damaged anywhere in its data section is [`TelemetryError::Damaged`], naming where.
pub fn read_summary_bytes(bytes: &[u8], name: &str) -> Result<SessionSummary, TelemetryError> {
    let mut schemas: BTreeMap<u16, SchemaInfo> = BTreeMap::new();
    let mut chans: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut attachments = Vec::new();
    let mut metadata = BTreeMap::new();
    let mut total = 0u64;
    let mut unknown = UnknownChannels::default();
    let st = scan::scan(
        bytes,
        &mut |item| match item {
            Item::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                schemas.entry(id).or_insert(SchemaInfo {
                    name,
                    encoding,
                    bytes: data.len() as u64,
                });
            }
            Item::Channel(c) => {
                // Chunks repeat channel records; the first one defines the channel.
                chans.entry(c.id).or_insert_with(|| {
                    let s = schemas.get(&c.schema_id);
                    ChannelInfo {
                        id: c.id,
                        topic: c.topic,
                        schema: s.map(|s| s.name.clone()).unwrap_or_default(),
                        schema_encoding: s.map(|s| s.encoding.clone()).unwrap_or_default(),
                        schema_bytes: s.map_or(0, |s| s.bytes),
                        message_encoding: c.message_encoding,
                        messages: 0,
                        first_log_time_ns: None,
                        last_log_time_ns: None,
                    }
                });
            }
            Item::Message {
                header, record_at, ..
            } => match chans.get_mut(&header.channel_id) {
                Some(c) => {
                    total += 1;
                    c.messages += 1;
                    let t = header.log_time;
                    c.first_log_time_ns = Some(c.first_log_time_ns.map_or(t, |f| f.min(t)));
                    c.last_log_time_ns = Some(c.last_log_time_ns.map_or(t, |l| l.max(t)));
                }
                None => unknown.note(header.channel_id, record_at),
            },
            Item::Attachment { header, .. } => attachments.push(header.name),
            Item::Metadata(m) => metadata.extend(m.metadata),
        },
        &mut |_, _| {},
    )
    .map_err(|_| TelemetryError::NotMcap {
        path: name.to_string(),
    })?;
    if let Some(message) = st.damage(&unknown) {
        return Err(TelemetryError::Damaged {
            path: name.to_string(),
            message,
        });
    }
    let session_schema_version = metadata
        .get("session_schema_version")
        .and_then(|v| v.parse().ok());
    Ok(SessionSummary {
        file_bytes: bytes.len() as u64,
        session_schema_version,
        channels: chans.into_values().collect(),
        messages: total,
        attachments,
        metadata,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::writer::{SessionInfo, SessionWriter};

    #[test]
    fn one_attachment_is_read_through_the_index_or_the_walk() {
        let path = std::env::temp_dir().join(format!("gustrig-att-{}.mcap", std::process::id()));
        let mut w = SessionWriter::create(&path, &SessionInfo::default()).expect("writer");
        w.attach("rig.toml", "application/toml", b"[rig]\n")
            .expect("attach");
        w.attach("plan.toml", "application/toml", b"[plan]\n")
            .expect("attach");
        w.finish().expect("finish");
        assert_eq!(
            read_attachment(&path, "plan.toml").expect("read"),
            Some(b"[plan]\n".to_vec())
        );
        assert_eq!(read_attachment(&path, "dbc").expect("read"), None);
        // Without its summary (a file cut off after the attachments) the walk finds it.
        let bytes = std::fs::read(&path).expect("bytes");
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("has one");
        assert!(!summary.attachment_indexes.is_empty());
        let cut = path.with_extension("cut.mcap");
        let end = summary
            .attachment_indexes
            .iter()
            .map(|a| a.offset + a.length)
            .max()
            .expect("end") as usize;
        std::fs::write(&cut, &bytes[..end]).expect("cut");
        assert_eq!(
            read_attachment(&cut, "rig.toml").expect("walked"),
            Some(b"[rig]\n".to_vec())
        );
        let _ = std::fs::remove_file(&path);
        let _ = std::fs::remove_file(&cut);
    }
}
