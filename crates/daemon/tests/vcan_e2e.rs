//! rtarmd end to end on real SocketCAN: the `rtarmd` binary closes the loop
//! over vcan0 against the `rtarm-sim` binary (the palletizer's three
//! drives), and the test reads the drives' statuswords over SDO afterwards.
//! Needs vcan0 (`RTARM_VCAN` overrides); scripts/test builds this with
//! `--all-features` and runs it in a guest with vcan (`scripts/vcan-vm`).
//! Never skipped: without vcan every test fails.
//!
//! The rtarm-sim and rtarmd binaries: `RTARM_SIM_BIN` and `RTARMD_BIN`,
//! else the *release* ones of the target directory above this test binary
//! (`target/release/`, built by `cargo build --release -p rtarm-drives -p
//! rtarm-daemon --bins`, as scripts/test does first; the fault injection
//! test runs this build's own rtarmd). A debug simulator is too slow for
//! the emulated guest (its plant step costs more than the period).
//!
//! Time in the guest: it emulates the CPU (TCG), and there the release
//! simulator's plant costs about one wall-clock second per simulated
//! second (docs/vcan.md: 0.9 ms per 1 ms step at p50, 1.4 ms at p90), so
//! at 1 ms of wall clock it would fall behind the SYNCs. The tests slow
//! time down, explicitly: the daemon file says `period_ms = 1.0`, and
//! rtarmd runs with `--simulation --time-scale 35` ([`TIME_SCALE`]): SYNC
//! every 35 ms of wall clock while the law, the daemon file's times and
//! the drives' cycle period 0x1006 stay 1 ms; rtarm-sim, started with
//! `--period 10`, takes its plant step from 0x1006 (1 ms) and says so. Real
//! time at 1 ms is measured elsewhere (benches, the robot PC); here the
//! tests assert outcomes and counts, never latency. A test whose loop fell
//! behind all the same (a stall of the emulated guest on a loaded VM: a
//! stop on missing TPDOs where none was due) runs once more at
//! `--time-scale 100`, said in its output ([`again_if_fell_behind`]). Tests
//! share the interface and run one at a time.

use rtarm_canopen::CanFrame;
use rtarm_canopen::ds402::{State, index};
use rtarm_canopen::sdo::{Client, Completion, Mux, Value};
use rtarm_canopen::socketcan::SocketCanBus;
use rtarm_canopen::time::{Duration as CoDuration, Instant};
use rtarm_canopen::wire::cob_id::NodeId;
use rtarm_tests::process::{Proc, fell_behind_by, one_at_a_time, vcan_iface};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

#[path = "../../cli/tests/examples/extract.rs"]
mod extract;
use std::time::Duration;

/// rtarmd's `--time-scale`: a 1 ms cycle takes 35 ms of wall clock; 100
/// in a second attempt of a test whose loop fell behind (at 20, with the
/// debug rtarmd, 6 % of the reload test's TPDOs came late or not at all in
/// the guest).
const TIME_SCALE: u64 = 35;
const RETRY_SCALE: u64 = 100;
/// The `--time-scale` of the attempt running ([`again_if_fell_behind`]).
static SCALE: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(TIME_SCALE);

fn time_scale() -> u64 {
    SCALE.load(std::sync::atomic::Ordering::Relaxed)
}

/// Wall-clock period of the daemon (ms).
fn period_ms() -> u64 {
    time_scale()
}
/// rtarm-sim's `--period` (ms): its default plant step, replaced by the
/// master's 0x1006 (1 ms).
const SIM_DEFAULT_STEP_MS: u64 = 10;

/// The daemon file of these tests: 1 ms, CT, and the tolerance the
/// emulated guest needs, stated here rather than defaulted (times in
/// control time; ×[`TIME_SCALE`] of wall clock):
/// * `collect_fraction = 0.8`: wait up to 28 ms of wall clock for the
///   TPDOs after SYNC (in the TCG guest SYNC → third TPDO is 13 ms at p99,
///   docs/vcan.md);
/// * `missing_tpdos = 10`: up to 350 ms of wall clock without fresh TPDOs
///   before a stop (the guest's worst SYNC → TPDO was 77 ms);
/// * `following_error = 0.05` rad: the safety limit; the hold error is
///   asserted far tighter ([`HOLD_ERROR`]);
/// * heartbeats every 20 ms, 60 ms of silence before either side stops:
///   0.7 s and [`heartbeat_timeout_ms`] of wall clock;
/// * an SS1 of 20 + 10 ms (30 cycles, 1.05 s of wall clock); a stop the
///   drives do not confirm gives up after 2 × 100 ms (7 s of wall clock).
const DAEMON_FILE: &str = r#"
period_ms = 1.0
scheme = "ct"
[stop]
ramp_ms = 20
hold_ms = 10
timeout_ms = 100
[limits]
following_error = 0.05
[tolerance]
missing_tpdos = 10
collect_fraction = 0.8
[drives]
counts_per_rev = 131072
enable_timeout_ms = 10000
sdo_timeout_ms = 2000
[heartbeat]
period_ms = 20
timeout_ms = 60
"#;

/// The drives' consumer time (wall-clock ms): 60 ms × the time scale.
fn heartbeat_timeout_ms() -> u64 {
    60 * time_scale()
}

/// Largest |q_d − q| allowed while holding (rad): the in-process CT hold
/// stays within 2e-3 at 1 ms, the loop here.
const HOLD_ERROR: f64 = 2e-3;
/// Running cycles the hold must last before SIGTERM.
const HOLD_CYCLES: u64 = 200;
/// Longest wait for any one step (emulated guest).
const PATIENCE: Duration = Duration::from_secs(60);

fn iface() -> String {
    vcan_iface()
}

fn workspace() -> PathBuf {
    rtarm_tests::workspace_dir()
}

fn sim_bin() -> PathBuf {
    release_bin("rtarm-sim", "RTARM_SIM_BIN", "rtarm-drives")
}

/// The rtarmd under test: `RTARMD_BIN`, else the release one beside
/// [`sim_bin`] (scripts/test builds both before this test; the fault
/// injection test runs this build's own): the emulated guest's two CPUs
/// are shared with the simulator, and the debug build's law and start
/// cost several times the release one's.
fn rtarmd_bin() -> PathBuf {
    release_bin("rtarmd", "RTARMD_BIN", "rtarm-daemon")
}

/// `$env`, else `NAME` in the release directory of the target directory
/// above this test binary (target/<profile>/deps/vcan_e2e-HASH).
fn release_bin(name: &str, env: &str, package: &str) -> PathBuf {
    if let Some(p) = std::env::var_os(env) {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().unwrap();
    let target = exe
        .parent()
        .and_then(Path::parent)
        .and_then(Path::parent)
        .unwrap();
    let bin = target.join("release").join(name);
    assert!(
        bin.is_file(),
        "{} missing: build it first (cargo build --release -p {package} --bin {name}) or set {env}",
        bin.display()
    );
    bin
}

/// A scratch directory for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rtarm-e2e-{}-{name}", std::process::id()));
    // Empty: the guest's process ids repeat from boot to boot, and a fault
    // record left by a failed run must not decide this one.
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The daemon file for vcan0, written into `dir`.
fn daemon_file(dir: &Path) -> PathBuf {
    let arm = workspace()
        .join("config/arms/palletizer.toml")
        .canonicalize()
        .unwrap();
    let text = format!(
        "arm = {:?}\n{DAEMON_FILE}\n[[bus]]\niface = {:?}\nbitrate = 1000000\nnodes = [1, 2, 3]\n",
        arm.display().to_string(),
        iface()
    );
    let path = dir.join("rtarmd.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn start_sim(extra: &[&str]) -> Proc {
    let iface = iface();
    let step = SIM_DEFAULT_STEP_MS.to_string();
    let mut args = vec![
        "--iface",
        &iface,
        "--arm",
        "config/arms/palletizer.toml",
        "--nodes",
        "1,2,3",
        "--period",
        &step,
    ];
    args.extend_from_slice(extra);
    let mut sim = Proc::spawn("rtarm-sim", &sim_bin(), &args, PATIENCE);
    // Its first line comes once its socket is open.
    sim.wait_for("rtarm-sim: ", &[]);
    sim
}

fn start_daemon(dir: &Path) -> (Proc, PathBuf) {
    start_daemon_with(dir, &[])
}

/// rtarmd with more arguments (`--inject` needs feature `_fault_injection`);
/// its state directory (the fault record) is `dir`.
fn start_daemon_with(dir: &Path, extra: &[&str]) -> (Proc, PathBuf) {
    let config = daemon_file(dir);
    start_daemon_on(dir, &config, extra)
}

/// rtarmd on the daemon file `config`, state and report in `dir`.
fn start_daemon_on(dir: &Path, config: &Path, extra: &[&str]) -> (Proc, PathBuf) {
    let report = dir.join("report.json");
    let _ = std::fs::remove_file(&report);
    let scale = time_scale().to_string();
    let mut args = vec![
        "--config",
        config.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--state-dir",
        dir.to_str().unwrap(),
        "--simulation",
        "--time-scale",
        &scale,
    ];
    args.extend_from_slice(extra);
    // `--inject` is in this test's own build only (--all-features), never
    // in the release one.
    let bin = match extra.contains(&"--inject") {
        true => PathBuf::from(env!("CARGO_BIN_EXE_rtarmd")),
        false => rtarmd_bin(),
    };
    let d = Proc::spawn("rtarmd", &bin, &args, PATIENCE);
    (d, report)
}

fn read_report(path: &Path, daemon: &[String]) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        panic!(
            "report {}: {e}; rtarmd said:\n{}",
            path.display(),
            daemon.join("\n")
        )
    });
    serde_json::from_str(&text).unwrap()
}

