//! The daemon's bring-up and cycle in process against three emulated
//! CiA 402 drives and the palletizer plant (tests/common).

mod common;

use common::{Dyn, Rig, palletizer_config, palletizer_setup, run_until_stopped, running, states};

fn dynamics_of(hi: &rtarm_daemon::config::HiConfig) -> Dyn {
    palletizer_setup(hi).model
}
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::ds402::State;
use rtarm_core::dynamics::Dynamics;
use rtarm_daemon::{Controller, Mode, StopCause};

#[test]
fn bring_up_enables_and_ct_holds_the_palletizer() {
    let hi = palletizer_config("[limits]\nfollowing_error = 0.02");
    let q0 = [0.2, 0.3, -0.2];
    let mut rig = Rig::palletizer(&hi, q0);
    let rated = rig.bring_up(&hi);
    // What the drives report: the drive bank's rule, τ_max / (3 |G|).
    assert_eq!(rated, rig.rated_torque_mnm);
    // Each drive now limits its own torque to the axis's limit (0x6072 in
    // ‰ of rated): 3000 ‰ of τ_max / 3.
    for (i, node) in rig.bank.nodes_mut().iter_mut().enumerate() {
        let a = &hi.axes[i].drive;
        let expected = rtarm_daemon::layout::max_torque_permille(a.torque, a.gear_ratio, rated[i]);
        assert_eq!(node.drive().max_torque_permille(), expected, "axis {i}");
        assert!((2999..=3000).contains(&expected), "axis {i}: {expected}");
        // And its own position and speed limits, 5 % beyond rtarmd's.
        let units = rtarm_canopen::units::AxisUnits::new(hi.counts_per_rev, a.gear_ratio.abs(), 1.0).unwrap();
        let limits = rtarm_daemon::layout::DriveLimits::new(a.position, a.velocity, &units, a.direction());
        use rtarm_canopen::sdo::{ObjectDictionary, Value};
        let od = node.drive();
        assert_eq!(
            od.read(0x607D, 1),
            Ok(Value::i32(limits.position_counts[0])),
            "axis {i}"
        );
        assert_eq!(
            od.read(0x607D, 2),
            Ok(Value::i32(limits.position_counts[1])),
            "axis {i}"
        );
        assert_eq!(
            od.read(0x6080, 0),
            Ok(Value::u32(limits.speed_counts_per_s)),
            "axis {i}"
        );
        assert!(limits.position_counts[0] < limits.position_counts[1]);
    }
    let setup = palletizer_setup(&hi);
    let (dynamics, law) = (setup.model, setup.law);
    assert!(dynamics.is_customized(), "the palletizer has generated code");
    let mut c = Controller::new(dynamics, law, hi.controller_config(&rated, false).unwrap()).unwrap();
    let mut enabled_at = None;
    let mut worst: f64 = 0.0;
    for k in 0..600 {
        let r = rig.cycle(&mut c);
        assert!(r.complete, "cycle {k}: every TPDO in time");
        if r.mode == Mode::Running {
            enabled_at.get_or_insert(k);
            worst = worst.max(r.error.amax());
        }
        assert!(
            matches!(r.mode, Mode::Enabling | Mode::Running),
            "cycle {k}: {:?}",
            r.mode
        );
    }
    let enabled_at = enabled_at.expect("operation enabled reached");
    // shutdown, switch on, enable operation: each acted on at the next SYNC.
    assert!((3..20).contains(&enabled_at), "enabled at cycle {enabled_at}");
    assert!(states(&mut rig).iter().all(|s| *s == State::OperationEnabled));
    // Held where it was enabled, against gravity, within a few encoder counts.
    let q = rig.bank.plant().state().q;
    for i in 0..3 {
        assert!((q[i] - q0[i]).abs() < 2e-3, "joint {i}: {} vs {}", q[i], q0[i]);
    }
    assert!(worst < 2e-3, "largest |e| while running: {worst}");
    // The torque is what gravity needs (upper arm and forearm carry load).
    let g = dynamics_of(&hi).gravity(&q);
    let last = rig.cycle(&mut c);
    for i in 1..3 {
        assert!(
            (last.torque[i] - g[i]).abs() < 0.05 * g[i].abs() + 0.5,
            "{:?} vs {g:?}",
            last.torque
        );
    }
    let n = c.counters();
    assert_eq!((n.missing_tpdos, n.late_tpdos, n.overruns), (0, 0, 0));
}

