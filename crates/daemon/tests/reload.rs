//! Reload (issue 10): a corpus of broken or restart-needing daemon files,
//! each refused with its own error; the live changes (scheme, gains,
//! limits, programs) accepted; and 1000 law swaps CT → FED → IJC while a
//! program runs on the emulated drives, each without a torque step.

mod common;

use common::palletizer_setup;
use rtarm_daemon::Mode;
use rtarm_daemon::config::{self, HiConfig, RunOptions};
use rtarm_daemon::controller::{Live, SafetyLimits};
use rtarm_daemon::program::{Phase, RepetitionReport};
use rtarm_daemon::reload;
use std::path::Path;

/// The running file: the palletizer at 1 ms on two interfaces, with a program.
const RUNNING: &str = r#"arm = "arms/palletizer.toml"
period_ms = 1.0
scheme = "ct"

[gains]
omega = 40.0

[limits]
following_error = 0.05

[[program]]
name = "pick"
trajectory = "scurve:1.2,0.4,-0.3@2s"
repetitions = 3

[[bus]]
iface = "mem0"
nodes = [1, 2]

[[bus]]
iface = "mem1"
nodes = [3]
"#;

fn parse(text: &str) -> Result<HiConfig, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/cell.toml");
    config::parse(text, &path, &RunOptions::default()).map_err(|e| e.to_string())
}

/// What a reload of `text` over [`RUNNING`] says: the live changes, or the
/// refusal.
fn reload_of(text: &str) -> Result<Vec<String>, String> {
    let running = parse(RUNNING).unwrap();
    let new = parse(text)?;
    reload::changes(&running, &new).map_err(|keys| format!("restart needed: {} changed", keys.join(", ")))
}

#[test]
fn broken_files_are_refused_each_with_its_own_error() {
    let edit = |from: &str, to: &str| {
        assert!(RUNNING.contains(from), "{from}");
        RUNNING.replacen(from, to, 1)
    };
    let corpus: Vec<(String, &str)> = vec![
        (
            edit("scheme = \"ct\"", "scheme = \"ct"),
            "cell.toml:3:13: invalid basic string",
        ),
        (
            edit("scheme = \"ct\"", "scheme = \"cct\""),
            "cell.toml:3:10: scheme: unknown scheme \"cct\"",
        ),
        (
            edit("omega = 40.0", "omega = -40.0"),
            "gains.omega: must be a positive number",
        ),
        (edit("omega = 40.0", "omega = 40.0\nkp = [1.0]"), "gains"),
        (edit("[gains]", "[gainz]"), "unknown field `gainz`"),
        (
            edit("following_error = 0.05", "following_error = [0.05, 0.05]"),
            "limits.following_error: 2 values for 3 joints",
        ),
        (
            edit("following_error = 0.05", "following_error = -1.0"),
            "limits.following_error",
        ),
        (edit("period_ms = 1.0", "period_ms = 0.0"), "period_ms"),
        (
            edit("arm = \"arms/palletizer.toml\"", "arm = \"arms/nope.toml\""),
            "cell.toml:1:7: arm: the arm file is not usable",
        ),
        (
            edit("nodes = [3]", "nodes = [3, 4]"),
            "has 3 joints but the buses list 4 node ids",
        ),
        (
            edit("nodes = [1, 2]", "nodes = [1, 1]"),
            "bus[1].nodes: node 1 twice",
        ),
        (
            edit(
                "trajectory = \"scurve:1.2,0.4,-0.3@2s\"",
                "trajectory = \"scurve:1.2,1.4,-0.3@2s\"",
            ),
            "program[1].trajectory: program pick: at t =",
        ),
        (
            edit("repetitions = 3", "repetitions = 0"),
            "program[1].repetitions: at least 1",
        ),
        (
            edit("[limits]", "run = \"place\"\n[limits]"),
            "unknown field `run`",
        ),
        // Restart needed: what bring-up wrote to the drives or the layout fixed.
        (
            edit("period_ms = 1.0", "period_ms = 2.0"),
            "restart needed: period_ms changed",
        ),
        (
            edit("iface = \"mem1\"", "iface = \"mem2\""),
            "restart needed: bus (interfaces, bit rates) changed",
        ),
        (
            edit("nodes = [3]", "nodes = [4]"),
            "restart needed: bus.nodes changed",
        ),
        (
            edit("following_error = 0.05", "following_error = 0.05\ntorque = -50.0"),
            "limits.torque",
        ),
        (
            edit(
                "following_error = 0.05",
                "following_error = 0.05\nvelocity = [2.0, 2.0]",
            ),
            "limits.velocity",
        ),
        (
            edit("[limits]", "[drives]\ncounts_per_rev = 4096\n[limits]"),
            "restart needed: drives changed",
        ),
        (
            edit("[limits]", "[drives]\nmode = \"csp\"\n[limits]"),
            "restart needed: drives.mode (written to the drives, 0x6060, and the PDO layout) changed",
        ),
        (
            edit("[limits]", "[heartbeat]\nmaster_node = 100\n[limits]"),
            "restart needed: heartbeat.master_node (the node every drive watches) changed",
        ),
        (
            edit("[limits]", "[stop]\nfunction = \"brake\"\n[limits]"),
            "stop.function: \"brake\": say ss1",
        ),
        (
            edit("[limits]", "[tolerance]\ncollect_fraction = 1.5\n[limits]"),
            "tolerance.collect_fraction: must be 0.05 to 0.95 of the period",
        ),
        (
            edit(
                "repetitions = 3",
                "repetitions = 3\n\n[[program]]\nname = \"pick\"\ntrajectory = \"home\"",
            ),
            "program[2].name: a second program named \"pick\"",
        ),
        (
            edit("arm = \"arms/palletizer.toml\"", "arm = \"arms/cmu-ddarm2.toml\""),
            "cell.toml",
        ),
    ];
    assert!(corpus.len() >= 20);
    let mut seen = Vec::new();
    for (text, expected) in &corpus {
        let e = reload_of(text).expect_err(expected);
        assert!(e.contains(expected), "{expected:?} not in:\n{e}");
        println!("refused: {}", e.lines().next().unwrap_or(""));
        seen.push(e);
    }
    // Each its own error.
    let mut unique = seen.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), seen.len(), "two files refused with the same error");
}

