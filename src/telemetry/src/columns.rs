//! Schema v3's block messages: one message per topic per second of session holding 256
//! ticks as named columns. A message per tick cost a 16-byte uncompressed index entry and a
//! record header each, and JSON spelled every number out; columns of deltas compress to a
//! few bytes per value. Lossless by construction: every column decodes to the exact bits it
//! was given (a value that does not fit a column's compact encoding is stored as an escape).
//!
//! The block is protobuf (`gustrig.Block`, descriptor from [`descriptor_set`]) so that
//! Foxglove, Lichtblick and any protobuf library decode it. A column's values are
//! `cumsum(delta)` (applied twice when `order` is 2), read per its `encoding`:
//! - INT: the integers themselves;
//! - DECIMAL: `k / 10^-scale_exp` (scale_exp ≤ 0), in f64; DECIMAL_MUL: `k * 10^scale_exp`
//!   (the two round differently, and decoders scale either way); SCALED: `k * scale`, the
//!   scale given as f64 bits in `scale_bits` (a DBC factor such as 2π/65536);
//! - F64_BITS / F32_BITS: the IEEE bits, sign-magnitude mapped to an ordered integer;
//! - BYTES: `bytes` as they are (CAN data, transposed by byte position).
//!
//! Escapes (`escape_index`, `escape_bits`) replace the decoded value at an index with the
//! given f64 bits.

use crate::wire::{self, Reader, Value, WireError};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Int = 0,
    Decimal = 1,
    F64Bits = 2,
    F32Bits = 3,
    Bytes = 4,
    DecimalMul = 5,
    Scaled = 6,
}

