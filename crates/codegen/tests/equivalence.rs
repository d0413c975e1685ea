//! Customized code against the generic RNEA/CRBA on every shipped arm:
//! 10 000 seeded random states each, relative error ≤ 1e-12 on τ, M, h, g
//! and forward-dynamics q̈ (issue 3).

mod common;

use common::{SplitMix64, random_state, relative_error};
use rtarm_config::AnyArm;
use rtarm_core::customized;
use rtarm_core::model::ArmModel;
use rtarm_core::{Dynamics, Implementation, JointVector, Terms};

const STATES: usize = 10_000;
const TOLERANCE: f64 = 1e-12;

#[derive(Default, Debug)]
struct Worst {
    tau: f64,
    terms: f64,
    mass: f64,
    bias: f64,
    gravity: f64,
    qdd: f64,
    energy: f64,
}

fn compare<const N: usize, C: Dynamics<N>>(
    name: &str,
    generic: &ArmModel<N>,
    custom: &C,
    seed: u64,
) -> Worst {
    assert_eq!(custom.implementation(), Implementation::Customized, "{name}");
    assert_eq!(generic.implementation(), Implementation::Generic);
    let mut rng = SplitMix64::new(seed);
    let mut w = Worst::default();
    for _ in 0..STATES {
        let [q, qd, qdd] = random_state(generic, &mut rng);
        let (q, qd, qdd) = (
            JointVector::<N>::from(q),
            JointVector::<N>::from(qd),
            JointVector::<N>::from(qdd),
        );
        let e = |a: &[f64], b: &[f64]| relative_error(a, b);
        w.tau = w.tau.max(e(
            custom.inverse_dynamics(&q, &qd, &qdd).as_slice(),
            generic.inverse_dynamics(&q, &qd, &qdd).as_slice(),
        ));
        for terms in [Terms::VELOCITY, Terms::GRAVITY, Terms::INERTIAL] {
            w.terms = w.terms.max(e(
                custom.inverse_dynamics_terms(&q, &qd, &qdd, terms).as_slice(),
                generic.inverse_dynamics_terms(&q, &qd, &qdd, terms).as_slice(),
            ));
        }
        w.mass = w.mass.max(e(
            custom.mass_matrix(&q).as_slice(),
            generic.mass_matrix(&q).as_slice(),
        ));
        w.bias = w.bias.max(e(
            custom.bias(&q, &qd).as_slice(),
            generic.bias(&q, &qd).as_slice(),
        ));
        w.gravity = w
            .gravity
            .max(e(custom.gravity(&q).as_slice(), generic.gravity(&q).as_slice()));
        let tau = generic.inverse_dynamics(&q, &qd, &qdd);
        let a = custom
            .forward_dynamics(&q, &qd, &tau)
            .expect("customized forward dynamics");
        let b = generic
            .forward_dynamics(&q, &qd, &tau)
            .expect("generic forward dynamics");
        w.qdd = w.qdd.max(e(a.as_slice(), b.as_slice()));
        // V crosses zero: measure it against Σ m |g| · 1 m instead of itself.
        let scale = generic.chain.links.iter().map(|l| l.mass).sum::<f64>() * generic.chain.gravity.norm();
        let dv = (custom.potential_energy(&q) - generic.potential_energy(&q)).abs();
        w.energy = w.energy.max(dv / scale.max(1e-300));
    }
    println!("{name}: {w:?}");
    for (what, v) in [
        ("tau", w.tau),
        ("terms", w.terms),
        ("M", w.mass),
        ("h", w.bias),
        ("g", w.gravity),
        ("qdd", w.qdd),
        ("V", w.energy),
    ] {
        assert!(
            v <= TOLERANCE,
            "{name}: relative error of {what} is {v:e} > {TOLERANCE:e}"
        );
    }
    w
}

fn check<const N: usize, C: Dynamics<N>>(name: &str, model: &ArmModel<N>, custom: Option<C>) {
    let custom = custom.unwrap_or_else(|| {
        panic!("{name}: no customized code matches; run `cargo run -p rtarm-codegen -- --write`")
    });
    compare(name, model, &custom, 0x5eed_0003);
}