/// rtarm-sim with `sim_args` and rtarmd with `daemon_args` (state in
/// `dir`), once every axis is enabled and held: (sim, rtarmd, its report).
fn holding(dir: &Path, sim_args: &[&str], daemon_args: &[&str]) -> (Proc, Proc, PathBuf) {
    let sim = start_sim(sim_args);
    let (mut d, report) = start_daemon_with(dir, daemon_args);
    d.wait_for("rtarmd: every axis enabled, holding", &[&sim]);
    (sim, d, report)
}

/// Waits for rtarmd to exit with `code`; its report (printed) and output.
/// Any other exit after the loop fell behind panics with [`FELL_BEHIND`].
fn exits_with(d: Proc, report: &Path, code: i32) -> (serde_json::Value, Vec<String>) {
    let (status, lines) = d.exit();
    let r = read_report(report, &lines);
    println!("rtarmd report: {r}");
    if status.code() != Some(code) {
        fell_behind(&r);
    }
    assert_eq!(status.code(), Some(code), "{r}\n{}", lines.join("\n"));
    (r, lines)
}

/// How a panic of [`fell_behind`] begins.
const FELL_BEHIND: &str = "the loop fell behind";

/// Panics with [`FELL_BEHIND`] if rtarmd stopped on a fault (exit 3) with
/// TPDOs missing or late or cycles overrun in its report: a stop the
/// machine can cause (the emulated guest of a loaded VM), not only the code.
fn fell_behind(r: &serde_json::Value) {
    let timing = timing(r);
    if r["exit"] == 3 && timing.iter().sum::<u64>() > 0 {
        panic!(
            "{FELL_BEHIND}: stopped on \"{}\" with TPDOs missing {}, late {}, overruns {}",
            r["cause"].as_str().unwrap_or("?"),
            timing[0],
            timing[1],
            timing[2]
        );
    }
}

/// Whether `message` is [`Proc::wait_for`]'s of an rtarmd that exited
/// first, its last line saying TPDOs went missing or late or cycles
/// overran: [`fell_behind`] before the test could read the report.
fn exited_behind(message: &str) -> bool {
    message.starts_with("rtarmd exited (") && fell_behind_by(message.lines()) > 0
}

/// `ok`; if not, and one of the reports `runs` has TPDOs missing or late
/// or cycles overrun, a panic with [`FELL_BEHIND`]: an RMSE or a torque
/// step measured across a stall of the emulated guest measures the stall.
fn or_fell_behind(ok: bool, runs: &[&serde_json::Value]) -> bool {
    for r in runs.iter().filter(|_| !ok) {
        let timing = timing(r);
        if timing.iter().sum::<u64>() > 0 {
            panic!(
                "{FELL_BEHIND}: TPDOs missing {}, late {}, overruns {} in a run measured",
                timing[0], timing[1], timing[2]
            );
        }
    }
    ok
}

#[test]
fn exited_behind_reads_the_last_line_of_an_rtarmd_that_exited_first() {
    let said = |missing: u32| {
        format!(
            "rtarmd exited (Some(ExitStatus(unix_wait_status(768)))) before \"rtarmd: program pick: done\"; rtarmd said:\n\
             rtarmd: every axis enabled, holding\n\
             rtarmd: stopped after 697 cycles (687 running, largest hold error 0.012131); TPDOs missing {missing}, late 0; \
             overruns 0; sends lost 0; warning EMCYs 0\n\
             stderr: rtarmd: quick stop of every axis: axis 2: no TPDOs for 4 cycles in a row"
        )
    };
    assert!(exited_behind(&said(55)));
    assert!(!exited_behind(&said(0)));
    assert!(!exited_behind(
        "rtarm-sim exited (None) before \"x\"; rtarm-sim said:\n"
    ));
}

/// A report's TPDOs missing and late and its overruns.
fn timing(r: &serde_json::Value) -> [u64; 3] {
    ["missing_tpdos", "late_tpdos", "overruns"].map(|k| count(r, k))
}

fn count(r: &serde_json::Value, key: &str) -> u64 {
    r[key].as_u64().unwrap_or_else(|| panic!("{key} in {r}"))
}

fn now() -> Instant {
    static START: OnceLock<std::time::Instant> = OnceLock::new();
    let start = *START.get_or_init(std::time::Instant::now);
    Instant::from_micros(start.elapsed().as_micros() as u64)
}

/// Each drive's state, read over SDO (0x6041) by the test as master.
fn drive_states(nodes: &[u8]) -> Vec<State> {
    drive_states_on(&iface(), nodes)
}

/// [`drive_states`] of drives on `iface`.
fn drive_states_on(iface: &str, nodes: &[u8]) -> Vec<State> {
    uploads_on(iface, nodes, Mux::new(index::STATUSWORD, 0))
        .iter()
        .zip(nodes)
        .map(|(v, n)| match v.len() {
            2 => State::from_statusword(v.raw() as u16),
            _ => panic!("node {n}: statusword upload: {v:?}"),
        })
        .collect()
}

/// Object `mux` of each drive, read over SDO by the test as master.
fn uploads(nodes: &[u8], mux: Mux) -> Vec<Value> {
    uploads_on(&iface(), nodes, mux)
}

/// [`uploads`] from drives on `name`.
fn uploads_on(name: &str, nodes: &[u8], mux: Mux) -> Vec<Value> {
    let mut bus = SocketCanBus::open(name, &[])
        .unwrap_or_else(|e| panic!("open {name}: {e}; these tests need vcan (scripts/vcan-vm)"));
    bus.set_wait(Some(Duration::from_millis(2))).unwrap();
    nodes
        .iter()
        .map(|&n| {
            let mut client = Client::new(NodeId::new(n).unwrap(), CoDuration::from_millis(5000));
            client.upload(now(), mux).unwrap();
            let result = loop {
                client.poll(now(), &mut bus).unwrap();
                if let Some(r) = client.take_result() {
                    break r;
                }
                let frame: Option<CanFrame> = rtarm_canopen::bus::CanBus::try_recv(&mut bus)
                    .unwrap()
                    .map(|(f, _)| f);
                if let Some(f) = frame {
                    client.receive(&f);
                }
            };
            match result {
                Ok(Completion::Uploaded(v)) => v,
                other => panic!("node {n}: upload of {:#06x}:{}: {other:?}", mux.index, mux.sub),
            }
        })
        .collect()
}

fn stop_sim(mut sim: Proc) -> Vec<String> {
    sim.signal("-TERM");
    let (status, lines) = sim.exit();
    assert!(
        status.success(),
        "rtarm-sim exit {status:?}:\n{}",
        lines.join("\n")
    );
    lines
}

#[test]
fn rtarmd_holds_the_palletizer_then_sigterm_disables_every_drive() {
    let _vcan = one_at_a_time();
    again_if_fell_behind(
        "rtarmd_holds_the_palletizer_then_sigterm_disables_every_drive",
        |_| {
            let dir = scratch("hold");
            // Woken by every TPDO, as on a robot PC (not the steps of
            // --simulation's default).
            let (sim, mut d, report) = holding(&dir, &[], &["--collect", "each"]);
            // SIGHUP (systemctl reload) must not end the hold.
            d.signal("-HUP");
            d.wait_for("rtarmd: reload: nothing to change", &[&sim]);
            // Frames from another process on the bus: a TPDO of a node rtarmd does
            // not drive, a TPDO1 of node 2 of the wrong length, an unknown id. The
            // kernel filter drops the first and the last; the second is counted and
            // never used.
            let mut intruder = SocketCanBus::open(&iface(), &[]).unwrap();
            for (id, data) in [
                (0x18A, &[0u8; 6][..]),
                (0x182, &[0x27, 0x06, 0x00][..]),
                (0x123, &[1, 2][..]),
            ] {
                rtarm_canopen::bus::CanBus::try_send(&mut intruder, &CanFrame::new(id, data).unwrap())
                    .unwrap();
            }
            // Hold: HOLD_CYCLES periods, with margin for a slow guest (the report
            // below says how many cycles really ran).
            std::thread::sleep(Duration::from_millis(HOLD_CYCLES * period_ms() * 2));
            d.signal("-TERM");
            let (r, lines) = exits_with(d, &report, 0);
            assert_eq!(r["exit"], 0);
            assert_eq!(r["cause"], "stop requested");
            assert_eq!(r["enabled"], true, "{r}");
            assert!(count(&r, "running_cycles") >= HOLD_CYCLES, "{r}");
            let e = r["max_hold_error"].as_f64().unwrap();
            assert!(e < HOLD_ERROR, "largest hold error {e} rad; {r}");
            // SS1: held under gravity through the stop (20 + 10 ms: 30 cycles),
            // within the hold bound, until the drives were disabled.
            assert!(count(&r, "stop_cycles") >= 29, "{r}");
            assert_eq!(r["time_scale"], time_scale() as f64, "{r}");
            assert_eq!(r["collect"], "each", "{r}");
            let e = r["max_stop_error"].as_f64().unwrap();
            assert!(e < HOLD_ERROR, "largest error while stopping {e} rad; {r}");
            assert!(
                lines.iter().any(
                    |l| l.starts_with("rtarmd: controlled stop, drives disabled (statuswords read back:")
                ),
                "{}",
                lines.join("\n")
            );
            // rtarmd read the drives' states back before it said so.
            assert_eq!(r["drives_disabled"], true, "{r}");
            assert_eq!(
                r["drive_states"],
                serde_json::json!(["SwitchOnDisabled", "SwitchOnDisabled", "SwitchOnDisabled"]),
                "{r}"
            );
            // Nothing stopped the hold: a warning would be counted, a fault would
            // have ended it with exit 3.
            assert_eq!(count(&r, "emcy_warnings"), 0, "{r}");
            assert_eq!(count(&r, "bad_tpdos"), 1, "the intruder's short TPDO: {r}");
            assert_eq!(count(&r, "other_frames"), 0, "filtered by the kernel: {r}");
            // The drives themselves say so: voltage disabled on every axis.
            assert_eq!(drive_states(&[1, 2, 3]), [State::SwitchOnDisabled; 3]);
            let sim_lines = stop_sim(sim);
            println!("{}", sim_lines.last().unwrap());
            // The simulator stepped its plant by the master's period, not its own
            // --period 10.
            assert!(
                sim_lines.iter().any(|l| {
                    l.contains(
            "the master set the cycle period 0x1006 = 1000 µs: the plant steps 1 ms per SYNC (was 10 ms)"
        )
                }),
                "{}",
                sim_lines.join("\n")
            );
            let _ = std::fs::remove_dir_all(dir);
        },
    );
}

