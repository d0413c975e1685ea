//! The dynamics regressor: τ = Y(θ, θ̇, θ̈) φ, linear in the standard
//! parameters φ of a serial arm (seed 003 §3: with the inertia expressed
//! about each link's frame origin, eq. 1, the Newton–Euler model is linear
//! in the inertial parameters; Atkeson, An & Hollerbach 1986 eq. 8–12).
//!
//! φ has [`PARAMETERS_PER_JOINT`] entries per joint, joint by joint, in the
//! order of [`ParameterKind::ALL`]: the link's 10 inertial parameters
//! (mass M; first moments MX, MY, MZ = m·c; the inertia tensor about the
//! joint-frame origin XX, XY, XZ, YY, YZ, ZZ, all in the joint frame of
//! [`crate::model`]), then the actuator's reflected rotor inertia IA = G²·Jm,
//! viscous friction FV and the Coulomb levels FC+ (for θ̇ > 0) and FC− (for
//! θ̇ < 0, ≤ 0), exactly the terms [`crate::model::ArmModel`]'s dynamics
//! and [`crate::model::ArmModel::friction`] compute. With a linear joint
//! coupling q = T θ the link columns map by Tᵀ, as the dynamics do.
//!
//! Built from the same joint placements and the same outward recursion as
//! the generic RNEA ([`super::rnea`]); the inward recursion carries each
//! link's 6×10 wrench block down the chain instead of a wrench.

use crate::linalg::{JointVector, Mat3, Vec3, skew};
use crate::model::{Actuator, ArmModel, Coupling, JointKind, Link, MAX_JOINTS, ModelError};

/// Inertial parameters per link.
pub const LINK_PARAMETERS: usize = 10;
/// Standard parameters per joint: the link's 10, rotor inertia, viscous and
/// two Coulomb levels.
pub const PARAMETERS_PER_JOINT: usize = 14;
/// Most standard parameters of any arm (a chain of [`MAX_JOINTS`]).
pub const MAX_PARAMETERS: usize = PARAMETERS_PER_JOINT * MAX_JOINTS;

/// Number of standard parameters of an arm of `joints` joints.
pub const fn parameter_count(joints: usize) -> usize {
    PARAMETERS_PER_JOINT * joints
}

/// What one standard parameter is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParameterKind {
    /// Link mass m (kg).
    Mass,
    /// First moment m·c_x (kg·m).
    FirstMomentX,
    /// First moment m·c_y (kg·m).
    FirstMomentY,
    /// First moment m·c_z (kg·m).
    FirstMomentZ,
    /// Inertia about the joint-frame origin, xx (kg·m²).
    InertiaXX,
    /// Inertia about the origin, xy.
    InertiaXY,
    /// Inertia about the origin, xz.
    InertiaXZ,
    /// Inertia about the origin, yy.
    InertiaYY,
    /// Inertia about the origin, yz.
    InertiaYZ,
    /// Inertia about the origin, zz.
    InertiaZZ,
    /// Reflected rotor inertia G²·Jm (kg·m², joint side).
    RotorInertia,
    /// Viscous friction (N·m·s/rad).
    Viscous,
    /// Coulomb friction for θ̇ > 0 (N·m).
    CoulombPositive,
    /// Coulomb friction for θ̇ < 0 (N·m, ≤ 0).
    CoulombNegative,
}

impl ParameterKind {
    /// Every kind, in the order of φ within one joint.
    pub const ALL: [ParameterKind; PARAMETERS_PER_JOINT] = [
        ParameterKind::Mass,
        ParameterKind::FirstMomentX,
        ParameterKind::FirstMomentY,
        ParameterKind::FirstMomentZ,
        ParameterKind::InertiaXX,
        ParameterKind::InertiaXY,
        ParameterKind::InertiaXZ,
        ParameterKind::InertiaYY,
        ParameterKind::InertiaYZ,
        ParameterKind::InertiaZZ,
        ParameterKind::RotorInertia,
        ParameterKind::Viscous,
        ParameterKind::CoulombPositive,
        ParameterKind::CoulombNegative,
    ];

