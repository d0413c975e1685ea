//! Parameter classes and base parameters of the shipped serial arms,
//! checked against a direct rank test, fresh states, Khalil's regrouping
//! rules and the literature's counts.

use rtarm_core::dynamics::regressor::{Parameter, ParameterKind as K};
use rtarm_identify::SerialArm;
use rtarm_identify::classes::{
    BaseParameters, ParameterClass, StackOptions, base_parameters, random_states, stack, svd_rank,
};

fn arm(name: &str) -> SerialArm {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/arms")
        .join(name);
    let file = rtarm_config::load_arm(&path).unwrap();
    SerialArm::from_file(&file).unwrap()
}

const SERIAL: [&str; 3] = ["puma560.toml", "cmu-ddarm2.toml", "palletizer.toml"];

fn index(joint: usize, kind: K) -> usize {
    Parameter {
        joint: joint - 1,
        kind,
    }
    .index()
}

/// The base parameter that `standard` (1-based joint) represents.
fn row_of(b: &BaseParameters, joint: usize, kind: K) -> usize {
    let c = index(joint, kind);
    b.base
        .iter()
        .position(|&x| x == c)
        .unwrap_or_else(|| panic!("{} is not a base parameter", Parameter::at(c)))
}

/// Base parameters represented by a parameter of `kinds`.
fn count(b: &BaseParameters, pred: impl Fn(Parameter) -> bool) -> usize {
    b.base.iter().filter(|&&c| pred(Parameter::at(c))).count()
}

#[test]
fn the_rank_equals_the_svd_rank_test_and_a_wide_numerical_gap() {
    for name in SERIAL {
        let a = arm(name);
        let options = StackOptions::default();
        let b = base_parameters(&a, &options);
        let w = stack(&a, &random_states(&a, &options));
        assert_eq!(b.len(), svd_rank(&w, 1e-9), "{name}");
        // Kept columns stand far above rounding, dropped ones at rounding.
        assert!(
            b.smallest_kept > 1e-4,
            "{name}: smallest kept residual {}",
            b.smallest_kept
        );
        assert!(
            b.largest_dropped < 1e-12,
            "{name}: largest dropped residual {}",
            b.largest_dropped
        );
    }
}

#[test]
fn the_regrouping_reproduces_the_regressor_at_fresh_states() {
    for name in SERIAL {
        let a = arm(name);
        let b = base_parameters(&a, &StackOptions::default());
        let fresh = StackOptions { states: 40, seed: 99 };
        let w = stack(&a, &random_states(&a, &fresh));
        let wb = b.select(&w);
        let err = (&w - &wb * &b.regrouping).abs().max();
        assert!(err < 1e-9 * w.abs().max(), "{name}: |W − W_b K| = {err:e}");
        // Unidentifiable columns vanish everywhere.
        for c in b.of_class(ParameterClass::Unidentifiable) {
            let moved = w.column(c).abs().max();
            assert!(
                moved < 1e-12 * w.abs().max(),
                "{name}: {} moves a torque ({moved:e})",
                Parameter::at(c)
            );
        }
        // The torques of the file's φ are the base regressor times K φ.
        let phi = nalgebra::DVector::from_column_slice(&a.standard);
        let phib = nalgebra::DVector::from_vec(b.regroup(&a.standard));
        let tau = &w * &phi;
        assert!((&tau - &wb * &phib).norm() < 1e-9 * tau.norm(), "{name}");
    }
}

#[test]
fn puma560_has_the_literature_count_of_base_parameters() {
    let b = base_parameters(&arm("puma560.toml"), &StackOptions::default());
    // A 6R arm with a vertical first axis: 7n − 6 = 36 rigid-body base
    // parameters (Mayeda, Yoshida & Osuka 1990: 7n − 4β₁ − 2β₂; Gautier &
    // Khalil 1990 for the PUMA), plus the rotor inertias that do not fold
    // into ZZR1 and ZZR2 (IA3..IA6; Khalil & Dombre's RX-90, 40 with IA),
    // plus the three friction parameters per joint.
    assert_eq!(count(&b, |p| p.kind.is_inertial()), 36);
    assert_eq!(count(&b, |p| p.kind == K::RotorInertia), 4);
    assert_eq!(count(&b, |p| p.kind.is_friction()), 18);
    assert_eq!(b.len(), 58);
}

