//! can-utils candump log files: `(1436509052.249713) can0 080#01`.
//!
//! The reader is strict about what this bus can carry (classic 11-bit data
//! frames) and precise about what is wrong with a line: every error names
//! the line, the 1-based byte column and what was expected there. It never
//! panics, whatever the input.
//!
//! `socketcan::dump` parses the same format, but its errors carry no
//! position and it accepts frames this bus never uses; hence this module.

use std::fmt;
use std::io::{self, BufRead, Read, Write};

use gustrig_frames::RawFrame;
use gustrig_frames::hex::{Hex, digit_value as hex_value};

/// One frame of a log.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct LogRecord {
    /// Time since the Unix epoch as written in the log (candump stamps in
    /// wall-clock time).
    pub timestamp_ns: u64,
    pub iface: String,
    pub frame: RawFrame,
    /// The direction flag can-utils' `asc2log` appends (` R` received, ` T` transmitted);
    /// `candump -L` writes none.
    pub direction: Option<Direction>,
}

/// A frame's direction as a log marks it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    Received,
    Transmitted,
}

/// What the parser saw where it expected something else.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Found {
    Byte(u8),
    EndOfLine,
}

impl fmt::Display for Found {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Byte(b) if b.is_ascii_graphic() => write!(f, "'{}'", char::from(b)),
            Self::Byte(b' ') => f.write_str("a space"),
            Self::Byte(b) => write!(f, "byte {b:#04x}"),
            Self::EndOfLine => f.write_str("end of line"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CandumpErrorKind {
    #[error("expected {what}, found {found}")]
    Expected { what: &'static str, found: Found },
    #[error("CAN id has {digits} hex digits; expected 3 (standard) or 8 (extended)")]
    IdWidth { digits: usize },
    #[error("standard CAN id {id:#05x} exceeds 0x7ff")]
    IdOutOfRange { id: u32 },
    #[error("extended (29-bit) CAN id {id:#010x} is not supported on this bus")]
    ExtendedId { id: u32 },
    #[error("remote frames (#R) are not supported on this bus")]
    RemoteFrame,
    #[error("CAN FD not supported (frame written with ##)")]
    CanFd,
    #[error("the len8 DLC suffix (_<dlc>) is not supported")]
    Dlc8Suffix,
    #[error("more than 8 data bytes")]
    TooManyDataBytes,
    #[error("data ends in half a byte (odd number of hex digits)")]
    OddDataDigits,
    #[error("timestamp has {digits} fractional digits; at most 9 are supported")]
    FractionTooLong { digits: usize },
    #[error("timestamp seconds do not fit in 64-bit nanoseconds")]
    TimestampOverflow,
    #[error("line is longer than {max} bytes")]
    LineTooLong { max: usize },
}

/// A malformed line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CandumpError {
    /// 1-based; `None` when a single line was parsed on its own.
    pub line: Option<usize>,
    /// 1-based byte column.
    pub column: usize,
    pub kind: CandumpErrorKind,
}

impl fmt::Display for CandumpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(line) = self.line {
            write!(f, "line {line}, ")?;
        }
        write!(f, "column {}: {}", self.column, self.kind)
    }
}

impl std::error::Error for CandumpError {}

/// Why reading a whole log stopped.
#[derive(Debug, thiserror::Error)]
pub enum ReadLogError {
    #[error(transparent)]
    Parse(#[from] CandumpError),
    #[error("line {line}: read failed: {source}")]
    Io {
        line: usize,
        #[source]
        source: io::Error,
    },
}

struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn peek(&self) -> Option<u8> {
        self.bytes.get(self.pos).copied()
    }

    fn found(&self) -> Found {
        self.peek().map_or(Found::EndOfLine, Found::Byte)
    }

    fn error_at(&self, pos: usize, kind: CandumpErrorKind) -> CandumpError {
        CandumpError {
            line: None,
            column: pos + 1,
            kind,
        }
    }

    fn expected(&self, what: &'static str) -> CandumpError {
        self.error_at(
            self.pos,
            CandumpErrorKind::Expected {
                what,
                found: self.found(),
            },
        )
    }

