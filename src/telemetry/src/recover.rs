//! Recovery of sessions whose writer died: no summary, no index, maybe a torn last chunk.
//! Every intact schema, channel, message, attachment and metadata record is rewritten into a
//! fresh, finished MCAP that indexed readers (and `gustrig mcap info`) accept.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use crate::scan::{self, Item};
use crate::writer::TelemetryError;

#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct RecoverReport {
    pub messages_recovered: u64,
    /// From the sizes of damaged chunks and unreadable bytes; exact only when it is 0 and
    /// `complete` holds.
    pub messages_lost_estimate: u64,
    pub chunks_recovered: u64,
    pub chunks_damaged: u64,
    pub attachments_recovered: u64,
    pub metadata_recovered: u64,
    /// The input had its data-end record: the writer finished (damage may still be inside).
    pub complete: bool,
    /// The input's data section CRC did not match: records may be missing even if no chunk
    /// was found damaged (a corrupted opcode or length hides a record from the scan).
    pub data_crc_mismatch: bool,
    /// Where the damage was, for the operator.
    pub notes: Vec<String>,
}

impl RecoverReport {
    /// Whether anything is known or suspected to be missing from the output.
    pub fn lossy(&self) -> bool {
        !self.complete
            || self.messages_lost_estimate > 0
            || self.chunks_damaged > 0
            || self.data_crc_mismatch
    }
}

/// Rewrites what can be read from `input` into `output`. Fails without leaving an output
/// behind when `input` is not an MCAP or yields no message at all.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, TelemetryError> {
    let inp = input.display().to_string();
    let out = output.display().to_string();
    // Whole-file read: the scan hands out slices of it without copying.
    let bytes = std::fs::read(input).map_err(|source| TelemetryError::Io {
        path: inp.clone(),
        source,
    })?;
    // Written beside the output and renamed at the end, so a failed recovery never leaves a
    // file that looks like a good session.
    let mut partial = output.as_os_str().to_owned();
    partial.push(".partial");
    let partial = std::path::PathBuf::from(partial);
    let io_err = |path: &str| {
        let path = path.to_string();
        move |source| TelemetryError::Io { path, source }
    };
    let file = File::create(&partial).map_err(io_err(&out))?;
    let result = recover_bytes(&bytes, &inp, &out, BufWriter::new(file)).and_then(|(r, w)| {
        let file = w.into_inner().map_err(|e| TelemetryError::Io {
            path: out.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(io_err(&out))?;
        std::fs::rename(&partial, output).map_err(io_err(&out))?;
        Ok(r)
    });
    if result.is_err() {
        // Best effort: the error being returned matters more than a leftover temp file.
        let _ = std::fs::remove_file(&partial);
    }
    result
}

/// The in-memory core of [`recover`]: `input` is the damaged file's bytes, `in_name` and
/// `out_name` label errors. Returns the report and the writer's sink.
pub fn recover_bytes<W: Write + Seek>(
    input: &[u8],
    in_name: &str,
    out_name: &str,
    sink: W,
) -> Result<(RecoverReport, W), TelemetryError> {
    let mcap_err = |source| TelemetryError::Mcap {
        path: out_name.to_string(),
        source,
    };
    // The header comes first in the file, but the writer wants its profile up front.
    let profile = header_profile(input).unwrap_or_default();
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        // Compression worker threads per recovery cost more than they save at session sizes.
        .compression_threads(0)
        .profile(profile)
        .library(concat!("gustrig/", env!("CARGO_PKG_VERSION")))
        .create(sink)
        .map_err(mcap_err)?;
    let mut rw = Rewriter::default();
    let st =
        scan::scan(input, &mut |item| rw.item(&mut w, item), &mut |_, _| {}).map_err(|_| {
            TelemetryError::NotMcap {
                path: in_name.to_string(),
            }
        })?;
    if let Some(e) = rw.error.take() {
        return Err(mcap_err(e));
    }
    if rw.messages == 0 {
        let mut why = st.notes.clone();
        if why.is_empty() {
            why.push("no messages".into());
        }
        return Err(TelemetryError::NothingRecovered {
            path: in_name.to_string(),
            message: why.join("; "),
        });
    }
    w.finish().map_err(mcap_err)?;
    let sink = w.into_inner();

    let mut notes = st.notes.clone();
    if rw.orphans > 0 {
        notes.push(format!(
            "{} message(s) dropped: their channel record was lost",
            rw.orphans
        ));
    }
    let report = RecoverReport {
        messages_recovered: rw.messages,
        messages_lost_estimate: st.lost_estimate() + rw.orphans,
        chunks_recovered: st.chunks_ok,
        chunks_damaged: st.chunks_damaged,
        attachments_recovered: rw.attachments,
        metadata_recovered: rw.metadata,
        complete: st.complete,
        data_crc_mismatch: st.data_crc_mismatch,
        notes,
    };
    Ok((report, sink))
}

/// The profile from the header record, which directly follows the magic.
fn header_profile(input: &[u8]) -> Option<String> {
    let op = *input.get(8)?;
    // Only a header record is parsed: mcap's parser slices other records (attachments)
    // without checking their lengths, and this is the one parse the scan does not guard.
    if op != mcap::records::op::HEADER {
        return None;
    }
    let len = usize::try_from(u64::from_le_bytes(input.get(9..17)?.try_into().ok()?)).ok()?;
    let body = input.get(17..17usize.checked_add(len)?)?;
    match mcap::parse_record(op, body).ok()? {
        mcap::records::Record::Header(h) => Some(h.profile),
        _ => None,
    }
}

/// Maps the input's schema and channel ids onto the output writer's and copies records.
#[derive(Default)]
struct Rewriter {
    schemas: BTreeMap<u16, u16>,
    channels: BTreeMap<u16, u16>,
    messages: u64,
    orphans: u64,
    attachments: u64,
    metadata: u64,
    /// First write error; later records are skipped once the output is broken.
    error: Option<mcap::McapError>,
}

impl Rewriter {
    fn item<W: Write + Seek>(&mut self, w: &mut mcap::Writer<W>, item: Item<'_>) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.copy(w, item) {
            self.error = Some(e);
        }
    }

    fn copy<W: Write + Seek>(
        &mut self,
        w: &mut mcap::Writer<W>,
        item: Item<'_>,
    ) -> Result<(), mcap::McapError> {
        match item {
            Item::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                // Chunks repeat schema and channel records; the first copy wins.
                if id != 0 && !self.schemas.contains_key(&id) {
                    let new = w.add_schema(&name, &encoding, &data)?;
                    self.schemas.insert(id, new);
                }
            }
            Item::Channel(c) => {
                if !self.channels.contains_key(&c.id) {
                    // A channel whose schema record was lost keeps its messages, schemaless.
                    let schema = self.schemas.get(&c.schema_id).copied().unwrap_or(0);
                    let new = w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)?;
                    self.channels.insert(c.id, new);
                }
            }
            Item::Message { header, data, .. } => match self.channels.get(&header.channel_id) {
                Some(&channel_id) => {
                    w.write_to_known_channel(
                        &mcap::records::MessageHeader {
                            channel_id,
                            ..header
                        },
                        &data,
                    )?;
                    self.messages += 1;
                }
                None => self.orphans += 1,
            },
            Item::Attachment { header, data } => {
                w.attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })?;
                self.attachments += 1;
            }
            Item::Metadata(m) => {
                w.write_metadata(&m)?;
                self.metadata += 1;
            }
        }
        Ok(())
    }
}
