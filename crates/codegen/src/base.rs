//! Customized dynamics over an arm's **base parameters** (issue 12): the
//! generated code takes φ_b, the identifiable combinations of the standard
//! parameters (φ_b = K φ, `rtarm_identify::classes`), so it runs directly
//! on identified values and needs fewer operations than the code over
//! standard parameters.
//!
//! As SYMORO+ does it (Khalil & Kleinfinger 1987, "Minimum operations and
//! minimum parameters of the dynamic models of tree structure robots";
//! Khalil & Dombre 2002 §9.5), the customized Newton–Euler recursion is
//! written with every standard parameter that is not a base parameter set
//! to 0 and each base parameter in the slot of the standard parameter that
//! represents it: Y φ' = Y_b φ_b for that φ', so τ is exact, the columns
//! of unidentifiable and regrouped parameters are gone, and the expression
//! graph folds every product with them or with a zero kinematic constant.
//!
//! K depends on the geometry (e.g. XXR2 = XX2 − YY2 − a₂² ΣM), so the
//! joint origins and the coupling are compiled in as numbers; gravity
//! stays a runtime value (it only switches on and off). Friction (FV, FC±)
//! is a base parameter of every joint and has its own straight-line
//! `friction`; the `Dynamics` terms are the rigid body and rotors, as for
//! every other implementation.

use std::collections::HashMap;
use std::fmt::Write;

use rtarm_core::customized::structure::{self, Slot};
use rtarm_core::dynamics::regressor::{LINK_PARAMETERS, Parameter, ParameterKind};

use super::{
    Bodies, CodegenError, FunctionCounts, Generated, OpCount, Outputs, REFRESH_COMMAND, Structure,
    count_text, derive_function, dynamics_impl, emit_bodies, emit_literal, function_counts, kind_list,
    outputs, rnea_method, signature,
};
use crate::algebra::{M3, V3};
use crate::expr::{Expr, Graph, Input};
use crate::formulation::Grouped;

/// The base parameters of one arm, as the generator uses them.
#[derive(Clone, Debug, PartialEq)]
pub struct BaseSet {
    /// Standard-parameter index (regressor order) of each base parameter,
    /// ascending: the order of φ_b in the generated code and in
    /// `rtarm identify`.
    pub base: Vec<usize>,
    /// Khalil's names (`ZZR1`, `XY2`, `FV3`).
    pub names: Vec<String>,
    /// The non-zero entries of K: (base row, standard column, coefficient).
    pub regrouping: Vec<(usize, usize, f64)>,
    /// φ_b = K φ of the file it was computed for.
    pub values: Vec<f64>,
    /// Whether each φ_b is 0 in the file up to the rounding of K φ
    /// (|φ_b| ≤ 1e-12 Σ|K φ|: K is computed numerically, so XX6 − YY6 of
    /// equal XX6 and YY6 can come out as 1e-19).
    pub zero: Vec<bool>,
}

impl BaseSet {
    /// The base parameters of the arm file `file` (the numerical
    /// classification of `rtarm_identify::classes` with its default stack).
    pub fn of(file: &rtarm_config::ArmFile) -> Result<BaseSet, CodegenError> {
        let arm = rtarm_identify::SerialArm::from_file(file).map_err(|_| CodegenError::NotSerial)?;
        let b = rtarm_identify::base_parameters(&arm, &rtarm_identify::StackOptions::default());
        Ok(BaseSet::from_classes(&b, &arm.standard))
    }

    /// From a computed classification and the standard parameters `phi`
    /// of the file.
    pub fn from_classes(b: &rtarm_identify::BaseParameters, phi: &[f64]) -> BaseSet {
        let regrouping: Vec<(usize, usize, f64)> = (0..b.len())
            .flat_map(|i| b.expression(i).into_iter().map(move |(c, k)| (i, c, k)))
            .collect();
        let values = b.regroup(phi);
        let mut scale = vec![0.0; b.len()];
        for &(i, c, k) in &regrouping {
            scale[i] += (k * phi[c]).abs();
        }
        let zero = values
            .iter()
            .zip(&scale)
            .map(|(v, s)| v.abs() <= 1e-12 * s)
            .collect();
        BaseSet {
            base: b.base.clone(),
            names: (0..b.len()).map(|i| b.name(i)).collect(),
            regrouping,
            values,
            zero,
        }
    }

    /// Number of base parameters.
    pub fn len(&self) -> usize {
        self.base.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.base.is_empty()
    }

