//! `Controller::start_cycle` and `Controller::poll` allocate nothing after
//! warm-up, counted by a global allocator around each call only (the rig's
//! emulated drives are not under test): holding, starting and running a
//! learning program through its repetitions (the ILC update at the end of
//! each included), and stopping; in CST, and in CSP and CSV (the model
//! torque and the drives' set-points instead of the law). And rtarmd's
//! whole RT loop ([`RtLoop::run`]) for 100 000 cycles through every
//! scheme, with telemetry, a program, reloads and new programs swapped in
//! (`rt_loop_*`).

mod common;

use common::{Law, Rig, palletizer_config, palletizer_config_with, palletizer_setup};
use rtarm_canopen::time::{Duration, Instant};
use rtarm_core::linalg::JointVector;
use rtarm_daemon::bringup::BringupStatus;
use rtarm_daemon::clock::{Clock, Errno};
use rtarm_daemon::controller::{Live, SafetyLimits};
use rtarm_daemon::limits::LimitWriter;
use rtarm_daemon::program::{NewPrograms, ProgramRunner, Relearn};
use rtarm_daemon::rt::{
    Collect, Events, HoldStats, ProgramRequest, ProgramStart, Replaced, RtEvent, RtLoop, Shared, Snapshot,
    Swap, Swaps, encode_program_request,
};
use rtarm_daemon::sim;
use rtarm_daemon::telemetry::Record;
use rtarm_daemon::{Mode, StopCause};
use std::cell::{Cell, RefCell};
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};

use rtarm_tests::counting::{Counting, allocations, uncounted};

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

/// `extra` and the learning program of [`counted_run`].
fn extra_program(extra: &str) -> String {
    format!(
        "{extra}[[program]]\nname = \"short\"\ntrajectory = \"quintic:0.1,0.1,0.1@0.1s\"\nrepetitions = 2\ndwell_ms = 10\nstart = [0.1, 0.2, 0.0]\nilc = \"p-type\"\nilc_gain = 100.0\n",
    )
}

/// Holds, runs a learning program and stops the palletizer of the rig's
/// daemon file with `extra`, counting the cycle's allocations.
fn counted_run(extra: &str) {
    let hi = palletizer_config(&extra_program(extra));
    let mut rig = Rig::palletizer(&hi, [0.1, 0.2, 0.0]);
    let rated = rig.bring_up(&hi);
    let mut c = common::with_programs(&hi, &rated);
    for _ in 0..30 {
        rig.cycle(&mut c);
    }
    assert_eq!(c.mode(), Mode::Running);
    // The counter itself works.
    let before = allocations();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert_eq!(allocations() - before, 1);

    // A reload to passivity during the program, with its learning
    // redesigned for it: built here, handed over and swapped in counted.
    let next = palletizer_config_with("passivity", &extra_program(extra));
    let setup = common::palletizer_setup(&next);
    let learning = next
        .programs(&setup)
        .unwrap()
        .into_iter()
        .map(|p| p.learning)
        .collect();
    let mut reload = Some((
        setup.law,
        Relearn {
            learning,
            kept: vec![None],
            reload: 1,
        },
    ));
    let mut counted = 0;
    let mut polls = 0;
    let mut held = 0;
    let mut repetitions = 0;
    let mut relearned = None;
    for k in 0..1100 {
        if k == 1 {
            let a = allocations();
            c.start_program(0, None).unwrap();
            counted += allocations() - a;
        }
        if k == 150
            && let Some((law, relearn)) = reload.take()
        {
            let a = allocations();
            let limits = SafetyLimits {
                following_error: JointVector::from_element(0.05),
                ..*c.safety_limits()
            };
            let model = *c.model();
            let live = Live {
                limits,
                ..Live::of(c.config(), None)
            };
            assert!(c.reload(law, model, live).is_none());
            assert!(c.relearn(relearn).is_none());
            counted += allocations() - a;
        }
        relearned = relearned.or_else(|| c.take_relearned().map(|r| (k, r)));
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
    let (at, old) = relearned.expect("the reload's learning was swapped in");
    assert!(at > 150 && old.learning[0].is_some(), "{at}");
    assert_eq!(c.learned(0).map(|(_, n)| n), Some(2), "and learned from both");
    assert_eq!(
        counted, 0,
        "{}: allocations in {polls} polls and 1100 cycle starts",
        hi.drive_mode
    );
}

/// Control time for [`RtLoop::run`], advanced by its sleeps. In each sleep
/// (left out of the count) the simulated drives take what the loop sent and
/// answer, and the supervisor's side of the rings runs.
struct Stepped<'a> {
    time: Virtual,
    on_sleep: RefCell<&'a mut dyn FnMut(Instant)>,
}