#[test]
fn customized_equals_generic_on_every_shipped_arm() {
    let arms = rtarm_codegen::shipped_arms(&rtarm_codegen::workspace_root()).unwrap();
    assert!(arms.len() >= 3, "expected the shipped arms in config/arms/");
    for arm in &arms {
        let name = arm.relative.as_str();
        match &arm.file.model {
            AnyArm::Serial1(m) => check(name, m, customized::select1(m)),
            AnyArm::Serial2(m) => check(name, m, customized::select2(m)),
            AnyArm::Serial3(m) => check(name, m, customized::select3(m)),
            AnyArm::Serial4(m) => check(name, m, customized::select4(m)),
            AnyArm::Serial5(m) => check(name, m, customized::select5(m)),
            AnyArm::Serial6(m) => check(name, m, customized::select6(m)),
            AnyArm::Serial7(m) => check(name, m, customized::select7(m)),
            AnyArm::Delta(_) => {} // closed form, nothing to customize
        }
    }
}

fn puma() -> ArmModel<6> {
    let root = rtarm_codegen::workspace_root();
    match rtarm_config::load_arm(&root.join("config/arms/puma560.toml"))
        .unwrap()
        .model
    {
        AnyArm::Serial6(m) => m,
        _ => panic!("PUMA 560 has six joints"),
    }
}

#[test]
fn new_parameters_need_no_regeneration() {
    // Identification or a reload changes masses, COMs, inertias and lengths:
    // the same generated code still serves the arm and still equals the generic.
    let mut model = puma();
    let mut rng = SplitMix64::new(7);
    for link in model.chain.links.iter_mut() {
        link.mass *= rng.uniform(0.8, 1.2);
        for v in link.com.iter_mut().filter(|v| **v != 0.0) {
            *v *= rng.uniform(0.8, 1.2);
        }
        for d in 0..3 {
            link.inertia[(d, d)] *= rng.uniform(0.9, 1.1);
        }
    }
    model.chain.joints[2].origin.translation.x *= 1.1;
    model.actuators[3].rotor_inertia *= 2.0;
    let custom = customized::select6(&model).expect("same structure, new parameters");
    compare("puma560 (perturbed parameters)", &model, &custom, 11);
}

#[test]
fn a_different_structure_falls_back_to_generic() {
    let mut model = puma();
    // A COM entry that was a structural zero becomes non-zero: the
    // standard-parameter code no longer matches, the base-parameter code
    // of the same geometry serves it (tests/base.rs).
    model.chain.links[4].com.x = 0.01;
    assert!(customized::puma560::Puma560::from_model(&model).is_none());
    let served = customized::Selected::new(&model, customized::select6(&model));
    assert_eq!(served.implementation(), Implementation::CustomizedBase);

    let mut model = puma();
    // A twist that is no longer a multiple of π/2: no generated code.
    model.chain.joints[3].origin.rotation[(1, 2)] = 0.1;
    assert!(customized::select6(&model).is_none());
    let served = customized::Selected::new(&model, customized::select6(&model));
    assert!(!served.is_customized());
    assert_eq!(served.implementation(), Implementation::Generic);

    let model = puma();
    let served = customized::Selected::new(&model, customized::select6(&model));
    assert!(served.is_customized());
    assert_eq!(served.implementation().name(), "customized");
}

#[test]
fn forward_dynamics_refuses_a_mass_matrix_that_is_not_positive_definite() {
    // Parameters no physical arm has (negative masses and inertias): the
    // structure still matches, and both codes refuse to divide by M.
    let mut bad = puma();
    for link in bad.chain.links.iter_mut() {
        link.mass = -link.mass;
        link.inertia = -link.inertia;
    }
    for a in bad.actuators.iter_mut() {
        a.rotor_inertia = -a.rotor_inertia;
    }
    let custom = rtarm_core::customized::puma560::Puma560::from_model(&bad).expect("same structure");
    let q = JointVector::<6>::from([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    let zero = JointVector::zeros();
    let refused = Err(rtarm_core::DynamicsError::MassMatrixNotPositiveDefinite);
    assert_eq!(custom.forward_dynamics(&q, &zero, &zero), refused);
    assert_eq!(bad.forward_dynamics(&q, &zero, &zero), refused);
}