    /// Base parameters that are friction (FV, FC+, FC−).
    pub fn friction(&self) -> usize {
        self.base
            .iter()
            .filter(|&&c| Parameter::at(c).kind.is_friction())
            .count()
    }

    /// Position in φ_b of the standard parameter `c`, if it is a base parameter.
    fn position(&self, c: usize) -> Option<usize> {
        self.base.iter().position(|&b| b == c)
    }
}

/// Operation counts of the base-parameter code, for `rtarm ops`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BaseReport {
    /// Base parameters (φ_b's length).
    pub base_parameters: usize,
    /// Of them, friction parameters.
    pub friction_parameters: usize,
    /// τ = Y_b φ_b without friction (rigid body and rotors): the
    /// `Dynamics` inverse dynamics.
    pub inverse_dynamics: OpCount,
    /// Friction (viscous and Coulomb) per call.
    pub friction: OpCount,
    /// The other generated functions.
    pub functions: FunctionCounts,
    /// The inverse dynamics if the base parameters that are 0 in the file
    /// were folded too (not generated: identified values are not
    /// 0; for comparison with counts on arms with symmetric links).
    pub with_file_zeros: OpCount,
    /// Base parameters 0 in the file ([`BaseSet::zero`]).
    pub file_zeros: usize,
}

/// The formulation over base parameters: parameter `i < B` is φ_b\[i\],
/// parameter `B + k` the k-th non-zero gravity component; `fold_zeros`
/// writes the file's zero φ_b as 0. Returns the outputs, the graph and the
/// number of gravity parameters.
fn build(s: &Structure, set: &BaseSet, fold_zeros: bool) -> (Outputs, Graph, usize) {
    let ((o, gravity), g) = Graph::scope(|| {
        let n = s.n;
        let b = set.len() as u32;
        let index = s.param_index();
        let gs = structure::gravity_slot(n);
        // Old parameter index of each non-zero gravity component → new.
        let mut gravity: HashMap<u32, u32> = HashMap::new();
        for j in 0..3 {
            if let Some(p) = index[gs + j] {
                let next = b + gravity.len() as u32;
                gravity.insert(p, next);
            }
        }
        // Geometry as literals (K depends on it), gravity as parameters.
        let mut arm = s.arm(|p, v| gravity.get(&p).map_or_else(|| Expr::lit(v), |&i| Expr::param(i)));
        let zero = Expr::lit(0.0);
        let mut grouped = Grouped {
            mass: vec![zero; n],
            first: vec![V3::zero(); n],
            inertia: vec![M3::zero(); n],
        };
        arm.rotor = vec![zero; n];
        // Khalil & Kleinfinger 1987: non-base parameters 0, each base
        // parameter in its representative's slot (τ = Y_b φ_b).
        for (i, &c) in set.base.iter().enumerate() {
            let p = Parameter::at(c);
            let e = if fold_zeros && set.zero[i] {
                zero
            } else {
                Expr::param(i as u32)
            };
            let j = p.joint;
            let mut sym = |a: usize, b: usize| {
                grouped.inertia[j].0[a][b] = e;
                grouped.inertia[j].0[b][a] = e;
            };
            match p.kind {
                ParameterKind::Mass => grouped.mass[j] = e,
                ParameterKind::FirstMomentX => grouped.first[j].0[0] = e,
                ParameterKind::FirstMomentY => grouped.first[j].0[1] = e,
                ParameterKind::FirstMomentZ => grouped.first[j].0[2] = e,
                ParameterKind::InertiaXX => sym(0, 0),
                ParameterKind::InertiaXY => sym(0, 1),
                ParameterKind::InertiaXZ => sym(0, 2),
                ParameterKind::InertiaYY => sym(1, 1),
                ParameterKind::InertiaYZ => sym(1, 2),
                ParameterKind::InertiaZZ => sym(2, 2),
                ParameterKind::RotorInertia => arm.rotor[j] = e,
                // Friction: not a Newton–Euler term (see `friction`).
                ParameterKind::Viscous | ParameterKind::CoulombPositive | ParameterKind::CoulombNegative => {}
            }
        }
        let g_switch = V3(std::array::from_fn(|j| match index[gs + j] {
            Some(p) => Expr::input(Input::GravityIfOn(gravity[&p])),
            None => arm.gravity.0[j],
        }));
        (outputs(&arm, &grouped, &g_switch), gravity.len())
    });
    (o, g, gravity)
}