#[test]
fn a_drive_fault_stops_every_axis_with_exit_3_naming_the_emcy() {
    let _vcan = one_at_a_time();
    again_if_fell_behind(
        "a_drive_fault_stops_every_axis_with_exit_3_naming_the_emcy",
        |_| {
            let dir = scratch("fault");
            // Node 2 (upper arm) faults with over-current at 0.3 s simulated: SYNC
            // 300 of 1 ms (15 s of wall clock).
            let (sim, d, report) = holding(&dir, &["--drive-fault", "0.3:0x2310@2"], &[]);
            let (r, lines) = exits_with(d, &report, 3);
            assert_eq!(r["exit"], 3);
            let cause = r["cause"].as_str().unwrap();
            assert!(cause.starts_with("axis 2: EMCY 0x2310"), "{cause}");
            assert!(
                lines
                    .iter()
                    .any(|l| l.starts_with("stderr: rtarmd: quick stop of every axis: axis 2: EMCY 0x2310")),
                "{}",
                lines.join("\n")
            );
            // It ran until the fault: SYNC 300 is 300 cycles after the first.
            assert!(count(&r, "running_cycles") > 200, "{r}");
            // The faulted drive stays in fault; the others were quick-stopped and
            // then disabled.
            assert_eq!(
                drive_states(&[1, 2, 3]),
                [State::SwitchOnDisabled, State::Fault, State::SwitchOnDisabled]
            );
            // Kept: a restart (systemd's, or anyone's) does not enable the arm...
            assert!(dir.join("rtarmd.fault").is_file());
            let (again, _) = start_daemon(&dir);
            let (status, lines) = again.exit();
            assert_eq!(status.code(), Some(3), "{}", lines.join("\n"));
            assert!(
                lines.iter().any(|l| l.contains(
                    "the last run stopped for a fault that nobody acknowledged: axis 2: EMCY 0x2310"
                )),
                "{}",
                lines.join("\n")
            );
            assert_eq!(
                drive_states(&[1, 2, 3]),
                [State::SwitchOnDisabled, State::Fault, State::SwitchOnDisabled],
                "untouched"
            );
            // ...until an operator acknowledges it: node 2's fault is reset, the
            // arm held again.
            let (mut d, report) = start_daemon_with(&dir, &["--ack-fault"]);
            d.wait_for("rtarmd: fault acknowledged: axis 2: EMCY 0x2310", &[&sim]);
            d.wait_for("rtarmd: every axis enabled, holding", &[&sim]);
            d.signal("-TERM");
            exits_with(d, &report, 0);
            assert!(!dir.join("rtarmd.fault").exists());
            let sim_lines = stop_sim(sim);
            assert!(
                sim_lines.iter().any(|l| l.contains("node 2: drive fault 0x2310")),
                "{}",
                sim_lines.join("\n")
            );
            let _ = std::fs::remove_dir_all(dir);
        },
    );
}

#[test]
fn kill_9_of_rtarmd_while_holding_stops_every_drive_by_itself() {
    let _vcan = one_at_a_time();
    again_if_fell_behind(
        "kill_9_of_rtarmd_while_holding_stops_every_drive_by_itself",
        |_| {
            let dir = scratch("kill");
            let sim = start_sim(&[]);
            let (mut d, _report) = start_daemon(&dir);
            d.wait_for("rtarmd: every axis enabled, holding", &[&sim]);
            std::thread::sleep(Duration::from_millis(20 * period_ms()));
            assert_eq!(drive_states(&[1, 2, 3]), [State::OperationEnabled; 3], "holding");
            // No handler, no stop sequence: only the drives' own watch is left.
            d.signal("-KILL");
            let killed = std::time::Instant::now();
            let (status, _) = d.exit();
            assert_eq!(status.code(), None, "killed by a signal: {status:?}");
            let mut sim = sim;
            for node in 1..=3 {
                sim.wait_for(
                    &format!(
                        "node {node}: heartbeat of node 127 lost ({} ms consumer time): quick stop",
                        heartbeat_timeout_ms()
                    ),
                    &[],
                );
            }
            let took = killed.elapsed();
            // Within the consumer time, plus the last heartbeat period (1 s of wall
            // clock) and the guest's slack.
            assert!(
                took < Duration::from_millis(heartbeat_timeout_ms() + 1000 + 2000),
                "the drives stopped {took:?} after the kill"
            );
            // Read back: every drive ended with its power stage off (0x605A = 2).
            std::thread::sleep(Duration::from_millis(100));
            assert_eq!(drive_states(&[1, 2, 3]), [State::SwitchOnDisabled; 3]);
            let sim_lines = stop_sim(sim);
            assert!(
                sim_lines.iter().any(|l| {
                    l.contains(
            "drive states at exit: node 1 SwitchOnDisabled, node 2 SwitchOnDisabled, node 3 SwitchOnDisabled"
        )
                }),
                "{}",
                sim_lines.join("\n")
            );
            let _ = std::fs::remove_dir_all(dir);
        },
    );
}

/// Without SCHED_FIFO and locked memory rtarmd configures the drives but
/// never enables them (run here as an unprivileged user: no CAP_SYS_NICE,
/// no CAP_IPC_LOCK), unless `--simulation` says so.
#[test]
fn rtarmd_refuses_to_enable_without_real_time() {
    let _vcan = one_at_a_time();
    let dir = scratch("nort");
    let sim = start_sim(&[]);
    // Real time (no --time-scale, which needs --simulation): the
    // simulator's own daemon file, 10 ms on vcan0.
    let config = workspace().join("config/rtarmd.sim.toml");
    let rtarmd = rtarmd_bin();
    let report = dir.join("report.json");
    // The unprivileged user writes the report here.
    std::process::Command::new("chmod")
        .args(["0777", dir.to_str().unwrap()])
        .status()
        .unwrap();
    let d = Proc::spawn(
        "rtarmd",
        Path::new("setpriv"),
        &[
            "--reuid=65534",
            "--regid=65534",
            "--clear-groups",
            rtarmd.to_str().unwrap(),
            "--config",
            config.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
            "--state-dir",
            dir.to_str().unwrap(),
            "--iface-override",
            &iface(),
        ],
        PATIENCE,
    );
    let (status, lines) = d.exit();
    let text = lines.join("\n");
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(
        text.contains("not real-time, so the drives stay disabled") && text.contains("--simulation"),
        "{text}"
    );
    assert!(!text.contains("every axis enabled"), "{text}");
    let r = read_report(&report, &lines);
    assert_eq!(r["enabled"], false, "{r}");
    assert!(r["cause"].as_str().unwrap().contains("SCHED_FIFO"), "{r}");
    // Configured, never enabled.
    assert_eq!(drive_states(&[1, 2, 3]), [State::SwitchOnDisabled; 3]);
    stop_sim(sim);
    let _ = std::fs::remove_dir_all(dir);
}

