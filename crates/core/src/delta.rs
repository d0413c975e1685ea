//! The Delta robot of seed 001: closed-form kinematics and the virtual-work
//! dynamic model M(q) q̈ + C(q, q̇) q̇ + G(q) = τ (seed 001 eq. 1–3).
//!
//! Layer: arm model. [`DeltaModel`] implements [`Dynamics<3>`], so control
//! laws drive it exactly like a serial arm. Everything is `no_std`, without
//! allocation and without panics; out-of-workspace states are reported as
//! [`DynamicsError::OutOfWorkspace`] where the signature allows it.
//!
//! # Conventions
//!
//! * Base frame at the centre of the base, z axis **up**; the platform hangs
//!   below the base (z < 0).
//! * Chain i (i = 1, 2, 3) sits at the angle φᵢ about z
//!   ([`DeltaParameters::arm_angles`], nominally 0°, 120°, 240°), with the
//!   radial unit vector uᵢ = (cos φᵢ, sin φᵢ, 0). Its motor axis is the
//!   horizontal line through R uᵢ along e_z × uᵢ.
//! * The joint angle qᵢ is measured from the horizontal, **positive
//!   downward**: the elbow is at Eᵢ = R uᵢ + L_A (cos qᵢ uᵢ − sin qᵢ e_z).
//! * The forearm joins Eᵢ to the platform point p + r uᵢ (the platform only
//!   translates), so each chain closes the loop |p − cᵢ(qᵢ)| = L_B with the
//!   shifted sphere centre cᵢ(qᵢ) = (R − r + L_A cos qᵢ) uᵢ − L_A sin qᵢ e_z.
//! * Differentiating the three loop closures gives A ṗ = B q̇ with rows
//!   Aᵢ = (p − cᵢ)ᵀ and B = diag((p − cᵢ)·∂cᵢ/∂qᵢ), hence J = A⁻¹B and
//!   ṗ = J q̇. The working mode used here ("elbow out") has Bᵢᵢ > 0: the
//!   elbow lies outside the line from the shoulder to the platform point.
//! * A pose with |det A| < [`PARALLEL_SINGULARITY_TOLERANCE`] · L_B³ (a
//!   parallel singularity) is outside the workspace.
//!
//! # The lumped-mass model (Codourey's simplification)
//!
//! Seed 001 takes the model from its ref. 22 (Codourey). Each forearm (the
//! parallelogram of one chain, mass m_fb, **per chain**) is split into two
//! point masses: the share [`FOREARM_ELBOW_SHARE`] (½) at the elbow and the
//! rest at the platform. Then
//!
//! * m_nt = m_n + 3 (1 − ½) m_fb, the total translating mass;
//! * m_e = m_c + ½ m_fb, the point mass at each elbow (distance L_A);
//! * I_b = G² J_m + I_br + m_e L_A², the inertia about each motor axis
//!   (reflected rotor, upper arm about the axis, elbow mass);
//! * m_b r_Gb = m_br r_Gb + m_e L_A, the first moment of upper arm and elbow
//!   mass about the motor axis, as it enters eq. 2.
//!
//! Rotational inertia of the forearms about their own axes is neglected, as
//! in the paper.
//!
//! # Signs of the gravity terms
//!
//! With z up, the potential energy is
//! V(q) = m_nt g z(q) − m_b r_Gb g Σᵢ sin qᵢ (the upper-arm centre of mass is
//! at height −r_Gb sin qᵢ). The gravity vector is G = ∂V/∂q:
//! ∂/∂qᵢ(−m_b r_Gb g sin qᵢ) = −m_b r_Gb g cos qᵢ = −τ_Gb,ᵢ (eq. 2) and
//! ∂(m_nt g z)/∂q = m_nt g Jᵀ e_z = −Jᵀ m_nt (0, 0, −g)ᵀ = −τ_Gn (eq. 3).
//! So G = −τ_Gn − τ_Gb exactly as in eq. 1: τ_Gb and τ_Gn are the torques
//! that gravity exerts on the joints, G what the motors must supply. (The
//! paper calls τ_Gn the torque "of the inertial force"; eq. 3 is the
//! platform's weight.) Kinetic energy T = ½ q̇ᵀ I_b q̇ + ½ m_nt |J q̇|² gives
//! M = I_b + m_nt JᵀJ and C = m_nt Jᵀ J̇ through Lagrange's equations; then
//! Ṁ − 2C = m_nt (J̇ᵀJ − JᵀJ̇) is skew-symmetric.
//!
//! # Parameters of the ISIR 88 robot
//!
//! [`DeltaParameters::isir88`] uses Table 1 of seed 001 for L_A, L_B, m_n,
//! m_br, m_fb and m_c. The paper gives neither the base and platform radii,
//! the upper-arm centre of mass nor the motor inertia; the values chosen are
//! those of a Delta of this size: R = 0.11 m, r = 0.04 m (the seed's
//! semi-ellipse from (0.20, 0, −0.43) m to (−0.20, 0, −0.43) m with a 0.05–
//! 0.08 m rise then needs 5°–80° of joint travel, with the forearms at least
//! 54° away from the upper arms), an upper arm modelled as a uniform bar
//! (r_Gb = L_A/2, I_br = m_br L_A²/3), and a small brushed DC motor of rotor
//! inertia 3·10⁻⁶ kg·m² behind the belt transmission of ratio 12 (seed 001
//! §4).

