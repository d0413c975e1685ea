//! Khosla's five schemes (seed 003 eq. 6–10): IJC, CT, RCT, FED, RFED.
//!
//! J is the constant diagonal inertia at a typical configuration
//! ([`super::diagonal_inertia`]); it can be overridden by setting the
//! `inertia` field. Gains are in acceleration units (K_p in 1/s², K_v in
//! 1/s), the same for all five schemes, so they compare like for like.

use super::{Command, ControlLaw, PdGains, Reference, State, TorqueLimits, diagonal_inertia, pd_feedback};
use crate::dynamics::{Dynamics, Terms};
use crate::linalg::JointVector;

/// u = q̈_d + K_v ė + K_p e, the servo acceleration of eq. 7 (also the
/// bracket of eq. 6 and 10).
fn servo<const N: usize>(
    gains: &PdGains<N>,
    reference: &Reference<N>,
    measured: &State<N>,
) -> JointVector<N> {
    reference.qdd + pd_feedback(gains, reference, measured)
}

/// Independent joint control, IJC (seed 003 eq. 6): each joint is a double
/// integrator with the constant inertia Jᵢ, under PD control with
/// acceleration feedforward:
///
/// τ = J [K_p (q_d − q) + K_v (q̇_d − q̇) + q̈_d].
///
/// The paper prints the gains outside J (τ = K_p e + K_v ė + J q̈_d);
/// with J, K_p, K_v diagonal that is the same law with K_p' = J K_p,
/// K_v' = J K_v. No gravity or coupling compensation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IndependentJoint<const N: usize> {
    /// K_p, K_v (acceleration units).
    pub gains: PdGains<N>,
    /// J, the constant diagonal inertia.
    pub inertia: JointVector<N>,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
}

impl<const N: usize> IndependentJoint<N> {
    /// With J = diag M(`q_typical`) of `model`.
    pub fn new<D: Dynamics<N>>(
        model: &D,
        q_typical: &JointVector<N>,
        gains: PdGains<N>,
        limits: TorqueLimits<N>,
    ) -> Self {
        IndependentJoint {
            gains,
            inertia: diagonal_inertia(model, q_typical),
            limits,
        }
    }
}

impl<const N: usize> ControlLaw<N> for IndependentJoint<N> {
    /// # Real-time
    /// O(N), no model evaluation, no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        _model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        _dt: f64,
    ) -> Command<N> {
        // seed 003 eq. 6: τ = J[K_p e + K_v ė + q̈_d]
        let tau = self
            .inertia
            .component_mul(&servo(&self.gains, reference, measured));
        self.limits.apply(tau)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }
}

/// Computed torque, CT (seed 003 eq. 7): the model linearises and decouples
/// the arm around the servo acceleration u:
///
/// u = q̈_d + K_v ė + K_p e,  τ = D(q) u + h(q, q̇) + g(q) = InverseArm(q, q̇, u).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComputedTorque<const N: usize> {
    /// K_p, K_v (acceleration units).
    pub gains: PdGains<N>,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
}

impl<const N: usize> ComputedTorque<N> {
    /// A CT law.
    pub fn new(gains: PdGains<N>, limits: TorqueLimits<N>) -> Self {
        ComputedTorque { gains, limits }
    }
}

impl<const N: usize> ControlLaw<N> for ComputedTorque<N> {
    /// # Real-time
    /// One inverse-dynamics evaluation (O(N) for RNEA), no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        _dt: f64,
    ) -> Command<N> {
        let u = servo(&self.gains, reference, measured);
        // seed 003 eq. 7: τ = D(q)u + h(q, q̇) + g(q)
        let tau = model.inverse_dynamics_terms(&measured.q, &measured.qd, &u, Terms::ALL);
        self.limits.apply(tau)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }
}

/// Reduced computed torque, RCT (seed 003 eq. 8): CT without the Coriolis
/// and centrifugal term h:
///
/// τ = D(q) u + g(q), u as in CT. Computed as the inverse dynamics with
/// [`Terms::GRAVITY`] (velocity terms off) at acceleration u.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReducedComputedTorque<const N: usize> {
    /// K_p, K_v (acceleration units).
    pub gains: PdGains<N>,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
}

