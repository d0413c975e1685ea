//! Reload (SIGHUP, `systemctl reload`): what a re-read daemon file may
//! change while the arm runs, and what needs a restart.
//!
//! The new file is parsed and validated by the same two stages as at start
//! ([`crate::config`]), off the RT thread; then [`changes`] compares it
//! with the running one. Live: the scheme, its gains (the daemon file's
//! `[gains]` or the arm file's `[gains.<scheme>]`) and the following-error
//! limit: a new law is built by the setup stage and handed to the RT
//! thread, which swaps it in bumplessly ([`crate::Controller::reload`]).
//! Live too: the programs (`[[program]]` added, changed, removed): the new
//! list is built off the RT thread and comes in with the law when no
//! program runs ([`crate::Controller::reprogram`]); an unchanged program
//! carries on what it learned. So do the stop (function, timeout) and the
//! TPDO tolerance (missing TPDOs, collect window). The arm's model (inertias, friction,
//! motors, home: an identified file of the same arm) comes in with the law
//! ([`crate::Controller::reload`]). And the torque, velocity and position
//! limits: rtarmd's checks and the law's saturation take them at the swap,
//! and each drive is written its own (0x6072, 0x607D, 0x6080) over SDO
//! while the arm runs, read back ([`crate::limits`]); limits the arm is
//! outside of, or that a program leaves, are refused. The heartbeat times,
//! the drives' reaction to a lost rtarmd (`on_loss`) and their quick stop
//! option go the same way (0x1017, 0x1016, 0x6007, 0x605A), rtarmd beating
//! as often and waiting as long as either the old or the new times need
//! while they are written.
//! In CSP and CSV the drives close the loops and the law is not evaluated
//! (only its torque limits saturate the model torque), and in CSV the gains
//! set rtarmd's position loop at start: a change of them needs a restart.
//! Everything written to the drives at bring-up or fixed by the layout —
//! interfaces, bit rates, node ids, the period, the arm's kinematics
//! (joints, coupling, gear ratios), the drive mode and parameters, the
//! node id the drives watch (`heartbeat.master_node`) —
//! needs a restart, and a file changing any of it is refused
//! with what it changed. A file that does not parse or validate is refused
//! with its errors (file:line:col); the running law goes on either way.
//! A new scheme (or gains that change a program's learning design) also
//! brings the programs' learning designed for the new loop, with that
//! scheme's kept state ([`crate::program::Relearn`]).

use crate::config::{AxisSpec, HiConfig};
use crate::layout::CyclicMode;

/// Whether every axis of `a` and `b` has the same `f`.
fn same_per_axis<T: PartialEq>(a: &HiConfig, b: &HiConfig, f: impl Fn(&AxisSpec) -> T) -> bool {
    a.axes.iter().map(&f).eq(b.axes.iter().map(&f))
}

