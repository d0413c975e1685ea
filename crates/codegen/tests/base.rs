//! Customized dynamics over base parameters (issue 12): the generated code
//! equals Y_b φ_b of the regressor and the generic RNEA (plus friction) of
//! the model whose parameters it was built from through K, at random
//! states, on every shipped serial arm; it serves the same geometry with
//! any inertial values (identified files) and refuses another geometry.

mod common;

use common::{SplitMix64, random_state, relative_error};
use rtarm_config::{AnyArm, ArmFile};
use rtarm_core::customized::{self, cmu_ddarm2_base, palletizer_base, puma560_base};
use rtarm_core::dynamics::regressor::{Regressor, parameter_count, standard_parameters};
use rtarm_core::model::ArmModel;
use rtarm_core::{Dynamics, Implementation, JointVector};

const STATES: usize = 2_000;
const TOLERANCE: f64 = 1e-10;

type Torque<'a, const N: usize> =
    &'a dyn Fn(&JointVector<N>, &JointVector<N>, &JointVector<N>) -> JointVector<N>;

/// Checks the base-parameter code `c` of `model` (its φ_b `base`, the
/// standard index of each base parameter `index`, τ with friction
/// `torque`) against the regressor and the generic code.
fn compare<const N: usize, C: Dynamics<N>>(
    name: &str,
    model: &ArmModel<N>,
    c: &C,
    torque: Torque<'_, N>,
    base: &[f64],
    index: &[usize],
    seed: u64,
) {
    assert_eq!(c.implementation(), Implementation::CustomizedBase, "{name}");
    let mut storage = vec![0.0; Regressor::<N>::storage_len()];
    let mut y = Regressor::<N>::new(&mut storage).unwrap();
    let mut rng = SplitMix64::new(seed);
    let (mut worst_yb, mut worst_rnea, mut worst_terms) = (0.0f64, 0.0f64, 0.0f64);
    let mut offsets = Vec::new();
    for _ in 0..STATES {
        let [q, qd, qdd] = random_state(model, &mut rng);
        let (q, qd, qdd) = (
            JointVector::<N>::from(q),
            JointVector::<N>::from(qd),
            JointVector::<N>::from(qdd),
        );
        let tau = torque(&q, &qd, &qdd);
        y.compute(model, &q, &qd, &qdd);
        let cols = parameter_count(N);
        let yb: Vec<f64> = (0..N)
            .map(|i| {
                index
                    .iter()
                    .zip(base)
                    .map(|(&k, b)| y.as_slice()[i * cols + k] * b)
                    .sum()
            })
            .collect();
        worst_yb = worst_yb.max(relative_error(tau.as_slice(), &yb));
        let rnea = model.inverse_dynamics(&q, &qd, &qdd) + model.friction(&qd);
        worst_rnea = worst_rnea.max(relative_error(tau.as_slice(), rnea.as_slice()));
        let e = |a: &[f64], b: &[f64]| relative_error(a, b);
        worst_terms = worst_terms
            .max(e(
                c.inverse_dynamics(&q, &qd, &qdd).as_slice(),
                model.inverse_dynamics(&q, &qd, &qdd).as_slice(),
            ))
            .max(e(c.mass_matrix(&q).as_slice(), model.mass_matrix(&q).as_slice()))
            .max(e(c.bias(&q, &qd).as_slice(), model.bias(&q, &qd).as_slice()))
            .max(e(c.gravity(&q).as_slice(), model.gravity(&q).as_slice()));
        let t = model.inverse_dynamics(&q, &qd, &qdd);
        let a = c.forward_dynamics(&q, &qd, &t).expect("forward dynamics");
        worst_terms = worst_terms.max(e(a.as_slice(), qdd.as_slice()));
        offsets.push(c.potential_energy(&q) - model.potential_energy(&q));
    }
    println!("{name}: Y_b φ_b {worst_yb:e}, RNEA + friction {worst_rnea:e}, M h g q̈ {worst_terms:e}");
    assert!(worst_yb < TOLERANCE, "{name}: τ against Y_b φ_b: {worst_yb:e}");
    assert!(
        worst_rnea < TOLERANCE,
        "{name}: τ against the RNEA: {worst_rnea:e}"
    );
    assert!(
        worst_terms < TOLERANCE,
        "{name}: terms against the generic: {worst_terms:e}"
    );
    // The potential energy differs by what the unidentifiable parameters
    // add: a constant.
    let scale = model.chain.links.iter().map(|l| l.mass).sum::<f64>() * model.chain.gravity.norm();
    let spread = offsets.iter().fold(0.0f64, |m, o| m.max((o - offsets[0]).abs()));
    assert!(
        spread < 1e-10 * scale.max(1.0),
        "{name}: V offset varies by {spread:e}"
    );
}

fn load(stem: &str) -> ArmFile {
    let root = rtarm_codegen::workspace_root();
    rtarm_config::load_arm(&root.join(format!("config/arms/{stem}.toml"))).unwrap()
}

/// φ_b = K φ of `file` by the identification crate, and its base indices.
fn regrouped(file: &ArmFile, model_phi: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let arm = rtarm_identify::SerialArm::from_file(file).unwrap();
    let b = rtarm_identify::base_parameters(&arm, &rtarm_identify::StackOptions::default());
    (b.regroup(model_phi), b.base.clone())
}

fn phi<const N: usize>(model: &ArmModel<N>) -> Vec<f64> {
    let mut phi = vec![0.0; parameter_count(N)];
    standard_parameters(model, &mut phi).unwrap();
    phi
}