/// Friction per call: one multiplication and one addition per joint with
/// a viscous parameter (the Coulomb level is selected, not computed).
fn friction_count(s: &Structure, set: &BaseSet) -> OpCount {
    let mut c = OpCount::default();
    for j in 0..s.n {
        let fv = set.position(
            Parameter {
                joint: j,
                kind: ParameterKind::Viscous,
            }
            .index(),
        );
        if fv.is_some() {
            c.mul += 1;
            c.add += 1;
        }
    }
    c
}

/// Operation counts of the base-parameter code of `file`; `None` for a
/// Delta.
pub fn base_op_counts(file: &rtarm_config::ArmFile) -> Option<Result<BaseReport, CodegenError>> {
    let s = super::structure_any(&file.model)?;
    Some(s.and_then(|s| {
        let set = BaseSet::of(file)?;
        let (o, g, _) = build(&s, &set, false);
        let functions = function_counts(&emit_bodies(&g, &o));
        let (o, g, _) = build(&s, &set, true);
        let with_file_zeros = function_counts(&emit_bodies(&g, &o)).inverse_dynamics;
        Ok(BaseReport {
            with_file_zeros,
            file_zeros: set.zero.iter().filter(|z| **z).count(),
            base_parameters: set.len(),
            friction_parameters: set.friction(),
            inverse_dynamics: functions.inverse_dynamics,
            friction: friction_count(&s, &set),
            functions,
        })
    }))
}

/// Generates `crates/core/src/customized/<module>.rs`, the base-parameter
/// code of the arm file `file` (`source` names it).
pub fn generate(
    module: &str,
    source: &str,
    file: &rtarm_config::ArmFile,
) -> Option<Result<Generated, CodegenError>> {
    let s = super::structure_any(&file.model)?;
    Some(s.and_then(|s| {
        let set = BaseSet::of(file)?;
        Ok(generate_for(module, source, &s, &set))
    }))
}

fn generate_for(module: &str, source: &str, s: &Structure, set: &BaseSet) -> Generated {
    let n = s.n;
    let (o, g, gravity) = build(s, set, false);
    let b = emit_bodies(&g, &o);
    let counts = function_counts(&b);
    let ty = super::type_name(module);
    let params = set.len() + gravity;
    let derived = b.constants.len();
    let friction = friction_count(s, set);
    let mut c = header(source, s, set, derived, &counts, &friction);
    c.push_str(&tables(s, set, gravity, derived));
    c.push_str(&type_definition(source, n, &ty));
    c.push_str(&inherent_impl(&ty, n, set, &b));
    c.push_str(&derive_function(&g, &b.constants));
    c.push_str(&dynamics_impl(&ty, n, &b, "CustomizedBase"));
    Generated {
        module: module.to_string(),
        type_name: ty,
        n,
        code: c,
        counts,
        params,
        derived,
        over_base: true,
    }
}

fn header(
    source: &str,
    s: &Structure,
    set: &BaseSet,
    derived: usize,
    counts: &FunctionCounts,
    friction: &OpCount,
) -> String {
    let mut c = String::new();
    let _ = writeln!(
        c,
        "//! Customized dynamics of `{source}` over its base parameters, generated by\n\
         //! rtarm-codegen: do not edit, run `{REFRESH_COMMAND}`.\n//!\n\
         //! The customized Newton–Euler recursion with base inertial parameters\n\
         //! (Khalil & Kleinfinger 1987): every standard parameter that is not a base\n\
         //! parameter is 0 and each base parameter sits in its representative's slot,\n\
         //! so τ = Y_b(q, q̇, q̈) φ_b exactly. The geometry (joint origins, coupling) is\n\
         //! compiled in because the regrouping φ_b = K φ depends on it; gravity is a\n\
         //! runtime value. The potential energy is exact up to a constant (what the\n\
         //! unidentifiable parameters add).\n//!"
    );
    let _ = writeln!(
        c,
        "//! Structure: {} joints ({}), {} base parameters ({} friction), {derived} derived constants.",
        s.n,
        kind_list(&s.kinds),
        set.len(),
        set.friction()
    );
    let _ = writeln!(c, "//! Operations per call:");
    for (what, count) in [
        (
            "inverse dynamics (rigid body and rotors)",
            &counts.inverse_dynamics,
        ),
        ("friction", friction),
        ("M(q)", &counts.mass_matrix),
        ("h(q, qd)", &counts.bias),
        ("g(q)", &counts.gravity),
        ("forward dynamics", &counts.forward_dynamics),
    ] {
        let _ = writeln!(c, "//! - {what}: {}.", count_text(count));
    }
    let _ = writeln!(c, "//!\n//! Base parameters φ_b, in order:");
    for chunk in set.names.chunks(10) {
        let _ = writeln!(c, "//! {}", chunk.join(", "));
    }
    c.push_str(
        "#![allow(\n    clippy::approx_constant,\n    clippy::neg_cmp_op_on_partial_ord,\n    \
         clippy::too_many_lines,\n    clippy::unreadable_literal\n)]\n\n\
         use crate::customized::structure::{self, Slot};\n\
         use crate::dynamics::regressor;\n\
         use crate::dynamics::{Dynamics, DynamicsError, Implementation, Terms};\n\
         use crate::linalg::{JointMatrix, JointVector};\n\
         use crate::model::{ArmModel, JointKind};\n\n",
    );
    c
}

