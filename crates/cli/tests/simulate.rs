//! `rtarm simulate` and `rtarm experiments` as users and scripts call them.

use std::process::Command;

fn rtarm(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rtarm"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .output()
        .unwrap()
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

const PALLETIZER: [&str; 8] = [
    "simulate",
    "--arm",
    "config/arms/palletizer.toml",
    "--trajectory",
    "scurve:0.6,0.2,-0.2@1s",
    "--period",
    "10ms",
    "--json",
];

fn palletizer(extra: &[&str]) -> serde_json::Value {
    let mut args = PALLETIZER.to_vec();
    args.extend_from_slice(extra);
    let out = rtarm(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn json_reports_each_iteration_with_consistent_rmse() {
    let v = palletizer(&["--scheme", "passivity", "--iterations", "2"]);
    let its = v["iterations"].as_array().unwrap();
    assert_eq!(its.len(), 2);
    for it in its {
        let rmse = numbers(&it["rmse"]);
        let max = numbers(&it["max_error"]);
        assert_eq!((rmse.len(), max.len()), (3, 3));
        let system = it["rmse_system"].as_f64().unwrap();
        // Seed 000 eq. 5.2: the system RMSE is the sum of the joints'.
        assert!((system - rmse.iter().sum::<f64>()).abs() < 1e-12);
        for j in 0..3 {
            assert!(rmse[j] > 0.0 && rmse[j] <= max[j]);
        }
    }
    // The passivity-based law takes Table 5.2's K_P (V/rad) through k_t/R,
    // the same gains as the experiments (issue 8: it used to derive them).
    let source = v["gains"]["source"].as_str().unwrap();
    assert!(source.contains("[gains.passivity]"), "{source}");
    let kp = numbers(&v["gains"]["kp"]);
    assert!(
        (kp[0] - 334.813).abs() < 1e-3 && (kp[1] - 498.253).abs() < 1e-3,
        "{kp:?}"
    );
    // A scheme the file has no gains for derives them.
    let v = palletizer(&["--scheme", "pdff"]);
    let source = v["gains"]["source"].as_str().unwrap();
    assert!(source.contains("derived from the model"), "{source}");
}

#[test]
fn file_gains_are_used_and_said() {
    let v = palletizer(&["--scheme", "pid"]);
    let source = v["gains"]["source"].as_str().unwrap();
    assert!(source.contains("[gains.pid]"), "{source}");
    // Table 5.2's K_P of motor 1 (222.7 V/rad) times k_t/R = 3.3785/2.2472.
    let kp = numbers(&v["gains"]["kp"]);
    assert!((kp[0] - 222.7 * 3.3785 / 2.2472).abs() < 1e-9);
}

#[test]
fn model_based_beats_feedback_alone_on_the_palletizer() {
    let rmse = |scheme: &str| {
        palletizer(&["--scheme", scheme])["iterations"][0]["rmse_system"]
            .as_f64()
            .unwrap()
    };
    let (passivity, pid, ff) = (rmse("passivity"), rmse("pid"), rmse("ff"));
    assert!(passivity < pid && pid < ff, "{passivity} {pid} {ff}");
}

#[test]
fn ilc_lowers_the_error_over_iterations_and_reports_convergence() {
    // The designed filter (the default, issue 13) takes Φ = 0.25 K_p with
    // this lead: 0.28x in 6 iterations (Φ = K_p, design off, was faster
    // and diverged later).
    let v = palletizer(&[
        "--scheme",
        "passivity",
        "--iterations",
        "6",
        "--ilc",
        "p-type",
        "--ilc-lead",
        "10",
    ]);
    let its = v["iterations"].as_array().unwrap();
    let first = its[0]["rmse_system"].as_f64().unwrap();
    let last = its[5]["rmse_system"].as_f64().unwrap();
    assert!(last < 0.35 * first, "{first} → {last}");
    assert!(v["ilc"]["design"].as_str().unwrap().contains("sup|Q(1 - L P)|"));
    assert_eq!(its[1]["guard"], "best");
    assert_eq!(its[0]["convergence"], "first");
    assert_eq!(v["ilc"]["lead"], 10);
}

#[test]
fn csv_has_one_row_per_sample() {
    let path = std::env::temp_dir().join(format!("rtarm-simulate-{}.csv", std::process::id()));
    let p = path.to_str().unwrap();
    let v = palletizer(&["--scheme", "pid", "--csv", p]);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "iteration,t,q_d1,q_d2,q_d3,q1,q2,q3,tau1,tau2,tau3"
    );
    let samples = v["iterations"][0]["samples"].as_u64().unwrap() as usize;
    assert_eq!(lines.count(), samples);
}

#[test]
fn table_is_the_default_output() {
    let out = rtarm(
        &PALLETIZER[..7]
            .iter()
            .copied()
            .chain(["--scheme", "pd"])
            .collect::<Vec<_>>(),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("system") && text.contains("rmse j1") && text.contains("max j3"),
        "{text}"
    );
    assert!(
        text.contains("joints: j1 waist, j2 upper-arm, j3 forearm"),
        "{text}"
    );
}

#[test]
fn bad_names_list_the_valid_ones() {
    let out = rtarm(&[
        "simulate",
        "--arm",
        "config/arms/palletizer.toml",
        "--scheme",
        "lqr",
        "--trajectory",
        "t1",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("ijc, ct, rct, fed, rfed, ff, pid, passivity, pdff, pd"),
        "{err}"
    );

    let out = rtarm(&[
        "simulate",
        "--arm",
        "config/arms/palletizer.toml",
        "--scheme",
        "ct",
        "--trajectory",
        "circle",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("t1, t2, scurve, quintic, semi-ellipse"));

    let out = rtarm(&[
        "simulate",
        "--arm",
        "config/arms/palletizer.toml",
        "--scheme",
        "ct",
        "--trajectory",
        "semi-ellipse",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("Delta") && err.contains("serial arm"), "{err}");

    let out = rtarm(&[
        "simulate",
        "--arm",
        "config/arms/palletizer.toml",
        "--scheme",
        "ct",
        "--trajectory",
        "t1",
        "--period",
        "fast",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn help_documents_the_trajectory_syntax() {
    let out = rtarm(&["simulate", "--help"]);
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "scurve:D1",
        "semi-ellipse",
        "t1[:AMP[@DUR]]",
        "--ilc p-type",
        "Examples:",
    ] {
        assert!(text.contains(needle), "{needle} missing from --help");
    }
}

#[test]
fn delta_runs_the_semi_ellipse_with_pd_type_ilc() {
    let out = rtarm(&[
        "simulate",
        "--arm",
        "config/arms/delta-isir88.toml",
        "--scheme",
        "pd",
        "--trajectory",
        "semi-ellipse",
        "--iterations",
        "3",
        "--ilc",
        "pd-type",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let its = v["iterations"].as_array().unwrap();
    assert_eq!(its.len(), 3);
    assert!(its[2]["rmse_system"].as_f64().unwrap() < its[0]["rmse_system"].as_f64().unwrap());
    // The paper's motor-side K_p = 2.2 times G² = 144.
    assert!((numbers(&v["gains"]["kp"])[0] - 316.8).abs() < 1e-9);
}

#[test]
fn experiments_quick_writes_the_readme_and_plots() {
    let dir = std::env::temp_dir().join(format!("rtarm-experiments-{}", std::process::id()));
    let out = rtarm(&["experiments", "--quick", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for needle in [
        "## Orderings",
        "### Table 1",
        "### Table 2",
        "Φ × l sweep",
        "seed003_t1_joint2_error.png",
    ] {
        assert!(readme.contains(needle), "{needle} missing");
    }
    assert!(!readme.contains("**not reproduced**"), "{readme}");
    let pngs = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
        .count();
    assert!(pngs >= 6, "{pngs} plots");
    let png = std::fs::read(dir.join("seed001_rmse.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // Line plots are 800 × 450 (IHDR width and height).
    assert_eq!(&png[16..24], &[0, 0, 3, 32, 0, 0, 1, 194]);
    // The captions no longer describe colours: the plots have legends.
    assert!(!readme.contains("CT blue"), "{readme}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ilc_memory_survives_a_restart_and_refuses_another_trajectory() {
    let dir = std::env::temp_dir().join(format!("rtarm-ilc-memory-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let memory = dir.join("palletizer.ilc");
    let memory = memory.to_str().unwrap();
    let run = |iterations: &str, trajectory: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_rtarm"))
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
            .args([
                "simulate",
                "--arm",
                "config/arms/palletizer.toml",
                "--scheme",
                "passivity",
                "--trajectory",
                trajectory,
                "--period",
                "10ms",
                "--iterations",
                iterations,
                "--ilc",
                "p-type",
                "--ilc-memory",
                memory,
                "--json",
            ])
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let rmse = |json: &str| -> Vec<f64> {
        let v: serde_json::Value = serde_json::from_str(json).unwrap();
        v["iterations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|i| i["rmse_system"].as_f64().unwrap())
            .collect()
    };
    let spec = "scurve:0.5,0.3,-0.2@1s";
    let (code, first, err) = run("3", spec);
    assert_eq!(code, Some(0), "{err}");
    let learned = rmse(&first);
    assert!(std::path::Path::new(memory).exists());
    // A new process starts from what the first one learned, not from zero.
    let (code, second, err) = run("1", spec);
    assert_eq!(code, Some(0), "{err}");
    let resumed = rmse(&second)[0];
    assert!(
        resumed < 0.5 * learned[0],
        "resumed {resumed} vs fresh {}",
        learned[0]
    );
    // Memory learned on one trajectory is not applied to another.
    let (code, _, err) = run("1", "scurve:0.4,0.3,-0.2@1s");
    assert_eq!(code, Some(2));
    assert!(
        err.contains("--ilc-memory") && err.contains("learned on trajectory"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn gains_come_from_the_flags_by_the_documented_rule() {
    // --omega: derived at that bandwidth (ct: acceleration units, ω², 2ω).
    let v = palletizer(&["--scheme", "ct", "--omega", "30"]);
    assert_eq!(numbers(&v["gains"]["kp"]), [900.0; 3]);
    assert_eq!(numbers(&v["gains"]["kd"]), [60.0; 3]);
    let source = v["gains"]["source"].as_str().unwrap();
    assert!(
        source.contains("omega = 30.0") && source.contains("--omega"),
        "{source}"
    );
    // --kp/--kd: as given, one value or one per joint.
    let v = palletizer(&["--scheme", "pd", "--kp", "100,200,300", "--kd", "5"]);
    assert_eq!(numbers(&v["gains"]["kp"]), [100.0, 200.0, 300.0]);
    assert_eq!(numbers(&v["gains"]["kd"]), [5.0; 3]);
    assert!(v["gains"]["source"].as_str().unwrap().starts_with("given"));
    // Both, or only half of the pair, is refused with what to give.
    for args in [
        &["--scheme", "pd", "--kp", "100", "--omega", "30"][..],
        &["--scheme", "pd", "--kp", "100"][..],
    ] {
        let mut all = PALLETIZER.to_vec();
        all.extend_from_slice(args);
        let out = rtarm(&all);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--kp and --kd"), "{err}");
    }
}

#[test]
fn the_drive_mode_is_said_and_changes_only_the_plant() {
    // The palletizer has motors: seed 000's voltage amplifiers by default;
    // --drive torque is what rtarmd drives (CST). Same gains either way.
    let voltage = palletizer(&["--scheme", "passivity"]);
    let torque = palletizer(&["--scheme", "passivity", "--drive", "torque"]);
    assert_eq!(voltage["drive"], "voltage");
    assert_eq!(torque["drive"], "torque");
    assert_eq!(voltage["gains"], torque["gains"]);
    let rmse = |v: &serde_json::Value| v["iterations"][0]["rmse_system"].as_f64().unwrap();
    assert_ne!(rmse(&voltage), rmse(&torque));
    // A voltage drive needs a motor on every joint.
    let out = rtarm(&[
        "simulate",
        "--arm",
        "config/arms/cmu-ddarm2.toml",
        "--scheme",
        "ct",
        "--trajectory",
        "t1",
        "--drive",
        "voltage",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("[joint.motor]"));
}

#[test]
fn a_torque_limit_flag_saturates_the_law() {
    let free = palletizer(&["--scheme", "passivity"]);
    let tight = palletizer(&["--scheme", "passivity", "--torque-limit", "5"]);
    let saturated = |v: &serde_json::Value| v["iterations"][0]["saturated_cycles"].as_u64().unwrap();
    assert_eq!(saturated(&free), 0);
    assert!(saturated(&tight) > 0);
}
