//! Drive modes (issue 10): CSP and CSV, for drives that close their own
//! loops, against the palletizer's emulated drives (rtarm-drives' drive
//! bank, whose CSP and CSV loops are critically damped at 30 Hz at 1 ms
//! with the torque offset 0x60B2 added): bring-up maps each mode's RPDO1
//! and sets its mode (read back from the drives' dictionaries), a drive
//! without the mode is refused, enabling is bumpless, the hold and a
//! program stay within bounds measured here, and SS1 and quick stops keep
//! the set-point where it was and end with the drives disabled.

mod common;

use common::{Rig, palletizer_config, states};
use rtarm_canopen::ds402::State;
use rtarm_canopen::sdo::{ObjectDictionary, Value};
use rtarm_core::linalg::JointVector;
use rtarm_daemon::bringup::BringupErrorKind;
use rtarm_daemon::layout::CyclicMode;
use rtarm_daemon::program::{Phase, RepetitionReport};
use rtarm_daemon::{Controller, Mode, StopCause};

/// config/rtarmd.sim.toml's program (without its learning), at the rig's
/// 1 ms: the palletizer's S-curve, three repetitions.
const PICK: &str = r#"[[program]]
name = "pick"
trajectory = "scurve:1.2,0.4,-0.3@2s"
repetitions = 3
move_speed = 0.8
dwell_ms = 100
"#;

/// The rig's daemon file in `mode`, with `extra`.
fn file(mode: CyclicMode, extra: &str) -> String {
    format!(
        "{extra}\n[limits]\nfollowing_error = 0.05\n[drives]\nmode = \"{}\"\n",
        mode.name()
    )
}

/// Object `index`:`sub` of node `n` (1-based) as the drive holds it.
fn object(rig: &mut Rig, n: usize, index: u16, sub: u8) -> Value {
    rig.bank.nodes_mut()[n - 1]
        .objects
        .read(index, sub)
        .unwrap_or_else(|e| panic!("node {n}: {index:#06x}:{sub}: {e:?}"))
}

/// Every drive's current set-point of `mode` (0x607A or 0x60FF, drive
/// units) and torque offset 0x60B2 (‰).
fn setpoints(rig: &mut Rig, mode: CyclicMode) -> [(i64, i64); 3] {
    let target = match mode {
        CyclicMode::Csp => 0x607A,
        _ => 0x60FF,
    };
    core::array::from_fn(|i| {
        let t = object(rig, i + 1, target, 0).raw() as i32;
        let o = object(rig, i + 1, 0x60B2, 0).raw() as u16 as i16;
        (i64::from(t), i64::from(o))
    })
}

#[test]
fn csp_and_csv_bring_up_maps_their_rpdo_and_sets_the_mode() {
    for (mode, value, target) in [
        (CyclicMode::Csp, 8, 0x607A_0020),
        (CyclicMode::Csv, 9, 0x60FF_0020),
    ] {
        let hi = palletizer_config(&file(mode, ""));
        let mut rig = Rig::palletizer(&hi, [0.0, 0.2, 0.1]);
        rig.bring_up(&hi);
        for n in 1..=3 {
            let read = |rig: &mut Rig, index, sub| object(rig, n, index, sub).raw();
            assert_eq!(read(&mut rig, 0x6060, 0), value, "{mode}: node {n}: 0x6060");
            // RPDO1: controlword, the target, the torque offset; valid,
            // synchronous, on 0x200 + node.
            let entries: Vec<u32> = (0..=3).map(|sub| read(&mut rig, 0x1600, sub)).collect();
            assert_eq!(entries, [3, 0x6040_0010, target, 0x60B2_0010], "{mode}: node {n}");
            assert_eq!(read(&mut rig, 0x1400, 1), 0x200 + n as u32, "{mode}: node {n}");
            assert_eq!(read(&mut rig, 0x1400, 2), 1);
            // The TPDOs are every mode's.
            let tpdo1: Vec<u32> = (0..=2).map(|sub| read(&mut rig, 0x1A00, sub)).collect();
            assert_eq!(tpdo1, [2, 0x6041_0010, 0x6064_0020]);
            assert_eq!(read(&mut rig, 0x1A01, 1), 0x606C_0020);
            assert_eq!(read(&mut rig, 0x60B2, 0), 0, "no offset before the first RPDO");
        }
        assert_eq!(states(&mut rig), [State::SwitchOnDisabled; 3], "{mode}");
    }
}

