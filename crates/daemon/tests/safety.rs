//! The rows of docs/safety.md, in process: for every fault the palletizer
//! is held, the fault injected into the emulated drives or the plant, and
//! the test checks the stop and the cause rtarmd reports, then reads every
//! drive's state back from the drive itself. It prints the table's numbers
//! (cycles of 1 ms from the fault to its detection, and from detection to
//! every drive disabled): `cargo test -p rtarm-daemon --test safety --
//! --nocapture`.

mod common;

use common::{Rig, running, states};
use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::ds402::State;
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::wire::heartbeat::NmtState;
use rtarm_daemon::{Controller, Mode, StopCause};

type Palletizer =
    Controller<3, common::Dyn, rtarm_core::control::VoltageDrive<rtarm_core::control::Scheme<3>, 3>>;

/// Cycles from the injection to the first cycle out of running, and from
/// there to stopped with every drive's power stage off; the cause, and the
/// drives' states as they report them.
fn through_the_stop(rig: &mut Rig, c: &mut Palletizer) -> (u64, u64, StopCause, Vec<State>) {
    let start = c.counters().cycles;
    let mut detected = None;
    for _ in 0..5000 {
        let r = rig.cycle(c);
        if r.mode != Mode::Running && detected.is_none() {
            detected = Some(r.cycle + 1 - start);
        }
        if let Mode::Stopped { cause } = r.mode {
            let detected = detected.unwrap_or(0);
            // Read back: what the drives themselves say.
            let s = states(rig);
            return (detected, r.cycle + 1 - start - detected, cause, s);
        }
    }
    panic!("not stopped: {:?}", c.mode());
}

fn row(fault: &str, detected: u64, to_stop: u64, cause: &StopCause) {
    println!("| {fault} | {cause} | {detected} | {to_stop} |");
}

/// A row: the fault, the daemon file's extra lines, the injection, the
/// cause expected, the drives' states expected after the stop.
type Row = (
    &'static str,
    &'static str,
    fn(&mut Rig),
    fn(&StopCause) -> bool,
    &'static [State],
);