impl Encoding {
    fn from_u64(x: u64) -> Option<Self> {
        Some(match x {
            0 => Self::Int,
            1 => Self::Decimal,
            2 => Self::F64Bits,
            3 => Self::F32Bits,
            4 => Self::Bytes,
            5 => Self::DecimalMul,
            6 => Self::Scaled,
            _ => return None,
        })
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    pub encoding: Encoding,
    pub scale_exp: i32,
    pub delta: Vec<i64>,
    pub escape_index: Vec<u64>,
    pub escape_bits: Vec<u64>,
    pub bytes: Vec<u8>,
    /// How many times `delta` is summed: 1 (differences) or 2 (differences of differences,
    /// chosen when smaller: a smooth signal's second difference is a fraction of its first).
    pub order: u32,
    /// SCALED columns: the f64 bits of the factor.
    pub scale_bits: u64,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Block {
    pub first_tick: u64,
    /// Ticks covered (columns per tick have this many values; per-frame ones more).
    pub count: u32,
    /// Strings referenced by index from INT columns (state names, trip descriptions).
    pub dictionary: Vec<String>,
    pub columns: Vec<Column>,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum BlockError {
    #[error("block: {0}")]
    Wire(#[from] WireError),
    #[error("block: column {column:?}: {what}")]
    Column { column: String, what: String },
    #[error("block: no column {0:?}")]
    Missing(String),
}

fn deltas(keys: impl Iterator<Item = i64>) -> Vec<i64> {
    let mut prev = 0i64;
    keys.map(|k| {
        let d = k.wrapping_sub(prev);
        prev = k;
        d
    })
    .collect()
}

fn cumsum(d: &[i64]) -> Vec<i64> {
    d.iter()
        .scan(0i64, |acc, &x| {
            *acc = acc.wrapping_add(x);
            Some(*acc)
        })
        .collect()
}

fn varint_bytes(d: &[i64]) -> usize {
    d.iter()
        .map(|&x| {
            (64 - wire::zigzag(x).leading_zeros() as usize)
                .div_ceil(7)
                .max(1)
        })
        .sum()
}

const SIGN64: u64 = 1 << 63;

/// IEEE bits to an integer that orders like the value (so deltas of a smooth signal that
/// crosses zero stay small).
fn ordered64(bits: u64) -> i64 {
    if bits & SIGN64 != 0 {
        -((bits & !SIGN64) as i64) - 1
    } else {
        bits as i64
    }
}

fn unordered64(k: i64) -> u64 {
    if k < 0 {
        ((-(k + 1)) as u64) | SIGN64
    } else {
        k as u64
    }
}

fn ordered32(bits: u32) -> i64 {
    if bits & (1 << 31) != 0 {
        -i64::from(bits & !(1 << 31)) - 1
    } else {
        i64::from(bits)
    }
}

fn unordered32(k: i64) -> Option<u32> {
    if k < 0 {
        u32::try_from(-(k + 1)).ok().map(|m| m | (1 << 31))
    } else {
        u32::try_from(k).ok()
    }
}

/// 10^e as the nearest f64, as a decoder's constant `1e-6` holds it (a literal, not a
/// computed power: those differ in the last bit).
fn pow10(e: i32) -> f64 {
    const POS: [f64; 10] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];
    const NEG: [f64; 10] = [1e0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9];
    let table = if e >= 0 { &POS } else { &NEG };
    table
        .get(e.unsigned_abs() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

fn decimal_value(k: i64, e: i32, mul: bool) -> f64 {
    if mul {
        k as f64 * pow10(e)
    } else {
        k as f64 / pow10(-e)
    }
}

/// Exponents tried for DECIMAL columns: sensor scalings are decimal (µm, mm/s², cm/s).
const EXPONENTS: std::ops::RangeInclusive<i32> = -9..=0;

impl Column {
    fn new(name: &str, encoding: Encoding) -> Self {
        Self {
            name: name.to_owned(),
            encoding,
            scale_exp: 0,
            delta: Vec::new(),
            escape_index: Vec::new(),
            escape_bits: Vec::new(),
            bytes: Vec::new(),
            order: 1,
            scale_bits: 0,
        }
    }

    /// f64 values that are counts times a known factor (a DBC signal's): as counts, the
    /// rest escaped; as [`Column::f64s`] would store them when most are not.
    pub fn f64s_scaled(name: &str, xs: &[f64], scale: f64) -> Self {
        let count = |x: f64| {
            let k = (x / scale).round();
            (k.is_finite()
                && k.abs() <= 9.0e15
                && ((k as i64) as f64 * scale).to_bits() == x.to_bits())
            .then_some(k as i64)
        };
        let misses = xs.iter().filter(|&&x| count(x).is_none()).count();
        if scale == 0.0 || !scale.is_finite() || misses * 8 > xs.len() {
            return Self::f64s(name, xs);
        }
        let mut c = Self::new(name, Encoding::Scaled);
        c.scale_bits = scale.to_bits();
        c.set_counts(xs, count);
        c
    }

    /// Stores the integer count of each value, escaping the values without one (their slot
    /// repeats the previous count, which costs nothing).
    fn set_counts(&mut self, xs: &[f64], count: impl Fn(f64) -> Option<i64>) {
        let mut prev = 0i64;
        let ks: Vec<i64> = xs
            .iter()
            .enumerate()
            .map(|(i, &x)| match count(x) {
                Some(k) => {
                    prev = k;
                    k
                }
                None => {
                    self.escape_index.push(i as u64);
                    self.escape_bits.push(x.to_bits());
                    prev
                }
            })
            .collect();
        self.set_keys(ks.into_iter());
    }

    /// Stores `keys` as first or second differences, whichever is shorter.
    fn set_keys(&mut self, keys: impl Iterator<Item = i64>) {
        let d1 = deltas(keys);
        let d2 = deltas(d1.iter().copied());
        (self.delta, self.order) = if varint_bytes(&d2) < varint_bytes(&d1) {
            (d2, 2)
        } else {
            (d1, 1)
        };
    }

    /// The integers the column stores (before its encoding's scaling).
    fn keys(&self) -> Result<Vec<i64>, BlockError> {
        match self.order {
            0 | 1 => Ok(cumsum(&self.delta)),
            2 => Ok(cumsum(&cumsum(&self.delta))),
            o => Err(self.err(format!("delta order {o}, expected 1 or 2"))),
        }
    }

    pub fn ints(name: &str, xs: impl IntoIterator<Item = i64>) -> Self {
        let mut c = Self::new(name, Encoding::Int);
        c.set_keys(xs.into_iter());
        c
    }

    pub fn bytes(name: &str, data: Vec<u8>) -> Self {
        let mut c = Self::new(name, Encoding::Bytes);
        c.bytes = data;
        c
    }

    pub fn f32s(name: &str, xs: &[f32]) -> Self {
        let mut c = Self::new(name, Encoding::F32Bits);
        c.set_keys(xs.iter().map(|x| ordered32(x.to_bits())));
        c
    }

    /// f64 values: as decimal counts when (nearly) all of them are exactly one, else as bits.
    pub fn f64s(name: &str, xs: &[f64]) -> Self {
        let mut best: Option<(usize, i32, bool)> = None;
        'search: for e in EXPONENTS.rev() {
            for mul in [true, false] {
                let misses = xs
                    .iter()
                    .filter(|&&x| decimal_count(x, e, mul).is_none())
                    .count();
                if best.is_none_or(|(m, _, _)| misses < m) {
                    best = Some((misses, e, mul));
                }
                if misses == 0 {
                    break 'search;
                }
            }
        }
        match best {
            Some((misses, e, mul)) if misses * 8 <= xs.len() => {
                let enc = if mul {
                    Encoding::DecimalMul
                } else {
                    Encoding::Decimal
                };
                let mut c = Self::new(name, enc);
                c.scale_exp = e;
                c.set_counts(xs, |x| decimal_count(x, e, mul));
                c
            }
            _ => {
                let mut c = Self::new(name, Encoding::F64Bits);
                c.set_keys(xs.iter().map(|x| ordered64(x.to_bits())));
                c
            }
        }
    }

    fn err(&self, what: impl Into<String>) -> BlockError {
        BlockError::Column {
            column: self.name.clone(),
            what: what.into(),
        }
    }

    fn expect_len(&self, n: usize) -> Result<(), BlockError> {
        if self.delta.len() == n {
            Ok(())
        } else {
            Err(self.err(format!("{} values, expected {n}", self.delta.len())))
        }
    }

    /// The values of an INT column, `n` of them.
    pub fn to_ints(&self, n: usize) -> Result<Vec<i64>, BlockError> {
        if self.encoding != Encoding::Int {
            return Err(self.err(format!("encoding {:?}, expected Int", self.encoding)));
        }
        self.expect_len(n)?;
        self.keys()
    }

    /// The values of a DECIMAL or F64_BITS column, `n` of them, bit-exact.
    pub fn to_f64s(&self, n: usize) -> Result<Vec<f64>, BlockError> {
        self.expect_len(n)?;
        let mut out: Vec<f64> = match self.encoding {
            Encoding::Decimal | Encoding::DecimalMul => {
                let mul = self.encoding == Encoding::DecimalMul;
                if !EXPONENTS.contains(&self.scale_exp) {
                    return Err(self.err(format!(
                        "scale_exp {} outside {EXPONENTS:?}",
                        self.scale_exp
                    )));
                }
                self.keys()?
                    .into_iter()
                    .map(|k| decimal_value(k, self.scale_exp, mul))
                    .collect()
            }
            Encoding::Scaled => {
                let scale = f64::from_bits(self.scale_bits);
                self.keys()?.into_iter().map(|k| k as f64 * scale).collect()
            }
            Encoding::F64Bits => self
                .keys()?
                .into_iter()
                .map(|k| f64::from_bits(unordered64(k)))
                .collect(),
            e => return Err(self.err(format!("encoding {e:?}, expected an f64 encoding"))),
        };
        if self.escape_index.len() != self.escape_bits.len() {
            return Err(self.err("escape_index and escape_bits differ in length"));
        }
        for (&i, &bits) in self.escape_index.iter().zip(&self.escape_bits) {
            let slot = usize::try_from(i)
                .ok()
                .and_then(|i| out.get_mut(i))
                .ok_or_else(|| self.err(format!("escape index {i} beyond {n} values")))?;
            *slot = f64::from_bits(bits);
        }
        Ok(out)
    }

    pub fn to_f32s(&self, n: usize) -> Result<Vec<f32>, BlockError> {
        if self.encoding != Encoding::F32Bits {
            return Err(self.err(format!("encoding {:?}, expected F32Bits", self.encoding)));
        }
        self.expect_len(n)?;
        self.keys()?
            .into_iter()
            .map(|k| {
                unordered32(k)
                    .map(f32::from_bits)
                    .ok_or_else(|| self.err(format!("{k} is not f32 bits")))
            })
            .collect()
    }

    fn encode(&self, out: &mut Vec<u8>, scratch: &mut Vec<u8>) {
        wire::put_bytes(out, 1, self.name.as_bytes());
        wire::put_uint(out, 2, self.encoding as u64);
        wire::put_sint(out, 3, i64::from(self.scale_exp));
        wire::put_packed_sint(out, 4, &self.delta, scratch);
        wire::put_packed_uint(out, 5, &self.escape_index, scratch);
        wire::put_packed_fixed64(out, 6, &self.escape_bits);
        if !self.bytes.is_empty() {
            wire::put_bytes(out, 7, &self.bytes);
        }
        if self.order != 1 {
            wire::put_uint(out, 8, u64::from(self.order));
        }
        if self.scale_bits != 0 {
            wire::put_tag(out, 9, wire::FIXED64);
            out.extend_from_slice(&self.scale_bits.to_le_bytes());
        }
    }

    fn decode(buf: &[u8], base: usize) -> Result<Self, BlockError> {
        let mut c = Self::new("", Encoding::Int);
        let mut r = Reader::new(buf, base);
        let mut raw = Vec::new();
        while let Some((field, v, at)) = r.next_field()? {
            match (field, v) {
                (1, Value::Len(b)) => {
                    c.name = String::from_utf8(b.to_vec())
                        .map_err(|_| wire::wrong(1, "a UTF-8 column name"))?;
                }
                (2, Value::Varint(x)) => {
                    c.encoding =
                        Encoding::from_u64(x).ok_or_else(|| wire::wrong(2, "an encoding 0..=6"))?;
                }
                (3, Value::Varint(x)) => {
                    c.scale_exp = i32::try_from(wire::unzigzag(x))
                        .map_err(|_| wire::wrong(3, "a 32-bit scale exponent"))?;
                }
                (4, v) => {
                    raw.clear();
                    wire::read_varints(v, at, 4, &mut raw)?;
                    c.delta.extend(raw.iter().map(|&x| wire::unzigzag(x)));
                }
                (5, v) => wire::read_varints(v, at, 5, &mut c.escape_index)?,
                (6, v) => wire::read_fixed64s(v, 6, &mut c.escape_bits)?,
                (7, Value::Len(b)) => c.bytes.extend_from_slice(b),
                (8, Value::Varint(x)) => {
                    // proto3's default 0 means first differences, as an absent field does.
                    c.order = u32::try_from(x)
                        .map_err(|_| wire::wrong(8, "a delta order 1 or 2"))?
                        .max(1);
                }
                (9, Value::Fixed64(x)) => c.scale_bits = x,
                (1..=9, _) => return Err(wire::wrong(field, "another wire type").into()),
                _ => {} // unknown fields: a newer writer's additions
            }
        }
        Ok(c)
    }
}

/// `x == k·10^e` exactly (as the decoder computes it) for an integer k that fits.
fn decimal_count(x: f64, e: i32, mul: bool) -> Option<i64> {
    let k = (x * pow10(-e)).round();
    if !k.is_finite() || k.abs() > 9.0e15 {
        return None;
    }
    let k = k as i64;
    (decimal_value(k, e, mul).to_bits() == x.to_bits()).then_some(k)
}

impl Block {
    pub fn column(&self, name: &str) -> Result<&Column, BlockError> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| BlockError::Missing(name.to_owned()))
    }

    /// Index of `s` in the dictionary, adding it when new.
    pub fn intern(&mut self, s: &str) -> i64 {
        match self.dictionary.iter().position(|d| d == s) {
            Some(i) => i as i64,
            None => {
                self.dictionary.push(s.to_owned());
                (self.dictionary.len() - 1) as i64
            }
        }
    }

    pub fn word(&self, index: i64) -> Result<&str, BlockError> {
        usize::try_from(index)
            .ok()
            .and_then(|i| self.dictionary.get(i))
            .map(String::as_str)
            .ok_or_else(|| BlockError::Column {
                column: "dictionary".into(),
                what: format!("index {index} beyond {} entries", self.dictionary.len()),
            })
    }

    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(4096);
        let mut scratch = Vec::with_capacity(2048);
        let mut col = Vec::with_capacity(2048);
        wire::put_uint(&mut out, 1, self.first_tick);
        wire::put_uint(&mut out, 2, u64::from(self.count));
        for d in &self.dictionary {
            wire::put_bytes(&mut out, 3, d.as_bytes());
        }
        for c in &self.columns {
            col.clear();
            c.encode(&mut col, &mut scratch);
            wire::put_bytes(&mut out, 4, &col);
        }
        out
    }

    pub fn decode(buf: &[u8]) -> Result<Self, BlockError> {
        let mut b = Block::default();
        let mut r = Reader::new(buf, 0);
        while let Some((field, v, at)) = r.next_field()? {
            match (field, v) {
                (1, Value::Varint(x)) => b.first_tick = x,
                (2, Value::Varint(x)) => {
                    b.count = u32::try_from(x).map_err(|_| wire::wrong(2, "a 32-bit count"))?;
                }
                (3, Value::Len(s)) => b.dictionary.push(
                    String::from_utf8(s.to_vec())
                        .map_err(|_| wire::wrong(3, "a UTF-8 dictionary entry"))?,
                ),
                (4, Value::Len(s)) => b.columns.push(Column::decode(s, at)?),
                (1..=4, _) => return Err(wire::wrong(field, "another wire type").into()),
                _ => {}
            }
        }
        Ok(b)
    }
}

/// The MCAP schema name of block channels.
pub const BLOCK_SCHEMA_NAME: &str = "gustrig.Block";

/// The `FileDescriptorSet` of `gustrig/block.proto` (the MCAP schema data of block
/// channels), built with the same wire writer:
///
/// ```proto
/// syntax = "proto3";
/// package gustrig;
/// message Column { string name = 1; uint32 encoding = 2; sint32 scale_exp = 3;
///   repeated sint64 delta = 4; repeated uint64 escape_index = 5;
///   repeated fixed64 escape_bits = 6; bytes bytes = 7; uint32 order = 8;
///   fixed64 scale_bits = 9; }
/// message Block { uint64 first_tick = 1; uint32 count = 2; repeated string dictionary = 3;
///   repeated Column columns = 4; }
/// ```
pub fn descriptor_set() -> Vec<u8> {
    // FieldDescriptorProto types and labels (descriptor.proto).
    const UINT64: u64 = 4;
    const FIXED64: u64 = 6;
    const STRING: u64 = 9;
    const MESSAGE: u64 = 11;
    const BYTES: u64 = 12;
    const UINT32: u64 = 13;
    const SINT32: u64 = 17;
    const SINT64: u64 = 18;
    const OPTIONAL: u64 = 1;
    const REPEATED: u64 = 3;
    let field = wire::descriptor_field;
    let message = wire::descriptor_message;
    let column = message(
        "Column",
        &[
            field("name", 1, OPTIONAL, STRING, None),
            field("encoding", 2, OPTIONAL, UINT32, None),
            field("scale_exp", 3, OPTIONAL, SINT32, None),
            field("delta", 4, REPEATED, SINT64, None),
            field("escape_index", 5, REPEATED, UINT64, None),
            field("escape_bits", 6, REPEATED, FIXED64, None),
            field("bytes", 7, OPTIONAL, BYTES, None),
            field("order", 8, OPTIONAL, UINT32, None),
            field("scale_bits", 9, OPTIONAL, FIXED64, None),
        ],
    );
    let block = message(
        "Block",
        &[
            field("first_tick", 1, OPTIONAL, UINT64, None),
            field("count", 2, OPTIONAL, UINT32, None),
            field("dictionary", 3, REPEATED, STRING, None),
            field("columns", 4, REPEATED, MESSAGE, Some(".gustrig.Column")),
        ],
    );
    let mut file = Vec::new();
    wire::put_bytes(&mut file, 1, b"gustrig/block.proto");
    wire::put_bytes(&mut file, 2, b"gustrig");
    wire::put_bytes(&mut file, 4, &column);
    wire::put_bytes(&mut file, 4, &block);
    wire::put_bytes(&mut file, 12, b"proto3");
    let mut set = Vec::new();
    wire::put_bytes(&mut set, 1, &file);
    set
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn round_trip(b: &Block) -> Block {
        Block::decode(&b.encode()).expect("decodes")
    }

    #[test]
    fn sensor_scaled_values_become_decimal_counts() {
        let xs: Vec<f64> = (0..256).map(|k| (k - 100) as f64 * 1e-6).collect();
        let c = Column::f64s("root_displacement_m", &xs);
        assert_eq!(c.encoding, Encoding::DecimalMul);
        assert_eq!(c.scale_exp, -6);
        assert!(c.escape_index.is_empty());
        let back = c.to_f64s(256).expect("f64s");
        assert!(
            xs.iter()
                .zip(&back)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }

    #[test]
    fn a_few_odd_values_are_escaped_and_many_switch_to_bits() {
        let mut xs: Vec<f64> = (0..64).map(|k| k as f64 * 1e-2).collect();
        xs[5] = std::f64::consts::PI;
        let c = Column::f64s("x", &xs);
        assert_eq!(
            (c.encoding, c.escape_index.as_slice()),
            (Encoding::DecimalMul, &[5u64][..])
        );
        let back = c.to_f64s(64).expect("f64s");
        assert_eq!(back[5], std::f64::consts::PI);
        let angles: Vec<f64> = (0..64).map(|k| (k as f64 * 0.1).sin()).collect();
        assert_eq!(Column::f64s("a", &angles).encoding, Encoding::F64Bits);
    }

    #[test]
    fn counts_of_a_dbc_factor_are_stored_as_counts() {
        let scale = std::f64::consts::TAU / 65536.0;
        let xs: Vec<f64> = (0..256)
            .map(|k| ((k * 97) % 65536) as f64 * scale)
            .collect();
        let c = Column::f64s_scaled("cylinder_angle_rad", &xs, scale);
        assert_eq!(c.encoding, Encoding::Scaled);
        assert!(c.escape_index.is_empty());
        let back = Column::decode(
            &{
                let mut v = Vec::new();
                c.encode(&mut v, &mut Vec::new());
                v
            },
            0,
        )
        .expect("decodes")
        .to_f64s(256)
        .expect("f64s");
        assert!(
            xs.iter()
                .zip(&back)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        let smooth: Vec<i64> = (0..256).map(|k| k * k).collect();
        assert_eq!(Column::ints("t", smooth.iter().copied()).order, 2);
    }

    #[test]
    fn errors_name_the_column() {
        let c = Column::ints("segment", [1, 2, 3]);
        let e = c.to_ints(4).expect_err("short");
        assert_eq!(
            e.to_string(),
            "block: column \"segment\": 3 values, expected 4"
        );
        let b = Block::default();
        assert_eq!(
            b.column("tick").expect_err("missing").to_string(),
            "block: no column \"tick\""
        );
    }

    #[test]
    fn the_descriptor_names_both_messages() {
        let d = descriptor_set();
        let s = String::from_utf8_lossy(&d);
        assert!(s.contains("gustrig/block.proto") && s.contains(".gustrig.Column"));
        assert!(s.contains("escape_bits") && s.contains("proto3"));
    }

    fn any_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<f64>(),
            (-100_000i64..100_000).prop_map(|k| k as f64 * 1e-6),
            (-1000i64..1000).prop_map(|k| k as f64 / 100.0),
            Just(-0.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
        ]
    }

    proptest! {
        #[test]
        fn columns_round_trip_bit_for_bit(
            ints in prop::collection::vec(any::<i64>(), 0..300),
            f64s in prop::collection::vec(any_f64(), 0..300),
            f32s in prop::collection::vec(any::<f32>(), 0..300),
            raw in prop::collection::vec(any::<u8>(), 0..300),
            words in prop::collection::vec("[a-z_]{0,12}", 0..4),
            first in any::<u64>(),
        ) {
            let mut b = Block { first_tick: first, count: 7, ..Block::default() };
            for w in &words {
                b.intern(w);
            }
            b.columns.push(Column::ints("i", ints.iter().copied()));
            b.columns.push(Column::f64s("d", &f64s));
            b.columns.push(Column::f64s_scaled("s", &f64s, std::f64::consts::TAU / 65536.0));
            b.columns.push(Column::f32s("f", &f32s));
            b.columns.push(Column::bytes("b", raw.clone()));
            let back = round_trip(&b);
            prop_assert_eq!(back.first_tick, first);
            prop_assert_eq!(&back.dictionary, &b.dictionary);
            prop_assert_eq!(back.column("i").and_then(|c| c.to_ints(ints.len())).ok(), Some(ints.clone()));
            let d = back.column("d").and_then(|c| c.to_f64s(f64s.len())).expect("f64s");
            prop_assert!(d.iter().zip(&f64s).all(|(a, b)| a.to_bits() == b.to_bits()));
            let sc = back.column("s").and_then(|c| c.to_f64s(f64s.len())).expect("scaled");
            prop_assert!(sc.iter().zip(&f64s).all(|(a, b)| a.to_bits() == b.to_bits()));
            let f = back.column("f").and_then(|c| c.to_f32s(f32s.len())).expect("f32s");
            prop_assert!(f.iter().zip(&f32s).all(|(a, b)| a.to_bits() == b.to_bits()));
            prop_assert_eq!(&back.column("b").expect("bytes").bytes, &raw);
        }

        #[test]
        fn arbitrary_bytes_never_panic(data in prop::collection::vec(any::<u8>(), 0..400)) {
            if let Ok(b) = Block::decode(&data) {
                for c in &b.columns {
                    let n = c.delta.len();
                    let _ = c.to_ints(n);
                    let _ = c.to_f64s(n);
                    let _ = c.to_f32s(n);
                }
            }
        }
    }
}