#[test]
fn a_drive_without_the_mode_is_refused_at_bring_up() {
    // Node 2 supports CST only (0x6502 bit 9).
    let hi = palletizer_config(&file(CyclicMode::Csp, ""));
    let mut rig = Rig::palletizer(&hi, [0.0, 0.2, 0.1]);
    rig.supported_modes = Some((2, 1 << 9));
    let e = rig.try_bring_up(&hi).unwrap_err();
    assert_eq!((e.axis, e.node), (1, 2));
    assert_eq!(
        e.kind,
        BringupErrorKind::ModeNotSupported {
            mode: CyclicMode::Csp,
            modes: 0x200
        }
    );
    assert_eq!(
        e.to_string(),
        "axis 2 (node 2): drive does not support cyclic synchronous position ([drives] mode = \"csp\"; \
         0x6502 = 0x00000200, bit 7 clear; it supports: cst)"
    );
    // Nothing was mapped or switched to a mode on it.
    assert_eq!(object(&mut rig, 2, 0x6060, 0).raw(), 0);
    // CSV on a drive with none of the three, and CST on one with CSP only.
    for (mode, modes, text) in [
        (
            CyclicMode::Csv,
            0,
            "axis 3 (node 3): drive does not support cyclic synchronous velocity ([drives] mode = \"csv\"; \
             0x6502 = 0x00000000, bit 8 clear; it supports: none of cst, csp, csv)",
        ),
        (
            CyclicMode::Cst,
            1 << 7,
            "axis 3 (node 3): drive does not support cyclic synchronous torque ([drives] mode = \"cst\"; \
             0x6502 = 0x00000080, bit 9 clear; it supports: csp)",
        ),
    ] {
        let hi = palletizer_config(&file(mode, ""));
        let mut rig = Rig::palletizer(&hi, [0.0, 0.2, 0.1]);
        rig.supported_modes = Some((3, modes));
        assert_eq!(rig.try_bring_up(&hi).unwrap_err().to_string(), text);
    }
}

/// The palletizer in `mode` at rest at `q0`, with `extra`'s programs,
/// brought up; and the controller, before its first cycle.
fn brought_up(mode: CyclicMode, extra: &str, q0: [f64; 3]) -> (Rig, Controller<3, common::Dyn, common::Law>) {
    let hi = palletizer_config(&file(mode, extra));
    let mut rig = Rig::palletizer(&hi, q0);
    let rated = rig.bring_up(&hi);
    (rig, common::with_programs(&hi, &rated))
}

/// Largest |q_d − q| (rad) over 1000 cycles of holding, once enabled:
/// measured 0 (CSP) and 4.8e-5, one encoder count (CSV); four counts
/// allowed.
const HOLD_ERROR: [(CyclicMode, f64); 2] = [(CyclicMode::Csp, 2e-4), (CyclicMode::Csv, 2e-4)];

#[test]
fn enabling_is_bumpless_and_the_arm_holds() {
    for (mode, bound) in HOLD_ERROR {
        let q0 = [0.3, 0.2, -0.1];
        let (mut rig, mut c) = brought_up(mode, "", q0);
        let at_enable = setpoints(&mut rig, mode);
        let mut enabled_at = None;
        let mut worst: f64 = 0.0;
        let mut fastest: f64 = 0.0;
        for k in 0..1100 {
            let r = rig.cycle(&mut c);
            if r.mode == Mode::Running && enabled_at.is_none() {
                enabled_at = Some(k);
                // The set-point the drives were enabled with: the measured
                // position (CSP) or 0 (CSV), and the gravity at it.
                let sent = setpoints(&mut rig, mode);
                let g = rtarm_core::dynamics::Dynamics::gravity(&rig.bank.plant().model, &r.measured.q);
                for i in 0..3 {
                    let a = &c.config().axes[i];
                    let expected = match mode {
                        CyclicMode::Csp => a.units.rad_to_counts(a.direction * q0[i]),
                        _ => 0,
                    };
                    assert_eq!(sent[i].0, i64::from(expected), "{mode}: axis {}", i + 1);
                    let offset = a.units.permille_to_nm(sent[i].1 as i16) * a.direction;
                    assert!(
                        (offset - g[i]).abs() < 0.02 * g[i].abs().max(1.0),
                        "{mode}: axis {}: offset {offset} N·m for gravity {}",
                        i + 1,
                        g[i]
                    );
                }
            }
            if enabled_at.is_some() {
                assert_eq!(r.mode, Mode::Running, "{mode}: cycle {k}");
                worst = worst.max(r.error.amax());
                fastest = fastest.max(r.measured.qd.amax());
            }
        }
        println!(
            "{mode}: enabled at cycle {enabled_at:?} (set-points before {at_enable:?}), hold error ≤ {worst:.3e} rad, \
             |q̇| ≤ {fastest:.3e} rad/s"
        );
        assert!(enabled_at.is_some_and(|k| k < 100), "{mode}: {enabled_at:?}");
        assert!(worst < bound, "{mode}: hold error {worst} rad, bound {bound}");
        assert!(fastest < 0.01, "{mode}: the arm moved at {fastest} rad/s");
        assert_eq!(c.counters().missing_tpdos, 0);
    }
}