use crate::dynamics::{Dynamics, DynamicsError, Implementation, Terms};
use crate::linalg::{JointMatrix, JointVector, Mat3, Vec3};

/// Share of each forearm's mass lumped at its elbow; the rest (1 − share)
/// moves with the platform (Codourey's simplification, see the module doc).
pub const FOREARM_ELBOW_SHARE: f64 = 0.5;

/// A pose is outside the workspace (parallel singularity) when
/// |det A| < this · L_B³, A being the matrix of forearm vectors.
pub const PARALLEL_SINGULARITY_TOLERANCE: f64 = 1e-6;

/// Geometric and inertial parameters of a Delta robot (SI units).
///
/// Fields are public; [`DeltaModel::new`] validates them once, before the
/// real-time loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeltaParameters {
    /// R (m): distance of each motor axis from the base centre.
    pub base_radius: f64,
    /// r (m): distance of each forearm's platform joint from the platform
    /// centre. Zero (a point platform) is allowed.
    pub platform_radius: f64,
    /// L_A (m): upper arm length, motor axis to elbow (Table 1: 0.205).
    pub upper_arm_length: f64,
    /// L_B (m): forearm length, elbow to platform joint (Table 1: 0.380).
    pub forearm_length: f64,
    /// m_n (kg): mass of the travelling plate (Table 1: 0.042).
    pub platform_mass: f64,
    /// m_br (kg): mass of one upper arm (Table 1: 0.098).
    pub upper_arm_mass: f64,
    /// m_fb (kg): mass of the forearm of **one chain** (both bars of its
    /// parallelogram; Table 1: 0.028).
    pub forearm_mass: f64,
    /// m_c (kg): mass of one elbow (Table 1: 0.015).
    pub elbow_mass: f64,
    /// r_Gb (m): distance of the upper arm's centre of mass from the motor
    /// axis, along the arm (negative for a counterweighted arm).
    pub upper_arm_com: f64,
    /// I_br (kg·m²): inertia of one upper arm about its motor axis.
    pub upper_arm_inertia: f64,
    /// J_m (kg·m², motor side): rotor (and motor pulley) inertia; reflected
    /// to the joint as G² J_m.
    pub motor_inertia: f64,
    /// G: transmission ratio, motor angle / joint angle (12 for the belt of
    /// seed 001 §4).
    pub gear_ratio: f64,
    /// g (m/s², positive): gravitational acceleration, acting along −z.
    pub gravity: f64,
    /// φᵢ (rad): angle of chain i about z, measured from x.
    pub arm_angles: [f64; 3],
}

/// Why a set of [`DeltaParameters`] is rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum DeltaParameterError {
    /// R, L_A or L_B is not positive, r is negative, or r_Gb is not finite.
    NonPositiveLength,
    /// m_n is not positive, or another mass is negative or not finite.
    InvalidMass,
    /// An inertia is negative or not finite, I_br < m_br r_Gb² (impossible
    /// by the parallel-axis theorem), or I_b is zero.
    InvalidInertia,
    /// The gear ratio is zero or not finite.
    InvalidGearRatio,
    /// Gravity is negative or not finite.
    InvalidGravity,
    /// Two chains share an angle (the loop equations are dependent) or an
    /// angle is not finite.
    DegenerateArmAngles,
    /// The forearms cannot reach the platform in any pose:
    /// |R − r| − L_A ≥ L_B.
    CannotClose,
}