#[test]
fn drive_fault_quick_stops_every_axis_with_the_cause() {
    let (mut rig, mut c) = running("");
    rig.bank.nodes_mut()[1].set_fault(0x2310);
    let r = rig.cycle(&mut c);
    let Mode::Stopping { cause, .. } = r.mode else {
        panic!("{:?}", r.mode);
    };
    // The EMCY and the fault statusword arrive in the same cycle.
    assert!(
        matches!(
            cause,
            StopCause::Emcy {
                axis: 1,
                code: 0x2310,
                ..
            } | StopCause::DriveFault { axis: 1, .. }
        ),
        "{cause:?}"
    );
    assert!(r.torque.iter().all(|t| *t == 0.0));
    // The healthy axes got quick stop (0x02).
    rig.exchange();
    rig.cycle(&mut c);
    let s = states(&mut rig);
    assert_eq!(s[1], State::Fault);
    for i in [0, 2] {
        assert!(
            matches!(s[i], State::QuickStopActive | State::SwitchOnDisabled),
            "axis {i}: {:?}",
            s[i]
        );
    }
    // Whichever stopped first, the drive's EMCY names the cause in the end
    // (it follows the fault statusword's TPDO).
    let stopped = run_until_stopped(&mut rig, &mut c);
    assert!(
        matches!(
            stopped,
            StopCause::Emcy {
                axis: 1,
                code: 0x2310,
                ..
            }
        ),
        "{stopped:?}"
    );
    assert!(
        stopped.to_string().starts_with("axis 2: EMCY 0x2310"),
        "{stopped}"
    );
    let s = states(&mut rig);
    assert_eq!(
        s,
        [State::SwitchOnDisabled, State::Fault, State::SwitchOnDisabled]
    );
}

#[test]
fn missing_tpdos_beyond_tolerance_stop_all_axes() {
    let (mut rig, mut c) = running("[tolerance]\nmissing_tpdos = 2");
    rig.mute = Some(3);
    let mut causes = Vec::new();
    for _ in 0..3 {
        let r = rig.cycle(&mut c);
        assert_eq!(r.missing, 1);
        causes.push(r.mode);
    }
    // Two in a row are tolerated, the third stops.
    assert_eq!(causes[0], Mode::Running);
    assert_eq!(causes[1], Mode::Running);
    assert!(
        matches!(
            causes[2],
            Mode::Stopping {
                cause: StopCause::MissingTpdos { axis: 2, cycles: 3 },
                ..
            }
        ),
        "{:?}",
        causes[2]
    );
    assert_eq!(c.counters().missing_tpdos, 3);
    rig.mute = None;
    let cause = run_until_stopped(&mut rig, &mut c);
    assert_eq!(cause, StopCause::MissingTpdos { axis: 2, cycles: 3 });
}

#[test]
fn following_error_stops() {
    let (mut rig, mut c) = running("[limits]\nfollowing_error = 0.01");
    // Knock the arm: the waist is suddenly 0.05 rad off its hold position.
    let mut s = *rig.bank.plant().state();
    s.q[0] += 0.05;
    rig.bank.plant_mut().reset(s);
    let r = rig.cycle(&mut c);
    assert!(
        matches!(r.mode, Mode::Stopping { cause: StopCause::FollowingError { axis: 0, error }, .. } if error < -0.04),
        "{:?}",
        r.mode
    );
}

