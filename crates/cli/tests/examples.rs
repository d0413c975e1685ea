//! Every example command the project shows runs as written, or says in one
//! line what it needs (issue 14). The commands come from the fenced `sh`
//! blocks of README.md, docs/*.md and crates/*/README.md, and from the
//! `Examples:` sections of `rtarm <command> --help`, `rtarmd --help` and
//! `rtarm-sim --help`.
//!
//! The `rtarm` commands (also as `cargo run --release -p rtarm-cli -- ...`)
//! and `rtarmd ... --check` run here, with this build's binaries, in a
//! scratch directory that has the repository's `config/` (so relative paths
//! resolve as in the repository and what they write stays out of it), each
//! within [`BOUND`]; they must exit 0 and print what their text says
//! ([`does_what_it_says`]). The commands that need CAN (rtarm-sim, rtarmd)
//! run in the guest: crates/daemon/tests/vcan_e2e.rs
//! `every_can_example_runs_as_written`, from the same extraction
//! (`examples/extract.rs`). Every other command is matched against
//! [`NOT_RUN_HERE`], which says what it needs; a command that matches
//! nothing fails the test, so a new example is either run or explained.
//! The test prints every command with what it did.

#[path = "examples/extract.rs"]
mod extract;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Longest any one example may take (debug build: `rtarm experiments`
/// takes about 40 s here).
const BOUND: Duration = Duration::from_secs(240);

/// Commands not run by this test: (prefix, what it needs / where it runs).
const NOT_RUN_HERE: &[(&str, &str)] = &[
    ("scripts/test", "the test command itself (CI runs it)"),
    (
        "scripts/demo",
        "the README's main job over CAN (minutes, in the guest); scripts/test runs it",
    ),
    (
        "scripts/package",
        "builds the .deb (release); scripts/test installs and runs it with scripts/package-test",
    ),
    (
        "scripts/interop-test",
        "run by scripts/test (needs vcan and Python canopen)",
    ),
    (
        "scripts/vcan-vm",
        "needs vcan or the QEMU guest; run by scripts/test",
    ),
    ("scripts/pinocchio/", "needs Pinocchio (pip); docs/pinocchio.md"),
    (
        "python3 scripts/pinocchio/",
        "needs Pinocchio (pip); docs/pinocchio.md",
    ),
    (
        "CARGO_TARGET_DIR=",
        "a separate build for the Pinocchio comparison; docs/pinocchio.md",
    ),
    (
        "export CARGO_TARGET_DIR=",
        "a separate build for the Pinocchio comparison; docs/pinocchio.md",
    ),
    ("cargo build", "a build step"),
    ("apt-get ", "installs a Debian package (root)"),
    (
        "dpkg -i ",
        "installs the .deb (root); scripts/package-test installs it into a clean root",
    ),
    (
        "cyclictest ",
        "measures this machine's latency for minutes (root); docs/performance.md runs it beside rtarmd",
    ),
    ("systemd-sysusers ", "creates a system user (root)"),
    ("cp target/release/", "installs binaries in /usr/bin (root)"),
    ("cp systemd/", "installs a unit in /etc/systemd/system (root)"),
    (
        "rtarmd --config /etc/rtarm/",
        "an installed daemon file on the robot PC (docs/deploy.md)",
    ),
    (
        "cargo bench",
        "a benchmark in release: minutes; its numbers are in docs/performance.md",
    ),
    ("cargo test", "a test build, run by scripts/test"),
    ("git clone", "a fresh clone for CI (.ci/run)"),
    ("cd /tmp/c", "a fresh clone for CI (.ci/run)"),
    ("modprobe vcan", "root and a kernel with vcan"),
    ("ip link", "root and a kernel with vcan"),
    (
        "rtarm status",
        "needs a running rtarmd: crates/daemon/tests/vcan_e2e.rs the_status_socket_answers runs it in the guest",
    ),
    (
        "rtarm run ",
        "needs a running rtarmd: crates/daemon/tests/vcan_e2e.rs the_status_socket_answers runs it in the guest",
    ),
    (
        "rtarm stop",
        "needs a running rtarmd: crates/daemon/tests/vcan_e2e.rs the_status_socket_answers runs it in the guest",
    ),
    (
        "rtarm reload",
        "needs a running rtarmd: crates/daemon/tests/vcan_e2e.rs the_status_socket_answers runs it in the guest",
    ),
    (
        "rtarm fault-reset",
        "acknowledges a kept fault: crates/cli/tests/fault_reset.rs runs it on a scratch state directory",
    ),
    (
        "systemctl ",
        "needs systemd and an installed rtarmd; systemd/verify checks the unit",
    ),
];

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// A binary of this build next to the test's own target directory
/// (`cargo test --workspace` builds them all).
fn sibling_binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(Path::parent).unwrap();
    let bin = dir.join(name);
    assert!(
        bin.is_file(),
        "{} missing: build the workspace first",
        bin.display()
    );
    bin
}

