//! The daemon file: the example loads, bad files are refused with file,
//! line, column and field, and the bus budget refuses layouts that cannot
//! fit the period.

use rtarm_config::setup::GainChoice;
use rtarm_core::control::SchemeKind;
use rtarm_daemon::config::{self, IfaceOverride, RunOptions};

mod common;
use std::path::{Path, PathBuf};

fn config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config")
}

fn parse(text: &str) -> Result<config::HiConfig, String> {
    // Relative arm paths resolve against the file's directory.
    let path = config_dir().join("test.toml");
    config::parse(text, &path, &RunOptions::default()).map_err(|e| e.to_string())
}

#[test]
fn example_loads() {
    let hi = config::load(&config_dir().join("rtarmd.example.toml"), &RunOptions::default()).unwrap();
    assert_eq!(hi.axes.len(), 3);
    assert_eq!(hi.spec.scheme, SchemeKind::ComputedTorque);
    assert_eq!(hi.period.total_micros(), 1000);
    assert_eq!(hi.collect_window.total_micros(), 600);
    assert!(matches!(hi.spec.gains, GainChoice::Bandwidth { omega: 40.0, .. }));
    // Critically damped at 40 rad/s in acceleration units.
    let setup = common::palletizer_setup(&hi);
    assert_eq!(setup.gains.kp.as_slice(), [1600.0; 3]);
    assert_eq!(setup.gains.kd.as_slice(), [80.0; 3]);
    assert_eq!(hi.following_error, vec![0.05; 3]);
    // Three axes at 1 ms need two interfaces (docs/safety.md, the budget).
    assert_eq!(hi.buses.len(), 2);
    assert!(hi.buses.iter().all(|b| b.budget.fits()));
    assert_eq!(hi.axes[1].name, "upper-arm");
    assert_eq!((hi.axes[2].node.raw(), hi.axes[2].bus), (3, 1));
    // The simulator's file: 10 ms, one interface.
    let sim = config::load(&config_dir().join("rtarmd.sim.toml"), &RunOptions::default()).unwrap();
    assert_eq!((sim.period.total_micros(), sim.buses.len()), (10_000, 1));
    assert_eq!(sim.buses[0].iface, "vcan0");
}

#[test]
fn iface_override_applies() {
    let sim = config_dir().join("rtarmd.sim.toml");
    let hi = config::load(&sim, &RunOptions::overrides(vec![IfaceOverride::parse("vcan3")])).unwrap();
    assert_eq!(hi.buses[0].iface, "vcan3");
    let path = config_dir().join("rtarmd.example.toml");
    let e = config::load(&path, &RunOptions::overrides(vec![IfaceOverride::parse("vcan0")])).unwrap_err();
    assert!(
        e.to_string()
            .contains("the file has 2 buses: say which one, OLD=NEW"),
        "{e}"
    );
    let hi = config::load(
        &path,
        &RunOptions::overrides(vec![IfaceOverride::parse("can0=vcan1")]),
    )
    .unwrap();
    assert_eq!(
        (hi.buses[0].iface.as_str(), hi.buses[1].iface.as_str()),
        ("vcan1", "can1")
    );
    let e = config::load(
        &path,
        &RunOptions::overrides(vec![IfaceOverride::parse("can7=vcan1")]),
    )
    .unwrap_err();
    assert!(e.to_string().contains("no [[bus]] has iface \"can7\""), "{e}");
}

const GOOD: &str = r#"
arm = "arms/palletizer.toml"
period_ms = 1.0
scheme = "ct"
[[bus]]
iface = "can0"
nodes = [1, 2]
[[bus]]
iface = "can1"
nodes = [3]
"#;

