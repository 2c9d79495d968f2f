//! A tolerant linear scan of an MCAP data section: the shared core of message reading and
//! recovery.
//!
//! We frame records ourselves instead of using `mcap::sans_io::LinearReader` because that
//! reader stops at the first error, while a crashed or bit-rotted session should still give up
//! every intact chunk around the damage. Chunks are decoded whole and emitted only when their
//! size and CRC check out, so a damaged chunk never leaks half-decoded garbage into the output.

use std::borrow::Cow;

use mcap::records::{self, AttachmentHeader, MessageHeader, Record, op};

/// The 8-byte magic that opens (and closes) every MCAP file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Opcode (1) plus record length (8).
const RECORD_PREFIX: usize = 9;

/// A flipped bit in a chunk header's size can claim exabytes; refuse to allocate beyond this
/// (real session chunks are about 1 MiB uncompressed).
const MAX_UNCOMPRESSED_CHUNK: u64 = 1 << 30;

/// One recovered record, in file order.
#[derive(Debug)]
pub(crate) enum Item<'a> {
    Schema {
        id: u16,
        name: String,
        encoding: String,
        data: Cow<'a, [u8]>,
    },
    Channel(records::Channel),
    Message {
        header: MessageHeader,
        data: Cow<'a, [u8]>,
        /// File offset of the top-level record holding it (its chunk, or itself).
        record_at: usize,
    },
    Attachment {
        header: AttachmentHeader,
        data: Cow<'a, [u8]>,
    },
    Metadata(records::Metadata),
}

/// What the scan found besides the records it handed out.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct ScanStats {
    /// Reached the data-end record (or a footer): the writer finished the file.
    pub complete: bool,
    pub chunks_ok: u64,
    pub chunks_damaged: u64,
    /// Messages delivered from intact chunks (and outside chunks).
    pub messages: u64,
    /// Uncompressed bytes and compressed bytes of the intact chunks, for loss estimates.
    pub ok_uncompressed_bytes: u64,
    pub ok_compressed_bytes: u64,
    pub ok_chunk_messages: u64,
    /// Uncompressed size claimed by damaged or torn chunks whose header was readable.
    pub damaged_uncompressed_bytes: u64,
    /// Bytes at the end (or after the first unframeable record) that yielded nothing and whose
    /// content size is unknown.
    pub unreadable_tail_bytes: u64,
    /// Non-chunk records that could not be parsed (schemas, channels, attachments, ...).
    pub records_damaged: u64,
    /// What went wrong where, for the user.
    pub notes: Vec<String>,
    pub attachments: u64,
    /// The data-end record's CRC of everything before it does not match: something in the
    /// data section changed, even if every chunk that was read checked out.
    pub data_crc_mismatch: bool,
    /// Unchunked message records cut off at the end.
    pub torn_messages: u64,
    /// A record at the end was cut off (whatever it held).
    pub torn_tail: bool,
}

impl ScanStats {
    /// Messages probably lost: damaged chunk contents at the intact chunks' average message
    /// size, plus unreadable tail bytes at the intact chunks' compression ratio.
    pub fn lost_estimate(&self) -> u64 {
        // Roughly a tick record; used only when no chunk survived to measure from.
        const FALLBACK_BYTES_PER_MESSAGE: f64 = 200.0;
        let per_msg = if self.ok_chunk_messages > 0 {
            self.ok_uncompressed_bytes as f64 / self.ok_chunk_messages as f64
        } else {
            FALLBACK_BYTES_PER_MESSAGE
        };
        let ratio = if self.ok_compressed_bytes > 0 {
            self.ok_uncompressed_bytes as f64 / self.ok_compressed_bytes as f64
        } else {
            1.0
        };
        let bytes =
            self.damaged_uncompressed_bytes as f64 + self.unreadable_tail_bytes as f64 * ratio;
        (bytes / per_msg.max(1.0)).ceil() as u64 + self.torn_messages
    }

    pub fn damaged(&self) -> bool {
        !self.complete
            || self.chunks_damaged > 0
            || self.records_damaged > 0
            || self.unreadable_tail_bytes > 0
            || self.torn_tail
            || self.data_crc_mismatch
    }

