//! Arm descriptions: joints, links, actuators, coupling.
//!
//! A serial chain of up to [`MAX_JOINTS`] joints is stored in *joint
//! frames*: frame `i` has its z axis on joint `i` and moves with it. Each
//! joint carries the fixed transform from the previous joint frame
//! ([`Joint::origin`]); the motion (rotation about or translation along z)
//! follows it. Standard DH, modified DH and general transforms are all
//! reduced to this one form by the constructors in [`dh`], so the dynamics
//! have one code path.

pub mod dh;

pub use dh::DhParameters;

use crate::linalg::{JointMatrix, Mat3, Transform, Vec3};

/// Largest number of joints a serial chain may have.
pub const MAX_JOINTS: usize = 7;

/// What a bad model parameter is. Returned by the constructors here.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// A value is NaN or infinite.
    NotFinite,
    /// The link mass is negative.
    NegativeMass,
    /// The inertia tensor is not symmetric.
    InertiaNotSymmetric,
    /// The inertia tensor is not positive definite (smallest eigenvalue).
    InertiaNotPositiveDefinite(f64),
    /// The coupling matrix is singular (or not finite).
    CouplingSingular,
    /// An actuator parameter is negative where it must not be.
    NegativeActuatorParameter,
    /// A joint limit has min > max.
    LimitsInverted,
}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ModelError::NotFinite => write!(f, "value is not finite"),
            ModelError::NegativeMass => write!(f, "mass is negative"),
            ModelError::InertiaNotSymmetric => write!(f, "inertia tensor is not symmetric"),
            ModelError::InertiaNotPositiveDefinite(e) => write!(
                f,
                "inertia tensor is not positive definite (smallest principal moment {e:.3e} kg·m²)"
            ),
            ModelError::CouplingSingular => write!(f, "coupling matrix is singular"),
            ModelError::NegativeActuatorParameter => {
                write!(f, "actuator parameter is negative")
            }
            ModelError::LimitsInverted => write!(f, "lower limit is above upper limit"),
        }
    }
}

/// Revolute or prismatic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the joint frame's z axis.
    Revolute,
    /// Translation along the joint frame's z axis.
    Prismatic,
}

/// One joint: its kind and the fixed transform from the previous joint frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Previous joint frame ← this joint frame at q = 0.
    pub origin: Transform,
}

impl Joint {
    /// Previous frame ← this frame at position `q`: (rotation, origin).
    pub fn placement(&self, q: f64) -> (Mat3, Vec3) {
        match self.kind {
            JointKind::Revolute => {
                let (s, c) = (libm::sin(q), libm::cos(q));
                let rz = Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
                (self.origin.rotation * rz, self.origin.translation)
            }
            JointKind::Prismatic => (
                self.origin.rotation,
                self.origin.translation + self.origin.rotation.column(2) * q,
            ),
        }
    }
}

/// A rigid link: mass, centre of mass and inertia about the centre of mass,
/// both in the link's joint frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass (m), joint frame.
    pub com: Vec3,
    /// Inertia tensor about the centre of mass (kg·m²), joint-frame axes.
    pub inertia: Mat3,
}

impl Link {
    /// A massless link.
    pub const MASSLESS: Link = Link {
        mass: 0.0,
        com: nalgebra::Vector3::new(0.0, 0.0, 0.0),
        inertia: nalgebra::Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// Checks mass ≥ 0, finite values, a symmetric inertia that is positive
    /// definite (or all zero, for a massless link).
    pub fn new(mass: f64, com: Vec3, inertia: Mat3) -> Result<Link, ModelError> {
        if !mass.is_finite() || com.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::NotFinite);
        }
        if inertia.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::NotFinite);
        }
        if mass < 0.0 {
            return Err(ModelError::NegativeMass);
        }
        let scale = inertia.abs().max().max(1e-300);
        if (inertia - inertia.transpose()).abs().max() > 1e-12 * scale {
            return Err(ModelError::InertiaNotSymmetric);
        }
        let zero = inertia.iter().all(|v| *v == 0.0);
        if !zero {
            let smallest = Link::principal_moments_of(&inertia)[0];
            if smallest <= 0.0 {
                return Err(ModelError::InertiaNotPositiveDefinite(smallest));
            }
        }
        Ok(Link { mass, com, inertia })
    }

    fn principal_moments_of(inertia: &Mat3) -> [f64; 3] {
        let e = inertia.symmetric_eigenvalues();
        let mut m = [e[0], e[1], e[2]];
        m.sort_unstable_by(f64::total_cmp);
        m
    }

    /// Principal moments of inertia, ascending.
    pub fn principal_moments(&self) -> [f64; 3] {
        Link::principal_moments_of(&self.inertia)
    }

    /// Whether each principal moment is at most the sum of the other two,
    /// as for every physical body. Returns the excess when it is violated.
    pub fn triangle_inequality_excess(&self) -> Option<f64> {
        let [a, b, c] = self.principal_moments();
        let excess = c - (a + b);
        (excess > 1e-12 * c.abs().max(1e-300)).then_some(excess)
    }

    /// Inertia about the joint-frame origin (Steiner, seed 003 eq. 1).
    pub fn inertia_about_origin(&self) -> Mat3 {
        let c = self.com;
        self.inertia + (Mat3::identity() * c.dot(&c) - c * c.transpose()) * self.mass
    }

    /// This link re-expressed in a frame where its old frame sits at `t`.
    pub fn transformed(&self, t: &Transform) -> Link {
        Link {
            mass: self.mass,
            com: t.apply(&self.com),
            inertia: t.rotation * self.inertia * t.rotation.transpose(),
        }
    }
}

