//! Signal layout and the bit-level codec shared by every message.
//!
//! Every signal on this bus is Intel (little-endian, DBC `@1`) so that the
//! start bit is always the least significant bit and a signal never has to be
//! walked backwards through the byte array, which is where Motorola layouts
//! usually go wrong between tools.

use crate::error::EncodeError;

/// One signal as written in `gustrig.dbc`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalDef {
    /// Name shared by the DBC, the C header and the crosscheck JSON.
    pub name: &'static str,
    /// Bit position of the least significant bit (DBC numbering).
    pub start_bit: u8,
    /// Width in bits, 1..=32 on this bus.
    pub bit_len: u8,
    /// Always `true` here; kept so the table mirrors the DBC field by field.
    pub little_endian: bool,
    /// Two's complement raw value.
    pub signed: bool,
    /// physical = raw * factor + offset
    pub factor: f64,
    pub offset: f64,
    /// Physical range as stated in the DBC.
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
}

impl SignalDef {
    /// Unsigned 8-bit counter or code with unit factor.
    pub(crate) const fn uint(name: &'static str, start_bit: u8, bit_len: u8, max: f64) -> Self {
        Self {
            name,
            start_bit,
            bit_len,
            little_endian: true,
            signed: false,
            factor: 1.0,
            offset: 0.0,
            min: 0.0,
            max,
            unit: "",
        }
    }

    /// Single-bit flag.
    pub(crate) const fn flag(name: &'static str, start_bit: u8) -> Self {
        Self::uint(name, start_bit, 1, 1.0)
    }

    /// Smallest raw value the bit width allows.
    #[must_use]
    pub const fn raw_min(&self) -> i64 {
        if self.signed {
            -(1i64 << (self.bit_len - 1))
        } else {
            0
        }
    }

    /// Largest raw value the bit width allows.
    #[must_use]
    pub const fn raw_max(&self) -> i64 {
        if self.signed {
            (1i64 << (self.bit_len - 1)) - 1
        } else {
            (1i64 << self.bit_len) - 1
        }
    }

    /// Reads the raw value, sign-extended for signed signals.
    #[must_use]
    pub fn read_raw(&self, data: &[u8; 8]) -> i64 {
        let word = u64::from_le_bytes(*data);
        let bits = (word >> self.start_bit) & self.mask();
        if self.signed && bits >> (self.bit_len - 1) & 1 == 1 {
            // Widths are at most 32, so the subtraction cannot overflow.
            bits as i64 - (1i64 << self.bit_len)
        } else {
            bits as i64
        }
    }

    /// Writes a raw value that the caller has already range-checked; bits
    /// above the width are masked off so a bug here can never corrupt a
    /// neighbouring signal.
    pub fn write_raw(&self, data: &mut [u8; 8], raw: i64) {
        let mut word = u64::from_le_bytes(*data);
        let mask = self.mask() << self.start_bit;
        word = (word & !mask) | (((raw as u64) << self.start_bit) & mask);
        *data = word.to_le_bytes();
    }

    /// For unsigned signals of at most 8 bits (counters, codes).
    #[must_use]
    pub fn read_u8(&self, data: &[u8; 8]) -> u8 {
        (self.read_raw(data) & 0xFF) as u8
    }

    #[must_use]
    pub fn read_bool(&self, data: &[u8; 8]) -> bool {
        self.read_raw(data) != 0
    }

    pub fn write_bool(&self, data: &mut [u8; 8], value: bool) {
        self.write_raw(data, i64::from(value));
    }

    /// Raw value converted to physical units.
    #[must_use]
    pub fn raw_to_physical(&self, raw: i64) -> f64 {
        raw as f64 * self.factor + self.offset
    }

    #[must_use]
    pub fn read_physical(&self, data: &[u8; 8]) -> f64 {
        self.raw_to_physical(self.read_raw(data))
    }

    /// Nearest raw value for a physical value, or an error naming this
    /// signal when the value is not finite or does not fit the DBC range.
    pub fn physical_to_raw(&self, value: f64) -> Result<i64, EncodeError> {
        if !value.is_finite() {
            return Err(EncodeError::NotFinite { signal: self.name });
        }
        let raw = round_half_away((value - self.offset) / self.factor);
        let (lo, hi) = self.raw_limits();
        if raw < lo as f64 || raw > hi as f64 {
            return Err(EncodeError::OutOfRange {
                signal: self.name,
                value,
                min: self.raw_to_physical(lo),
                max: self.raw_to_physical(hi),
            });
        }
        Ok(raw as i64)
    }

