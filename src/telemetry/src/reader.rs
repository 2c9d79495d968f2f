//! Reading sessions: channel summary (`gustrig mcap info`) and message iteration, tolerant of
//! files whose writer died (a linear read over the closed chunks).

use std::collections::BTreeMap;
use std::path::Path;

use crate::writer::TelemetryError;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ChannelInfo {
    pub topic: String,
    pub schema: String,
    pub message_encoding: String,
    pub messages: u64,
    pub first_log_time_ns: u64,
    pub last_log_time_ns: u64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SessionSummary {
    pub channels: Vec<ChannelInfo>,
    pub messages: u64,
    pub attachments: Vec<String>,
    pub metadata: BTreeMap<String, String>,
}

/// Reads every message (linear scan), so it also works on files without a summary section.
pub fn read_summary(path: &Path) -> Result<SessionSummary, TelemetryError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| TelemetryError::Io {
        path: p.clone(),
        source,
    })?;
    let mut chans: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let stream = mcap::MessageStream::new(&bytes).map_err(|source| TelemetryError::Mcap {
        path: p.clone(),
        source,
    })?;
    let mut total = 0;
    for m in stream {
        let m = m.map_err(|source| TelemetryError::Mcap {
            path: p.clone(),
            source,
        })?;
        total += 1;
        let e = chans.entry(m.channel.id).or_insert_with(|| ChannelInfo {
            topic: m.channel.topic.clone(),
            schema: m
                .channel
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            message_encoding: m.channel.message_encoding.clone(),
            messages: 0,
            first_log_time_ns: m.log_time,
            last_log_time_ns: m.log_time,
        });
        e.messages += 1;
        e.first_log_time_ns = e.first_log_time_ns.min(m.log_time);
        e.last_log_time_ns = e.last_log_time_ns.max(m.log_time);
    }
    let mut attachments = Vec::new();
    let mut metadata = BTreeMap::new();
    if let Ok(Some(summary)) = mcap::Summary::read(&bytes) {
        for a in &summary.attachment_indexes {
            attachments.push(a.name.clone());
        }
        for mi in &summary.metadata_indexes {
            if let Ok(md) = mcap::read::metadata(&bytes, mi) {
                metadata.extend(md.metadata);
            }
        }
    }
    Ok(SessionSummary {
        channels: chans.into_values().collect(),
        messages: total,
        attachments,
        metadata,
    })
}
