//! Reference trajectories as pure functions of time.
//!
//! Every trajectory implements [`Trajectory::sample`], which returns the
//! [`Reference`] (q_d, q̇_d, q̈_d) at time `t` without allocating or keeping
//! state; before 0 it holds the start, after [`Trajectory::duration`] the
//! end. Construction validates the parameters once.
//!
//! - [`SCurve`]: jerk-limited 7-segment profile (seed 000 §5), all joints
//!   synchronised on one straight line in joint space;
//! - [`Trapezoidal`]: linear segment with parabolic blends (LSPB); with an
//!   infinite velocity limit it is the pure parabolic (bang-bang) profile;
//! - [`Quintic`]: rest-to-rest fifth-order polynomial;
//! - [`ViaPoints`]: C²-continuous piecewise quintics through via points;
//! - [`khosla_t1`], [`khosla_t2`]: seed 003's test trajectories;
//! - [`CartesianTrajectory`]: a task-space path mapped through an
//!   [`InverseKinematics`] (seed 001's semi-ellipse for the Delta,
//!   [`SemiEllipseCycle::seed_001`]).

mod cartesian;
mod profile;
mod via;

pub use cartesian::{
    CartesianPath, CartesianSample, CartesianTrajectory, InverseKinematics, SemiEllipse, SemiEllipseCycle,
};
pub use profile::{Quintic, SCurve, ScalarProfile, Trapezoidal};
pub use via::{QuinticSegment, ViaPoints, khosla_t1, khosla_t2};

pub use crate::control::Reference;

/// A reference trajectory in joint space.
pub trait Trajectory<const N: usize> {
    /// The reference at time `t` (s).
    ///
    /// # Real-time
    /// Pure function: no allocation, no state, no panics; bounded cost
    /// (stated per trajectory).
    fn sample(&self, t: f64) -> Reference<N>;

    /// Duration (s); the reference holds still after it.
    fn duration(&self) -> f64;
}

impl<const N: usize, T: Trajectory<N>> Trajectory<N> for &T {
    fn sample(&self, t: f64) -> Reference<N> {
        (*self).sample(t)
    }

    fn duration(&self) -> f64 {
        (*self).duration()
    }
}

/// Why a trajectory could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// A velocity, acceleration or jerk limit (or a duration) is not
    /// positive, or a value is not finite.
    InvalidLimit,
    /// Via-point times are not strictly increasing.
    TimesNotIncreasing,
    /// The trajectory needs more joints than the arm has.
    TooFewJoints,
    /// The inverse kinematics failed at this time (s) along the path.
    Unreachable(f64),
}

impl core::fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TrajectoryError::InvalidLimit => write!(f, "limit or duration is not positive and finite"),
            TrajectoryError::TimesNotIncreasing => write!(f, "via-point times are not strictly increasing"),
            TrajectoryError::TooFewJoints => write!(f, "the trajectory needs more joints"),
            TrajectoryError::Unreachable(t) => write!(f, "path is out of reach at t = {t:.4} s"),
        }
    }
}