    /// Khalil's symbol (M, MX, .., XX, .., IA, FV, FC+, FC−), without the
    /// joint number.
    pub fn symbol(self) -> &'static str {
        match self {
            ParameterKind::Mass => "M",
            ParameterKind::FirstMomentX => "MX",
            ParameterKind::FirstMomentY => "MY",
            ParameterKind::FirstMomentZ => "MZ",
            ParameterKind::InertiaXX => "XX",
            ParameterKind::InertiaXY => "XY",
            ParameterKind::InertiaXZ => "XZ",
            ParameterKind::InertiaYY => "YY",
            ParameterKind::InertiaYZ => "YZ",
            ParameterKind::InertiaZZ => "ZZ",
            ParameterKind::RotorInertia => "IA",
            ParameterKind::Viscous => "FV",
            ParameterKind::CoulombPositive => "FC+",
            ParameterKind::CoulombNegative => "FC-",
        }
    }

    /// Position within one joint's block of φ.
    pub fn offset(self) -> usize {
        self as usize
    }

    /// Whether it is one of the link's 10 inertial parameters.
    pub fn is_inertial(self) -> bool {
        self.offset() < LINK_PARAMETERS
    }

    /// Whether it is a friction parameter (FV, FC+, FC−).
    pub fn is_friction(self) -> bool {
        matches!(
            self,
            ParameterKind::Viscous | ParameterKind::CoulombPositive | ParameterKind::CoulombNegative
        )
    }
}

/// One standard parameter: its joint (0-based) and kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Parameter {
    /// Joint (and link) index, 0-based.
    pub joint: usize,
    /// What it is.
    pub kind: ParameterKind,
}

impl Parameter {
    /// The parameter at `index` of φ.
    pub fn at(index: usize) -> Parameter {
        Parameter {
            joint: index / PARAMETERS_PER_JOINT,
            kind: ParameterKind::ALL[index % PARAMETERS_PER_JOINT],
        }
    }

    /// Its index in φ.
    pub fn index(self) -> usize {
        self.joint * PARAMETERS_PER_JOINT + self.kind.offset()
    }
}

impl core::fmt::Display for Parameter {
    /// Khalil's name with the 1-based joint number: `XX3`, `FC+2`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}{}", self.kind.symbol(), self.joint + 1)
    }
}

/// Why a regressor could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum RegressorError {
    /// The caller's storage is shorter than `needed` values.
    BufferTooSmall {
        /// f64 values needed.
        needed: usize,
    },
}

impl core::fmt::Display for RegressorError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RegressorError::BufferTooSmall { needed } => {
                write!(f, "regressor storage too small: {needed} values needed")
            }
        }
    }
}

/// The standard parameters φ of `arm` into `phi` (its first
/// [`parameter_count`]`(N)` entries).
///
/// # Real-time
/// No allocation; O(N). Fails only on a short `phi`.
pub fn standard_parameters<const N: usize>(arm: &ArmModel<N>, phi: &mut [f64]) -> Result<(), RegressorError> {
    let needed = parameter_count(N);
    let phi = phi
        .get_mut(..needed)
        .ok_or(RegressorError::BufferTooSmall { needed })?;
    for (j, block) in phi.chunks_exact_mut(PARAMETERS_PER_JOINT).enumerate() {
        let link = &arm.chain.links[j];
        let mc = link.com * link.mass;
        // Inertia about the frame origin (Steiner, seed 003 eq. 1).
        let io = link.inertia_about_origin();
        let a = &arm.actuators[j];
        block.copy_from_slice(&[
            link.mass,
            mc.x,
            mc.y,
            mc.z,
            io[(0, 0)],
            io[(0, 1)],
            io[(0, 2)],
            io[(1, 1)],
            io[(1, 2)],
            io[(2, 2)],
            a.reflected_inertia(),
            a.viscous,
            a.coulomb[0],
            a.coulomb[1],
        ]);
    }
    Ok(())
}