/// rtarmd fails itself (a panic in the RT thread, an error of its loop):
/// the same cycle runs the stop, the drives end disabled (read back by SDO
/// after rtarmd exits), and the exit code and the report name the cause.
#[test]
fn a_panic_or_a_loop_error_in_rtarmd_stops_every_axis() {
    let _vcan = one_at_a_time();
    again_if_fell_behind("a_panic_or_a_loop_error_in_rtarmd_stops_every_axis", |_| {
        for (inject, cause) in [
            ("panic@40", "rtarmd's RT thread panicked"),
            ("loop-error@40", "rtarmd's RT loop failed"),
        ] {
            let dir = scratch("inject");
            let (sim, d, report) = holding(&dir, &[], &["--inject", inject]);
            println!("{inject}:");
            let (r, lines) = exits_with(d, &report, 3);
            assert_eq!(r["cause"], cause, "{inject}");
            assert_eq!(r["drives_disabled"], true, "{inject}: {r}");
            assert!(
                lines.iter().any(|l| l.contains("stopping every axis")),
                "{}",
                lines.join("\n")
            );
            // rtarmd stopped them itself, before any heartbeat timeout.
            assert_eq!(drive_states(&[1, 2, 3]), [State::SwitchOnDisabled; 3], "{inject}");
            let sim_lines = stop_sim(sim);
            assert!(
                !sim_lines.iter().any(|l| l.contains("heartbeat of node 127 lost")
                    && !l.contains("SwitchOnDisabled -> SwitchOnDisabled")),
                "{inject}: a drive had to stop by itself:\n{}",
                sim_lines.join("\n")
            );
            let _ = std::fs::remove_dir_all(dir);
        }
    });
}

/// The interface reports bus-off (rtarm-sim sends the error frame a CAN
/// controller would): every axis is stopped, the exit code and the report
/// name it, the drives read back disabled.
#[test]
fn bus_off_stops_every_axis() {
    let _vcan = one_at_a_time();
    again_if_fell_behind("bus_off_stops_every_axis", |_| {
        let dir = scratch("busoff");
        // At 0.1 s simulated: SYNC 100 of 1 ms.
        let (sim, d, report) = holding(&dir, &["--bus-off", "0.1"], &[]);
        let (r, _) = exits_with(d, &report, 3);
        assert_eq!(r["cause"], "bus 1: CAN controller bus-off", "{r}");
        assert_eq!(r["drives_disabled"], true, "{r}");
        assert_eq!(drive_states(&[1, 2, 3]), [State::SwitchOnDisabled; 3]);
        let sim_lines = stop_sim(sim);
        assert!(
            sim_lines.iter().any(|l| l.contains("bus-off error frame sent")),
            "{}",
            sim_lines.join("\n")
        );
        let _ = std::fs::remove_dir_all(dir);
    });
}

/// The interface goes down while rtarmd holds: rtarmd stops for it and,
/// with nothing reaching the drives, says the stop is not verified (exit
/// 3); the drives stop by themselves (their heartbeat consumer); once the
/// interface is back they read back disabled.
#[test]
fn interface_down_stops_rtarmd_and_the_drives_stop_by_themselves() {
    let _vcan = one_at_a_time();
    again_if_fell_behind(
        "interface_down_stops_rtarmd_and_the_drives_stop_by_themselves",
        |_| {
            let dir = scratch("down");
            let (mut sim, d, report) = holding(&dir, &[], &[]);
            /// `ip link set` the interface; up again when dropped, so a failure
            /// here leaves the interface up for the next test.
            struct Link;
            impl Link {
                fn set(state: &str) {
                    let ok = std::process::Command::new("ip")
                        .args(["link", "set", &iface(), state])
                        .status()
                        .unwrap()
                        .success();
                    assert!(ok, "ip link set {} {state}", iface());
                }
            }
            impl Drop for Link {
                fn drop(&mut self) {
                    Link::set("up");
                }
            }
            let link = Link;
            Link::set("down");
            let (r, _) = exits_with(d, &report, 3);
            let cause = r["cause"].as_str().unwrap();
            assert!(
                cause.starts_with("bus 1: CAN interface down; stop not verified"),
                "{cause}"
            );
            assert_eq!(r["drives_disabled"], false, "{r}");
            for node in 1..=3 {
                sim.wait_for(&format!("node {node}: heartbeat of node 127 lost"), &[]);
            }
            drop(link);
            assert_eq!(drive_states(&[1, 2, 3]), [State::SwitchOnDisabled; 3]);
            let sim_lines = stop_sim(sim);
            assert!(
                sim_lines
                    .iter()
                    .any(|l| l.contains("the CAN interface went down")),
                "{}",
                sim_lines.join("\n")
            );
            let _ = std::fs::remove_dir_all(dir);
        },
    );
}

/// systemd's watchdog (SIGABRT) while the loop still runs: it stops every
/// axis for it, exit 3, drives read back disabled.
#[test]
fn the_watchdogs_sigabrt_stops_every_axis() {
    let _vcan = one_at_a_time();
    again_if_fell_behind("the_watchdogs_sigabrt_stops_every_axis", |_| {
        let dir = scratch("watchdog");
        let (sim, mut d, report) = holding(&dir, &[], &[]);
        d.signal("-ABRT");
        let (r, _) = exits_with(d, &report, 3);
        assert_eq!(r["cause"], "the systemd watchdog fired (SIGABRT)", "{r}");
        assert_eq!(r["drives_disabled"], true, "{r}");
        assert_eq!(drive_states(&[1, 2, 3]), [State::SwitchOnDisabled; 3]);
        stop_sim(sim);
        let _ = std::fs::remove_dir_all(dir);
    });
}

/// Largest system RMSE (rad) of a repetition of a program example, per
/// arm file; what each measured with `rtarmd --config FILE --sim --run P
/// --stop-after-run` (the plant steps once per SYNC, in process as over
/// vcan):
/// * palletizer, S-curve under CT at 10 ms: 8.5e-4 in the guest, as
///   `rtarm simulate --arm config/arms/palletizer.toml --scheme ct
///   --trajectory scurve:1.2,0.4,-0.3@2s --period 10ms --omega 40` does in
///   process (8.6e-4);
/// * CMU DD Arm II, T1 under CT at 5 ms: 5.2e-3, then 3.5e-3 (joint 2's
///   Coulomb friction is not in the law's model);
/// * Delta, the semi-ellipse under CT at 2 ms: 1.2e-3.
const PROGRAM_RMSE: [(&str, f64); 4] = [
    ("palletizer.toml", 2e-3),
    ("puma560.toml", 8e-3),
    ("cmu-ddarm2.toml", 8e-3),
    ("delta-isir88.toml", 3e-3),
];

/// [`PROGRAM_RMSE`] of `arm`.
fn program_rmse(arm: &Path) -> f64 {
    let name = arm.file_name().unwrap().to_str().unwrap();
    PROGRAM_RMSE
        .iter()
        .find(|(file, _)| *file == name)
        .unwrap_or_else(|| panic!("no PROGRAM_RMSE for {name}: measure it and add it"))
        .1
}

/// Commands shown for a real arm, never run in the guest: (prefix, what
/// they need).
const REAL_ARM: &[(&str, &str)] = &[(
    "rtarmd --config config/rtarmd.example.toml",
    "the real palletizer: its drives on two CAN interfaces at 1 ms and a real-time machine",
)];

/// Part of the daemon file a master example names: its arm (canonical),
/// period (ms), buses and program.
struct Master {
    command: String,
    args: Vec<String>,
    arm: PathBuf,
    period_ms: f64,
    /// Its `[[bus]]` tables.
    buses: usize,
    /// `--run PROGRAM`: its name, repetitions and whether it learns.
    run: Option<(String, u64, bool)>,
}

impl Master {
    fn new(command: &str, args: Vec<String>) -> Master {
        let at = args.iter().position(|a| a == "--config").unwrap() + 1;
        let file = workspace().join(&args[at]);
        let text =
            std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("`{command}`: {}: {e}", file.display()));
        let doc: toml::Table = text.parse().unwrap();
        let arm = file
            .parent()
            .unwrap()
            .join(doc["arm"].as_str().unwrap())
            .canonicalize()
            .unwrap();
        let period_ms = doc["period_ms"].as_float().unwrap();
        let run = flag(&args, "--run").map(|name| {
            let programs = doc["program"].as_array().unwrap();
            let p = programs
                .iter()
                .find(|p| p["name"].as_str() == Some(name))
                .unwrap_or_else(|| panic!("`{command}`: no program {name}"));
            let repetitions = p.get("repetitions").map_or(1, |r| r.as_integer().unwrap() as u64);
            (name.to_string(), repetitions, p.get("ilc").is_some())
        });
        Master {
            command: command.to_string(),
            args,
            arm,
            period_ms,
            buses: doc["bus"].as_array().map_or(0, Vec::len),
            run,
        }
    }
}

/// The value of `--flag` in `args`.
fn flag<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    flags(args, name).into_iter().next()
}

/// Every value of `--flag` in `args`, in order.
fn flags<'a>(args: &'a [String], name: &str) -> Vec<&'a str> {
    args.windows(2)
        .filter(|w| w[0] == name)
        .map(|w| w[1].as_str())
        .collect()
}

/// The simulated time `t=X s` of the first line containing `what`.
fn time_of(lines: &[String], what: &str) -> f64 {
    let line = lines
        .iter()
        .find(|l| l.contains(what))
        .unwrap_or_else(|| panic!("no {what:?} in:\n{}", lines.join("\n")));
    let t = line.split("t=").nth(1).and_then(|r| r.split(' ').next());
    t.and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no time in {line:?}"))
}