impl core::fmt::Display for DeltaParameterError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let text = match self {
            DeltaParameterError::NonPositiveLength => "a Delta length is not positive",
            DeltaParameterError::InvalidMass => "a Delta mass is invalid",
            DeltaParameterError::InvalidInertia => "a Delta inertia is invalid",
            DeltaParameterError::InvalidGearRatio => "the Delta gear ratio is zero or not finite",
            DeltaParameterError::InvalidGravity => "gravity is negative or not finite",
            DeltaParameterError::DegenerateArmAngles => "two Delta chains share an angle",
            DeltaParameterError::CannotClose => "the Delta forearms are too short to close the loops",
        };
        f.write_str(text)
    }
}

impl DeltaParameters {
    /// The ISIR 88 Delta of seed 001 (Table 1 plus the documented choices
    /// for R, r, r_Gb, I_br and J_m, see the module doc).
    pub fn isir88() -> Self {
        let upper_arm_length = 0.205;
        let upper_arm_mass = 0.098;
        Self {
            base_radius: 0.11,
            platform_radius: 0.04,
            upper_arm_length,
            forearm_length: 0.380,
            platform_mass: 0.042,
            upper_arm_mass,
            forearm_mass: 0.028,
            elbow_mass: 0.015,
            // Uniform bar: centre of mass at L_A/2, inertia m L_A²/3 about the axis.
            upper_arm_com: 0.5 * upper_arm_length,
            upper_arm_inertia: upper_arm_mass * upper_arm_length * upper_arm_length / 3.0,
            motor_inertia: 3.0e-6,
            gear_ratio: 12.0,
            gravity: 9.81,
            arm_angles: [
                0.0,
                2.0 * core::f64::consts::FRAC_PI_3,
                4.0 * core::f64::consts::FRAC_PI_3,
            ],
        }
    }

    /// Checks the parameters (see [`DeltaParameterError`] for the rules).
    pub fn validate(&self) -> Result<(), DeltaParameterError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let non_negative = |x: f64| x.is_finite() && x >= 0.0;
        if !(positive(self.base_radius)
            && non_negative(self.platform_radius)
            && positive(self.upper_arm_length)
            && positive(self.forearm_length)
            && self.upper_arm_com.is_finite())
        {
            return Err(DeltaParameterError::NonPositiveLength);
        }
        if !(positive(self.platform_mass)
            && non_negative(self.upper_arm_mass)
            && non_negative(self.forearm_mass)
            && non_negative(self.elbow_mass))
        {
            return Err(DeltaParameterError::InvalidMass);
        }
        if !(self.gear_ratio.is_finite() && self.gear_ratio != 0.0) {
            return Err(DeltaParameterError::InvalidGearRatio);
        }
        let parallel_axis_bound = self.upper_arm_mass * self.upper_arm_com * self.upper_arm_com;
        if !(non_negative(self.upper_arm_inertia)
            && non_negative(self.motor_inertia)
            && self.upper_arm_inertia >= parallel_axis_bound * (1.0 - 1e-12)
            && self.arm_inertia() > 0.0)
        {
            return Err(DeltaParameterError::InvalidInertia);
        }
        if !non_negative(self.gravity) {
            return Err(DeltaParameterError::InvalidGravity);
        }
        if self.arm_angles.iter().any(|a| !a.is_finite()) {
            return Err(DeltaParameterError::DegenerateArmAngles);
        }
        // Area of the triangle of the radial unit vectors: 3√3/4 for 120°
        // spacing, zero when two angles coincide.
        let u = self.arm_angles.map(radial);
        let area = 0.5 * (u[1] - u[0]).cross(&(u[2] - u[0])).norm();
        if area < 1e-3 {
            return Err(DeltaParameterError::DegenerateArmAngles);
        }
        // The symmetric pose brings all shifted centres to distance
        // |R − r + L_A cos q| from the axis, whose minimum over q is
        // max(0, |R − r| − L_A); the loops close iff that is below L_B.
        let offset = libm::fabs(self.base_radius - self.platform_radius);
        if offset - self.upper_arm_length >= self.forearm_length {
            return Err(DeltaParameterError::CannotClose);
        }
        Ok(())
    }

    /// m_nt (kg): platform mass plus the forearm shares at the platform.
    pub fn moving_mass(&self) -> f64 {
        self.platform_mass + 3.0 * (1.0 - FOREARM_ELBOW_SHARE) * self.forearm_mass
    }

    /// m_e (kg): point mass lumped at each elbow (elbow + forearm share).
    pub fn elbow_lumped_mass(&self) -> f64 {
        self.elbow_mass + FOREARM_ELBOW_SHARE * self.forearm_mass
    }

    /// I_b (kg·m²): inertia about each motor axis, G² J_m + I_br + m_e L_A².
    pub fn arm_inertia(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.motor_inertia
            + self.upper_arm_inertia
            + self.elbow_lumped_mass() * self.upper_arm_length * self.upper_arm_length
    }

    /// m_b r_Gb (kg·m): first moment of upper arm and elbow mass about the
    /// motor axis, as in seed 001 eq. 2.
    pub fn arm_first_moment(&self) -> f64 {
        self.upper_arm_mass * self.upper_arm_com + self.elbow_lumped_mass() * self.upper_arm_length
    }
}

