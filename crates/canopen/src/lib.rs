//! rtarm-canopen: the CiA 301/402 subset rtarm speaks, as a `no_std`,
//! allocation-free core.
//!
//! Layers, bottom up (after smoltcp):
//!
//! * [`frame`] — [`CanFrame`], 11-bit id and up to 8 bytes;
//! * [`wire`] — byte views and `Repr`s for NMT, SYNC, SDO, PDO, EMCY and
//!   heartbeat frames, plus COB-ID classification;
//! * [`bus`] — the [`CanBus`] transport trait and an in-memory bus on
//!   caller-provided storage;
//! * state machines that take time as input ([`time::Instant`]) and never
//!   read a clock: [`sdo`] client and server, [`nmt`], [`sync`],
//!   [`heartbeat`], [`emcy`], [`pdo`], [`ds402`] (drive side and master-side
//!   enable sequence);
//! * [`remap`] — the master-side PDO remapping by SDO (the writes, in
//!   CiA 301 order);
//! * [`node`] — a complete drive-side node ([`node::DriveNode`]) built from
//!   the above, for the simulator;
//! * [`units`] — encoder counts ↔ rad, per-mille rated torque ↔ N·m.
//!
//! Every receiver counts the frames it ignores (wrong length, unknown id,
//! malformed) in an [`IgnoredFrames`]; no input can make this crate panic.
//!
//! Features: `std` (nothing yet), `socketcan` (a [`CanBus`] on Linux
//! SocketCAN, implies `std`).
//!
//! # Example
//!
//! ```
//! use rtarm_canopen::wire::sdo::{Mux, SdoRequest, Value};
//! use rtarm_canopen::wire::cob_id::NodeId;
//!
//! let node = NodeId::new(1).unwrap();
//! let frame = SdoRequest::Download { mux: Mux::new(0x6060, 0), value: Value::i8(10) }
//!     .to_frame(node);
//! assert_eq!(frame.id(), 0x601);
//! assert_eq!(frame.data(), &[0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0]);
//! ```
#![no_std]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

#[cfg(feature = "std")]
extern crate std;

pub mod bus;
pub mod ds402;
pub mod emcy;
pub mod frame;
pub mod heartbeat;
pub mod nmt;
pub mod node;
pub mod pdo;
pub mod remap;
pub mod sdo;
#[cfg(feature = "socketcan")]
pub mod socketcan;
pub mod stats;
pub mod sync;
pub mod time;
pub mod units;
pub mod wire;

pub use bus::{CanBus, MemoryBus};
pub use frame::CanFrame;
pub use stats::IgnoredFrames;
