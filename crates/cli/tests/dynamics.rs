//! `rtarm dynamics` as users and scripts call it.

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

#[test]
fn json_has_the_documented_shape_and_consistent_values() {
    let out = rtarm(&[
        "dynamics",
        "--arm",
        "config/arms/puma560.toml",
        "--q",
        "0.1,0.5,-0.3,0.2,0.4,-0.1",
        "--qd",
        "1,-0.5,0.3,0,0.2,0",
        "--qdd",
        "0.5,1,-1,0.2,0,0.3",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let keys = [
        "\"tau\"",
        "\"mass_matrix\"",
        "\"bias\"",
        "\"gravity\"",
        "\"implementation\"",
    ];
    let positions: Vec<usize> = keys.iter().map(|k| text.find(k).unwrap()).collect();
    assert!(positions.windows(2).all(|w| w[0] < w[1]), "key order: {text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v.as_object().unwrap().len(), 5);
    let tau = numbers(&v["tau"]);
    let h = numbers(&v["bias"]);
    let g = numbers(&v["gravity"]);
    let m: Vec<Vec<f64>> = v["mass_matrix"].as_array().unwrap().iter().map(numbers).collect();
    assert_eq!((tau.len(), m.len(), m[0].len()), (6, 6, 6));
    // τ = M q̈ + h + g, recomputed from what was printed.
    let qdd = [0.5, 1.0, -1.0, 0.2, 0.0, 0.3];
    for i in 0..6 {
        let mq: f64 = (0..6).map(|j| m[i][j] * qdd[j]).sum();
        assert!((tau[i] - (mq + h[i] + g[i])).abs() < 1e-9, "joint {i}");
    }
    assert!(["generic", "customized"].contains(&v["implementation"].as_str().unwrap()));
}

#[test]
fn puma_gravity_at_zero_matches_the_published_model() {
    // Corke's Robotics Toolbox, p560.gravload(qz) = [0 37.4837 0.2489 0 0 0].
    let out = rtarm(&[
        "dynamics",
        "--arm",
        "config/arms/puma560.toml",
        "--q",
        "0,0,0,0,0,0",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let g = numbers(&v["gravity"]);
    assert!(
        (g[1] - 37.4837).abs() < 1e-4 && (g[2] - 0.2489).abs() < 1e-4,
        "{g:?}"
    );
}

#[test]
fn human_output_names_joints_and_implementation() {
    let out = rtarm(&[
        "dynamics",
        "--arm",
        "config/arms/palletizer.toml",
        "--q",
        "0,0.1,0.2",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("upper-arm") && text.contains("dynamics") && text.contains("M(q):"),
        "{text}"
    );
}

#[test]
fn wrong_count_is_an_input_error_that_says_what() {
    let out = rtarm(&["dynamics", "--arm", "config/arms/puma560.toml", "--q", "0,0,0"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("--q has 3 values, PUMA 560 has 6 joints"), "{err}");
}

#[test]
fn bad_number_and_bad_file_are_input_errors() {
    let out = rtarm(&[
        "dynamics",
        "--arm",
        "config/arms/puma560.toml",
        "--q",
        "0,0,x,0,0,0",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("entry 3 is \"x\""));
    let out = rtarm(&["dynamics", "--arm", "no/such.toml", "--q", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such.toml: cannot read"));
}

#[test]
fn ops_reports_counts_and_reaches_khosla_on_the_cmu_structure() {
    let out = rtarm(&["ops", "--arm", "config/arms/cmu-ddarm2.toml", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (g, c) = (&v["generic"], &v["customized"]);
    for key in ["mul", "add", "trig"] {
        assert!(c[key].as_u64().unwrap() < g[key].as_u64().unwrap(), "{key}: {v}");
    }
    // 150n − 48 and 131n − 48 for n = 6.
    assert_eq!(v["luh_walker_paul"]["mul"], 852);
    assert_eq!(v["luh_walker_paul"]["add"], 738);
    let mul = c["mul"].as_f64().unwrap();
    let reported = v["reduction_vs_luh_walker_paul"]["mul"].as_f64().unwrap();
    assert!((reported - 100.0 * (1.0 - mul / 852.0)).abs() < 1e-9);
    assert!(
        v["reduction_vs_luh_walker_paul"]["total"].as_f64().unwrap() >= 56.0,
        "{v}"
    );
}

#[test]
fn ops_refuses_the_delta_with_a_reason() {
    let out = rtarm(&["ops", "--arm", "config/arms/delta-isir88.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a serial chain"));
}

#[test]
fn shipped_serial_arms_are_served_by_customized_code() {
    for arm in ["puma560", "cmu-ddarm2", "palletizer"] {
        let path = format!("config/arms/{arm}.toml");
        let out = rtarm(&[
            "dynamics",
            "--arm",
            &path,
            "--q",
            if arm == "palletizer" {
                "0,0,0"
            } else {
                "0,0,0,0,0,0"
            },
            "--json",
        ]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["implementation"], "customized", "{arm}");
        assert!(
            !String::from_utf8_lossy(&out.stderr).contains("generic RNEA"),
            "{arm}"
        );
    }
}

#[test]
fn an_arm_without_generated_code_falls_back_to_generic_and_says_so_once() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let puma = std::fs::read_to_string(format!("{root}/config/arms/puma560.toml")).unwrap();
    // A 45° twist has no exact 0/±1 rotation: no generated code matches.
    let odd = puma.replacen("alpha_deg = 90.0", "alpha_deg = 45.0", 1);
    let dir = std::env::temp_dir().join(format!("rtarm-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("odd-puma.toml");
    std::fs::write(&path, odd).unwrap();
    let out = rtarm(&[
        "dynamics",
        "--arm",
        path.to_str().unwrap(),
        "--q",
        "0,0,0,0,0,0",
        "--json",
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["implementation"], "generic");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("using the generic RNEA").count(), 1, "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
