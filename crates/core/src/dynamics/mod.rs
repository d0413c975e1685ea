//! The dynamics trait every arm model implements, and the generic
//! recursive Newton–Euler implementation for serial arms.
//!
//! M(q) q̈ + h(q, q̇) + g(q) = τ. Control laws are written against
//! [`Dynamics`] only, so they never know which arm (serial, coupled, Delta)
//! or which implementation (generic, customized) they drive.

pub mod crba;
pub mod regressor;
pub mod rnea;

use crate::linalg::{JointMatrix, JointVector};
use crate::model::{ArmModel, Coupling};

/// Which terms of the inverse dynamics to include. The inertial term
/// M q̈ is always included (pass q̈ = 0 to drop it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Terms {
    /// Coriolis and centrifugal terms h(q, q̇).
    pub velocity: bool,
    /// Gravity g(q).
    pub gravity: bool,
}

impl Terms {
    /// Everything: M q̈ + h + g.
    pub const ALL: Terms = Terms {
        velocity: true,
        gravity: true,
    };
    /// Only M q̈ + h.
    pub const VELOCITY: Terms = Terms {
        velocity: true,
        gravity: false,
    };
    /// Only M q̈ + g.
    pub const GRAVITY: Terms = Terms {
        velocity: false,
        gravity: true,
    };
    /// Only M q̈.
    pub const INERTIAL: Terms = Terms {
        velocity: false,
        gravity: false,
    };
}

/// Which code computes the dynamics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Implementation {
    /// The generic recursive Newton–Euler algorithm and CRBA.
    Generic,
    /// Straight-line code generated for the arm's structure.
    Customized,
    /// Straight-line code generated for the arm's geometry over its base
    /// parameters (φ_b = K φ): serves any inertial values, e.g. identified ones.
    CustomizedBase,
    /// A closed-form model (the Delta's virtual-work model).
    ClosedForm,
}

impl Implementation {
    /// Lower-case name, as printed by `rtarm dynamics --json`.
    pub fn name(self) -> &'static str {
        match self {
            Implementation::Generic => "generic",
            Implementation::Customized => "customized",
            Implementation::CustomizedBase => "customized-base",
            Implementation::ClosedForm => "closed-form",
        }
    }
}

/// Why forward dynamics failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum DynamicsError {
    /// M(q) is not positive definite at this state (bad parameters or NaN).
    MassMatrixNotPositiveDefinite,
    /// The state is outside the model's domain (e.g. a Delta pose out of reach).
    OutOfWorkspace,
}

impl core::fmt::Display for DynamicsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DynamicsError::MassMatrixNotPositiveDefinite => {
                write!(f, "mass matrix is not positive definite")
            }
            DynamicsError::OutOfWorkspace => write!(f, "state is outside the workspace"),
        }
    }
}

/// Rigid-body dynamics of an arm with `N` actuated coordinates.
///
/// # Real-time
/// No method allocates, locks or blocks; each is O(N) or O(N²) (forward
/// dynamics O(N³) for the Cholesky factorisation) with no data-dependent
/// loops. Friction is not part of these terms (see [`ArmModel::friction`]).
pub trait Dynamics<const N: usize> {
    /// τ = M(q) q̈ + [h(q, q̇)] + [g(q)], terms chosen by `terms`.
    fn inverse_dynamics_terms(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        qdd: &JointVector<N>,
        terms: Terms,
    ) -> JointVector<N>;

    /// Joint-space inertia matrix M(q), symmetric positive definite.
    fn mass_matrix(&self, q: &JointVector<N>) -> JointMatrix<N>;

    /// Potential energy V(q) (J), for energy checks.
    fn potential_energy(&self, q: &JointVector<N>) -> f64;

    /// Which code serves this model.
    fn implementation(&self) -> Implementation;

    /// τ = M(q) q̈ + h(q, q̇) + g(q).
    fn inverse_dynamics(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        qdd: &JointVector<N>,
    ) -> JointVector<N> {
        self.inverse_dynamics_terms(q, qd, qdd, Terms::ALL)
    }

