//! SDO layer: the expedited [`Client`] (master side) and [`Server`] (drive
//! side) state machines, and the [`ObjectDictionary`] trait the server
//! reads and writes through.
//!
//! Only expedited transfers (1..=4 bytes) are implemented; a server answers
//! segmented and block requests with abort `0x0504_0001`.

mod client;
mod server;

pub use crate::wire::sdo::{AbortCode, Mux, Value};
pub use client::{Client, Completion, SdoError};
pub use server::Server;

/// The object dictionary an SDO [`Server`] (and the PDO machinery) exposes.
///
/// Implementations return the CiA 301 abort code for each failure:
/// [`AbortCode::NO_OBJECT`] (0x0602_0000) for an unknown index,
/// [`AbortCode::NO_SUB`] (0x0609_0011) for an unknown sub-index,
/// [`AbortCode::READ_ONLY`] (0x0601_0002) for writes to constants,
/// [`AbortCode::WRITE_ONLY`] for reads of commands, the `Value::as_*`
/// size errors (0x0607_0012/13) for a wrong size, and value-range codes.
pub trait ObjectDictionary {
    /// Read object `index:sub`.
    fn read(&mut self, index: u16, sub: u8) -> Result<Value, AbortCode>;

    /// Write `value` to object `index:sub`.
    fn write(&mut self, index: u16, sub: u8, value: Value) -> Result<(), AbortCode>;
}

impl<D: ObjectDictionary + ?Sized> ObjectDictionary for &mut D {
    fn read(&mut self, index: u16, sub: u8) -> Result<Value, AbortCode> {
        (**self).read(index, sub)
    }
    fn write(&mut self, index: u16, sub: u8, value: Value) -> Result<(), AbortCode> {
        (**self).write(index, sub, value)
    }
}
