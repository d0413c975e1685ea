//! SYNC (COB-ID 0x080): no data bytes, or one counter byte 1..=240 when the
//! producer's synchronous counter overflow value (0x1019) is set.

use super::{Error, Result, get_u8};
use crate::frame::CanFrame;

/// COB-ID of SYNC.
pub const SYNC_ID: u16 = 0x080;
/// Largest counter value CiA 301 allows.
pub const MAX_COUNTER: u8 = 240;

/// Byte view of a SYNC frame's data (0 or 1 byte).
#[derive(Debug, Clone, Copy)]
pub struct SyncFrame<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> SyncFrame<T> {
    /// Wrap without checking the length.
    pub const fn new_unchecked(buffer: T) -> SyncFrame<T> {
        SyncFrame { buffer }
    }

    /// Wrap and [`check_len`](Self::check_len).
    pub fn new_checked(buffer: T) -> Result<SyncFrame<T>> {
        let f = SyncFrame::new_unchecked(buffer);
        f.check_len()?;
        Ok(f)
    }

    /// SYNC has 0 or 1 data bytes.
    pub fn check_len(&self) -> Result<()> {
        if self.buffer.as_ref().len() <= 1 {
            Ok(())
        } else {
            Err(Error::WrongLength)
        }
    }

    /// The counter byte, if present.
    pub fn counter(&self) -> Option<u8> {
        let data = self.buffer.as_ref();
        if data.is_empty() {
            None
        } else {
            Some(get_u8(data, 0))
        }
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> SyncFrame<T> {
    /// Set the counter byte (no effect on a 0-byte buffer).
    pub fn set_counter(&mut self, v: u8) {
        if let Some(b) = self.buffer.as_mut().get_mut(0) {
            *b = v;
        }
    }
}

/// A parsed SYNC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncRepr {
    /// Counter 1..=240, `None` for the counter-less SYNC.
    pub counter: Option<u8>,
}

impl SyncRepr {
    /// Parse a view. A counter of 0 or above 240 is [`Error::Malformed`].
    pub fn parse<T: AsRef<[u8]>>(frame: &SyncFrame<T>) -> Result<SyncRepr> {
        frame.check_len()?;
        match frame.counter() {
            Some(c) if c == 0 || c > MAX_COUNTER => Err(Error::Malformed),
            counter => Ok(SyncRepr { counter }),
        }
    }

    /// 0 without counter, 1 with.
    pub const fn buffer_len(&self) -> usize {
        match self.counter {
            Some(_) => 1,
            None => 0,
        }
    }

    /// Write into a view of [`buffer_len`](Self::buffer_len) bytes.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, frame: &mut SyncFrame<T>) {
        if let Some(c) = self.counter {
            frame.set_counter(c);
        }
    }

    /// Parse a whole CAN frame (id must be 0x080).
    pub fn from_frame(frame: &CanFrame) -> Result<SyncRepr> {
        if frame.id() != SYNC_ID {
            return Err(Error::WrongId);
        }
        SyncRepr::parse(&SyncFrame::new_checked(frame.data())?)
    }

    /// Build the CAN frame.
    pub fn to_frame(&self) -> CanFrame {
        let mut frame = CanFrame::zeroed(SYNC_ID, self.buffer_len()).unwrap_or_default();
        self.emit(&mut SyncFrame::new_unchecked(frame.data_mut()));
        frame
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn golden_bytes() {
        for (bytes, counter) in [(&[][..], None), (&[0x01][..], Some(1)), (&[0xF0][..], Some(240))] {
            let frame = CanFrame::new(0x080, bytes).unwrap();
            let repr = SyncRepr::from_frame(&frame).unwrap();
            assert_eq!(repr.counter, counter);
            assert_eq!(repr.to_frame(), frame);
        }
    }

    #[test]
    fn bad_frames() {
        let f = |id, d: &[u8]| SyncRepr::from_frame(&CanFrame::new(id, d).unwrap());
        assert_eq!(f(0x080, &[1, 2]), Err(Error::WrongLength));
        assert_eq!(f(0x080, &[0]), Err(Error::Malformed));
        assert_eq!(f(0x080, &[241]), Err(Error::Malformed));
        assert_eq!(f(0x081, &[]), Err(Error::WrongId));
    }
}
