//! Point-to-point profiles: S-curve, trapezoidal / parabolic blend, quintic.
//!
//! Multi-joint S-curve and trapezoidal motions are synchronised by one
//! scalar profile s(t) from 0 to 1, q(t) = q₀ + Δq s(t), whose limits are
//! the tightest of the joints' limits divided by their travel
//! (V = minᵢ vᵢ/|Δqᵢ|, likewise A and J). Every joint then stays within its
//! own limits, at least one reaches one, and all arrive together on a
//! straight line in joint space.

use super::{Reference, Trajectory, TrajectoryError};
use crate::linalg::JointVector;

/// A scalar rest-to-rest motion from 0 to `distance`, symmetric in
/// acceleration and deceleration: jerk phases of `jerk_time`, an
/// acceleration phase of `accel_time` (including its jerk phases), a cruise
/// of `cruise_time`, and the mirror image to stop. With `jerk_time = 0` it is
/// the trapezoidal (LSPB) profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScalarProfile {
    /// Distance travelled.
    pub distance: f64,
    /// T_j, each jerk phase (s).
    pub jerk_time: f64,
    /// T_a, the whole acceleration phase (s).
    pub accel_time: f64,
    /// T_v, the constant-velocity phase (s).
    pub cruise_time: f64,
    /// The jerk during jerk phases (0 for a trapezoid).
    pub jerk: f64,
    /// Peak acceleration reached.
    pub peak_acceleration: f64,
    /// Peak velocity reached.
    pub peak_velocity: f64,
}

fn positive(v: f64) -> bool {
    v > 0.0 && !v.is_nan()
}

impl ScalarProfile {
    /// No motion: zero distance, zero duration.
    pub const ZERO: ScalarProfile = ScalarProfile {
        distance: 0.0,
        jerk_time: 0.0,
        accel_time: 0.0,
        cruise_time: 0.0,
        jerk: 0.0,
        peak_acceleration: 0.0,
        peak_velocity: 0.0,
    };

    /// Jerk-limited 7-segment profile over `distance` ≥ 0 with limits
    /// `v` (may be infinite), `a`, `j` (finite), all positive. The
    /// time-optimal one for these limits (Biagiotti & Melchiorri §3.4 with
    /// zero boundary velocities).
    pub fn s_curve(distance: f64, v: f64, a: f64, j: f64) -> Result<Self, TrajectoryError> {
        let valid = distance >= 0.0
            && distance.is_finite()
            && positive(v)
            && positive(a)
            && positive(j)
            && a.is_finite()
            && j.is_finite();
        if !valid {
            return Err(TrajectoryError::InvalidLimit);
        }
        if distance == 0.0 {
            return Ok(Self::ZERO);
        }
        // Is a reached before v?
        let (mut tj, mut ta) = if v * j >= a * a {
            (a / j, a / j + v / a)
        } else {
            (libm::sqrt(v / j), 2.0 * libm::sqrt(v / j))
        };
        let mut tv = distance / v - ta;
        if tv < 0.0 || !tv.is_finite() {
            tv = 0.0;
            if distance >= 2.0 * a * a * a / (j * j) {
                tj = a / j;
                ta = tj / 2.0 + libm::sqrt(tj * tj / 4.0 + distance / a);
            } else {
                tj = libm::cbrt(distance / (2.0 * j));
                ta = 2.0 * tj;
            }
        }
        let alim = j * tj;
        let vlim = alim * (ta - tj);
        // Recompute the cruise from the distance so the end is exact.
        let tv = if tv > 0.0 { distance / vlim - ta } else { 0.0 };
        Ok(ScalarProfile {
            distance,
            jerk_time: tj,
            accel_time: ta,
            cruise_time: tv.max(0.0),
            jerk: j,
            peak_acceleration: alim,
            peak_velocity: vlim,
        })
    }

    /// Trapezoidal velocity (linear segment with parabolic blends) over
    /// `distance` ≥ 0 with limits `v` (may be infinite: pure parabolic,
    /// triangular velocity) and `a` (finite), both positive.
    pub fn trapezoidal(distance: f64, v: f64, a: f64) -> Result<Self, TrajectoryError> {
        let valid = distance >= 0.0 && distance.is_finite() && positive(v) && positive(a) && a.is_finite();
        if !valid {
            return Err(TrajectoryError::InvalidLimit);
        }
        if distance == 0.0 {
            return Ok(Self::ZERO);
        }
        let (ta, vlim) = if v * v / a > distance {
            let ta = libm::sqrt(distance / a);
            (ta, a * ta)
        } else {
            (v / a, v)
        };
        let tv = (distance / vlim - ta).max(0.0);
        Ok(ScalarProfile {
            distance,
            jerk_time: 0.0,
            accel_time: ta,
            cruise_time: tv,
            jerk: 0.0,
            peak_acceleration: a,
            peak_velocity: vlim,
        })
    }