#[test]
fn the_scheme_its_gains_the_limits_and_the_programs_change_live() {
    assert_eq!(reload_of(RUNNING), Ok(vec![]));
    assert_eq!(
        reload_of(&RUNNING.replace("scheme = \"ct\"", "scheme = \"fed\"")),
        Ok(vec!["scheme ct -> fed".to_string()])
    );
    assert_eq!(
        reload_of(&RUNNING.replace("omega = 40.0", "omega = 30.0")),
        Ok(vec!["gains".to_string()])
    );
    let r = reload_of(&RUNNING.replace("following_error = 0.05", "following_error = 0.08")).unwrap();
    assert_eq!(
        r,
        ["limits.following_error [0.05, 0.05, 0.05] -> [0.08, 0.08, 0.08]"]
    );
    // The drives' limits, written to them while the arm runs.
    let r = reload_of(&RUNNING.replace("following_error = 0.05", "following_error = 0.05\ntorque = 50.0"))
        .unwrap();
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(
        r[0].starts_with("limits.torque [72.16, 126, 87.51] -> [50, 50, 50] (written to the drives, 0x6072)"),
        "{r:?}"
    );
    let r = reload_of(&RUNNING.replace("following_error = 0.05", "following_error = 0.05\nvelocity = 2.0"))
        .unwrap();
    assert_eq!(
        r,
        ["limits.velocity [3, 3, 3] -> [2, 2, 2] (written to the drives, 0x6080)"]
    );
    // How the drives watch rtarmd, written to them while the arm runs.
    let r = reload_of(&RUNNING.replace(
        "[limits]",
        "[heartbeat]\nperiod_ms = 50\non_loss = \"disable-voltage\"\n[drives]\nquick_stop_option = 6\n[limits]",
    ))
    .unwrap();
    assert_eq!(
        r,
        [
            "heartbeat period 20 -> 50 ms, timeout 60 -> 150 ms, on_loss quick-stop -> disable-voltage (written to \
             the drives, 0x1017, 0x1016, 0x6007)",
            "drives.quick_stop_option 2 -> 6 (written to the drives, 0x605A)"
        ]
    );
    // How it stops, and how long it waits for TPDOs.
    let r = reload_of(&RUNNING.replace("[limits]", "[stop]\nfunction = \"quick-stop\"\n[limits]")).unwrap();
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(
        r[0].starts_with("stop Ss1 {") && r[0].contains("-> QuickStop"),
        "{r:?}"
    );
    let r = reload_of(&RUNNING.replace("[limits]", "[tolerance]\nmissing_tpdos = 5\n[limits]")).unwrap();
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(
        r[0].starts_with("tolerance: missing_tpdos ") && r[0].contains("-> 5,"),
        "{r:?}"
    );
    // The programs: added, changed or removed, live.
    for edited in [
        RUNNING.replace("repetitions = 3", "repetitions = 4"),
        RUNNING.replace(
            "repetitions = 3",
            "repetitions = 3\n\n[[program]]\nname = \"place\"\ntrajectory = \"scurve:0.2,0.1,0.0@1s\"",
        ),
        RUNNING.replace("[[program]]", "[[programme]]").replace(
            "[[programme]]\nname = \"pick\"\ntrajectory = \"scurve:1.2,0.4,-0.3@2s\"\nrepetitions = 3\n",
            "",
        ),
    ] {
        assert_eq!(
            reload_of(&edited),
            Ok(vec![reload::PROGRAMS.to_string()]),
            "{edited}"
        );
    }
    // Where a program is written in the file does not matter.
    let moved = RUNNING.replace("[gains]\nomega = 40.0\n", "").replace(
        "[[bus]]\niface = \"mem0\"",
        "[gains]\nomega = 40.0\n\n[[bus]]\niface = \"mem0\"",
    );
    assert_eq!(reload_of(&moved), Ok(vec![]));
}