/// Every command of README.md, docs/, the crates' READMEs and the
/// `--help` texts of rtarmd and rtarm-sim that needs CAN (the same
/// extraction as crates/cli/tests/examples.rs), run as written here: each
/// rtarm-sim example against the rtarmd example of its arm (and so every
/// simulated-arm rtarmd example against its arm's simulator), checked for
/// what its text says: the drives it names come up, take their period from
/// the master's 0x1006 (the example's `--period` is the step until then),
/// are held, and stop disabled on SIGTERM (exit 0); an injected fault stops
/// every axis at its time with its cause (exit 3); lost and delayed TPDOs
/// are counted by both sides. What the guest adds to a command: the
/// `--time-scale 5` rtarmd's help says it needs, a fresh `--state-dir`, a
/// `--report`, and the tests' interface. An example for the real arm says
/// what it needs ([`REAL_ARM`]); any other fails.
#[test]
fn every_can_example_runs_as_written() {
    let _vcan = one_at_a_time();
    let root = workspace();
    let rtarmd = rtarmd_bin();
    let mut sources = extract::markdown_commands(&root);
    for (name, bin) in [("rtarmd --help", rtarmd.clone()), ("rtarm-sim --help", sim_bin())] {
        let help = extract::help_text(&bin, &["--help"]);
        if name == "rtarmd --help" {
            assert!(
                help.contains("such as the emulated guest of scripts/vcan-vm, add --time-scale 5"),
                "{help}"
            );
        }
        sources.push((name.to_string(), extract::help_examples(&help)));
    }
    let (mut sims, mut masters) = (Vec::new(), Vec::new());
    for (source, commands) in &sources {
        for command in commands {
            match extract::can_command(command) {
                Some(("rtarm-sim", args)) => sims.push((command.clone(), source.clone(), args)),
                Some((_, args)) if args.iter().any(|a| a == "--simulation") => {
                    masters.push(Master::new(command, args));
                }
                Some(_) => {
                    let (_, why) = REAL_ARM
                        .iter()
                        .find(|(p, _)| command.starts_with(p))
                        .unwrap_or_else(|| {
                            panic!("{source}: `{command}` needs CAN but is neither run nor in REAL_ARM")
                        });
                    println!("not run  {source}: {command}\n         ({why})");
                }
                None => {}
            }
        }
    }
    // Shown more than once, run once.
    let mut seen = std::collections::HashSet::new();
    sims.retain(|(command, _, _)| seen.insert(command.clone()));
    masters.retain(|m| seen.insert(m.command.clone()));
    let plain = |args: &[String]| {
        !args.iter().any(|a| {
            a.starts_with("--drop")
                || a.starts_with("--delay")
                || a.starts_with("--drive-fault")
                || a.starts_with("--bus-off")
                || a.starts_with("--heartbeat-stop")
        })
    };
    let arm_of = |args: &[String]| root.join(flag(args, "--arm").unwrap()).canonicalize().unwrap();
    let mut masters_run = vec![false; masters.len()];
    let mut runs = 0;
    // The drives of an arm on as many interfaces as the master's buses.
    let drives =
        |args: &[String], m: &Master| arm_of(args) == m.arm && flags(args, "--iface").len() == m.buses;
    // Each simulator example with the first plain master of its drives...
    for (command, source, args) in &sims {
        let arm = arm_of(args);
        // (drives shown only with a program: that one)
        let m = masters
            .iter()
            .position(|m| drives(args, m) && m.run.is_none())
            .or_else(|| masters.iter().position(|m| drives(args, m)))
            .unwrap_or_else(|| {
                panic!(
                    "{source}: `{command}`: no rtarmd example drives {} on as many buses",
                    arm.display()
                )
            });
        masters_run[m] |= plain(args);
        println!("run  {source}: {command}\n     with {}", masters[m].command);
        run_example(&format!("example-{runs}"), args, &masters[m]);
        runs += 1;
    }
    // ...and every other master with the first plain simulator of its arm.
    for (_, master) in masters.iter().enumerate().filter(|(m, _)| !masters_run[*m]) {
        let (command, _, args) = sims
            .iter()
            .find(|(_, _, args)| plain(args) && drives(args, master))
            .unwrap_or_else(|| panic!("`{}`: no plain rtarm-sim example of its arm", master.command));
        println!("run  {}\n     with {command}", master.command);
        run_example(&format!("example-{runs}"), args, master);
        runs += 1;
    }
    println!(
        "{runs} runs: {} rtarm-sim and {} rtarmd examples",
        sims.len(),
        masters.len()
    );
}

/// `--time-scale` of the examples in the guest, what rtarmd's help and the
/// daemon files say: a cycle of at least [`EXAMPLE_CYCLE_MS`] of wall clock
/// (5 for the palletizer's 10 ms, 10 for 5 ms, 25 for the Delta's 2 ms; at
/// 25 ms the six-axis simulators answered late); five times that in a
/// second run of one whose loop fell behind.
const EXAMPLE_TIME_SCALE: u32 = 5;
const EXAMPLE_CYCLE_MS: f64 = 50.0;
const RETRY_FACTOR: u32 = 5;

/// One rtarm-sim example (`sim_args`, as written) against `master`: see
/// [`every_can_example_runs_as_written`]. If its loop fell behind, once
/// more with five times the time to spare ([`again_if_fell_behind`]).
fn run_example(name: &str, sim_args: &[String], master: &Master) {
    let scale = EXAMPLE_TIME_SCALE.max((EXAMPLE_CYCLE_MS / master.period_ms).ceil() as u32);
    again_if_fell_behind(name, |attempt| {
        let scale = if attempt == 1 { scale } else { RETRY_FACTOR * scale };
        run_example_at(&format!("{name}-{attempt}"), sim_args, master, scale)
    });
}

/// `attempt(1)`; if it panicked with [`FELL_BEHIND`] (a stop on missing
/// TPDOs or overruns where none was due, counters that were to stay zero,
/// or a measure missed in a run with TPDOs missing: [`or_fell_behind`]),
/// `attempt(2)`, said in the output. What the test claims must hold
/// then: a fault of the code shows in both runs, a stall of the emulated
/// guest on a loaded VM seldom twice.
fn again_if_fell_behind(what: &str, attempt: impl Fn(u32)) {
    use std::sync::atomic::Ordering::Relaxed;
    SCALE.store(TIME_SCALE, Relaxed);
    let first = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| attempt(1)));
    let Err(panic) = first else { return };
    let message = panic
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| panic.downcast_ref::<&str>().copied())
        .unwrap_or("");
    if !message.starts_with(FELL_BEHIND) && !exited_behind(message) {
        std::panic::resume_unwind(panic);
    }
    println!("{what}: {message}: once more, at --time-scale {RETRY_SCALE}");
    SCALE.store(RETRY_SCALE, Relaxed);
    attempt(2);
    SCALE.store(TIME_SCALE, Relaxed);
}

