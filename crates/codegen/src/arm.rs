//! An arm's structure as the generator sees it: the structure slots of
//! `rtarm_core::customized::structure`, each either fixed (an exact 0, or
//! ±1 in a rotation or coupling matrix) or a runtime parameter, and the
//! same arm over any [`Scalar`] ([`SymArm`]).

use rtarm_core::customized::structure::{self, Slot};
use rtarm_core::model::{ArmModel, JointKind};

use crate::algebra::{M3, V3};
use crate::scalar::Scalar;

/// Why an arm gets no customized code.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum CodegenError {
    /// Link `usize`'s inertia tensor is not exactly symmetric.
    AsymmetricInertia,
    /// A model value is NaN or infinite.
    NotFinite,
    /// The arm is not a serial chain (no base parameters to generate over).
    NotSerial,
}

impl std::fmt::Display for CodegenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CodegenError::AsymmetricInertia => write!(f, "an inertia tensor is not exactly symmetric"),
            CodegenError::NotFinite => write!(f, "a model value is not finite"),
            CodegenError::NotSerial => write!(f, "not a serial chain"),
        }
    }
}

impl std::error::Error for CodegenError {}

/// The structure of one arm plus the values of its slots.
#[derive(Clone, Debug, PartialEq)]
pub struct Structure {
    /// Number of joints.
    pub n: usize,
    /// Joint kinds, base to tip.
    pub kinds: Vec<JointKind>,
    /// All slot values of the model it was read from.
    pub raw: Vec<f64>,
    /// Fixed or parameter, per slot.
    pub slots: Vec<Slot>,
    /// Whether the model's coupling is `Coupling::Identity` (the generic
    /// code then skips the coupling products).
    pub identity_coupling: bool,
    /// (gear ratio, rotor inertia) per actuator, for the generic code's
    /// per-call G²·Jm.
    pub actuators: Vec<(f64, f64)>,
}

/// Slots where ±1 is structural (rotation and coupling entries), not only 0.
fn unit_allowed(n: usize, slot: usize) -> bool {
    let rotation = slot < 12 * n && slot % 12 < 9;
    rotation || slot >= structure::coupling_slot(n, 0, 0)
}

impl Structure {
    /// Reads the structure of `model`.
    pub fn of<const N: usize>(model: &ArmModel<N>) -> Result<Structure, CodegenError> {
        let mut raw = vec![0.0; structure::slot_count(N)];
        structure::slot_values(model, &mut raw).ok_or(CodegenError::AsymmetricInertia)?;
        if raw.iter().any(|v| !v.is_finite()) {
            return Err(CodegenError::NotFinite);
        }
        let slots = raw
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                if v == 0.0 || (unit_allowed(N, i) && (v == 1.0 || v == -1.0)) {
                    Slot::Fixed(if v == 0.0 { 0.0 } else { v })
                } else {
                    Slot::Param
                }
            })
            .collect();
        Ok(Structure {
            n: N,
            kinds: model.chain.joints.iter().map(|j| j.kind).collect(),
            raw,
            slots,
            identity_coupling: matches!(model.coupling, rtarm_core::model::Coupling::Identity),
            actuators: model
                .actuators
                .iter()
                .map(|a| (a.gear_ratio, a.rotor_inertia))
                .collect(),
        })
    }

    /// Number of runtime parameters.
    pub fn param_count(&self) -> usize {
        self.slots.iter().filter(|s| **s == Slot::Param).count()
    }

    /// Parameter index of each slot (`None` for fixed slots).
    pub fn param_index(&self) -> Vec<Option<u32>> {
        let mut next = 0;
        self.slots
            .iter()
            .map(|s| match s {
                Slot::Param => {
                    next += 1;
                    Some(next - 1)
                }
                Slot::Fixed(_) => None,
            })
            .collect()
    }

    /// The arm over `S`: fixed slots become literals, parameter slot `i`
    /// (parameter index `p`, model value `v`) becomes `param(p, v)`.
    pub fn arm<S: Scalar>(&self, param: impl Fn(u32, f64) -> S) -> SymArm<S> {
        let index = self.param_index();
        let values: Vec<S> = self
            .slots
            .iter()
            .zip(&index)
            .zip(&self.raw)
            .map(|((slot, p), &v)| match (slot, p) {
                (Slot::Fixed(f), _) => S::constant(*f),
                (Slot::Param, Some(p)) => param(*p, v),
                (Slot::Param, None) => S::constant(v),
            })
            .collect();
        SymArm::from_slots(self, &values)
    }

    /// The arm with its own values, as plain `f64`.
    pub fn numeric(&self) -> SymArm<f64> {
        self.arm(|_, v| v)
    }
}

/// An arm over any scalar: the data of `ArmModel` the dynamics use.
#[derive(Clone, Debug)]
pub struct SymArm<S> {
    /// Joint kinds.
    pub kinds: Vec<JointKind>,
    /// Joint origin rotation (previous ← this frame at q = 0).
    pub rot: Vec<M3<S>>,
    /// Joint origin translation.
    pub trans: Vec<V3<S>>,
    /// Link mass.
    pub mass: Vec<S>,
    /// Link centre of mass (joint frame).
    pub com: Vec<V3<S>>,
    /// Link inertia about the COM (joint frame), symmetric.
    pub inertia: Vec<M3<S>>,
    /// Gravity in the base frame.
    pub gravity: V3<S>,
    /// Reflected rotor inertia G²·Jm per actuator.
    pub rotor: Vec<S>,
    /// Coupling T (q = T θ), row-major rows.
    pub coupling: Vec<Vec<S>>,
}

impl<S: Scalar> SymArm<S> {
    fn from_slots(s: &Structure, v: &[S]) -> Self {
        let n = s.n;
        let v3 = |o: usize| V3([v[o], v[o + 1], v[o + 2]]);
        let rot = (0..n)
            .map(|i| {
                let o = structure::joint_slot(i);
                M3([
                    [v[o], v[o + 1], v[o + 2]],
                    [v[o + 3], v[o + 4], v[o + 5]],
                    [v[o + 6], v[o + 7], v[o + 8]],
                ])
            })
            .collect();
        let trans = (0..n).map(|i| v3(structure::joint_slot(i) + 9)).collect();
        let link = |i: usize| structure::link_slot(n, i);
        SymArm {
            kinds: s.kinds.clone(),
            rot,
            trans,
            mass: (0..n).map(|i| v[link(i)]).collect(),
            com: (0..n).map(|i| v3(link(i) + 1)).collect(),
            inertia: (0..n)
                .map(|i| {
                    let o = link(i) + 4;
                    M3::symmetric([v[o], v[o + 1], v[o + 2], v[o + 3], v[o + 4], v[o + 5]])
                })
                .collect(),
            gravity: v3(structure::gravity_slot(n)),
            rotor: (0..n).map(|i| v[structure::rotor_slot(n, i)]).collect(),
            coupling: (0..n)
                .map(|r| (0..n).map(|c| v[structure::coupling_slot(n, r, c)]).collect())
                .collect(),
        }
    }

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.kinds.len()
    }
}
