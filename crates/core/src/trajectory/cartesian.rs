//! Task-space paths mapped to joint space through inverse kinematics.
//!
//! Seed 001's Delta reference: a semi-ellipse from (0.20, 0, −0.43) m to
//! (−0.20, 0, −0.43) m and back in 0.88 s, parabolic position profile,
//! 10 m/s² peak acceleration. A bang-bang parabolic profile covers
//! a T²/4 in time T, so 10 m/s² over 0.44 s each way means an arc of
//! 0.484 m; a semi-ellipse with semi-axes 0.20 m (half the chord) and
//! 0.10 m (height) has exactly that arc length (0.4844 m). That is the
//! reading [`SemiEllipseCycle::seed_001`] uses: the profile runs along the
//! arc length, and its duration follows from the 10 m/s² (0.880 s).
//!
//! Joint velocity and acceleration come from directional central
//! differences of the inverse kinematics in space (step
//! [`CartesianTrajectory::STEP`]), not in time, so they stay exact at the
//! path's ends: q̇ = Dq[ṗ], q̈ = D²q[ṗ, ṗ] + Dq[p̈].

use super::{Reference, ScalarProfile, Trajectory, TrajectoryError};
use crate::linalg::{JointVector, Vec3};

/// Inverse kinematics: joint coordinates for a tool position.
pub trait InverseKinematics<const N: usize> {
    /// The joint coordinates placing the tool at `position`, or `None` out
    /// of reach.
    ///
    /// # Real-time
    /// Implementations must not allocate or panic.
    fn inverse_kinematics(&self, position: &Vec3) -> Option<JointVector<N>>;
}

impl<const N: usize, K: InverseKinematics<N>> InverseKinematics<N> for &K {
    fn inverse_kinematics(&self, position: &Vec3) -> Option<JointVector<N>> {
        (*self).inverse_kinematics(position)
    }
}

/// A point of a task-space path with its time derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CartesianSample {
    /// Position p (m).
    pub position: Vec3,
    /// Velocity ṗ (m/s).
    pub velocity: Vec3,
    /// Acceleration p̈ (m/s²).
    pub acceleration: Vec3,
}

/// A task-space path as a function of time.
pub trait CartesianPath {
    /// Position, velocity and acceleration at `t`, holding the ends outside
    /// [0, duration].
    fn sample(&self, t: f64) -> CartesianSample;
    /// Duration (s).
    fn duration(&self) -> f64;
}

/// Half an ellipse: p(φ) = c + A cos φ + B sin φ for φ ∈ [0, π], from
/// c + A to c − A through c + B.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SemiEllipse {
    /// Centre c.
    pub center: Vec3,
    /// Semi-axis A along the chord (start − centre).
    pub major: Vec3,
    /// Semi-axis B, orthogonal to the chord (the height).
    pub minor: Vec3,
}

// Five-point Gauss–Legendre on [−1, 1].
const GAUSS_NODES: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683_1,
    0.0,
    0.538_469_310_105_683_1,
    0.906_179_845_938_664,
];
const GAUSS_WEIGHTS: [f64; 5] = [
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
];
const PANELS: usize = 8;

impl SemiEllipse {
    /// From `start` to `end`, bulging by `height` along the part of `up`
    /// orthogonal to the chord.
    pub fn new(start: Vec3, end: Vec3, up: Vec3, height: f64) -> Result<Self, TrajectoryError> {
        let center = (start + end) * 0.5;
        let major = start - center;
        let chord = major.norm();
        let normal = up - major * (up.dot(&major) / (chord * chord));
        let n = normal.norm();
        let valid = chord > 0.0
            && n > 0.0
            && height > 0.0
            && height.is_finite()
            && center.iter().all(|v| v.is_finite());
        if !valid {
            return Err(TrajectoryError::InvalidLimit);
        }
        Ok(SemiEllipse {
            center,
            major,
            minor: normal * (height / n),
        })
    }

