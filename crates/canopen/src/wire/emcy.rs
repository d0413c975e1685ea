//! Emergency (COB-ID 0x080 + node): 8 bytes.
//!
//! ```text
//! bytes 0-1  emergency error code (CiA 301/402), little-endian; 0x0000 = error reset
//! byte 2     error register (object 0x1001)
//! bytes 3-7  manufacturer-specific error field
//! ```

use super::{Error, Result, get_u8, get_u16, put};
use crate::frame::CanFrame;
use crate::wire::cob_id::NodeId;

/// Data length of an EMCY frame.
pub const EMCY_LEN: usize = 8;

mod field {
    pub const CODE: usize = 0;
    pub const REGISTER: usize = 2;
    pub const VENDOR: core::ops::Range<usize> = 3..8;
}

/// Byte view of an EMCY frame's 8 data bytes.
#[derive(Debug, Clone, Copy)]
pub struct EmcyFrame<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> EmcyFrame<T> {
    /// Wrap without checking the length.
    pub const fn new_unchecked(buffer: T) -> EmcyFrame<T> {
        EmcyFrame { buffer }
    }

    /// Wrap and [`check_len`](Self::check_len).
    pub fn new_checked(buffer: T) -> Result<EmcyFrame<T>> {
        let f = EmcyFrame::new_unchecked(buffer);
        f.check_len()?;
        Ok(f)
    }

    /// EMCY frames are exactly 8 bytes.
    pub fn check_len(&self) -> Result<()> {
        if self.buffer.as_ref().len() == EMCY_LEN {
            Ok(())
        } else {
            Err(Error::WrongLength)
        }
    }

    /// Emergency error code.
    pub fn error_code(&self) -> u16 {
        get_u16(self.buffer.as_ref(), field::CODE)
    }

    /// Error register (0x1001).
    pub fn error_register(&self) -> u8 {
        get_u8(self.buffer.as_ref(), field::REGISTER)
    }

    /// Manufacturer-specific bytes.
    pub fn vendor(&self) -> [u8; 5] {
        let mut out = [0; 5];
        if let Some(src) = self.buffer.as_ref().get(field::VENDOR) {
            out.copy_from_slice(src);
        }
        out
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> EmcyFrame<T> {
    /// Set the emergency error code.
    pub fn set_error_code(&mut self, v: u16) {
        put(self.buffer.as_mut(), field::CODE, &v.to_le_bytes());
    }
    /// Set the error register.
    pub fn set_error_register(&mut self, v: u8) {
        put(self.buffer.as_mut(), field::REGISTER, &[v]);
    }
    /// Set the manufacturer-specific bytes.
    pub fn set_vendor(&mut self, v: [u8; 5]) {
        put(self.buffer.as_mut(), field::VENDOR.start, &v);
    }
}

/// A parsed emergency message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmcyRepr {
    /// Emergency error code; 0x0000 means "error reset / no error".
    pub error_code: u16,
    /// Error register (0x1001).
    pub error_register: u8,
    /// Manufacturer-specific error field.
    pub vendor: [u8; 5],
}

impl EmcyRepr {
    /// Error code meaning "error reset or no error".
    pub const NO_ERROR: u16 = 0x0000;

    /// True for the "error reset / no error" message.
    pub const fn is_reset(&self) -> bool {
        self.error_code == EmcyRepr::NO_ERROR
    }

    /// Parse a view.
    pub fn parse<T: AsRef<[u8]>>(frame: &EmcyFrame<T>) -> Result<EmcyRepr> {
        frame.check_len()?;
        Ok(EmcyRepr {
            error_code: frame.error_code(),
            error_register: frame.error_register(),
            vendor: frame.vendor(),
        })
    }

    /// Always [`EMCY_LEN`].
    pub const fn buffer_len(&self) -> usize {
        EMCY_LEN
    }

    /// Write into an 8-byte view.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, frame: &mut EmcyFrame<T>) {
        frame.set_error_code(self.error_code);
        frame.set_error_register(self.error_register);
        frame.set_vendor(self.vendor);
    }

    /// Parse a CAN frame (0x081..=0x0FF), returning the producer too.
    pub fn from_frame(frame: &CanFrame) -> Result<(NodeId, EmcyRepr)> {
        if frame.id() & 0x780 != 0x080 {
            return Err(Error::WrongId);
        }
        let node = NodeId::new((frame.id() & 0x7F) as u8).map_err(|_| Error::WrongId)?;
        Ok((node, EmcyRepr::parse(&EmcyFrame::new_checked(frame.data())?)?))
    }

    /// Build the CAN frame sent by `node`.
    pub fn to_frame(&self, node: NodeId) -> CanFrame {
        let mut frame = CanFrame::zeroed(0x080 + u16::from(node.raw()), EMCY_LEN).unwrap_or_default();
        self.emit(&mut EmcyFrame::new_unchecked(frame.data_mut()));
        frame
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn golden_bytes() {
        let node = NodeId::new(2).unwrap();
        // 0x2310: continuous over-current; register 0x03 (generic + current).
        let f = CanFrame::new(0x082, &[0x10, 0x23, 0x03, 1, 2, 3, 4, 5]).unwrap();
        let (n, repr) = EmcyRepr::from_frame(&f).unwrap();
        assert_eq!(n, node);
        assert_eq!(
            repr,
            EmcyRepr {
                error_code: 0x2310,
                error_register: 0x03,
                vendor: [1, 2, 3, 4, 5]
            }
        );
        assert!(!repr.is_reset());
        assert_eq!(repr.to_frame(node), f);
        let reset = CanFrame::new(0x082, &[0; 8]).unwrap();
        assert!(EmcyRepr::from_frame(&reset).unwrap().1.is_reset());
    }

    #[test]
    fn bad_frames() {
        let f = |id, d: &[u8]| EmcyRepr::from_frame(&CanFrame::new(id, d).unwrap());
        assert_eq!(f(0x082, &[0x10, 0x23, 0x03]), Err(Error::WrongLength));
        assert_eq!(f(0x080, &[0; 8]), Err(Error::WrongId)); // that is SYNC
        assert_eq!(f(0x182, &[0; 8]), Err(Error::WrongId));
    }
}
