//! [`Selected`]: the customized dynamics of an arm when its structure has
//! generated code, the generic RNEA otherwise, behind one [`Dynamics`] value.

use crate::dynamics::{Dynamics, DynamicsError, Implementation, Terms};
use crate::linalg::{JointMatrix, JointVector};
use crate::model::ArmModel;

/// The dynamics that serve an arm: customized code `C` (one of the
/// `CustomizedArmN` enums) or the generic [`ArmModel`] implementation.
///
/// # Real-time
/// Each call is one `match` plus the served implementation's cost; no
/// allocation, no panics. [`Selected::new`] copies the model once.
///
/// ```
/// use rtarm_core::customized::{self, Selected};
/// # use rtarm_core::model::{ArmModel, DhParameters, Link, SerialChain};
/// # use rtarm_core::linalg::{Mat3, Vec3};
/// # let link = Link::new(1.0, Vec3::new(0.1, 0.0, 0.0), Mat3::identity() * 1e-2).unwrap();
/// # let dh = [DhParameters::revolute(0.3, 0.0, 0.0, 0.0); 2];
/// # let model = ArmModel::rigid(SerialChain::from_standard_dh(&dh, &[link; 2], Vec3::new(0.0, -9.81, 0.0)));
/// let dynamics = Selected::new(&model, customized::select2(&model));
/// if !dynamics.is_customized() {
///     // The binary says so once, at start.
/// }
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Selected<const N: usize, C> {
    /// Generated code for this arm's structure.
    Customized(C),
    /// No generated code matched: the generic RNEA and CRBA.
    Generic(ArmModel<N>),
}

impl<const N: usize, C: Dynamics<N>> Selected<N, C> {
    /// `customized` if there is one, else the generic model.
    pub fn new(model: &ArmModel<N>, customized: Option<C>) -> Self {
        match customized {
            Some(c) => Selected::Customized(c),
            None => Selected::Generic(*model),
        }
    }

    /// Whether generated code serves the arm.
    pub fn is_customized(&self) -> bool {
        matches!(self, Selected::Customized(_))
    }
}

impl<const N: usize, C: Dynamics<N>> Dynamics<N> for Selected<N, C> {
    fn inverse_dynamics_terms(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        qdd: &JointVector<N>,
        terms: Terms,
    ) -> JointVector<N> {
        match self {
            Selected::Customized(c) => c.inverse_dynamics_terms(q, qd, qdd, terms),
            Selected::Generic(m) => m.inverse_dynamics_terms(q, qd, qdd, terms),
        }
    }

    fn mass_matrix(&self, q: &JointVector<N>) -> JointMatrix<N> {
        match self {
            Selected::Customized(c) => c.mass_matrix(q),
            Selected::Generic(m) => m.mass_matrix(q),
        }
    }

    fn potential_energy(&self, q: &JointVector<N>) -> f64 {
        match self {
            Selected::Customized(c) => c.potential_energy(q),
            Selected::Generic(m) => m.potential_energy(q),
        }
    }

    fn implementation(&self) -> Implementation {
        match self {
            Selected::Customized(c) => c.implementation(),
            Selected::Generic(m) => m.implementation(),
        }
    }

    fn inverse_dynamics(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        qdd: &JointVector<N>,
    ) -> JointVector<N> {
        match self {
            Selected::Customized(c) => c.inverse_dynamics(q, qd, qdd),
            Selected::Generic(m) => m.inverse_dynamics(q, qd, qdd),
        }
    }

    fn bias(&self, q: &JointVector<N>, qd: &JointVector<N>) -> JointVector<N> {
        match self {
            Selected::Customized(c) => c.bias(q, qd),
            Selected::Generic(m) => m.bias(q, qd),
        }
    }

    fn gravity(&self, q: &JointVector<N>) -> JointVector<N> {
        match self {
            Selected::Customized(c) => c.gravity(q),
            Selected::Generic(m) => m.gravity(q),
        }
    }

    fn forward_dynamics(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        tau: &JointVector<N>,
    ) -> Result<JointVector<N>, DynamicsError> {
        match self {
            Selected::Customized(c) => c.forward_dynamics(q, qd, tau),
            Selected::Generic(m) => m.forward_dynamics(q, qd, tau),
        }
    }
}
