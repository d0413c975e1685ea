//! Programs in the daemon file (issue 10): parsed and checked against the
//! limits before anything moves, and run by the controller against the
//! palletizer's emulated drives: bumpless from the hold, every repetition
//! reported, the end held; a stop during a program is SS1 from the moving
//! arm.

mod common;

use common::{Rig, palletizer_config, states};
use rtarm_canopen::ds402::State;
use rtarm_daemon::program::{Phase, RepetitionReport, StartError};
use rtarm_daemon::{Controller, Mode, StopCause};
use std::path::Path;

const PICK: &str = r#"run = "pick"
[[program]]
name = "pick"
trajectory = "scurve:1.2,0.4,-0.3@2s"
repetitions = 3
dwell_ms = 100
"#;

fn parse(extra: &str) -> String {
    let text = format!(
        "arm = \"arms/palletizer.toml\"\nperiod_ms = 1.0\nscheme = \"ct\"\n{extra}\n[[bus]]\niface = \"mem0\"\nnodes = [1, 2]\n[[bus]]\niface = \"mem1\"\nnodes = [3]\n"
    );
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/test.toml");
    match rtarm_daemon::config::parse(&text, &path, &Default::default()) {
        Ok(_) => "accepted".into(),
        Err(e) => e.to_string(),
    }
}

#[test]
fn programs_are_checked_before_anything_moves() {
    assert_eq!(parse(PICK), "accepted");
    let cases = [
        (
            PICK.replace("1.2,0.4,-0.3", "1.2,1.4,-0.3"),
            "test.toml:7:14: program[1].trajectory: program pick: at t = ",
            "joint 2 (upper-arm) is at 1.2",
        ),
        (
            PICK.replace("1.2,0.4,-0.3@2s", "4,0,0@5s"),
            "program[1].trajectory: program pick: at t = ",
            "outside its range [-3.1, 3.1]",
        ),
        (
            PICK.replace("1.2,0.4,-0.3@2s", "1,0,0@0.3s"),
            "program pick: at t = ",
            "beyond 90 % of its velocity limit 3",
        ),
        (
            PICK.replace("scurve:1.2,0.4,-0.3", "scurve:1.2,0.4"),
            "test.toml:7:14: program[1].trajectory:",
            "2 values",
        ),
        (
            PICK.replace("scurve:", "spiral:"),
            "program[1].trajectory: unknown trajectory",
            "spiral",
        ),
        (
            PICK.replace("run = \"pick\"", "run = \"place\""),
            "test.toml:4:7: run: no program named \"place\"",
            "programs: pick",
        ),
        (
            format!("{PICK}[[program]]\nname = \"pick\"\ntrajectory = \"t1\"\n"),
            "program[2].name: a second program named \"pick\"",
            "",
        ),
        (
            format!("{PICK}start = [0.1, 0.2]\n"),
            "program[1].start: 2 values for 3 joints",
            "",
        ),
        (
            PICK.replace("repetitions = 3", "repetitions = 0"),
            "program[1].repetitions: at least 1",
            "",
        ),
        (
            format!("{PICK}move_speed = 1.5\n"),
            "program[1].move_speed: a fraction of the velocity limits",
            "",
        ),
        (format!("{PICK}speed = 1\n"), "unknown field `speed`", ""),
        (
            PICK.replace("@2s", "@-2s"),
            "program[1].trajectory:",
            "trajectory duration",
        ),
        (
            format!("{PICK}ilc = \"q-type\"\n"),
            "program[1].ilc: unknown ILC law \"q-type\": p-type or pd-type",
            "",
        ),
        (
            format!("{PICK}ilc_gain = 5.0\n"),
            "program[1].ilc_gain: set ilc = \"p-type\" or \"pd-type\" to learn",
            "",
        ),
        (
            format!("{PICK}ilc = \"pd-type\"\nilc_lead = 3\n"),
            "program[1].ilc: program pick: a phase lead belongs to the p-type ILC law",
            "",
        ),
        (
            format!("{PICK}ilc = \"p-type\"\nilc_filter = 1.5\n"),
            "program[1].ilc: program pick: ILC filter 1.5: the pole must be in [0, 1)",
            "",
        ),
        (
            format!("{PICK}ilc = \"p-type\"\nilc_gain = [1.0, 2.0]\n"),
            "program[1].ilc: program pick:",
            "2 values",
        ),
    ];
    for (text, first, second) in cases {
        let e = parse(&text);
        assert!(
            e.contains(first) && e.contains(second),
            "{first:?} / {second:?} not in:\n{e}"
        );
    }
    // --run names a program too.
    let text = format!(
        "arm = \"arms/palletizer.toml\"\nperiod_ms = 1.0\nscheme = \"ct\"\n{PICK}\n[[bus]]\niface = \"mem0\"\nnodes = [1, 2]\n[[bus]]\niface = \"mem1\"\nnodes = [3]\n"
    );
    let run = rtarm_daemon::config::RunOptions {
        run: Some("drop".into()),
        ..Default::default()
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/test.toml");
    let e = rtarm_daemon::config::parse(&text, &path, &run)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--run: no program named \"drop\" (programs: pick)"),
        "{e}"
    );
}