impl<const N: usize> ReducedComputedTorque<N> {
    /// An RCT law.
    pub fn new(gains: PdGains<N>, limits: TorqueLimits<N>) -> Self {
        ReducedComputedTorque { gains, limits }
    }
}

impl<const N: usize> ControlLaw<N> for ReducedComputedTorque<N> {
    /// # Real-time
    /// One inverse-dynamics evaluation, no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        _dt: f64,
    ) -> Command<N> {
        let u = servo(&self.gains, reference, measured);
        // seed 003 eq. 8: τ = D(q)u + g(q)
        let tau = model.inverse_dynamics_terms(&measured.q, &measured.qd, &u, Terms::GRAVITY);
        self.limits.apply(tau)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }
}

/// Feedforward dynamics compensation, FED (seed 003 eq. 9): the model
/// along the desired trajectory plus independent-joint PD feedback:
///
/// τ = D(q_d) q̈_d + h(q_d, q̇_d) + g(q_d) + J [K_p e + K_v ė].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeedforwardDynamics<const N: usize> {
    /// K_p, K_v (acceleration units).
    pub gains: PdGains<N>,
    /// J, the constant diagonal inertia.
    pub inertia: JointVector<N>,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
}

impl<const N: usize> FeedforwardDynamics<N> {
    /// With J = diag M(`q_typical`) of `model`.
    pub fn new<D: Dynamics<N>>(
        model: &D,
        q_typical: &JointVector<N>,
        gains: PdGains<N>,
        limits: TorqueLimits<N>,
    ) -> Self {
        FeedforwardDynamics {
            gains,
            inertia: diagonal_inertia(model, q_typical),
            limits,
        }
    }
}

impl<const N: usize> ControlLaw<N> for FeedforwardDynamics<N> {
    /// # Real-time
    /// One inverse-dynamics evaluation (along the reference, so it could be
    /// precomputed), no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        _dt: f64,
    ) -> Command<N> {
        let feedback = pd_feedback(&self.gains, reference, measured);
        // seed 003 eq. 9: τ = D(q_d)q̈_d + h(q_d, q̇_d) + g(q_d) + J[K_p e + K_v ė]
        let tau = model.inverse_dynamics(&reference.q, &reference.qd, &reference.qdd)
            + self.inertia.component_mul(&feedback);
        self.limits.apply(tau)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }
}

/// Reduced feedforward compensation, RFED (seed 003 eq. 10): FED with the
/// constant diagonal J in place of D(q_d):
///
/// τ = J [K_p e + K_v ė + q̈_d] + h(q_d, q̇_d) + g(q_d).
///
/// h + g is the inverse dynamics at (q_d, q̇_d) with zero acceleration and
/// [`Terms::ALL`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReducedFeedforward<const N: usize> {
    /// K_p, K_v (acceleration units).
    pub gains: PdGains<N>,
    /// J, the constant diagonal inertia.
    pub inertia: JointVector<N>,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
}

impl<const N: usize> ReducedFeedforward<N> {
    /// With J = diag M(`q_typical`) of `model`.
    pub fn new<D: Dynamics<N>>(
        model: &D,
        q_typical: &JointVector<N>,
        gains: PdGains<N>,
        limits: TorqueLimits<N>,
    ) -> Self {
        ReducedFeedforward {
            gains,
            inertia: diagonal_inertia(model, q_typical),
            limits,
        }
    }
}

impl<const N: usize> ControlLaw<N> for ReducedFeedforward<N> {
    /// # Real-time
    /// One inverse-dynamics evaluation, no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        _dt: f64,
    ) -> Command<N> {
        let u = servo(&self.gains, reference, measured);
        let zero = JointVector::zeros();
        // seed 003 eq. 10: τ = J[K_p e + K_v ė + q̈_d] + h(q_d, q̇_d) + g(q_d)
        let tau = self.inertia.component_mul(&u)
            + model.inverse_dynamics_terms(&reference.q, &reference.qd, &zero, Terms::ALL);
        self.limits.apply(tau)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }
}