/// The palletizer at 1 ms running `pick` (its S-curve repeated) under
/// `laws[0]`, swapping to the next of `laws` every 25 cycles (a reload
/// takes over in 20) `swaps` times: the repetitions, and the largest torque
/// step at a swap beyond the largest of the 100 cycles before it.
fn run_with_swaps(his: &[HiConfig], swaps: u32, repetitions: Option<u32>) -> (Vec<RepetitionReport<3>>, f64) {
    let (mut rig, mut c) = common::held_with_programs(&his[0], [0.0, 0.0, 0.0]);
    c.start_program(0, repetitions).unwrap();
    let laws: Vec<_> = his.iter().map(|h| palletizer_setup(h).law).collect();
    let limit = 72.16_f64;
    let following_error = rtarm_core::linalg::JointVector::<3>::from_element(0.05);
    let (mut steps, mut reports): (Vec<f64>, Vec<RepetitionReport<3>>) = (Vec::new(), Vec::new());
    let mut last = rig.cycle(&mut c).torque;
    let (mut done, mut worst_excess) = (0u32, f64::NEG_INFINITY);
    for k in 0..100_000 {
        let swapped = k % 25 == 0 && done < swaps;
        if swapped {
            assert!(
                c.reload(
                    laws[(done as usize + 1) % laws.len()],
                    *c.model(),
                    Live {
                        limits: SafetyLimits {
                            following_error,
                            ..*c.safety_limits()
                        },
                        reload: u64::from(done) + 1,
                        ..Live::of(c.config(), None)
                    }
                )
                .is_none()
            );
            done += 1;
        }
        let r = rig.cycle(&mut c);
        assert_eq!(r.mode, Mode::Running, "cycle {k}");
        // The law it replaced comes back after the swap, once; the one in
        // control is the reload's of that number.
        assert_eq!(c.take_replaced().is_some(), swapped, "cycle {k}");
        assert_eq!(c.law_from_reload(), u64::from(done), "cycle {k}");
        let step = (r.torque - last).amax();
        if swapped && steps.len() >= 100 {
            let before = steps[steps.len() - 100..].iter().cloned().fold(0.0, f64::max);
            worst_excess = worst_excess.max(step - before);
            assert!(
                step <= before + 0.01 * limit,
                "swap {done}: step {step} after at most {before}"
            );
        }
        steps.push(step);
        last = r.torque;
        reports.extend(r.repetition);
        if r.phase == Phase::Idle {
            break;
        }
    }
    assert_eq!(
        (done, c.reloads()),
        (swaps, u64::from(swaps)),
        "the program ended first"
    );
    (reports, worst_excess)
}

