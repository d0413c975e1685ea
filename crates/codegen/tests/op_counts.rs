//! Operation counts (issue 3): the generic count comes from a restatement
//! of the generic code that must compute what it computes; the customized
//! count must be what the committed code does; the CMU DD Arm II structure
//! must reach the paper's 56 % reduction against Luh–Walker–Paul.

mod common;

use common::{SplitMix64, random_state, relative_error};
use rtarm_codegen::{OpCount, Structure, generic, module_name, op_counts_any, shipped_arms, workspace_root};
use rtarm_config::AnyArm;
use rtarm_core::model::ArmModel;
use rtarm_core::{Dynamics, JointVector};

fn mirror_matches<const N: usize>(name: &str, model: &ArmModel<N>) {
    let s = Structure::of(model).unwrap();
    let arm = s.numeric();
    let mut rng = SplitMix64::new(3);
    for _ in 0..500 {
        let [q, qd, qdd] = random_state(model, &mut rng);
        let mirror = generic::arm_inverse_dynamics(&s, &arm, &q, &qd, &qdd, true, true);
        let core = model.inverse_dynamics(
            &JointVector::from(q),
            &JointVector::from(qd),
            &JointVector::from(qdd),
        );
        let e = relative_error(&mirror, core.as_slice());
        assert!(
            e < 1e-13,
            "{name}: counted restatement differs from the generic code by {e:e}"
        );
    }
}

#[test]
fn the_counted_generic_recursion_is_the_generic_code() {
    for arm in shipped_arms(&workspace_root()).unwrap() {
        let name = arm.relative.as_str();
        match &arm.file.model {
            AnyArm::Serial1(m) => mirror_matches(name, m),
            AnyArm::Serial2(m) => mirror_matches(name, m),
            AnyArm::Serial3(m) => mirror_matches(name, m),
            AnyArm::Serial4(m) => mirror_matches(name, m),
            AnyArm::Serial5(m) => mirror_matches(name, m),
            AnyArm::Serial6(m) => mirror_matches(name, m),
            AnyArm::Serial7(m) => mirror_matches(name, m),
            AnyArm::Delta(_) => {}
        }
    }
}

/// Operations written in the body of `fn <name>(` of generated code.
fn count_in_source(source: &str, name: &str) -> OpCount {
    let start = source
        .find(&format!("    fn {name}("))
        .unwrap_or_else(|| panic!("no fn {name}"));
    let body = &source[start..];
    let end = body.find("\n    }\n").unwrap();
    let body = &body[..end];
    let n = |pat: &str| body.matches(pat).count() as u64;
    OpCount {
        mul: n(" * "),
        add: n(" + ") + n(" - "),
        div: n(" / "),
        neg: body.lines().filter(|l| l.contains(" = -")).count() as u64,
        trig: n("libm::sincos(") + n("libm::sin(") + n("libm::cos("),
        sqrt: n("libm::sqrt("),
    }
}

#[test]
fn customized_counts_are_those_of_the_committed_code() {
    let root = workspace_root();
    for arm in shipped_arms(&root).unwrap() {
        let Some(report) = op_counts_any(&arm.file.model) else {
            continue;
        };
        let report = report.unwrap();
        let path = root.join(format!(
            "crates/core/src/customized/{}.rs",
            module_name(&arm.stem)
        ));
        let source = std::fs::read_to_string(&path).unwrap();
        let f = &report.customized_functions;
        for (name, counted) in [
            ("rnea", f.inverse_dynamics),
            ("mass_matrix", f.mass_matrix),
            ("bias", f.bias),
            ("gravity", f.gravity),
            ("forward_dynamics", f.forward_dynamics),
        ] {
            assert_eq!(
                count_in_source(&source, name),
                counted,
                "{}: fn {name}",
                arm.relative
            );
        }
        assert_eq!(report.customized, f.inverse_dynamics);
    }
}

#[test]
fn luh_walker_paul_counts() {
    assert_eq!(rtarm_codegen::luh_walker_paul(6), (852, 738));
    assert_eq!(rtarm_codegen::luh_walker_paul(3), (402, 345));
}

fn report(stem: &str) -> rtarm_codegen::OpReport {
    let root = workspace_root();
    let arm = rtarm_config::load_arm(&root.join(format!("config/arms/{stem}.toml"))).unwrap();
    let r = op_counts_any(&arm.model).unwrap().unwrap();
    println!("{stem}: {}", serde_json::to_string(&r).unwrap());
    r
}

#[test]
fn cmu_dd_arm_ii_reaches_the_papers_56_percent() {
    let r = report("cmu-ddarm2");
    let red = r.reduction_vs_luh_walker_paul;
    assert!(
        red.mul >= 56.0 && red.add >= 56.0,
        "reduction against Luh–Walker–Paul: {red:?}"
    );
    assert!(
        r.reduction_vs_generic.total >= 56.0,
        "reduction against the generic code: {:?}",
        r.reduction_vs_generic
    );
    assert!(
        r.customized.trig < r.generic.trig,
        "sine and cosine shared per joint"
    );
}

#[test]
fn puma_560_is_reported_and_reduced() {
    let r = report("puma560");
    assert_eq!(r.dof, 6);
    assert!(r.customized.mul < r.generic.mul && r.customized.add < r.generic.add);
    assert!(r.reduction_vs_luh_walker_paul.total > 0.0);
}

/// The base-parameter code (issue 12): its counts are those of the
/// committed code; over general base parameters it needs fewer operations
/// than the generic RNEA, and with the file's zero base parameters folded
/// (the comparison with the standard code, which folds the file's zeros)
/// fewer than the standard-parameter customized code.
#[test]
fn base_parameter_code_counts() {
    let root = workspace_root();
    for stem in ["puma560", "cmu-ddarm2", "palletizer"] {
        let file = rtarm_config::load_arm(&root.join(format!("config/arms/{stem}.toml"))).unwrap();
        let b = rtarm_codegen::base_op_counts(&file).unwrap().unwrap();
        let s = op_counts_any(&file.model).unwrap().unwrap();
        println!(
            "{stem}: {} base ({} friction): {:?} + friction {:?}; {} zero in the file: {:?}; standard {:?}; generic {:?}",
            b.base_parameters,
            b.friction_parameters,
            b.inverse_dynamics,
            b.friction,
            b.file_zeros,
            b.with_file_zeros,
            s.customized,
            s.generic
        );
        let path = root.join(format!(
            "crates/core/src/customized/{}.rs",
            rtarm_codegen::base_module_name(stem)
        ));
        let source = std::fs::read_to_string(&path).unwrap();
        let f = &b.functions;
        for (name, counted) in [
            ("rnea", f.inverse_dynamics),
            ("mass_matrix", f.mass_matrix),
            ("bias", f.bias),
            ("gravity", f.gravity),
            ("forward_dynamics", f.forward_dynamics),
        ] {
            assert_eq!(count_in_source(&source, name), counted, "{stem} base: fn {name}");
        }
        assert!(
            b.inverse_dynamics.mul < s.generic.mul && b.inverse_dynamics.add < s.generic.add,
            "{stem}"
        );
        assert!(
            b.with_file_zeros.mul < s.customized.mul && b.with_file_zeros.add < s.customized.add,
            "{stem}: base code on the file's zeros {:?} against the standard code {:?}",
            b.with_file_zeros,
            s.customized
        );
    }
}
