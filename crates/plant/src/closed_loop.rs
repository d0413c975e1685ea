//! The in-process closed loop: one run of a trajectory under a law against
//! the plant, with tracking errors (position and velocity, on the true
//! state), a settling phase after the trajectory, an error bound that stops
//! a diverging run early, and an optional per-sample trace.

use crate::plant::Plant;
use rtarm_core::control::{ControlLaw, State};
use rtarm_core::dynamics::{Dynamics, DynamicsError};
use rtarm_core::linalg::JointVector;
use rtarm_core::metrics::TrackingMetrics;
use rtarm_core::trajectory::Trajectory;

/// How one run is driven.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// Control period (s).
    pub period: f64,
    /// Time the reference holds its end after the trajectory (s), so that
    /// settling (or an instability) shows.
    pub settle: f64,
    /// Keep every sample in [`RunResult::trace`].
    pub record: bool,
    /// Stop the run once some |q_d − q| exceeds this (rad or m): the law is
    /// diverging and the rest of the run would only waste time.
    pub error_bound: f64,
}

impl RunOptions {
    /// `period`, no settling, no trace, a 1 rad error bound.
    pub fn new(period: f64) -> Self {
        RunOptions {
            period,
            settle: 0.0,
            record: false,
            error_bound: 1.0,
        }
    }

    /// Control cycles of one run of `trajectory` (the same every iteration).
    pub fn cycles<const N: usize, T: Trajectory<N>>(&self, trajectory: &T) -> usize {
        ((trajectory.duration() + self.settle) / self.period).round() as usize + 1
    }
}

/// Why a run stopped early.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Failure {
    /// The plant's dynamics failed (singular mass matrix, non-finite state).
    Plant(DynamicsError),
    /// The tracking error exceeded [`RunOptions::error_bound`].
    ErrorBound,
}

/// Every sample of a run: time, reference, true position, applied torque.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace<const N: usize> {
    /// Control instants (s).
    pub time: Vec<f64>,
    /// q_d at each instant.
    pub desired: Vec<JointVector<N>>,
    /// True q at each instant.
    pub actual: Vec<JointVector<N>>,
    /// True q̇ at each instant.
    pub velocity: Vec<JointVector<N>>,
    /// Torque sent (after saturation).
    pub torque: Vec<JointVector<N>>,
}

impl<const N: usize> Trace<N> {
    /// q_d − q of joint `j` at every sample.
    pub fn error(&self, j: usize) -> Vec<f64> {
        self.desired
            .iter()
            .zip(&self.actual)
            .map(|(d, a)| d[j] - a[j])
            .collect()
    }
}

/// What one run gives, measured on the true (not the sensed) state.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult<const N: usize> {
    /// RMSE per joint (seed 000 eq. 5.1).
    pub rmse: JointVector<N>,
    /// System RMSE (seed 000 eq. 5.2).
    pub system_rmse: f64,
    /// Largest |q_d − q| per joint.
    pub max_error: JointVector<N>,
    /// Largest |q̇_d − q̇| per joint.
    pub max_velocity_error: JointVector<N>,
    /// |q_d − q| at the last sample.
    pub final_error: JointVector<N>,
    /// Control cycles run.
    pub samples: usize,
    /// Cycles in which some joint saturated.
    pub saturated_cycles: usize,
    /// Set when the run stopped early.
    pub failure: Option<Failure>,
    /// Per-sample data when [`RunOptions::record`] was set.
    pub trace: Option<Trace<N>>,
}

impl<const N: usize> RunResult<N> {
    /// Whether the run went to the end within the error bound.
    pub fn completed(&self) -> bool {
        self.failure.is_none()
    }
}

/// Runs `trajectory` once (then holds its end for `options.settle`): the
/// plant is reset onto the reference at t = 0, the law is reset, and every
/// period the law reads the plant's measurement and the plant integrates
/// the command (zero-order hold). `seed` re-seeds the sensor noise, so
/// repeated iterations see different (but reproducible) noise.
pub fn run<const N: usize, L, M, D, T>(
    law: &mut L,
    model: &M,
    plant: &mut Plant<N, D>,
    trajectory: &T,
    options: &RunOptions,
    seed: u64,
) -> RunResult<N>
where
    L: ControlLaw<N>,
    M: Dynamics<N>,
    D: Dynamics<N>,
    T: Trajectory<N>,
{
    plant.config.seed = seed;
    let start = trajectory.sample(0.0);
    plant.reset(State {
        q: start.q,
        qd: start.qd,
    });
    law.reset();
    let cycles = options.cycles(trajectory);
    let mut metrics = TrackingMetrics::<N>::new();
    let mut max_velocity_error = JointVector::<N>::zeros();
    let mut final_error = JointVector::<N>::zeros();
    let mut saturated_cycles = 0;
    let mut failure = None;
    let mut trace = options.record.then(|| Trace {
        time: Vec::with_capacity(cycles),
        desired: Vec::with_capacity(cycles),
        actual: Vec::with_capacity(cycles),
        velocity: Vec::with_capacity(cycles),
        torque: Vec::with_capacity(cycles),
    });
    for k in 0..cycles {
        let t = k as f64 * options.period;
        let reference = trajectory.sample(t);
        let measured = plant.measure();
        let command = law.torque(model, &reference, &measured, options.period);
        let truth = *plant.state();
        let e = reference.q - truth.q;
        metrics.update(&e);
        final_error = e.abs();
        max_velocity_error = max_velocity_error.sup(&(reference.qd - truth.qd).abs());
        if let Some(trace) = trace.as_mut() {
            trace.time.push(t);
            trace.desired.push(reference.q);
            trace.actual.push(truth.q);
            trace.velocity.push(truth.qd);
            trace.torque.push(command.torque);
        }
        if command.any_saturated() {
            saturated_cycles += 1;
        }
        let worst = e.amax();
        if worst.is_nan() || worst > options.error_bound || e.iter().any(|v| v.is_nan()) {
            failure = Some(Failure::ErrorBound);
            break;
        }
        if let Err(err) = plant.step(&command.torque, options.period) {
            failure = Some(Failure::Plant(err));
            break;
        }
    }
    RunResult {
        rmse: metrics.rmse(),
        system_rmse: metrics.system_rmse(),
        max_error: metrics.max_error(),
        max_velocity_error,
        final_error,
        samples: metrics.samples(),
        saturated_cycles,
        failure,
        trace,
    }
}