    /// Total time 2 T_a + T_v (s).
    pub fn duration(&self) -> f64 {
        2.0 * self.accel_time + self.cruise_time
    }

    /// (s, ṡ, s̈) during the acceleration phase, 0 ≤ t ≤ T_a.
    fn accelerating(&self, t: f64) -> (f64, f64, f64) {
        let (tj, ta, j) = (self.jerk_time, self.accel_time, self.jerk);
        let (alim, vlim) = (self.peak_acceleration, self.peak_velocity);
        if t < tj {
            (j * t * t * t / 6.0, j * t * t / 2.0, j * t)
        } else if t < ta - tj {
            let u = t - tj;
            (
                j * tj * tj * tj / 6.0 + alim * tj / 2.0 * u + alim * u * u / 2.0,
                alim * (t - tj / 2.0),
                alim,
            )
        } else {
            let tau = ta - t;
            (
                vlim * ta / 2.0 - vlim * tau + j * tau * tau * tau / 6.0,
                vlim - j * tau * tau / 2.0,
                j * tau,
            )
        }
    }

    /// (s, ṡ, s̈) at time `t`, holding 0 before the start and `distance`
    /// after the end.
    ///
    /// # Real-time
    /// A few flops, no branches beyond the segment choice, no panics.
    pub fn sample(&self, t: f64) -> (f64, f64, f64) {
        let total = self.duration();
        if t.is_nan() || t <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        if t >= total {
            return (self.distance, 0.0, 0.0);
        }
        let ta = self.accel_time;
        if t <= ta {
            self.accelerating(t)
        } else if t <= ta + self.cruise_time {
            (
                self.peak_velocity * (ta / 2.0 + (t - ta)),
                self.peak_velocity,
                0.0,
            )
        } else {
            let (s, v, a) = self.accelerating(total - t);
            (self.distance - s, v, -a)
        }
    }
}

/// The synchronised limits for travel `delta`: min over moving joints of
/// limitᵢ / |Δqᵢ|; `None` when no joint moves.
fn normalised<const N: usize>(delta: &JointVector<N>, limit: &JointVector<N>) -> Option<f64> {
    let mut best: Option<f64> = None;
    for i in 0..N {
        let d = libm::fabs(delta[i]);
        if d > 0.0 {
            let l = limit[i] / d;
            best = Some(match best {
                Some(b) if b <= l => b,
                _ => l,
            });
        }
    }
    best
}

fn check_limits<const N: usize>(limit: &JointVector<N>, allow_infinite: bool) -> Result<(), TrajectoryError> {
    let ok = limit
        .iter()
        .all(|l| positive(*l) && (allow_infinite || l.is_finite()));
    if ok {
        Ok(())
    } else {
        Err(TrajectoryError::InvalidLimit)
    }
}

fn check_points<const N: usize>(a: &JointVector<N>, b: &JointVector<N>) -> Result<(), TrajectoryError> {
    if a.iter().chain(b.iter()).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(TrajectoryError::InvalidLimit)
    }
}

fn along<const N: usize>(
    start: &JointVector<N>,
    delta: &JointVector<N>,
    (s, sd, sdd): (f64, f64, f64),
) -> Reference<N> {
    Reference {
        q: start + delta * s,
        qd: delta * sd,
        qdd: delta * sdd,
    }
}

/// Synchronised multi-joint jerk-limited (S-curve) point-to-point motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SCurve<const N: usize> {
    /// Start position.
    pub start: JointVector<N>,
    /// End − start.
    pub delta: JointVector<N>,
    /// The normalised profile s(t) from 0 to 1.
    pub profile: ScalarProfile,
}

impl<const N: usize> SCurve<N> {
    /// From `start` to `end` with per-joint velocity (may be infinite),
    /// acceleration and jerk limits (finite), all positive.
    pub fn new(
        start: JointVector<N>,
        end: JointVector<N>,
        velocity: JointVector<N>,
        acceleration: JointVector<N>,
        jerk: JointVector<N>,
    ) -> Result<Self, TrajectoryError> {
        check_points(&start, &end)?;
        check_limits(&velocity, true)?;
        check_limits(&acceleration, false)?;
        check_limits(&jerk, false)?;
        let delta = end - start;
        let profile = match (
            normalised(&delta, &velocity),
            normalised(&delta, &acceleration),
            normalised(&delta, &jerk),
        ) {
            (Some(v), Some(a), Some(j)) => ScalarProfile::s_curve(1.0, v, a, j)?,
            _ => ScalarProfile::ZERO,
        };
        Ok(SCurve {
            start,
            delta,
            profile,
        })
    }
}