/// The program and arguments of a command this test runs: `rtarm ...`,
/// `rtarmd ... --check` and `rtarmd ... --sim` (no shell in these
/// examples: plain words).
fn runs_here(command: &str) -> Option<(&'static str, Vec<String>)> {
    let words = |rest: &str| rest.split_whitespace().map(str::to_string).collect();
    if let Some(rest) = command
        .strip_prefix("cargo run --release -p rtarm-cli -- ")
        .or_else(|| command.strip_prefix("rtarm "))
    {
        return Some(("rtarm", words(rest)));
    }
    let rest = command.strip_prefix("rtarmd ")?;
    let args: Vec<String> = words(rest);
    args.iter()
        .any(|w| w == "--check" || w == "--sim")
        .then_some(("rtarmd", args))
}

/// Runs `bin args` in `scratch` within [`BOUND`]: (time taken, stdout) if
/// it exits 0, else its exit status with what it printed.
fn run(bin: &Path, scratch: &Path, args: &[String]) -> Result<(Duration, String), String> {
    use std::io::Read;
    let t0 = Instant::now();
    let mut child = Command::new(bin)
        .args(args)
        .current_dir(scratch)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start: {e}"))?;
    // Read stdout as it comes: a pipe left full would stall the child.
    let mut stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stdout.read_to_string(&mut s);
        s
    });
    loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            let out = reader.join().unwrap();
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_string(&mut err);
            }
            return if status.success() {
                Ok((t0.elapsed(), out))
            } else {
                Err(format!(
                    "exit {status}: {}\nits stdout:\n{}",
                    err.trim(),
                    out.trim()
                ))
            };
        }
        if t0.elapsed() > BOUND {
            let _ = child.kill();
            return Err(format!("still running after {BOUND:?}"));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The `--time-scale` of a second run of an `rtarmd --sim` example the
/// machine could not keep up with in real time.
const RETRY_TIME_SCALE: u32 = 10;

/// The loop's timing counters from what a failed rtarmd printed (the
/// "stopped after" line of its stdout) when the stop was a fault (exit 3) with TPDOs
/// missing or late or cycles overrun: the machine fell behind.
fn fell_behind(error: &str) -> Option<String> {
    if !error.contains("exit status: 3") {
        return None;
    }
    let line = error.lines().find(|l| l.contains("rtarmd: stopped after"))?;
    let (_, counts) = line.split_once("TPDOs missing ")?;
    let number = |what: &str| -> u64 {
        counts
            .split(what)
            .nth(1)
            .and_then(|r| r.split([',', ';', ' ']).find(|w| !w.is_empty()))
            .and_then(|n| n.parse().ok())
            .unwrap_or(0)
    };
    let missing: u64 = counts.split(',').next()?.trim().parse().ok()?;
    let (late, overruns) = (number("late "), number("overruns "));
    (missing + late + overruns > 0)
        .then(|| format!("TPDOs missing {missing}, late {late}; overruns {overruns}"))
}

/// The value of `--flag` in `args`.
fn flag<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    let i = args.iter().position(|a| a == name)?;
    args.get(i + 1).map(String::as_str)
}