/// Radial unit vector of a chain at angle `phi` about z.
fn radial(phi: f64) -> Vec3 {
    Vec3::new(libm::cos(phi), libm::sin(phi), 0.0)
}

/// Matrix with the given rows.
fn from_rows(r: &[Vec3; 3]) -> Mat3 {
    Mat3::new(
        r[0].x, r[0].y, r[0].z, r[1].x, r[1].y, r[1].z, r[2].x, r[2].y, r[2].z,
    )
}

/// The kinematic quantities at one pose, shared by J, J̇ and the dynamics.
struct Pose {
    /// Platform position p.
    p: Vec3,
    /// Forearm vectors dᵢ = p − cᵢ (the rows of A).
    d: [Vec3; 3],
    /// ∂cᵢ/∂qᵢ.
    dc: [Vec3; 3],
    /// ∂²cᵢ/∂qᵢ².
    ddc: [Vec3; 3],
    /// A⁻¹.
    a_inv: Mat3,
    /// J = A⁻¹ B.
    j: Mat3,
}

/// The Delta robot of seed 001: kinematics and the virtual-work model.
///
/// Built once from validated [`DeltaParameters`]; every method afterwards
/// is allocation-free, panic-free and of constant cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeltaModel {
    params: DeltaParameters,
    radial: [Vec3; 3],
    moving_mass: f64,
    arm_inertia: f64,
    arm_first_moment: f64,
}

impl DeltaModel {
    /// Validates `params` and precomputes the lumped masses.
    pub fn new(params: DeltaParameters) -> Result<Self, DeltaParameterError> {
        params.validate()?;
        Ok(Self {
            params,
            radial: params.arm_angles.map(radial),
            moving_mass: params.moving_mass(),
            arm_inertia: params.arm_inertia(),
            arm_first_moment: params.arm_first_moment(),
        })
    }

    /// The parameters the model was built from.
    pub fn parameters(&self) -> &DeltaParameters {
        &self.params
    }

    /// m_nt (kg), see [`DeltaParameters::moving_mass`].
    pub fn moving_mass(&self) -> f64 {
        self.moving_mass
    }

    /// I_b (kg·m²), see [`DeltaParameters::arm_inertia`].
    pub fn arm_inertia(&self) -> f64 {
        self.arm_inertia
    }

    /// m_b r_Gb (kg·m), see [`DeltaParameters::arm_first_moment`].
    pub fn arm_first_moment(&self) -> f64 {
        self.arm_first_moment
    }

    /// Shifted sphere centre cᵢ(qᵢ) = (R − r + L_A cos qᵢ) uᵢ − L_A sin qᵢ e_z.
    fn centre(&self, i: usize, qi: f64) -> Vec3 {
        let la = self.params.upper_arm_length;
        let (s, c) = (libm::sin(qi), libm::cos(qi));
        self.radial[i] * (self.params.base_radius - self.params.platform_radius + la * c)
            - Vec3::z() * (la * s)
    }

