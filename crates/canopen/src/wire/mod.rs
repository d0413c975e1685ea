//! Wire layer: byte views and their meaning, one module per CANopen frame type.
//!
//! Each module follows the smoltcp `wire` pattern:
//!
//! * a *view* (`NmtFrame<T>`, `SdoFrame<T>`, ...) over the data bytes of a
//!   frame, generic over `T: AsRef<[u8]>` (read) and `T: AsMut<[u8]>`
//!   (write), with `new_unchecked`, `new_checked`, `check_len`, getters and
//!   `set_*` setters. Only the views know byte positions and byte order
//!   (CANopen is little-endian);
//! * a *Repr* (`NmtRepr`, `SdoRequest`, ...) holding the parsed meaning, with
//!   `parse`, `buffer_len` and `emit`, plus `from_frame`/`to_frame` helpers
//!   that also check and build the COB-ID.
//!
//! # Contract
//!
//! Once `check_len` (or `new_checked`) has succeeded, no accessor of a view
//! panics. `parse` never panics on any input; codes it does not know become
//! `Unknown(u8)` variants instead of errors where the frame is still
//! well-formed, so that receivers can count and report them.

pub mod cob_id;
pub mod emcy;
pub mod heartbeat;
pub mod nmt;
pub mod pdo;
pub mod sdo;
pub mod sync;

use core::fmt;

/// Why a frame could not be parsed or emitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// The frame has the wrong number of data bytes for its type.
    WrongLength,
    /// The frame's identifier is not the one this frame type uses.
    WrongId,
    /// The bytes have the right length but violate the frame's rules
    /// (e.g. a SYNC counter of 0, an NMT command to node 200).
    Malformed,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::WrongLength => f.write_str("wrong frame length"),
            Error::WrongId => f.write_str("wrong COB-ID for this frame type"),
            Error::Malformed => f.write_str("malformed frame"),
        }
    }
}

impl core::error::Error for Error {}

/// Result of wire-level operations.
pub type Result<T> = core::result::Result<T, Error>;

/// Read a little-endian u16 at `at`; the caller has checked the length.
pub(crate) fn get_u16(data: &[u8], at: usize) -> u16 {
    match data.get(at..at + 2) {
        Some(&[a, b]) => u16::from_le_bytes([a, b]),
        _ => 0,
    }
}

/// Read a little-endian u32 at `at`; the caller has checked the length.
pub(crate) fn get_u32(data: &[u8], at: usize) -> u32 {
    match data.get(at..at + 4) {
        Some(&[a, b, c, d]) => u32::from_le_bytes([a, b, c, d]),
        _ => 0,
    }
}

/// Read the byte at `at`; the caller has checked the length.
pub(crate) fn get_u8(data: &[u8], at: usize) -> u8 {
    data.get(at).copied().unwrap_or(0)
}

/// Write bytes at `at`; the caller has checked the length.
pub(crate) fn put(data: &mut [u8], at: usize, bytes: &[u8]) {
    if let Some(dst) = data.get_mut(at..at + bytes.len()) {
        dst.copy_from_slice(bytes);
    }
}
