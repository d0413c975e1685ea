//! NMT node control (COB-ID 0x000): two bytes, command specifier and target
//! node (0 = all nodes).
//!
//! ```text
//! byte 0: command  (0x01 start, 0x02 stop, 0x80 enter pre-operational,
//!                   0x81 reset node, 0x82 reset communication)
//! byte 1: node id  (0 = broadcast, 1..=127)
//! ```

use super::{Error, Result, get_u8};
use crate::frame::CanFrame;

/// NMT command specifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtCommand {
    /// 0x01: start remote node (→ operational).
    Start,
    /// 0x02: stop remote node (→ stopped).
    Stop,
    /// 0x80: enter pre-operational.
    EnterPreOperational,
    /// 0x81: reset node (application and communication).
    ResetNode,
    /// 0x82: reset communication.
    ResetCommunication,
    /// Any other command byte.
    Unknown(u8),
}

impl From<u8> for NmtCommand {
    fn from(b: u8) -> NmtCommand {
        match b {
            0x01 => NmtCommand::Start,
            0x02 => NmtCommand::Stop,
            0x80 => NmtCommand::EnterPreOperational,
            0x81 => NmtCommand::ResetNode,
            0x82 => NmtCommand::ResetCommunication,
            other => NmtCommand::Unknown(other),
        }
    }
}

impl From<NmtCommand> for u8 {
    fn from(c: NmtCommand) -> u8 {
        match c {
            NmtCommand::Start => 0x01,
            NmtCommand::Stop => 0x02,
            NmtCommand::EnterPreOperational => 0x80,
            NmtCommand::ResetNode => 0x81,
            NmtCommand::ResetCommunication => 0x82,
            NmtCommand::Unknown(other) => other,
        }
    }
}

mod field {
    pub const COMMAND: usize = 0;
    pub const NODE: usize = 1;
    pub const LEN: usize = 2;
}

/// Byte view of an NMT frame's data.
#[derive(Debug, Clone, Copy)]
pub struct NmtFrame<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> NmtFrame<T> {
    /// Wrap without checking the length.
    pub const fn new_unchecked(buffer: T) -> NmtFrame<T> {
        NmtFrame { buffer }
    }

    /// Wrap and [`check_len`](Self::check_len).
    pub fn new_checked(buffer: T) -> Result<NmtFrame<T>> {
        let f = NmtFrame::new_unchecked(buffer);
        f.check_len()?;
        Ok(f)
    }

    /// NMT frames are exactly 2 bytes.
    pub fn check_len(&self) -> Result<()> {
        if self.buffer.as_ref().len() == field::LEN {
            Ok(())
        } else {
            Err(Error::WrongLength)
        }
    }

    /// Command specifier byte.
    pub fn command(&self) -> u8 {
        get_u8(self.buffer.as_ref(), field::COMMAND)
    }

    /// Target node byte (0 = all).
    pub fn node(&self) -> u8 {
        get_u8(self.buffer.as_ref(), field::NODE)
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> NmtFrame<T> {
    /// Set the command specifier byte.
    pub fn set_command(&mut self, v: u8) {
        if let Some(b) = self.buffer.as_mut().get_mut(field::COMMAND) {
            *b = v;
        }
    }

    /// Set the target node byte.
    pub fn set_node(&mut self, v: u8) {
        if let Some(b) = self.buffer.as_mut().get_mut(field::NODE) {
            *b = v;
        }
    }
}

/// A parsed NMT command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NmtRepr {
    /// What to do.
    pub command: NmtCommand,
    /// Target node, 0 = all nodes.
    pub node: u8,
}

impl NmtRepr {
    /// Data length of an NMT frame.
    pub const BUFFER_LEN: usize = field::LEN;

    /// Parse a checked view. A node byte above 127 is [`Error::Malformed`].
    pub fn parse<T: AsRef<[u8]>>(frame: &NmtFrame<T>) -> Result<NmtRepr> {
        frame.check_len()?;
        if frame.node() > 127 {
            return Err(Error::Malformed);
        }
        Ok(NmtRepr {
            command: NmtCommand::from(frame.command()),
            node: frame.node(),
        })
    }

    /// Bytes needed by [`emit`](Self::emit).
    pub const fn buffer_len(&self) -> usize {
        field::LEN
    }

    /// Write into a view of at least [`buffer_len`](Self::buffer_len) bytes.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, frame: &mut NmtFrame<T>) {
        frame.set_command(u8::from(self.command));
        frame.set_node(self.node);
    }

    /// True if a node with id `node` must act on this command.
    pub fn addresses(&self, node: u8) -> bool {
        self.node == 0 || self.node == node
    }

    /// Parse a whole CAN frame (id must be 0x000).
    pub fn from_frame(frame: &CanFrame) -> Result<NmtRepr> {
        if frame.id() != 0x000 {
            return Err(Error::WrongId);
        }
        NmtRepr::parse(&NmtFrame::new_checked(frame.data())?)
    }

    /// Build the CAN frame.
    pub fn to_frame(&self) -> CanFrame {
        let mut frame = CanFrame::zeroed(0x000, field::LEN).unwrap_or_default();
        self.emit(&mut NmtFrame::new_unchecked(frame.data_mut()));
        frame
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn golden_bytes() {
        let cases = [
            ([0x01, 0x00], NmtCommand::Start, 0),
            ([0x02, 0x05], NmtCommand::Stop, 5),
            ([0x80, 0x7F], NmtCommand::EnterPreOperational, 127),
            ([0x81, 0x01], NmtCommand::ResetNode, 1),
            ([0x82, 0x00], NmtCommand::ResetCommunication, 0),
            ([0x33, 0x02], NmtCommand::Unknown(0x33), 2),
        ];
        for (bytes, command, node) in cases {
            let frame = CanFrame::new(0x000, &bytes).unwrap();
            let repr = NmtRepr::from_frame(&frame).unwrap();
            assert_eq!(repr, NmtRepr { command, node });
            assert_eq!(repr.to_frame(), frame);
        }
    }

    #[test]
    fn bad_frames() {
        let short = CanFrame::new(0x000, &[0x01]).unwrap();
        assert_eq!(NmtRepr::from_frame(&short), Err(Error::WrongLength));
        let long = CanFrame::new(0x000, &[0x01, 0, 0]).unwrap();
        assert_eq!(NmtRepr::from_frame(&long), Err(Error::WrongLength));
        let other_id = CanFrame::new(0x001, &[0x01, 0]).unwrap();
        assert_eq!(NmtRepr::from_frame(&other_id), Err(Error::WrongId));
        let bad_node = CanFrame::new(0x000, &[0x01, 0x80]).unwrap();
        assert_eq!(NmtRepr::from_frame(&bad_node), Err(Error::Malformed));
        assert!(
            NmtRepr {
                command: NmtCommand::Start,
                node: 0
            }
            .addresses(9)
        );
        assert!(
            !NmtRepr {
                command: NmtCommand::Start,
                node: 3
            }
            .addresses(9)
        );
    }
}