/// The link of one joint's standard parameters `block` (its first 10):
/// c = (m·c)/m and the inertia about the centre of mass by Steiner's law
/// backwards (seed 003 eq. 1). A massless link must have zero first
/// moments. Checked as [`Link::new`] checks (positive definite tensor).
pub fn link_from_parameters(block: &[f64]) -> Result<Link, ModelError> {
    let [m, mx, my, mz, xx, xy, xz, yy, yz, zz] = match block.get(..LINK_PARAMETERS) {
        Some(&[m, mx, my, mz, xx, xy, xz, yy, yz, zz]) => [m, mx, my, mz, xx, xy, xz, yy, yz, zz],
        _ => return Err(ModelError::NotFinite),
    };
    let io = Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
    let mc = Vec3::new(mx, my, mz);
    if m <= 0.0 {
        if m < 0.0 {
            return Err(ModelError::NegativeMass);
        }
        if mc.norm() > 0.0 {
            return Err(ModelError::NotFinite);
        }
        return Link::new(0.0, Vec3::zeros(), io);
    }
    let c = mc / m;
    let ic = io - (Mat3::identity() * c.dot(&c) - c * c.transpose()) * m;
    Link::new(m, c, ic)
}

/// The actuator `base` with one joint's friction and rotor parameters of
/// `block` (entries 10..14): Jm = IA/G², viscous, Coulomb levels.
pub fn actuator_from_parameters(base: &Actuator, block: &[f64]) -> Result<Actuator, ModelError> {
    let Some(&[ia, fv, fcp, fcn]) = block.get(LINK_PARAMETERS..PARAMETERS_PER_JOINT) else {
        return Err(ModelError::NotFinite);
    };
    let g = base.gear_ratio;
    let a = Actuator {
        rotor_inertia: ia / (g * g),
        viscous: fv,
        coulomb: [fcp, fcn],
        ..*base
    };
    a.validate().map(|()| a)
}

/// Y(θ, θ̇, θ̈) of an `N`-joint arm in caller storage: N rows of
/// [`parameter_count`]`(N)` values, row-major.
///
/// ```
/// use rtarm_core::dynamics::regressor::{Regressor, parameter_count, standard_parameters};
/// use rtarm_core::linalg::JointVector;
/// use rtarm_core::model::{ArmModel, DhParameters, Link, SerialChain};
/// use rtarm_core::Dynamics;
/// use nalgebra::{Matrix3, Vector3};
///
/// let link = Link::new(2.0, Vector3::new(-0.2, 0.0, 0.0), Matrix3::identity() * 1e-2).unwrap();
/// let dh = [DhParameters::revolute(0.4, 0.0, 0.0, 0.0); 2];
/// let arm = ArmModel::rigid(SerialChain::from_standard_dh(&dh, &[link; 2], Vector3::new(0.0, -9.81, 0.0)));
/// let mut storage = [0.0; 2 * parameter_count(2)];
/// let mut y = Regressor::<2>::new(&mut storage).unwrap();
/// let (q, qd, qdd) = (JointVector::<2>::new(0.3, -0.5), JointVector::<2>::new(1.0, 2.0), JointVector::<2>::new(-1.0, 0.5));
/// y.compute(&arm, &q, &qd, &qdd);
/// let mut phi = [0.0; parameter_count(2)];
/// standard_parameters(&arm, &mut phi).unwrap();
/// let tau = y.apply(&phi).unwrap();
/// assert!((tau - arm.inverse_dynamics(&q, &qd, &qdd)).norm() < 1e-12);
/// ```
pub struct Regressor<'a, const N: usize> {
    y: &'a mut [f64],
}

impl<'a, const N: usize> Regressor<'a, N> {
    /// Columns of Y.
    pub const COLUMNS: usize = parameter_count(N);

