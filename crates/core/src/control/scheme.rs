//! One enum over every law, so a configuration can pick the scheme at run
//! time without trait objects (`scheme = "ct"` → [`Scheme::ComputedTorque`]).

use super::{
    Command, ComputedTorque, ControlLaw, Evaluation, Feedforward, FeedforwardDynamics, IndependentJoint,
    PassivityBased, PdFeedforward, PdGains, Pid, ReducedComputedTorque, ReducedFeedforward, Reference, State,
    TorqueLimits,
};
use crate::dynamics::Dynamics;
use crate::linalg::JointVector;

/// Every name [`Scheme::by_name`] accepts (`pd` is PID with K_I = 0).
pub const SCHEME_NAMES: [&str; 10] = [
    "ijc",
    "ct",
    "rct",
    "fed",
    "rfed",
    "ff",
    "pid",
    "passivity",
    "pdff",
    "pd",
];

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
    /// The law called `name` (one of [`SCHEME_NAMES`]) with gains
    /// `kp`, `ki`, `kd`; IJC, FED and RFED take J = diag M(`home`) from
    /// `model`. `None` for an unknown name.
    pub fn by_name<D: Dynamics<N>>(
        name: &str,
        [kp, ki, kd]: [JointVector<N>; 3],
        model: &D,
        home: &JointVector<N>,
        limits: TorqueLimits<N>,
    ) -> Option<Self> {
        let pd = PdGains::new(kp, kd);
        Some(match name {
            "ijc" => Scheme::IndependentJoint(IndependentJoint::new(model, home, pd, limits)),
            "ct" => Scheme::ComputedTorque(ComputedTorque::new(pd, limits)),
            "rct" => Scheme::ReducedComputedTorque(ReducedComputedTorque::new(pd, limits)),
            "fed" => Scheme::FeedforwardDynamics(FeedforwardDynamics::new(model, home, pd, limits)),
            "rfed" => Scheme::ReducedFeedforward(ReducedFeedforward::new(model, home, pd, limits)),
            "ff" => Scheme::Feedforward(Feedforward::new(Evaluation::Measured, limits)),
            "pid" => Scheme::Pid(Pid::new(kp, ki, kd, limits)),
            "passivity" => Scheme::PassivityBased(PassivityBased::new(pd, limits)),
            "pdff" => Scheme::PdFeedforward(PdFeedforward::new(pd, limits)),
            "pd" => Scheme::Pid(Pid::pd(kp, kd, limits)),
            _ => return None,
        })
    }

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
