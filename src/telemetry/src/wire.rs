//! The protobuf wire format, as much of it as the block messages use: varints, zigzag,
//! length-delimited fields and packed repeated scalars. Hand-written because the block
//! schema is one small message pair and a code generator would be a build step for two
//! structs; the encoding is the standard one, so any protobuf library decodes the blocks
//! with the descriptor in `columns.rs`.

use thiserror::Error;

#[derive(Debug, Error, PartialEq, Eq)]
pub enum WireError {
    #[error("byte {at}: truncated {what}")]
    Truncated { at: usize, what: &'static str },
    #[error("byte {at}: varint longer than 10 bytes")]
    LongVarint { at: usize },
    #[error("byte {at}: unsupported wire type {wire_type} (field {field})")]
    WireType {
        at: usize,
        field: u32,
        wire_type: u8,
    },
    #[error("field {field}: {what}")]
    Field { field: u32, what: String },
}

pub const VARINT: u8 = 0;
pub const FIXED64: u8 = 1;
pub const LEN: u8 = 2;
pub const FIXED32: u8 = 5;

pub fn zigzag(x: i64) -> u64 {
    ((x << 1) ^ (x >> 63)) as u64
}

pub fn unzigzag(x: u64) -> i64 {
    ((x >> 1) as i64) ^ -((x & 1) as i64)
}

pub fn put_varint(out: &mut Vec<u8>, mut x: u64) {
    while x >= 0x80 {
        out.push((x as u8) | 0x80);
        x >>= 7;
    }
    out.push(x as u8);
}

pub fn put_tag(out: &mut Vec<u8>, field: u32, wire_type: u8) {
    put_varint(out, (u64::from(field) << 3) | u64::from(wire_type));
}

pub fn put_uint(out: &mut Vec<u8>, field: u32, x: u64) {
    // proto3: default values are not written.
    if x != 0 {
        put_tag(out, field, VARINT);
        put_varint(out, x);
    }
}

/// A proto2 `optional` varint field: written even when zero, since presence is its meaning.
pub fn put_present_uint(out: &mut Vec<u8>, field: u32, x: u64) {
    put_tag(out, field, VARINT);
    put_varint(out, x);
}

/// A `FieldDescriptorProto` (descriptor.proto): name, number, label, type, the type name of
/// a message field, and the name as written for JSON. The block and signals descriptors
/// (`columns.rs`, `signals.rs`) are built from these.
pub fn descriptor_field(
    name: &str,
    number: u64,
    label: u64,
    ty: u64,
    type_name: Option<&str>,
) -> Vec<u8> {
    let mut f = Vec::new();
    put_bytes(&mut f, 1, name.as_bytes());
    put_uint(&mut f, 3, number);
    put_uint(&mut f, 4, label);
    put_uint(&mut f, 5, ty);
    if let Some(t) = type_name {
        put_bytes(&mut f, 6, t.as_bytes());
    }
    put_bytes(&mut f, 10, name.as_bytes());
    f
}

/// A `DescriptorProto`: the message's name and its fields ([`descriptor_field`]).
pub fn descriptor_message(name: &str, fields: &[Vec<u8>]) -> Vec<u8> {
    let mut m = Vec::new();
    put_bytes(&mut m, 1, name.as_bytes());
    for f in fields {
        put_bytes(&mut m, 2, f);
    }
    m
}

/// A `float` field (always written).
pub fn put_float(out: &mut Vec<u8>, field: u32, x: f32) {
    put_tag(out, field, FIXED32);
    out.extend_from_slice(&x.to_le_bytes());
}

pub fn put_sint(out: &mut Vec<u8>, field: u32, x: i64) {
    put_uint(out, field, zigzag(x));
}

pub fn put_bytes(out: &mut Vec<u8>, field: u32, data: &[u8]) {
    put_tag(out, field, LEN);
    put_varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// A packed `repeated sint64`; nothing when empty.
pub fn put_packed_sint(out: &mut Vec<u8>, field: u32, xs: &[i64], scratch: &mut Vec<u8>) {
    if xs.is_empty() {
        return;
    }
    scratch.clear();
    for &x in xs {
        put_varint(scratch, zigzag(x));
    }
    put_bytes(out, field, scratch);
}

/// A packed `repeated uint32`/`uint64`; nothing when empty.
pub fn put_packed_uint(out: &mut Vec<u8>, field: u32, xs: &[u64], scratch: &mut Vec<u8>) {
    if xs.is_empty() {
        return;
    }
    scratch.clear();
    for &x in xs {
        put_varint(scratch, x);
    }
    put_bytes(out, field, scratch);
}

/// A packed `repeated fixed64`; nothing when empty.
pub fn put_packed_fixed64(out: &mut Vec<u8>, field: u32, xs: &[u64]) {
    if xs.is_empty() {
        return;
    }
    put_tag(out, field, LEN);
    put_varint(out, 8 * xs.len() as u64);
    for x in xs {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// One field as read: its number and its value by wire type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Value<'a> {
    Varint(u64),
    Fixed64(u64),
    Len(&'a [u8]),
    Fixed32(u32),
}

/// Reads fields one after the other; errors carry the byte offset within the message
/// (plus `base`, the message's own offset within its parent).
#[derive(Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    base: usize,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8], base: usize) -> Self {
        Self { buf, pos: 0, base }
    }

    /// Offset (from the outermost message) of the next unread byte.
    pub fn at(&self) -> usize {
        self.base + self.pos
    }

    fn varint(&mut self, what: &'static str) -> Result<u64, WireError> {
        let start = self.at();
        let mut x = 0u64;
        for i in 0..10 {
            let Some(&b) = self.buf.get(self.pos) else {
                return Err(WireError::Truncated { at: start, what });
            };
            self.pos += 1;
            x |= u64::from(b & 0x7f) << (7 * i);
            if b & 0x80 == 0 {
                return Ok(x);
            }
        }
        Err(WireError::LongVarint { at: start })
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], WireError> {
        let at = self.at();
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or(WireError::Truncated { at, what })?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    /// The next field, or `None` at the end of the message. Also returns the offset of the
    /// field's payload (for nested messages' error offsets).
    pub fn next_field(&mut self) -> Result<Option<(u32, Value<'a>, usize)>, WireError> {
        if self.pos >= self.buf.len() {
            return Ok(None);
        }
        let at = self.at();
        let tag = self.varint("field tag")?;
        let field = (tag >> 3) as u32;
        let wire_type = (tag & 7) as u8;
        let payload_at = self.at();
        let v = match wire_type {
            VARINT => Value::Varint(self.varint("varint")?),
            FIXED64 => {
                let b = self.take(8, "fixed64")?;
                Value::Fixed64(u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            }
            LEN => {
                let n = self.varint("length")?;
                let n = usize::try_from(n).map_err(|_| WireError::Truncated {
                    at: payload_at,
                    what: "length-delimited field",
                })?;
                let inner_at = self.at();
                return Ok(Some((
                    field,
                    Value::Len(self.take(n, "length-delimited field")?),
                    inner_at,
                )));
            }
            FIXED32 => {
                let b = self.take(4, "fixed32")?;
                Value::Fixed32(u32::from_le_bytes(b.try_into().unwrap_or([0; 4])))
            }
            _ => {
                return Err(WireError::WireType {
                    at,
                    field,
                    wire_type,
                });
            }
        };
        Ok(Some((field, v, payload_at)))
    }
}

/// A `repeated` varint field: packed (one LEN value) or not (one varint), both allowed.
pub fn read_varints(
    v: Value<'_>,
    at: usize,
    field: u32,
    out: &mut Vec<u64>,
) -> Result<(), WireError> {
    match v {
        Value::Varint(x) => out.push(x),
        Value::Len(b) => {
            let mut r = Reader::new(b, at);
            while r.pos < b.len() {
                out.push(r.varint("packed varint")?);
            }
        }
        _ => return Err(wrong(field, "a varint or packed varints")),
    }
    Ok(())
}

/// A `repeated fixed64` field, packed or not.
pub fn read_fixed64s(v: Value<'_>, field: u32, out: &mut Vec<u64>) -> Result<(), WireError> {
    match v {
        Value::Fixed64(x) => out.push(x),
        Value::Len(b) if b.len() % 8 == 0 => out.extend(
            b.chunks_exact(8)
                .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8]))),
        ),
        _ => return Err(wrong(field, "fixed64 values (a multiple of 8 bytes)")),
    }
    Ok(())
}