/// The palletizer held at `q0`, with the programs of `extra`.
fn holding(extra: &str, q0: [f64; 3]) -> (Rig, Controller<3, common::Dyn, common::Law>) {
    common::held_with_programs(&palletizer_config(extra), q0)
}

#[test]
fn a_program_starts_bumpless_from_the_hold_reports_every_repetition_and_ends_holding() {
    let (mut rig, mut c) = holding(PICK, [0.3, -0.2, 0.1]);
    // The torque steps of 100 cycles of holding.
    let mut last = rig.cycle(&mut c).torque;
    let mut hold_step: f64 = 0.0;
    for _ in 0..100 {
        let r = rig.cycle(&mut c);
        hold_step = hold_step.max((r.torque - last).amax());
        last = r.torque;
    }
    c.start_program(0, None).unwrap();
    assert_eq!(c.start_program(0, None), Err(StartError::Busy));
    let torque_limit = 72.16_f64.min(126.0).min(87.51);
    let (mut reports, mut phases): (Vec<RepetitionReport<3>>, Vec<Phase>) = (Vec::new(), Vec::new());
    let mut first_steps: f64 = 0.0;
    for k in 0..20_000 {
        let r = rig.cycle(&mut c);
        assert_eq!(r.mode, Mode::Running, "cycle {k}");
        if k < 20 {
            first_steps = first_steps.max((r.torque - last).amax());
        }
        last = r.torque;
        phases.push(r.phase);
        reports.extend(r.repetition);
        if r.phase == Phase::Idle {
            break;
        }
    }
    // Bumpless: the first cycles of the approach step the torque no more
    // than holding did, plus 1 % of the torque limit.
    println!("torque step: holding {hold_step:.4} N·m, first program cycles {first_steps:.4} N·m");
    assert!(
        first_steps <= hold_step + 0.01 * torque_limit,
        "{first_steps} vs {hold_step}"
    );
    let mut order = phases.clone();
    order.dedup();
    use Phase::*;
    assert_eq!(
        order,
        [
            Approach, Dwell, Repetition, Return, Dwell, Repetition, Return, Dwell, Repetition, Idle
        ]
    );
    // 2 s at 1 ms: 2001 samples per repetition.
    assert_eq!(phases.iter().filter(|p| **p == Repetition).count(), 3 * 2001);
    assert_eq!(reports.len(), 3);
    for (i, r) in reports.iter().enumerate() {
        println!(
            "repetition {}/{}: rmse {:?}, max {:?}",
            r.repetition,
            r.of,
            r.rmse.as_slice(),
            r.max_error.as_slice()
        );
        assert_eq!((r.repetition, r.of, r.program), (i as u32 + 1, 3, 0));
        // CT on the model-true plant at 1 ms tracks within a milliradian.
        assert!(r.rmse_system() < 3e-3, "{r:?}");
        assert!(r.max_error.amax() < 5e-3, "{r:?}");
    }
    // Held at the end, (1.2, 0.4, -0.3) from the home (0, 0, 0).
    let end = rtarm_core::linalg::JointVector::<3>::new(1.2, 0.4, -0.3);
    for _ in 0..300 {
        let r = rig.cycle(&mut c);
        assert!((c.reference().q - end).amax() < 1e-12);
        assert!(r.error.amax() < 2e-3, "{:?}", r.error);
    }
    assert_eq!(c.running_program(), None);
    // Another run, two repetitions, from the end: the approach goes back.
    c.start_program(0, Some(2)).unwrap();
    assert_eq!(c.running_program(), Some((0, 1, 2)));
}

