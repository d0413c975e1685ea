//! Expedited SDO (client→drive 0x600 + node, drive→client 0x580 + node):
//! always 8 data bytes.
//!
//! ```text
//! byte 0     command: ccs/scs << 5 | n << 2 | e << 1 | s
//!            (n = 4 - data size, e = expedited, s = size indicated)
//! bytes 1-2  object index, little-endian
//! byte 3     sub-index
//! bytes 4-7  data (expedited, little-endian) or abort code (u32)
//! ```
//!
//! Client requests: download 0x23/0x27/0x2B/0x2F (4/3/2/1 bytes), upload
//! 0x40, abort 0x80. Server responses: download ack 0x60, upload
//! 0x43/0x47/0x4B/0x4F (4/3/2/1 bytes), abort 0x80. Segmented and block
//! transfers are not supported: their command bytes parse as `Other` so that
//! the server can answer with an abort.

use super::{Error, Result, get_u8, get_u16, get_u32, put};
use crate::frame::CanFrame;
use crate::wire::cob_id::NodeId;
use core::fmt;

/// Data length of every SDO frame.
pub const SDO_LEN: usize = 8;

/// An SDO abort code (CiA 301 table 22). Unknown codes are kept as they are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// Toggle bit not alternated.
    pub const TOGGLE_BIT: AbortCode = AbortCode(0x0503_0000);
    /// SDO protocol timed out.
    pub const TIMEOUT: AbortCode = AbortCode(0x0504_0000);
    /// Client/server command specifier not valid or unknown.
    pub const INVALID_COMMAND: AbortCode = AbortCode(0x0504_0001);
    /// Out of memory.
    pub const OUT_OF_MEMORY: AbortCode = AbortCode(0x0504_0005);
    /// Unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: AbortCode = AbortCode(0x0601_0000);
    /// Attempt to read a write-only object.
    pub const WRITE_ONLY: AbortCode = AbortCode(0x0601_0001);
    /// Attempt to write a read-only object.
    pub const READ_ONLY: AbortCode = AbortCode(0x0601_0002);
    /// Object does not exist in the object dictionary.
    pub const NO_OBJECT: AbortCode = AbortCode(0x0602_0000);
    /// Object cannot be mapped to the PDO.
    pub const NOT_MAPPABLE: AbortCode = AbortCode(0x0604_0041);
    /// The number and length of the objects to be mapped would exceed the PDO length.
    pub const PDO_TOO_LONG: AbortCode = AbortCode(0x0604_0042);
    /// General parameter incompatibility (e.g. a heartbeat consumer entry
    /// for a node already watched).
    pub const PARAMETER_INCOMPATIBLE: AbortCode = AbortCode(0x0604_0043);
    /// General internal incompatibility in the device.
    pub const INCOMPATIBLE: AbortCode = AbortCode(0x0604_0047);
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: AbortCode = AbortCode(0x0607_0010);
    /// Data type does not match, length of service parameter too high.
    pub const TOO_LONG: AbortCode = AbortCode(0x0607_0012);
    /// Data type does not match, length of service parameter too low.
    pub const TOO_SHORT: AbortCode = AbortCode(0x0607_0013);
    /// Sub-index does not exist.
    pub const NO_SUB: AbortCode = AbortCode(0x0609_0011);
    /// Invalid value for parameter (download only).
    pub const INVALID_VALUE: AbortCode = AbortCode(0x0609_0030);
    /// Value of parameter written too high.
    pub const VALUE_TOO_HIGH: AbortCode = AbortCode(0x0609_0031);
    /// Value of parameter written too low.
    pub const VALUE_TOO_LOW: AbortCode = AbortCode(0x0609_0032);
    /// General error.
    pub const GENERAL: AbortCode = AbortCode(0x0800_0000);
    /// Data cannot be transferred or stored to the application.
    pub const CANNOT_STORE: AbortCode = AbortCode(0x0800_0020);
    /// Data cannot be transferred because of the present device state.
    pub const DEVICE_STATE: AbortCode = AbortCode(0x0800_0022);
}

impl fmt::Display for AbortCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "SDO abort {:#010x}", self.0)
    }
}

/// An object dictionary address: index and sub-index ("multiplexer").
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Mux {
    /// Object index.
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
}

impl Mux {
    /// `index:sub`.
    pub const fn new(index: u16, sub: u8) -> Mux {
        Mux { index, sub }
    }
}