/// A serial chain of `N` joints in joint frames, with gravity in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SerialChain<const N: usize> {
    /// Joints, base to tip.
    pub joints: [Joint; N],
    /// Link `i` moves with joint `i`.
    pub links: [Link; N],
    /// Last joint frame ← flange (tool) frame.
    pub tool: Transform,
    /// Gravity acceleration in the base frame (m/s²), e.g. (0, 0, −9.81).
    pub gravity: Vec3,
}

impl<const N: usize> SerialChain<N> {
    /// Poses base ← joint frame `i`, for each joint.
    pub fn joint_frames(&self, q: &crate::JointVector<N>) -> [Transform; N] {
        let mut frames = [Transform::IDENTITY; N];
        let mut parent = Transform::IDENTITY;
        for (i, frame) in frames.iter_mut().enumerate() {
            let (r, p) = self.joints[i].placement(q[i]);
            parent = parent.then(&Transform {
                rotation: r,
                translation: p,
            });
            *frame = parent;
        }
        frames
    }

    /// Pose base ← tool frame.
    pub fn tool_pose(&self, q: &crate::JointVector<N>) -> Transform {
        match self.joint_frames(q).last() {
            Some(last) => last.then(&self.tool),
            None => self.tool,
        }
    }

    /// Potential energy −Σ mᵢ gᵀ c̄ᵢ (J), zero at the base origin.
    pub fn potential_energy(&self, q: &crate::JointVector<N>) -> f64 {
        let frames = self.joint_frames(q);
        let mut v = 0.0;
        for (frame, link) in frames.iter().zip(self.links.iter()) {
            v -= link.mass * self.gravity.dot(&frame.apply(&link.com));
        }
        v
    }
}

/// Joint limits and drive data of one actuated coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuator {
    /// Gear ratio G (motor angle = G · joint angle); its sign is the
    /// motor's direction.
    pub gear_ratio: f64,
    /// Motor rotor inertia (kg·m², motor side); reflected as G²·Jm.
    pub rotor_inertia: f64,
    /// Viscous friction, joint side (N·m·s/rad).
    pub viscous: f64,
    /// Coulomb friction, joint side, for q̇ > 0 and q̇ < 0 (N·m; second ≤ 0).
    pub coulomb: [f64; 2],
    /// Position limits (rad or m).
    pub position: [f64; 2],
    /// Velocity limit (rad/s or m/s), symmetric.
    pub velocity: f64,
    /// Torque limit (N·m or N), symmetric.
    pub torque: f64,
}

impl Default for Actuator {
    fn default() -> Self {
        Actuator {
            gear_ratio: 1.0,
            rotor_inertia: 0.0,
            viscous: 0.0,
            coulomb: [0.0, 0.0],
            position: [f64::NEG_INFINITY, f64::INFINITY],
            velocity: f64::INFINITY,
            torque: f64::INFINITY,
        }
    }
}