    /// Coriolis and centrifugal torques h(q, q̇) = C(q, q̇) q̇.
    fn bias(&self, q: &JointVector<N>, qd: &JointVector<N>) -> JointVector<N> {
        self.inverse_dynamics_terms(q, qd, &JointVector::zeros(), Terms::VELOCITY)
    }

    /// Gravity torques g(q).
    fn gravity(&self, q: &JointVector<N>) -> JointVector<N> {
        let zero = JointVector::zeros();
        self.inverse_dynamics_terms(q, &zero, &zero, Terms::GRAVITY)
    }

    /// Forward dynamics q̈ = M⁻¹(τ − h − g), by Cholesky.
    fn forward_dynamics(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        tau: &JointVector<N>,
    ) -> Result<JointVector<N>, DynamicsError> {
        let m = self.mass_matrix(q);
        let rhs = tau - self.inverse_dynamics_terms(q, qd, &JointVector::zeros(), Terms::ALL);
        let chol = nalgebra::Cholesky::new(m).ok_or(DynamicsError::MassMatrixNotPositiveDefinite)?;
        Ok(chol.solve(&rhs))
    }

    /// Kinetic energy ½ q̇ᵀ M(q) q̇ (J).
    fn kinetic_energy(&self, q: &JointVector<N>, qd: &JointVector<N>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }
}

impl<const N: usize> Dynamics<N> for ArmModel<N> {
    /// τθ = Tᵀ RNEA(Tθ, Tθ̇, Tθ̈) + G²Jm θ̈.
    fn inverse_dynamics_terms(
        &self,
        theta: &JointVector<N>,
        thetad: &JointVector<N>,
        thetadd: &JointVector<N>,
        terms: Terms,
    ) -> JointVector<N> {
        let rotor = JointVector::<N>::from_fn(|i, _| self.actuators[i].reflected_inertia() * thetadd[i]);
        match &self.coupling {
            Coupling::Identity => rnea::inverse_dynamics(&self.chain, theta, thetad, thetadd, terms) + rotor,
            Coupling::Linear(t) => {
                let tau_q =
                    rnea::inverse_dynamics(&self.chain, &(t * theta), &(t * thetad), &(t * thetadd), terms);
                t.tr_mul(&tau_q) + rotor
            }
        }
    }

    /// Mθ = Tᵀ M(Tθ) T + diag(G²Jm).
    fn mass_matrix(&self, theta: &JointVector<N>) -> JointMatrix<N> {
        let mut m = match &self.coupling {
            Coupling::Identity => crba::mass_matrix(&self.chain, theta),
            Coupling::Linear(t) => t.tr_mul(&(crba::mass_matrix(&self.chain, &(t * theta)) * t)),
        };
        for i in 0..N {
            m[(i, i)] += self.actuators[i].reflected_inertia();
        }
        m
    }

    fn potential_energy(&self, theta: &JointVector<N>) -> f64 {
        self.chain.potential_energy(&self.coupling.to_joints(theta))
    }

    fn implementation(&self) -> Implementation {
        Implementation::Generic
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::linalg::{Mat3, Vec3};
    use crate::model::{DhParameters, Link, SerialChain};
    use core::f64::consts::FRAC_PI_2;

    fn arm() -> ArmModel<3> {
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
            Vec3::new(0.0, 0.0, -9.81),
        ));
        m.actuators[0].rotor_inertia = 1e-4;
        m.actuators[0].gear_ratio = 50.0;
        m
    }

    #[test]
    fn inverse_dynamics_is_mass_matrix_times_acceleration_plus_bias_plus_gravity() {
        let arm = arm();
        let q = JointVector::<3>::new(0.3, 0.1, -0.8);
        let qd = JointVector::<3>::new(-1.0, 0.5, 2.0);
        let qdd = JointVector::<3>::new(0.7, -3.0, 1.5);
        let tau = arm.inverse_dynamics(&q, &qd, &qdd);
        let parts = arm.mass_matrix(&q) * qdd + arm.bias(&q, &qd) + arm.gravity(&q);
        assert!((tau - parts).norm() < 1e-12 * tau.norm(), "{tau} vs {parts}");
        let back = arm.forward_dynamics(&q, &qd, &tau).unwrap();
        assert!((back - qdd).norm() < 1e-10);
    }
}