#[test]
fn puma560_regroups_by_khalils_rules() {
    let file = rtarm_config::load_arm(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/arms/puma560.toml"),
    )
    .unwrap();
    let b = base_parameters(&SerialArm::from_file(&file).unwrap(), &StackOptions::default());
    let k = |row: usize, joint: usize, kind: K| b.regrouping[(row, index(joint, kind))];
    // Revolute joint 3 parallel to 2 at distance a₂ (standard DH a of the
    // shoulder row): XXR2 = XX2 − YY2 − a₂² ΣM, MXR2 = MX2 + a₂ ΣM,
    // ZZR2 = ZZ2 + IA2 + a₂² ΣM (Khalil & Dombre 2002 §14.5.2).
    let a2: f64 = 0.4318;
    let (xx2, mx2, zz2, zz1) = (
        row_of(&b, 2, K::InertiaXX),
        row_of(&b, 2, K::FirstMomentX),
        row_of(&b, 2, K::InertiaZZ),
        row_of(&b, 1, K::InertiaZZ),
    );
    for j in 3..=6 {
        assert!((k(xx2, j, K::Mass) + a2 * a2).abs() < 1e-9);
        assert!((k(mx2, j, K::Mass) - a2).abs() < 1e-9);
        assert!((k(zz2, j, K::Mass) - a2 * a2).abs() < 1e-9);
    }
    assert!((k(xx2, 2, K::InertiaYY) + 1.0).abs() < 1e-9);
    assert!((k(zz2, 2, K::RotorInertia) - 1.0).abs() < 1e-9);
    assert!((k(zz1, 1, K::RotorInertia) - 1.0).abs() < 1e-9);
    assert!((k(zz1, 2, K::InertiaYY) - 1.0).abs() < 1e-9);
    // Link 1 turns about the vertical only: ZZR1 is all that is left of it;
    // link 2's origin is fixed on axis 1: its mass does nothing.
    for kind in [
        K::Mass,
        K::FirstMomentX,
        K::FirstMomentY,
        K::InertiaXX,
        K::InertiaXY,
        K::InertiaYZ,
    ] {
        assert_eq!(b.classes[index(1, kind)], ParameterClass::Unidentifiable);
    }
    assert_eq!(b.classes[index(2, K::Mass)], ParameterClass::Unidentifiable);
    // Friction is identifiable alone on every joint.
    for j in 1..=6 {
        assert_eq!(b.classes[index(j, K::Viscous)], ParameterClass::Identifiable);
    }
}

#[test]
fn cmu_positioning_links_match_seed_003_listing() {
    let b = base_parameters(&arm("cmu-ddarm2.toml"), &StackOptions::default());
    // Link 3 (eq. 3): of its 8 parameters in the torque of joint 3, seven
    // are identifiable; the two moments about the axes normal to joint 3
    // only as their difference.
    assert_eq!(count(&b, |p| p.joint == 2 && p.kind.is_inertial()), 7);
    let xx3 = row_of(&b, 3, K::InertiaXX);
    assert!((b.regrouping[(xx3, index(3, K::InertiaYY))] + 1.0).abs() < 1e-9);
    assert_eq!(b.classes[index(3, K::InertiaXX)], ParameterClass::Combined);
    assert_eq!(b.classes[index(3, K::InertiaYY)], ParameterClass::Combined);
    // Link 2 (eq. 4): one inertia element and two centre-of-mass elements.
    assert_eq!(count(&b, |p| p.joint == 1 && p.kind.is_inertial()), 3);
    for kind in [K::InertiaZZ, K::FirstMomentX, K::FirstMomentY] {
        assert!(b.base.contains(&index(2, kind)), "{kind:?}");
    }
    // Joints 1 and 2 are parallel and vertical: link 2 turns about z only,
    // its other inertias and its mass along z do nothing.
    for kind in [
        K::InertiaXX,
        K::InertiaXY,
        K::InertiaXZ,
        K::InertiaYY,
        K::InertiaYZ,
    ] {
        assert_eq!(b.classes[index(2, kind)], ParameterClass::Unidentifiable);
    }
    // Link 1 (eq. 5): one base parameter, ZZR1 (see docs/identification.md
    // on the paper's two).
    assert_eq!(count(&b, |p| p.joint == 0 && p.kind.is_inertial()), 1);
}