/// Number of `Slot::Param` entries before the gravity slots (all link
/// slots: the joint slots are fixed).
fn gravity_free_offset(n: usize) -> usize {
    LINK_PARAMETERS * n
}

/// Whether slot `i` is a link's or a rotor's (free: mapped through K).
fn inertial_slot(n: usize, i: usize) -> bool {
    let links = structure::link_slot(n, 0)..structure::gravity_slot(n);
    let rotors = structure::rotor_slot(n, 0)..structure::coupling_slot(n, 0, 0);
    links.contains(&i) || rotors.contains(&i)
}

fn tables(s: &Structure, set: &BaseSet, gravity: usize, derived: usize) -> String {
    let n = s.n;
    let mut c = String::new();
    let _ = writeln!(c, "const N: usize = {n};");
    let _ = writeln!(c, "const B: usize = {};", set.len());
    let _ = writeln!(c, "const GRAVITY: usize = {gravity};");
    let _ = writeln!(c, "const PARAMS: usize = B + GRAVITY;");
    let _ = writeln!(c, "const DERIVED: usize = {derived};");
    let free = s
        .slots
        .iter()
        .enumerate()
        .filter(|(i, slot)| inertial_slot(n, *i) || **slot == Slot::Param && !geometry_fixed(n, *i))
        .count();
    let _ = writeln!(c, "const FREE: usize = {free};");
    let _ = writeln!(c, "/// Where gravity's free slots start among the free slots.");
    let _ = writeln!(c, "const GRAVITY_FREE: usize = {};\n", gravity_free_offset(n));
    let _ = writeln!(c, "/// Joint kinds the code was generated for.");
    let _ = writeln!(c, "const KINDS: [JointKind; N] = [");
    for kind in &s.kinds {
        let _ = writeln!(c, "    JointKind::{kind:?},");
    }
    c.push_str(
        "];\n\n/// The geometry the code and K were generated for (fixed), gravity's\n\
         /// non-zero components and every link and rotor slot (free; layout:\n\
         /// `structure`).\n",
    );
    let _ = writeln!(c, "const SLOTS: [Slot; structure::slot_count(N)] = [");
    for (i, slot) in s.slots.iter().enumerate() {
        if inertial_slot(n, i) || *slot == Slot::Param && !geometry_fixed(n, i) {
            c.push_str("    Slot::Param,\n");
        } else {
            let _ = writeln!(c, "    Slot::Fixed({}),", emit_literal(s.raw[i]));
        }
    }
    c.push_str("];\n\n");
    c.push_str(
        "/// The standard parameter (index in `regressor` order) each base\n\
         /// parameter is written on.\n",
    );
    let _ = writeln!(c, "pub const BASE: [usize; B] = [");
    for b in &set.base {
        let _ = writeln!(c, "    {b},");
    }
    c.push_str("];\n\n/// Khalil's names of the base parameters (R: others fold into it).\n");
    let _ = writeln!(c, "pub const BASE_NAMES: [&str; B] = [");
    for name in &set.names {
        let _ = writeln!(c, "    {name:?},");
    }
    c.push_str(
        "];\n\n/// The regrouping φ_b = K φ, its non-zero entries: (base parameter,\n\
         /// standard parameter, coefficient).\n",
    );
    let _ = writeln!(
        c,
        "const REGROUPING: [(usize, usize, f64); {}] = [",
        set.regrouping.len()
    );
    for (i, col, k) in &set.regrouping {
        let _ = writeln!(c, "    ({i}, {col}, {}),", emit_literal(*k));
    }
    c.push_str("];\n\n");
    c
}

