//! `rtarm plot` as users and scripts call it: on `rtarm simulate --csv`
//! output and on rtarmd's telemetry header, a PNG of the size asked for;
//! bad input exits 2 and says what and where.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rtarm(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rtarm"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// A scratch directory with the repository's config/.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rtarm-plot-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("config");
    if !config.exists() {
        std::os::unix::fs::symlink(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"), &config).unwrap();
    }
    dir
}

/// (width, height) of a PNG file, from its IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{} is no PNG", path.display());
    assert_eq!(&b[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn plots_columns_of_a_simulate_csv() {
    let dir = scratch("simulate");
    let sim = rtarm(
        &dir,
        &[
            "simulate",
            "--arm",
            "config/arms/palletizer.toml",
            "--scheme",
            "passivity",
            "--trajectory",
            "scurve:0.6,0.2,-0.2@1s",
            "--period",
            "10ms",
            "--iterations",
            "2",
            "--csv",
            "run.csv",
        ],
    );
    assert!(sim.status.success(), "{}", stderr(&sim));
    let out = rtarm(
        &dir,
        &[
            "plot",
            "run.csv",
            "--x",
            "t",
            "--y",
            "q_d1,q1",
            "--where",
            "iteration=2",
            "--out",
            "run.png",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(png_size(&dir.join("run.png")), (800, 450));
    let stdout = String::from_utf8_lossy(&out.stdout);
    // The second iteration's rows only: the S-curve's 1 s and the hold at 10 ms.
    let rows: usize = stdout
        .split_whitespace()
        .skip_while(|w| *w != "450):")
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let all = std::fs::read_to_string(dir.join("run.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(2 * rows, all, "{stdout}");

    let out = rtarm(
        &dir,
        &[
            "plot",
            "run.csv",
            "--x",
            "t",
            "--y",
            "tau1",
            "--out",
            "tau.png",
            "--size",
            "640x360",
            "--title",
            "joint 1 torque",
            "--x-label",
            "time (s)",
            "--y-label",
            "torque (N·m)",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(png_size(&dir.join("tau.png")), (640, 360));
    std::fs::remove_dir_all(&dir).ok();
}

/// The telemetry header of rtarmd for 2 joints, and rows like its own.
fn telemetry(rows: usize) -> String {
    let mut s = String::from(
        "cycle,t,mode,phase,q1,q2,qd1,qd2,q_desired1,q_desired2,error1,error2,torque1,torque2,\
         latency_us,cycle_us,saturated,complete\n",
    );
    for k in 0..rows {
        let t = k as f64 * 1e-3;
        let e = 1e-4 * (1.0 + (10.0 * t).sin()) + 1e-6;
        s += &format!(
            "{k},{t:.6},1,3,0.1,0.2,0,0,0.1,0.2,{e:.9e},{:.9e},1.5,-2,12,40,0,1\n",
            -e
        );
    }
    s
}

#[test]
fn plots_telemetry_with_a_log_y_axis() {
    let dir = scratch("telemetry");
    std::fs::write(dir.join("telemetry.csv"), telemetry(500)).unwrap();
    let out = rtarm(
        &dir,
        &[
            "plot",
            "telemetry.csv",
            "--x",
            "t",
            "--y",
            "error1,latency_us",
            "--dashed",
            "latency_us",
            "--log-y",
            "--out",
            "t.png",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(png_size(&dir.join("t.png")), (800, 450));
    // error2 is never above 0: nothing to draw on a log axis.
    let out = rtarm(
        &dir,
        &[
            "plot",
            "telemetry.csv",
            "--x",
            "t",
            "--y",
            "error2",
            "--log-y",
            "--out",
            "e.png",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("--log-y: no value above 0 in error2"),
        "{}",
        stderr(&out)
    );
    assert!(!dir.join("e.png").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_exits_2_and_says_what_and_where() {
    let dir = scratch("bad");
    std::fs::write(dir.join("telemetry.csv"), telemetry(3)).unwrap();
    std::fs::write(dir.join("bad.csv"), "t,q1\n0,1\n0.001,1.0x\n").unwrap();
    std::fs::write(dir.join("ragged.csv"), "t,q1\n0,1\n0.001\n").unwrap();
    std::fs::write(dir.join("empty.csv"), "t,q1\n").unwrap();
    let cases: [(&[&str], &str); 8] = [
        (
            &["telemetry.csv", "--x", "t", "--y", "error3"],
            "telemetry.csv: no column \"error3\"; its columns are: cycle, t, mode, phase, q1, q2,",
        ),
        (
            &["telemetry.csv", "--x", "time", "--y", "error1"],
            "no column \"time\"",
        ),
        (
            &["bad.csv", "--x", "t", "--y", "q1"],
            "bad.csv:3: column 2 (q1): \"1.0x\" is not a number",
        ),
        (
            &["ragged.csv", "--x", "t", "--y", "q1"],
            "ragged.csv:3: 1 fields, the header has 2",
        ),
        (
            &["empty.csv", "--x", "t", "--y", "q1"],
            "empty.csv: no data rows after the header",
        ),
        (
            &["missing.csv", "--x", "t", "--y", "q1"],
            "cannot read missing.csv",
        ),
        (
            &["telemetry.csv", "--x", "t", "--y", "error1", "--dashed", "error2"],
            "--dashed error2: not one of the --y columns (error1)",
        ),
        (
            &["telemetry.csv", "--x", "t", "--y", "error1", "--size", "10x10"],
            "--size: image size 10 × 10 outside",
        ),
    ];
    for (args, expected) in cases {
        let mut all = vec!["plot"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--out", "x.png"]);
        let out = rtarm(&dir, &all);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(expected), "{args:?}: {}", stderr(&out));
        assert!(!dir.join("x.png").exists(), "{args:?} wrote a plot");
    }
    // A PNG that cannot be written is not the user's input: exit 1.
    let out = rtarm(
        &dir,
        &[
            "plot",
            "telemetry.csv",
            "--x",
            "t",
            "--y",
            "error1",
            "--out",
            "no/such/dir/x.png",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("no/such/dir/x.png"), "{}", stderr(&out));
    std::fs::remove_dir_all(&dir).ok();
}
