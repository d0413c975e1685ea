//! The classic CAN data frame as this crate sees it: an 11-bit identifier,
//! a length of 0..=8 and eight data bytes.
//!
//! [`CanFrame`] only carries bytes; their meaning lives in [`crate::wire`].
//! Its fields are private so that the invariants `id <= 0x7FF` and `len <= 8`
//! hold for every value, which is what lets the wire views index `data()`
//! after a length check without panicking.

use core::fmt;

/// Largest 11-bit identifier.
pub const MAX_ID: u16 = 0x7FF;

/// A classic CAN 2.0A data frame (11-bit id, up to 8 data bytes).
///
/// Remote frames, extended ids and CAN FD are not part of the CANopen
/// subset rtarm uses; transports drop them and count them.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CanFrame {
    id: u16,
    len: u8,
    data: [u8; 8],
}

/// Why a [`CanFrame`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FrameError {
    /// The identifier does not fit in 11 bits.
    IdOutOfRange,
    /// More than 8 data bytes.
    TooLong,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::IdOutOfRange => f.write_str("CAN id does not fit in 11 bits"),
            FrameError::TooLong => f.write_str("more than 8 data bytes"),
        }
    }
}

impl core::error::Error for FrameError {}

impl CanFrame {
    /// A frame with identifier `id` carrying `data`.
    pub fn new(id: u16, data: &[u8]) -> Result<CanFrame, FrameError> {
        if id > MAX_ID {
            return Err(FrameError::IdOutOfRange);
        }
        let mut frame = CanFrame {
            id,
            len: 0,
            data: [0; 8],
        };
        match frame.data.get_mut(..data.len()) {
            Some(dst) => dst.copy_from_slice(data),
            None => return Err(FrameError::TooLong),
        }
        frame.len = data.len() as u8;
        Ok(frame)
    }

    /// A frame with identifier `id`, `len` bytes long, all data bytes zero.
    /// Used by the `Repr::emit` helpers, which then fill the bytes.
    pub fn zeroed(id: u16, len: usize) -> Result<CanFrame, FrameError> {
        if len > 8 {
            return Err(FrameError::TooLong);
        }
        CanFrame::new(id, &[0; 8][..len])
    }

    /// The 11-bit identifier.
    pub fn id(&self) -> u16 {
        self.id
    }

    /// Number of data bytes, 0..=8.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// True for a frame without data bytes (e.g. SYNC without counter).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The `len()` data bytes.
    pub fn data(&self) -> &[u8] {
        // `len <= 8` is an invariant of every constructor.
        self.data.get(..self.len()).unwrap_or(&[])
    }

    /// The `len()` data bytes, mutable.
    pub fn data_mut(&mut self) -> &mut [u8] {
        let len = self.len();
        self.data.get_mut(..len).unwrap_or(&mut [])
    }
}

impl fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CanFrame({:03X} [{}]", self.id, self.len)?;
        for b in self.data() {
            write!(f, " {b:02X}")?;
        }
        f.write_str(")")
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn construction_checks_id_and_length() {
        let f = CanFrame::new(0x601, &[1, 2, 3]).unwrap();
        assert_eq!(f.id(), 0x601);
        assert_eq!(f.data(), &[1, 2, 3]);
        assert_eq!(CanFrame::new(0x800, &[]), Err(FrameError::IdOutOfRange));
        assert_eq!(CanFrame::new(0x1, &[0; 9]), Err(FrameError::TooLong));
        assert_eq!(CanFrame::zeroed(0x80, 0).unwrap().len(), 0);
        assert_eq!(CanFrame::zeroed(0x80, 9), Err(FrameError::TooLong));
    }
}