#[test]
fn requested_stop_disables_the_drives() {
    let (mut rig, mut c) = running("");
    c.request_stop();
    let cause = run_until_stopped(&mut rig, &mut c);
    assert_eq!(cause, StopCause::Requested);
    assert_eq!(states(&mut rig), [State::SwitchOnDisabled; 3]);
    assert!(c.is_stopped());
}

/// Largest |q − q_stop| from a requested stop until the drives are
/// disabled, and the cycles spent holding (SS1).
fn sag_through_stop(extra: &str) -> (f64, u32) {
    let (mut rig, mut c) = running(extra);
    let q_stop = rig.bank.plant().state().q;
    c.request_stop();
    let (mut sag, mut held): (f64, u32) = (0.0, 0);
    for _ in 0..1000 {
        let r = rig.cycle(&mut c);
        held += u32::from(matches!(r.mode, Mode::Holding { .. }));
        sag = sag.max((rig.bank.plant().state().q - q_stop).amax());
        if states(&mut rig).iter().all(|s| *s == State::SwitchOnDisabled) {
            assert!(
                matches!(r.mode, Mode::Stopping { .. } | Mode::Stopped { .. }),
                "{:?}",
                r.mode
            );
            return (sag, held);
        }
    }
    panic!("drives not disabled: {:?}", c.mode());
}

/// SS1 (the default): the law holds the arm against gravity while the
/// stop ramps down and stands still, then voltage off with the brakes
/// holding; the arm moves far less than with the drives' quick stop at
/// once (which in the simulator decelerates without gravity compensation
/// until switch on disabled), and far less than the following-error bound.
#[test]
fn ss1_holds_the_arm_under_gravity_until_the_drives_are_disabled() {
    let (ss1, held) = sag_through_stop(
        "[stop]
ramp_ms = 200
hold_ms = 100
",
    );
    let (quick, none) = sag_through_stop(
        "[stop]
function = \"quick-stop\"\n",
    );
    println!("sag through the stop: SS1 {ss1:.2e} rad ({held} cycles held), quick stop {quick:.2e} rad");
    assert!((299..=302).contains(&held), "held {held} cycles");
    assert_eq!(none, 0);
    assert!(ss1 * 4.0 < quick, "SS1 {ss1} vs quick stop {quick}");
    assert!(ss1 < 1e-4, "{ss1} rad");
}

/// Enabling starts with the holding torque: the first cycle with every
/// drive enabled applies the model's gravity, not zero, so the arm does
/// not drop at enable.
#[test]
fn enabling_applies_the_holding_torque() {
    let hi = palletizer_config("");
    let q0 = [0.0, 0.3, 0.2];
    let mut rig = Rig::palletizer(&hi, q0);
    let rated = rig.bring_up(&hi);
    let setup = palletizer_setup(&hi);
    let mut c = Controller::new(
        setup.model,
        setup.law,
        hi.controller_config(&rated, false).unwrap(),
    )
    .unwrap();
    let g = dynamics_of(&hi).gravity(&rtarm_core::linalg::JointVector::from_fn(|i, _| q0[i]));
    let mut sent_while_enabling = None;
    for _ in 0..20 {
        let r = rig.cycle(&mut c);
        if r.mode == Mode::Enabling && r.torque.amax() > 0.0 {
            sent_while_enabling = Some(r.torque);
        }
    }
    assert_eq!(c.mode(), Mode::Running);
    let tau = sent_while_enabling.expect("a torque while enabling");
    // At the measured q (encoder counts), so not bit-equal to g(q0).
    assert!((tau - g).amax() < 1e-3 * g.amax(), "{tau:?} vs gravity {g:?}");
    // Held: the joints did not drop while the drives came up.
    let q = rig.bank.plant().state().q;
    for i in 0..3 {
        assert!((q[i] - q0[i]).abs() < 1e-3, "joint {i}: {} vs {}", q[i], q0[i]);
    }
}