#[test]
fn every_row_of_the_safety_table() {
    println!("| fault | cause reported | cycles to detect | cycles to disabled |");
    let rows: [Row; 10] = [
        (
            "drive fault (node 2, 0x2310)",
            "",
            |rig| rig.bank.nodes_mut()[1].set_fault(0x2310),
            |c| {
                matches!(
                    c,
                    StopCause::Emcy {
                        axis: 1,
                        code: 0x2310,
                        ..
                    }
                )
            },
            &[State::SwitchOnDisabled, State::Fault, State::SwitchOnDisabled],
        ),
        (
            "drive heartbeat lost (node 2)",
            "",
            |rig| rig.wire.silence_heartbeat(2),
            |c| {
                matches!(
                    c,
                    StopCause::HeartbeatLost {
                        axis: 1,
                        timeout_ms: 60
                    }
                )
            },
            &[State::SwitchOnDisabled; 3],
        ),
        (
            "drive reset (NMT reset node 3)",
            "",
            |rig| {
                rig.masters[1]
                    .try_send(&CanFrame::new(0x000, &[0x81, 3]).unwrap())
                    .unwrap();
            },
            |c| {
                matches!(
                    c,
                    StopCause::NmtState {
                        axis: 2,
                        state: NmtState::BootUp
                    }
                )
            },
            &[State::SwitchOnDisabled; 3],
        ),
        (
            "TPDOs missing (node 3 mute, tolerance 3)",
            "[tolerance]\nmissing_tpdos = 3\n[heartbeat]\ntimeout_ms = 1000",
            |rig| rig.mute = Some(3),
            |c| matches!(c, StopCause::MissingTpdos { axis: 2, cycles: 4 }),
            // Muted: node 3 is quick-stopped and disabled, but says so to
            // nobody; the stop is not verified (see a_stop_the_drives_do_not_confirm).
            &[State::SwitchOnDisabled; 3],
        ),
        (
            "TPDOs older than their SYNC (all stamped before it, tolerance 3)",
            "[tolerance]\nmissing_tpdos = 3",
            |rig| rig.stale = true,
            |c| matches!(c, StopCause::MissingTpdos { cycles: 4, .. }),
            &[State::SwitchOnDisabled; 3],
        ),
        (
            "following error (waist knocked 0.05 rad, limit 0.01)",
            "[limits]\nfollowing_error = 0.01",
            |rig| {
                let mut s = *rig.bank.plant().state();
                s.q[0] += 0.05;
                rig.bank.plant_mut().reset(s);
            },
            |c| matches!(c, StopCause::FollowingError { axis: 0, .. }),
            &[State::SwitchOnDisabled; 3],
        ),
        (
            "position limit (forearm at 1.55, range ±1.5)",
            "[limits]\nfollowing_error = 2.0",
            |rig| {
                let mut s = *rig.bank.plant().state();
                s.q[2] = 1.55;
                rig.bank.plant_mut().reset(s);
            },
            |c| matches!(c, StopCause::PositionLimit { axis: 2, .. }),
            &[State::SwitchOnDisabled; 3],
        ),
        (
            "velocity limit (waist at 3.1 rad/s, limit 3)",
            "[limits]\nfollowing_error = 2.0",
            |rig| {
                let mut s = *rig.bank.plant().state();
                s.qd[0] = 3.1;
                rig.bank.plant_mut().reset(s);
            },
            |c| matches!(c, StopCause::VelocityLimit { axis: 0, .. }),
            &[State::SwitchOnDisabled; 3],
        ),
        (
            "the drive's own speed limit (waist at 3.5 rad/s, 0x6080 at 3.15)",
            "[limits]\nfollowing_error = 2.0",
            |rig| {
                let mut s = *rig.bank.plant().state();
                s.qd[0] = 3.5;
                rig.bank.plant_mut().reset(s);
            },
            |c| {
                matches!(
                    c,
                    StopCause::Emcy {
                        axis: 0,
                        code: 0x8400,
                        ..
                    }
                )
            },
            &[State::Fault, State::SwitchOnDisabled, State::SwitchOnDisabled],
        ),
        (
            "stop requested (SIGTERM): SS1, 200 ms ramp + 100 ms standstill",
            "",
            |_| {},
            |c| matches!(c, StopCause::Requested),
            &[State::SwitchOnDisabled; 3],
        ),
    ];
    for (fault, extra, inject, expected, drives) in rows {
        let (mut rig, mut c) = running(extra);
        inject(&mut rig);
        if fault.starts_with("stop requested") {
            c.request_stop();
        }
        let (detected, to_stop, cause, s) = through_the_stop(&mut rig, &mut c);
        row(fault, detected, to_stop, &cause);
        assert!(expected(&cause), "{fault}: {cause:?}");
        assert_eq!(s, drives, "{fault}: drives read back");
    }
}

/// A transmit queue that stays full (ENOBUFS: every frame lost) stops
/// every axis after `FULL_QUEUE_CYCLES` cycles in a row; each loss is
/// counted.
#[test]
fn a_full_transmit_queue_stops_every_axis() {
    let (mut rig, mut c) = running("[tolerance]\nmissing_tpdos = 100000\n[heartbeat]\ntimeout_ms = 1000");
    rig.jam = true;
    let start = c.counters().cycles;
    let cause = loop {
        let r = rig.cycle(&mut c);
        if let Mode::Stopping { cause, .. } = r.mode {
            break cause;
        }
        assert!(r.cycle - start < 200, "not stopped: {:?}", r.mode);
    };
    assert_eq!(
        cause,
        StopCause::Bus {
            bus: 0,
            error: rtarm_canopen::bus::BusError::Full
        }
    );
    assert_eq!(cause.to_string(), "bus 1: transmit queue full");
    let cycles = c.counters().cycles - start;
    let lost = c.counters().send_full;
    println!("| transmit queue full (bus 1) | {cause} | {cycles} | - |; {lost} frames lost");
    assert!(
        lost > u64::from(rtarm_daemon::controller::FULL_QUEUE_CYCLES),
        "{lost}"
    );
    // The bus clears (what was queued is lost): the quick stop gets through
    // and the drives say so.
    while rig.masters[0].take_sent().is_some() {}
    rig.jam = false;
    let stopped = loop {
        if let Mode::Stopped { cause } = rig.cycle(&mut c).mode {
            break cause;
        }
    };
    assert_eq!(stopped, cause);
    assert_eq!(states(&mut rig), [State::SwitchOnDisabled; 3]);
}

