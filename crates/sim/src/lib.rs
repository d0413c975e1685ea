//! rtarm-sim: the plant simulator.
//!
//! The library part integrates a "true" arm ([`Plant`]) that the controller
//! only knows through its own, imperfect model: forward dynamics of any
//! [`rtarm_core::Dynamics`] by RK4 at ≥ 10 kHz sub-steps, friction the
//! controller's model lacks (Coulomb + viscous + Stribeck, load-dependent
//! gear friction, [`Friction`]), the drives' motor and current limit
//! ([`Drive`]), encoder quantisation, seeded measurement noise and a
//! measurement delay of whole samples. [`run_iteration`] closes the loop in
//! process (no CAN) for fast offline experiments; [`mismatch`] builds the
//! wrong models (e.g. +20 % link inertia).
//!
//! The CAN side (emulated CiA 402 drives on a virtual bus) builds on the
//! same [`Plant`].

pub mod experiments;
pub mod ilc_store;
pub mod mismatch;
mod plant;
mod rng;
mod run;

pub use plant::{Drive, Friction, Plant, PlantConfig, Sensor};
pub use rng::XorShift;
pub use run::{CONTROL_PERIODS, IterationResult, run_iteration};