#[test]
fn a_warning_emcy_is_counted_and_the_arm_keeps_holding() {
    let (mut rig, mut c) = running("");
    // The torque-limit warning of CiA 402: EMCY 0x8311, statusword bit 7,
    // the drive stays in operation enabled.
    rig.bank.nodes_mut()[2].set_warning(Some(0x8311));
    for k in 0..20 {
        let r = rig.cycle(&mut c);
        assert_eq!(r.mode, Mode::Running, "cycle {k}");
    }
    assert_eq!(c.counters().emcy_warnings, 1);
    let w = c.last_warning().expect("the warning is kept");
    assert_eq!((w.axis, w.code), (2, 0x8311));
    assert_ne!(w.statusword & rtarm_canopen::ds402::SW_WARNING, 0);
    // Cleared (EMCY 0x0000), raised again: counted again, still running.
    rig.bank.nodes_mut()[2].set_warning(None);
    rig.cycle(&mut c);
    rig.bank.nodes_mut()[2].set_warning(Some(0x8311));
    for _ in 0..5 {
        assert_eq!(rig.cycle(&mut c).mode, Mode::Running);
    }
    assert_eq!(c.counters().emcy_warnings, 2);
    // A fault after the warning still stops, named by its EMCY.
    rig.bank.nodes_mut()[2].set_fault(0x2310);
    let cause = run_until_stopped(&mut rig, &mut c);
    assert!(
        matches!(
            cause,
            StopCause::Emcy {
                axis: 2,
                code: 0x2310,
                ..
            } | StopCause::DriveFault { axis: 2, .. }
        ),
        "{cause:?}"
    );
}

/// A drive whose quick stop option keeps it in quick stop active (0x605A =
/// 6) is only stopped when the master disables voltage, and the RPDO that
/// says so acts at the next SYNC: rtarmd keeps cycling until every drive
/// shows its power stage off, then says the stop is verified.
#[test]
fn a_drive_that_stays_in_quick_stop_is_disabled_and_the_stop_read_back() {
    use rtarm_canopen::ds402::index;
    use rtarm_canopen::sdo::{ObjectDictionary, Value};
    let (mut rig, mut c) = running("");
    rig.bank.nodes_mut()[2]
        .drive()
        .write(index::QUICK_STOP_OPTION, 0, Value::i16(6))
        .unwrap();
    c.request_stop();
    let mut modes = Vec::new();
    let cause = loop {
        let r = rig.cycle(&mut c);
        if modes.last() != Some(&std::mem::discriminant(&r.mode)) {
            modes.push(std::mem::discriminant(&r.mode));
        }
        if let Mode::Stopped { cause } = r.mode {
            break cause;
        }
        assert!(modes.len() < 5 && rig.bank.syncs() < 5_000, "{:?}", r.mode);
    };
    assert_eq!(cause, StopCause::Requested);
    // Quick stop, then disable voltage (the third drive never left quick
    // stop by itself), then stopped.
    let disabling = std::mem::discriminant(&Mode::Disabling {
        cause,
        since: rtarm_canopen::time::Instant::ZERO,
    });
    assert!(modes.contains(&disabling), "went through Disabling");
    assert!(c.drives_disabled());
    assert_eq!(c.drive_states(), [State::SwitchOnDisabled; 3]);
    assert_eq!(states(&mut rig), [State::SwitchOnDisabled; 3]);
}

