//! Control laws: joint torques from a reference, a measurement and a model.
//!
//! Every law implements [`ControlLaw`] and is written against the
//! [`Dynamics`] trait only, so the same law drives a serial arm, the coupled
//! palletizer or the Delta, with the generic or the customized dynamics.
//!
//! | Law | Equation |
//! |-----|----------|
//! | [`IndependentJoint`] (IJC) | seed 003 eq. 6 |
//! | [`ComputedTorque`] (CT) | seed 003 eq. 7 |
//! | [`ReducedComputedTorque`] (RCT) | seed 003 eq. 8 |
//! | [`FeedforwardDynamics`] (FED) | seed 003 eq. 9 |
//! | [`ReducedFeedforward`] (RFED) | seed 003 eq. 10 |
//! | [`Feedforward`] (FF only) | seed 000 eq. 4.1 |
//! | [`Pid`] | seed 000 eq. 4.2 |
//! | [`PassivityBased`] | seed 000 eq. 4.3 |
//! | [`PdFeedforward`] (PD + FF) | seed 001 eq. 4 |
//!
//! Iterative learning control goes on top of any of them
//! ([`crate::ilc::IlcControl`]).
//!
//! Gains are per joint ([`JointVector`]). Every law saturates its torque
//! against per-joint [`TorqueLimits`] and reports which joints saturated in
//! the [`Command`]; the unsaturated request is kept beside it.
//!
//! Sign convention: the tracking error is e = q_d − q, ė = q̇_d − q̇.

mod feedforward;
mod model_based;
mod pid;
mod scheme;
mod voltage_drive;

pub use feedforward::{Evaluation, Feedforward, PassivityBased, PdFeedforward, model_term};
pub use model_based::{
    ComputedTorque, FeedforwardDynamics, IndependentJoint, ReducedComputedTorque, ReducedFeedforward,
};
pub use pid::{AntiWindup, Pid};
pub use scheme::{GainUnits, SCHEME_NAMES, Scheme, SchemeKind};
pub use voltage_drive::VoltageDrive;

use crate::dynamics::Dynamics;
use crate::linalg::JointVector;
use crate::model::Actuator;

/// The desired motion at one instant: q_d, q̇_d, q̈_d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<const N: usize> {
    /// Desired position q_d.
    pub q: JointVector<N>,
    /// Desired velocity q̇_d.
    pub qd: JointVector<N>,
    /// Desired acceleration q̈_d.
    pub qdd: JointVector<N>,
}

impl<const N: usize> Reference<N> {
    /// Holding still at `q`.
    pub fn hold(q: JointVector<N>) -> Self {
        Reference {
            q,
            qd: JointVector::zeros(),
            qdd: JointVector::zeros(),
        }
    }
}

/// A measured (or simulated) joint state: q, q̇.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<const N: usize> {
    /// Position q.
    pub q: JointVector<N>,
    /// Velocity q̇.
    pub qd: JointVector<N>,
}

impl<const N: usize> State<N> {
    /// At rest at `q`.
    pub fn at_rest(q: JointVector<N>) -> Self {
        State {
            q,
            qd: JointVector::zeros(),
        }
    }
}

/// The output of one control cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command<const N: usize> {
    /// Torque to apply, saturated to the limits.
    pub torque: JointVector<N>,
    /// What the law asked for before saturation.
    pub requested: JointVector<N>,
    /// Which joints were clipped (or had a non-finite request, sent as 0).
    pub saturated: [bool; N],
}

impl<const N: usize> Command<N> {
    /// Whether any joint was clipped.
    pub fn any_saturated(&self) -> bool {
        self.saturated.iter().any(|s| *s)
    }
}

/// Symmetric per-joint torque limits |τᵢ| ≤ maxᵢ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueLimits<const N: usize> {
    /// Largest magnitude per joint (N·m or N); `f64::INFINITY` for none.
    pub max: JointVector<N>,
}

impl<const N: usize> TorqueLimits<N> {
    /// No limits.
    pub fn unlimited() -> Self {
        TorqueLimits {
            max: JointVector::repeat(f64::INFINITY),
        }
    }