/// [`run_example`] with rtarmd's `--time-scale` at `scale`.
fn run_example_at(name: &str, sim_args: &[String], master: &Master, scale: u32) {
    let dir = scratch(name);
    let iface = iface();
    let swap = |w: &String| if w == "vcan0" { iface.clone() } else { w.clone() };
    let sim_args: Vec<String> = sim_args.iter().map(swap).collect();
    let mut daemon_args: Vec<String> = master.args.iter().map(swap).collect();
    match daemon_args.iter().position(|w| w == "--state-dir") {
        Some(i) => daemon_args[i + 1] = dir.display().to_string(),
        None => daemon_args.extend(["--state-dir".to_string(), dir.display().to_string()]),
    }
    let report = dir.join("report.json");
    daemon_args.extend([
        "--time-scale".to_string(),
        scale.to_string(),
        "--iface-override".to_string(),
    ]);
    daemon_args.push(format!("vcan0={iface}"));
    daemon_args.extend(["--report".to_string(), report.display().to_string()]);
    let sim_refs: Vec<&str> = sim_args.iter().map(String::as_str).collect();
    let daemon_refs: Vec<&str> = daemon_args.iter().map(String::as_str).collect();

    // The drives it names (default 1..=N).
    let mut sim = Proc::spawn("rtarm-sim", &sim_bin(), &sim_refs, PATIENCE);
    sim.wait_for("rtarm-sim: ", &[]);
    let first = sim
        .lines()
        .into_iter()
        .find(|l| l.contains("rtarm-sim: "))
        .unwrap();
    // Each interface's drives (one --nodes per --iface when several; the
    // default 1..=N on the one).
    let ifaces = flags(&sim_args, "--iface");
    let lists: Vec<Vec<u8>> = flags(&sim_args, "--nodes")
        .iter()
        .map(|list| list.split(',').map(|n| n.parse().unwrap()).collect())
        .collect();
    let groups: Vec<(&str, Vec<u8>)> = match (ifaces.as_slice(), lists.is_empty()) {
        ([one], true) => {
            let axes: u8 = first
                .split(" axes")
                .next()
                .unwrap()
                .rsplit('(')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            vec![(*one, (1..=axes).collect())]
        }
        ([one], false) => vec![(*one, lists.concat())],
        (several, _) => several.iter().copied().zip(lists).collect(),
    };
    let nodes: Vec<u8> = groups.iter().flat_map(|(_, n)| n.iter().copied()).collect();
    let drive_states = || -> Vec<State> { groups.iter().flat_map(|(i, n)| drive_states_on(i, n)).collect() };
    let named: Vec<String> = nodes.iter().map(|n| n.to_string()).collect();
    for id in &named {
        assert!(
            first.contains(&format!("nodes {id} ")) || first.contains(&format!(", {id} ")),
            "node {id} not in {first:?}"
        );
    }
    // A program's repetitions are one wait: as long as time is slowed.
    let patience = PATIENCE * scale.div_ceil(EXAMPLE_TIME_SCALE);
    let mut d = Proc::spawn("rtarmd", &rtarmd_bin(), &daemon_refs, patience);
    d.wait_for("rtarmd: every axis enabled, holding", &[&sim]);

    let fault = flag(&sim_args, "--drive-fault");
    let bus_off = flag(&sim_args, "--bus-off");
    let period = master.period_ms / 1e3;
    let sim_lines = if let Some(spec) = fault {
        // T:CODE@NODE: every axis stops at T for that EMCY (the earliest
        // of the example's faults: its heartbeat stop comes later).
        let (t, rest) = spec.split_once(':').unwrap();
        let (code, node) = rest.split_once('@').unwrap();
        let node: u8 = node.parse().unwrap();
        let axis = nodes.iter().position(|&n| n == node).unwrap() + 1;
        let (r, _) = exits_with(d, &report, 3);
        let cause = r["cause"].as_str().unwrap();
        if !cause.starts_with(&format!("axis {axis}: EMCY {code}")) {
            fell_behind(&r);
        }
        assert!(cause.starts_with(&format!("axis {axis}: EMCY {code}")), "{cause}");
        let states = drive_states();
        for (n, s) in nodes.iter().zip(&states) {
            let expected = if *n == node {
                State::Fault
            } else {
                State::SwitchOnDisabled
            };
            assert_eq!(*s, expected, "node {n}: {states:?}");
        }
        let sim_lines = stop_sim(sim);
        let at = time_of(&sim_lines, &format!("node {node}: drive fault {code}"));
        let t: f64 = t.parse().unwrap();
        assert!(
            (at - t).abs() <= period + 1e-9,
            "fault at {at} s, the example says {t} s"
        );
        sim_lines
    } else if let Some(t) = bus_off {
        let (r, _) = exits_with(d, &report, 3);
        if r["cause"] != "bus 1: CAN controller bus-off" {
            fell_behind(&r);
        }
        assert_eq!(r["cause"], "bus 1: CAN controller bus-off", "{r}");
        assert_eq!(drive_states(), vec![State::SwitchOnDisabled; nodes.len()]);
        let sim_lines = stop_sim(sim);
        let at = time_of(&sim_lines, "bus-off error frame sent");
        let t: f64 = t.parse().unwrap();
        assert!(
            (at - t).abs() <= period + 1e-9,
            "bus-off at {at} s, the example says {t} s"
        );
        sim_lines
    } else {
        match &master.run {
            // The program to its end, then SIGTERM.
            Some((name, _, _)) => {
                d.wait_for(&format!("rtarmd: program {name}: done, holding its end"), &[&sim])
            }
            // Held for 100 cycles of wall clock (the lost and delayed
            // TPDOs of the fault examples among them), then SIGTERM.
            None => std::thread::sleep(Duration::from_secs_f64(100.0 * period * f64::from(scale))),
        }
        d.signal("-TERM");
        let (r, _) = exits_with(d, &report, 0);
        assert_eq!(r["cause"], "stop requested", "{r}");
        assert!(count(&r, "running_cycles") >= 75, "{r}");
        assert_eq!(drive_states(), vec![State::SwitchOnDisabled; nodes.len()]);
        let sim_lines = stop_sim(sim);
        let stats = sim_lines.iter().find(|l| l.contains("stopped after")).unwrap();
        let number = |what: &str| -> u64 {
            stats
                .split(what)
                .nth(1)
                .unwrap()
                .trim()
                .split([',', ' '])
                .next()
                .unwrap()
                .parse()
                .unwrap()
        };
        if flag(&sim_args, "--drop").is_some() {
            assert!(number("dropped ") > 0, "{stats}");
        }
        if flag(&sim_args, "--delay").is_some() {
            assert!(number("delayed ") > 0, "{stats}");
        }
        if flag(&sim_args, "--drop").is_some() || flag(&sim_args, "--delay").is_some() {
            assert!(count(&r, "missing_tpdos") + count(&r, "late_tpdos") > 0, "{r}");
        }
        if let Some((name, repetitions, learns)) = &master.run {
            // Every repetition reported, tracking within PROGRAM_RMSE; one
            // that learns ends lower than it began.
            let reps = r["repetitions"].as_array().unwrap();
            assert_eq!(reps.len() as u64, *repetitions, "{r}");
            let rmse: Vec<f64> = reps
                .iter()
                .map(|rep| rep["rmse_system"].as_f64().unwrap())
                .collect();
            println!("program {name}: system RMSE per repetition {rmse:?}");
            for (i, rep) in reps.iter().enumerate() {
                assert_eq!(rep["program"], name.as_str());
                assert_eq!(rep["repetition"], i + 1);
                assert!(
                    or_fell_behind(rmse[i] < program_rmse(&master.arm), &[&r]),
                    "repetition {}: system RMSE {}",
                    i + 1,
                    rmse[i]
                );
            }
            if *learns {
                assert!(
                    or_fell_behind(rmse[rmse.len() - 1] < rmse[0], &[&r]),
                    "learning: {rmse:?}"
                );
            }
        }
        sim_lines
    };
    // The period: the example's --period (default 1 ms) until the master's
    // 0x1006 set its own.
    let default_ms: f64 = flag(&sim_args, "--period").map_or(1.0, |p| p.parse().unwrap());
    let set = format!(
        "the master set the cycle period 0x1006 = {:.0} µs: the plant steps",
        master.period_ms * 1e3
    );
    let line = sim_lines
        .iter()
        .find(|l| l.contains(&set))
        .unwrap_or_else(|| panic!("no {set:?} in:\n{}", sim_lines.join("\n")));
    let was: f64 = line
        .split("(was ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(
        (was - default_ms).abs() < 1e-9,
        "{line}: the example's --period is {default_ms} ms"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// rtarmd runs the simulator file's learning program twice with one state
/// directory: the first run learns from zero and keeps the input; the
/// second restores it and its first repetition starts where the first run
/// ended (system RMSE at most 1.1 × its last), learned from 4; it is
/// stopped after that repetition.
#[test]
fn what_a_program_learned_survives_a_restart_of_rtarmd() {
    let _vcan = one_at_a_time();
    again_if_fell_behind("what_a_program_learned_survives_a_restart_of_rtarmd", |attempt| {
        let dir = scratch(&format!("learned-{attempt}"));
        // The daemon file's 10 ms at 50 ms of wall clock, or 5× slower.
        let slower = if attempt == 1 { 1 } else { RETRY_FACTOR };
        let scale = (slower * EXAMPLE_TIME_SCALE).to_string();
        let iface = iface();
        // `until`: the line after which rtarmd is stopped.
        let run = |expect: &str, until: &str| -> serde_json::Value {
            let sim = Proc::spawn(
                "rtarm-sim",
                &sim_bin(),
                &[
                    "--iface",
                    &iface,
                    "--arm",
                    "config/arms/palletizer.toml",
                    "--period",
                    "10",
                ],
                PATIENCE,
            );
            let report = dir.join("report.json");
            let (state, report_arg) = (dir.display().to_string(), report.display().to_string());
            let args = [
                "--config",
                "config/rtarmd.sim.toml",
                "--simulation",
                "--time-scale",
                &scale,
                "--iface-override",
                &iface,
                "--state-dir",
                &state,
                "--run",
                "pick",
                "--report",
                &report_arg,
            ];
            let mut d = Proc::spawn("rtarmd", &rtarmd_bin(), &args, PATIENCE * slower);
            d.wait_for(expect, &[&sim]);
            d.wait_for(until, &[&sim]);
            d.signal("-TERM");
            let (r, _) = exits_with(d, &report, 0);
            stop_sim(sim);
            r
        };
        let file = dir.join("rtarmd.sim.pick.ct.10000us.ilc");
        let first = run(
            &format!(
                "rtarmd: program pick: learns from zero, kept in {}",
                file.display()
            ),
            "rtarmd: program pick: done, holding its end",
        );
        assert!(file.is_file(), "{}", file.display());
        // Only the first repetition after the restart is judged: stopped after it.
        let second = run(
            &format!(
                "rtarmd: program pick: learned input restored from {} (3 repetitions)",
                file.display()
            ),
            "rtarmd: program pick repetition 1/3:",
        );
        let rmse = |r: &serde_json::Value, i: usize| r["repetitions"][i]["rmse_system"].as_f64().unwrap();
        println!(
            "first run {:.3e} {:.3e} {:.3e}; after the restart {:.3e}",
            rmse(&first, 0),
            rmse(&first, 1),
            rmse(&first, 2),
            rmse(&second, 0)
        );
        assert!(
            or_fell_behind(rmse(&second, 0) <= 1.1 * rmse(&first, 2), &[&first, &second]),
            "{first}\n{second}"
        );
        assert_eq!(second["repetitions"][0]["learned_from"], 4, "{second}");
        let _ = std::fs::remove_dir_all(dir);
    });
}

/// Reloads over vcan while a program runs: the daemon file (the tests' 1 ms
/// file, time scaled) is rewritten CT → FED → IJC → CT ... and rtarmd sent
/// SIGHUP 100 times, each 22 cycles after the last reload's law came in (a
/// reload takes over in 20: one sent sooner waits, and one sent while it
/// waits replaces it, `a_reload_waiting_for_the_last_to_take_over_is_replaced_by_the_next`
/// in tests/reload.rs); every reload is accepted and in control at a cycle
/// boundary, each in the report with its own cycle, all before the program
/// ends; none causes an overrun (none within 3 cycles of a swap) or a
/// torque step beyond the largest of the 100 cycles before it plus 1 % of
/// the torque limit, and the program (Khosla's T1 on joint 2, 0.3 rad out
/// and back in 0.6 s, five times) completes within the bound of the worst
/// of the three laws (IJC alone on
/// the S-curve at 1 ms: 1.7e-2 rad in process, `cargo test -p rtarm-daemon
/// --test reload -- --nocapture`). A broken file in between is refused and
/// the law runs on. The 90th brings new torque and velocity limits and
/// heartbeat times: each drive is written them over SDO, and they are read
/// back, while the program runs, and neither side misses the other.
#[test]
fn reloads_switch_the_law_while_a_program_runs() {
    let _vcan = one_at_a_time();
    again_if_fell_behind("reloads_switch_the_law_while_a_program_runs", |_| {
        let dir = scratch("reload");
        let file = daemon_file(&dir);
        let base = std::fs::read_to_string(&file).unwrap();
        let program =
            "[[program]]\nname = \"out\"\ntrajectory = \"t1:0.3@0.6s\"\nrepetitions = 5\ndwell_ms = 20\n";
        let write = |scheme: &str, broken: bool, limits: &str| {
            let mut text = base
                .replace("scheme = \"ct\"", &format!("scheme = \"{scheme}\""))
                .replace(
                    "following_error = 0.05",
                    &format!("following_error = 0.05\n{limits}"),
                );
            if !limits.is_empty() {
                // With the limits, a heartbeat twice as long.
                text = text.replace(
                    "[heartbeat]\nperiod_ms = 20\ntimeout_ms = 60",
                    "[heartbeat]\nperiod_ms = 40\ntimeout_ms = 120",
                );
            }
            // Before the first table.
            let at = text.find("\n[").unwrap();
            text.insert_str(at + 1, "[gains]\nomega = 40.0\n");
            text.push_str(program);
            if broken {
                text.push_str("period_ms = 2.0\n");
            }
            std::fs::write(&file, text).unwrap();
        };
        write("ct", false, "");
        let sim = start_sim(&[]);
        let (mut d, report) = start_daemon_on(&dir, &file, &["--run", "out"]);
        d.wait_for("rtarmd: program out: started", &[&sim]);
        let schemes = ["ct", "fed", "ijc"];
        for k in 1..=100 {
            if k == 50 {
                // Broken: refused, the law runs on.
                write("ct", true, "");
                d.signal("-HUP");
                d.wait_for("rtarmd: reload refused, the running law goes on", &[&sim]);
            }
            // From the 90th on, new drive limits and heartbeat times
            // (written at the 90th).
            let limits = if k >= 90 {
                "torque = [72.0, 125.0, 87.0]\nvelocity = 2.5"
            } else {
                ""
            };
            write(schemes[k % 3], false, limits);
            d.signal("-HUP");
            d.wait_for_count(IN_CONTROL, k, &[&sim]);
            std::thread::sleep(Duration::from_millis(22 * period_ms()));
        }
        d.wait_for("rtarmd: program out: done, holding its end", &[&sim]);
        d.signal("-TERM");
        let (r, lines) = exits_with(d, &report, 0);
        stop_sim(sim);
        // Written to every drive over SDO and read back, while it ran.
        assert!(
            lines.iter().any(|l| l.contains(
                "rtarmd: reload: every drive holds the values written to it (read back) from cycle"
            )),
            "{}",
            lines.join("\n")
        );
        let reloads = r["reloads"].as_array().unwrap();
        let accepted: Vec<_> = reloads.iter().filter(|x| x["accepted"] == true).collect();
        assert_eq!((reloads.len(), accepted.len()), (101, 100), "{r}");
        // Each with its own cycle, in order.
        let cycles: Vec<_> = accepted
            .iter()
            .map(|x| x["in_control_from_cycle"].as_u64())
            .collect();
        assert!(
            cycles.windows(2).all(|w| w[0].is_some() && w[0] < w[1]),
            "{r}\ncycles: {cycles:?}"
        );
        let done = lines.iter().position(|l| l.contains("rtarmd: program out: done"));
        let last_in = lines.iter().rposition(|l| l.contains(IN_CONTROL));
        assert!(last_in < done, "the program ended before the last reload came in");
        let refused: Vec<_> = reloads.iter().filter(|x| x["accepted"] == false).collect();
        let why = refused[0]["message"].as_str().unwrap();
        assert!(
            why.contains("rtarmd.toml:") && why.contains("unknown field `period_ms`"),
            "{why}"
        );
        // No overrun within 3 cycles of a swap (the emulated guest may stall
        // elsewhere: those are printed, not put down to reloads).
        println!(
            "overruns: {} in all, {} after a swap",
            r["overruns"], r["reload_overruns"]
        );
        assert!(or_fell_behind(count(&r, "reload_overruns") == 0, &[&r]), "{r}");
        let excess = r["reload_step_excess"].as_f64().unwrap();
        println!("100 reloads: largest torque step beyond the 100 cycles before: {excess:.4} N·m");
        assert!(or_fell_behind(excess <= 0.01 * 72.16, &[&r]), "{excess}");
        let reps = r["repetitions"].as_array().unwrap();
        assert_eq!(reps.len(), 5, "{r}");
        for rep in reps {
            let rmse = rep["rmse_system"].as_f64().unwrap();
            println!("repetition {}: system RMSE {rmse:.3e}", rep["repetition"]);
            assert!(or_fell_behind(rmse < 2e-2, &[&r]), "{rep}");
        }
        let _ = std::fs::remove_dir_all(dir);
    });
}

/// What rtarmd says once a reload's law is in control.
const IN_CONTROL: &str = "rtarmd: reload: the new law is in control from cycle";

/// This build's `rtarm` (the CLI), next to the test binary's target
/// directory (`cargo test --workspace` builds it).
fn rtarm_cli() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().and_then(Path::parent).unwrap().join("rtarm");
    assert!(
        bin.is_file(),
        "{} missing: build the workspace first (cargo build -p rtarm-cli)",
        bin.display()
    );
    bin
}

/// `rtarm ARGS --socket SOCKET`: its stdout, exit 0 required.
fn rtarm(args: &[&str], socket: &Path) -> String {
    let out = std::process::Command::new(rtarm_cli())
        .args(args)
        .arg("--socket")
        .arg(socket)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "rtarm {args:?}: {}\n{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// The status socket while the loop runs over vcan: `rtarm status --json`
/// answers (state, scheme, wake-up latency, drive states), and a raw
/// client's 20 requests in a row are answered within 10 ms at the median,
/// without waiting on the loop (most within the cycle of the one before); `rtarm run` plays a program
/// and the status shows its last repetition; `rtarm reload` and `rtarm
/// stop` do what SIGHUP and SIGTERM do. With a client that connects and
/// says nothing and one that sends garbage, the loop never overruns and
/// no stop comes. Answer times and counters depend on the machine too: a
/// run where they fail is run once more ([`again_if_fell_behind`]).
#[test]
fn the_status_socket_answers_while_the_loop_runs() {
    let _vcan = one_at_a_time();
    again_if_fell_behind("status socket", status_socket_while_the_loop_runs);
}

fn status_socket_while_the_loop_runs(attempt: u32) {
    use std::io::{BufRead, BufReader, Write};
    use std::os::unix::net::UnixStream;
    let dir = scratch(&format!("status-{attempt}"));
    let file = daemon_file(&dir);
    let mut text = std::fs::read_to_string(&file).unwrap();
    text.push_str("[[program]]\nname = \"out\"\ntrajectory = \"t1:0.2@0.3s\"\ndwell_ms = 20\n");
    std::fs::write(&file, text).unwrap();
    // On tmpfs: the guest's /tmp is the host's over 9p, where a Unix
    // socket cannot be bound (ENXIO).
    let socket = PathBuf::from("/run").join(format!("rtarm-e2e-{}-{attempt}.sock", std::process::id()));
    let sim = start_sim(&[]);
    let socket_arg = socket.display().to_string();
    let csv = dir.join("telemetry.csv");
    let csv_arg = csv.display().to_string();
    let (mut d, report) = start_daemon_on(&dir, &file, &["--socket", &socket_arg, "--telemetry", &csv_arg]);
    d.wait_for("rtarmd: every axis enabled, holding", &[&sim]);
    // A silent client and a garbage one, left connected.
    let _silent =
        UnixStream::connect(&socket).unwrap_or_else(|e| panic!("{}: {e}\n{}", socket.display(), d.dump()));
    let mut garbage = UnixStream::connect(&socket).unwrap();
    garbage.write_all(b"\x00\x01 not a request\n{{{\n").unwrap();

    let status: serde_json::Value = serde_json::from_str(&rtarm(&["status", "--json"], &socket)).unwrap();
    println!("status: {status}");
    assert_eq!(status["state"], "running", "{status}");
    assert_eq!(status["scheme"], "ct", "{status}");
    assert_eq!(status["time_scale"], time_scale() as f64, "{status}");
    assert!(status["latency_us"]["samples"].as_u64().unwrap() > 0, "{status}");
    assert_eq!(
        status["drive_states"],
        serde_json::json!(["OperationEnabled", "OperationEnabled", "OperationEnabled"]),
        "{status}"
    );
    assert!(status["program"].is_null(), "{status}");
    let human = rtarm(&["status"], &socket);
    assert!(human.starts_with("state running, scheme ct"), "{human}");

    // Answers from a raw client: within 10 ms at the median of 20 in a
    // row, and not waiting on the loop (most come within the cycle of the
    // one before).
    let client = UnixStream::connect(&socket).unwrap();
    client.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut writer = client.try_clone().unwrap();
    let mut reader = BufReader::new(client);
    let (mut times, cycles): (Vec<f64>, Vec<u64>) = (0..20)
        .map(|_| {
            let t0 = std::time::Instant::now();
            writer.write_all(b"{\"cmd\":\"status\"}\n").unwrap();
            let mut line = String::new();
            reader.read_line(&mut line).unwrap();
            let answer: serde_json::Value =
                serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line}"));
            assert_eq!(answer["ok"], true, "{line}");
            (
                t0.elapsed().as_secs_f64() * 1e3,
                answer["cycle"].as_u64().unwrap(),
            )
        })
        .unzip();
    let same_cycle = cycles.windows(2).filter(|w| w[0] == w[1]).count();
    times.sort_by(f64::total_cmp);
    println!(
        "status answers: median {:.2} ms, slowest {:.2} ms (20 requests, wall-clock cycle {} ms); \
         {same_cycle} of 19 in the cycle of the one before",
        times[10],
        times[19],
        period_ms()
    );
    assert!(cycles.windows(2).all(|w| w[0] <= w[1]), "{cycles:?}");
    if same_cycle < 10 || times[10] >= 10.0 {
        panic!("{FELL_BEHIND}: status answers took {times:?} ms, cycles {cycles:?}");
    }

    // A program through the socket; a wrong one refused.
    let out = std::process::Command::new(rtarm_cli())
        .args(["run", "nope", "--socket", &socket_arg])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no program named \"nope\" (programs: out)"));
    assert!(rtarm(&["run", "out", "--repetitions", "2"], &socket).contains("program out asked for"));
    d.wait_for("rtarmd: program out: done, holding its end", &[&sim]);
    let status: serde_json::Value = serde_json::from_str(&rtarm(&["status", "--json"], &socket)).unwrap();
    assert_eq!(status["last_repetition"]["repetition"], 2, "{status}");
    assert_eq!(status["last_repetition"]["of"], 2, "{status}");
    assert!(rtarm(&["reload"], &socket).contains("nothing to change"));
    let status: serde_json::Value = serde_json::from_str(&rtarm(&["status", "--json"], &socket)).unwrap();
    assert_eq!(status["last_reload"]["accepted"], true, "{status}");
    assert_eq!(status["last_reload"]["message"], "nothing to change", "{status}");
    assert!(rtarm(&["stop"], &socket).contains("stopping"));
    let (r, _) = exits_with(d, &report, 0);
    stop_sim(sim);
    assert_eq!(r["repetitions"].as_array().unwrap().len(), 2, "{r}");
    assert!(!socket.exists(), "the socket goes with rtarmd");
    // The RT thread never overran with the clients connected; TPDOs come
    // from the simulator, which shares the guest's two CPUs: a few in a
    // hundred may miss their cycle there, never enough for a stop.
    let (overruns, missing) = (count(&r, "overruns"), count(&r, "missing_tpdos"));
    if overruns > 0 || 100 * missing > count(&r, "cycles") {
        panic!(
            "{FELL_BEHIND}: with the clients connected, overruns {overruns}, TPDOs missing {missing} of {} cycles",
            r["cycles"]
        );
    }
    // Telemetry: a row per cycle, none dropped, the program's repetitions
    // among them (phase 3), error = q_d − q.
    let t = &r["telemetry"];
    assert_eq!(t["dropped"], 0, "{r}");
    assert_eq!(t["records"], r["cycles"], "{r}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len() as u64, count(&r, "cycles"));
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("{name}: {header:?}"))
    };
    let (phase, q2, qd2, e2) = (col("phase"), col("q2"), col("q_desired2"), col("error2"));
    assert_eq!(
        rows.iter().filter(|r| r[phase] == 3.0).count(),
        2 * 301,
        "two repetitions of 0.3 s at 1 ms"
    );
    assert!(rows.iter().all(|r| (r[qd2] - r[q2] - r[e2]).abs() < 1e-6));
    let _ = std::fs::remove_dir_all(dir);
}