/// A drive that stops answering during the stop: the stop ends at the
/// timeout, and rtarmd does not claim the drives are disabled.
#[test]
fn a_stop_the_drives_do_not_confirm_is_not_called_verified() {
    let (mut rig, mut c) = running("[tolerance]\nmissing_tpdos = 100000");
    rig.mute = Some(2);
    c.request_stop();
    // Quick stop and disable voltage each wait out the 1 s stop timeout.
    let mut cycles = 0;
    while !c.is_stopped() {
        rig.cycle(&mut c);
        cycles += 1;
        assert!(cycles < 3_000, "not stopped: {:?}", c.mode());
    }
    assert!(cycles >= 2_000, "both timeouts waited out: {cycles} cycles");
    // Muted, node 2 beats no more either: SS1 gives way to a quick stop
    // naming it.
    assert!(
        matches!(
            c.mode(),
            Mode::Stopped {
                cause: StopCause::HeartbeatLost { axis: 1, .. }
            }
        ),
        "{:?}",
        c.mode()
    );
    assert!(!c.drives_disabled(), "{:?}", c.drive_states());
    assert_ne!(c.drive_states()[1], State::SwitchOnDisabled);
}

/// Bring-up with node 2's answers lost for the first `lost_ms`; the result.
fn bring_up_with_lost_answers(extra: &str, lost_ms: u64) -> rtarm_daemon::bringup::BringupStatus<3> {
    use rtarm_canopen::time::Duration;
    use rtarm_daemon::bringup::BringupStatus;
    let hi = palletizer_config(extra);
    let mut rig = Rig::palletizer(&hi, [0.0, 0.2, 0.1]);
    let mut b = hi.bringup::<3>().unwrap();
    rig.mute = Some(2);
    for ms in 0..10_000u64 {
        if ms == lost_ms {
            rig.mute = None;
        }
        let now = rig.now;
        let status = b.poll(now, rig.buses());
        rig.exchange();
        rig.now += Duration::from_millis(1);
        if !matches!(status, BringupStatus::InProgress) {
            return status;
        }
    }
    panic!("bring-up did not finish");
}

#[test]
fn bring_up_tries_a_timed_out_sdo_again_and_says_how_often() {
    use rtarm_canopen::sdo::SdoError;
    use rtarm_daemon::bringup::{BringupErrorKind, BringupStatus};
    // 50 ms per try: node 2 is heard again after 80 ms, in its third try.
    let status = bring_up_with_lost_answers("[drives]\nsdo_timeout_ms = 50\nsdo_retries = 2", 80);
    assert!(matches!(status, BringupStatus::Configured { .. }), "{status:?}");
    // Without retries the first timeout fails, naming the node and the step.
    let status = bring_up_with_lost_answers("[drives]\nsdo_timeout_ms = 50\nsdo_retries = 0", 80);
    let BringupStatus::Failed(e) = status else {
        panic!("{status:?}");
    };
    assert_eq!(e.node, 2);
    assert!(
        matches!(
            e.kind,
            BringupErrorKind::Sdo {
                error: SdoError::Timeout,
                tries: 1,
                ..
            }
        ),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.starts_with("axis 2 (node 2): SDO 0x6040:0:") && text.ends_with("(1 try)"),
        "{text}"
    );
}

/// rtarmd dies while holding (no more cycles, no heartbeat): every drive
/// quick-stops by itself within the consumer time bring-up wrote (0x1016,
/// 60 ms by default), not before the heartbeat period's margin.
#[test]
fn drives_stop_by_themselves_when_rtarmd_goes_silent() {
    let (mut rig, _c) = running("");
    for (i, node) in rig.bank.nodes_mut().iter_mut().enumerate() {
        assert_eq!(
            node.objects.consumer(0),
            Some((127, 60)),
            "axis {i}: watches rtarmd"
        );
        assert_eq!(node.objects.heartbeat_ms(), 20, "axis {i}: beats itself");
        assert_eq!(node.drive().abort_connection_option(), 3, "axis {i}: quick stop");
    }
    let died = rig.now;
    let mut stopped_after = [None; 3];
    for ms in 1..=200u64 {
        rig.now = died + rtarm_canopen::time::Duration::from_millis(ms);
        rig.exchange();
        for (i, s) in states(&mut rig).iter().enumerate() {
            if *s != State::OperationEnabled {
                stopped_after[i].get_or_insert(ms);
            }
        }
    }
    for (i, after) in stopped_after.iter().enumerate() {
        let after = after.unwrap_or_else(|| panic!("axis {i} still enabled 200 ms after rtarmd died"));
        // The last heartbeat came at most one period (20 ms) before death.
        assert!((40..=61).contains(&after), "axis {i} stopped {after} ms after");
    }
    assert_eq!(states(&mut rig), [State::SwitchOnDisabled; 3]);
    let lost = rig.bank.take_events();
    assert_eq!(
        lost.iter()
            .filter(|e| matches!(e, rtarm_drives::Event::MasterLost { .. }))
            .count(),
        3,
        "{lost:?}"
    );
}

