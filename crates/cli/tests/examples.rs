//! Every example command the project shows runs as written, or says in one
//! line what it needs (issue 14). The commands come from the fenced `sh`
//! blocks of README.md, docs/*.md and crates/*/README.md, and from the
//! `Examples:` sections of `rtarm <command> --help`, `rtarmd --help` and
//! `rtarm-sim --help`.
//!
//! The `rtarm` commands (also as `cargo run --release -p rtarm-cli -- ...`)
//! run here, with this build's `rtarm`, in a scratch directory that has the
//! repository's `config/` (so relative paths resolve as in the repository
//! and what they write stays out of it), each within [`BOUND`]; they must
//! exit 0. Every other command is matched against [`NOT_RUN_HERE`], which
//! says what it needs and where it is exercised; a command that matches
//! nothing fails the test, so a new example is either run or explained.
//! The test prints every command with what it did.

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
        "cargo run --release -p rtarm-drives --bin rtarm-sim",
        "needs vcan: crates/drives/tests/vcan_drives.rs runs rtarm-sim in the guest",
    ),
    (
        "rtarm-sim --iface vcan0 --arm config/arms/palletizer.toml --period 10",
        "needs vcan: crates/daemon/tests/vcan_e2e.rs the_help_simulator_example_runs_as_written runs it in the guest",
    ),
    (
        "rtarmd --config config/rtarmd.sim.toml",
        "needs vcan: crates/daemon/tests/vcan_e2e.rs the_help_simulator_example_runs_as_written runs it in the guest",
    ),
    (
        "rtarm-sim ",
        "needs vcan: crates/drives/tests/vcan_drives.rs and crates/daemon/tests/vcan_e2e.rs run it in the guest",
    ),
    (
        "rtarmd --config /etc/rtarm/",
        "an installed daemon file; `--check` itself needs no CAN (crates/daemon/tests/config.rs runs it)",
    ),
    (
        "rtarmd ",
        "needs vcan and drives: crates/daemon/tests/vcan_e2e.rs runs rtarmd in the guest",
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

/// The commands of the fenced `sh` blocks of a Markdown file: comment
/// lines dropped, `\` continuations joined, trailing `# ...` comments and
/// `&` removed.
fn sh_blocks(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut inside = false;
    let mut pending = String::new();
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with("```") {
            inside = !inside && t == "```sh";
            continue;
        }
        if inside {
            push_line(&mut out, &mut pending, t);
        }
    }
    out
}

/// The commands of the `Examples:` section of a `--help` text: indented
/// lines up to the next unindented one.
fn help_examples(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut pending = String::new();
    let mut inside = false;
    for line in text.lines() {
        if line.starts_with("Examples:") {
            inside = true;
            continue;
        }
        if inside && !line.is_empty() && !line.starts_with(' ') {
            break;
        }
        if inside {
            push_line(&mut out, &mut pending, line.trim());
        }
    }
    out
}

fn push_line(out: &mut Vec<String>, pending: &mut String, t: &str) {
    if t.is_empty() || t.starts_with('#') {
        return;
    }
    let t = match t.find("  #") {
        Some(i) => t[..i].trim_end(),
        None => t,
    };
    if let Some(head) = t.strip_suffix('\\') {
        pending.push_str(head.trim_end());
        pending.push(' ');
        return;
    }
    pending.push_str(t);
    let command = pending.trim().trim_end_matches('&').trim().to_string();
    pending.clear();
    out.push(command);
}

/// `rtarm` arguments of a command that runs `rtarm`, if it is one.
fn rtarm_args(command: &str) -> Option<Vec<String>> {
    let rest = command
        .strip_prefix("cargo run --release -p rtarm-cli -- ")
        .or_else(|| command.strip_prefix("rtarm "))?;
    // No shell in these examples: plain words.
    Some(rest.split_whitespace().map(str::to_string).collect())
}

fn run_rtarm(rtarm: &Path, scratch: &Path, args: &[String]) -> Result<Duration, String> {
    let t0 = Instant::now();
    let mut child = Command::new(rtarm)
        .args(args)
        .current_dir(scratch)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start: {e}"))?;
    loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                use std::io::Read;
                let _ = e.read_to_string(&mut err);
            }
            return if status.success() {
                Ok(t0.elapsed())
            } else {
                Err(format!("exit {status}: {}", err.trim()))
            };
        }
        if t0.elapsed() > BOUND {
            let _ = child.kill();
            return Err(format!("still running after {BOUND:?}"));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn every_example_runs_as_written_or_says_what_it_needs() {
    let root = workspace();
    let mut sources: Vec<(String, Vec<String>)> = Vec::new();
    let mut markdown = vec![root.join("README.md")];
    for dir in ["docs", "crates"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = entry.unwrap().path();
            let readme = p.join("README.md");
            if p.extension().is_some_and(|e| e == "md") {
                markdown.push(p);
            } else if readme.is_file() {
                markdown.push(readme);
            }
        }
    }
    markdown.sort();
    for p in markdown {
        let text = std::fs::read_to_string(&p).unwrap();
        let name = p.strip_prefix(&root).unwrap().display().to_string();
        sources.push((name, sh_blocks(&text)));
    }
    let rtarm = PathBuf::from(env!("CARGO_BIN_EXE_rtarm"));
    let helps: [(&str, PathBuf, &[&str]); 6] = [
        ("rtarm simulate --help", rtarm.clone(), &["simulate", "--help"]),
        ("rtarm dynamics --help", rtarm.clone(), &["dynamics", "--help"]),
        ("rtarm ops --help", rtarm.clone(), &["ops", "--help"]),
        (
            "rtarm experiments --help",
            rtarm.clone(),
            &["experiments", "--help"],
        ),
        ("rtarmd --help", sibling_binary("rtarmd"), &["--help"]),
        ("rtarm-sim --help", sibling_binary("rtarm-sim"), &["--help"]),
    ];
    for (name, bin, args) in helps {
        let out = Command::new(bin).args(args).output().unwrap();
        assert!(out.status.success(), "{name}");
        sources.push((
            name.to_string(),
            help_examples(&String::from_utf8_lossy(&out.stdout)),
        ));
    }

    let scratch = std::env::temp_dir().join(format!("rtarm-examples-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let config = scratch.join("config");
    if !config.exists() {
        std::os::unix::fs::symlink(root.join("config"), &config).unwrap();
    }
    let (mut ran, mut explained) = (0, 0);
    for (source, commands) in &sources {
        for command in commands {
            if let Some(args) = rtarm_args(command) {
                match run_rtarm(&rtarm, &scratch, &args) {
                    Ok(took) => println!("ran ({:.1} s)  {source}: {command}", took.as_secs_f64()),
                    Err(e) => panic!("{source}: `{command}` does not run as written: {e}"),
                }
                ran += 1;
                continue;
            }
            let Some((_, why)) = NOT_RUN_HERE
                .iter()
                .find(|(prefix, _)| command.starts_with(prefix))
            else {
                panic!(
                    "{source}: `{command}` is neither run by this test nor explained in NOT_RUN_HERE \
                     (crates/cli/tests/examples.rs): run it or say what it needs"
                );
            };
            println!("not run  {source}: {command}\n         ({why})");
            explained += 1;
        }
    }
    println!("{ran} examples ran, {explained} need something this test does not have");
    let _ = std::fs::remove_dir_all(&scratch);
    // The README's main job and the experiments are among those that ran.
    assert!(ran >= 6, "{ran} ran");
}
