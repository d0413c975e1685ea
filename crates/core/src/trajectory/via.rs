//! Via points joined by quintic segments, and seed 003's T1 and T2.

use super::{Reference, Trajectory, TrajectoryError};
use crate::linalg::JointVector;

/// One quintic segment with given position, velocity and acceleration at
/// both ends, over `duration` from `start_time`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuinticSegment<const N: usize> {
    /// Time of the segment's start (s).
    pub start_time: f64,
    /// Its length T (s).
    pub duration: f64,
    /// Coefficients c₀..c₅ of q(τ) = Σ cₖ τᵏ, τ = t − start_time.
    pub coefficients: [JointVector<N>; 6],
}

impl<const N: usize> QuinticSegment<N> {
    /// The quintic with q, q̇, q̈ = (p0, v0, a0) at `start_time` and
    /// (p1, v1, a1) `duration` later.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        start_time: f64,
        duration: f64,
        p0: &JointVector<N>,
        v0: &JointVector<N>,
        a0: &JointVector<N>,
        p1: &JointVector<N>,
        v1: &JointVector<N>,
        a1: &JointVector<N>,
    ) -> Self {
        let t = duration;
        let (t2, t3) = (t * t, t * t * t);
        let h = p1 - p0;
        let c3 = (h * 20.0 - (v1 * 8.0 + v0 * 12.0) * t - (a0 * 3.0 - a1) * t2) / (2.0 * t3);
        let c4 = (h * -30.0 + (v1 * 14.0 + v0 * 16.0) * t + (a0 * 3.0 - a1 * 2.0) * t2) / (2.0 * t3 * t);
        let c5 = (h * 12.0 - (v1 + v0) * (6.0 * t) + (a1 - a0) * t2) / (2.0 * t3 * t2);
        QuinticSegment {
            start_time,
            duration,
            coefficients: [*p0, *v0, a0 * 0.5, c3, c4, c5],
        }
    }

    /// The reference at absolute time `t` (clamped to the segment).
    ///
    /// # Real-time
    /// O(N), no allocation, no panics.
    pub fn sample(&self, t: f64) -> Reference<N> {
        let tau = (t - self.start_time).clamp(0.0, self.duration);
        let c = &self.coefficients;
        let q = c[0] + (c[1] + (c[2] + (c[3] + (c[4] + c[5] * tau) * tau) * tau) * tau) * tau;
        let qd = c[1] + (c[2] * 2.0 + (c[3] * 3.0 + (c[4] * 4.0 + c[5] * (5.0 * tau)) * tau) * tau) * tau;
        let qdd = c[2] * 2.0 + (c[3] * 6.0 + (c[4] * 12.0 + c[5] * (20.0 * tau)) * tau) * tau;
        Reference { q, qd, qdd }
    }
}

/// A C²-continuous motion through `P` via points at given times: quintic
/// segments, zero acceleration at every via point, zero velocity at the
/// ends, and at an interior point the mean of the adjacent average slopes
/// (zero where they change sign, so the point is an extremum and no
/// overshoot appears).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViaPoints<const N: usize, const P: usize> {
    /// Via-point times (s), strictly increasing.
    pub times: [f64; P],
    /// Segment `i` runs from point `i` to `i + 1`; the last entry is unused.
    pub segments: [QuinticSegment<N>; P],
}

impl<const N: usize, const P: usize> ViaPoints<N, P> {
    /// Through `points` at `times` (at least two, strictly increasing).
    #[allow(clippy::needless_range_loop)]
    pub fn new(points: [JointVector<N>; P], times: [f64; P]) -> Result<Self, TrajectoryError> {
        if P < 2 {
            return Err(TrajectoryError::TooFewJoints);
        }
        if times.iter().any(|t| !t.is_finite()) || points.iter().any(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(TrajectoryError::InvalidLimit);
        }
        if times.windows(2).any(|w| w[1] <= w[0]) {
            return Err(TrajectoryError::TimesNotIncreasing);
        }
        let slope = |i: usize| (points[i] - points[i - 1]) / (times[i] - times[i - 1]);
        let mut velocities = [JointVector::<N>::zeros(); P];
        for k in 1..P - 1 {
            let (before, after) = (slope(k), slope(k + 1));
            velocities[k] = JointVector::from_fn(|j, _| {
                if before[j] * after[j] > 0.0 {
                    0.5 * (before[j] + after[j])
                } else {
                    0.0
                }
            });
        }
        let zero = JointVector::zeros();
        let mut segments = [QuinticSegment::new(0.0, 1.0, &zero, &zero, &zero, &zero, &zero, &zero); P];
        for i in 0..P - 1 {
            segments[i] = QuinticSegment::new(
                times[i],
                times[i + 1] - times[i],
                &points[i],
                &velocities[i],
                &zero,
                &points[i + 1],
                &velocities[i + 1],
                &zero,
            );
        }
        // The unused last entry holds the end point.
        segments[P - 1] = QuinticSegment::new(
            times[P - 1],
            1.0,
            &points[P - 1],
            &zero,
            &zero,
            &points[P - 1],
            &zero,
            &zero,
        );
        Ok(ViaPoints { times, segments })
    }
}

impl<const N: usize, const P: usize> Trajectory<N> for ViaPoints<N, P> {
    /// # Real-time
    /// O(P) to find the segment plus O(N), no allocation, no panics.
    fn sample(&self, t: f64) -> Reference<N> {
        if t.is_nan() || t <= self.times[0] {
            return Reference::hold(self.segments[0].coefficients[0]);
        }
        for i in 0..P - 1 {
            if t < self.times[i + 1] {
                return self.segments[i].sample(t);
            }
        }
        Reference::hold(self.segments[P - 1].coefficients[0])
    }

    fn duration(&self) -> f64 {
        self.times[P - 1]
    }
}

/// Seed 003 trajectory T1: only joint 2 (index 1) moves, by `amplitude`
/// and back, in `duration` s; all other joints hold `home` dynamically.
/// A rest-to-rest quintic each way: peak speed 1.875 · |amplitude| /
/// (duration / 2) (1 rad/s, the paper's "low velocity", for 1 rad in 3.75 s).
pub fn khosla_t1<const N: usize>(
    home: JointVector<N>,
    amplitude: f64,
    duration: f64,
) -> Result<ViaPoints<N, 3>, TrajectoryError> {
    out_and_back(home, &[(1, amplitude)], duration)
}

/// Seed 003 trajectory T2: joints 1 and 2 (indices 0, 1) move in opposite
/// directions, by +`amplitude` and −`amplitude`, and back, in `duration` s;
/// the other joints hold `home`.
pub fn khosla_t2<const N: usize>(
    home: JointVector<N>,
    amplitude: f64,
    duration: f64,
) -> Result<ViaPoints<N, 3>, TrajectoryError> {
    out_and_back(home, &[(0, amplitude), (1, -amplitude)], duration)
}

/// `home` → `home` with each (joint, offset) of `moves` added → `home`, in
/// `duration` s with the turn at half time: the shape of seed 003's T1, T2.
fn out_and_back<const N: usize>(
    home: JointVector<N>,
    moves: &[(usize, f64)],
    duration: f64,
) -> Result<ViaPoints<N, 3>, TrajectoryError> {
    let mut far = home;
    for &(joint, offset) in moves {
        match far.get_mut(joint) {
            Some(q) => *q += offset,
            None => return Err(TrajectoryError::TooFewJoints),
        }
    }
    ViaPoints::new([home, far, home], [0.0, duration / 2.0, duration])
}
