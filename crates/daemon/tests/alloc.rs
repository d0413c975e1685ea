//! `Controller::start_cycle` and `Controller::poll` allocate nothing after
//! warm-up, counted by a global allocator around each call only (the rig's
//! emulated drives are not under test): holding, starting and running a
//! learning program through its repetitions (the ILC update at the end of
//! each included), and stopping; in CST, and in CSP and CSV (the model
//! torque and the drives' set-points instead of the law).

mod common;

use common::{Rig, palletizer_config, palletizer_setup};
use rtarm_canopen::time::Duration;
use rtarm_daemon::{Controller, Mode};

use rtarm_tests::counting::{Counting, allocations};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn cycle_allocates_nothing_after_warm_up() {
    counted_run("");
}

#[test]
fn cycle_allocates_nothing_in_csp_and_csv() {
    counted_run("[drives]\nmode = \"csp\"\n");
    counted_run("[drives]\nmode = \"csv\"\n");
}

/// Holds, runs a learning program and stops the palletizer of the rig's
/// daemon file with `extra`, counting the cycle's allocations.
fn counted_run(extra: &str) {
    let hi = palletizer_config(&format!(
        "{extra}[[program]]\nname = \"short\"\ntrajectory = \"quintic:0.1,0.1,0.1@0.1s\"\nrepetitions = 2\ndwell_ms = 10\nstart = [0.1, 0.2, 0.0]\nilc = \"p-type\"\nilc_gain = 100.0\n",
    ));
    let mut rig = Rig::palletizer(&hi, [0.1, 0.2, 0.0]);
    let rated = rig.bring_up(&hi);
    let setup = palletizer_setup(&hi);
    let (dynamics, law) = (setup.model, setup.law);
    let programs = hi.programs(&setup).unwrap();
    let mut c = Controller::new(dynamics, law, hi.controller_config(&rated, false).unwrap())
        .unwrap()
        .with_programs(programs)
        .unwrap();
    for _ in 0..30 {
        rig.cycle(&mut c);
    }
    assert_eq!(c.mode(), Mode::Running);
    // The counter itself works.
    let before = allocations();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert_eq!(allocations() - before, 1);

    let mut counted = 0;
    let mut polls = 0;
    let mut held = 0;
    let mut repetitions = 0;
    for k in 0..1100 {
        if k == 1 {
            let a = allocations();
            c.start_program(0, None).unwrap();
            counted += allocations() - a;
        }
        if k == 700 {
            // Through the stop path too.
            c.request_stop();
        }
        let t = rig.now;
        let a = allocations();
        c.start_cycle(t, rig.buses());
        counted += allocations() - a;
        rig.exchange();
        loop {
            let a = allocations();
            let r = c.poll(t + Duration::from_micros(100), rig.buses());
            counted += allocations() - a;
            polls += 1;
            if let Some(r) = r {
                held += u32::from(matches!(r.mode, Mode::Holding { .. }));
                repetitions += u32::from(r.repetition.is_some());
                break;
            }
        }
        rig.now += Duration::from_millis(1);
    }
    assert!(c.is_stopped());
    assert!(held >= 290, "through SS1 (300 ms): {held} cycles");
    assert!(polls >= 1100);
    assert_eq!(repetitions, 2, "the program ran to its end");
    assert_eq!(c.learned(0).map(|(_, n)| n), Some(2), "and learned from both");
    assert_eq!(
        counted, 0,
        "{}: allocations in {polls} polls and 1100 cycle starts",
        hi.drive_mode
    );
}