    /// Values of storage this regressor needs (N × 14N).
    pub const fn storage_len() -> usize {
        N * parameter_count(N)
    }

    /// A regressor over `storage`, checked once: at least
    /// [`Regressor::storage_len`] values.
    pub fn new(storage: &'a mut [f64]) -> Result<Self, RegressorError> {
        let needed = Self::storage_len();
        let y = storage
            .get_mut(..needed)
            .ok_or(RegressorError::BufferTooSmall { needed })?;
        Ok(Regressor { y })
    }

    /// Y, row-major (row i: joint i's torque).
    pub fn as_slice(&self) -> &[f64] {
        self.y
    }

    /// Row `i` of Y: how joint i's torque depends on each standard parameter.
    pub fn row(&self, i: usize) -> &[f64] {
        let c = Self::COLUMNS;
        self.y.get(i * c..(i + 1) * c).unwrap_or(&[])
    }

    /// Y φ: the torques of standard parameters `phi`; `None` when `phi`
    /// has fewer than [`Regressor::COLUMNS`] entries.
    pub fn apply(&self, phi: &[f64]) -> Option<JointVector<N>> {
        let phi = phi.get(..Self::COLUMNS)?;
        Some(JointVector::<N>::from_fn(|i, _| {
            self.row(i).iter().zip(phi).map(|(y, p)| y * p).sum()
        }))
    }

