//! Heartbeat and boot-up (COB-ID 0x700 + node): one byte, the producer's
//! NMT state (0x00 boot-up, 0x04 stopped, 0x05 operational, 0x7F
//! pre-operational).

use super::{Error, Result, get_u8};
use crate::frame::CanFrame;
use crate::wire::cob_id::NodeId;

/// NMT state of a node as reported in its heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtState {
    /// 0x00: boot-up message (sent once after initialisation).
    BootUp,
    /// 0x04: stopped.
    Stopped,
    /// 0x05: operational.
    Operational,
    /// 0x7F: pre-operational.
    PreOperational,
    /// Any other byte.
    Unknown(u8),
}

impl From<u8> for NmtState {
    fn from(b: u8) -> NmtState {
        match b {
            0x00 => NmtState::BootUp,
            0x04 => NmtState::Stopped,
            0x05 => NmtState::Operational,
            0x7F => NmtState::PreOperational,
            other => NmtState::Unknown(other),
        }
    }
}

impl From<NmtState> for u8 {
    fn from(s: NmtState) -> u8 {
        match s {
            NmtState::BootUp => 0x00,
            NmtState::Stopped => 0x04,
            NmtState::Operational => 0x05,
            NmtState::PreOperational => 0x7F,
            NmtState::Unknown(other) => other,
        }
    }
}

/// Byte view of a heartbeat frame's data (1 byte).
#[derive(Debug, Clone, Copy)]
pub struct HeartbeatFrame<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> HeartbeatFrame<T> {
    /// Wrap without checking the length.
    pub const fn new_unchecked(buffer: T) -> HeartbeatFrame<T> {
        HeartbeatFrame { buffer }
    }

    /// Wrap and [`check_len`](Self::check_len).
    pub fn new_checked(buffer: T) -> Result<HeartbeatFrame<T>> {
        let f = HeartbeatFrame::new_unchecked(buffer);
        f.check_len()?;
        Ok(f)
    }

    /// Heartbeats are exactly 1 byte.
    pub fn check_len(&self) -> Result<()> {
        if self.buffer.as_ref().len() == 1 {
            Ok(())
        } else {
            Err(Error::WrongLength)
        }
    }

    /// The state byte.
    pub fn state(&self) -> u8 {
        get_u8(self.buffer.as_ref(), 0)
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> HeartbeatFrame<T> {
    /// Set the state byte.
    pub fn set_state(&mut self, v: u8) {
        if let Some(b) = self.buffer.as_mut().get_mut(0) {
            *b = v;
        }
    }
}

/// A parsed heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeartbeatRepr {
    /// Producer's state.
    pub state: NmtState,
}

impl HeartbeatRepr {
    /// Parse a view.
    pub fn parse<T: AsRef<[u8]>>(frame: &HeartbeatFrame<T>) -> Result<HeartbeatRepr> {
        frame.check_len()?;
        Ok(HeartbeatRepr {
            state: NmtState::from(frame.state()),
        })
    }

    /// Always 1.
    pub const fn buffer_len(&self) -> usize {
        1
    }

    /// Write into a 1-byte view.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, frame: &mut HeartbeatFrame<T>) {
        frame.set_state(u8::from(self.state));
    }

    /// Parse a CAN frame, returning the producer's node id too.
    pub fn from_frame(frame: &CanFrame) -> Result<(NodeId, HeartbeatRepr)> {
        if frame.id() & 0x780 != 0x700 {
            return Err(Error::WrongId);
        }
        let node = NodeId::new((frame.id() & 0x7F) as u8).map_err(|_| Error::WrongId)?;
        Ok((
            node,
            HeartbeatRepr::parse(&HeartbeatFrame::new_checked(frame.data())?)?,
        ))
    }

    /// Build the CAN frame sent by `node`.
    pub fn to_frame(&self, node: NodeId) -> CanFrame {
        let mut frame = CanFrame::zeroed(0x700 + u16::from(node.raw()), 1).unwrap_or_default();
        self.emit(&mut HeartbeatFrame::new_unchecked(frame.data_mut()));
        frame
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn golden_bytes() {
        let node = NodeId::new(4).unwrap();
        for (byte, state) in [
            (0x00, NmtState::BootUp),
            (0x04, NmtState::Stopped),
            (0x05, NmtState::Operational),
            (0x7F, NmtState::PreOperational),
            (0x85, NmtState::Unknown(0x85)),
        ] {
            let f = CanFrame::new(0x704, &[byte]).unwrap();
            let (n, repr) = HeartbeatRepr::from_frame(&f).unwrap();
            assert_eq!((n, repr.state), (node, state));
            assert_eq!(repr.to_frame(node), f);
        }
    }

    #[test]
    fn bad_frames() {
        let f = |id, d: &[u8]| HeartbeatRepr::from_frame(&CanFrame::new(id, d).unwrap());
        assert_eq!(f(0x704, &[]), Err(Error::WrongLength));
        assert_eq!(f(0x704, &[5, 0]), Err(Error::WrongLength));
        assert_eq!(f(0x700, &[5]), Err(Error::WrongId));
        assert_eq!(f(0x604, &[5]), Err(Error::WrongId));
    }
}
