//! The daemon's bring-up and cycle in process against three emulated
//! CiA 402 drives and the palletizer plant (tests/common).

mod common;

use common::{Dyn, Rig, palletizer_config, palletizer_setup};
use rtarm_core::control::{Scheme, VoltageDrive};

fn dynamics_of(hi: &rtarm_daemon::config::HiConfig) -> Dyn {
    palletizer_setup(hi).model
}
use rtarm_canopen::ds402::State;
use rtarm_core::dynamics::Dynamics;
use rtarm_daemon::{Controller, Mode, StopCause};

fn states(rig: &mut Rig) -> Vec<State> {
    rig.bank
        .nodes_mut()
        .iter_mut()
        .map(|n| n.drive().state())
        .collect()
}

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
    }
    let setup = palletizer_setup(&hi);
    let (dynamics, law) = (setup.model, setup.law);
    assert!(dynamics.is_customized(), "the palletizer has generated code");
    let mut c = Controller::new(dynamics, law, hi.controller_config(&rated).unwrap()).unwrap();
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

fn running(extra: &str) -> (Rig, Controller<3, Dyn, VoltageDrive<Scheme<3>, 3>>) {
    let hi = palletizer_config(extra);
    let mut rig = Rig::palletizer(&hi, [0.0, 0.2, 0.1]);
    let rated = rig.bring_up(&hi);
    let setup = palletizer_setup(&hi);
    let (dynamics, law) = (setup.model, setup.law);
    let mut c = Controller::new(dynamics, law, hi.controller_config(&rated).unwrap()).unwrap();
    for _ in 0..50 {
        rig.cycle(&mut c);
    }
    assert_eq!(c.mode(), Mode::Running);
    (rig, c)
}

fn run_until_stopped(
    rig: &mut Rig,
    c: &mut Controller<3, impl Dynamics<3>, impl rtarm_core::control::ControlLaw<3>>,
) -> StopCause {
    for _ in 0..100 {
        let r = rig.cycle(c);
        if let Mode::Stopped { cause } = r.mode {
            // One more cycle sends disable voltage again and changes nothing.
            rig.cycle(c);
            return cause;
        }
    }
    panic!("not stopped: {:?}", c.mode());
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
    assert!(matches!(
        c.mode(),
        Mode::Stopped {
            cause: StopCause::Requested
        }
    ));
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