#[test]
fn a_stop_requested_during_a_program_is_ss1_from_the_moving_arm() {
    let (mut rig, mut c) = holding(PICK, [0.0, 0.0, 0.0]);
    c.start_program(0, None).unwrap();
    // Into the first repetition (no approach from the home), mid-motion.
    let mut fastest: f64 = 0.0;
    for _ in 0..1100 {
        let r = rig.cycle(&mut c);
        fastest = fastest.max(r.measured.qd.amax());
    }
    assert_eq!(c.running_program(), Some((0, 1, 3)));
    assert!(fastest > 0.3, "moving: {fastest} rad/s");
    c.request_stop();
    let mut held = 0;
    let cause = loop {
        let r = rig.cycle(&mut c);
        held += u32::from(matches!(r.mode, Mode::Holding { .. }));
        if let Mode::Holding { .. } = r.mode {
            assert!(r.error.amax() < 0.02, "{:?}", r.error);
        }
        if let Mode::Stopped { cause } = r.mode {
            break cause;
        }
    };
    assert_eq!(cause, StopCause::Requested);
    assert!(held >= 290, "SS1 held {held} cycles");
    assert!(c.drives_disabled());
    assert_eq!(states(&mut rig), [State::SwitchOnDisabled; 3]);
}

const LEARN: &str = r#"[[program]]
name = "pick"
trajectory = "scurve:1.2,0.4,-0.3@2s"
repetitions = 6
dwell_ms = 100
ilc = "p-type"
# Designed (issue 13): the fixed default (Φ = K_p in torque units)
# diverged here within 6 repetitions; it used to be set by hand to 1000.
"#;

/// Runs the started program to its end: every repetition's report.
fn to_the_end(rig: &mut Rig, c: &mut Controller<3, common::Dyn, common::Law>) -> Vec<RepetitionReport<3>> {
    let mut reports = Vec::new();
    for _ in 0..100_000 {
        let r = rig.cycle(c);
        assert_eq!(r.mode, Mode::Running);
        reports.extend(r.repetition);
        if r.phase == Phase::Idle {
            return reports;
        }
    }
    panic!("the program did not end");
}

#[test]
fn learning_lowers_the_error_over_repetitions_and_survives_a_restart() {
    let (mut rig, mut c) = holding(LEARN, [0.0, 0.0, 0.0]);
    c.start_program(0, None).unwrap();
    let reports = to_the_end(&mut rig, &mut c);
    let rmse: Vec<f64> = reports.iter().map(|r| r.rmse_system()).collect();
    for r in &reports {
        println!(
            "repetition {}: system RMSE {:.3e}, {:?}",
            r.repetition,
            r.rmse_system(),
            r.learning
        );
    }
    assert_eq!(reports.len(), 6);
    assert!(rmse[5] < rmse[0] / 2.0, "{rmse:?}");
    assert_eq!(reports[5].learning.map(|l| l.1), Some(6));
    let (input, learned_from) = c.learned(0).map(|(u, n)| (u.to_vec(), n)).unwrap();

    // A new rtarmd (controller and drives): the input put back, the next
    // repetition starts where learning left off.
    let (mut rig, mut c) = holding(LEARN, [0.0, 0.0, 0.0]);
    c.restore_learned(0, &input, learned_from).unwrap();
    c.start_program(0, Some(1)).unwrap();
    let next = to_the_end(&mut rig, &mut c);
    println!("after the restart: system RMSE {:.3e}", next[0].rmse_system());
    assert!(
        next[0].rmse_system() <= rmse[5] * 1.1,
        "{} vs {}",
        next[0].rmse_system(),
        rmse[5]
    );
    assert_eq!(next[0].learning.map(|l| l.1), Some(7));
}