/// An expedited SDO value: 1..=4 little-endian bytes. The wire carries only
/// the size, never the type, so this is what object dictionaries read and
/// write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Value {
    len: u8,
    bytes: [u8; 4],
}

impl Value {
    /// From 1..=4 little-endian bytes; `None` for other lengths.
    pub fn from_bytes(bytes: &[u8]) -> Option<Value> {
        let mut v = Value {
            len: bytes.len() as u8,
            bytes: [0; 4],
        };
        if bytes.is_empty() {
            return None;
        }
        v.bytes.get_mut(..bytes.len())?.copy_from_slice(bytes);
        Some(v)
    }

    /// Zero-extended raw value of `len` bytes (`len` clamped to 1..=4).
    pub fn from_raw(raw: u32, len: usize) -> Value {
        Value {
            len: len.clamp(1, 4) as u8,
            bytes: raw.to_le_bytes(),
        }
        .masked()
    }

    fn masked(mut self) -> Value {
        for (i, b) in self.bytes.iter_mut().enumerate() {
            if i >= usize::from(self.len) {
                *b = 0;
            }
        }
        self
    }

    /// UNSIGNED8.
    pub const fn u8(v: u8) -> Value {
        Value {
            len: 1,
            bytes: [v, 0, 0, 0],
        }
    }
    /// UNSIGNED16.
    pub const fn u16(v: u16) -> Value {
        let b = v.to_le_bytes();
        Value {
            len: 2,
            bytes: [b[0], b[1], 0, 0],
        }
    }
    /// UNSIGNED32.
    pub const fn u32(v: u32) -> Value {
        Value {
            len: 4,
            bytes: v.to_le_bytes(),
        }
    }
    /// INTEGER8.
    pub const fn i8(v: i8) -> Value {
        Value::u8(v as u8)
    }
    /// INTEGER16.
    pub const fn i16(v: i16) -> Value {
        Value::u16(v as u16)
    }
    /// INTEGER32.
    pub const fn i32(v: i32) -> Value {
        Value::u32(v as u32)
    }

    /// Size in bytes, 1..=4.
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Always false: a value has at least one byte.
    pub const fn is_empty(&self) -> bool {
        false
    }

    /// The `len()` little-endian bytes.
    pub fn bytes(&self) -> &[u8] {
        self.bytes.get(..self.len()).unwrap_or(&[])
    }

    /// Zero-extended to 32 bits.
    pub const fn raw(&self) -> u32 {
        u32::from_le_bytes(self.bytes)
    }

    fn expect_len(&self, n: usize) -> core::result::Result<u32, AbortCode> {
        match self.len().cmp(&n) {
            core::cmp::Ordering::Equal => Ok(self.raw()),
            core::cmp::Ordering::Greater => Err(AbortCode::TOO_LONG),
            core::cmp::Ordering::Less => Err(AbortCode::TOO_SHORT),
        }
    }

    /// As UNSIGNED8, or the abort code for a size mismatch.
    pub fn as_u8(&self) -> core::result::Result<u8, AbortCode> {
        self.expect_len(1).map(|r| r as u8)
    }
    /// As UNSIGNED16, or the abort code for a size mismatch.
    pub fn as_u16(&self) -> core::result::Result<u16, AbortCode> {
        self.expect_len(2).map(|r| r as u16)
    }
    /// As UNSIGNED32, or the abort code for a size mismatch.
    pub fn as_u32(&self) -> core::result::Result<u32, AbortCode> {
        self.expect_len(4)
    }
    /// As INTEGER8, or the abort code for a size mismatch.
    pub fn as_i8(&self) -> core::result::Result<i8, AbortCode> {
        self.expect_len(1).map(|r| r as u8 as i8)
    }
    /// As INTEGER16, or the abort code for a size mismatch.
    pub fn as_i16(&self) -> core::result::Result<i16, AbortCode> {
        self.expect_len(2).map(|r| r as u16 as i16)
    }
    /// As INTEGER32, or the abort code for a size mismatch.
    pub fn as_i32(&self) -> core::result::Result<i32, AbortCode> {
        self.expect_len(4).map(|r| r as i32)
    }
}

mod field {
    pub const COMMAND: usize = 0;
    pub const INDEX: usize = 1;
    pub const SUB: usize = 3;
    pub const DATA: usize = 4;
}