    fn eat(&mut self, byte: u8, what: &'static str) -> Result<(), CandumpError> {
        if self.peek() == Some(byte) {
            self.pos += 1;
            Ok(())
        } else {
            Err(self.expected(what))
        }
    }

    /// Consumes the longest run of bytes satisfying `pred`.
    fn take_while(&mut self, pred: impl Fn(u8) -> bool) -> &'a [u8] {
        let start = self.pos;
        while self.peek().is_some_and(&pred) {
            self.pos += 1;
        }
        let bytes: &'a [u8] = self.bytes;
        &bytes[start..self.pos]
    }

    fn blanks(&mut self, what: &'static str) -> Result<(), CandumpError> {
        if self.take_while(is_blank).is_empty() {
            return Err(self.expected(what));
        }
        Ok(())
    }
}

fn is_blank(b: u8) -> bool {
    b == b' ' || b == b'\t'
}

fn is_iface_byte(b: u8) -> bool {
    b.is_ascii_graphic()
}

/// Parses one line (with or without its line ending).
pub fn parse_line(line: &str) -> Result<LogRecord, CandumpError> {
    parse_line_bytes(line.as_bytes())
}

/// As [`parse_line`], for raw bytes straight from a file.
pub fn parse_line_bytes(line: &[u8]) -> Result<LogRecord, CandumpError> {
    let mut c = Cursor {
        bytes: line,
        pos: 0,
    };
    let timestamp_ns = parse_timestamp(&mut c)?;
    c.blanks("a space after the timestamp")?;

    let iface = c.take_while(is_iface_byte);
    if iface.is_empty() {
        return Err(c.expected("an interface name"));
    }
    // Only ASCII graphic bytes were taken, so this is valid UTF-8.
    let iface = String::from_utf8_lossy(iface).into_owned();
    c.blanks("a space after the interface name")?;

    let frame = parse_frame(&mut c)?;
    let blank = !c.take_while(is_blank).is_empty();
    let direction = match c.peek() {
        Some(b'R') if blank => Some(Direction::Received),
        Some(b'T') if blank => Some(Direction::Transmitted),
        _ => None,
    };
    if direction.is_some() {
        c.pos += 1;
    }
    c.take_while(|b| is_blank(b) || b == b'\r' || b == b'\n');
    if c.peek().is_some() {
        return Err(c.expected("end of line (or a direction flag R or T)"));
    }
    Ok(LogRecord {
        timestamp_ns,
        iface,
        frame,
        direction,
    })
}

fn parse_timestamp(c: &mut Cursor<'_>) -> Result<u64, CandumpError> {
    c.eat(b'(', "'(' opening the timestamp")?;
    let sec_start = c.pos;
    let secs = c.take_while(|b| b.is_ascii_digit());
    if secs.is_empty() {
        return Err(c.expected("timestamp seconds (decimal digits)"));
    }
    let overflow = c.error_at(sec_start, CandumpErrorKind::TimestampOverflow);
    let mut sec: u64 = 0;
    for &d in secs {
        sec = sec
            .checked_mul(10)
            .and_then(|s| s.checked_add(u64::from(d - b'0')))
            .ok_or(overflow)?;
    }
    c.eat(b'.', "'.' between timestamp seconds and fraction")?;
    let frac_start = c.pos;
    let frac = c.take_while(|b| b.is_ascii_digit());
    if frac.is_empty() {
        return Err(c.expected("timestamp fraction (decimal digits)"));
    }
    if frac.len() > 9 {
        return Err(c.error_at(
            frac_start,
            CandumpErrorKind::FractionTooLong { digits: frac.len() },
        ));
    }
    let mut ns: u64 = 0;
    for &d in frac {
        ns = ns * 10 + u64::from(d - b'0');
    }
    ns *= 10u64.pow(9 - frac.len() as u32);
    c.eat(b')', "')' closing the timestamp")?;
    sec.checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(ns))
        .ok_or(overflow)
}