/// Whether a command's output is what the README and `--help` say it
/// prints: one row (or JSON entry) per iteration of `simulate` and its
/// period in the header, the tables and the results of `experiments`, the
/// PNG of `plot` at its size, τ,
/// h, g, M(q) and the implementation of `dynamics`, the gains, the bus
/// budget and every axis of `rtarmd --check`. `Err` says what is missing.
fn does_what_it_says(
    program: &str,
    args: &[String],
    out: &str,
    scratch: &Path,
    started: std::time::SystemTime,
) -> Result<(), String> {
    let need = |what: &str| {
        if out.contains(what) {
            Ok(())
        } else {
            Err(format!("its output has no {what:?}:\n{out}"))
        }
    };
    match (program, args.first().map(String::as_str)) {
        ("rtarm", Some("simulate")) => {
            let iterations: usize = flag(args, "--iterations").map_or(1, |n| n.parse().unwrap());
            if args.iter().any(|a| a == "--json") {
                let v: serde_json::Value =
                    serde_json::from_str(out).map_err(|e| format!("--json output is not JSON: {e}"))?;
                let n = v["iterations"].as_array().map_or(0, Vec::len);
                return if n == iterations {
                    Ok(())
                } else {
                    Err(format!("{n} iterations in the JSON, {iterations} asked for"))
                };
            }
            need("rmse j1")?;
            need("max j1")?;
            if let Some(p) = flag(args, "--period") {
                need(&format!("period {}", p.replace("ms", " ms")))?;
            }
            let rows = out
                .lines()
                .filter(|l| {
                    l.split_whitespace()
                        .next()
                        .is_some_and(|w| w.parse::<usize>().is_ok())
                })
                .count();
            if rows == iterations {
                Ok(())
            } else {
                Err(format!("{rows} iteration rows, {iterations} asked for:\n{out}"))
            }
        }
        ("rtarm", Some("experiments")) => {
            let readme = scratch.join(flag(args, "--out").unwrap()).join("README.md");
            let written = std::fs::metadata(&readme)
                .and_then(|m| m.modified())
                .map_err(|e| format!("{}: {e}", readme.display()))?;
            if written < started {
                return Err(format!("{} not rewritten", readme.display()));
            }
            let text = std::fs::read_to_string(&readme).unwrap();
            for table in ["Table 1", "RMSE"] {
                if !text.contains(table) {
                    return Err(format!("{} has no {table:?}", readme.display()));
                }
            }
            if flag(args, "--out") == Some("docs/results") && !args.iter().any(|a| a == "--quick") {
                same_as_docs_results(&scratch.join("docs/results"))?;
            }
            Ok(())
        }
        ("rtarm", Some("identify")) if args.iter().any(|a| a == "--classes") => {
            if args.iter().any(|a| a == "--json") {
                let v: serde_json::Value =
                    serde_json::from_str(out).map_err(|e| format!("--json output is not JSON: {e}"))?;
                let listed = v["base"].as_array().map_or(0, Vec::len);
                return if listed > 0 && v["base_count"].as_u64() == Some(listed as u64) {
                    Ok(())
                } else {
                    Err(format!(
                        "base_count {} but {listed} base parameters listed",
                        v["base_count"]
                    ))
                };
            }
            for what in [
                "base parameters",
                "identifiable alone",
                "only in combination",
                "unidentifiable",
            ] {
                need(what)?;
            }
            Ok(())
        }
        ("rtarm", Some("identify")) if flag(args, "--data").is_some() => {
            need("relative prediction error")?;
            if let Some(path) = flag(args, "--out") {
                rtarm_config::load_arm(&scratch.join(path))
                    .map_err(|e| format!("{path} does not load: {e}"))?;
            }
            Ok(())
        }
        ("rtarm", Some("ops")) => {
            if args.iter().any(|a| a == "--json") {
                let v: serde_json::Value =
                    serde_json::from_str(out).map_err(|e| format!("--json output is not JSON: {e}"))?;
                return if v["customized"]["mul"].is_u64() && v["base"]["inverse_dynamics"]["mul"].is_u64() {
                    Ok(())
                } else {
                    Err("--json output lacks the customized or base-parameter counts".into())
                };
            }
            for what in ["generic RNEA", "customized (generated)", "base parameters"] {
                need(what)?;
            }
            Ok(())
        }
        ("rtarm", Some("excite")) => {
            need("condition number")?;
            if let Some(path) = flag(args, "--out") {
                let text = std::fs::read_to_string(scratch.join(path)).map_err(|e| format!("{path}: {e}"))?;
                if !text.starts_with("t,q1") || text.lines().count() < 3 {
                    return Err(format!("{path} is not a t,q..,qd..,qdd.. trajectory"));
                }
            }
            Ok(())
        }
        ("rtarm", Some("plot")) => {
            // A fresh PNG of the size asked for (800 × 450 unless --size).
            let png = scratch.join(flag(args, "--out").unwrap());
            let written = std::fs::metadata(&png)
                .and_then(|m| m.modified())
                .map_err(|e| format!("{}: {e}", png.display()))?;
            if written < started {
                return Err(format!("{} not rewritten", png.display()));
            }
            let bytes = std::fs::read(&png).unwrap();
            let size = flag(args, "--size").unwrap_or("800x450");
            let (w, h) = size.split_once('x').unwrap();
            let be = |i: usize| {
                bytes
                    .get(i..i + 4)
                    .map(|b| u32::from_be_bytes(b.try_into().unwrap()))
            };
            if !bytes.starts_with(b"\x89PNG\r\n\x1a\n")
                || be(16) != w.parse().ok()
                || be(20) != h.parse().ok()
            {
                return Err(format!("{} is not a {size} PNG", png.display()));
            }
            need("wrote ")
        }
        ("rtarm", Some("dynamics")) => {
            for what in ["tau", "h (Coriolis)", "g (gravity)", "M(q):", "customized"] {
                need(what)?;
            }
            Ok(())
        }
        ("rtarmd", _) if args.iter().any(|a| a == "--check") => {
            for what in ["gains:", "worst case", "axis 1", "configuration OK"] {
                need(what)?;
            }
            Ok(())
        }
        ("rtarmd", _) => {
            // --sim: held, the program's repetitions each with its RMSE,
            // and the stop read back from the drives.
            need("every axis enabled, holding")?;
            if let Some(program) = flag(args, "--run") {
                let repetitions = out
                    .lines()
                    .filter(|l| l.contains(&format!("program {program} repetition")) && l.contains("rmse"))
                    .count();
                if repetitions == 0 {
                    return Err(format!("no repetition of {program} reported"));
                }
            }
            need("controlled stop, drives disabled")?;
            need("the drives read back node 1 SwitchOnDisabled")
        }
        _ => Err(format!("no check for `{program} {}`: add one", args.join(" "))),
    }
}