/// Byte view of an SDO frame's 8 data bytes.
#[derive(Debug, Clone, Copy)]
pub struct SdoFrame<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> SdoFrame<T> {
    /// Wrap without checking the length.
    pub const fn new_unchecked(buffer: T) -> SdoFrame<T> {
        SdoFrame { buffer }
    }

    /// Wrap and [`check_len`](Self::check_len).
    pub fn new_checked(buffer: T) -> Result<SdoFrame<T>> {
        let f = SdoFrame::new_unchecked(buffer);
        f.check_len()?;
        Ok(f)
    }

    /// SDO frames are exactly 8 bytes.
    pub fn check_len(&self) -> Result<()> {
        if self.buffer.as_ref().len() == SDO_LEN {
            Ok(())
        } else {
            Err(Error::WrongLength)
        }
    }

    /// Command byte.
    pub fn command(&self) -> u8 {
        get_u8(self.buffer.as_ref(), field::COMMAND)
    }

    /// Command specifier, bits 7..5 of the command byte.
    pub fn specifier(&self) -> u8 {
        self.command() >> 5
    }

    /// `n`: number of bytes in the data field that do *not* contain data.
    pub fn unused(&self) -> u8 {
        (self.command() >> 2) & 0x3
    }

    /// `e`: expedited transfer.
    pub fn expedited(&self) -> bool {
        self.command() & 0x2 != 0
    }

    /// `s`: size indicated.
    pub fn size_indicated(&self) -> bool {
        self.command() & 0x1 != 0
    }

    /// Object index (little-endian).
    pub fn index(&self) -> u16 {
        get_u16(self.buffer.as_ref(), field::INDEX)
    }

    /// Sub-index.
    pub fn sub(&self) -> u8 {
        get_u8(self.buffer.as_ref(), field::SUB)
    }

    /// The 4 data bytes.
    pub fn data(&self) -> &[u8] {
        self.buffer.as_ref().get(field::DATA..SDO_LEN).unwrap_or(&[])
    }

    /// Bytes 4..8 as a little-endian u32 (abort code).
    pub fn data_u32(&self) -> u32 {
        get_u32(self.buffer.as_ref(), field::DATA)
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> SdoFrame<T> {
    /// Set the command byte.
    pub fn set_command(&mut self, v: u8) {
        put(self.buffer.as_mut(), field::COMMAND, &[v]);
    }
    /// Set the object index.
    pub fn set_index(&mut self, v: u16) {
        put(self.buffer.as_mut(), field::INDEX, &v.to_le_bytes());
    }
    /// Set the sub-index.
    pub fn set_sub(&mut self, v: u8) {
        put(self.buffer.as_mut(), field::SUB, &[v]);
    }
    /// Set the 4 data bytes (shorter input is zero-padded).
    pub fn set_data(&mut self, v: &[u8]) {
        let mut d = [0u8; 4];
        for (dst, src) in d.iter_mut().zip(v) {
            *dst = *src;
        }
        put(self.buffer.as_mut(), field::DATA, &d);
    }
}

/// Command specifiers (bits 7..5).
mod cs {
    pub const DOWNLOAD: u8 = 1;
    pub const UPLOAD: u8 = 2;
    pub const DOWNLOAD_ACK: u8 = 3;
    pub const ABORT: u8 = 4;
}

fn expedited_value<T: AsRef<[u8]>>(frame: &SdoFrame<T>) -> Option<Value> {
    if !frame.expedited() {
        return None;
    }
    let len = if frame.size_indicated() {
        4 - usize::from(frame.unused())
    } else {
        4
    };
    Value::from_bytes(frame.data().get(..len)?)
}

fn emit_common<T: AsRef<[u8]> + AsMut<[u8]>>(frame: &mut SdoFrame<T>, command: u8, mux: Mux, data: &[u8]) {
    frame.set_command(command);
    frame.set_index(mux.index);
    frame.set_sub(mux.sub);
    frame.set_data(data);
}

fn expedited_command(specifier: u8, value: &Value) -> u8 {
    (specifier << 5) | (((4 - value.len() as u8) & 0x3) << 2) | 0x3
}

/// An SDO request, client → server (COB-ID 0x600 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoRequest {
    /// Expedited download (write) of `value` to `mux`.
    Download {
        /// Target object.
        mux: Mux,
        /// Data to write.
        value: Value,
    },
    /// Upload (read) of `mux`.
    Upload {
        /// Object to read.
        mux: Mux,
    },
    /// Abort the transfer on `mux`.
    Abort {
        /// Object of the aborted transfer.
        mux: Mux,
        /// Why.
        code: AbortCode,
    },
    /// A command this subset does not implement (segmented, block, ...).
    Other {
        /// The raw command byte.
        command: u8,
        /// Object named in the frame.
        mux: Mux,
    },
}

impl SdoRequest {
    /// Parse a view (8 bytes).
    pub fn parse<T: AsRef<[u8]>>(frame: &SdoFrame<T>) -> Result<SdoRequest> {
        frame.check_len()?;
        let mux = Mux::new(frame.index(), frame.sub());
        let other = SdoRequest::Other {
            command: frame.command(),
            mux,
        };
        Ok(match frame.specifier() {
            cs::DOWNLOAD => match expedited_value(frame) {
                Some(value) => SdoRequest::Download { mux, value },
                None => other,
            },
            cs::UPLOAD => SdoRequest::Upload { mux },
            cs::ABORT => SdoRequest::Abort {
                mux,
                code: AbortCode(frame.data_u32()),
            },
            _ => other,
        })
    }

