//! One enum over every law, so a configuration can pick the scheme at run
//! time without trait objects (`scheme = "ct"` → [`SchemeKind::ComputedTorque`]
//! → [`Scheme::ComputedTorque`]).

use super::{
    Command, ComputedTorque, ControlLaw, Evaluation, Feedforward, FeedforwardDynamics, IndependentJoint,
    PassivityBased, PdFeedforward, PdGains, Pid, ReducedComputedTorque, ReducedFeedforward, Reference, State,
    TorqueLimits,
};
use crate::dynamics::Dynamics;
use crate::linalg::JointVector;

/// Which law, and the properties a configuration needs to know about it
/// before it is built: the units of its gains, whether it has a model
/// feedforward, whether it uses K_i. `name` is the configuration's word
/// (`scheme = "ct"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SchemeKind {
    /// IJC, seed 003 eq. 6.
    IndependentJoint,
    /// CT, seed 003 eq. 7.
    ComputedTorque,
    /// RCT, seed 003 eq. 8.
    ReducedComputedTorque,
    /// FED, seed 003 eq. 9.
    FeedforwardDynamics,
    /// RFED, seed 003 eq. 10.
    ReducedFeedforward,
    /// FF only, seed 000 eq. 4.1 (no feedback, no gains).
    Feedforward,
    /// PID, seed 000 eq. 4.2.
    Pid,
    /// Passivity-based, seed 000 eq. 4.3.
    PassivityBased,
    /// PD + FF, seed 001 eq. 4.
    PdFeedforward,
    /// PD, seed 001 eq. 5 without the learned input (PID with K_i = 0).
    Pd,
}

/// The units a law's gains are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GainUnits {
    /// K_p in 1/s², K_v in 1/s: the law multiplies by a model inertia
    /// (seed 003's five).
    Acceleration,
    /// K_p in N·m/rad, K_i in N·m/(rad·s), K_d in N·m·s/rad (N/m for
    /// prismatic joints).
    Torque,
}

impl GainUnits {
    /// The units of (K_p, K_i, K_d), for messages.
    pub fn describe(self) -> &'static str {
        match self {
            GainUnits::Acceleration => "1/s^2, 1/s",
            GainUnits::Torque => "N*m/rad, N*m/(rad*s), N*m*s/rad",
        }
    }
}

impl SchemeKind {
    /// Every scheme, in the order of [`SCHEME_NAMES`].
    pub const ALL: [SchemeKind; 10] = [
        SchemeKind::IndependentJoint,
        SchemeKind::ComputedTorque,
        SchemeKind::ReducedComputedTorque,
        SchemeKind::FeedforwardDynamics,
        SchemeKind::ReducedFeedforward,
        SchemeKind::Feedforward,
        SchemeKind::Pid,
        SchemeKind::PassivityBased,
        SchemeKind::PdFeedforward,
        SchemeKind::Pd,
    ];

    /// The configuration's word for it.
    pub const fn name(self) -> &'static str {
        match self {
            SchemeKind::IndependentJoint => "ijc",
            SchemeKind::ComputedTorque => "ct",
            SchemeKind::ReducedComputedTorque => "rct",
            SchemeKind::FeedforwardDynamics => "fed",
            SchemeKind::ReducedFeedforward => "rfed",
            SchemeKind::Feedforward => "ff",
            SchemeKind::Pid => "pid",
            SchemeKind::PassivityBased => "passivity",
            SchemeKind::PdFeedforward => "pdff",
            SchemeKind::Pd => "pd",
        }
    }

    /// The scheme called `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The units its gains are in.
    pub const fn gain_units(self) -> GainUnits {
        match self {
            SchemeKind::IndependentJoint
            | SchemeKind::ComputedTorque
            | SchemeKind::ReducedComputedTorque
            | SchemeKind::FeedforwardDynamics
            | SchemeKind::ReducedFeedforward => GainUnits::Acceleration,
            _ => GainUnits::Torque,
        }
    }

    /// Whether it adds a model-based feedforward along the reference (and
    /// so, behind a voltage amplifier, compensates the back-emf along it).
    pub const fn has_feedforward(self) -> bool {
        !matches!(
            self,
            SchemeKind::Pid | SchemeKind::Pd | SchemeKind::IndependentJoint
        )
    }

    /// Whether it has feedback gains at all (FF only has none).
    pub const fn has_feedback(self) -> bool {
        !matches!(self, SchemeKind::Feedforward)
    }

    /// Whether it uses K_i.
    pub const fn has_integral(self) -> bool {
        matches!(self, SchemeKind::Pid)
    }
}

impl core::fmt::Display for SchemeKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Every name [`SchemeKind::from_name`] accepts (`pd` is PID with K_I = 0).
pub const SCHEME_NAMES: [&str; 10] = {
    let mut names = [""; 10];
    let mut i = 0;
    while i < 10 {
        names[i] = SchemeKind::ALL[i].name();
        i += 1;
    }
    names
};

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
    /// The law `kind` with gains `kp`, `ki`, `kd` (in `kind`'s
    /// [`GainUnits`]); IJC, FED and RFED take J = diag M(`home`) from
    /// `model`.
    pub fn new<D: Dynamics<N>>(
        kind: SchemeKind,
        [kp, ki, kd]: [JointVector<N>; 3],
        model: &D,
        home: &JointVector<N>,
        limits: TorqueLimits<N>,
    ) -> Self {
        let pd = PdGains::new(kp, kd);
        match kind {
            SchemeKind::IndependentJoint => {
                Scheme::IndependentJoint(IndependentJoint::new(model, home, pd, limits))
            }
            SchemeKind::ComputedTorque => Scheme::ComputedTorque(ComputedTorque::new(pd, limits)),
            SchemeKind::ReducedComputedTorque => {
                Scheme::ReducedComputedTorque(ReducedComputedTorque::new(pd, limits))
            }
            SchemeKind::FeedforwardDynamics => {
                Scheme::FeedforwardDynamics(FeedforwardDynamics::new(model, home, pd, limits))
            }
            SchemeKind::ReducedFeedforward => {
                Scheme::ReducedFeedforward(ReducedFeedforward::new(model, home, pd, limits))
            }
            SchemeKind::Feedforward => Scheme::Feedforward(Feedforward::new(Evaluation::Measured, limits)),
            SchemeKind::Pid => Scheme::Pid(Pid::new(kp, ki, kd, limits)),
            SchemeKind::PassivityBased => Scheme::PassivityBased(PassivityBased::new(pd, limits)),
            SchemeKind::PdFeedforward => Scheme::PdFeedforward(PdFeedforward::new(pd, limits)),
            SchemeKind::Pd => Scheme::Pid(Pid::pd(kp, kd, limits)),
        }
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