impl Actuator {
    /// Checks signs and ordering.
    pub fn validate(&self) -> Result<(), ModelError> {
        let finite = [self.gear_ratio, self.rotor_inertia, self.viscous]
            .iter()
            .chain(self.coulomb.iter())
            .all(|v| v.is_finite());
        if !finite || self.position.iter().any(|v| v.is_nan()) {
            return Err(ModelError::NotFinite);
        }
        if self.gear_ratio == 0.0 {
            return Err(ModelError::NegativeActuatorParameter);
        }
        let negative = self.rotor_inertia < 0.0
            || self.viscous < 0.0
            || self.coulomb[0] < 0.0
            || self.coulomb[1] > 0.0
            || self.velocity.is_nan()
            || self.velocity <= 0.0
            || self.torque.is_nan()
            || self.torque <= 0.0;
        if negative {
            return Err(ModelError::NegativeActuatorParameter);
        }
        if self.position[0] > self.position[1] {
            return Err(ModelError::LimitsInverted);
        }
        Ok(())
    }

    /// Reflected rotor inertia G²·Jm (kg·m², joint side).
    pub fn reflected_inertia(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia
    }

    /// Viscous plus Coulomb friction torque at velocity `qd`.
    pub fn friction(&self, qd: f64) -> f64 {
        let coulomb = if qd > 0.0 {
            self.coulomb[0]
        } else if qd < 0.0 {
            self.coulomb[1]
        } else {
            0.0
        };
        self.viscous * qd + coulomb
    }
}

/// Linear coupling q = T θ from actuated coordinates θ to chain joints q.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Coupling<const N: usize> {
    /// q = θ.
    Identity,
    /// q = T θ, with T invertible.
    Linear(JointMatrix<N>),
}

impl<const N: usize> Coupling<N> {
    /// A linear coupling; fails when T is singular.
    pub fn linear(t: JointMatrix<N>) -> Result<Self, ModelError> {
        if t.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::NotFinite);
        }
        if smallest_pivot(t) <= 1e-9 * t.abs().max() {
            return Err(ModelError::CouplingSingular);
        }
        Ok(Coupling::Linear(t))
    }

    /// q = T θ.
    pub fn to_joints(&self, theta: &crate::JointVector<N>) -> crate::JointVector<N> {
        match self {
            Coupling::Identity => *theta,
            Coupling::Linear(t) => t * theta,
        }
    }
}

/// Smallest pivot of Gaussian elimination with partial pivoting (0 when singular).
fn smallest_pivot<const N: usize>(mut a: JointMatrix<N>) -> f64 {
    let mut smallest = f64::INFINITY;
    for col in 0..N {
        let mut best = col;
        for row in col + 1..N {
            if libm::fabs(a[(row, col)]) > libm::fabs(a[(best, col)]) {
                best = row;
            }
        }
        a.swap_rows(col, best);
        let pivot = a[(col, col)];
        smallest = smallest.min(libm::fabs(pivot));
        if pivot == 0.0 {
            return 0.0;
        }
        for row in col + 1..N {
            let factor = a[(row, col)] / pivot;
            for k in col..N {
                a[(row, k)] -= factor * a[(col, k)];
            }
        }
    }
    smallest
}

/// A serial arm: the chain, its coupling and its actuators. The dynamics
/// ([`crate::Dynamics`]) are in actuated coordinates θ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmModel<const N: usize> {
    /// Kinematics and inertia.
    pub chain: SerialChain<N>,
    /// q = T θ.
    pub coupling: Coupling<N>,
    /// One per actuated coordinate.
    pub actuators: [Actuator; N],
}

impl<const N: usize> ArmModel<N> {
    /// A chain with no coupling and ideal actuators.
    pub fn rigid(chain: SerialChain<N>) -> Self {
        ArmModel {
            chain,
            coupling: Coupling::Identity,
            actuators: [Actuator::default(); N],
        }
    }

    /// Friction torque of every actuator at velocities `qd`.
    pub fn friction(&self, qd: &crate::JointVector<N>) -> crate::JointVector<N> {
        crate::JointVector::<N>::from_fn(|i, _| self.actuators[i].friction(qd[i]))
    }

    /// A copy whose links are all `factor` times heavier: masses and inertia
    /// tensors scaled, centres of mass kept (the ±20 % model error of
    /// seed 003 §5.2). M(q), h and g of the chain scale by `factor`; the
    /// rotor inertias do not.
    pub fn with_link_mass_scaled(&self, factor: f64) -> Self {
        let mut out = *self;
        for link in out.chain.links.iter_mut() {
            link.mass *= factor;
            link.inertia *= factor;
        }
        out
    }

    /// A copy with friction removed (for energy checks and ideal plants).
    pub fn without_friction(&self) -> Self {
        let mut m = *self;
        for a in m.actuators.iter_mut() {
            a.viscous = 0.0;
            a.coulomb = [0.0, 0.0];
        }
        m
    }
}