fn parse_frame(c: &mut Cursor<'_>) -> Result<RawFrame, CandumpError> {
    let id_start = c.pos;
    let digits = c.take_while(|b| hex_value(b).is_some());
    if digits.is_empty() {
        return Err(c.expected("a hex CAN id"));
    }
    let id = digits
        .iter()
        .filter_map(|&b| hex_value(b))
        .fold(0u64, |acc, v| (acc << 4) | u64::from(v));
    match digits.len() {
        3 => {}
        8 => {
            return Err(c.error_at(
                id_start,
                CandumpErrorKind::ExtendedId {
                    id: (id & 0x1FFF_FFFF) as u32,
                },
            ));
        }
        n => return Err(c.error_at(id_start, CandumpErrorKind::IdWidth { digits: n })),
    }
    let id = id as u32;
    if id > u32::from(gustrig_frames::raw::MAX_STANDARD_ID) {
        return Err(c.error_at(id_start, CandumpErrorKind::IdOutOfRange { id }));
    }
    c.eat(b'#', "'#' after the CAN id")?;
    match c.peek() {
        Some(b'#') => return Err(c.error_at(c.pos, CandumpErrorKind::CanFd)),
        Some(b'R' | b'r') => return Err(c.error_at(c.pos, CandumpErrorKind::RemoteFrame)),
        _ => {}
    }
    let data_start = c.pos;
    let hex = c.take_while(|b| hex_value(b).is_some());
    if !hex.len().is_multiple_of(2) {
        return Err(c.error_at(c.pos, CandumpErrorKind::OddDataDigits));
    }
    if hex.len() > 16 {
        return Err(c.error_at(data_start + 16, CandumpErrorKind::TooManyDataBytes));
    }
    let mut data = [0u8; 8];
    // Digits only, an even number, at most 16: checked above.
    let len = gustrig_frames::hex::decode(hex, &mut data)
        .map_err(|_| c.error_at(data_start, CandumpErrorKind::TooManyDataBytes))?;
    if c.peek() == Some(b'_') {
        return Err(c.error_at(c.pos, CandumpErrorKind::Dlc8Suffix));
    }
    // id <= 0x7FF and len <= 8 were checked above.
    RawFrame::new(id as u16, &data[..len])
        .map_err(|_| c.error_at(id_start, CandumpErrorKind::IdOutOfRange { id }))
}

/// Formats a record as one candump line, without the newline. Microsecond
/// timestamps use candump's 6 digits; finer ones get 9 so nothing is lost.
pub fn format_record(record: &LogRecord) -> io::Result<String> {
    if record.iface.is_empty() || !record.iface.bytes().all(is_iface_byte) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "interface name {:?} must be non-empty printable ASCII without spaces",
                record.iface
            ),
        ));
    }
    let sec = record.timestamp_ns / 1_000_000_000;
    let ns = record.timestamp_ns % 1_000_000_000;
    let mut line = if ns.is_multiple_of(1000) {
        format!("({sec}.{:06}) ", ns / 1000)
    } else {
        format!("({sec}.{ns:09}) ")
    };
    line.push_str(&record.iface);
    line.push_str(&format!(
        " {:03X}#{}",
        record.frame.id(),
        Hex(record.frame.data())
    ));
    match record.direction {
        Some(Direction::Received) => line.push_str(" R"),
        Some(Direction::Transmitted) => line.push_str(" T"),
        None => {}
    }
    Ok(line)
}

/// Writes one record and its newline.
pub fn write_record(w: &mut impl Write, record: &LogRecord) -> io::Result<()> {
    let line = format_record(record)?;
    writeln!(w, "{line}")
}

/// Lines longer than this are rejected without being buffered whole.
pub const MAX_LINE_LEN: usize = 4096;

/// Reads a log line by line, yielding one result per non-blank line so a
/// decoding tool can report a bad line and carry on.
#[derive(Debug)]
pub struct LogReader<R> {
    reader: R,
    line: usize,
    buf: Vec<u8>,
    done: bool,
}

impl<R: BufRead> LogReader<R> {
    pub fn new(reader: R) -> Self {
        Self {
            reader,
            line: 0,
            buf: Vec::with_capacity(128),
            done: false,
        }
    }