/// Largest system RMSE (Σ per-joint RMSE, rad) of a repetition of [`PICK`]
/// per mode, and of |q_d − q| while holding its end: measured 1.255e-3
/// (CSP: the drives' own loop, velocity feedforward from the target's
/// differences) and 1.215e-4 (CSV: rtarmd's position loop on the drives'
/// velocity loop) in each of the three repetitions (`cargo test -p
/// rtarm-daemon --test modes -- --nocapture`), with a margin of 1.6 and
/// 2.5.
const PICK_RMSE: [(CyclicMode, f64); 2] = [(CyclicMode::Csp, 2e-3), (CyclicMode::Csv, 3e-4)];

/// Runs the started program to its end: every repetition's report, and
/// the largest step of the drives' set-point (drive units) between cycles.
fn to_the_end(
    rig: &mut Rig,
    c: &mut Controller<3, common::Dyn, common::Law>,
    mode: CyclicMode,
) -> (Vec<RepetitionReport<3>>, i64) {
    let mut reports = Vec::new();
    let mut last = setpoints(rig, mode);
    let mut step = 0;
    for k in 0..100_000 {
        let r = rig.cycle(c);
        assert_eq!(r.mode, Mode::Running, "{mode}: cycle {k}");
        let now = setpoints(rig, mode);
        step = step.max((0..3).map(|i| (now[i].0 - last[i].0).abs()).max().unwrap());
        last = now;
        reports.extend(r.repetition);
        if r.phase == Phase::Idle {
            return (reports, step);
        }
    }
    panic!("{mode}: the program did not end");
}

#[test]
fn a_program_runs_in_csp_and_csv_within_its_bound() {
    for (mode, bound) in PICK_RMSE {
        let (mut rig, mut c) = brought_up(mode, PICK, [0.0, 0.0, 0.0]);
        for _ in 0..150 {
            rig.cycle(&mut c);
        }
        assert_eq!(c.mode(), Mode::Running);
        c.start_program(0, None).unwrap();
        let (reports, _) = to_the_end(&mut rig, &mut c, mode);
        assert_eq!(reports.len(), 3, "{mode}");
        for r in &reports {
            println!(
                "{mode}: repetition {}/{}: system RMSE {:.3e} rad, per joint {:?}, max {:?}",
                r.repetition,
                r.of,
                r.rmse_system(),
                r.rmse.as_slice(),
                r.max_error.as_slice()
            );
            assert!(r.rmse_system() < bound, "{mode}: {r:?}");
        }
        // Held at the end, (1.2, 0.4, -0.3) from the home.
        let end = JointVector::<3>::new(1.2, 0.4, -0.3);
        for _ in 0..300 {
            let r = rig.cycle(&mut c);
            assert!((c.reference().q - end).amax() < 1e-12);
            assert!(r.error.amax() < bound, "{mode}: {:?}", r.error);
        }
    }
}

/// What [`stop_during_the_program`] saw.
struct Stop {
    cause: StopCause,
    /// Largest set-point step (drive units) between cycles while the
    /// program ran, and from the stop's RPDOs on.
    moving: i64,
    stopping: i64,
    /// Cycles held under SS1.
    held: u32,
    /// The set-points the drives showed two cycles into the stop (the
    /// program's last RPDO, or already the stop's first on nodes 1 and 2),
    /// and after the last RPDO of the stop.
    at_stop: [i64; 3],
    last: [i64; 3],
    /// The largest per-cycle velocity change of the SS1 ramp (counts/s):
    /// q̇_d at the stop over the 200 ms ramp, one 1 ms cycle of it.
    ramp: i64,
}