/// What a reload changes live, in words (empty: nothing to change), or
/// the keys that need a restart.
pub fn changes(running: &HiConfig, new: &HiConfig) -> Result<Vec<String>, Vec<&'static str>> {
    let (a, b) = (running, new);
    let mut restart = Vec::new();
    let mut need = |same: bool, what: &'static str| {
        if !same {
            restart.push(what);
        }
    };
    need(
        a.arm.joint_names == b.arm.joint_names
            && a.arm.model.same_kinematics(&b.arm.model)
            && a.arm
                .actuators
                .iter()
                .map(|x| x.gear_ratio)
                .eq(b.arm.actuators.iter().map(|x| x.gear_ratio)),
        "arm (its joints, coupling or gear ratios)",
    );
    need(a.period == b.period, "period_ms");
    need(
        a.buses
            .iter()
            .map(|x| (&x.iface, x.bitrate))
            .eq(b.buses.iter().map(|x| (&x.iface, x.bitrate))),
        "bus (interfaces, bit rates)",
    );
    need(same_per_axis(a, b, |x| (x.node, x.bus)), "bus.nodes");
    need(
        (a.counts_per_rev, a.enable_timeout, a.sdo_timeout, a.sdo_retries)
            == (b.counts_per_rev, b.enable_timeout, b.sdo_timeout, b.sdo_retries),
        "drives",
    );
    need(
        a.drive_mode == b.drive_mode,
        "drives.mode (written to the drives, 0x6060, and the PDO layout)",
    );
    need(
        a.drive_mode != CyclicMode::Csv || a.csv_position_gain == b.csv_position_gain,
        "gains (in CSV rtarmd's position loop gain K_p / K_d, fixed at start)",
    );
    need(
        a.supervision.master == b.supervision.master,
        "heartbeat.master_node (the node every drive watches)",
    );
    if !restart.is_empty() {
        return Err(restart);
    }
    let mut live = Vec::new();
    let dynamics = |h: &HiConfig| {
        (
            h.arm.path.clone(),
            h.arm.model.clone(),
            h.arm.actuators.clone(),
            h.arm.home.clone(),
            h.arm.motors.clone(),
        )
    };
    if dynamics(a) != dynamics(b) {
        live.push(format!(
            "arm {}: its model (inertias, friction, motors, home) from {}",
            b.arm.name,
            b.arm.path.display()
        ));
    }
    if a.spec.scheme != b.spec.scheme {
        live.push(format!("scheme {} -> {}", a.spec.scheme, b.spec.scheme));
    }
    if a.spec.gains != b.spec.gains || a.arm.gains != b.arm.gains {
        live.push("gains".to_string());
    }
    let per_axis = |h: &HiConfig, f: Shown| -> String {
        let v: Vec<String> = h.axes.iter().map(f).collect();
        format!("[{}]", v.join(", "))
    };
    let drive_limits: [(&str, &str, Shown); 3] = [
        ("limits.torque", "0x6072", |x| format!("{}", x.drive.torque)),
        ("limits.velocity", "0x6080", |x| format!("{}", x.drive.velocity)),
        ("limits.position", "0x607D", |x| format!("{:?}", x.drive.position)),
    ];
    for (key, object, f) in drive_limits {
        let (was, now) = (per_axis(a, f), per_axis(b, f));
        if was != now {
            live.push(format!("{key} {was} -> {now} (written to the drives, {object})"));
        }
    }
    let (x, y) = (&a.supervision, &b.supervision);
    if (x.heartbeat_ms, x.timeout_ms, x.abort_connection)
        != (y.heartbeat_ms, y.timeout_ms, y.abort_connection)
    {
        live.push(format!(
            "heartbeat period {} -> {} ms, timeout {} -> {} ms, on_loss {} -> {} (written to the drives, \
             0x1017, 0x1016, 0x6007)",
            x.heartbeat_ms,
            y.heartbeat_ms,
            x.timeout_ms,
            y.timeout_ms,
            on_loss(x.abort_connection),
            on_loss(y.abort_connection)
        ));
    }
    if x.quick_stop_option != y.quick_stop_option {
        live.push(format!(
            "drives.quick_stop_option {} -> {} (written to the drives, 0x605A)",
            x.quick_stop_option, y.quick_stop_option
        ));
    }
    if !same_programs(a, b) {
        live.push(PROGRAMS.to_string());
    }
    if (a.stop, a.stop_timeout) != (b.stop, b.stop_timeout) {
        live.push(format!(
            "stop {:?} -> {:?}, timeout {} -> {} ms",
            a.stop,
            b.stop,
            a.stop_timeout.total_micros() / 1000,
            b.stop_timeout.total_micros() / 1000
        ));
    }
    if (a.missing_tpdos, a.collect_window) != (b.missing_tpdos, b.collect_window) {
        live.push(format!(
            "tolerance: missing_tpdos {} -> {}, collect window {} -> {} us",
            a.missing_tpdos,
            b.missing_tpdos,
            a.collect_window.total_micros(),
            b.collect_window.total_micros()
        ));
    }
    if a.following_error != b.following_error {
        live.push(format!(
            "limits.following_error {:?} -> {:?}",
            a.following_error, b.following_error
        ));
    }
    Ok(live)
}

/// One axis's value of a limit, as a reload's message shows it.
type Shown = fn(&AxisSpec) -> String;

/// What [`changes`] says when the programs change (the reload's message
/// says how).
pub const PROGRAMS: &str = "programs";

/// Whether `a` and `b` have the same programs, in the same order.
pub fn same_programs(a: &HiConfig, b: &HiConfig) -> bool {
    a.programs.len() == b.programs.len() && a.programs.iter().zip(&b.programs).all(|(x, y)| x.same_as(y))
}

/// Whether every drive keeps its limits (torque, velocity, position) and
/// how it watches rtarmd: nothing to write to the drives.
pub fn same_drive_writes(a: &HiConfig, b: &HiConfig) -> bool {
    same_per_axis(a, b, |x| (x.drive.torque, x.drive.velocity, x.drive.position))
        && a.supervision == b.supervision
}

/// `[heartbeat] on_loss` of an abort connection option code (0x6007).
fn on_loss(code: i16) -> &'static str {
    let named = crate::config::ON_LOSS.iter().find(|(_, c)| *c == code);
    named.map_or("?", |(name, _)| name)
}