/// docs/results states what the reproduction measured: every file the
/// README's `rtarm experiments --out docs/results` writes now (in
/// `written`) must be the committed one, to the last digit and pixel.
fn same_as_docs_results(written: &Path) -> Result<(), String> {
    let docs = workspace().join("docs/results");
    let mut names: Vec<_> = std::fs::read_dir(written)
        .map_err(|e| format!("{}: {e}", written.display()))?
        .filter_map(Result::ok)
        .map(|e| e.file_name())
        .collect();
    names.sort();
    for name in &names {
        let now = std::fs::read(written.join(name)).map_err(|e| e.to_string())?;
        let kept = std::fs::read(docs.join(name))
            .map_err(|e| format!("docs/results/{}: {e}", name.to_string_lossy()))?;
        if now != kept {
            let line = String::from_utf8_lossy(&now)
                .lines()
                .zip(String::from_utf8_lossy(&kept).lines())
                .position(|(a, b)| a != b)
                .map_or(String::new(), |l| format!(" (first at line {})", l + 1));
            return Err(format!(
                "docs/results/{} differs from what it writes now{line}: run it and commit the result",
                name.to_string_lossy()
            ));
        }
    }
    Ok(())
}

#[test]
fn every_example_runs_as_written_or_says_what_it_needs() {
    let root = workspace();
    let mut sources = extract::markdown_commands(&root);
    let rtarm = PathBuf::from(env!("CARGO_BIN_EXE_rtarm"));
    let rtarmd = sibling_binary("rtarmd");
    let helps: [(&str, &Path, &[&str]); 9] = [
        ("rtarm excite --help", &rtarm, &["excite", "--help"]),
        ("rtarm simulate --help", &rtarm, &["simulate", "--help"]),
        ("rtarm identify --help", &rtarm, &["identify", "--help"]),
        ("rtarm plot --help", &rtarm, &["plot", "--help"]),
        ("rtarm dynamics --help", &rtarm, &["dynamics", "--help"]),
        ("rtarm ops --help", &rtarm, &["ops", "--help"]),
        ("rtarm experiments --help", &rtarm, &["experiments", "--help"]),
        ("rtarmd --help", &rtarmd, &["--help"]),
        ("rtarm-sim --help", &sibling_binary("rtarm-sim"), &["--help"]),
    ];
    for (name, bin, args) in helps {
        let text = extract::help_text(bin, args);
        sources.push((name.to_string(), extract::help_examples(&text)));
    }

    let scratch = std::env::temp_dir().join(format!("rtarm-examples-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let config = scratch.join("config");
    if !config.exists() {
        std::os::unix::fs::symlink(root.join("config"), &config).unwrap();
    }
    let (mut ran, mut in_guest, mut explained) = (0, 0, 0);
    for (source, commands) in &sources {
        for command in commands {
            if let Some((_, why)) = NOT_RUN_HERE
                .iter()
                .find(|(prefix, _)| command.starts_with(prefix))
            {
                println!("not run  {source}: {command}\n         ({why})");
                explained += 1;
            } else if let Some((program, args)) = runs_here(command) {
                let bin = if program == "rtarm" { &rtarm } else { &rtarmd };
                // A fresh state directory for rtarmd: one left by another run
                // may hold a fault record, which refuses the start.
                let mut args = args;
                if let Some(i) = args.iter().position(|a| a == "--state-dir") {
                    let dir = scratch.join(format!("state-{ran}"));
                    args[i + 1] = dir.display().to_string();
                }
                let started = std::time::SystemTime::now();
                let mut result = run(bin, &scratch, &args);
                if let Err(e) = &result
                    && program == "rtarmd"
                    && let Some(counts) = fell_behind(e)
                {
                    // A debug build in real time on a loaded 2-core VM: the
                    // stop was the machine's (rtarmd stops when TPDOs stay
                    // away), so once more with time to spare.
                    println!("fell behind ({counts}): again with --time-scale {RETRY_TIME_SCALE}  {command}");
                    if let Some(i) = args.iter().position(|a| a == "--state-dir") {
                        args[i + 1] = scratch.join(format!("state-{ran}-again")).display().to_string();
                    }
                    args.extend(["--time-scale".to_string(), RETRY_TIME_SCALE.to_string()]);
                    result = run(bin, &scratch, &args);
                }
                let checked = result.and_then(|(took, out)| {
                    does_what_it_says(program, &args, &out, &scratch, started).map(|()| took)
                });
                match checked {
                    Ok(took) => println!("ran ({:.1} s)  {source}: {command}", took.as_secs_f64()),
                    Err(e) => panic!("{source}: `{command}` does not do what its text says: {e}"),
                }
                ran += 1;
            } else if extract::can_command(command).is_some() {
                println!(
                    "in the guest  {source}: {command}\n         (crates/daemon/tests/vcan_e2e.rs every_can_example_runs_as_written)"
                );
                in_guest += 1;
            } else {
                panic!(
                    "{source}: `{command}` is neither run by this test nor explained in NOT_RUN_HERE \
                     (crates/cli/tests/examples.rs): run it or say what it needs"
                );
            }
        }
    }
    println!(
        "{ran} examples ran here, {in_guest} need CAN (run in the guest), {explained} need something else"
    );
    let _ = std::fs::remove_dir_all(&scratch);
    // The README's main job and the experiments are among those that ran.
    assert!(ran >= 7, "{ran} ran");
}

#[test]
fn fell_behind_reads_the_counters_of_a_fault_stop_only() {
    let line = "rtarmd: stopped after 113 cycles (102 running, largest hold error 0.000001); \
                TPDOs missing 99, late 149; overruns 3; sends lost 0; warning EMCYs 0";
    let behind = format!("exit status: 3: rtarmd: quick stop of every axis\nits stdout:\n{line}");
    assert_eq!(
        fell_behind(&behind).as_deref(),
        Some("TPDOs missing 99, late 149; overruns 3")
    );
    // A clean stop, or a fault with the counters at zero, is not the machine.
    let clean = line.replace(
        "missing 99, late 149; overruns 3",
        "missing 0, late 0; overruns 0",
    );
    assert_eq!(
        fell_behind(&format!("exit status: 3: x\nits stdout:\n{clean}")),
        None
    );
    assert_eq!(
        fell_behind(&format!("exit status: 1: x\nits stdout:\n{line}")),
        None
    );
}