    /// Like [`Self::physical_to_raw`] but clamps to the range; the flag tells
    /// whether clamping happened (NaN clamps to the raw value nearest zero
    /// physical and counts as clamped).
    #[must_use]
    pub fn physical_to_raw_saturating(&self, value: f64) -> (i64, bool) {
        let (lo, hi) = self.raw_limits();
        if value.is_nan() {
            let zero = round_half_away(-self.offset / self.factor);
            return ((zero as i64).clamp(lo, hi), true);
        }
        let raw = round_half_away((value - self.offset) / self.factor);
        if raw < lo as f64 {
            (lo, true)
        } else if raw > hi as f64 {
            (hi, true)
        } else {
            (raw as i64, false)
        }
    }

    pub fn write_physical(&self, data: &mut [u8; 8], value: f64) -> Result<(), EncodeError> {
        let raw = self.physical_to_raw(value)?;
        self.write_raw(data, raw);
        Ok(())
    }

    /// Raw range allowed by both the bit width and the DBC min/max.
    #[must_use]
    pub fn raw_limits(&self) -> (i64, i64) {
        // The DBC bounds are written as decimals, so allow a hair of slack
        // before deciding that a bound excludes the raw value next to it.
        let slack = 1e-6;
        let a = (self.min - self.offset) / self.factor;
        let b = (self.max - self.offset) / self.factor;
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        let lo = ceil_f64(a - slack).max(self.raw_min() as f64) as i64;
        let hi = floor_f64(b + slack).min(self.raw_max() as f64) as i64;
        (lo, hi)
    }

    const fn mask(&self) -> u64 {
        (1u64 << self.bit_len) - 1
    }
}

// `f64::round`/`floor` live in std, not core; these stand in for them on the
// magnitudes that occur here (|x| far below 2^52, checked by the callers'
// range tests, and large inputs only need to stay out of range).
fn round_half_away(x: f64) -> f64 {
    if x >= 0.0 {
        floor_f64(x + 0.5)
    } else {
        -floor_f64(-x + 0.5)
    }
}

fn floor_f64(x: f64) -> f64 {
    if x.abs() >= 4_503_599_627_370_496.0 {
        // Already integral (or infinite) at this magnitude.
        return x;
    }
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

fn ceil_f64(x: f64) -> f64 {
    -floor_f64(-x)
}

#[cfg(test)]
mod tests {
    use super::*;

    const S12: SignalDef = SignalDef {
        name: "s12",
        start_bit: 10,
        bit_len: 12,
        little_endian: true,
        signed: true,
        factor: 0.5,
        offset: 1.0,
        min: -1023.0,
        max: 1024.5,
        unit: "x",
    };

    #[test]
    fn raw_roundtrip_across_byte_boundary() {
        for raw in [-2048, -1, 0, 1, 2047] {
            let mut d = [0xAAu8; 8];
            S12.write_raw(&mut d, raw);
            assert_eq!(S12.read_raw(&d), raw);
            // Neighbouring bits untouched.
            let word = u64::from_le_bytes(d);
            let outside = word & !(0xFFFu64 << 10);
            assert_eq!(outside, u64::from_le_bytes([0xAA; 8]) & !(0xFFFu64 << 10));
        }
    }

    #[test]
    fn physical_range_errors_name_signal() {
        assert_eq!(S12.physical_to_raw(1.0), Ok(0));
        assert_eq!(S12.physical_to_raw(1024.5), Ok(2047));
        assert!(matches!(
            S12.physical_to_raw(1025.0),
            Err(EncodeError::OutOfRange { signal: "s12", .. })
        ));
        assert_eq!(
            S12.physical_to_raw(f64::NAN),
            Err(EncodeError::NotFinite { signal: "s12" })
        );
        assert_eq!(S12.physical_to_raw_saturating(1e9), (2047, true));
        assert_eq!(S12.physical_to_raw_saturating(-1e9), (-2048, true));
        assert_eq!(S12.physical_to_raw_saturating(f64::NAN), (-2, true));
    }

    #[test]
    fn rounding_helpers() {
        assert_eq!(round_half_away(2.5), 3.0);
        assert_eq!(round_half_away(-2.5), -3.0);
        assert_eq!(round_half_away(-0.4), 0.0);
        assert_eq!(floor_f64(-1.5), -2.0);
        assert_eq!(ceil_f64(-1.5), -1.0);
        assert_eq!(floor_f64(1e300), 1e300);
    }
}
