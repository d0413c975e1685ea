//! Physically consistent estimation (`--physical`) and prediction against
//! the true torque noise on a separate log (issue 12).
//!
//! The data: the model's own torques along an excitation, plus Gaussian
//! torque noise of a known level, so the truth and the noise are known.

use rtarm_core::dynamics::regressor::{LINK_PARAMETERS, PARAMETERS_PER_JOINT, Parameter, ParameterKind};
use rtarm_identify::SerialArm;
use rtarm_identify::classes::{BaseParameters, StackOptions, base_parameters};
use rtarm_identify::estimation::{EstimateOptions, estimate, read_log, validate, zero_phase_low_pass};
use rtarm_identify::excitation::{ExciteOptions, FourierTrajectory, excite};
use rtarm_identify::physical::is_physical;
use rtarm_identify::rng::SplitMix64;

fn load_file(stem: &str) -> (rtarm_config::ArmFile, SerialArm, BaseParameters) {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/arms/{stem}.toml"));
    let file = rtarm_config::load_arm(&path).unwrap();
    let arm = SerialArm::from_file(&file).unwrap();
    let base = base_parameters(&arm, &StackOptions::default());
    (file, arm, base)
}

fn load(stem: &str) -> (SerialArm, BaseParameters) {
    let (_, arm, base) = load_file(stem);
    (arm, base)
}

fn trajectory(arm: &SerialArm, base: &BaseParameters, seed: u64) -> FourierTrajectory {
    let o = ExciteOptions {
        harmonics: 3,
        candidates: 5,
        refinements: 10,
        seed,
        ..ExciteOptions::default()
    };
    excite(arm, base, &o, &mut |_| {}).trajectory
}