#[test]
fn defaults_and_arm_gains() {
    let hi = parse(GOOD).unwrap();
    // 0.16 / 1 ms = 160, capped at 80 rad/s.
    assert_eq!(hi.spec.gains, GainChoice::Default);
    assert_eq!(common::palletizer_setup(&hi).gains.kp.as_slice(), [6400.0; 3]);
    assert_eq!(hi.missing_tpdos, 3);
    // scheme pid takes the arm file's Table 5.2 gains, volts per rad,
    // times k_t/R (as a torque drive sees them).
    let hi = parse(&GOOD.replace("\"ct\"", "\"pid\"")).unwrap();
    let setup = common::palletizer_setup(&hi);
    let motor = hi.arm.motors[0].unwrap();
    let k = motor.torque_constant / motor.resistance;
    assert_eq!(setup.gains.kp[0], 222.7 * k);
    assert_eq!(setup.gains.ki[0], 868.6 * k);
    assert_eq!(setup.gains.kd[0], 2.5 * k);
    assert!(
        setup.gains.report.source.contains("[gains.pid]"),
        "{}",
        setup.gains.report.source
    );
}

#[test]
fn errors_say_where() {
    let e = parse(&GOOD.replace("scheme = \"ct\"", "scheme = \"ctt\"")).unwrap_err();
    assert!(
        e.contains("test.toml:4:10: scheme: unknown scheme \"ctt\""),
        "{e}"
    );
    let e = parse(&format!("{GOOD}\nperiod = 2\n")).unwrap_err();
    assert!(
        e.contains("test.toml:") && e.contains("unknown field `period`"),
        "{e}"
    );
    let e = parse(&GOOD.replace("nodes = [3]", "nodes = []")).unwrap_err();
    assert!(e.contains("has 3 joints but the buses list 2 node ids"), "{e}");
    let e = parse(&GOOD.replace("nodes = [1, 2]", "nodes = [1, 1, 200]")).unwrap_err();
    assert!(
        e.contains("bus[1].nodes: node 1 twice") && e.contains("200 is not a node id"),
        "{e}"
    );
    let text = format!("{GOOD}[limits]\nfollowing_error = [0.1, 0.2]\n[gains]\nomega = -1.0\n");
    let e = parse(&text).unwrap_err();
    assert!(e.contains("limits.following_error: 2 values for 3 joints"), "{e}");
    assert!(e.contains("gains.omega: must be a positive number"), "{e}");
    let e = parse(&GOOD.replace("arms/palletizer.toml", "arms/nope.toml")).unwrap_err();
    assert!(
        e.contains("test.toml:2:7: arm: the arm file is not usable"),
        "{e}"
    );
}

/// `[drives] mode`: CST by default; CSP and CSV send 8-byte RPDOs, which
/// the bus budget counts.
#[test]
fn drive_mode_is_cst_unless_the_file_says_csp_or_csv() {
    use rtarm_daemon::layout::CyclicMode;
    assert_eq!(parse(GOOD).unwrap().drive_mode, CyclicMode::Cst);
    for (name, mode) in [
        ("cst", CyclicMode::Cst),
        ("csp", CyclicMode::Csp),
        ("csv", CyclicMode::Csv),
    ] {
        let hi = parse(&format!("{GOOD}[drives]\nmode = \"{name}\"\n")).unwrap();
        assert_eq!(hi.drive_mode, mode);
        // Two axes at 1 ms: 400 worst-case bits of 8-byte RPDOs and
        // heartbeats in the 400 µs after the collect window, just.
        assert!(hi.buses.iter().all(|b| b.budget.fits()), "{name}");
        let rest = hi.buses[0].budget.rest.worst_bits;
        assert_eq!(rest, if mode == CyclicMode::Cst { 320 } else { 400 });
        assert_eq!(hi.controller_config(&[1000; 3], false).unwrap().mode, mode);
    }
    let e = parse(&format!("{GOOD}[drives]\nmode = \"position\"\n")).unwrap_err();
    assert!(
        e.contains("test.toml:12:8: drives.mode: \"position\": say cst (cyclic synchronous torque), csp"),
        "{e}"
    );
    // A longer collect window leaves room for the RPDOs of two axes in CST
    // but not in CSP.
    let tight = format!("{GOOD}[tolerance]\ncollect_fraction = 0.65\n");
    assert!(parse(&tight).is_ok());
    let e = parse(&format!("{tight}[drives]\nmode = \"csp\"\n")).unwrap_err();
    assert!(
        e.contains("bus[1]: 2 axes in CSP on can0 at 1000000 bit/s")
            && e.contains("the RPDOs and rtarmd's heartbeat 400 bits (400 µs) of the 350 µs left")
            && e.contains("at most 1 axes fit"),
        "{e}"
    );
}

