//! Payload bytes as hex digit pairs, the way candump, the session log's raw CAN records and
//! `gustrig can decode` write them: one codec, no allocation, so every writer and reader of
//! the text forms agrees on case and on what an error is.

use core::fmt;

/// The value of one hex digit (either case).
pub const fn digit_value(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

/// Bytes displayed as upper-case hex digit pairs, e.g. `format!("{}", Hex(&[0x0A, 0xFF]))` is
/// `0AFF`.
#[derive(Debug, Clone, Copy)]
pub struct Hex<'a>(pub &'a [u8]);

impl fmt::Display for Hex<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for b in self.0 {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// Why hex text is not payload bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HexError {
    /// An odd number of digits: the last byte is half there.
    OddLength {
        /// Digits given.
        digits: usize,
    },
    /// More bytes than the output holds.
    TooLong {
        /// Bytes the digits make.
        bytes: usize,
        /// Bytes the output holds.
        max: usize,
    },
    /// Not a hex digit.
    NotHex {
        /// Its index in the text.
        index: usize,
    },
}

impl fmt::Display for HexError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HexError::OddLength { digits } => write!(
                f,
                "{digits} hex digits: expected pairs (the last byte is half there)"
            ),
            HexError::TooLong { bytes, max } => {
                write!(f, "{bytes} bytes of hex: expected at most {max}")
            }
            HexError::NotHex { index } => {
                write!(f, "character {index} is not a hex digit")
            }
        }
    }
}

/// Writes `bytes` as upper-case digit pairs into `out` (two digits per byte, as [`Hex`]
/// displays them) and returns the digits written; bytes that do not fit are left out.
pub fn encode(bytes: &[u8], out: &mut [u8]) -> usize {
    const DIGITS: &[u8; 16] = b"0123456789ABCDEF";
    let mut n = 0;
    for (b, pair) in bytes.iter().zip(out.chunks_exact_mut(2)) {
        pair[0] = DIGITS[usize::from(b >> 4)];
        pair[1] = DIGITS[usize::from(b & 0x0F)];
        n += 2;
    }
    n
}

/// Decodes hex digit pairs into `out`; returns the number of bytes written.
pub fn decode(text: &[u8], out: &mut [u8]) -> Result<usize, HexError> {
    if let Some(index) = text.iter().position(|&b| digit_value(b).is_none()) {
        return Err(HexError::NotHex { index });
    }
    if !text.len().is_multiple_of(2) {
        return Err(HexError::OddLength { digits: text.len() });
    }
    let bytes = text.len() / 2;
    if bytes > out.len() {
        return Err(HexError::TooLong {
            bytes,
            max: out.len(),
        });
    }
    for (o, pair) in out.iter_mut().zip(text.chunks_exact(2)) {
        // Both are digits: checked above.
        let hi = digit_value(pair[0]).unwrap_or(0);
        let lo = digit_value(pair[1]).unwrap_or(0);
        *o = (hi << 4) | lo;
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::format;
    use std::string::String;

    #[test]
    fn known_values_and_errors() {
        assert_eq!(format!("{}", Hex(&[0x0A, 0xFF, 0x00])), "0AFF00");
        assert_eq!(format!("{}", Hex(&[])), "");
        let mut text = [0u8; 16];
        assert_eq!(encode(&[0x0A, 0xFF, 0x00], &mut text), 6);
        assert_eq!(&text[..6], b"0AFF00");
        assert_eq!(
            encode(&[1, 2, 3], &mut text[..4]),
            4,
            "what does not fit is left out"
        );
        let mut out = [0u8; 8];
        assert_eq!(decode(b"0aFf", &mut out), Ok(2));
        assert_eq!(&out[..2], &[0x0A, 0xFF]);
        assert_eq!(decode(b"", &mut out), Ok(0));
        assert_eq!(
            decode(b"ABC", &mut out),
            Err(HexError::OddLength { digits: 3 })
        );
        assert_eq!(decode(b"0G", &mut out), Err(HexError::NotHex { index: 1 }));
        assert_eq!(
            decode(b"000000000000000000", &mut out),
            Err(HexError::TooLong { bytes: 9, max: 8 })
        );
    }

    proptest! {
        #[test]
        fn encode_then_decode_is_identity(data in proptest::collection::vec(any::<u8>(), 0..=8)) {
            let text: String = format!("{}", Hex(&data));
            prop_assert_eq!(text.len(), 2 * data.len());
            let mut out = [0u8; 8];
            let n = decode(text.as_bytes(), &mut out).expect("own output decodes");
            prop_assert_eq!(&out[..n], &data[..]);
            let mut buf = [0u8; 16];
            let k = encode(&data, &mut buf);
            prop_assert_eq!(&buf[..k], text.as_bytes(), "encode writes what Hex displays");
            let lower = text.to_lowercase();
            let n = decode(lower.as_bytes(), &mut out).expect("lower case decodes");
            prop_assert_eq!(&out[..n], &data[..]);
        }

        #[test]
        fn any_text_decodes_or_errs_without_panic(text in proptest::collection::vec(any::<u8>(), 0..40)) {
            let mut out = [0u8; 8];
            let _ = decode(&text, &mut out);
        }
    }
}
