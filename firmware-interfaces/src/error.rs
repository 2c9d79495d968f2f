//! Error types for the codec.
//!
//! `Display` is written by hand because `thiserror` would pull `std` into a
//! crate that must also build for the firmware targets.

use core::fmt;

/// Why a [`crate::RawFrame`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawFrameError {
    /// Classic CAN identifiers are 11 bits; anything above 0x7FF is an
    /// extended id and this bus never carries those.
    IdOutOfRange { id: u16 },
    /// Classic CAN carries at most 8 data bytes.
    TooLong { len: usize },
}

impl fmt::Display for RawFrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::IdOutOfRange { id } => {
                write!(f, "CAN id {id:#05x} does not fit in 11 bits (max 0x7ff)")
            }
            Self::TooLong { len } => {
                write!(f, "{len} data bytes exceed the classic CAN limit of 8")
            }
        }
    }
}

impl core::error::Error for RawFrameError {}

/// Why a frame could not be turned into a typed message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// No message in [`crate::MESSAGES`] uses this id.
    UnknownId { id: u16 },
    /// A type-specific decoder was handed another message's frame.
    UnexpectedId { expected: u16, got: u16 },
    /// The DLC differs from the one in the DBC. Lengths are checked exactly:
    /// a short frame would otherwise decode missing bytes as zeros.
    WrongLength { id: u16, expected: u8, got: u8 },
    /// A field holds a raw value that has no meaning (e.g. an enum code that
    /// is not defined in the DBC).
    InvalidValue {
        id: u16,
        signal: &'static str,
        raw: i64,
    },
}

impl DecodeError {
    /// The id of the offending frame, so a receiver can still act on it
    /// (e.g. treat any frame on the emergency-stop id as a stop).
    #[must_use]
    pub fn id(&self) -> u16 {
        match *self {
            Self::UnknownId { id }
            | Self::WrongLength { id, .. }
            | Self::InvalidValue { id, .. } => id,
            Self::UnexpectedId { got, .. } => got,
        }
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownId { id } => write!(f, "unknown CAN id {id:#05x}"),
            Self::UnexpectedId { expected, got } => {
                write!(f, "expected CAN id {expected:#05x}, got {got:#05x}")
            }
            Self::WrongLength { id, expected, got } => write!(
                f,
                "CAN id {id:#05x}: expected {expected} data bytes, got {got}"
            ),
            Self::InvalidValue { id, signal, raw } => write!(
                f,
                "CAN id {id:#05x}, signal `{signal}`: raw value {raw} is not defined"
            ),
        }
    }
}

impl core::error::Error for DecodeError {}

/// Why a typed message could not be packed into a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EncodeError {
    /// The physical value lies outside what the signal can carry. Reported
    /// instead of wrapping, because a wrapped displacement or speed is a
    /// plausible-looking wrong number.
    OutOfRange {
        signal: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    /// NaN or infinity has no raw representation.
    NotFinite { signal: &'static str },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::OutOfRange {
                signal,
                value,
                min,
                max,
            } => write!(
                f,
                "signal `{signal}`: {value} is outside the encodable range [{min}, {max}]"
            ),
            Self::NotFinite { signal } => write!(f, "signal `{signal}`: value is not finite"),
        }
    }
}

impl core::error::Error for EncodeError {}