#[test]
fn bus_budget_refuses_six_axes_on_one_bus_at_1ms() {
    let one_bus = r#"
arm = "arms/puma560.toml"
period_ms = 1.0
scheme = "ct"
[[bus]]
iface = "can0"
nodes = [1, 2, 3, 4, 5, 6]
"#;
    let e = parse(one_bus).unwrap_err();
    assert!(
        e.contains(
            "test.toml:5:1: bus[1]: 6 axes in CST on can0 at 1000000 bit/s: SYNC and TPDOs need up to 1380 bits \
             (1380 µs) of the 600 µs collect window, the RPDOs and rtarmd's heartbeat 700 bits (700 µs) of \
             the 400 µs left in the 1 ms period"
        ) && e.contains("at most 2 axes fit"),
        "{e}"
    );
    // PUMA 560's six axes fit two buses at 1 Mbit/s and 2 ms (its file
    // gives no torque limits, which rtarmd needs: a test value here).
    let two_buses = r#"
arm = "arms/puma560.toml"
period_ms = 2.0
scheme = "ct"
[limits]
torque = 100.0
velocity = 3.0
[[bus]]
iface = "can0"
nodes = [1, 2, 3]
[[bus]]
iface = "can1"
nodes = [4, 5, 6]
"#;
    let hi = parse(two_buses).unwrap();
    assert_eq!(hi.axes[3].bus, 1);
    assert_eq!(hi.axes[3].node.raw(), 4);
    // Or one bus at a slower period.
    let slower = one_bus.replace("period_ms = 1.0", "period_ms = 4.0").replace(
        "scheme = \"ct\"",
        "scheme = \"ct\"\n[limits]\ntorque = 100.0\nvelocity = 3.0",
    );
    assert!(parse(&slower).is_ok(), "{:?}", parse(&slower));
}