/// A drive that stops beating stops every axis, named, after the consumer
/// time; a drive that was reset (boot-up) stops them at once.
#[test]
fn a_silent_or_rebooted_drive_stops_every_axis() {
    let (mut rig, mut c) = running("");
    rig.wire.silence_heartbeat(2);
    let silent_at = c.counters().cycles;
    let cause = run_until_stopped(&mut rig, &mut c);
    assert_eq!(
        cause,
        StopCause::HeartbeatLost {
            axis: 1,
            timeout_ms: 60
        }
    );
    // Detected within the consumer time plus one heartbeat period (1 ms cycles).
    let cycles = c.counters().cycles - silent_at;
    assert!(cycles <= 60 + 20 + 4, "{cycles} cycles");

    let (mut rig, mut c) = running("");
    // Someone resets node 3 (NMT reset node): it boots up again.
    rig.masters[1]
        .try_send(&rtarm_canopen::CanFrame::new(0x000, &[0x81, 3]).unwrap())
        .unwrap();
    // The rebooted drive is pre-operational: no TPDOs, so its stop cannot be
    // read back over PDO; the stop waits out both stop timeouts.
    let cause = loop {
        if let Mode::Stopped { cause } = rig.cycle(&mut c).mode {
            break cause;
        }
        assert!(c.counters().cycles < 3000, "not stopped: {:?}", c.mode());
    };
    assert!(
        !c.drives_disabled(),
        "axis 3's last statusword was operation enabled"
    );
    assert_eq!(
        states(&mut rig),
        [State::SwitchOnDisabled; 3],
        "reset, and quick-stopped then disabled"
    );
    assert_eq!(
        cause,
        StopCause::NmtState {
            axis: 2,
            state: rtarm_canopen::wire::heartbeat::NmtState::BootUp
        }
    );
    assert_eq!(cause.to_string(), "axis 3: the drive booted (it was reset)");
}

/// No automatic fault reset: a drive found in fault stops the start unless
/// an operator acknowledged it (`--ack-fault`), which allows the reset.
#[test]
fn a_drive_in_fault_is_reset_only_when_acknowledged() {
    for ack in [false, true] {
        let hi = palletizer_config("");
        let mut rig = Rig::palletizer(&hi, [0.0, 0.2, 0.1]);
        let rated = rig.bring_up(&hi);
        rig.bank.nodes_mut()[1].set_fault(0x2310);
        let setup = palletizer_setup(&hi);
        let mut c =
            Controller::new(setup.model, setup.law, hi.controller_config(&rated, ack).unwrap()).unwrap();
        let mut mode = c.mode();
        for _ in 0..100 {
            mode = rig.cycle(&mut c).mode;
            if mode == Mode::Running || c.is_stopped() {
                break;
            }
        }
        if ack {
            assert_eq!(mode, Mode::Running, "reset once acknowledged");
            assert!(states(&mut rig).iter().all(|s| *s == State::OperationEnabled));
        } else {
            let cause = run_until_stopped(&mut rig, &mut c);
            assert_eq!(
                cause,
                StopCause::EnableFailed {
                    axis: 1,
                    error: rtarm_canopen::ds402::EnableError::Fault
                }
            );
            assert_eq!(states(&mut rig)[1], State::Fault, "left in fault");
        }
    }
}