/// Whether slot `i` is geometry compiled in (joint origins, coupling;
/// gravity stays free).
fn geometry_fixed(n: usize, i: usize) -> bool {
    let gs = structure::gravity_slot(n);
    !(gs..gs + 3).contains(&i)
}

fn type_definition(source: &str, n: usize, ty: &str) -> String {
    let mut c = String::new();
    let _ = writeln!(
        c,
        "/// Customized dynamics of `{source}` over its base parameters φ_b: the\n\
         /// straight-line Newton–Euler code takes φ_b (e.g. the estimates of\n\
         /// `rtarm identify`, in `BASE_NAMES` order) as runtime values. Build it with\n\
         /// `from_base`, `from_model` (φ_b = K φ of the model) or\n\
         /// `rtarm_core::customized::select{n}`; it implements `Dynamics<{n}>`.\n\
         ///\n\
         /// # Real-time\n\
         /// Every method is straight-line code: no loops, no allocation, no\n\
         /// panics, fixed cost (operation counts in the module docs). Forward\n\
         /// dynamics returns an error instead of dividing by a non-positive pivot."
    );
    c.push_str("#[derive(Clone, Copy, Debug, PartialEq)]\n");
    let _ = writeln!(
        c,
        "pub struct {ty} {{\n    params: [f64; PARAMS],\n    k: [f64; DERIVED],\n}}\n"
    );
    c
}

fn inherent_impl(ty: &str, n: usize, set: &BaseSet, b: &Bodies) -> String {
    let mut c = String::new();
    let _ = writeln!(c, "impl {ty} {{");
    c.push_str(
        "    /// Number of base parameters.\n    pub const BASE_PARAMETERS: usize = B;\n\n\
         \x20   /// The code over φ_b = K φ of `model`, or `None` when its kinematic\n    \
         /// structure or geometry is not the one this code was generated for.\n    \
         ///\n    /// # Real-time\n    /// No allocation, no panics, O(N² + K's entries). Call when the model is built.\n    \
         pub fn from_model(model: &ArmModel<N>) -> Option<Self> {\n        \
         let mut phi = [0.0; regressor::parameter_count(N)];\n        \
         regressor::standard_parameters(model, &mut phi).ok()?;\n        \
         let mut base = [0.0; B];\n        \
         for &(i, c, k) in &REGROUPING {\n            \
         *base.get_mut(i)? += k * *phi.get(c)?;\n        }\n        \
         Self::from_base(model, &base)\n    }\n\n\
         \x20   /// The code over the base parameters `base` (in `BASE_NAMES` order), for\n    \
         /// an arm with `model`'s geometry and gravity (its inertial parameters\n    \
         /// are not read); `None` when the structure or geometry differs or a\n    \
         /// value is not finite.\n    \
         ///\n    /// # Real-time\n    /// No allocation, no panics, O(N²). Call when the model is built.\n    \
         pub fn from_base(model: &ArmModel<N>, base: &[f64; B]) -> Option<Self> {\n        \
         if !structure::kinds_match(model, &KINDS) || base.iter().any(|v| !v.is_finite()) {\n            \
         return None;\n        }\n        \
         let mut raw = [0.0; structure::slot_count(N)];\n        \
         structure::slot_values(model, &mut raw)?;\n        \
         let mut free = [0.0; FREE];\n        \
         structure::match_slots(&raw, &SLOTS, &mut free)?;\n        \
         let mut params = [0.0; PARAMS];\n        \
         params.get_mut(..B)?.copy_from_slice(base);\n        \
         params\n            .get_mut(B..)?\n            .copy_from_slice(free.get(GRAVITY_FREE..GRAVITY_FREE + GRAVITY)?);\n        \
         Some(Self::from_params(params))\n    }\n\n\
         \x20   /// From runtime parameters: φ_b, then gravity's non-zero components.\n    \
         ///\n    /// # Real-time\n    /// No allocation, no panics; computes the derived constants once.\n    \
         pub fn from_params(params: [f64; PARAMS]) -> Self {\n        \
         Self {\n            params,\n            k: derive(&params),\n        }\n    }\n\n\
         \x20   /// The runtime parameters: φ_b, then gravity.\n    \
         pub fn params(&self) -> &[f64; PARAMS] {\n        &self.params\n    }\n\n\
         \x20   /// The base parameters φ_b.\n    \
         pub fn base_parameters(&self) -> [f64; B] {\n        \
         let mut base = [0.0; B];\n        \
         base.copy_from_slice(&self.params[..B]);\n        base\n    }\n\n",
    );
    c.push_str(&rnea_method(n, &b.rnea));
    c.push('\n');
    c.push_str(&friction_method(n, set));
    c.push_str(
        "\n    /// τ = Y_b(q, q̇, q̈) φ_b: the rigid body, rotors and friction.\n    \
         ///\n    /// # Real-time\n    /// Straight-line code, no allocation, no panics.\n",
    );
    let jv = format!("JointVector<{n}>");
    let v = format!("&{jv}");
    c.push_str(
        &signature("torque", &[("q", &v), ("qd", &v), ("qdd", &v)], &jv).replacen("    fn", "    pub fn", 1),
    );
    c.push_str("        self.rnea(q, qd, qdd, true) + self.friction(qd)\n    }\n");
    c.push_str("}\n\n");
    c
}