/// The time of a [`Stepped`] clock, shared with the simulated buses'
/// stamps.
#[derive(Clone, Default)]
struct Virtual(Rc<Cell<Instant>>);

impl Clock for Virtual {
    fn now(&self) -> Instant {
        self.0.get()
    }
    fn sleep_until(&self, at: Instant) -> Result<(), Errno> {
        self.0.set(self.0.get().max(at));
        Ok(())
    }
}

impl Clock for Stepped<'_> {
    fn now(&self) -> Instant {
        self.time.now()
    }
    fn sleep_until(&self, at: Instant) -> Result<(), Errno> {
        uncounted(|| (self.on_sleep.borrow_mut())(at));
        self.time.sleep_until(at)
    }
}

/// Every scheme rtarmd has.
const SCHEMES: [&str; 10] = [
    "ijc",
    "ct",
    "rct",
    "fed",
    "rfed",
    "pid",
    "passivity",
    "pdff",
    "pd",
    "ff",
];

/// Cycles of the run, and between two reloads.
const CYCLES: u64 = 100_000;
const RELOAD_EVERY: u64 = 1_000;
/// Repetitions of each run of the program: after each, a reload brings new
/// programs (built by the supervisor's side, in the clock's sleep, which
/// is not counted) and asks for the program again.
const REPETITIONS: u32 = 60;

