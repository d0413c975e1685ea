//! The rtarmd binary with `--sim` (no CAN needed), as a process: a reload
//! that changes the scheme while a learning program runs (issue 10:
//! rtarmd redesigns the learning for the new law, keeps what it learns
//! under that law in that law's file, and restores it when the law comes
//! back), a reload that adds a program while another runs, and the last
//! fault with its time in the status.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// One rtarmd at a time: each runs an RT loop and the simulated drives'
/// thread, and two of them on a 2-core machine fall behind (a reload's
/// learning design takes a second in a debug build).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rtarm-relearn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_file(path: &Path, scheme: &str) {
    let arm = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/arms/palletizer.toml");
    let text = format!(
        "arm = {arm:?}\nperiod_ms = 10.0\nscheme = \"{scheme}\"\n\n[limits]\nfollowing_error = 0.05\n\n\
         [[program]]\nname = \"pick\"\ntrajectory = \"scurve:0.3,0.1,-0.1@0.6s\"\nrepetitions = 6\n\
         dwell_ms = 50\nilc = \"p-type\"\n\n[[bus]]\niface = \"vcan0\"\nnodes = [1, 2, 3]\n"
    );
    std::fs::write(path, text).unwrap();
}

/// rtarmd `--sim` on `file` with `args`, its state directory, socket
/// (`s.sock`) and report (`report.json`) in `dir`, stdout piped.
fn rtarmd(dir: &Path, file: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_rtarmd"))
        .arg("--config")
        .arg(file)
        .args(["--sim", "--priority", "10"])
        .args(args)
        .arg("--state-dir")
        .arg(dir.join("state"))
        .arg("--socket")
        .arg(dir.join("s.sock"))
        .arg("--report")
        .arg(dir.join("report.json"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap()
}

fn start(dir: &Path, file: &Path) -> Child {
    rtarmd(dir, file, &["--run", "pick", "--stop-after-run"])
}

/// Runs rtarmd on `file` (scheme `from`), switches to `to` by SIGHUP
/// once `after` repetitions are done, and returns its report and output.
fn run_switching(dir: &Path, from: &str, to: &str, after: usize) -> (serde_json::Value, String) {
    use std::io::BufRead;
    let file = dir.join("rtarmd.toml");
    write_file(&file, from);
    let mut child = start(dir, &file);
    let out = child.stdout.take().unwrap();
    let pid = child.id().to_string();
    let mut lines = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(120);
    for line in std::io::BufReader::new(out).lines() {
        let line = line.unwrap();
        if line.contains(&format!("repetition {after}/6:")) {
            write_file(&file, to);
            assert!(
                Command::new("kill")
                    .args(["-HUP", &pid])
                    .status()
                    .unwrap()
                    .success()
            );
        }
        lines.push(line);
        assert!(
            Instant::now() < deadline,
            "rtarmd too slow:\n{}",
            lines.join("\n")
        );
    }
    let status = child.wait().unwrap();
    let text = lines.join("\n");
    assert!(status.success(), "{status:?}\n{text}");
    let report = std::fs::read_to_string(dir.join("report.json")).unwrap();
    (serde_json::from_str(&report).unwrap(), text)
}

fn rmse(report: &serde_json::Value) -> Vec<f64> {
    report["repetitions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["rmse_system"].as_f64().unwrap())
        .collect()
}

/// A report's TPDOs missing and late and its overruns, summed.
fn fell_behind(report: &serde_json::Value) -> u64 {
    ["missing_tpdos", "late_tpdos", "overruns"]
        .iter()
        .map(|k| report[k].as_u64().unwrap_or_else(|| panic!("{k} in {report}")))
        .sum()
}

/// `ok`, or why not: a failed RMSE bound in a run whose loop fell behind
/// (TPDOs missing or late, cycles overrun: a stall of a loaded machine)
/// is `Err` and the test runs once more; in a run that kept up it panics.
fn judged(ok: bool, runs: &[&serde_json::Value], what: String) -> Result<(), String> {
    if ok {
        return Ok(());
    }
    let behind: u64 = runs.iter().map(|r| fell_behind(r)).sum();
    assert!(behind > 0, "{what} (the loop kept up)");
    Err(format!(
        "{what}, with {behind} TPDOs missing or late or cycles overrun"
    ))
}

#[test]
fn a_scheme_reload_learns_for_the_new_law_in_its_own_file_and_restores_it_when_it_comes_back() {
    let _one = one_at_a_time();
    let mut failed = Vec::new();
    for attempt in 1..=2 {
        match learn_switch_and_come_back(attempt) {
            Ok(()) => return,
            Err(why) => failed.push(why),
        }
    }
    panic!("the loop fell behind in both attempts: {failed:?}");
}

fn learn_switch_and_come_back(attempt: u32) -> Result<(), String> {
    let dir = scratch(&format!("switch{attempt}"));
    let state = dir.join("state");
    let (ct, passivity) = (
        state.join("rtarmd.pick.ct.10000us.ilc"),
        state.join("rtarmd.pick.passivity.10000us.ilc"),
    );
    let (r, text) = run_switching(&dir, "ct", "passivity", 2);
    let reload = &r["reloads"][0];
    assert_eq!(reload["accepted"], true, "{r}");
    let message = reload["message"].as_str().unwrap();
    assert!(
        message.contains("program pick: learning redesigned for this law, learns on from the running input")
            && message.contains("rtarmd.pick.passivity.10000us.ilc"),
        "{message}"
    );
    assert!(
        text.contains("the programs learn for the new law from cycle"),
        "{text}"
    );
    let e = rmse(&r);
    assert_eq!(e.len(), 6, "{r}");
    // Learning goes on under the new law: its last repetition beats the
    // first it ran from start to end (the 4th: the swap waits for the end
    // of the 3rd), and the whole program ends well below its start.
    judged(
        e[5] < e[3] && e[5] < e[0] / 3.0,
        &[&r],
        format!("first run {e:?}"),
    )?;
    let first = r;
    assert!(
        ct.exists() && passivity.exists(),
        "{:?}",
        std::fs::read_dir(&state).unwrap().count()
    );
    let ct_before = std::fs::read(&ct).unwrap();

    // Back: ct first again (restored at start), then passivity, whose
    // file is restored at the reload.
    let (r, text) = run_switching(&dir, "ct", "passivity", 1);
    assert!(text.contains("learned input restored from"), "{text}");
    let message = r["reloads"][0]["message"].as_str().unwrap();
    assert!(
        message.contains("restores what it learned under this law"),
        "{message}"
    );
    let restored_from: u64 = message
        .split("restores what it learned under this law (")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{message}"));
    assert!(restored_from >= 3, "{message}");
    // What ct learned this time went to ct's file, not passivity's.
    assert_ne!(std::fs::read(&ct).unwrap(), ct_before);
    let e2 = rmse(&r);
    // Restored learning starts far below the first run's unlearned start.
    judged(
        e2[0] < e[0] / 2.0 && e2[5] < e[0] / 3.0,
        &[&first, &r],
        format!("{e:?} then {e2:?}"),
    )?;
    let _ = std::fs::remove_dir_all(dir);
    Ok(())
}

/// One request on the status socket, its answer.
fn ask(socket: &Path, request: &str) -> serde_json::Value {
    use std::io::{BufRead, Write};
    let mut s = std::os::unix::net::UnixStream::connect(socket).unwrap();
    s.write_all(format!("{request}\n").as_bytes()).unwrap();
    let mut answer = String::new();
    std::io::BufReader::new(&s).read_line(&mut answer).unwrap();
    serde_json::from_str(&answer).unwrap_or_else(|e| panic!("{e}: {answer:?}"))
}

#[test]
fn a_reload_adds_a_program_while_one_runs_and_both_run_after_it_the_learner_carrying_on() {
    let _one = one_at_a_time();
    let mut failed = Vec::new();
    for attempt in 1..=2 {
        match add_a_program(attempt) {
            Ok(()) => return,
            Err(why) => failed.push(why),
        }
    }
    panic!("the loop fell behind in both attempts: {failed:?}");
}

/// Whether rtarmd's last words say its loop fell behind: "TPDOs missing
/// M, late L; overruns O" with any of them above 0.
fn said_behind(said: &[String]) -> bool {
    rtarm_tests::process::fell_behind_by(said.iter().map(String::as_str)) > 0
}

fn add_a_program(attempt: u32) -> Result<(), String> {
    use std::io::BufRead;
    let dir = scratch(&format!("programs{attempt}"));
    let file = dir.join("rtarmd.toml");
    write_file(&file, "ct");
    let socket = dir.join("s.sock");
    let mut child = rtarmd(&dir, &file, &["--run", "pick"]);
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let mut said = Vec::new();
    let mut wait_for = |what: &str| -> Result<String, String> {
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            let Some(line) = out.next() else {
                // A stop on missing TPDOs: the loop fell behind.
                let text = said.join("\n");
                assert!(said_behind(&said), "rtarmd ended before {what:?}:\n{text}");
                return Err(format!(
                    "rtarmd stopped before {what:?}, behind: {}",
                    said.last().unwrap()
                ));
            };
            let line = line.unwrap();
            said.push(line.clone());
            if line.contains(what) {
                return Ok(line);
            }
            assert!(Instant::now() < deadline, "no {what:?}:\n{}", said.join("\n"));
        }
    };
    // Until rtarmd is asked to stop; waited for on every path.
    let talk = (|| -> Result<(String, String), String> {
        wait_for("program pick repetition 2/6:")?;
        // While pick runs: a second program, and pick itself unchanged.
        let text = std::fs::read_to_string(&file).unwrap().replace(
            "[[bus]]",
            "[[program]]\nname = \"place\"\ntrajectory = \"scurve:0.1,0.2,0.0@0.4s\"\nrepetitions = 2\n\n[[bus]]",
        );
        std::fs::write(&file, text).unwrap();
        let r = ask(&socket, r#"{"cmd":"reload"}"#);
        assert_eq!(r["ok"], true, "{r}");
        let message = r["message"].as_str().unwrap();
        assert!(
            message.starts_with("programs: pick unchanged (carries on its learned input), place added; in with the law when no program runs"),
            "{message}"
        );
        // Not before pick has ended: place is not one of the programs yet.
        let early = ask(&socket, r#"{"cmd":"run","program":"place"}"#);
        assert_eq!(early["ok"], false, "{early}");
        let last_pick = wait_for("program pick repetition 6/6:")?;
        wait_for("program pick: done")?;
        wait_for("rtarmd: reload: the new programs are in from cycle")?;
        wait_for("rtarmd: programs: pick, place")?;
        let r = ask(&socket, r#"{"cmd":"run","program":"place"}"#);
        assert_eq!(r["ok"], true, "{r}");
        wait_for("program place repetition 2/2:")?;
        wait_for("program place: done")?;
        // pick once more: it learns on from its sixth repetition.
        let r = ask(&socket, r#"{"cmd":"run","program":"pick","repetitions":1}"#);
        assert_eq!(r["ok"], true, "{r}");
        let again = wait_for("program pick repetition 1/1:")?;
        wait_for("program pick: done")?;
        assert_eq!(ask(&socket, r#"{"cmd":"stop"}"#)["ok"], true);
        Ok((last_pick, again))
    })();
    for line in out.by_ref() {
        said.push(line.unwrap());
    }
    let status = child.wait().unwrap();
    let (last_pick, again) = talk?;
    assert!(status.success(), "{status:?}\n{}", said.join("\n"));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let e = rmse(&report);
    let names: Vec<&str> = report["repetitions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["program"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "pick", "pick", "pick", "pick", "pick", "pick", "place", "place", "pick"
        ],
        "{report}"
    );
    // Carried on: the seventh repetition learned, as low as the sixth,
    // far below pick's unlearned first.
    let learned_from = report["repetitions"][8]["learned_from"].as_u64();
    assert_eq!(learned_from, Some(7), "{last_pick}\n{again}");
    judged(
        e[8] < e[5] * 1.1 && e[8] < e[0] / 2.0,
        &[&report],
        format!("{e:?}"),
    )?;
    let _ = std::fs::remove_dir_all(dir);
    Ok(())
}

/// A reload runs in a thread of its own: while it builds the new law and
/// redesigns the learning (about a second in a debug build), `rtarm
/// status` is answered within 10 ms at the median; the reload's own
/// client gets its answer when it is done.
#[test]
fn the_status_is_answered_while_a_reload_runs() {
    use std::io::{BufRead, Write};
    let _one = one_at_a_time();
    let dir = scratch("busy");
    let file = dir.join("rtarmd.toml");
    write_file(&file, "ct");
    let socket = dir.join("s.sock");
    let mut child = rtarmd(&dir, &file, &[]);
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    assert!(
        out.by_ref()
            .any(|l| l.unwrap().contains("every axis enabled, holding"))
    );
    write_file(&file, "passivity");
    let reloading = std::os::unix::net::UnixStream::connect(&socket).unwrap();
    (&reloading).write_all(b"{\"cmd\":\"reload\"}\n").unwrap();
    reloading.set_nonblocking(true).unwrap();
    let mut reloaded = std::io::BufReader::new(&reloading);
    let (mut times, mut answer) = (Vec::new(), String::new());
    let t0 = Instant::now();
    while answer.is_empty() && t0.elapsed() < Duration::from_secs(60) {
        let t = Instant::now();
        let status = ask(&socket, r#"{"cmd":"status"}"#);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(status["ok"], true, "{status}");
        let _ = reloaded.read_line(&mut answer);
    }
    let reload: serde_json::Value =
        serde_json::from_str(&answer).unwrap_or_else(|e| panic!("{e}: {answer:?}"));
    assert_eq!(reload["ok"], true, "{reload}");
    assert!(
        reload["message"]
            .as_str()
            .unwrap()
            .starts_with("scheme ct -> passivity"),
        "{reload}"
    );
    times.sort_by(f64::total_cmp);
    println!(
        "{} status answers while the reload ran: median {:.2} ms, slowest {:.2} ms",
        times.len(),
        times[times.len() / 2],
        times[times.len() - 1]
    );
    assert!(times.len() >= 5, "{times:?}");
    assert!(times[times.len() / 2] < 10.0, "{times:?}");
    assert_eq!(ask(&socket, r#"{"cmd":"stop"}"#)["ok"], true);
    for line in out {
        line.unwrap();
    }
    assert!(child.wait().unwrap().success());
    let _ = std::fs::remove_dir_all(dir);
}

/// A reload of the drives' limits while the arm holds: written to every
/// drive over SDO and read back, rtarmd's own checks with them; limits the
/// arm is outside of are refused.
#[test]
fn a_reload_writes_new_limits_to_the_drives_while_the_arm_holds() {
    use std::io::BufRead;
    let _one = one_at_a_time();
    let dir = scratch("limits");
    let file = dir.join("rtarmd.toml");
    let arm = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/arms/palletizer.toml");
    let text = |limits: &str, heartbeat: &str| {
        format!(
            "arm = {arm:?}\nperiod_ms = 10.0\nscheme = \"ct\"\n\n[limits]\nfollowing_error = 0.05\n{limits}\n\n\
             [heartbeat]\n{heartbeat}\n\n[[bus]]\niface = \"vcan0\"\nnodes = [1, 2, 3]\n"
        )
    };
    std::fs::write(&file, text("", "")).unwrap();
    let socket = dir.join("s.sock");
    let mut child = rtarmd(&dir, &file, &[]);
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let mut said = Vec::new();
    let mut wait_for = |what: &str| -> bool {
        for line in out.by_ref() {
            let line = line.unwrap();
            said.push(line.clone());
            if line.contains(what) {
                return true;
            }
        }
        false
    };
    assert!(wait_for("every axis enabled, holding"));
    // New limits, and the heartbeat: twice as long, then lost as a fault.
    let heartbeat = "period_ms = 40\ntimeout_ms = 120\non_loss = \"fault\"";
    std::fs::write(
        &file,
        text("torque = [70.0, 120.0, 85.0]\nvelocity = 2.5", heartbeat),
    )
    .unwrap();
    let r = ask(&socket, r#"{"cmd":"reload"}"#);
    assert_eq!(r["ok"], true, "{r}");
    let message = r["message"].as_str().unwrap();
    assert!(
        message.starts_with(
            "limits.torque [72.16, 126, 87.51] -> [70, 120, 85] (written to the drives, 0x6072), \
             limits.velocity [3, 3, 3] -> [2.5, 2.5, 2.5] (written to the drives, 0x6080), \
             heartbeat period 20 -> 40 ms, timeout 60 -> 120 ms, on_loss quick-stop -> fault (written to the \
             drives, 0x1017, 0x1016, 0x6007)"
        ),
        "{message}"
    );
    assert!(wait_for(
        "rtarmd: reload: every drive holds the values written to it (read back) from cycle"
    ));
    // The arm holds at q = 0: a range without it is refused.
    std::fs::write(
        &file,
        text(
            "torque = [70.0, 120.0, 85.0]\nvelocity = 2.5\nposition = [[0.1, 1.0], [-1.2, 1.2], [-1.5, 1.5]]",
            heartbeat,
        ),
    )
    .unwrap();
    let r = ask(&socket, r#"{"cmd":"reload"}"#);
    assert_eq!(r["ok"], false, "{r}");
    assert!(
        r["message"]
            .as_str()
            .unwrap()
            .starts_with("axis 1 (waist) is at 0.0000, outside the new limits.position [0.1, 1]"),
        "{r}"
    );
    assert_eq!(ask(&socket, r#"{"cmd":"stop"}"#)["ok"], true);
    for line in out {
        said.push(line.unwrap());
    }
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}\n{}", said.join("\n"));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["reloads"].as_array().map(Vec::len), Some(2), "{report}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_status_names_the_last_fault_with_its_time_once_acknowledged() {
    let _one = one_at_a_time();
    use rtarm_daemon::fault_record::{FaultRecord, utc, written_at};
    use std::io::{BufRead, Write};
    let dir = scratch("fault");
    let file = dir.join("rtarmd.toml");
    write_file(&file, "ct");
    let record = FaultRecord::new(&dir.join("state"), &file);
    record.write("axis 2: EMCY 0x8400 (error register 0x01)").unwrap();
    let at = utc(written_at(record.path()).unwrap());
    // What `rtarm fault-reset` does.
    assert!(record.acknowledge().unwrap().is_some());
    let mut child = rtarmd(&dir, &file, &[]);
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    while !line.contains("every axis enabled") {
        line.clear();
        assert!(
            out.read_line(&mut line).unwrap() > 0,
            "rtarmd ended before holding"
        );
    }
    let mut socket = std::os::unix::net::UnixStream::connect(dir.join("s.sock")).unwrap();
    socket.write_all(b"{\"cmd\":\"status\"}\n").unwrap();
    let mut answer = String::new();
    std::io::BufReader::new(&socket).read_line(&mut answer).unwrap();
    let status: serde_json::Value = serde_json::from_str(&answer).unwrap();
    // The snapshot of the loop comes every 10 cycles: enabling or running.
    assert!(
        ["enabling", "running"].contains(&status["state"].as_str().unwrap()),
        "{status}"
    );
    let fault = &status["last_fault"];
    assert_eq!(
        fault["cause"], "axis 2: EMCY 0x8400 (error register 0x01)",
        "{status}"
    );
    assert_eq!(
        (fault["acknowledged"].clone(), fault["at"].clone()),
        (true.into(), at.into())
    );
    assert!(
        Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    std::io::copy(&mut out, &mut std::io::sink()).unwrap();
    assert!(child.wait().unwrap().success());
    let _ = std::fs::remove_dir_all(dir);
}
