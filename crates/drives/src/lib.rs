//! rtarm-drives: emulated CiA 402 drives for a simulated arm, as a library
//! (the daemon's tests master it on an in-memory bus) and as the `rtarm-sim`
//! binary on a CAN interface.
//!
//! - [`bank`]: the drive bank, one [`rtarm_canopen::node::DriveNode`] per
//!   axis stepping an `rtarm_plant::Plant` once per SYNC ([`DriveBank`]);
//! - [`faults`]: fault injection, the drive faults of the bank and the
//!   [`faults::FaultyBus`] that drops and delays frames;
//! - [`arm`]: from an arm file to the drives' parameters and the plant's
//!   extras.

pub mod arm;
pub mod bank;
pub mod faults;

pub use arm::DrivesError;
pub use bank::{BankConfig, DriveBank, Event, PLANT_FAILURE_CODE};