    /// p(φ).
    pub fn point(&self, phi: f64) -> Vec3 {
        self.center + self.major * libm::cos(phi) + self.minor * libm::sin(phi)
    }

    /// dp/dφ.
    pub fn tangent(&self, phi: f64) -> Vec3 {
        self.minor * libm::cos(phi) - self.major * libm::sin(phi)
    }

    /// d²p/dφ².
    pub fn curvature_vector(&self, phi: f64) -> Vec3 {
        -(self.major * libm::cos(phi) + self.minor * libm::sin(phi))
    }

    /// Arc length from φ = 0 to `phi` (Gauss–Legendre, 8 × 5 points).
    pub fn arc_length(&self, phi: f64) -> f64 {
        let h = phi / PANELS as f64;
        let mut s = 0.0;
        for p in 0..PANELS {
            let mid = (p as f64 + 0.5) * h;
            for (x, w) in GAUSS_NODES.iter().zip(GAUSS_WEIGHTS.iter()) {
                s += w * self.tangent(mid + 0.5 * h * x).norm();
            }
        }
        s * 0.5 * h
    }

    /// Total arc length.
    pub fn length(&self) -> f64 {
        self.arc_length(core::f64::consts::PI)
    }

    /// φ at arc length `s` (Newton on the arc length, at most 30 steps).
    pub fn angle_at(&self, s: f64) -> f64 {
        let pi = core::f64::consts::PI;
        let total = self.length();
        let mut phi = (s / total * pi).clamp(0.0, pi);
        for _ in 0..30 {
            let step = (self.arc_length(phi) - s) / self.tangent(phi).norm();
            phi = (phi - step).clamp(0.0, pi);
            if libm::fabs(step) < 1e-14 {
                break;
            }
        }
        phi
    }
}

/// Out along a [`SemiEllipse`] and back along it, each way with the same
/// rest-to-rest profile on arc length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SemiEllipseCycle {
    /// The path.
    pub path: SemiEllipse,
    /// Arc length against time, one way.
    pub profile: ScalarProfile,
}

impl SemiEllipseCycle {
    /// With a trapezoidal profile on arc length (`peak_velocity` may be
    /// infinite: parabolic, bang-bang).
    pub fn new(
        path: SemiEllipse,
        peak_velocity: f64,
        peak_acceleration: f64,
    ) -> Result<Self, TrajectoryError> {
        let profile = ScalarProfile::trapezoidal(path.length(), peak_velocity, peak_acceleration)?;
        Ok(SemiEllipseCycle { path, profile })
    }

    /// Seed 001's Delta reference (see the module docs): (0.20, 0, −0.43) m
    /// → (−0.20, 0, −0.43) m over a 0.10 m high semi-ellipse (towards +z)
    /// and back, parabolic profile at 10 m/s² (0.880 s in all).
    pub fn seed_001() -> Self {
        let path = SemiEllipse {
            center: Vec3::new(0.0, 0.0, -0.43),
            major: Vec3::new(0.20, 0.0, 0.0),
            minor: Vec3::new(0.0, 0.0, 0.10),
        };
        let profile =
            ScalarProfile::trapezoidal(path.length(), f64::INFINITY, 10.0).unwrap_or(ScalarProfile::ZERO);
        SemiEllipseCycle { path, profile }
    }
}

impl CartesianPath for SemiEllipseCycle {
    /// # Real-time
    /// Up to 30 Newton steps of a 40-point quadrature; no allocation, no panics.
    fn sample(&self, t: f64) -> CartesianSample {
        let half = self.profile.duration();
        let (s, sd, sdd) = if t < half {
            self.profile.sample(t)
        } else {
            let (s, sd, sdd) = self.profile.sample(t - half);
            (self.profile.distance - s, -sd, -sdd)
        };
        let phi = self.path.angle_at(s);
        let tangent = self.path.tangent(phi);
        let speed = tangent.norm();
        // s = S(φ): ṡ = |p'| φ̇,  s̈ = (p'·p''/|p'|) φ̇² + |p'| φ̈
        let second = self.path.curvature_vector(phi);
        let phid = sd / speed;
        let phidd = (sdd - tangent.dot(&second) / speed * phid * phid) / speed;
        CartesianSample {
            position: self.path.point(phi),
            velocity: tangent * phid,
            acceleration: second * (phid * phid) + tangent * phidd,
        }
    }

