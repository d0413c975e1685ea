//! One enum over every law, so a configuration can pick the scheme at run
//! time without trait objects (`scheme = "ct"` → [`Scheme::ComputedTorque`]).

use super::{
    Command, ComputedTorque, ControlLaw, Feedforward, FeedforwardDynamics, IndependentJoint, PassivityBased,
    PdFeedforward, Pid, ReducedComputedTorque, ReducedFeedforward, Reference, State, TorqueLimits,
};
use crate::dynamics::Dynamics;

/// Any of the control laws.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Scheme<const N: usize> {
    /// IJC, seed 003 eq. 6.
    IndependentJoint(IndependentJoint<N>),
    /// CT, seed 003 eq. 7.
    ComputedTorque(ComputedTorque<N>),
    /// RCT, seed 003 eq. 8.
    ReducedComputedTorque(ReducedComputedTorque<N>),
    /// FED, seed 003 eq. 9.
    FeedforwardDynamics(FeedforwardDynamics<N>),
    /// RFED, seed 003 eq. 10.
    ReducedFeedforward(ReducedFeedforward<N>),
    /// FF only, seed 000 eq. 4.1.
    Feedforward(Feedforward<N>),
    /// PID, seed 000 eq. 4.2.
    Pid(Pid<N>),
    /// Passivity-based, seed 000 eq. 4.3.
    PassivityBased(PassivityBased<N>),
    /// PD + FF, seed 001 eq. 4.
    PdFeedforward(PdFeedforward<N>),
}

impl<const N: usize> Scheme<N> {
    /// Short lower-case name, as used in the configuration.
    pub fn name(&self) -> &'static str {
        match self {
            Scheme::IndependentJoint(_) => "ijc",
            Scheme::ComputedTorque(_) => "ct",
            Scheme::ReducedComputedTorque(_) => "rct",
            Scheme::FeedforwardDynamics(_) => "fed",
            Scheme::ReducedFeedforward(_) => "rfed",
            Scheme::Feedforward(_) => "ff",
            Scheme::Pid(_) => "pid",
            Scheme::PassivityBased(_) => "passivity",
            Scheme::PdFeedforward(_) => "pdff",
        }
    }
}

impl<const N: usize> ControlLaw<N> for Scheme<N> {
    /// # Real-time
    /// A match on the variant, then the chosen law's cost.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        dt: f64,
    ) -> Command<N> {
        match self {
            Scheme::IndependentJoint(l) => l.torque(model, reference, measured, dt),
            Scheme::ComputedTorque(l) => l.torque(model, reference, measured, dt),
            Scheme::ReducedComputedTorque(l) => l.torque(model, reference, measured, dt),
            Scheme::FeedforwardDynamics(l) => l.torque(model, reference, measured, dt),
            Scheme::ReducedFeedforward(l) => l.torque(model, reference, measured, dt),
            Scheme::Feedforward(l) => l.torque(model, reference, measured, dt),
            Scheme::Pid(l) => l.torque(model, reference, measured, dt),
            Scheme::PassivityBased(l) => l.torque(model, reference, measured, dt),
            Scheme::PdFeedforward(l) => l.torque(model, reference, measured, dt),
        }
    }

    fn limits(&self) -> &TorqueLimits<N> {
        match self {
            Scheme::IndependentJoint(l) => l.limits(),
            Scheme::ComputedTorque(l) => l.limits(),
            Scheme::ReducedComputedTorque(l) => l.limits(),
            Scheme::FeedforwardDynamics(l) => l.limits(),
            Scheme::ReducedFeedforward(l) => l.limits(),
            Scheme::Feedforward(l) => l.limits(),
            Scheme::Pid(l) => l.limits(),
            Scheme::PassivityBased(l) => l.limits(),
            Scheme::PdFeedforward(l) => l.limits(),
        }
    }

    fn reset(&mut self) {
        if let Scheme::Pid(l) = self {
            l.reset();
        }
    }
}