    /// Always [`SDO_LEN`].
    pub const fn buffer_len(&self) -> usize {
        SDO_LEN
    }

    /// The object the request names.
    pub const fn mux(&self) -> Mux {
        match *self {
            SdoRequest::Download { mux, .. }
            | SdoRequest::Upload { mux }
            | SdoRequest::Abort { mux, .. }
            | SdoRequest::Other { mux, .. } => mux,
        }
    }

    /// Write into an 8-byte view.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, frame: &mut SdoFrame<T>) {
        match self {
            SdoRequest::Download { mux, value } => {
                emit_common(frame, expedited_command(cs::DOWNLOAD, value), *mux, value.bytes())
            }
            SdoRequest::Upload { mux } => emit_common(frame, cs::UPLOAD << 5, *mux, &[]),
            SdoRequest::Abort { mux, code } => {
                emit_common(frame, cs::ABORT << 5, *mux, &code.0.to_le_bytes())
            }
            SdoRequest::Other { command, mux } => emit_common(frame, *command, *mux, &[]),
        }
    }

    /// Parse a CAN frame addressed to server `node` (id 0x600 + node).
    pub fn from_frame(frame: &CanFrame, node: NodeId) -> Result<SdoRequest> {
        if frame.id() != 0x600 + u16::from(node.raw()) {
            return Err(Error::WrongId);
        }
        SdoRequest::parse(&SdoFrame::new_checked(frame.data())?)
    }

    /// Build the CAN frame for server `node`.
    pub fn to_frame(&self, node: NodeId) -> CanFrame {
        let mut frame = CanFrame::zeroed(0x600 + u16::from(node.raw()), SDO_LEN).unwrap_or_default();
        self.emit(&mut SdoFrame::new_unchecked(frame.data_mut()));
        frame
    }
}

/// An SDO response, server → client (COB-ID 0x580 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoResponse {
    /// Download acknowledged (0x60).
    DownloadAck {
        /// Object written.
        mux: Mux,
    },
    /// Expedited upload response with the object's value.
    Upload {
        /// Object read.
        mux: Mux,
        /// Its value.
        value: Value,
    },
    /// The server aborted.
    Abort {
        /// Object of the aborted transfer.
        mux: Mux,
        /// Why.
        code: AbortCode,
    },
    /// A response this subset does not implement (segmented, block, ...).
    Other {
        /// The raw command byte.
        command: u8,
        /// Object named in the frame.
        mux: Mux,
    },
}

impl SdoResponse {
    /// Parse a view (8 bytes).
    pub fn parse<T: AsRef<[u8]>>(frame: &SdoFrame<T>) -> Result<SdoResponse> {
        frame.check_len()?;
        let mux = Mux::new(frame.index(), frame.sub());
        let other = SdoResponse::Other {
            command: frame.command(),
            mux,
        };
        Ok(match frame.specifier() {
            cs::DOWNLOAD_ACK => SdoResponse::DownloadAck { mux },
            cs::UPLOAD => match expedited_value(frame) {
                Some(value) => SdoResponse::Upload { mux, value },
                None => other,
            },
            cs::ABORT => SdoResponse::Abort {
                mux,
                code: AbortCode(frame.data_u32()),
            },
            _ => other,
        })
    }

