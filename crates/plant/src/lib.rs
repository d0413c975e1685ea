//! rtarm-plant: the in-process plant, a "true" arm that the controller only
//! knows through its own, imperfect model.
//!
//! [`Plant`] integrates the forward dynamics of any [`rtarm_core::Dynamics`]
//! by RK4 at ≥ 10 kHz sub-steps, with friction the controller's model lacks
//! (Coulomb + viscous + Stribeck, load-dependent gear friction,
//! [`Friction`]), the drives' motor and current limit ([`Drive`]), encoder
//! quantisation, seeded measurement noise and a measurement delay of whole
//! samples. [`run`] closes the loop around a law in process (no CAN) for
//! fast offline work ([`closed_loop`]); [`mismatch`] builds wrong models
//! (e.g. +20 % link inertia); [`arm_plant`] holds the rules for what a
//! plant adds to an arm file's rigid model.
//!
//! The emulated CAN drives (`rtarm-drives`) step the same [`Plant`] once
//! per SYNC.

pub mod arm_plant;
pub mod closed_loop;
pub mod mismatch;
mod plant;
mod rng;

pub use arm_plant::{delta_gear_friction_and_sensor, serial_arm_config};
pub use closed_loop::{Failure, RunOptions, RunResult, Trace, run};
pub use plant::{Drive, Friction, Plant, PlantConfig, Sensor};
pub use rng::XorShift;
