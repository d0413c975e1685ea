//! Bounded fuzzing (a fixed number of deterministic cases, so CI time is
//! bounded): the controller's frame intake and the daemon file parser.
//!
//! * Random frames (any 11-bit id, 0..=8 bytes), among them foreign SYNCs,
//!   TPDOs of the wrong length and of unknown nodes, reach the master's
//!   buses while the palletizer is held: nothing panics, every cycle
//!   closes, the hold survives frames that are not its drives', and what
//!   was not for the cycle is counted.
//! * Mutations of the example daemon file (lines dropped or repeated,
//!   values replaced by wrong ones, bytes inserted): the parser never
//!   panics, and every file it refuses gets errors that name the file and,
//!   where they have one, a line and column inside it.

mod common;

use common::{Rig, palletizer_config, palletizer_setup};
use proptest::prelude::*;
use rtarm_canopen::CanFrame;
use rtarm_canopen::wire::cob_id::CobId;
use rtarm_daemon::{Controller, Mode, config};
use rtarm_tests::runner;
use std::path::Path;

fn frame() -> impl Strategy<Value = CanFrame> {
    let id = prop_oneof![
        // Foreign SYNCs, TPDOs of the axes and of unknown nodes, anything.
        Just(0x080u16),
        (0x181u16..=0x183),
        (0x184u16..=0x1FF),
        (0x281u16..=0x283),
        0u16..=0x7FF,
    ];
    (id, prop::collection::vec(any::<u8>(), 0..=8)).prop_map(|(id, data)| CanFrame::new(id, &data).unwrap())
}

#[test]
fn the_frame_intake_survives_random_frames() {
    let hi = palletizer_config("[tolerance]\nmissing_tpdos = 10");
    let frames = prop::collection::vec((0usize..2, frame()), 1..40);
    runner(24)
        .run(&frames, |frames| {
            let mut rig = Rig::palletizer(&hi, [0.0, 0.2, 0.1]);
            let rated = rig.bring_up(&hi);
            let setup = palletizer_setup(&hi);
            let mut c = Controller::new(setup.model, setup.law, hi.controller_config(&rated, false).unwrap()).unwrap();
            for _ in 0..30 {
                rig.cycle(&mut c);
            }
            prop_assert_eq!(c.mode(), Mode::Running);
            let before = *c.counters();
            // What the frames may legitimately do: a short or long TPDO of
            // an axis is counted bad; a well-formed one from a known node
            // is taken as that drive's (CAN cannot tell who sent it).
            let spoofs_an_axis = frames.iter().any(|(_, f)| {
                matches!(CobId::classify(f.id()), CobId::Tpdo(_, n) | CobId::Emcy(n) | CobId::Heartbeat(n) if n.raw() <= 3)
            });
            for chunk in frames.chunks(4) {
                for (bus, f) in chunk {
                    rig.masters[*bus].inject(*f, rig.now).unwrap();
                }
                let r = rig.cycle(&mut c);
                prop_assert!(r.cycle >= before.cycles);
            }
            let n = c.counters();
            prop_assert!(n.cycles > before.cycles);
            if !spoofs_an_axis {
                // Nothing of the axes' own was forged: the hold goes on and
                // every foreign frame was counted, none used.
                prop_assert_eq!(c.mode(), Mode::Running, "{:?}", frames);
                prop_assert!(n.other_frames > before.other_frames, "{:?}", frames);
            }
            Ok(())
        })
        .unwrap();
}

/// Wrong values to put where a value was.
const WRONG: [&str; 12] = [
    "-1",
    "0",
    "1e309",
    "nan",
    "inf",
    "\"x\"",
    "[]",
    "[1, 2]",
    "true",
    "99999999999999999999",
    "{}",
    "[[0, 1]]",
];

#[derive(Debug, Clone)]
enum Mutation {
    Drop(usize),
    Repeat(usize),
    Value(usize, usize),
    Insert(usize, char),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Drop),
        any::<usize>().prop_map(Mutation::Repeat),
        (any::<usize>(), 0..WRONG.len()).prop_map(|(l, w)| Mutation::Value(l, w)),
        (
            any::<usize>(),
            prop::sample::select(vec!['[', ']', '=', '"', '#', '\n', 'x', '.', ','])
        )
            .prop_map(|(i, c)| Mutation::Insert(i, c)),
    ]
}

fn apply(text: &str, mutations: &[Mutation]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for m in mutations {
        let n = lines.len().max(1);
        match *m {
            Mutation::Drop(l) if !lines.is_empty() => {
                lines.remove(l % n);
            }
            Mutation::Repeat(l) if !lines.is_empty() => {
                let line = lines[l % n].clone();
                lines.insert(l % n, line);
            }
            Mutation::Value(l, w) if !lines.is_empty() => {
                let line = &mut lines[l % n];
                if let Some(eq) = line.find('=') {
                    line.truncate(eq + 1);
                    line.push(' ');
                    line.push_str(WRONG[w]);
                }
            }
            Mutation::Insert(i, c) => {
                let mut joined = lines.join("\n");
                let at = joined
                    .char_indices()
                    .map(|(k, _)| k)
                    .nth(i % joined.len().max(1))
                    .unwrap_or(0);
                joined.insert(at, c);
                lines = joined.lines().map(str::to_string).collect();
            }
            _ => {}
        }
    }
    lines.join("\n") + "\n"
}

#[test]
fn the_daemon_file_parser_refuses_bad_files_saying_where() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let path = dir.join("rtarmd.example.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let (refused, accepted) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
    runner(400)
        .run(&prop::collection::vec(mutation(), 1..4), |mutations| {
            let mutated = apply(&text, &mutations);
            let lines = mutated.lines().count() + 1;
            match config::parse(&mutated, &path, &config::RunOptions::default()) {
                Ok(_) => accepted.set(accepted.get() + 1),
                Err(errors) => {
                    refused.set(refused.get() + 1);
                    prop_assert!(!errors.0.is_empty());
                    for e in &errors.0 {
                        let shown = e.to_string();
                        prop_assert!(shown.starts_with(&path.display().to_string()), "{}", shown);
                        // A position, when there is one, is inside the file.
                        if e.line > 0 {
                            prop_assert!(e.line <= lines && e.column >= 1, "{}\n{}", shown, mutated);
                        } else {
                            prop_assert!(
                                !e.field.is_empty(),
                                "an error without a place names its field: {}",
                                shown
                            );
                        }
                    }
                }
            }
            Ok(())
        })
        .unwrap();
    let (refused, accepted) = (refused.get(), accepted.get());
    println!("daemon file mutations: {refused} refused, {accepted} accepted");
    assert!(
        refused > 100 && accepted > 0,
        "{refused} refused, {accepted} accepted"
    );
}