    /// For strict readers: what is wrong with the file (None when nothing is), including
    /// messages whose channel the reader never saw.
    pub fn damage(&self, unknown: &UnknownChannels) -> Option<String> {
        if !self.damaged() && unknown.count == 0 {
            return None;
        }
        let mut why = self.notes.clone();
        if self.chunks_damaged > 0 {
            why.push(format!("{} damaged chunk(s)", self.chunks_damaged));
        }
        if let Some((channel, at)) = unknown.first {
            why.push(format!(
                "{} message(s) on channels never defined, the first on channel {channel} in \
                 the record at byte {at}",
                unknown.count
            ));
        }
        Some(why.join("; "))
    }
}

/// Messages whose channel record a strict reader never saw.
#[derive(Debug, Clone, Default)]
pub(crate) struct UnknownChannels {
    count: u64,
    /// Channel id and record offset of the first.
    first: Option<(u16, usize)>,
}

impl UnknownChannels {
    pub fn note(&mut self, channel_id: u16, record_at: usize) {
        self.count += 1;
        self.first.get_or_insert((channel_id, record_at));
    }
}

/// Not an MCAP file at all (nothing to recover from).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NotMcap;

/// Scans `bytes`, handing each recovered record to `visit` and the byte offset reached to
/// `progress`. Returns an error only when the file does not even start with the MCAP magic.
pub(crate) fn scan(
    bytes: &[u8],
    visit: &mut dyn FnMut(Item<'_>),
    progress: &mut dyn FnMut(u64, u64),
) -> Result<ScanStats, NotMcap> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(NotMcap);
    }
    let total = bytes.len() as u64;
    let mut st = ScanStats::default();
    let mut pos = MAGIC.len();
    loop {
        progress(pos as u64, total);
        let rest = &bytes[pos..];
        if rest.is_empty() {
            st.notes.push(format!(
                "file ends at byte {pos} without a data-end record (writer did not finish)"
            ));
            break;
        }
        if rest.len() < RECORD_PREFIX {
            st.torn_tail = true;
            st.notes.push(format!("torn record header at byte {pos}"));
            break;
        }
        let opcode = rest[0];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&rest[1..RECORD_PREFIX]);
        let len = u64::from_le_bytes(len_bytes);
        let avail = (rest.len() - RECORD_PREFIX) as u64;
        if len > avail {
            st.torn_tail = true;
            let body = &rest[RECORD_PREFIX..];
            match opcode {
                op::CHUNK => {
                    st.chunks_damaged += 1;
                    match chunk_uncompressed_size(body) {
                        // All ones is the writer's placeholder: the chunk was never closed.
                        Some(u) if u != u64::MAX => {
                            st.damaged_uncompressed_bytes += u.min(MAX_UNCOMPRESSED_CHUNK);
                        }
                        _ => st.unreadable_tail_bytes = rest.len() as u64,
                    }
                }
                op::MESSAGE => st.torn_messages += 1,
                // Indexes, attachments, metadata: no messages inside.
                _ => {}
            }
            st.notes.push(if opcode == op::CHUNK && len == u64::MAX {
                // The writer's placeholder length: it stopped before closing this chunk.
                format!(
                    "chunk at byte {pos} was never closed (the writer stopped): {avail} bytes of it present"
                )
            } else {
                format!(
                    "record at byte {pos} (opcode 0x{opcode:02x}) is cut off: {len} bytes claimed, {avail} present"
                )
            });
            break;
        }
        // `len <= avail` which is a usize, so this cannot truncate.
        let body = &rest[RECORD_PREFIX..RECORD_PREFIX + len as usize];
        let start = pos;
        pos += RECORD_PREFIX + len as usize;
        match opcode {
            op::DATA_END => {
                st.complete = true;
                check_data_crc(&bytes[..start], body, start, &mut st);
                break;
            }
            // A footer is real only where it closes the file: elsewhere it is a record whose
            // opcode was corrupted, and stopping there would silently drop the rest.
            op::FOOTER if &bytes[pos..] == MAGIC => {
                st.complete = true;
                break;
            }
            op::FOOTER => {
                st.records_damaged += 1;
                st.notes.push(format!(
                    "record at byte {start} has the footer opcode but is not followed by the \
                     closing magic"
                ));
            }
            op::CHUNK => scan_chunk(body, start, &mut st, visit),
            _ => {
                if opcode == op::ATTACHMENT && !attachment_frame_ok(body) {
                    // mcap's parser slices without checking here; skip rather than panic.
                    st.records_damaged += 1;
                    st.notes.push(format!(
                        "attachment at byte {start}: its name, media type, data length and CRC \
                         do not fit in its {len} bytes"
                    ));
                    continue;
                }
                match mcap::parse_record(opcode, body) {
                    Ok(r) => emit(r, start, &mut st, visit),
                    Err(e) => {
                        // Framing is intact (the length fit), so later records may still be
                        // good: note it and go on.
                        st.records_damaged += 1;
                        st.notes.push(format!(
                            "record at byte {start} (opcode 0x{opcode:02x}, {len} bytes) is \
                             unreadable: {e}"
                        ));
                    }
                }
            }
        }
    }
    progress(total, total);
    Ok(st)
}