    /// Per-joint limits.
    pub fn new(max: JointVector<N>) -> Self {
        TorqueLimits { max }
    }

    /// The actuators' torque limits.
    pub fn from_actuators(actuators: &[Actuator; N]) -> Self {
        TorqueLimits {
            max: JointVector::from_fn(|i, _| actuators[i].torque),
        }
    }

    /// Clips `requested` and reports which joints were clipped. A NaN or
    /// infinite request becomes 0 and counts as saturated.
    ///
    /// # Real-time
    /// O(N), no allocation, no panics.
    pub fn apply(&self, requested: JointVector<N>) -> Command<N> {
        let mut torque = requested;
        let mut saturated = [false; N];
        for i in 0..N {
            let limit = self.max[i];
            let r = requested[i];
            if !r.is_finite() {
                torque[i] = 0.0;
                saturated[i] = true;
            } else if r > limit {
                torque[i] = limit;
                saturated[i] = true;
            } else if r < -limit {
                torque[i] = -limit;
                saturated[i] = true;
            }
        }
        Command {
            torque,
            requested,
            saturated,
        }
    }
}

/// Position and velocity gains of a PD term, per joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdGains<const N: usize> {
    /// Position gain K_p.
    pub kp: JointVector<N>,
    /// Velocity gain K_v (K_d).
    pub kv: JointVector<N>,
}

impl<const N: usize> PdGains<N> {
    /// Per-joint gains.
    pub fn new(kp: JointVector<N>, kv: JointVector<N>) -> Self {
        PdGains { kp, kv }
    }

    /// The same gains on every joint.
    pub fn uniform(kp: f64, kv: f64) -> Self {
        PdGains {
            kp: JointVector::repeat(kp),
            kv: JointVector::repeat(kv),
        }
    }

    /// Critically damped error dynamics ë + K_v ė + K_p e = 0 with natural
    /// frequency `omega` (rad/s): K_p = ω², K_v = 2ω.
    pub fn critically_damped(omega: f64) -> Self {
        Self::uniform(omega * omega, 2.0 * omega)
    }

    /// K_p e + K_v ė, element-wise.
    pub fn feedback(&self, e: &JointVector<N>, ed: &JointVector<N>) -> JointVector<N> {
        self.kp.component_mul(e) + self.kv.component_mul(ed)
    }
}

/// A control law: joint torques for one cycle.
pub trait ControlLaw<const N: usize> {
    /// Computes the torque for one control period `dt` (s) from the
    /// reference, the measured state and the controller's model.
    ///
    /// # Real-time
    /// Implementations do not allocate, lock, block or panic; the cost is a
    /// fixed number of model evaluations (stated per law).
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        dt: f64,
    ) -> Command<N>;

    /// The limits the law saturates against.
    fn limits(&self) -> &TorqueLimits<N>;

    /// Clears internal state (integrators), e.g. before a new run.
    fn reset(&mut self) {}
}

/// The constant diagonal inertia J of seed 003 eq. 6, 9, 10: the diagonal
/// of M(q) at a typical configuration `q_typical`.
///
/// # Real-time
/// One mass-matrix evaluation; meant to be called when the law is built.
pub fn diagonal_inertia<const N: usize, D: Dynamics<N>>(
    model: &D,
    q_typical: &JointVector<N>,
) -> JointVector<N> {
    let m = model.mass_matrix(q_typical);
    JointVector::from_fn(|i, _| m[(i, i)])
}

/// e = q_d − q and ė = q̇_d − q̇.
pub(crate) fn errors<const N: usize>(
    reference: &Reference<N>,
    measured: &State<N>,
) -> (JointVector<N>, JointVector<N>) {
    (reference.q - measured.q, reference.qd - measured.qd)
}

/// K_p e + K_v ė on the tracking errors, the PD term every PD-type law
/// shares (in the gains' units: torque or acceleration).
pub(crate) fn pd_feedback<const N: usize>(
    gains: &PdGains<N>,
    reference: &Reference<N>,
    measured: &State<N>,
) -> JointVector<N> {
    let (e, ed) = errors(reference, measured);
    gains.feedback(&e, &ed)
}
