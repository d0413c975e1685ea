//! Estimation from logs: exact on the model's own noise-free torques; close
//! on the simulated plant with its friction and sensor noise.

use rtarm_identify::SerialArm;
use rtarm_identify::classes::{BaseParameters, StackOptions, base_parameters};
use rtarm_identify::estimation::{EstimateOptions, estimate, read_log};
use rtarm_identify::excitation::{ExciteOptions, FourierTrajectory, excite};

fn cmu() -> (rtarm_config::ArmFile, SerialArm, BaseParameters) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/arms/cmu-ddarm2.toml");
    let file = rtarm_config::load_arm(&path).unwrap();
    let arm = SerialArm::from_file(&file).unwrap();
    let base = base_parameters(&arm, &StackOptions::default());
    (file, arm, base)
}

fn trajectory(arm: &SerialArm, base: &BaseParameters, seed: u64) -> FourierTrajectory {
    let o = ExciteOptions {
        harmonics: 4,
        candidates: 10,
        refinements: 40,
        seed,
        ..ExciteOptions::default()
    };
    excite(arm, base, &o, &mut |_| {}).trajectory
}

/// `rtarm simulate --csv` rows of the model's own torques along `tr`.
fn model_log(arm: &SerialArm, tr: &FourierTrajectory, dt: f64, duration: f64) -> String {
    let n = arm.joints();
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
        let tau = arm.torque(&arm.standard, &q, &qd, &qdd);
        s.push_str(&format!("1,{t:.6}"));
        for v in q.iter().chain(&q).chain(&tau) {
            s.push_str(&format!(",{v:.9e}"));
        }
        s.push('\n');
    }
    s
}

#[test]
fn noise_free_model_data_give_the_true_base_parameters() {
    let (_, arm, base) = cmu();
    let tr = trajectory(&arm, &base, 1);
    let log = read_log(&model_log(&arm, &tr, 1e-3, 20.0), arm.joints()).unwrap();
    let e = estimate(&arm, &base, &log, &EstimateOptions::default()).unwrap();
    let truth = base.regroup(&arm.standard);
    let scale = truth.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for (i, (got, want)) in e.values.iter().zip(&truth).enumerate() {
        let rel = (got - want).abs() / want.abs().max(1e-3 * scale);
        assert!(rel < 1e-6, "{}: {got} vs {want} ({rel:e})", base.name(i));
    }
    assert!(e.validation_relative < 1e-6, "{}", e.validation_relative);
    // The file is the model: its own parameters predict the torques to
    // the log's rounding (9 digits of torques up to 450 N·m).
    assert!(e.file_rms.iter().all(|f| *f < 1e-4), "{:?}", e.file_rms);
}

/// `min_speed` leaves out the slow samples of each joint, and what is
/// left still gives the true parameters on noise-free data.
#[test]
fn slow_samples_are_left_out_and_the_rest_still_identify() {
    let (_, arm, base) = cmu();
    let tr = trajectory(&arm, &base, 1);
    let log = read_log(&model_log(&arm, &tr, 1e-3, 20.0), arm.joints()).unwrap();
    let all = estimate(&arm, &base, &log, &EstimateOptions::default()).unwrap();
    let options = EstimateOptions {
        min_speed: 0.1,
        ..EstimateOptions::default()
    };
    let fast = estimate(&arm, &base, &log, &options).unwrap();
    // Samples counts rows / joints: fewer rows, fewer samples.
    assert!(
        fast.samples[0] < all.samples[0],
        "{:?} vs {:?}",
        fast.samples,
        all.samples
    );
    assert!(
        fast.samples[0] * 10 > all.samples[0] * 7,
        "most samples are faster than 0.1 rad/s"
    );
    let truth = base.regroup(&arm.standard);
    let scale = truth.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for (i, (got, want)) in fast.values.iter().zip(&truth).enumerate() {
        let rel = (got - want).abs() / want.abs().max(1e-3 * scale);
        assert!(rel < 1e-6, "{}: {got} vs {want} ({rel:e})", base.name(i));
    }
    // Faster than anything: nothing left to estimate from.
    let none = EstimateOptions {
        min_speed: 1e3,
        ..EstimateOptions::default()
    };
    assert!(estimate(&arm, &base, &log, &none).is_err());
}