    /// Inverse kinematics: the joint angles that put the platform centre at
    /// `p` (m, base frame), in the elbow-out working mode, each in (−π, π].
    ///
    /// Closed form per chain: with x, y the radial and tangential
    /// coordinates of p and X = x − (R − r), the loop closure reads
    /// −2 X L_A cos q + 2 z L_A sin q = L_B² − L_A² − X² − y² − z² = K, i.e.
    /// ρ cos(q − α) = K, and the elbow-out root is q = α + acos(K/ρ).
    ///
    /// Errors: [`DynamicsError::OutOfWorkspace`] when a chain cannot reach
    /// `p` or `p` is not finite.
    ///
    /// # Real-time
    /// No allocation, no panic, constant cost (three atan2/acos/sqrt), no
    /// blocking.
    pub fn inverse_kinematics(&self, p: &Vec3) -> Result<JointVector<3>, DynamicsError> {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(DynamicsError::OutOfWorkspace);
        }
        let la = self.params.upper_arm_length;
        let lb = self.params.forearm_length;
        let offset = self.params.base_radius - self.params.platform_radius;
        let mut q = JointVector::<3>::zeros();
        for (i, u) in self.radial.iter().enumerate() {
            let x = p.x * u.x + p.y * u.y;
            let y = -p.x * u.y + p.y * u.x;
            let xx = x - offset;
            // Loop closure |p − cᵢ|² = L_B² as a cos q + b sin q = K.
            let k = lb * lb - la * la - xx * xx - y * y - p.z * p.z;
            let a = -2.0 * xx * la;
            let b = 2.0 * p.z * la;
            let rho = libm::sqrt(a * a + b * b);
            if !(rho.is_finite() && rho > 0.0) || libm::fabs(k) > rho {
                return Err(DynamicsError::OutOfWorkspace);
            }
            let mut qi = libm::atan2(b, a) + libm::acos(k / rho);
            if qi > core::f64::consts::PI {
                qi -= 2.0 * core::f64::consts::PI;
            }
            q[i] = qi;
        }
        Ok(q)
    }

    /// Forward kinematics: the platform centre (m, base frame) for joint
    /// angles `q`, the lower of the two intersections of the three spheres
    /// of radius L_B about the shifted elbows cᵢ(qᵢ).
    ///
    /// Errors: [`DynamicsError::OutOfWorkspace`] when the spheres do not
    /// meet, their centres are collinear, or `q` is not finite.
    ///
    /// # Real-time
    /// No allocation, no panic, constant cost (six sin/cos, two sqrt), no
    /// blocking.
    pub fn forward_kinematics(&self, q: &JointVector<3>) -> Result<Vec3, DynamicsError> {
        if !q.iter().all(|x| x.is_finite()) {
            return Err(DynamicsError::OutOfWorkspace);
        }
        let c = [self.centre(0, q[0]), self.centre(1, q[1]), self.centre(2, q[2])];
        let lb = self.params.forearm_length;
        let a = c[1] - c[0];
        let b = c[2] - c[0];
        let n = a.cross(&b);
        let n2 = n.norm_squared();
        if !(n2.is_finite() && n2 > 1e-20 * lb * lb * lb * lb) {
            return Err(DynamicsError::OutOfWorkspace);
        }
        // Circumcentre of the centres' triangle, equidistant from all three.
        let circumcentre = c[0] + (b * a.norm_squared() - a * b.norm_squared()).cross(&n) / (2.0 * n2);
        let h2 = lb * lb - (circumcentre - c[0]).norm_squared();
        if !(h2.is_finite() && h2 >= 0.0) {
            return Err(DynamicsError::OutOfWorkspace);
        }
        let mut normal = n / libm::sqrt(n2);
        if normal.z > 0.0 {
            normal = -normal;
        }
        Ok(circumcentre + normal * libm::sqrt(h2))
    }

    /// Forward kinematics plus the loop-closure matrices.
    fn pose(&self, q: &JointVector<3>) -> Result<Pose, DynamicsError> {
        let p = self.forward_kinematics(q)?;
        let la = self.params.upper_arm_length;
        let lb = self.params.forearm_length;
        let d = [0, 1, 2].map(|i| p - self.centre(i, q[i]));
        let dc = [0, 1, 2].map(|i| {
            let (s, c) = (libm::sin(q[i]), libm::cos(q[i]));
            -(self.radial[i] * (la * s)) - Vec3::z() * (la * c)
        });
        let ddc = [0, 1, 2].map(|i| {
            let (s, c) = (libm::sin(q[i]), libm::cos(q[i]));
            Vec3::z() * (la * s) - self.radial[i] * (la * c)
        });
        let a = from_rows(&d);
        let det = a.determinant();
        if !(det.is_finite() && libm::fabs(det) >= PARALLEL_SINGULARITY_TOLERANCE * lb * lb * lb) {
            return Err(DynamicsError::OutOfWorkspace);
        }
        let a_inv = a.try_inverse().ok_or(DynamicsError::OutOfWorkspace)?;
        let b = Vec3::new(d[0].dot(&dc[0]), d[1].dot(&dc[1]), d[2].dot(&dc[2]));
        let j = a_inv * Mat3::from_diagonal(&b);
        Ok(Pose {
            p,
            d,
            dc,
            ddc,
            a_inv,
            j,
        })
    }

    /// J̇ = A⁻¹ (Ḃ − Ȧ J), from differentiating A J = B along q̇.
    fn pose_jacobian_derivative(&self, pose: &Pose, qd: &JointVector<3>) -> Mat3 {
        let pd = pose.j * qd;
        // Ȧᵢ = (ṗ − ∂cᵢ/∂qᵢ q̇ᵢ)ᵀ.
        let ad = [0, 1, 2].map(|i| pd - pose.dc[i] * qd[i]);
        let bd = Vec3::from_fn(|i, _| ad[i].dot(&pose.dc[i]) + pose.d[i].dot(&pose.ddc[i]) * qd[i]);
        pose.a_inv * (Mat3::from_diagonal(&bd) - from_rows(&ad) * pose.j)
    }

    /// The platform position p and the Jacobian J (ṗ = J q̇), J = A⁻¹B from
    /// the loop-closure constraints.
    ///
    /// Errors: [`DynamicsError::OutOfWorkspace`] outside the workspace or
    /// near a parallel singularity (see the module doc).
    ///
    /// # Real-time
    /// No allocation, no panic, constant cost (forward kinematics plus a
    /// 3×3 inverse), no blocking.
    pub fn jacobian(&self, q: &JointVector<3>) -> Result<(Vec3, Mat3), DynamicsError> {
        let pose = self.pose(q)?;
        Ok((pose.p, pose.j))
    }

    /// The time derivative J̇(q, q̇) of the Jacobian, so that
    /// p̈ = J q̈ + J̇ q̇.
    ///
    /// Errors as [`DeltaModel::jacobian`].
    ///
    /// # Real-time
    /// No allocation, no panic, constant cost, no blocking.
    pub fn jacobian_derivative(
        &self,
        q: &JointVector<3>,
        qd: &JointVector<3>,
    ) -> Result<Mat3, DynamicsError> {
        let pose = self.pose(q)?;
        Ok(self.pose_jacobian_derivative(&pose, qd))
    }

    /// The Coriolis and centrifugal matrix C(q, q̇) = m_nt Jᵀ J̇ (seed 001
    /// eq. 1), with h = C q̇ and Ṁ − 2C skew-symmetric.
    ///
    /// Errors as [`DeltaModel::jacobian`].
    ///
    /// # Real-time
    /// No allocation, no panic, constant cost, no blocking.
    pub fn coriolis_matrix(&self, q: &JointVector<3>, qd: &JointVector<3>) -> Result<Mat3, DynamicsError> {
        let pose = self.pose(q)?;
        // eq. 1: C = Jᵀ m_nt J̇.
        Ok(pose.j.transpose() * self.pose_jacobian_derivative(&pose, qd) * self.moving_mass)
    }

    /// τ_Gb = m_b r_Gb g (cos q₁, cos q₂, cos q₃) (seed 001 eq. 2).
    fn arm_gravity_torque(&self, q: &JointVector<3>) -> JointVector<3> {
        // eq. 2
        q.map(libm::cos) * (self.arm_first_moment * self.params.gravity)
    }

    /// The inverse dynamics with the platform terms, given the pose.
    fn platform_terms(
        &self,
        pose: &Pose,
        qd: &JointVector<3>,
        qdd: &JointVector<3>,
        terms: Terms,
    ) -> JointVector<3> {
        // m_nt Jᵀ (J q̈ + J̇ q̇ − g⃗): the platform part of M q̈ + C q̇ − τ_Gn (eq. 1, 3).
        let mut acc = pose.j * qdd;
        if terms.velocity {
            acc += self.pose_jacobian_derivative(pose, qd) * qd;
        }
        if terms.gravity {
            // eq. 3: −τ_Gn = Jᵀ m_nt (0, 0, g).
            acc.z += self.params.gravity;
        }
        pose.j.tr_mul(&acc) * self.moving_mass
    }

    /// The arm part I_b q̈ [− τ_Gb].
    fn arm_terms(&self, q: &JointVector<3>, qdd: &JointVector<3>, terms: Terms) -> JointVector<3> {
        // eq. 1: M = I_b + …, G = … − τ_Gb.
        let mut tau = qdd * self.arm_inertia;
        if terms.gravity {
            tau -= self.arm_gravity_torque(q);
        }
        tau
    }
}