/// Largest system RMSE (rad) of a repetition of the CSP program below over
/// vcan: the emulated guest measured 9.2e-4 (in process, the rig of
/// tests/modes.rs, 1.22e-3 for T1 of 0.3 rad in 0.6 s: the emulated drives'
/// own CSP loop); 5× that.
const CSP_PROGRAM_RMSE: f64 = 5e-3;

/// CSP end to end (`[drives] mode = "csp"`): the tests' 1 ms file with
/// omega 40, rtarmd brings rtarm-sim's drives up in cyclic synchronous
/// position, holds where they were enabled, runs Khosla's T1 on joint 2
/// (0.15 rad out and back in 0.4 s: at --time-scale 35 its repetition
/// takes 14 s) from the hold with the model torque in 0x60B2, within
/// [`CSP_PROGRAM_RMSE`], and on
/// SIGTERM SS1 brings it to rest and every drive is disabled; afterwards
/// the drives show mode 8 and RPDO1 = controlword + target position 0x607A
/// + torque offset 0x60B2, read back by SDO.
#[test]
fn csp_holds_runs_a_program_and_stops_every_drive() {
    let _vcan = one_at_a_time();
    again_if_fell_behind("csp_holds_runs_a_program_and_stops_every_drive", |_| {
        let dir = scratch("csp");
        let file = daemon_file(&dir);
        let mut text = std::fs::read_to_string(&file)
            .unwrap()
            .replace("[drives]\n", "[drives]\nmode = \"csp\"\n");
        // Before the first table.
        let at = text.find("\n[").unwrap();
        text.insert_str(at + 1, "[gains]\nomega = 40.0\n");
        text.push_str(
            "[[program]]\nname = \"out\"\ntrajectory = \"t1:0.15@0.4s\"\nrepetitions = 1\ndwell_ms = 20\n",
        );
        std::fs::write(&file, text).unwrap();
        let sim = start_sim(&[]);
        let (mut d, report) = start_daemon_on(&dir, &file, &["--run", "out"]);
        d.wait_for(
            "rtarmd: drive mode CSP (cyclic synchronous position, 0x6060 = 8)",
            &[&sim],
        );
        d.wait_for("rtarmd: every axis enabled, holding", &[&sim]);
        d.wait_for("rtarmd: program out: done, holding its end", &[&sim]);
        d.signal("-TERM");
        let (r, lines) = exits_with(d, &report, 0);
        assert_eq!(r["cause"], "stop requested", "{r}");
        assert_eq!(r["enabled"], true, "{r}");
        let reps = r["repetitions"].as_array().unwrap();
        assert_eq!(reps.len(), 1, "{r}");
        for rep in reps {
            let rmse = rep["rmse_system"].as_f64().unwrap();
            println!("CSP repetition {}: system RMSE {rmse:.3e}", rep["repetition"]);
            assert!(rmse < CSP_PROGRAM_RMSE, "{rep}");
        }
        let e = r["max_hold_error"].as_f64().unwrap();
        assert!(
            e < CSP_PROGRAM_RMSE,
            "largest |q_d - q| while running {e} rad; {r}"
        );
        // SS1 from the held end: the drives follow the ramp, 30 cycles.
        assert!(count(&r, "stop_cycles") >= 29, "{r}");
        let e = r["max_stop_error"].as_f64().unwrap();
        assert!(e < HOLD_ERROR, "largest error while stopping {e} rad; {r}");
        assert_eq!(r["drives_disabled"], true, "{r}");
        assert!(
            lines
                .iter()
                .any(|l| l.starts_with("rtarmd: controlled stop, drives disabled (statuswords read back:")),
            "{}",
            lines.join("\n")
        );
        assert_eq!(drive_states(&[1, 2, 3]), [State::SwitchOnDisabled; 3]);
        // The drives' dictionaries: the mode and RPDO1 as mapped.
        let raw = |mux| {
            uploads(&[1, 2, 3], mux)
                .iter()
                .map(Value::raw)
                .collect::<Vec<u32>>()
        };
        assert_eq!(raw(Mux::new(index::MODES_OF_OPERATION, 0)), [8; 3]);
        assert_eq!(raw(Mux::new(0x1600, 0)), [3; 3]);
        assert_eq!(raw(Mux::new(0x1600, 2)), [0x607A_0020; 3]);
        assert_eq!(raw(Mux::new(0x1600, 3)), [0x60B2_0010; 3]);
        stop_sim(sim);
        let _ = std::fs::remove_dir_all(dir);
    });
}
