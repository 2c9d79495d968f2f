//! The bus-level frame, independent of any message layout.

use crate::error::RawFrameError;

/// Largest classic (11-bit) CAN identifier.
pub const MAX_STANDARD_ID: u16 = 0x7FF;

/// One classic CAN data frame. Fields are private so that every value of this
/// type has an 11-bit id and at most 8 bytes; decoders can rely on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RawFrame {
    id: u16,
    len: u8,
    // Bytes past `len` are kept zero so that equality and hashing only see
    // the payload.
    data: [u8; 8],
}

impl RawFrame {
    /// Builds a frame from an id and up to 8 payload bytes.
    pub fn new(id: u16, payload: &[u8]) -> Result<Self, RawFrameError> {
        if id > MAX_STANDARD_ID {
            return Err(RawFrameError::IdOutOfRange { id });
        }
        if payload.len() > 8 {
            return Err(RawFrameError::TooLong { len: payload.len() });
        }
        let mut data = [0u8; 8];
        data[..payload.len()].copy_from_slice(payload);
        Ok(Self {
            id,
            len: payload.len() as u8,
            data,
        })
    }

    /// Builds a frame from a driver's fixed buffer; bytes past `len` are
    /// ignored.
    pub fn from_parts(id: u16, len: u8, data: [u8; 8]) -> Result<Self, RawFrameError> {
        let len = usize::from(len);
        if len > 8 {
            return Err(RawFrameError::TooLong { len });
        }
        Self::new(id, &data[..len])
    }

    /// For the message table's own ids and DLCs, which a unit test checks;
    /// masking keeps the type's invariant even if that test were skipped.
    pub(crate) const fn trusted(id: u16, len: u8, data: [u8; 8]) -> Self {
        let len = if len > 8 { 8 } else { len };
        let mut masked = [0u8; 8];
        let mut i = 0;
        while i < len as usize {
            masked[i] = data[i];
            i += 1;
        }
        Self {
            id: id & MAX_STANDARD_ID,
            len,
            data: masked,
        }
    }

    #[must_use]
    pub const fn id(&self) -> u16 {
        self.id
    }

    /// Data length code (0..=8).
    #[must_use]
    pub const fn len(&self) -> u8 {
        self.len
    }

    #[must_use]
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The payload, `len` bytes long.
    #[must_use]
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }

    /// All 8 bytes, zero past `len`; what the signal codec works on.
    #[must_use]
    pub const fn padded_data(&self) -> &[u8; 8] {
        &self.data
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_extended_ids_and_long_payloads() {
        assert_eq!(
            RawFrame::new(0x800, &[]),
            Err(RawFrameError::IdOutOfRange { id: 0x800 })
        );
        assert_eq!(
            RawFrame::new(0x100, &[0; 9]),
            Err(RawFrameError::TooLong { len: 9 })
        );
        assert_eq!(
            RawFrame::from_parts(0x100, 9, [0; 8]),
            Err(RawFrameError::TooLong { len: 9 })
        );
    }

    #[test]
    fn bytes_past_len_are_zeroed() {
        let f = RawFrame::from_parts(0x7FF, 2, [1, 2, 3, 4, 5, 6, 7, 8]).expect("valid frame");
        assert_eq!(f.id(), 0x7FF);
        assert_eq!(f.data(), &[1, 2]);
        assert_eq!(f.padded_data(), &[1, 2, 0, 0, 0, 0, 0, 0]);
        assert_eq!(f, RawFrame::new(0x7FF, &[1, 2]).expect("valid frame"));
        assert!(RawFrame::new(0, &[]).expect("valid frame").is_empty());
    }
}