    /// Skips to the end of an over-long line.
    fn discard_rest_of_line(&mut self) -> io::Result<()> {
        loop {
            self.buf.clear();
            let n = (&mut self.reader)
                .take(MAX_LINE_LEN as u64)
                .read_until(b'\n', &mut self.buf)?;
            if n == 0 || self.buf.last() == Some(&b'\n') {
                return Ok(());
            }
        }
    }
}

impl<R: BufRead> Iterator for LogReader<R> {
    type Item = Result<LogRecord, ReadLogError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            self.buf.clear();
            self.line += 1;
            let line = self.line;
            let read = (&mut self.reader)
                .take(MAX_LINE_LEN as u64 + 1)
                .read_until(b'\n', &mut self.buf);
            let n = match read {
                Ok(n) => n,
                Err(source) => {
                    self.done = true;
                    return Some(Err(ReadLogError::Io { line, source }));
                }
            };
            if n == 0 {
                self.done = true;
                return None;
            }
            if self.buf.len() > MAX_LINE_LEN && self.buf.last() != Some(&b'\n') {
                if let Err(source) = self.discard_rest_of_line() {
                    self.done = true;
                    return Some(Err(ReadLogError::Io { line, source }));
                }
                return Some(Err(ReadLogError::Parse(CandumpError {
                    line: Some(line),
                    column: MAX_LINE_LEN + 1,
                    kind: CandumpErrorKind::LineTooLong { max: MAX_LINE_LEN },
                })));
            }
            if self.buf.iter().all(|b| b.is_ascii_whitespace()) {
                continue;
            }
            return Some(parse_line_bytes(&self.buf).map_err(|mut e| {
                e.line = Some(line);
                ReadLogError::Parse(e)
            }));
        }
        None
    }
}