/// The palletizer's arm file with `from` replaced by `to`, written under
/// the temporary directory as `name`; its path.
fn arm_file_with(name: &str, from: &str, to: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/arms/palletizer.toml"),
    )
    .unwrap();
    assert!(text.contains(from), "{from}");
    let dir = std::env::temp_dir().join(format!("rtarm-reload-arm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

/// An identified model of the arm (other masses and friction, the same
/// joints) comes in live, and the controller's dynamics are its; another
/// length is another arm: restart needed.
#[test]
fn an_identified_model_of_the_arm_comes_in_live_another_arm_needs_a_restart() {
    let heavier = arm_file_with(
        "identified.toml",
        "link = { mass = 4.0, com = [-0.275, 0.0, 0.0]",
        "link = { mass = 4.8, com = [-0.27, 0.0, 0.0]",
    );
    let identified = RUNNING.replace("arm = \"arms/palletizer.toml\"", &format!("arm = {heavier:?}"));
    let r = reload_of(&identified).unwrap();
    assert_eq!(r.len(), 1, "{r:?}");
    assert!(
        r[0].starts_with(
            "arm Parallelogram palletizer (seed 000): its model (inertias, friction, motors, home) from "
        ) && r[0].ends_with("identified.toml"),
        "{r:?}"
    );
    let longer = arm_file_with("longer.toml", "a = 0.55", "a = 0.56");
    let e = reload_of(&RUNNING.replace("arm = \"arms/palletizer.toml\"", &format!("arm = {longer:?}")))
        .unwrap_err();
    assert_eq!(
        e,
        "restart needed: arm (its joints, coupling or gear ratios) changed"
    );
    // In the controller: the law and its model swap together.
    let running = parse(RUNNING).unwrap();
    let (mut rig, mut c) = common::held_with_programs(&running, [0.0, 0.3, -0.2]);
    let new = parse(&identified).unwrap();
    let setup = palletizer_setup(&new);
    let q = rtarm_core::linalg::JointVector::<3>::new(0.0, 0.3, -0.2);
    let zero = rtarm_core::linalg::JointVector::<3>::zeros();
    use rtarm_core::dynamics::Dynamics;
    let before = c.model().inverse_dynamics(&q, &zero, &zero);
    let limits = *c.safety_limits();
    let live = Live {
        limits,
        ..Live::of(c.config(), None)
    };
    assert!(c.reload(setup.law, setup.model, live).is_none());
    for _ in 0..30 {
        assert_eq!(rig.cycle(&mut c).mode, Mode::Running);
    }
    assert_eq!(c.reloads(), 1);
    let after = c.model().inverse_dynamics(&q, &zero, &zero);
    assert_eq!(after, setup.model.inverse_dynamics(&q, &zero, &zero));
    // 0.8 kg more on the upper arm: more gravity torque at the shoulder.
    assert!(after[1].abs() > before[1].abs() + 0.5, "{before} -> {after}");
    let _ = std::fs::remove_dir_all(heavier.parent().unwrap());
}

/// A reload that comes while the last one's law still takes over waits
/// for it; one that comes while it waits replaces it, unused: the third
/// law is in control after the first, and says it is the third's.
#[test]
fn a_reload_waiting_for_the_last_to_take_over_is_replaced_by_the_next() {
    let running = parse(RUNNING).unwrap();
    let (mut rig, mut c) = common::held_with_programs(&running, [0.0, 0.0, 0.0]);
    let fed = parse(&RUNNING.replace("scheme = \"ct\"", "scheme = \"fed\"")).unwrap();
    let live = |reload| Live {
        reload,
        ..Live::of(c.config(), None)
    };
    let (first, second, third) = (live(1), live(2), live(3));
    let law = || palletizer_setup(&fed).law;
    assert!(c.reload(law(), *c.model(), first).is_none());
    rig.cycle(&mut c);
    assert_eq!((c.reloads(), c.law_from_reload()), (1, 1));
    assert!(c.take_replaced().is_some());
    assert!(c.reload(law(), *c.model(), second).is_none());
    rig.cycle(&mut c);
    assert!(
        c.take_replaced().is_none(),
        "the second waits for the first's take-over"
    );
    assert!(
        c.reload(law(), *c.model(), third).is_some(),
        "the second comes back unused"
    );
    let mut cycles = 1;
    while c.take_replaced().is_none() {
        assert_eq!(rig.cycle(&mut c).mode, Mode::Running);
        cycles += 1;
        assert!(cycles <= 25, "the third never came in");
    }
    assert_eq!((c.reloads(), c.law_from_reload()), (2, 3));
    assert_eq!(cycles, 20, "in at the first's take-over's end");
}

/// A reload to `[stop] function = "quick-stop"`: the next stop asked for
/// is a quick stop, not the SS1 of the running file.
#[test]
fn a_reloaded_stop_function_is_the_next_stops() {
    let running = parse(RUNNING).unwrap();
    let stopping = |reload_to: Option<&str>| {
        let (mut rig, mut c) = common::held_with_programs(&running, [0.0, 0.0, 0.0]);
        if let Some(text) = reload_to {
            let new = parse(text).unwrap();
            let setup = palletizer_setup(&new);
            let config = new.controller_config::<3>(&rig.rated_torque_mnm, false).unwrap();
            let live = Live::of(&config, None);
            assert!(c.reload(setup.law, setup.model, live).is_none());
        }
        for _ in 0..30 {
            assert_eq!(rig.cycle(&mut c).mode, Mode::Running);
        }
        c.request_stop();
        rig.cycle(&mut c).mode
    };
    assert!(matches!(stopping(None), Mode::Holding { .. }), "SS1 holds first");
    let quick = RUNNING.replace("[limits]", "[stop]\nfunction = \"quick-stop\"\n[limits]");
    let mode = stopping(Some(&quick));
    assert!(matches!(mode, Mode::Stopping { .. }), "{mode:?}");
}

#[test]
fn a_thousand_reloads_ct_fed_ijc_while_a_program_runs_step_free() {
    let program = "[[program]]\nname = \"pick\"\ntrajectory = \"scurve:1.2,0.4,-0.3@2s\"\nrepetitions = 10\ndwell_ms = 100\n";
    let file = |scheme: &str| {
        parse(&format!(
            "arm = \"arms/palletizer.toml\"\nperiod_ms = 1.0\nscheme = \"{scheme}\"\n[gains]\nomega = 40.0\n{program}\n[[bus]]\niface = \"mem0\"\nnodes = [1, 2]\n[[bus]]\niface = \"mem1\"\nnodes = [3]\n"
        ))
        .unwrap()
    };
    let his: Vec<HiConfig> = ["ct", "fed", "ijc"].iter().map(|s| file(s)).collect();
    for new in &his[1..] {
        assert!(reload::changes(&his[0], new).is_ok_and(|live| live.len() == 1));
    }
    // Each law alone: the bound on the swapped run's error is the worst.
    let alone: Vec<f64> = (0..3)
        .map(|i| {
            let one = [his[i].clone()];
            let (reports, _) = run_with_swaps(&one, 0, Some(1));
            reports.iter().map(|r| r.rmse_system()).fold(0.0, f64::max)
        })
        .collect();
    println!(
        "alone: CT {:.3e}, FED {:.3e}, IJC {:.3e} (system RMSE, rad)",
        alone[0], alone[1], alone[2]
    );
    let worst = alone.iter().cloned().fold(0.0, f64::max);
    let (reports, excess) = run_with_swaps(&his, 1000, None);
    println!(
        "1000 swaps: largest step beyond the 100 cycles before: {excess:.4} N·m (allowed {:.4})",
        0.01 * 72.16
    );
    assert_eq!(reports.len(), 10, "the program completed");
    for r in &reports {
        println!("repetition {}: system RMSE {:.3e}", r.repetition, r.rmse_system());
        assert!(
            r.rmse_system() <= worst * 1.2,
            "{r:?} vs the worst law alone {worst}"
        );
    }
}

/// In CSV the gains set rtarmd's position loop (K_p / K_d, fixed at
/// start): a change needs a restart; in CSP the law is not evaluated, and
/// its scheme and gains change live as in CST.
#[test]
fn in_csv_the_gains_set_the_position_loop_and_need_a_restart() {
    let in_mode = |mode: &str| RUNNING.replace("[limits]", &format!("[drives]\nmode = \"{mode}\"\n[limits]"));
    let csv = in_mode("csv");
    let running = parse(&csv).unwrap();
    // Critically damped at 40 rad/s: K_p / K_d = ω² / 2ω = 20 1/s.
    assert_eq!(running.csv_position_gain, vec![20.0; 3]);
    let new = parse(&csv.replace("omega = 40.0", "omega = 60.0")).unwrap();
    assert_eq!(new.csv_position_gain, vec![30.0; 3]);
    assert_eq!(
        reload::changes(&running, &new),
        Err(vec![
            "gains (in CSV rtarmd's position loop gain K_p / K_d, fixed at start)"
        ])
    );
    assert_eq!(reload::changes(&running, &parse(&csv).unwrap()), Ok(vec![]));
    let csp = in_mode("csp");
    let running = parse(&csp).unwrap();
    let new = parse(&csp.replace("omega = 40.0", "omega = 60.0")).unwrap();
    assert_eq!(reload::changes(&running, &new), Ok(vec!["gains".to_string()]));
}