/// A reload's drive limits (issue 10): written to every drive while the
/// arm holds, and read back, `writes` per drive in order; and the same
/// with node `mute_sdo`'s SDO answers lost: the arm stops for it.
fn reload_limits(mute_sdo: Option<u8>) -> (Rig, Controller<3, common::Dyn, common::Law>, Option<StopCause>) {
    use rtarm_daemon::controller::Live;
    use rtarm_daemon::limits::LimitWriter;
    let hb = "[heartbeat]\ntimeout_ms = 1000";
    let (mut rig, mut c) = running(hb);
    rig.mute_sdo = mute_sdo;
    let new = common::palletizer_config(&format!(
        "[limits]\ntorque = [60.0, 100.0, 80.0]\nvelocity = 2.0\n{hb}"
    ));
    let writes = new
        .live_drive_writes::<3>(&rig.rated_torque_mnm, &common::palletizer_config(hb))
        .unwrap();
    assert!(
        writes.iter().all(|w| w.watch.is_none()),
        "the same heartbeat: not written"
    );
    let nodes = core::array::from_fn(|i| (new.axes[i].node, new.axes[i].bus));
    let writer = LimitWriter::new(nodes, writes, rtarm_canopen::time::Duration::from_millis(20), 1);
    let setup = common::palletizer_setup(&new);
    let config = new.controller_config::<3>(&rig.rated_torque_mnm, false).unwrap();
    assert!(
        c.reload(setup.law, setup.model, Live::of(&config, Some(writer)))
            .is_none()
    );
    for _ in 0..200 {
        let r = rig.cycle(&mut c);
        if let Mode::Stopping { cause, .. } = r.mode {
            return (rig, c, Some(cause));
        }
        if c.take_limits_written() {
            return (rig, c, None);
        }
    }
    panic!("neither written nor stopped in 200 cycles");
}

#[test]
fn a_reloads_limits_are_written_to_every_drive_and_read_back_while_it_holds() {
    use rtarm_canopen::sdo::{ObjectDictionary, Value};
    let (mut rig, c, stopped) = reload_limits(None);
    assert_eq!(stopped, None);
    assert_eq!(c.safety_limits().velocity.as_slice(), [2.0; 3]);
    let new = common::palletizer_config("[limits]\ntorque = [60.0, 100.0, 80.0]\nvelocity = 2.0\n");
    let writes = new.live_drive_writes::<3>(&rig.rated_torque_mnm, &new).unwrap();
    for (i, node) in rig.bank.nodes_mut().iter_mut().enumerate() {
        let od = node.drive();
        assert_eq!(
            od.max_torque_permille(),
            writes[i].max_torque_permille,
            "axis {i}"
        );
        assert_eq!(
            od.read(0x6080, 0),
            Ok(Value::u32(writes[i].limits.speed_counts_per_s))
        );
        assert_eq!(
            od.read(0x607D, 1),
            Ok(Value::i32(writes[i].limits.position_counts[0]))
        );
    }
    // Lower than at bring-up: 60 of 72.16 N·m on the waist.
    assert!(
        u32::from(writes[0].max_torque_permille) <= 3000 * 60 / 72,
        "{:?}",
        writes[0]
    );
}

/// The largest gap between two heartbeats of `node` in `beats` from
/// `from` on (none after it: zero).
fn largest_gap(beats: &[(u8, Instant)], node: u8, from: Instant) -> Duration {
    let times: Vec<Instant> = beats
        .iter()
        .filter(|(n, t)| *n == node && *t >= from)
        .map(|(_, t)| *t)
        .collect();
    let gaps = times.windows(2).map(|w| w[1] - w[0]);
    gaps.max().unwrap_or(Duration::ZERO)
}

