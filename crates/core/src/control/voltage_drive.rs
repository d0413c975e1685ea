//! A law behind a voltage amplifier (seed 000 §3): the law's torque is
//! sent as a motor voltage with the back-emf along the reference
//! compensated (eq. 3.5, electrical part).

use super::{Command, ControlLaw, Reference, State, TorqueLimits};
use crate::dynamics::Dynamics;
use crate::linalg::JointVector;

/// A law behind a voltage amplifier (seed 000 §3): the law's torque τ is
/// sent as the voltage v = (R/k_t) τ + k_t θ̇_D (eq. 3.5, electrical part,
/// back-emf compensated along the reference) when `compensate` is set, or
/// v = (R/k_t) τ when the law is itself a voltage (a PID). The motor then
/// produces (k_t/R)(v − k_t θ̇) = τ + (k_t²/R)(θ̇_D − θ̇): the command here
/// is τ + (k_t²/R) θ̇_D, and the plant carries the viscous k_t²/R. With
/// `back_emf` zero (a torque drive, CST) it is the law itself.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoltageDrive<L, const N: usize> {
    /// The law (torque units).
    pub law: L,
    /// k_t²/R per motor, at the joint (N·m·s/rad); zero for a torque drive.
    pub back_emf: JointVector<N>,
    /// Add the back-emf compensation k_t θ̇_D.
    pub compensate: bool,
}

impl<L: ControlLaw<N>, const N: usize> ControlLaw<N> for VoltageDrive<L, N> {
    /// # Real-time
    /// The law's cost plus O(N).
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        dt: f64,
    ) -> Command<N> {
        let c = self.law.torque(model, reference, measured, dt);
        if !self.compensate {
            return c;
        }
        // seed 000 eq. 3.5: v = R/k_t τ + k_t θ̇_D, as the torque k_t/R · v
        self.law
            .limits()
            .apply(c.requested + self.back_emf.component_mul(&reference.qd))
    }

    fn limits(&self) -> &TorqueLimits<N> {
        self.law.limits()
    }

    fn reset(&mut self) {
        self.law.reset();
    }
}
