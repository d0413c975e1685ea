//! rtarm-core: the arm's dynamics and control, `no_std`, without `alloc`.
//!
//! Everything here runs on the real-time cycle or is built before it:
//! fixed-size linear algebra ([`linalg`]), arm descriptions ([`model`]),
//! the generic recursive Newton–Euler dynamics ([`dynamics`]) and the Delta
//! robot's virtual-work model ([`delta`]). All storage is fixed-size and
//! owned by the caller; nothing allocates, locks or logs.
//!
//! ```
//! use rtarm_core::dynamics::Dynamics;
//! use rtarm_core::linalg::JointVector;
//! use rtarm_core::model::{ArmModel, DhParameters, JointKind, Link, SerialChain};
//! use nalgebra::{Matrix3, Vector3};
//!
//! // A one-link pendulum: 1 kg at 0.5 m, standard DH.
//! let dh = [DhParameters::revolute(0.5, 0.0, 0.0, 0.0)];
//! let link = Link::new(1.0, Vector3::new(-0.25, 0.0, 0.0), Matrix3::identity() * 1e-3).unwrap();
//! let chain = SerialChain::from_standard_dh(&dh, &[link], Vector3::new(0.0, -9.81, 0.0));
//! let arm = ArmModel::rigid(chain);
//! let g = arm.gravity(&JointVector::<1>::zeros());
//! assert!((g[0] - 1.0 * 9.81 * 0.25).abs() < 1e-12);
//! ```
#![no_std]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod actuator;
pub mod control;
pub mod customized;
pub mod delta;
pub mod dynamics;
pub mod ilc;
pub mod linalg;
pub mod metrics;
pub mod model;
pub mod trajectory;

pub use dynamics::{Dynamics, DynamicsError, Implementation, Terms};
pub use linalg::{JointMatrix, JointVector, Mat3, Transform, Vec3};
pub use model::{ArmModel, MAX_JOINTS};