#[test]
fn the_simulated_plant_with_friction_and_noise_gives_the_well_excited_parameters_within_5_percent() {
    let (file, arm, base) = cmu();
    let tr = trajectory(&arm, &base, 1);
    let path = std::env::temp_dir().join(format!("rtarm-ident-plant-{}.csv", std::process::id()));
    std::fs::write(&path, rtarm_identify::excitation::to_csv(&tr, 1e-3, 20.0)).unwrap();
    let request = rtarm_simulate::Request {
        scheme: "ct".into(),
        trajectory: format!("file:{}", path.display()),
        period: 1e-3,
        iterations: 1,
        seed: 7,
        record: true,
        ..rtarm_simulate::Request::default()
    };
    let sim = rtarm_simulate::simulate_file(&file, &request, &mut |_| {}).unwrap();
    let _ = std::fs::remove_file(&path);
    let rows = &sim.samples[0];
    assert!(rows.time.len() > 19_000, "the run stopped early");
    // What the 16-bit encoders report, not the true angle.
    let resolution = 2.0 * std::f64::consts::PI / 65536.0;
    let n = arm.joints();
    let segment = rtarm_identify::estimation::Segment {
        time: rows.time.clone(),
        q: (0..n)
            .map(|j| {
                rows.actual
                    .iter()
                    .map(|q| (q[j] / resolution).round() * resolution)
                    .collect()
            })
            .collect(),
        qd: None,
        torque: (0..n)
            .map(|j| rows.torque.iter().map(|t| t[j]).collect())
            .collect(),
    };
    let log = rtarm_identify::estimation::Log {
        format: "test",
        segments: vec![segment],
    };
    let e = estimate(&arm, &base, &log, &EstimateOptions::default()).unwrap();
    let truth = base.regroup(&arm.standard);
    let mut checked = 0;
    for (i, want) in truth.iter().copied().enumerate() {
        let (got, sd) = (e.values[i], e.std[i]);
        // Well excited: the estimate's own standard deviation is below 1 %.
        if sd < 0.01 * got.abs() {
            checked += 1;
            let rel = (got - want).abs() / want.abs();
            assert!(
                rel < 0.05,
                "{}: {got:.5} vs {want:.5} ({:.2} %, sd {sd:.2e})",
                base.name(i),
                100.0 * rel
            );
        }
    }
    assert!(
        checked >= base.len() / 2,
        "only {checked} of {} well excited",
        base.len()
    );
    for j in 0..n {
        assert!(
            e.validation_rms[j] <= 2.0 * e.noise[j],
            "joint {}: validation rms {:.3e} vs noise {:.3e}",
            j + 1,
            e.validation_rms[j],
            e.noise[j]
        );
    }
    // As good a prediction as the true parameters' (which the plant's
    // tanh friction and noise leave 1e-3 to 7e-2 N·m off): within 1.5×.
    for j in 0..n {
        assert!(
            e.file_rms[j] > 1e-4 && e.validation_rms[j] <= 1.5 * e.file_rms[j],
            "joint {}: validation rms {:.3e} vs the true parameters' {:.3e}",
            j + 1,
            e.validation_rms[j],
            e.file_rms[j]
        );
    }
    println!(
        "{checked} of {} well excited; validation relative error {:.3e}; noise {:?}; validation rms {:?}; \
         the true parameters' {:?}",
        base.len(),
        e.validation_relative,
        e.noise,
        e.validation_rms,
        e.file_rms
    );
}

#[test]
fn the_identified_file_loads_and_has_the_estimated_base_parameters() {
    let (file, arm, base) = cmu();
    let source = std::fs::read_to_string(&file.path).unwrap();
    // An estimate 3 % off the file's base parameters (friction signs kept).
    let truth = base.regroup(&arm.standard);
    let estimate: Vec<f64> = truth
        .iter()
        .enumerate()
        .map(|(i, v)| v * (1.0 + 0.03 * if i % 2 == 0 { 1.0 } else { -1.0 }))
        .collect();
    let written =
        rtarm_identify::model_file::identified_file(&source, &file, &arm, &base, &estimate, "test").unwrap();
    let loaded = rtarm_config::parse_arm(&written.text, std::path::Path::new("identified.toml"))
        .unwrap_or_else(|e| panic!("{e}\n{}", written.text));
    let again = SerialArm::from_file(&loaded).unwrap();
    assert!(written.notes.is_empty(), "{:?}", written.notes);
    let got = base.regroup(&again.standard);
    for (i, (g, e)) in got.iter().zip(&estimate).enumerate() {
        assert!(
            (g - e).abs() <= 1e-9 * (1.0 + e.abs()),
            "{}: {g} vs {e}",
            base.name(i)
        );
    }
    assert!(written.notes.is_empty(), "{:?}", written.notes);
}