/// `friction`: viscous and Coulomb friction from the base parameters FV,
/// FC+, FC− of each joint.
fn friction_method(n: usize, set: &BaseSet) -> String {
    let jv = format!("JointVector<{n}>");
    let mut c = String::from(
        "    /// Viscous and Coulomb friction of the base parameters FV, FC+ (q̇ > 0)\n    \
         /// and FC− (q̇ < 0) of each joint.\n    ///\n    \
         /// # Real-time\n    /// Straight-line code, no allocation, no panics.\n",
    );
    let at = |j: usize, kind: ParameterKind| {
        set.position(Parameter { joint: j, kind }.index())
            .map(|i| format!("self.params[{i}]"))
    };
    let terms: Vec<Option<String>> = (0..n)
        .map(|j| {
            let fv = at(j, ParameterKind::Viscous).map(|p| format!("{p} * qd[{j}]"));
            let (pos, neg) = (
                at(j, ParameterKind::CoulombPositive),
                at(j, ParameterKind::CoulombNegative),
            );
            let coulomb = (pos.is_some() || neg.is_some()).then(|| {
                format!(
                    "if qd[{j}] > 0.0 {{ {} }} else if qd[{j}] < 0.0 {{ {} }} else {{ 0.0 }}",
                    pos.unwrap_or_else(|| "0.0".into()),
                    neg.unwrap_or_else(|| "0.0".into())
                )
            });
            match (fv, coulomb) {
                (Some(a), Some(b)) => Some(format!("{a} + {b}")),
                (a, b) => a.or(b),
            }
        })
        .collect();
    let used = terms.iter().any(Option::is_some);
    c.push_str(
        &signature(
            "friction",
            &[(if used { "qd" } else { "_qd" }, &format!("&{jv}"))],
            &jv,
        )
        .replacen("    fn", "    pub fn", 1),
    );
    if !used {
        let _ = writeln!(c, "        JointVector::<{n}>::zeros()\n    }}");
        return c;
    }
    let _ = writeln!(c, "        let mut out = JointVector::<{n}>::zeros();");
    for (j, t) in terms.iter().enumerate() {
        if let Some(t) = t {
            let _ = writeln!(c, "        out[{j}] = {t};");
        }
    }
    c.push_str("        out\n    }\n");
    c
}

#[cfg(test)]
mod test {
    use super::*;

    /// The PUMA 560 file; with `rx90` the elbow's a₃ and d₃ set to 0 (the
    /// Stäubli RX-90's geometry: two lengths, a₂ and d₄); with `symmetric`
    /// every link's centre of mass on one axis of its frame and its
    /// principal axes along the frame's (XY = XZ = YZ = 0, two of MX, MY,
    /// MZ 0): links 2 and 3 moved onto x and z, the others already are.
    fn puma560(rx90: bool, symmetric: bool) -> rtarm_config::ArmFile {
        let path = crate::workspace_root().join("config/arms/puma560.toml");
        let mut text = std::fs::read_to_string(&path).unwrap();
        let mut edits = vec![];
        if rx90 {
            edits.extend([("a = 0.0203", "a = 0.0"), ("d = 0.15005", "d = 0.0")]);
        }
        if symmetric {
            edits.extend([
                ("com = [-0.3638, 0.006, 0.2275]", "com = [-0.3638, 0.0, 0.0]"),
                ("com = [-0.0203, -0.0141, 0.070]", "com = [0.0, 0.0, 0.070]"),
            ]);
        }
        for (from, to) in edits {
            assert!(text.contains(from), "puma560.toml no longer has {from}");
            text = text.replace(from, to);
        }
        rtarm_config::parse_arm(&text, &path).unwrap()
    }