fn scan_chunk(body: &[u8], start: usize, st: &mut ScanStats, visit: &mut dyn FnMut(Item<'_>)) {
    let (header, data) = match mcap::parse_record(op::CHUNK, body) {
        Ok(Record::Chunk { header, data }) => (header, data),
        other => {
            st.chunks_damaged += 1;
            st.unreadable_tail_bytes += body.len() as u64;
            let why = match other {
                Err(e) => e.to_string(),
                Ok(_) => "not a chunk".into(),
            };
            st.notes
                .push(format!("chunk at byte {start}: unreadable header ({why})"));
            return;
        }
    };
    let content = match decompress(&header, &data) {
        Ok(c) => c,
        Err(why) => {
            st.chunks_damaged += 1;
            st.damaged_uncompressed_bytes += header.uncompressed_size.min(MAX_UNCOMPRESSED_CHUNK);
            st.notes.push(format!(
                "chunk at byte {start} (messages {:.3}-{:.3} s) is damaged: {why}",
                header.message_start_time as f64 * 1e-9,
                header.message_end_time as f64 * 1e-9
            ));
            return;
        }
    };
    // Parse everything before emitting anything: a chunk is recovered whole or not at all.
    let records = match parse_all(&content) {
        Ok(r) => r,
        Err(why) => {
            st.chunks_damaged += 1;
            st.damaged_uncompressed_bytes += header.uncompressed_size;
            st.notes.push(format!("chunk at byte {start}: {why}"));
            return;
        }
    };
    st.chunks_ok += 1;
    st.ok_uncompressed_bytes += header.uncompressed_size;
    st.ok_compressed_bytes += body.len() as u64;
    let before = st.messages;
    for r in records {
        emit(r, start, st, visit);
    }
    st.ok_chunk_messages += st.messages - before;
}

/// Decompresses a chunk and checks its size and CRC, or says what was expected and what was
/// found. Done here rather than by mcap's ChunkReader because that parses (and sizes buffers
/// from) records inside the chunk before the CRC is known, so one corrupted byte can make it
/// allocate exabytes.
fn decompress(header: &records::ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let size = header.uncompressed_size;
    if size > MAX_UNCOMPRESSED_CHUNK {
        return Err(format!(
            "claims {size} uncompressed bytes, at most {MAX_UNCOMPRESSED_CHUNK} expected"
        ));
    }
    let mut out = Vec::new();
    // `take` bounds memory by what the stream really produces, not by what the header claims.
    let res = match header.compression.as_str() {
        "" => {
            out.extend_from_slice(data);
            Ok(0)
        }
        "zstd" => zstd::stream::read::Decoder::new(data)
            .and_then(|d| d.take(size + 1).read_to_end(&mut out)),
        "lz4" => lz4::Decoder::new(data).and_then(|d| d.take(size + 1).read_to_end(&mut out)),
        other => {
            return Err(format!(
                "compression {other:?}, expected \"zstd\", \"lz4\" or none"
            ));
        }
    };
    res.map_err(|e| format!("{} stream does not decode: {e}", header.compression))?;
    if out.len() as u64 != size {
        return Err(format!(
            "{size} uncompressed bytes expected, {}{} decoded",
            out.len().min(size as usize),
            if out.len() as u64 > size { "+" } else { "" }
        ));
    }
    // A zero CRC means the writer did not compute one.
    let crc = crc32fast::hash(&out);
    if header.uncompressed_crc != 0 && crc != header.uncompressed_crc {
        return Err(format!(
            "CRC 0x{:08x} expected, 0x{crc:08x} computed",
            header.uncompressed_crc
        ));
    }
    Ok(out)
}

/// Frames and parses the records of a decompressed chunk, or names the first malformed one by
/// its offset inside the uncompressed chunk.
fn parse_all(content: &[u8]) -> Result<Vec<Record<'_>>, String> {
    let mut out = Vec::new();
    let mut at = 0usize;
    while at < content.len() {
        let buf = &content[at..];
        let (opcode, len) = match (buf.first(), read_u64(buf, 1)) {
            (Some(&o), Some(l)) => (o, l),
            _ => {
                return Err(format!(
                    "torn record header at uncompressed offset {at}: {} bytes left, {RECORD_PREFIX} expected",
                    buf.len()
                ));
            }
        };
        let body = usize::try_from(len)
            .ok()
            .and_then(|l| RECORD_PREFIX.checked_add(l))
            .and_then(|end| buf.get(RECORD_PREFIX..end));
        let Some(body) = body else {
            return Err(format!(
                "record at uncompressed offset {at} (opcode 0x{opcode:02x}) claims {len} bytes, {} left",
                buf.len() - RECORD_PREFIX
            ));
        };
        if opcode == op::ATTACHMENT && !attachment_frame_ok(body) {
            return Err(format!(
                "attachment at uncompressed offset {at} does not fit in its {len} bytes"
            ));
        }
        let r = mcap::parse_record(opcode, body).map_err(|e| {
            format!("record at uncompressed offset {at} (opcode 0x{opcode:02x}) is unreadable: {e}")
        })?;
        out.push(r);
        at += RECORD_PREFIX + body.len();
    }
    Ok(out)
}