    fn duration(&self) -> f64 {
        2.0 * self.profile.duration()
    }
}

/// A task-space path followed in joint space through inverse kinematics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CartesianTrajectory<K, P, const N: usize> {
    /// The inverse kinematics.
    pub ik: K,
    /// The task-space path.
    pub path: P,
    /// Joint coordinates at the start (returned if the IK ever fails).
    pub start: JointVector<N>,
}

impl<K: InverseKinematics<N>, P: CartesianPath, const N: usize> CartesianTrajectory<K, P, N> {
    /// Spatial step of the directional differences (m).
    pub const STEP: f64 = 1e-5;

    /// Checks the IK every `check_period` s along the path (and at the end).
    pub fn new(ik: K, path: P, check_period: f64) -> Result<Self, TrajectoryError> {
        if check_period.is_nan() || check_period <= 0.0 {
            return Err(TrajectoryError::InvalidLimit);
        }
        let start = ik
            .inverse_kinematics(&path.sample(0.0).position)
            .ok_or(TrajectoryError::Unreachable(0.0))?;
        let steps = libm::ceil(path.duration() / check_period) as usize;
        for k in 0..=steps {
            let t = (k as f64 * check_period).min(path.duration());
            let p = path.sample(t).position;
            let margin = Self::STEP * 2.0;
            let probes = [
                Vec3::zeros(),
                Vec3::x() * margin,
                -Vec3::x() * margin,
                Vec3::z() * margin,
                -Vec3::z() * margin,
            ];
            for d in probes.iter() {
                if ik.inverse_kinematics(&(p + d)).is_none() {
                    return Err(TrajectoryError::Unreachable(t));
                }
            }
        }
        Ok(CartesianTrajectory { ik, path, start })
    }

    /// Dq[v] and D²q[v, v] by central differences along v.
    fn directional(
        &self,
        p: &Vec3,
        q: &JointVector<N>,
        v: &Vec3,
    ) -> Option<(JointVector<N>, JointVector<N>)> {
        let norm = v.norm();
        if norm.is_nan() || norm <= 0.0 {
            return Some((JointVector::zeros(), JointVector::zeros()));
        }
        let h = Self::STEP;
        let u = v * (h / norm);
        let plus = self.ik.inverse_kinematics(&(p + u))?;
        let minus = self.ik.inverse_kinematics(&(p - u))?;
        let first = (plus - minus) * (norm / (2.0 * h));
        let second = (plus - q * 2.0 + minus) * (norm * norm / (h * h));
        Some((first, second))
    }
}

impl<K: InverseKinematics<N>, P: CartesianPath, const N: usize> Trajectory<N>
    for CartesianTrajectory<K, P, N>
{
    /// # Real-time
    /// The path's sample plus five IK evaluations; no allocation, no panics.
    /// Should the IK fail (the path was checked at construction), the
    /// start is held.
    fn sample(&self, t: f64) -> Reference<N> {
        let c = self.path.sample(t);
        let evaluate = || {
            let q = self.ik.inverse_kinematics(&c.position)?;
            let (qd, curvature) = self.directional(&c.position, &q, &c.velocity)?;
            let (qa, _) = self.directional(&c.position, &q, &c.acceleration)?;
            Some(Reference {
                q,
                qd,
                qdd: curvature + qa,
            })
        };
        evaluate().unwrap_or(Reference::hold(self.start))
    }

    fn duration(&self) -> f64 {
        self.path.duration()
    }
}
