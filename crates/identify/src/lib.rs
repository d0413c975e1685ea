//! rtarm-identify: dynamics identification of serial arms (seed 003 §3).
//!
//! The arm's dynamics are linear in its standard parameters,
//! τ = Y(q, q̇, q̈) φ ([`rtarm_core::dynamics::regressor`]). From that:
//!
//! - [`classes`]: which parameters are identifiable alone, only in
//!   combination, or not at all, for the arm's structure; the base
//!   parameters φ_b = K φ and the regrouping matrix K.
//! - [`excitation`]: finite-Fourier-series trajectories within the joint
//!   limits with a low condition number of the stacked base regressor.
//! - [`estimation`]: base and friction parameters from a log by weighted
//!   least squares, with standard deviations and a validation error.
//! - [`physical`]: physically consistent estimates (every link's
//!   pseudo-inertia positive definite), `rtarm identify --physical`.
//! - [`model_file`]: the identified arm file, a physically valid standard
//!   set that reproduces the estimated base parameters.
//!
//! Offline, std, allocating: nothing here runs on the control cycle. Use
//! `rtarm identify` for the command line.

#![deny(missing_docs)]

pub mod arm;
pub mod classes;
pub mod estimation;
pub mod excitation;
pub mod model_file;
pub mod physical;
pub mod rng;

pub use arm::SerialArm;
pub use classes::{BaseParameters, ParameterClass, StackOptions, base_parameters};

/// Why identification could not run.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum IdentifyError {
    /// The arm is not a serial chain (the Delta's closed form has no regressor here).
    NotSerial(String),
    /// The log cannot be used (format, length).
    BadLog(String),
}

impl std::fmt::Display for IdentifyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IdentifyError::NotSerial(name) => {
                write!(
                    f,
                    "{name} is not a serial arm: identification needs a serial chain"
                )
            }
            IdentifyError::BadLog(why) => write!(f, "log: {why}"),
        }
    }
}

impl std::error::Error for IdentifyError {}