    /// τ of the formulation over `file`'s own φ_b at pseudo-random states,
    /// with its zeros folded and without: the largest relative difference.
    fn folding_error(file: &rtarm_config::ArmFile) -> f64 {
        let s = super::super::structure_any(&file.model).unwrap().unwrap();
        let set = BaseSet::of(file).unwrap();
        let gs = structure::gravity_slot(s.n);
        let index = s.param_index();
        let gravity: Vec<f64> = (0..3)
            .filter(|&j| index[gs + j].is_some())
            .map(|j| s.raw[gs + j])
            .collect();
        let b = set.len();
        let param = |p: u32| {
            let p = p as usize;
            if p < b { set.values[p] } else { gravity[p - b] }
        };
        let (general, g_general, _) = build(&s, &set, false);
        let (folded, g_folded, _) = build(&s, &set, true);
        let mut rng = rtarm_identify::rng::SplitMix64::new(7);
        let mut worst = 0.0_f64;
        for _ in 0..200 {
            let x: Vec<f64> = (0..3 * s.n).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let input = |k: Input| match k {
                Input::Theta(i) => x[i as usize],
                Input::ThetaD(i) => x[s.n + i as usize],
                Input::ThetaDD(i) => x[2 * s.n + i as usize],
                Input::GravityIfOn(p) => param(p),
                Input::Tau(_) => 0.0,
            };
            let a = g_general.evaluate(&general.rnea, &param, &input);
            let f = g_folded.evaluate(&folded.rnea, &param, &input);
            let scale = a.iter().map(|v| v.abs()).fold(1e-9, f64::max);
            for (a, f) in a.iter().zip(&f) {
                worst = worst.max((a - f).abs() / scale);
            }
        }
        worst
    }

    /// SYMORO+'s 160 multiplications and 113 additions for the RX-90 over
    /// base parameters count parameter values: on that geometry with
    /// symmetric links (23 base parameters 0) folded, the recursion needs
    /// no more and computes the same τ; over general φ_b it needs more.
    #[test]
    fn symoro_count_holds_on_the_rx90_with_symmetric_links() {
        let symmetric = puma560(true, true);
        let general = base_op_counts(&puma560(true, false)).unwrap().unwrap();
        let r = base_op_counts(&symmetric).unwrap().unwrap();
        println!(
            "rx90-like: {} base: {:?}, its {} file zeros folded {:?}",
            general.base_parameters, general.inverse_dynamics, general.file_zeros, general.with_file_zeros
        );
        println!(
            "rx90-like, symmetric links: {} of {} base parameters 0, folded {:?}",
            r.file_zeros, r.base_parameters, r.with_file_zeros
        );
        assert_eq!(general.base_parameters, 58);
        assert_eq!(r.inverse_dynamics, general.inverse_dynamics, "the same structure");
        assert!(r.file_zeros > general.file_zeros);
        let folded = r.with_file_zeros;
        assert!(
            folded.mul <= 160 && folded.add <= 113,
            "symmetric links folded: {folded:?} against SYMORO+'s 160 / 113"
        );
        assert!(general.inverse_dynamics.mul > 160 && general.inverse_dynamics.add > 113);
        let e = folding_error(&symmetric);
        assert!(e < 1e-13, "folding the zeros changed tau by {e:e}");
        let puma = base_op_counts(&puma560(false, true)).unwrap().unwrap();
        println!(
            "puma560, symmetric links: {} base parameters 0, folded {:?}",
            puma.file_zeros, puma.with_file_zeros
        );
    }

    /// The folded counts of `rtarm ops` are of code that computes the
    /// file's τ.
    #[test]
    fn folding_the_files_zeros_keeps_its_torque() {
        for stem in ["puma560", "cmu-ddarm2", "palletizer"] {
            let path = crate::workspace_root().join(format!("config/arms/{stem}.toml"));
            let file = rtarm_config::load_arm(&path).unwrap();
            let e = folding_error(&file);
            assert!(e < 1e-13, "{stem}: folding the zeros changed tau by {e:e}");
        }
    }
}