#[test]
fn check_prints_the_delta_with_its_belt_ratio_and_finite_limits() {
    let dir = std::env::temp_dir().join(format!("rtarmd-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("delta.toml");
    let arm = config_dir().join("arms/delta-isir88.toml");
    std::fs::write(
        &file,
        format!(
            "arm = {:?}\nperiod_ms = 2.0\nscheme = \"pd\"\n[[bus]]\niface = \"can0\"\nnodes = [1, 2, 3]\n",
            arm.display().to_string()
        ),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rtarmd"))
        .args(["--config", file.to_str().unwrap(), "--check"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let axes: Vec<&str> = text.lines().filter(|l| l.starts_with("rtarmd: axis ")).collect();
    assert_eq!(axes.len(), 3, "{text}");
    for line in axes {
        assert!(line.contains("gear 12,"), "{line}");
        assert!(line.contains("): mode cst, "), "{line}");
        assert!(!line.contains("inf"), "{line}");
    }
    // The seed 001 gains, motor side times G² = 144, with their source.
    assert!(
        text.contains("gains: [gains.pd] in") && text.contains("kp [316.8000, 316.8000, 316.8000]"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rtarmd --check` names the drive mode of the arm, with what RPDO1
/// carries, and of every axis.
#[test]
fn check_prints_the_drive_mode_per_arm_and_axis() {
    let dir = std::env::temp_dir().join(format!("rtarmd-check-mode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("csp.toml");
    let arm = config_dir().join("arms/palletizer.toml");
    let text = GOOD.replace(
        "\"arms/palletizer.toml\"",
        &format!("{:?}", arm.display().to_string()),
    );
    std::fs::write(&file, format!("{text}[drives]\nmode = \"csp\"\n")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rtarmd"))
        .args(["--config", file.to_str().unwrap(), "--check"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains(
            "rtarmd: drive mode CSP (cyclic synchronous position, 0x6060 = 8): each drive closes its position \
             loop on q_d; RPDO1 controlword + target position 0x607A + torque offset 0x60B2"
        ),
        "{text}"
    );
    let axes: Vec<&str> = text.lines().filter(|l| l.starts_with("rtarmd: axis ")).collect();
    assert_eq!(axes.len(), 3, "{text}");
    for line in axes {
        assert!(line.contains("): mode csp, gear "), "{line}");
    }
    // The 8-byte RPDOs in the budget: 400 of 400 bits after collecting.
    assert!(text.contains("400 of 400 bits for the RPDOs"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_axis_needs_a_finite_torque_limit_and_timeouts_are_positive() {
    let puma = r#"
arm = "arms/puma560.toml"
period_ms = 2.0
scheme = "ct"
[[bus]]
iface = "can0"
nodes = [1, 2, 3]
[[bus]]
iface = "can1"
nodes = [4, 5, 6]
"#;
    let e = parse(puma).unwrap_err();
    assert!(
        e.contains("limits.torque: joint 1 (waist) has no finite torque limit") && e.contains("0x6072"),
        "{e}"
    );
    assert!(
        e.contains("limits.velocity: joint 1 (waist) has no finite velocity limit; rtarmd enforces it and writes it to the drive (0x6080)"),
        "{e}"
    );
    let e = parse(&format!("{GOOD}[drives]\nsdo_timeout_ms = 0\n")).unwrap_err();
    assert!(e.contains("drives.sdo_timeout_ms: must be at least 1 ms"), "{e}");
    let e = parse(&format!("{GOOD}[drives]\nsdo_retries = 11\n")).unwrap_err();
    assert!(e.contains("drives.sdo_retries: must be 0 to 10"), "{e}");
    assert_eq!(parse(GOOD).unwrap().sdo_retries, 2);
}

#[test]
fn heartbeat_defaults_and_bounds() {
    let hi = parse(GOOD).unwrap();
    let s = hi.supervision;
    assert_eq!(
        (
            s.master.raw(),
            s.heartbeat_ms,
            s.timeout_ms,
            s.abort_connection,
            s.quick_stop_option
        ),
        (127, 20, 60, 3, 2),
        "{s:?}"
    );
    let with = |extra: &str| parse(&format!("{GOOD}{extra}"));
    let s = with("[heartbeat]\nmaster_node = 100\nperiod_ms = 50\ntimeout_ms = 250\non_loss = \"fault\"\n")
        .unwrap()
        .supervision;
    assert_eq!(
        (s.master.raw(), s.heartbeat_ms, s.timeout_ms, s.abort_connection),
        (100, 50, 250, 1)
    );
    for (extra, message) in [
        (
            "[heartbeat]\nmaster_node = 2\n",
            "heartbeat.master_node: node 2 is a drive's",
        ),
        (
            "[heartbeat]\nmaster_node = 0\n",
            "heartbeat.master_node: must be a node id, 1 to 127",
        ),
        (
            "[heartbeat]\nperiod_ms = 0\n",
            "heartbeat.period_ms: must be the control period",
        ),
        (
            "[heartbeat]\ntimeout_ms = 30\n",
            "heartbeat.timeout_ms: must be 2 heartbeat periods (40 ms)",
        ),
        (
            "[heartbeat]\non_loss = \"coast\"\n",
            "heartbeat.on_loss: \"coast\": say quick-stop",
        ),
        (
            "[drives]\nquick_stop_option = 9\n",
            "drives.quick_stop_option: a CiA 402 quick stop option code is 0 to 8",
        ),
    ] {
        let e = with(extra).unwrap_err();
        assert!(e.contains(message), "{extra}: {e}");
        // Every error says where.
        assert!(e.contains("test.toml:"), "{e}");
    }
    // A control period longer than the default heartbeat sets it.
    let slow = GOOD.replace("period_ms = 1.0", "period_ms = 50.0");
    assert_ne!(slow, GOOD, "GOOD states its period");
    let s = parse(&slow).unwrap().supervision;
    assert_eq!((s.heartbeat_ms, s.timeout_ms), (50, 150));
}

#[test]
fn velocity_and_position_limits_from_the_daemon_file() {
    let hi = parse(&format!(
        "{GOOD}[limits]\nvelocity = [1.0, 2.0, 2.5]\nposition = [-1.0, 1.0]\n"
    ))
    .unwrap();
    let v: Vec<f64> = hi.axes.iter().map(|a| a.drive.velocity).collect();
    assert_eq!(v, [1.0, 2.0, 2.5]);
    assert!(hi.axes.iter().all(|a| a.drive.position == [-1.0, 1.0]));
    // Without them, the arm file's.
    let hi = parse(GOOD).unwrap();
    assert_eq!(hi.axes[1].drive.position, [-1.2, 1.2]);
    for (extra, message) in [
        (
            "position = [[1.0, -1.0], [0, 1], [0, 1]]",
            "limits.position: every range must be [min, max] with min < max",
        ),
        (
            "position = [[0.0, 1.0]]",
            "limits.position: 1 ranges for 3 joints",
        ),
        (
            "velocity = -1.0",
            "limits.velocity: every value must be a positive number",
        ),
    ] {
        let e = parse(&format!("{GOOD}[limits]\n{extra}\n")).unwrap_err();
        assert!(e.contains(message) && e.contains("test.toml:"), "{extra}: {e}");
    }
}

#[test]
fn a_time_scale_checks_the_budget_on_the_wall_clock() {
    // Three axes at 1 ms on one bus do not fit the wire...
    let one_bus = GOOD.replace(
        "nodes = [1, 2]\n[[bus]]\niface = \"can1\"\nnodes = [3]",
        "nodes = [1, 2, 3]",
    );
    assert!(parse(&one_bus).unwrap_err().contains("at most 2 axes fit"));
    // ...but at 50 times slower they do, and every time in the file stays
    // control time.
    let path = config_dir().join("test.toml");
    let scaled = RunOptions {
        time_scale: 50.0,
        ..RunOptions::default()
    };
    let hi = config::parse(&one_bus, &path, &scaled).unwrap();
    assert_eq!(hi.period.total_micros(), 1000);
    assert_eq!(hi.time_scale, 50.0);
    assert_eq!(hi.buses[0].budget.collect.available_bits, 30_000);
    // The drives get their heartbeat times on the wall clock.
    assert_eq!((hi.supervision.heartbeat_ms, hi.supervision.timeout_ms), (20, 60));
    assert_eq!(hi.supervision.cycle_period_us, 1000);
    for bad in [0.5, f64::NAN, 5000.0] {
        let run = RunOptions {
            time_scale: bad,
            ..RunOptions::default()
        };
        let e = config::parse(GOOD, &path, &run).unwrap_err().to_string();
        assert!(
            e.contains("--time-scale") && e.contains("must be 1 to 1000"),
            "{e}"
        );
    }
    let run = RunOptions {
        time_scale: 1000.0,
        ..RunOptions::default()
    };
    let long = format!("{GOOD}[heartbeat]\ntimeout_ms = 100\n");
    let e = config::parse(&long, &path, &run).unwrap_err().to_string();
    assert!(e.contains("does not fit a drive's consumer time"), "{e}");
}

#[test]
fn time_scale_needs_simulation() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rtarmd"))
        .args([
            "--config",
            config_dir().join("rtarmd.sim.toml").to_str().unwrap(),
            "--time-scale",
            "50",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("only for simulated drives (add --simulation)"), "{e}");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rtarmd"))
        .args([
            "--config",
            config_dir().join("rtarmd.sim.toml").to_str().unwrap(),
            "--time-scale",
            "50",
            "--simulation",
            "--check",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains(
            "rtarmd: time scaled by 50: SYNC every 500 ms of wall clock for a 10 ms control period"
        ),
        "{text}"
    );
}