    /// Always [`SDO_LEN`].
    pub const fn buffer_len(&self) -> usize {
        SDO_LEN
    }

    /// The object the response names.
    pub const fn mux(&self) -> Mux {
        match *self {
            SdoResponse::DownloadAck { mux }
            | SdoResponse::Upload { mux, .. }
            | SdoResponse::Abort { mux, .. }
            | SdoResponse::Other { mux, .. } => mux,
        }
    }

    /// Write into an 8-byte view.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, frame: &mut SdoFrame<T>) {
        match self {
            SdoResponse::DownloadAck { mux } => emit_common(frame, cs::DOWNLOAD_ACK << 5, *mux, &[]),
            SdoResponse::Upload { mux, value } => {
                emit_common(frame, expedited_command(cs::UPLOAD, value), *mux, value.bytes())
            }
            SdoResponse::Abort { mux, code } => {
                emit_common(frame, cs::ABORT << 5, *mux, &code.0.to_le_bytes())
            }
            SdoResponse::Other { command, mux } => emit_common(frame, *command, *mux, &[]),
        }
    }

    /// Parse a CAN frame from server `node` (id 0x580 + node).
    pub fn from_frame(frame: &CanFrame, node: NodeId) -> Result<SdoResponse> {
        if frame.id() != 0x580 + u16::from(node.raw()) {
            return Err(Error::WrongId);
        }
        SdoResponse::parse(&SdoFrame::new_checked(frame.data())?)
    }

    /// Build the CAN frame sent by server `node`.
    pub fn to_frame(&self, node: NodeId) -> CanFrame {
        let mut frame = CanFrame::zeroed(0x580 + u16::from(node.raw()), SDO_LEN).unwrap_or_default();
        self.emit(&mut SdoFrame::new_unchecked(frame.data_mut()));
        frame
    }
}

#[cfg(test)]
mod test {
    use super::*;

    const NODE: NodeId = match NodeId::new(5) {
        Ok(n) => n,
        Err(_) => panic!(),
    };

    fn frame(id: u16, bytes: [u8; 8]) -> CanFrame {
        CanFrame::new(id, &bytes).unwrap()
    }

    #[test]
    fn download_requests_golden() {
        // CiA 301: download 0x23/0x27/0x2B/0x2F for 4/3/2/1 bytes, index little-endian.
        let cases = [
            (
                [0x23, 0x00, 0x16, 0x01, 0x10, 0x00, 0x40, 0x60],
                Mux::new(0x1600, 1),
                Value::u32(0x6040_0010),
            ),
            (
                [0x27, 0x34, 0x12, 0x02, 0xAA, 0xBB, 0xCC, 0x00],
                Mux::new(0x1234, 2),
                Value::from_raw(0xCC_BBAA, 3),
            ),
            (
                [0x2B, 0x40, 0x60, 0x00, 0x0F, 0x00, 0x00, 0x00],
                Mux::new(0x6040, 0),
                Value::u16(0x000F),
            ),
            (
                [0x2F, 0x60, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00],
                Mux::new(0x6060, 0),
                Value::i8(10),
            ),
        ];
        for (bytes, mux, value) in cases {
            let f = frame(0x605, bytes);
            let repr = SdoRequest::from_frame(&f, NODE).unwrap();
            assert_eq!(repr, SdoRequest::Download { mux, value });
            assert_eq!(repr.to_frame(NODE), f);
        }
    }

    #[test]
    fn upload_and_abort_requests_golden() {
        let f = frame(0x605, [0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0]);
        let repr = SdoRequest::from_frame(&f, NODE).unwrap();
        assert_eq!(
            repr,
            SdoRequest::Upload {
                mux: Mux::new(0x6041, 0)
            }
        );
        assert_eq!(repr.to_frame(NODE), f);

        let f = frame(0x605, [0x80, 0x41, 0x60, 0x00, 0x00, 0x00, 0x04, 0x05]);
        let repr = SdoRequest::from_frame(&f, NODE).unwrap();
        assert_eq!(
            repr,
            SdoRequest::Abort {
                mux: Mux::new(0x6041, 0),
                code: AbortCode::TIMEOUT
            }
        );
        assert_eq!(repr.to_frame(NODE), f);
    }