/// A stop during the program in `mode` with `stop` (the `[stop]` table),
/// until the drives are disabled.
fn stop_during_the_program(mode: CyclicMode, stop: &str) -> Stop {
    let (mut rig, mut c) = brought_up(mode, &format!("{PICK}{stop}"), [0.0, 0.0, 0.0]);
    for _ in 0..150 {
        rig.cycle(&mut c);
    }
    c.start_program(0, None).unwrap();
    // Into the first repetition, mid-motion.
    let mut last = setpoints(&mut rig, mode);
    let mut moving = 0;
    for _ in 0..1100 {
        rig.cycle(&mut c);
        let now = setpoints(&mut rig, mode);
        moving = moving.max((0..3).map(|i| (now[i].0 - last[i].0).abs()).max().unwrap());
        last = now;
    }
    assert!(c.reference().qd.amax() > 0.3, "{mode}: moving");
    let ramp = (0..3)
        .map(|i| {
            let a = &c.config().axes[i];
            i64::from(
                a.units
                    .rad_per_s_to_counts_per_s(c.reference().qd[i] * 1e-3 / 0.2),
            )
            .abs()
        })
        .max()
        .unwrap();
    c.request_stop();
    // A drive acts on an RPDO at the next SYNC (node 3, on the rig's
    // second bus, at the one after): two cycles into the stop every drive
    // has had the program's last RPDO.
    let mut held = 0;
    for _ in 0..2 {
        let r = rig.cycle(&mut c);
        held += u32::from(matches!(r.mode, Mode::Holding { .. }));
    }
    last = setpoints(&mut rig, mode);
    let at_stop = last.map(|s| s.0);
    let mut stopping = 0;
    let cause = loop {
        let r = rig.cycle(&mut c);
        let now = setpoints(&mut rig, mode);
        stopping = stopping.max((0..3).map(|i| (now[i].0 - last[i].0).abs()).max().unwrap());
        last = now;
        if let Mode::Holding { .. } = r.mode {
            held += 1;
            assert!(r.error.amax() < 0.02, "{mode}: {:?}", r.error);
        }
        if let Mode::Stopped { cause } = r.mode {
            break cause;
        }
    };
    // One more cycle: the last RPDO has reached every drive.
    rig.cycle(&mut c);
    let last = setpoints(&mut rig, mode).map(|s| s.0);
    assert!(c.drives_disabled(), "{mode}: {:?}", c.drive_states());
    assert_eq!(states(&mut rig), [State::SwitchOnDisabled; 3], "{mode}");
    Stop {
        cause,
        moving,
        stopping,
        held,
        at_stop,
        last,
        ramp,
    }
}

#[test]
fn ss1_and_quick_stop_keep_the_set_point_and_disable_every_drive() {
    for mode in [CyclicMode::Csp, CyclicMode::Csv] {
        // SS1 (the default): the reference ramps down from where it was:
        // the target position never steps more than while moving (CSP);
        // the target velocity by at most twice the ramp's deceleration per
        // cycle plus the steps of the moving loop (the position loop's K
        // times a count or two of error change), where a jump would be
        // q̇_d itself, 200 ramp steps (CSV).
        let s = stop_during_the_program(mode, "");
        println!(
            "{mode} SS1: set-point steps ≤ {} while moving, ≤ {} while stopping (ramp {}); held {}",
            s.moving, s.stopping, s.ramp, s.held
        );
        assert_eq!(s.cause, StopCause::Requested);
        assert!(s.held >= 290, "{mode}: SS1 held {} cycles", s.held);
        let bound = match mode {
            CyclicMode::Csp => s.moving,
            _ => 2 * (s.moving + s.ramp),
        };
        assert!(s.stopping <= bound, "{mode}: {} > {bound}", s.stopping);
        // Quick stop: the drives' own reaction (0x605A); the target
        // position stays where it was (CSP), the velocity goes to 0 (CSV).
        let s = stop_during_the_program(mode, "[stop]\nfunction = \"quick-stop\"\n");
        println!(
            "{mode} quick stop: set-points at the stop {:?}, at the end {:?}",
            s.at_stop, s.last
        );
        assert_eq!(s.cause, StopCause::Requested);
        assert_eq!(s.held, 0);
        match mode {
            CyclicMode::Csp => {
                assert_eq!(s.stopping, 0, "the target position stays");
                assert_eq!(s.last, s.at_stop);
            }
            _ => {
                assert_eq!(s.last, [0; 3]);
                assert!(s.stopping <= s.at_stop.map(i64::abs).into_iter().max().unwrap());
            }
        }
    }
}