    /// Fills Y at actuated state (θ, θ̇, θ̈) of `arm`.
    ///
    /// # Real-time
    /// No allocation or panic; O(N²) (each link's block travels down to
    /// the base), about 4·10³ multiplications for N = 6.
    pub fn compute(
        &mut self,
        arm: &ArmModel<N>,
        theta: &JointVector<N>,
        thetad: &JointVector<N>,
        thetadd: &JointVector<N>,
    ) {
        let (q, qd, qdd) = match &arm.coupling {
            Coupling::Identity => (*theta, *thetad, *thetadd),
            Coupling::Linear(t) => (t * theta, t * thetad, t * thetadd),
        };
        let cols = Self::COLUMNS;
        self.y.iter_mut().for_each(|v| *v = 0.0);
        let chain = &arm.chain;
        let z = Vec3::z();
        let mut rot = [Mat3::identity(); N];
        let mut pos = [Vec3::zeros(); N];
        // Outward recursion, as in the RNEA (seed 000 eq. 2.2–2.4), with
        // gravity as an upward acceleration of the base.
        let mut w = Vec3::zeros();
        let mut wd = Vec3::zeros();
        let mut vd = -chain.gravity;
        for i in 0..N {
            let (r, p) = chain.joints[i].placement(q[i]);
            rot[i] = r;
            pos[i] = p;
            let rt = r.transpose();
            let mut vd_i = rt * (vd + wd.cross(&p) + w.cross(&w.cross(&p)));
            let w_in = rt * w;
            let (w_i, wd_i) = match chain.joints[i].kind {
                JointKind::Revolute => (w_in + z * qd[i], rt * wd + w_in.cross(&(z * qd[i])) + z * qdd[i]),
                JointKind::Prismatic => {
                    vd_i += w_in.cross(&(z * qd[i])) * 2.0 + z * qdd[i];
                    (w_in, rt * wd)
                }
            };
            w = w_i;
            wd = wd_i;
            vd = vd_i;

            // Link i's wrench at its frame origin, linear in its 10
            // parameters (Atkeson et al. 1986 eq. 8–9):
            // f = m v̇ + ([ω̇]× + [ω]×[ω]×) m·c,  n = I ω̇ + ω × I ω − [v̇]× m·c.
            let mut f = [Vec3::zeros(); LINK_PARAMETERS];
            let mut n = [Vec3::zeros(); LINK_PARAMETERS];
            f[0] = vd;
            let k = skew(&wd) + skew(&w) * skew(&w);
            let sv = -skew(&vd);
            for a in 0..3 {
                f[1 + a] = k.column(a).into_owned();
                n[1 + a] = sv.column(a).into_owned();
            }
            // I a = L(a) (XX, XY, XZ, YY, YZ, ZZ) with
            // L(a) = [[ax, ay, az, 0, 0, 0], [0, ax, 0, ay, az, 0], [0, 0, ax, 0, ay, az]].
            let l = |a: &Vec3| -> [Vec3; 6] {
                [
                    Vec3::new(a.x, 0.0, 0.0),
                    Vec3::new(a.y, a.x, 0.0),
                    Vec3::new(a.z, 0.0, a.x),
                    Vec3::new(0.0, a.y, 0.0),
                    Vec3::new(0.0, a.z, a.y),
                    Vec3::new(0.0, 0.0, a.z),
                ]
            };
            let (lwd, lw) = (l(&wd), l(&w));
            for c in 0..6 {
                n[4 + c] = lwd[c] + w.cross(&lw[c]);
            }
            // Inward: the block is felt by joints i, i−1, .., 0
            // (seed 000 eq. 2.8–2.10: f' = R f, n' = R n + p × R f).
            // Written as chain-joint rows Yq; the coupling maps them below.
            for j in (0..=i).rev() {
                let start = j * cols + i * PARAMETERS_PER_JOINT;
                for (c, slot) in self.y[start..start + LINK_PARAMETERS].iter_mut().enumerate() {
                    *slot = match chain.joints[j].kind {
                        JointKind::Revolute => n[c].z,
                        JointKind::Prismatic => f[c].z,
                    };
                }
                if j > 0 {
                    for c in 0..LINK_PARAMETERS {
                        let rf = rot[j] * f[c];
                        n[c] = rot[j] * n[c] + pos[j].cross(&rf);
                        f[c] = rf;
                    }
                }
            }
        }
        // Actuated rows: Yθ = Tᵀ Yq for the link columns (τθ = Tᵀ τq).
        if let Coupling::Linear(t) = &arm.coupling {
            for i in 0..N {
                for c in 0..LINK_PARAMETERS {
                    let col = i * PARAMETERS_PER_JOINT + c;
                    let v = JointVector::<N>::from_fn(|r, _| self.y[r * cols + col]);
                    let mapped = t.tr_mul(&v);
                    for r in 0..N {
                        self.y[r * cols + col] = mapped[r];
                    }
                }
            }
        }
        for row in 0..N {
            // Rotor inertia and friction act on the actuated coordinate.
            let base = row * cols + row * PARAMETERS_PER_JOINT;
            let v = thetad[row];
            self.y[base + ParameterKind::RotorInertia.offset()] = thetadd[row];
            self.y[base + ParameterKind::Viscous.offset()] = v;
            self.y[base + ParameterKind::CoulombPositive.offset()] = if v > 0.0 { 1.0 } else { 0.0 };
            self.y[base + ParameterKind::CoulombNegative.offset()] = if v < 0.0 { 1.0 } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::dynamics::Dynamics;
    use crate::model::{DhParameters, SerialChain};
    use core::f64::consts::FRAC_PI_2;

    fn arm(coupled: bool) -> ArmModel<3> {
        let dh = [
            DhParameters::revolute(0.1, FRAC_PI_2, 0.3, 0.0),
            DhParameters::prismatic(0.4, 0.0, 0.2, 0.3),
            DhParameters::revolute(0.02, -FRAC_PI_2, 0.15, 0.0),
        ];
        let inertia = Mat3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2);
        let link = Link::new(2.0, Vec3::new(-0.1, 0.05, 0.02), inertia).unwrap();
        let mut m = ArmModel::rigid(SerialChain::from_standard_dh(
            &dh,
            &[link; 3],
            Vec3::new(0.1, 0.0, -9.81),
        ));
        for (i, a) in m.actuators.iter_mut().enumerate() {
            a.rotor_inertia = 1e-4 * (i + 1) as f64;
            a.gear_ratio = -30.0 + 20.0 * i as f64;
            a.viscous = 0.5 + i as f64;
            a.coulomb = [1.0 + 0.1 * i as f64, -0.7 - 0.2 * i as f64];
        }
        if coupled {
            let t = crate::linalg::JointMatrix::<3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 1.0);
            m.coupling = Coupling::linear(t).unwrap();
        }
        m
    }