#[test]
fn a_reloads_heartbeat_is_written_to_every_drive_and_neither_side_misses_the_other() {
    use rtarm_canopen::sdo::{ObjectDictionary, Value};
    use rtarm_daemon::controller::Live;
    use rtarm_daemon::limits::LimitWriter;
    let text = |period: u32, timeout: u32, on_loss: &str, quick_stop: i16| {
        format!(
            "[heartbeat]\nperiod_ms = {period}\ntimeout_ms = {timeout}\non_loss = \"{on_loss}\"\n\
             [drives]\nquick_stop_option = {quick_stop}\n"
        )
    };
    let file = |period, timeout, on_loss, quick_stop| {
        common::palletizer_config(&text(period, timeout, on_loss, quick_stop))
    };
    let mut running_file = file(20, 60, "quick-stop", 2);
    let (mut rig, mut c) = running(&text(20, 60, "quick-stop", 2));
    let master = running_file.supervision.master.raw();
    // Longer times, then back: each time the drives' new ones are written
    // and read back while the arm holds, and neither rtarmd nor a drive
    // misses the other's heartbeat, whichever times a drive holds.
    for (period, timeout, on_loss, code, quick_stop) in
        [(100, 300, "disable-voltage", 2, 6), (20, 60, "fault", 1, 2)]
    {
        let new = file(period, timeout, on_loss, quick_stop);
        let writes = new
            .live_drive_writes::<3>(&rig.rated_torque_mnm, &running_file)
            .unwrap();
        let nodes = core::array::from_fn(|i| (new.axes[i].node, new.axes[i].bus));
        let writer = LimitWriter::new(nodes, writes, Duration::from_millis(20), 1);
        let setup = common::palletizer_setup(&new);
        let config = new.controller_config::<3>(&rig.rated_torque_mnm, false).unwrap();
        let was = c.config().heartbeat;
        assert!(
            c.reload(setup.law, setup.model, Live::of(&config, Some(writer)))
                .is_none()
        );
        let mut cycles = 0;
        loop {
            let r = rig.cycle(&mut c);
            assert_eq!(r.mode, Mode::Running, "while writing {period}/{timeout} ms");
            if c.take_limits_written() {
                break;
            }
            let during = c.config().heartbeat;
            assert_eq!(during.period, was.period.min(config.heartbeat.period));
            assert_eq!(during.timeout, was.timeout.max(config.heartbeat.timeout));
            cycles += 1;
            assert!(cycles < 500, "not written in 500 cycles");
        }
        assert_eq!(
            c.config().heartbeat,
            config.heartbeat,
            "the new times once every drive holds them"
        );
        let settled = rig.now;
        // Three of the longer timeouts more.
        for _ in 0..3 * timeout.max(300) {
            let r = rig.cycle(&mut c);
            assert_eq!(r.mode, Mode::Running, "after writing {period}/{timeout} ms");
        }
        for node in rig.bank.nodes_mut() {
            let od = node.drive();
            assert_eq!(od.read(0x6007, 0), Ok(Value::i16(code)));
            assert_eq!(od.read(0x605A, 0), Ok(Value::i16(quick_stop)));
        }
        for node in 1..=3u8 {
            let n = &mut rig.bank.nodes_mut()[usize::from(node) - 1];
            assert_eq!(n.take_lost_master(), None, "node {node} never missed rtarmd");
            assert_eq!(
                n.objects.read(0x1017, 0),
                Ok(Value::u16(period as u16)),
                "node {node}"
            );
            assert_eq!(
                n.objects.read(0x1016, 1),
                Ok(Value::u32(u32::from(master) << 16 | timeout)),
                "node {node}"
            );
        }
        // Both sides beat at the new period from the settle on (a cycle's
        // rounding), and rtarmd never left a drive longer than its time.
        let cycle = c.config().period;
        for node in [master, 1, 2, 3] {
            let gap = largest_gap(&rig.beats, node, settled);
            let want = Duration::from_millis(u64::from(period));
            assert!(
                gap >= want && gap <= want + cycle,
                "node {node}: largest gap {gap:?}, period {want:?}"
            );
        }
        // Never longer than the longer period, the change included.
        let longest = was.period.max(config.heartbeat.period) + cycle;
        assert!(largest_gap(&rig.beats, master, Instant::ZERO) <= longest);
        running_file = new;
    }
    assert_eq!(states(&mut rig), [State::OperationEnabled; 3]);
}

#[test]
fn a_drive_that_does_not_take_a_reloads_limits_stops_every_axis() {
    let (mut rig, mut c, stopped) = reload_limits(Some(2));
    let cause = stopped.expect("stopped");
    assert!(
        matches!(cause, StopCause::DriveLimits { axis: 1, .. }),
        "{cause:?}"
    );
    assert_eq!(
        cause.to_string(),
        "axis 2: the reload's values are not in the drive (0x6072:0: SDO timeout)"
    );
    let stopped = loop {
        if let Mode::Stopped { cause } = rig.cycle(&mut c).mode {
            break cause;
        }
    };
    assert_eq!(stopped, cause);
    assert_eq!(states(&mut rig), [State::SwitchOnDisabled; 3]);
}