impl<const N: usize> SCurve<N> {
    /// A synchronised S-curve from `start` to `end` lasting `duration` s:
    /// the jerk-limited profile whose jerk phases take 1/8 and whose
    /// acceleration phases take 1/4 of the motion each way (seed 000's
    /// S-curve shape), time-scaled to `duration`; a zero move holds `start`.
    pub fn in_duration(start: JointVector<N>, end: JointVector<N>, duration: f64) -> Self {
        // On s ∈ [0, 1] in 1 s: T_j = 1/8, T_a = 1/4, cruise 1/2; a unit
        // distance covered at v (T_a + T_v), T_v = 1 − 2 T_a: v = 1 / (1 − T_a).
        let (tj, ta) = (0.125, 0.25);
        let v = 1.0 / (1.0 - ta);
        let a = v / (ta - tj);
        let j = a / tj;
        let k = 1.0 / duration.max(1e-6);
        let profile =
            ScalarProfile::s_curve(1.0, v * k, a * k * k, j * k * k * k).unwrap_or(ScalarProfile::ZERO);
        SCurve {
            start,
            delta: end - start,
            profile,
        }
    }
}

impl<const N: usize> Trajectory<N> for SCurve<N> {
    /// # Real-time
    /// O(N), no allocation, no panics.
    fn sample(&self, t: f64) -> Reference<N> {
        along(&self.start, &self.delta, self.profile.sample(t))
    }

    fn duration(&self) -> f64 {
        self.profile.duration()
    }
}

/// Synchronised multi-joint trapezoidal-velocity motion (parabolic blends).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trapezoidal<const N: usize> {
    /// Start position.
    pub start: JointVector<N>,
    /// End − start.
    pub delta: JointVector<N>,
    /// The normalised profile s(t) from 0 to 1.
    pub profile: ScalarProfile,
}

impl<const N: usize> Trapezoidal<N> {
    /// From `start` to `end` with per-joint velocity (may be infinite) and
    /// acceleration (finite) limits, all positive.
    pub fn new(
        start: JointVector<N>,
        end: JointVector<N>,
        velocity: JointVector<N>,
        acceleration: JointVector<N>,
    ) -> Result<Self, TrajectoryError> {
        check_points(&start, &end)?;
        check_limits(&velocity, true)?;
        check_limits(&acceleration, false)?;
        let delta = end - start;
        let profile = match (normalised(&delta, &velocity), normalised(&delta, &acceleration)) {
            (Some(v), Some(a)) => ScalarProfile::trapezoidal(1.0, v, a)?,
            _ => ScalarProfile::ZERO,
        };
        Ok(Trapezoidal {
            start,
            delta,
            profile,
        })
    }
}

impl<const N: usize> Trajectory<N> for Trapezoidal<N> {
    /// # Real-time
    /// O(N), no allocation, no panics.
    fn sample(&self, t: f64) -> Reference<N> {
        along(&self.start, &self.delta, self.profile.sample(t))
    }

    fn duration(&self) -> f64 {
        self.profile.duration()
    }
}

/// Rest-to-rest quintic: s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t / T.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quintic<const N: usize> {
    /// Start position.
    pub start: JointVector<N>,
    /// End − start.
    pub delta: JointVector<N>,
    /// Duration T (s).
    pub duration: f64,
}

impl<const N: usize> Quintic<N> {
    /// From `start` to `end` in `duration` > 0 s.
    pub fn new(start: JointVector<N>, end: JointVector<N>, duration: f64) -> Result<Self, TrajectoryError> {
        check_points(&start, &end)?;
        if !positive(duration) || !duration.is_finite() {
            return Err(TrajectoryError::InvalidLimit);
        }
        Ok(Quintic {
            start,
            delta: end - start,
            duration,
        })
    }
}

impl<const N: usize> Trajectory<N> for Quintic<N> {
    /// # Real-time
    /// O(N), no allocation, no panics.
    fn sample(&self, t: f64) -> Reference<N> {
        let big_t = self.duration;
        let tau = (t / big_t).clamp(0.0, 1.0);
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
        let (sd, sdd) = if t > 0.0 && t < big_t {
            (
                30.0 * t2 * (1.0 - tau) * (1.0 - tau) / big_t,
                60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (big_t * big_t),
            )
        } else {
            (0.0, 0.0)
        };
        along(&self.start, &self.delta, (s, sd, sdd))
    }

    fn duration(&self) -> f64 {
        self.duration
    }
}