    #[test]
    fn regressor_times_standard_parameters_is_the_rnea_with_rotor_and_friction() {
        for coupled in [false, true] {
            let arm = arm(coupled);
            let mut storage = [0.0; Regressor::<3>::storage_len()];
            let mut y = Regressor::<3>::new(&mut storage).unwrap();
            let mut phi = [0.0; parameter_count(3)];
            standard_parameters(&arm, &mut phi).unwrap();
            for (q, qd, qdd) in [
                ([0.3, 0.1, -0.8], [-1.0, 0.5, 2.0], [0.7, -3.0, 1.5]),
                ([-1.2, 0.4, 2.0], [0.3, -0.2, -1.1], [-2.0, 1.0, 0.3]),
            ] {
                let (q, qd, qdd) = (
                    JointVector::from(q),
                    JointVector::from(qd),
                    JointVector::from(qdd),
                );
                y.compute(&arm, &q, &qd, &qdd);
                let tau = y.apply(&phi).unwrap();
                let expected = arm.inverse_dynamics(&q, &qd, &qdd) + arm.friction(&qd);
                assert!(
                    (tau - expected).norm() < 1e-12 * expected.norm(),
                    "coupled {coupled}: {tau} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn parameters_round_trip_through_links_and_actuators() {
        let arm = arm(false);
        let mut phi = [0.0; parameter_count(3)];
        standard_parameters(&arm, &mut phi).unwrap();
        for j in 0..3 {
            let block = &phi[j * PARAMETERS_PER_JOINT..(j + 1) * PARAMETERS_PER_JOINT];
            let link = link_from_parameters(block).unwrap();
            assert!((link.com - arm.chain.links[j].com).norm() < 1e-14);
            assert!((link.inertia - arm.chain.links[j].inertia).norm() < 1e-14);
            let a = actuator_from_parameters(&arm.actuators[j], block).unwrap();
            assert!((a.rotor_inertia - arm.actuators[j].rotor_inertia).abs() < 1e-18);
            assert_eq!(a.coulomb, arm.actuators[j].coulomb);
        }
    }

    #[test]
    fn names_and_indices_agree() {
        let p = Parameter::at(2 * PARAMETERS_PER_JOINT + 12);
        assert_eq!(p.joint, 2);
        assert_eq!(p.kind, ParameterKind::CoulombPositive);
        assert_eq!(p.index(), 2 * PARAMETERS_PER_JOINT + 12);
        let mut s = [0u8; 8];
        let mut w = Writer { buf: &mut s, len: 0 };
        core::fmt::write(&mut w, format_args!("{p}")).unwrap();
        let len = w.len;
        assert_eq!(&s[..len], b"FC+3");
    }

    #[test]
    fn short_storage_is_refused() {
        let mut storage = [0.0; 10];
        assert_eq!(
            Regressor::<3>::new(&mut storage).err(),
            Some(RegressorError::BufferTooSmall { needed: 3 * 42 })
        );
        let mut phi = [0.0; 41];
        assert!(standard_parameters(&arm(false), &mut phi).is_err());
    }

    struct Writer<'a> {
        buf: &'a mut [u8],
        len: usize,
    }

    impl core::fmt::Write for Writer<'_> {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            let end = self.len + s.len();
            self.buf
                .get_mut(self.len..end)
                .ok_or(core::fmt::Error)?
                .copy_from_slice(s.as_bytes());
            self.len = end;
            Ok(())
        }
    }
}