/// Reads a whole log, stopping at the first bad line.
pub fn read_log(reader: impl BufRead) -> Result<Vec<LogRecord>, ReadLogError> {
    LogReader::new(reader).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(ts: u64, id: u16, data: &[u8]) -> LogRecord {
        LogRecord {
            timestamp_ns: ts,
            iface: "can0".into(),
            frame: RawFrame::new(id, data).expect("valid frame"),
            direction: None,
        }
    }

    #[test]
    fn parses_candump_lines() {
        assert_eq!(
            parse_line("(1436509052.249713) can0 080#01"),
            Ok(record(1_436_509_052_249_713_000, 0x080, &[1]))
        );
        assert_eq!(
            parse_line("(0.000001) can0 7ff#\r\n"),
            Ok(record(1_000, 0x7FF, &[]))
        );
        assert_eq!(
            parse_line("(1.5) can0 220#01d43001"),
            Ok(record(1_500_000_000, 0x220, &[0x01, 0xD4, 0x30, 0x01]))
        );
    }

    #[test]
    fn direction_flags_of_asc2log_are_read_and_written_back() {
        let with = |d| LogRecord {
            direction: Some(d),
            ..record(1_580_000_000_000_000_000, 0x123, &[0x11, 0x22])
        };
        let rx = parse_line("(1580000000.000000) can0 123#1122 R\n");
        assert_eq!(rx, Ok(with(Direction::Received)));
        let tx = parse_line("(1580000000.000000) can0 123#1122 T");
        assert_eq!(tx, Ok(with(Direction::Transmitted)));
        assert_eq!(
            format_record(&with(Direction::Transmitted)).as_deref().ok(),
            Some("(1580000000.000000) can0 123#1122 T")
        );
        // A flag needs its space, and only R or T is one.
        let kind = |s: &str| parse_line(s).map_err(|e| (e.column, e.kind));
        assert!(matches!(
            kind("(1.0) can0 123#1122 X"),
            Err((21, CandumpErrorKind::Expected { .. }))
        ));
        assert!(kind("(1.0) can0 123#1122 R T").is_err());
    }

    #[test]
    fn errors_say_where_and_what() {
        let kind = |s: &str| parse_line(s).map_err(|e| (e.column, e.kind));
        assert_eq!(
            kind("(1.0) can0 123##1"),
            Err((16, CandumpErrorKind::CanFd))
        );
        assert_eq!(
            kind("(1.0) can0 123#R"),
            Err((16, CandumpErrorKind::RemoteFrame))
        );
        assert_eq!(
            kind("(1.0) can0 12345678#00"),
            Err((12, CandumpErrorKind::ExtendedId { id: 0x1234_5678 }))
        );
        assert_eq!(
            kind("(1.0) can0 800#"),
            Err((12, CandumpErrorKind::IdOutOfRange { id: 0x800 }))
        );
        assert_eq!(
            kind("(1.0) can0 12#"),
            Err((12, CandumpErrorKind::IdWidth { digits: 2 }))
        );
        assert_eq!(
            kind("(1.0) can0 123#0"),
            Err((17, CandumpErrorKind::OddDataDigits))
        );
        assert_eq!(
            kind("(1.0) can0 123#000102030405060708"),
            Err((32, CandumpErrorKind::TooManyDataBytes))
        );
        assert_eq!(
            kind("1.0) can0 123#"),
            Err((
                1,
                CandumpErrorKind::Expected {
                    what: "'(' opening the timestamp",
                    found: Found::Byte(b'1')
                }
            ))
        );
        assert_eq!(
            kind("(1.0) can0"),
            Err((
                11,
                CandumpErrorKind::Expected {
                    what: "a space after the interface name",
                    found: Found::EndOfLine
                }
            ))
        );
        assert_eq!(
            kind("(1.0) can0 123#00 junk"),
            Err((
                19,
                CandumpErrorKind::Expected {
                    what: "end of line (or a direction flag R or T)",
                    found: Found::Byte(b'j')
                }
            ))
        );
        assert_eq!(
            kind("(99999999999999999999.0) can0 123#"),
            Err((2, CandumpErrorKind::TimestampOverflow))
        );
        let msg = parse_line("(1.0) can0 123##1")
            .map(|_| ())
            .map_err(|e| e.to_string());
        assert_eq!(
            msg,
            Err("column 16: CAN FD not supported (frame written with ##)".into())
        );
    }

    #[test]
    fn writer_matches_candump_and_keeps_nanoseconds() {
        let mut out = Vec::new();
        write_record(&mut out, &record(1_436_509_052_249_713_000, 0x80, &[1])).expect("write");
        write_record(&mut out, &record(5, 0x7FF, &[0xAB])).expect("write");
        let text = String::from_utf8(out).expect("utf8");
        assert_eq!(
            text,
            "(1436509052.249713) can0 080#01\n(0.000000005) can0 7FF#AB\n"
        );
        let mut bad = record(0, 1, &[]);
        bad.iface = "can 0".into();
        assert!(format_record(&bad).is_err());
    }

    #[test]
    fn reader_numbers_lines_and_continues() {
        let log = "(1.000000) can0 080#01\n\n(x) can0 080#02\n(3.000000) can0 080#03\n";
        let results: Vec<_> = LogReader::new(log.as_bytes()).collect();
        assert_eq!(results.len(), 3);
        assert!(matches!(&results[0], Ok(r) if r.frame.data() == [1]));
        assert!(matches!(
            &results[1],
            Err(ReadLogError::Parse(CandumpError {
                line: Some(3),
                column: 2,
                ..
            }))
        ));
        assert!(matches!(&results[2], Ok(r) if r.frame.data() == [3]));
        assert!(read_log(log.as_bytes()).is_err());
    }

    #[test]
    fn over_long_lines_are_rejected_and_skipped() {
        let mut log = vec![b'x'; MAX_LINE_LEN * 3];
        log.extend_from_slice(b"\n(1.0) can0 001#\n");
        let results: Vec<_> = LogReader::new(&log[..]).collect();
        assert_eq!(results.len(), 2);
        assert!(matches!(
            &results[0],
            Err(ReadLogError::Parse(CandumpError {
                line: Some(1),
                kind: CandumpErrorKind::LineTooLong { .. },
                ..
            }))
        ));
        assert!(matches!(&results[1], Ok(r) if r.frame.id() == 1));
    }
}