/// Standard normal by Box–Muller.
fn gauss(rng: &mut SplitMix64) -> f64 {
    let u = rng.uniform(f64::MIN_POSITIVE, 1.0);
    let v = rng.uniform(0.0, 1.0);
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// `rtarm simulate --csv` rows of the model's torques along `tr` plus
/// noise `sigma[j]`; also the noise itself, per joint.
fn noisy_log(
    arm: &SerialArm,
    tr: &FourierTrajectory,
    duration: f64,
    sigma: &[f64],
    seed: u64,
) -> (String, Vec<Vec<f64>>) {
    let (n, dt) = (arm.joints(), 1e-3);
    let mut rng = SplitMix64::new(seed);
    let mut noise = vec![Vec::new(); n];
    let mut s = String::from("iteration,t");
    for prefix in ["q_d", "q", "tau"] {
        for j in 1..=n {
            s.push_str(&format!(",{prefix}{j}"));
        }
    }
    s.push('\n');
    for k in 0..=((duration / dt).round() as usize) {
        let t = k as f64 * dt;
        let [q, qd, qdd] = tr.sample(t);
        let mut tau = arm.torque(&arm.standard, &q, &qd, &qdd);
        for j in 0..n {
            let e = sigma[j] * gauss(&mut rng);
            noise[j].push(e);
            tau[j] += e;
        }
        s.push_str(&format!("1,{t:.6}"));
        for v in q.iter().chain(&q).chain(&tau) {
            s.push_str(&format!(",{v:.12e}"));
        }
        s.push('\n');
    }
    (s, noise)
}

fn index(joint: usize, kind: ParameterKind) -> usize {
    Parameter {
        joint: joint - 1,
        kind,
    }
    .index()
}

#[test]
fn physical_estimates_keep_every_link_physical_where_least_squares_does_not() {
    // The PUMA 560's last link: ZZ6 = 4e-5 kg·m² is a base parameter alone
    // and the inertia of any body about an axis is ≥ 0. With torque noise
    // its least-squares estimate can come out negative: no physical link has it.
    let (file, arm, base) = load_file("puma560");
    let zz6 = base
        .base
        .iter()
        .position(|&c| c == index(6, ParameterKind::InertiaZZ))
        .unwrap();
    let sigma = [0.5, 0.5, 0.2, 0.05, 0.05, 0.05];
    let tr = trajectory(&arm, &base, 2);
    let mut found = None;
    for seed in 1..=12 {
        let (text, _) = noisy_log(&arm, &tr, 10.0, &sigma, seed);
        let log = read_log(&text, arm.joints()).unwrap();
        let plain = estimate(&arm, &base, &log, &EstimateOptions::default()).unwrap();
        if plain.values[zz6] < 0.0 {
            found = Some((log, plain));
            break;
        }
    }
    let (log, plain) = found.expect("a noise seed where least squares gives ZZ6 < 0");
    let options = EstimateOptions {
        physical: true,
        ..EstimateOptions::default()
    };
    let phys = estimate(&arm, &base, &log, &options).unwrap();
    let p = phys.physical.as_ref().unwrap();
    for j in 0..arm.joints() {
        let o = j * PARAMETERS_PER_JOINT;
        assert!(
            is_physical(&p.standard[o..o + LINK_PARAMETERS]),
            "link {} not physical",
            j + 1
        );
    }
    assert!(phys.values[zz6] > 0.0, "ZZ6 {}", phys.values[zz6]);
    let increase = p.residual[1] / p.residual[0] - 1.0;
    println!(
        "ZZ6: least squares {:.3e}, physical {:.3e} (true 4e-5); weighted residual +{:.3e} relative; validation {:.4e} -> {:.4e}; {} Newton steps; margins {:?}",
        plain.values[zz6],
        phys.values[zz6],
        increase,
        plain.validation_relative,
        phys.validation_relative,
        p.steps,
        p.margin
    );
    assert!(
        increase >= -1e-9,
        "the constrained fit cannot fit better: {increase:e}"
    );
    assert!(increase < 0.05, "residual increase {increase:e}");
    assert!(phys.validation_relative < 1.05 * plain.validation_relative);

    // Its arm file loads, has these base parameters, and is served by the
    // generated code over base parameters (its products of inertia are not
    // the source file's zeros).
    let source = std::fs::read_to_string(&file.path).unwrap();
    let written =
        rtarm_identify::model_file::identified_file_from_standard(&source, &file, &arm, &p.standard, "test")
            .unwrap();
    assert!(written.notes.is_empty(), "{:?}", written.notes);
    let loaded = rtarm_config::parse_arm(&written.text, std::path::Path::new("identified.toml"))
        .unwrap_or_else(|e| panic!("{e}\n{}", written.text));
    assert_eq!(
        loaded.model.implementation(),
        rtarm_core::Implementation::CustomizedBase
    );
    let again = base.regroup(&SerialArm::from_file(&loaded).unwrap().standard);
    for (i, (g, e)) in again.iter().zip(&phys.values).enumerate() {
        assert!(
            (g - e).abs() <= 1e-9 * (1.0 + e.abs()),
            "{}: {g} vs {e}",
            base.name(i)
        );
    }
}

#[test]
fn prediction_error_on_a_separate_log_is_the_true_torque_noise() {
    // Estimated on one excitation, validated on another: the prediction
    // error is the noise actually added to the validation log (through the
    // same zero-phase filter), not the estimation residual.
    let (arm, base) = load("cmu-ddarm2");
    let sigma = [0.2, 0.2, 0.05, 0.02, 0.01, 0.01];
    let (text, _) = noisy_log(&arm, &trajectory(&arm, &base, 1), 20.0, &sigma, 11);
    let options = EstimateOptions {
        validation: 0.0,
        ..EstimateOptions::default()
    };
    let e = estimate(&arm, &base, &read_log(&text, arm.joints()).unwrap(), &options).unwrap();
    let (text, noise) = noisy_log(&arm, &trajectory(&arm, &base, 3), 10.0, &sigma, 12);
    let (relative, rms) = validate(
        &arm,
        &base,
        &read_log(&text, arm.joints()).unwrap(),
        &e.values,
        &options,
    )
    .unwrap();
    // The true noise as the estimator sees it: filtered, away from the ends.
    let trim = 1602;
    for j in 0..arm.joints() {
        let f = zero_phase_low_pass(&noise[j], 1e-3, options.cutoff);
        let inner = &f[trim..f.len() - trim];
        let truth = (inner.iter().map(|v| v * v).sum::<f64>() / inner.len() as f64).sqrt();
        println!(
            "joint {}: prediction rms {:.3e}, filtered true noise {truth:.3e}",
            j + 1,
            rms[j]
        );
        // Issue 12's criterion (within 2× the noise) against the noise
        // really added; below it only by the estimate's own chance fit.
        assert!(
            rms[j] > 0.9 * truth && rms[j] < 2.0 * truth,
            "joint {}: prediction rms {:.3e} vs true noise {truth:.3e}",
            j + 1,
            rms[j]
        );
    }
    assert!(relative.is_finite() && relative < 0.05, "{relative}");
}