/// The virtual-work model of seed 001 eq. 1–3.
///
/// # Out of the workspace
/// The trait's inverse dynamics cannot fail, so at a pose outside the
/// workspace (see [`DeltaModel::jacobian`]) the platform terms are dropped:
/// inverse dynamics returns the upper-arm part I_b q̈ − τ_Gb only, the mass
/// matrix is I_b·I, and the potential energy has no platform term. All
/// stay finite and M stays positive definite. For non-finite inputs the
/// inverse dynamics returns zero. [`Dynamics::forward_dynamics`] returns
/// [`DynamicsError::OutOfWorkspace`] instead.
///
/// # Real-time
/// No allocation, no panic, no blocking; each method costs one forward
/// kinematics, one 3×3 inverse and a few dozen flops (forward dynamics adds
/// a 3×3 Cholesky).
impl Dynamics<3> for DeltaModel {
    fn inverse_dynamics_terms(
        &self,
        q: &JointVector<3>,
        qd: &JointVector<3>,
        qdd: &JointVector<3>,
        terms: Terms,
    ) -> JointVector<3> {
        let finite = |v: &JointVector<3>| v.iter().all(|x| x.is_finite());
        if !(finite(q) && finite(qd) && finite(qdd)) {
            return JointVector::zeros();
        }
        let tau = self.arm_terms(q, qdd, terms);
        match self.pose(q) {
            Ok(pose) => tau + self.platform_terms(&pose, qd, qdd, terms),
            Err(_) => tau,
        }
    }

