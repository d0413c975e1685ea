//! Exit codes and output to a closed pipe: 0 when the reader of stdout
//! went away early (`rtarm ... | head -1`), 1 for a failure that is not
//! the user's input (a file that cannot be written), 2 for bad input.

use std::process::{Command, Output, Stdio};

fn rtarm() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rtarm"));
    c.current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    c
}

/// Runs with stdout on a pipe whose read end is already closed, so the
/// first write fails with EPIPE (deterministically, not a race with the
/// reader).
fn into_closed_pipe(args: &[&str]) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    rtarm()
        .args(args)
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap()
}

const PUMA: [&str; 5] = [
    "dynamics",
    "--arm",
    "config/arms/puma560.toml",
    "--q",
    "0,0.5,-0.3,0,0.2,0",
];

#[test]
fn a_closed_stdout_pipe_ends_quietly_with_exit_0() {
    let mut json = PUMA.to_vec();
    json.push("--json");
    let ops = ["ops", "--arm", "config/arms/cmu-ddarm2.toml"];
    let simulate = [
        "simulate",
        "--arm",
        "config/arms/palletizer.toml",
        "--scheme",
        "pid",
        "--trajectory",
        "scurve:0.2,0.1,-0.1@0.2s",
        "--period",
        "10ms",
    ];
    for args in [&PUMA[..], &json, &ops, &simulate] {
        let out = into_closed_pipe(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
    }
}

#[test]
fn the_same_commands_print_when_the_reader_stays() {
    let out = rtarm().args(PUMA).output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("M(q):"));
}

#[test]
fn an_output_directory_under_a_regular_file_is_a_runtime_failure() {
    let file = std::env::temp_dir().join(format!("rtarm-not-a-dir-{}", std::process::id()));
    std::fs::write(&file, b"a file").unwrap();
    let out_dir = file.join("results");
    let out = rtarm()
        .args(["experiments", "--quick", "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot create"), "{err}");

    let csv = file.join("trace.csv");
    let out = rtarm()
        .args([
            "simulate",
            "--arm",
            "config/arms/palletizer.toml",
            "--scheme",
            "pid",
            "--trajectory",
            "scurve:0.2,0.1,-0.1@0.2s",
            "--period",
            "10ms",
            "--csv",
            csv.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot write"), "{err}");
    std::fs::remove_file(&file).ok();
}

#[test]
fn bad_input_stays_exit_2() {
    let out = rtarm()
        .args(["dynamics", "--arm", "config/arms/puma560.toml", "--q", "0,1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