    #[test]
    fn responses_golden() {
        let f = frame(0x585, [0x60, 0x00, 0x16, 0x01, 0, 0, 0, 0]);
        let repr = SdoResponse::from_frame(&f, NODE).unwrap();
        assert_eq!(
            repr,
            SdoResponse::DownloadAck {
                mux: Mux::new(0x1600, 1)
            }
        );
        assert_eq!(repr.to_frame(NODE), f);

        // CiA 301: upload reply 0x43/47/4B/4F for 4/3/2/1 bytes.
        let cases = [
            (
                [0x43, 0x64, 0x60, 0x00, 0x78, 0x56, 0x34, 0x12],
                Value::u32(0x1234_5678),
            ),
            (
                [0x47, 0x64, 0x60, 0x00, 0x01, 0x02, 0x03, 0x00],
                Value::from_raw(0x03_0201, 3),
            ),
            (
                [0x4B, 0x64, 0x60, 0x00, 0x37, 0x02, 0x00, 0x00],
                Value::u16(0x0237),
            ),
            ([0x4F, 0x64, 0x60, 0x00, 0xF6, 0x00, 0x00, 0x00], Value::i8(-10)),
        ];
        for (bytes, value) in cases {
            let f = frame(0x585, bytes);
            let repr = SdoResponse::from_frame(&f, NODE).unwrap();
            assert_eq!(
                repr,
                SdoResponse::Upload {
                    mux: Mux::new(0x6064, 0),
                    value
                }
            );
            assert_eq!(repr.to_frame(NODE), f);
        }

        // Abort 0x80 + u32 code little-endian: object does not exist.
        let f = frame(0x585, [0x80, 0x00, 0x20, 0x00, 0x00, 0x00, 0x02, 0x06]);
        let repr = SdoResponse::from_frame(&f, NODE).unwrap();
        assert_eq!(
            repr,
            SdoResponse::Abort {
                mux: Mux::new(0x2000, 0),
                code: AbortCode::NO_OBJECT
            }
        );
        assert_eq!(repr.to_frame(NODE), f);
    }

    #[test]
    fn unsized_and_unsupported_commands() {
        // e=1, s=0: size not indicated, 4 bytes.
        let f = frame(0x605, [0x22, 0x00, 0x20, 0x00, 1, 2, 3, 4]);
        assert_eq!(
            SdoRequest::from_frame(&f, NODE).unwrap(),
            SdoRequest::Download {
                mux: Mux::new(0x2000, 0),
                value: Value::u32(0x0403_0201)
            }
        );
        // Segmented download initiate (e=0) and block commands are `Other`.
        for cmd in [0x21, 0x00, 0xC0, 0xE0] {
            let f = frame(0x605, [cmd, 0x00, 0x20, 0x00, 0, 0, 0, 0]);
            assert_eq!(
                SdoRequest::from_frame(&f, NODE).unwrap(),
                SdoRequest::Other {
                    command: cmd,
                    mux: Mux::new(0x2000, 0)
                }
            );
        }
        let f = frame(0x585, [0x41, 0x00, 0x20, 0x00, 8, 0, 0, 0]);
        assert!(matches!(
            SdoResponse::from_frame(&f, NODE),
            Ok(SdoResponse::Other { command: 0x41, .. })
        ));
    }

    #[test]
    fn bad_frames() {
        let short = CanFrame::new(0x605, &[0x40, 0x00, 0x10, 0x00]).unwrap();
        assert_eq!(SdoRequest::from_frame(&short, NODE), Err(Error::WrongLength));
        let wrong_node = frame(0x606, [0x40, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(SdoRequest::from_frame(&wrong_node, NODE), Err(Error::WrongId));
        assert_eq!(SdoResponse::from_frame(&wrong_node, NODE), Err(Error::WrongId));
    }

    #[test]
    fn value_sizes() {
        assert_eq!(Value::u16(7).as_u8(), Err(AbortCode::TOO_LONG));
        assert_eq!(Value::u16(7).as_u32(), Err(AbortCode::TOO_SHORT));
        assert_eq!(Value::i16(-2).as_i16(), Ok(-2));
        assert_eq!(Value::i32(-2).as_i32(), Ok(-2));
        assert_eq!(Value::from_raw(0xFFFF_FFFF, 2).raw(), 0xFFFF);
        assert_eq!(Value::from_bytes(&[]), None);
        assert_eq!(Value::from_bytes(&[1, 2, 3, 4, 5]), None);
        assert_eq!(Value::from_bytes(&[1, 2]).unwrap().bytes(), &[1, 2]);
    }
}
