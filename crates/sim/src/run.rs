//! The in-process closed loop: one iteration of a trajectory under a law.

use crate::plant::Plant;
use rtarm_core::control::{ControlLaw, State};
use rtarm_core::dynamics::{Dynamics, DynamicsError};
use rtarm_core::linalg::JointVector;
use rtarm_core::metrics::TrackingMetrics;
use rtarm_core::trajectory::Trajectory;

/// The controller periods of the experiments (s): 1, 2 and 5 ms.
pub const CONTROL_PERIODS: [f64; 3] = [0.001, 0.002, 0.005];

/// Tracking of one iteration, on the true (not the measured) position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterationResult<const N: usize> {
    /// RMSE per joint (seed 000 eq. 5.1), rad.
    pub rmse: JointVector<N>,
    /// System RMSE (seed 000 eq. 5.2), rad.
    pub system_rmse: f64,
    /// Largest |q_d − q| per joint, rad.
    pub max_error: JointVector<N>,
    /// Control cycles run.
    pub samples: usize,
    /// Cycles in which some joint saturated.
    pub saturated_cycles: usize,
    /// Set when the plant failed (the run stopped there); a diverging law
    /// typically ends like this or with huge errors.
    pub failure: Option<DynamicsError>,
}

/// Runs `trajectory` once: the plant starts on the reference at t = 0,
/// the law is reset, then every `period` s the law reads the plant's
/// measurement and the plant integrates the command over the period
/// (zero-order hold). Errors are taken at each control instant, including
/// t = 0 and the end.
pub fn run_iteration<const N: usize, L, M, D, T>(
    law: &mut L,
    model: &M,
    plant: &mut Plant<N, D>,
    trajectory: &T,
    period: f64,
) -> IterationResult<N>
where
    L: ControlLaw<N>,
    M: Dynamics<N>,
    D: Dynamics<N>,
    T: Trajectory<N>,
{
    let start = trajectory.sample(0.0);
    plant.reset(State {
        q: start.q,
        qd: start.qd,
    });
    law.reset();
    let cycles = (trajectory.duration() / period).round() as usize + 1;
    let mut metrics = TrackingMetrics::<N>::new();
    let mut saturated_cycles = 0;
    let mut failure = None;
    for k in 0..cycles {
        let reference = trajectory.sample(k as f64 * period);
        let measured = plant.measure();
        let command = law.torque(model, &reference, &measured, period);
        metrics.update_with(&reference.q, &plant.state().q);
        if command.any_saturated() {
            saturated_cycles += 1;
        }
        if let Err(e) = plant.step(&command.torque, period) {
            failure = Some(e);
            break;
        }
    }
    IterationResult {
        rmse: metrics.rmse(),
        system_rmse: metrics.system_rmse(),
        max_error: metrics.max_error(),
        samples: metrics.samples(),
        saturated_cycles,
        failure,
    }
}
