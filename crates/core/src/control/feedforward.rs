//! The palletizer's feedforward and passivity-based laws (seed 000 eq. 4.1,
//! 4.3) and the Delta's PD + model feedforward (seed 001 eq. 4).
//!
//! Eq. 4.1 and 4.3 need C(q, q̇) q̇_d, the Coriolis matrix at the measured
//! velocity applied to the desired one, while [`Dynamics`] only gives
//! h(q, x) = C(q, x) x. With the Christoffel-symbol C (the one for which
//! Ṁ − 2C is skew-symmetric, which the passivity proof of eq. 4.4–4.6
//! needs), h is a quadratic form in x and C(q, a) b is its symmetric
//! bilinear form, so by polarisation
//!
//! C(q, q̇) q̇_d = h(q, (q̇ + q̇_d)/2) − h(q, (q̇ − q̇_d)/2).
//!
//! [`model_term`] folds this into two inverse-dynamics calls.

use super::{Command, ControlLaw, PdGains, Reference, State, TorqueLimits, pd_feedback};
use crate::dynamics::{Dynamics, Terms};
use crate::linalg::JointVector;

/// M(q) a + C(q, q̇) v + g(q), with the Christoffel-symbol C, by polarisation
/// of h (see the module docs).
///
/// # Real-time
/// Two inverse-dynamics evaluations, no allocation, no panics.
pub fn model_term<const N: usize, D: Dynamics<N>>(
    model: &D,
    q: &JointVector<N>,
    qd: &JointVector<N>,
    a: &JointVector<N>,
    v: &JointVector<N>,
) -> JointVector<N> {
    let plus = (qd + v) * 0.5;
    let minus = (qd - v) * 0.5;
    let zero = JointVector::zeros();
    model.inverse_dynamics_terms(q, &plus, a, Terms::ALL)
        - model.inverse_dynamics_terms(q, &minus, &zero, Terms::VELOCITY)
}

/// Where the feedforward model is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Evaluation {
    /// At the measured state, as eq. 4.1 is written:
    /// M(q) q̈_D + C(q, q̇) q̇_D + G(q).
    #[default]
    Measured,
    /// Along the reference only (the paper's §5.1 computes it offline from
    /// the trajectory): M(q_D) q̈_D + C(q_D, q̇_D) q̇_D + G(q_D).
    Desired,
}

/// Feedforward only (seed 000 eq. 4.1): τ = M(q) q̈_D + C(q, q̇) q̇_D + G(q).
/// No feedback at all; errors are only limited by the model's accuracy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedforward<const N: usize> {
    /// Measured state (eq. 4.1 as written) or the reference.
    pub evaluation: Evaluation,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
}

impl<const N: usize> Feedforward<N> {
    /// An FF-only law.
    pub fn new(evaluation: Evaluation, limits: TorqueLimits<N>) -> Self {
        Feedforward { evaluation, limits }
    }
}

impl<const N: usize> ControlLaw<N> for Feedforward<N> {
    /// # Real-time
    /// Two inverse-dynamics evaluations ([`Evaluation::Measured`]) or one
    /// ([`Evaluation::Desired`]), no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        _dt: f64,
    ) -> Command<N> {
        let tau = match self.evaluation {
            // seed 000 eq. 4.1: τ = M(q)q̈_D + C(q, q̇)q̇_D + G(q)
            Evaluation::Measured => {
                model_term(model, &measured.q, &measured.qd, &reference.qdd, &reference.qd)
            }
            Evaluation::Desired => model.inverse_dynamics(&reference.q, &reference.qd, &reference.qdd),
        };
        self.limits.apply(tau)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }
}

/// Passivity-based control (seed 000 eq. 4.3):
///
/// τ = M(q) q̈_D + C(q, q̇) q̇_D + G(q) + K_D ė + K_P e,
///
/// which gives M ë + C ė + K_D ė + K_P e = 0 (eq. 4.4) and the Lyapunov
/// function of eq. 4.5. Gains are in torque units (N·m/rad, N·m·s/rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassivityBased<const N: usize> {
    /// K_P (`kp`) and K_D (`kv`), torque units.
    pub gains: PdGains<N>,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
}

impl<const N: usize> PassivityBased<N> {
    /// A passivity-based law.
    pub fn new(gains: PdGains<N>, limits: TorqueLimits<N>) -> Self {
        PassivityBased { gains, limits }
    }
}

impl<const N: usize> ControlLaw<N> for PassivityBased<N> {
    /// # Real-time
    /// Two inverse-dynamics evaluations, no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        _dt: f64,
    ) -> Command<N> {
        // seed 000 eq. 4.3: τ = M(q)q̈_D + C(q, q̇)q̇_D + G(q) + K_D ė + K_P e
        let tau = model_term(model, &measured.q, &measured.qd, &reference.qdd, &reference.qd)
            + pd_feedback(&self.gains, reference, measured);
        self.limits.apply(tau)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }
}

/// PD plus model feedforward (seed 001 eq. 4):
///
/// τ = K_p q̃ + K_d q̃̇ + M(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d).
///
/// Gains in torque units. With the model term dropped (e.g. a [`super::Pid`]
/// with K_i = 0) it is the PD of seed 001 eq. 5 that PD-type ILC builds on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdFeedforward<const N: usize> {
    /// K_p, K_d, torque units.
    pub gains: PdGains<N>,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
}

impl<const N: usize> PdFeedforward<N> {
    /// A PD + FF law.
    pub fn new(gains: PdGains<N>, limits: TorqueLimits<N>) -> Self {
        PdFeedforward { gains, limits }
    }
}

impl<const N: usize> ControlLaw<N> for PdFeedforward<N> {
    /// # Real-time
    /// One inverse-dynamics evaluation along the reference, no allocation,
    /// no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        _dt: f64,
    ) -> Command<N> {
        // seed 001 eq. 4: τ = K_p q̃ + K_d q̃̇ + M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d)
        let tau = pd_feedback(&self.gains, reference, measured)
            + model.inverse_dynamics(&reference.q, &reference.qd, &reference.qdd);
        self.limits.apply(tau)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }
}