fn same(name: &str, a: &[f64], b: &[f64]) {
    let e = relative_error(a, b);
    assert!(e < 1e-12, "{name}: φ_b of the code and of K φ differ by {e:e}");
}

#[test]
fn base_code_equals_the_regressor_and_the_rnea_on_every_shipped_arm() {
    let file = load("puma560");
    let AnyArm::Serial6(m) = &file.model else { panic!() };
    let c = puma560_base::Puma560Base::from_model(m).expect("its own geometry");
    let (k_phi, index) = regrouped(&file, &phi(m));
    assert_eq!(index, puma560_base::BASE.to_vec());
    same("puma560", &c.base_parameters(), &k_phi);
    compare(
        "puma560",
        m,
        &c,
        &|q, qd, qdd| c.torque(q, qd, qdd),
        &k_phi,
        &index,
        1,
    );

    let file = load("cmu-ddarm2");
    let AnyArm::Serial6(m) = &file.model else { panic!() };
    let c = cmu_ddarm2_base::CmuDdarm2Base::from_model(m).expect("its own geometry");
    let (k_phi, index) = regrouped(&file, &phi(m));
    assert_eq!(index, cmu_ddarm2_base::BASE.to_vec());
    same("cmu-ddarm2", &c.base_parameters(), &k_phi);
    compare(
        "cmu-ddarm2",
        m,
        &c,
        &|q, qd, qdd| c.torque(q, qd, qdd),
        &k_phi,
        &index,
        2,
    );

    let file = load("palletizer");
    let AnyArm::Serial3(m) = &file.model else { panic!() };
    let c = palletizer_base::PalletizerBase::from_model(m).expect("its own geometry");
    let (k_phi, index) = regrouped(&file, &phi(m));
    assert_eq!(index, palletizer_base::BASE.to_vec());
    same("palletizer", &c.base_parameters(), &k_phi);
    compare(
        "palletizer",
        m,
        &c,
        &|q, qd, qdd| c.torque(q, qd, qdd),
        &k_phi,
        &index,
        3,
    );
}

/// The PUMA 560 with every inertial value changed, products of inertia and
/// centre-of-mass offsets that the file has as zeros included (what an
/// identified file looks like).
fn identified_like_puma(seed: u64) -> (ArmFile, ArmModel<6>) {
    let file = load("puma560");
    let AnyArm::Serial6(mut m) = file.model.clone() else {
        panic!()
    };
    let mut rng = SplitMix64::new(seed);
    for link in m.chain.links.iter_mut() {
        link.mass *= rng.uniform(0.8, 1.2);
        for v in link.com.iter_mut() {
            *v += rng.uniform(-0.02, 0.02);
        }
        let d = link.inertia.diagonal().min() * 0.1;
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            let v = rng.uniform(-d, d);
            link.inertia[(a, b)] = v;
            link.inertia[(b, a)] = v;
        }
    }
    for a in m.actuators.iter_mut() {
        a.rotor_inertia *= rng.uniform(0.5, 1.5);
        a.viscous *= rng.uniform(0.5, 1.5);
    }
    (file, m)
}

#[test]
fn identified_values_keep_customized_dynamics() {
    for seed in [5, 6, 7] {
        let (file, m) = identified_like_puma(seed);
        let served = customized::Selected::new(&m, customized::select6(&m));
        assert!(
            served.is_customized(),
            "an identified PUMA 560 keeps generated code"
        );
        assert_eq!(served.implementation(), Implementation::CustomizedBase);
        let c = puma560_base::Puma560Base::from_model(&m).unwrap();
        let (k_phi, index) = regrouped(&file, &phi(&m));
        same("identified-like puma560", &c.base_parameters(), &k_phi);
        compare(
            "identified-like puma560",
            &m,
            &c,
            &|q, qd, qdd| c.torque(q, qd, qdd),
            &k_phi,
            &index,
            seed,
        );
        // From φ_b directly (the estimates of `rtarm identify`).
        let mut base = [0.0; puma560_base::Puma560Base::BASE_PARAMETERS];
        base.copy_from_slice(&k_phi);
        let direct = puma560_base::Puma560Base::from_base(&m, &base).unwrap();
        let q = JointVector::<6>::from([0.1, -0.4, 0.3, 1.0, -0.5, 0.2]);
        let (qd, qdd) = (q * 2.0, q * -3.0);
        let e = relative_error(
            direct.torque(&q, &qd, &qdd).as_slice(),
            c.torque(&q, &qd, &qdd).as_slice(),
        );
        assert!(e < 1e-12);
    }
}

#[test]
fn the_shipped_file_keeps_the_standard_code_and_another_geometry_has_no_base_code() {
    let file = load("puma560");
    let AnyArm::Serial6(m) = file.model.clone() else {
        panic!()
    };
    let served = customized::Selected::new(&m, customized::select6(&m));
    assert_eq!(served.implementation(), Implementation::Customized);
    // K depends on the lengths: another a₂ is another base-parameter code.
    let mut other = m;
    other.chain.joints[2].origin.translation.x *= 1.1;
    assert!(puma560_base::Puma560Base::from_model(&other).is_none());
    // A non-finite base parameter is refused.
    let mut base = puma560_base::Puma560Base::from_model(&m)
        .unwrap()
        .base_parameters();
    base[3] = f64::NAN;
    assert!(puma560_base::Puma560Base::from_base(&m, &base).is_none());
}