pub fn wrong(field: u32, expected: &str) -> WireError {
    WireError::Field {
        field,
        what: format!("expected {expected}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zigzag_round_trips_the_extremes() {
        for x in [0, 1, -1, 63, -64, i64::MAX, i64::MIN] {
            assert_eq!(unzigzag(zigzag(x)), x);
        }
        assert_eq!(zigzag(-1), 1);
        assert_eq!(zigzag(1), 2);
    }

    #[test]
    fn a_truncated_varint_names_its_byte() {
        let mut r = Reader::new(&[0x08, 0x80], 10);
        assert_eq!(
            r.next_field(),
            Err(WireError::Truncated {
                at: 11,
                what: "varint"
            })
        );
    }

    #[test]
    fn packed_and_unpacked_repeated_fields_read_alike() {
        let mut packed = Vec::new();
        put_packed_uint(&mut packed, 4, &[1, 300, 7], &mut Vec::new());
        let mut unpacked = Vec::new();
        for x in [1, 300, 7] {
            put_tag(&mut unpacked, 4, VARINT);
            put_varint(&mut unpacked, x);
        }
        for buf in [packed, unpacked] {
            let mut r = Reader::new(&buf, 0);
            let mut xs = Vec::new();
            while let Some((f, v, at)) = r.next_field().expect("field") {
                assert_eq!(f, 4);
                read_varints(v, at, f, &mut xs).expect("varints");
            }
            assert_eq!(xs, [1, 300, 7]);
        }
    }
}