/// Checks the data-end record's CRC-32 of `data` (the file up to that record). A zero CRC
/// means the writer did not compute one. This catches what chunk CRCs cannot: a corrupted
/// opcode or length that made the scan skip or misframe a whole record.
fn check_data_crc(data: &[u8], body: &[u8], start: usize, st: &mut ScanStats) {
    let recorded = match mcap::parse_record(op::DATA_END, body) {
        Ok(Record::DataEnd(d)) => d.data_section_crc,
        _ => {
            st.data_crc_mismatch = true;
            st.notes.push(format!(
                "data-end record at byte {start}: {} bytes, 4 (a CRC-32) expected",
                body.len()
            ));
            return;
        }
    };
    if recorded == 0 {
        return;
    }
    let computed = crc32fast::hash(data);
    if computed != recorded {
        st.data_crc_mismatch = true;
        st.notes.push(format!(
            "data section CRC 0x{recorded:08x} expected (data-end record at byte {start}), \
             0x{computed:08x} computed: bytes before it were altered"
        ));
    }
}

fn emit(r: Record<'_>, record_at: usize, st: &mut ScanStats, visit: &mut dyn FnMut(Item<'_>)) {
    match r {
        Record::Schema { header, data } => visit(Item::Schema {
            id: header.id,
            name: header.name,
            encoding: header.encoding,
            data,
        }),
        Record::Channel(c) => visit(Item::Channel(c)),
        Record::Message { header, data } => {
            st.messages += 1;
            visit(Item::Message {
                header,
                data,
                record_at,
            });
        }
        Record::Attachment { header, data, .. } => {
            st.attachments += 1;
            visit(Item::Attachment { header, data });
        }
        Record::Metadata(m) => visit(Item::Metadata(m)),
        // Indexes and statistics are rebuilt by whoever writes the output.
        _ => {}
    }
}

fn read_u32(b: &[u8], at: usize) -> Option<u32> {
    let s = b.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(s.try_into().ok()?))
}

fn read_u64(b: &[u8], at: usize) -> Option<u64> {
    let s = b.get(at..at.checked_add(8)?)?;
    Some(u64::from_le_bytes(s.try_into().ok()?))
}

/// The uncompressed size from a (possibly torn) chunk body: start(8) end(8) size(8) ...
fn chunk_uncompressed_size(body: &[u8]) -> Option<u64> {
    read_u64(body, 16)
}

/// Whether an attachment body holds its header, data and CRC: log_time(8) create_time(8)
/// name(4+n) media_type(4+n) data_len(8) data crc(4).
fn attachment_frame_ok(body: &[u8]) -> bool {
    let check = || -> Option<bool> {
        let mut at = 16usize;
        for _ in 0..2 {
            let n = read_u32(body, at)? as usize;
            at = at.checked_add(4)?.checked_add(n)?;
        }
        let data_len = usize::try_from(read_u64(body, at)?).ok()?;
        at = at.checked_add(8)?.checked_add(data_len)?.checked_add(4)?;
        Some(at <= body.len())
    };
    check().unwrap_or(false)
}