/// rtarmd's RT loop ([`RtLoop::run`], as the RT thread runs it) on the
/// palletizer's simulated drives over the `--sim` rings, 100 000 cycles
/// from `scheme` with telemetry on, a program repeating, the status
/// snapshots taken, and a reload every 1000 cycles to the next of
/// [`SCHEMES`] (each in control for 10 000 cycles in all), new programs
/// with the law after every [`REPETITIONS`], then SS1: no allocation in the
/// loop from its first cycle to its last. (The ILC
/// update's is counted above: learning across ten laws, FF's unfed-back
/// error among them, diverges — issue 13.)
fn rt_loop_allocates_nothing(scheme: &str) {
    let program = "[[program]]\nname = \"again\"\ntrajectory = \"quintic:0.02,0.02,0.02@0.2s\"\nrepetitions = 10000\ndwell_ms = 10\n";
    let file = |scheme: &str| palletizer_config_with(scheme, program);
    let hi = file(scheme);
    // Every other limit write brings a slower heartbeat, the next the
    // file's again.
    let slower = palletizer_config_with(scheme, &format!("[heartbeat]\nperiod_ms = 40\n{program}"));
    let laws: Vec<Law> = SCHEMES.iter().map(|s| palletizer_setup(&file(s)).law).collect();
    let model = palletizer_setup(&hi).model;
    let first = SCHEMES.iter().position(|s| *s == scheme).unwrap();
    let time = Virtual::default();
    let bank = sim::drive_bank::<3, _>(&hi, palletizer_setup(&hi).truth).unwrap();
    let (mut buses, wire) = sim::connect(&hi, time.clone());
    let mut drives = sim::SimDrives::new(bank, wire);
    // Bring-up, 1 ms steps.
    let mut b = hi.bringup::<3>().unwrap();
    let rated = loop {
        let status = b.poll(time.now(), &mut buses);
        drives.step();
        time.sleep_until(time.now() + Duration::from_millis(1)).unwrap();
        match status {
            BringupStatus::InProgress => {}
            BringupStatus::Configured { rated_torque_mnm } => break rated_torque_mnm,
            BringupStatus::Failed(e) => panic!("bring-up failed: {e}"),
        }
    };
    let mut c = common::with_programs(&hi, &rated);
    let limits = *c.safety_limits();
    let config = *c.config();
    let longest = c.programs()[0].samples.len() * 3;
    let dt = hi.period.total_micros() as f64 * 1e-6;
    let list = c.programs().to_vec();
    let (mut reprogrammed, mut asked, mut dones, mut limits_written) = (0u32, 0u16, 0u32, 0u32);
    // The rings rtarmd makes, and the supervisor's ends of them.
    let (mut tx, mut rx) = rtrb::RingBuffer::<RtEvent<3>>::new(1024);
    let (mut inputs_tx, mut inputs_rx) = rtrb::RingBuffer::<f64>::new(2 * longest);
    let (mut snapshots_tx, mut snapshots_rx) = rtrb::RingBuffer::<Snapshot<3>>::new(8);
    let (mut telemetry_tx, mut telemetry_rx) = rtrb::RingBuffer::<Record<3>>::new(8192);
    let (mut swap_tx, swap_rx) = rtrb::RingBuffer::<Swap<Law, common::Dyn, 3>>::new(4);
    let (back_tx, mut back_rx) = rtrb::RingBuffer::<Replaced<Law, 3>>::new(4);
    let shared = Shared::default();
    let lost = AtomicU64::new(0);
    let dropped = AtomicU64::new(0);
    let (mut records, mut repetitions, mut reloads, mut snapshots) = (0u64, 0u32, 0usize, 0u32);
    // The largest system RMSE of a repetition (FF has no feedback at all).
    let mut worst = 0.0_f64;
    let mut supervise = |at: Instant| {
        drives.step();
        let _ = at;
        while let Ok(r) = telemetry_rx.pop() {
            assert_eq!(r.cycle, records, "telemetry in order, none lost");
            records += 1;
        }
        while let Ok(e) = rx.pop() {
            match e {
                RtEvent::Repetition(r) => {
                    repetitions += 1;
                    worst = worst.max(r.rmse_system());
                }
                RtEvent::Learned { len, .. } => inputs_rx.read_chunk(len).unwrap().commit_all(),
                RtEvent::Refused { error, .. } => panic!("program refused: {error}"),
                RtEvent::Reprogrammed { .. } => reprogrammed += 1,
                RtEvent::LimitsWritten { .. } => limits_written += 1,
                RtEvent::Done { .. } => dones += 1,
                _ => {}
            }
        }
        while snapshots_rx.pop().is_ok() {
            snapshots += 1;
        }
        while back_rx.pop().is_ok() {}
        let cycle = shared.heartbeat.load(Ordering::Acquire);
        let due = cycle / RELOAD_EVERY;
        let live = || Live {
            limits: SafetyLimits {
                following_error: JointVector::from_element(f64::INFINITY),
                ..limits
            },
            ..Live::of(&config, None)
        };
        if cycle < CYCLES && u32::from(asked) < dones {
            // The program ended: new programs with the next law, and the
            // program asked for again in the new list.
            let p = Box::new(NewPrograms {
                runner: ProgramRunner::new(dt, JointVector::zeros(), list.clone()).unwrap(),
                carry: vec![Some((0, false))],
                reload: u64::from(asked) + 1,
            });
            reloads += 1;
            let law = laws[(first + reloads) % laws.len()];
            assert!(
                swap_tx
                    .push(Swap {
                        law,
                        model,
                        live: live(),
                        relearn: None,
                        programs: Some(p)
                    })
                    .is_ok()
            );
            shared.program_request.store(
                encode_program_request(ProgramRequest {
                    index: 0,
                    repetitions: Some(REPETITIONS),
                    generation: asked.wrapping_add(1),
                }),
                Ordering::Release,
            );
            asked += 1;
        } else if cycle < CYCLES && due as usize > reloads {
            reloads += 1;
            let law = laws[(first + reloads) % laws.len()];
            // Every 10th writes the drives' limits (over SDO, read back),
            // every 20th with the slower heartbeat.
            let mut live = live();
            if reloads % 10 == 0 {
                let (to, from) = if reloads % 20 == 10 {
                    (&slower, &hi)
                } else {
                    (&hi, &slower)
                };
                let writes = to.live_drive_writes::<3>(&rated, from).unwrap();
                live.heartbeat = to.controller_config::<3>(&rated, false).unwrap().heartbeat;
                let nodes = core::array::from_fn(|i| (hi.axes[i].node, hi.axes[i].bus));
                live.drives = Some(LimitWriter::new(nodes, writes, Duration::from_millis(50), 1));
            }
            assert!(
                swap_tx
                    .push(Swap {
                        law,
                        model,
                        live,
                        relearn: None,
                        programs: None,
                    })
                    .is_ok()
            );
        }
        if cycle >= CYCLES {
            shared.stop.store(true, Ordering::Relaxed);
        }
    };
    let clock = Stepped {
        time: time.clone(),
        on_sleep: RefCell::new(&mut supervise),
    };
    let mut events = Events {
        tx: &mut tx,
        inputs: &mut inputs_tx,
        snapshots: &mut snapshots_tx,
        lost: &lost,
        telemetry: Some(&mut telemetry_tx),
        dropped: &dropped,
    };
    let mut hold = HoldStats::default();
    let mut program = ProgramStart {
        pending: Some(ProgramRequest {
            index: 0,
            repetitions: Some(REPETITIONS),
            generation: 0,
        }),
        playing: None,
        stop_when_done: false,
    };
    let mut swaps = Swaps {
        rx: swap_rx,
        back: back_tx,
    };
    let mut rt = RtLoop {
        controller: &mut c,
        buses: &mut buses,
        shared: &shared,
        hold: &mut hold,
        events: &mut events,
        program: &mut program,
        swaps: &mut swaps,
        collect: Collect::Each,
        inject: None,
    };
    // The counter itself works.
    let before = allocations();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert_eq!(allocations() - before, 1);

    let before = allocations();
    rt.run(&clock).unwrap();
    let counted = allocations() - before;
    drop(clock);
    // The last cycle's record, after the last sleep.
    while telemetry_rx.pop().is_ok() {
        records += 1;
    }
    let n = *c.counters();
    println!(
        "{scheme}: {} cycles, {repetitions} repetitions (largest system RMSE {worst:.3e} rad), {} reloads, {records} telemetry records, \
         {snapshots} snapshots, {reprogrammed} program lists swapped in; missing TPDOs {}, late {}",
        n.cycles,
        c.reloads(),
        n.missing_tpdos,
        n.late_tpdos
    );
    assert!(
        matches!(
            c.mode(),
            Mode::Stopped {
                cause: StopCause::Requested
            }
        ),
        "{:?}",
        c.mode()
    );
    assert!(c.drives_disabled(), "the drives read back disabled");
    assert!(n.cycles >= CYCLES, "{} cycles", n.cycles);
    assert_eq!(records, n.cycles, "a telemetry record per cycle");
    assert_eq!((dropped.into_inner(), lost.into_inner()), (0, 0));
    assert_eq!(
        c.reloads(),
        CYCLES / RELOAD_EVERY - 1,
        "every reload put in control"
    );
    assert!(repetitions >= 300, "{repetitions} repetitions");
    // Every program run but the last ended and brought new programs in,
    // each asked for again in the new list (a refusal panics above).
    assert!(
        reprogrammed >= 3 && reprogrammed == u32::from(asked) && reprogrammed + 1 >= dones,
        "{reprogrammed} new programs in of {asked} asked, {dones} runs"
    );
    assert!(snapshots >= 10_000, "{snapshots} snapshots");
    assert!(limits_written >= 5, "{limits_written} drive limits written");
    assert_eq!((n.missing_tpdos, n.overruns), (0, 0));
    assert_eq!(counted, 0, "allocations in {} cycles of the RT loop", n.cycles);
}

#[test]
fn rt_loop_allocates_nothing_in_any_scheme() {
    rt_loop_allocates_nothing("ct");
}
