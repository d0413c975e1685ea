//! The rtarm-sim command line without a bus: help, argument errors and the
//! message when the CAN interface is missing. Runs anywhere (no vcan
//! needed); the tests with a bus are in vcan_drives.rs.

use std::path::Path;
use std::process::{Command, Output};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rtarm-sim"))
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."))
        .output()
        .expect("run rtarm-sim")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn help_teaches_with_examples() {
    let o = sim(&["--help"]);
    assert!(o.status.success());
    let t = text(&o);
    for needle in [
        "--iface",
        "--arm",
        "--nodes",
        "--drive-fault",
        "--heartbeat-stop",
        "--encoder-glitch",
        "--torque-limit",
        "--drop",
        "--delay",
        "Examples:",
        "rtarm-sim --iface vcan0 --arm config/arms/palletizer.toml",
        "--bus-off",
        "exactly one period per SYNC",
        "the communication cycle period 0x1006",
        "docs/rtarm-sim.eds",
        "scripts/vcan-vm",
    ] {
        assert!(t.contains(needle), "{needle:?} in --help:\n{t}");
    }
}

#[test]
fn missing_interface_says_how_to_get_one() {
    let o = sim(&["--iface", "rtarmnone0", "--arm", "config/arms/palletizer.toml"]);
    assert!(!o.status.success());
    let t = text(&o);
    assert!(t.contains("cannot open CAN interface rtarmnone0"), "{t}");
    // Either "no such interface: ip link add ... type vcan" (kernel with
    // CAN) or "this kernel has no SocketCAN" (kernel without); both name
    // the guest.
    assert!(t.contains("scripts/vcan-vm"), "{t}");
    assert!(t.contains("type vcan") || t.contains("no SocketCAN"), "{t}");
}

#[test]
fn bad_arguments_are_refused_before_touching_the_bus() {
    let arm = "config/arms/palletizer.toml";
    for (args, needle) in [
        (vec!["--nodes", "1,2"], "has 3 axes but 2 node ids"),
        (vec!["--nodes", "1,1,2"], "node 1 twice"),
        (vec!["--nodes", "1,2,200"], "200 is not a node id"),
        (vec!["--drop", "150"], "a percentage is 0..=100"),
        (vec!["--drop", "60", "--delay", "50"], "more than 100 %"),
        (vec!["--delay", "5:0"], "0 SYNCs"),
        (vec!["--fault-frames", "pdo"], "unknown frame class"),
        (vec!["--drive-fault", "1@9"], "node 9 is not one of --nodes"),
        (vec!["--encoder-glitch", "1"], "expected T:COUNTS"),
        (vec!["--period", "0"], "must be a positive number of ms"),
    ] {
        let mut all = vec!["--iface", "rtarmnone0", "--arm", arm];
        all.extend(&args);
        let o = sim(&all);
        let t = text(&o);
        assert!(!o.status.success(), "{args:?} accepted");
        assert!(t.contains(needle), "{args:?}: {needle:?} in\n{t}");
        assert!(
            !t.contains("cannot open CAN interface"),
            "{args:?} checked before the bus:\n{t}"
        );
    }
    let o = sim(&["--iface", "rtarmnone0", "--arm", "config/arms/none.toml"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("none.toml"), "{}", text(&o));
}