    fn mass_matrix(&self, q: &JointVector<3>) -> JointMatrix<3> {
        // eq. 1: M = I_b + m_nt JᵀJ.
        let arm = Mat3::identity() * self.arm_inertia;
        match self.pose(q) {
            Ok(pose) => arm + pose.j.tr_mul(&pose.j) * self.moving_mass,
            Err(_) => arm,
        }
    }

    fn potential_energy(&self, q: &JointVector<3>) -> f64 {
        if !q.iter().all(|x| x.is_finite()) {
            return 0.0;
        }
        let g = self.params.gravity;
        // V = −m_b r_Gb g Σ sin qᵢ + m_nt g z; ∂V/∂q = −τ_Gb − τ_Gn (eq. 1–3).
        let arms = -self.arm_first_moment * g * q.iter().map(|x| libm::sin(*x)).sum::<f64>();
        match self.forward_kinematics(q) {
            Ok(p) => arms + self.moving_mass * g * p.z,
            Err(_) => arms,
        }
    }

    fn implementation(&self) -> Implementation {
        Implementation::ClosedForm
    }

    fn forward_dynamics(
        &self,
        q: &JointVector<3>,
        qd: &JointVector<3>,
        tau: &JointVector<3>,
    ) -> Result<JointVector<3>, DynamicsError> {
        let pose = self.pose(q)?;
        let zero = JointVector::zeros();
        let m = Mat3::identity() * self.arm_inertia + pose.j.tr_mul(&pose.j) * self.moving_mass;
        let rhs =
            tau - self.arm_terms(q, &zero, Terms::ALL) - self.platform_terms(&pose, qd, &zero, Terms::ALL);
        let chol = nalgebra::Cholesky::new(m).ok_or(DynamicsError::MassMatrixNotPositiveDefinite)?;
        Ok(chol.solve(&rhs))
    }
}

impl crate::trajectory::InverseKinematics<3> for DeltaModel {
    fn inverse_kinematics(&self, position: &Vec3) -> Option<JointVector<3>> {
        DeltaModel::inverse_kinematics(self, position).ok()
    }
}
