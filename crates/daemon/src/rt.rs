//! The RT loop and what it shares with the supervisor thread: one cycle of
//! the [`Controller`] per period on an absolute schedule, reloaded laws
//! taken at a cycle boundary, programs started, and everything it has to
//! say handed over through wait-free rings ([`rtrb`]) — the RT side never
//! waits, allocates or locks. Generic over the bus ([`CanBus`]: SocketCAN
//! in rtarmd, the in-process simulator of [`crate::sim`], or a test's) and
//! the clock ([`Clock`]).

use crate::clock::{Clock, Errno};
use crate::controller::{Controller, InternalFault, Live, Mode, StopCause};
use crate::program::{NewPrograms, Phase, Relearn, RepetitionReport, StartError};
use crate::telemetry::Record;
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::time::{Duration, Instant};
use rtarm_core::control::ControlLaw;
use rtarm_core::dynamics::Dynamics;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};

/// What the RT loop saw while running (kept by the loop, allocation-free).
#[derive(Debug, Clone, Copy)]
pub struct HoldStats<const N: usize> {
    /// Cycle at which every axis was enabled.
    pub enabled_at: Option<u64>,
    /// Cycles closed in running.
    pub running_cycles: u64,
    /// Largest |q_d − q| over those cycles (rad or m).
    pub max_error: f64,
    /// Cycles whose torque the law clipped.
    pub saturated_cycles: u64,
    /// Cycles of SS1 (holding while stopping).
    pub stop_cycles: u64,
    /// Largest |q_d − q| over those cycles.
    pub max_stop_error: f64,
    /// The torque steps (largest |Δτ| over the joints) of the last
    /// [`STEP_WINDOW`] cycles, circular, and the torque sent last.
    steps: [f64; STEP_WINDOW],
    step_count: usize,
    last_torque: Option<rtarm_core::linalg::JointVector<N>>,
    /// Over every reload: the largest step at the swap beyond the largest of
    /// the [`STEP_WINDOW`] cycles before it (N·m or N).
    pub reload_step_excess: Option<f64>,
    /// Wake-up latency of the RT loop.
    pub latency: crate::latency::Histogram,
    /// Cycles since the last reload's swap.
    since_reload: u64,
    /// Overruns within [`RELOAD_OVERRUN_CYCLES`] of a swap.
    pub reload_overruns: u64,
}

/// Cycles after a swap in which an overrun is put down to the reload.
pub const RELOAD_OVERRUN_CYCLES: u64 = 3;

/// Cycles of torque steps a reload's step is compared with.
pub const STEP_WINDOW: usize = 100;

impl<const N: usize> Default for HoldStats<N> {
    fn default() -> Self {
        HoldStats {
            enabled_at: None,
            running_cycles: 0,
            max_error: 0.0,
            saturated_cycles: 0,
            stop_cycles: 0,
            max_stop_error: 0.0,
            steps: [0.0; STEP_WINDOW],
            step_count: 0,
            last_torque: None,
            reload_step_excess: None,
            latency: Default::default(),
            since_reload: u64::MAX,
            reload_overruns: 0,
        }
    }
}

impl<const N: usize> HoldStats<N> {
    /// This cycle's torque; `reloaded`: the first cycle of a reloaded law.
    pub fn torque(&mut self, torque: &rtarm_core::linalg::JointVector<N>, reloaded: bool) {
        let Some(last) = self.last_torque.replace(*torque) else {
            return;
        };
        let step = (torque - last).amax();
        if reloaded && self.step_count >= STEP_WINDOW {
            let before = self.steps.iter().copied().fold(0.0, f64::max);
            let excess = step - before;
            self.reload_step_excess = Some(self.reload_step_excess.map_or(excess, |w| w.max(excess)));
        }
        self.steps[self.step_count % STEP_WINDOW] = step;
        self.step_count += 1;
    }
}

/// What the RT thread tells the supervisor, through a wait-free ring
/// ([`rtrb`]): the RT side never waits, a full ring loses the message and
/// counts it ([`Shared::events_lost`]).
#[derive(Debug, Clone, Copy)]
#[allow(missing_docs)]
pub enum RtEvent<const N: usize> {
    /// Program `program` started, `of` repetitions.
    Started { program: usize, of: u32 },
    /// Program `program` was not started.
    Refused { program: usize, error: StartError },
    /// A repetition ended.
    Repetition(RepetitionReport<N>),
    /// Program `program`'s learned input, `len` values, is in the input
    /// ring, learned from `repetitions`.
    Learned {
        program: usize,
        repetitions: u32,
        len: usize,
    },
    /// Program `program` ended; its end is held.
    Done { program: usize },
    /// Reload `reload`'s law is in control from this cycle.
    Reloaded { cycle: u64, reload: u64 },
    /// The programs learn for reload `reload`'s law from this cycle on
    /// ([`Swap::relearn`]).
    Relearned { cycle: u64, reload: u64 },
    /// Reload `reload`'s programs ([`Swap::programs`]) are the ones from
    /// this cycle on (the program indices of the events after it are
    /// theirs).
    Reprogrammed { cycle: u64, reload: u64 },
    /// Every drive has a reload's limits from this cycle on.
    LimitsWritten { cycle: u64 },
}

/// Cycles between two [`Snapshot`]s.
pub const SNAPSHOT_CYCLES: u64 = 10;

/// What the status socket reports of the RT loop, copied out by value.
#[derive(Debug, Clone, Copy)]
pub struct Snapshot<const N: usize> {
    /// The cycle it was taken at.
    pub cycle: u64,
    /// The controller's mode and the program's phase.
    pub mode: Mode,
    /// The program's phase.
    pub phase: Phase,
    /// The program playing: its index, repetition and repetitions.
    pub running: Option<(usize, u32, u32)>,
    /// The controller's counters.
    pub counters: crate::controller::Counters,
    /// The loop's wake-up latency so far.
    pub latency: crate::latency::Histogram,
    /// Every drive's CiA 402 state from its last statusword.
    pub drive_states: [rtarm_canopen::ds402::State; N],
    /// Reloaded laws put in control so far.
    pub reloads: u64,
    /// The measured joint positions.
    pub q: rtarm_core::linalg::JointVector<N>,
}

/// A law for the RT thread to put in control (a reload), with its
/// following-error limit.
pub struct Swap<L, D, const N: usize> {
    /// The new law.
    pub law: L,
    /// The arm's dynamics under it (the file's model, perhaps identified).
    pub model: D,
    /// rtarmd's new safety limits, and the drives' to write.
    pub live: Live<N>,
    /// The programs' learning for the new law, when it changes
    /// ([`Controller::relearn`]).
    pub relearn: Option<Relearn>,
    /// New programs: the law waits for them, and both come in when no
    /// program runs ([`Controller::reprogram`]).
    pub programs: Option<Box<NewPrograms<N>>>,
}

/// What the RT thread hands back to be dropped off it.
pub enum Replaced<L, const N: usize> {
    /// A law a reload replaced, or one not taken.
    Law(L),
    /// Learning a reload replaced, or one not taken.
    Learning(Relearn),
    /// Programs a reload replaced, or ones not taken.
    Programs(Box<NewPrograms<N>>),
}

/// The RT side of reloads: new laws in, the replaced ones out (to be
/// dropped off the RT thread).
pub struct Swaps<L, D, const N: usize> {
    /// New laws, from the supervisor.
    pub rx: rtrb::Consumer<Swap<L, D, N>>,
    /// Laws and learning replaced (or not taken), back to be dropped.
    pub back: rtrb::Producer<Replaced<L, N>>,
}

/// The RT side of the rings: messages, learned inputs to save, and the
/// loop's snapshots for the status socket.
pub struct Events<'a, const N: usize> {
    /// Messages ([`RtEvent`]).
    pub tx: &'a mut rtrb::Producer<RtEvent<N>>,
    /// Learned inputs ([`RtEvent::Learned`] says how many values).
    pub inputs: &'a mut rtrb::Producer<f64>,
    /// Snapshots for the status socket.
    pub snapshots: &'a mut rtrb::Producer<Snapshot<N>>,
    /// Messages lost to a full ring.
    pub lost: &'a AtomicU64,
    /// `--telemetry`: one record per cycle.
    pub telemetry: Option<&'a mut rtrb::Producer<Record<N>>>,
    /// Telemetry records lost to a full ring.
    pub dropped: &'a AtomicU64,
}

impl<const N: usize> Events<'_, N> {
    /// This cycle's telemetry record, if asked for.
    pub fn record(&mut self, record: Record<N>) {
        if let Some(t) = self.telemetry.as_deref_mut()
            && t.push(record).is_err()
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// The loop's state, every [`SNAPSHOT_CYCLES`] cycles (one the
    /// supervisor has not taken yet makes this one wait for the next).
    pub fn snapshot(&mut self, snapshot: Snapshot<N>) {
        let _ = self.snapshots.push(snapshot);
    }

    /// A message for the supervisor.
    pub fn push(&mut self, event: RtEvent<N>) {
        if self.tx.push(event).is_err() {
            self.lost.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// A copy of a learned input for the supervisor to save (a memcpy; lost
    /// and counted when the ring has no room: the next repetition's is
    /// saved).
    pub fn push_learned(&mut self, program: usize, input: &[f64], repetitions: u32) {
        match self.inputs.write_chunk_uninit(input.len()) {
            Ok(chunk) => {
                chunk.fill_from_iter(input.iter().copied());
                self.push(RtEvent::Learned {
                    program,
                    repetitions,
                    len: input.len(),
                });
            }
            Err(_) => {
                self.lost.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

/// Shared between the RT thread and the supervisor (main) thread.
#[derive(Default)]
pub struct Shared {
    /// RT messages lost to a full ring.
    pub events_lost: AtomicU64,
    /// Telemetry records the RT thread could not hand over.
    pub telemetry_dropped: AtomicU64,
    /// Cycles closed by the RT loop: the watchdog is fed only while it moves.
    pub heartbeat: AtomicU64,
    /// 0 enabling, 1 running, 2 stopping, 3 stopped.
    pub mode: AtomicU8,
    /// Set by SIGTERM/SIGINT/SIGQUIT.
    pub stop: Arc<AtomicBool>,
    /// A program to start, asked for on the status socket
    /// ([`encode_program_request`]); the RT loop takes it.
    pub program_request: AtomicU64,
    /// Set by SIGHUP; the supervisor says so and clears it.
    pub hangup: Arc<AtomicBool>,
    /// Set by SIGABRT (systemd's watchdog, WatchdogSignal=): stop for it.
    pub watchdog: Arc<AtomicBool>,
}

/// Test-only faults injected into the RT loop (feature `_fault_injection`,
/// `--inject panic@CYCLE` or `--inject loop-error@CYCLE`): the vcan tests
/// prove the stop runs when rtarmd itself fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Injected {
    /// Panic at this cycle.
    Panic(u64),
    /// Fail with [`RtError::Injected`] at this cycle.
    LoopError(u64),
}

/// A program asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProgramRequest {
    /// Its index in the program list of `generation`.
    pub index: usize,
    /// Repetitions (`None`: its own).
    pub repetitions: Option<u32>,
    /// The list asked in ([`Controller::programs_generation`]).
    pub generation: u16,
}

/// The program the RT loop starts once every axis holds, and the one it
/// plays.
#[derive(Debug, Clone, Copy, Default)]
pub struct ProgramStart {
    /// The one asked for.
    pub pending: Option<ProgramRequest>,
    /// The one playing.
    pub playing: Option<usize>,
    /// Stop (SS1, then every drive disabled) once a program has ended.
    pub stop_when_done: bool,
}

/// `Shared::program_request`: a [`ProgramRequest`] in one atomic word (0:
/// none): index + 1 in bits 0..16, the generation in 16..32, the
/// repetitions (0: its own) in 32..64. Indices from 65 535 on are not
/// representable (a daemon file has far fewer programs).
pub fn encode_program_request(r: ProgramRequest) -> u64 {
    ((r.index as u64 + 1) & 0xFFFF)
        | (u64::from(r.generation) << 16)
        | (u64::from(r.repetitions.unwrap_or(0)) << 32)
}

/// The [`ProgramRequest`] of a [`Shared::program_request`] word.
pub fn decode_program_request(word: u64) -> Option<ProgramRequest> {
    let index = (word & 0xFFFF) as usize;
    let repetitions = (word >> 32) as u32;
    (index > 0).then(|| ProgramRequest {
        index: index - 1,
        repetitions: (repetitions > 0).then_some(repetitions),
        generation: (word >> 16) as u16,
    })
}

/// How the RT loop waits for the rest of a cycle's TPDOs once the first is
/// in (it always wakes on the first).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Collect {
    /// Woken by every frame: the cycle closes as soon as its last TPDO is
    /// in. For drives on the wire, whose frames cost rtarmd's CPU nothing.
    Each,
    /// Polls in steps of period/20 (20 to 100 µs): for drives simulated on
    /// rtarmd's own CPUs, which a wake-up per frame would take the CPU from
    /// while they send the burst.
    Burst,
}

impl Collect {
    /// Every way.
    pub const ALL: [Collect; 2] = [Collect::Each, Collect::Burst];

    /// What `--collect` and the report call it.
    pub const fn name(self) -> &'static str {
        match self {
            Collect::Each => "each",
            Collect::Burst => "burst",
        }
    }
}

impl core::str::FromStr for Collect {
    type Err = String;

    fn from_str(s: &str) -> Result<Collect, String> {
        let names = Collect::ALL.map(Collect::name);
        Collect::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| format!("{s:?}: one of {}", names.join(", ")))
    }
}

/// How the RT loop waits for its drives' frames while it collects TPDOs.
pub trait WaitFrames: CanBus + Sized {
    /// Returns once a frame may be waiting on one of `buses`, or at `until`
    /// (control time on `clock`), whichever comes first. By default it
    /// sleeps `step` at most and the loop polls again.
    ///
    /// # Real-time
    /// No allocation.
    fn wait_frames(buses: &[Self], clock: &impl Clock, step: Duration, until: Instant) -> Result<(), Errno> {
        let _ = buses;
        clock.sleep_until(until.min(clock.now() + step))
    }
}

/// Buses at most waited on at once by `ppoll` (more: steps of sleep).
const MAX_POLLED: usize = 8;

/// SocketCAN: `ppoll` on every interface's socket until one has a frame or
/// `until`, so a cycle closes as soon as its last TPDO is in.
impl WaitFrames for rtarm_canopen::socketcan::SocketCanBus {
    fn wait_frames(buses: &[Self], clock: &impl Clock, step: Duration, until: Instant) -> Result<(), Errno> {
        use nix::poll::{PollFd, PollFlags, ppoll};
        use std::os::fd::AsFd;
        let now = clock.now();
        if until <= now {
            return Ok(());
        }
        let (Some(first), true) = (buses.first(), buses.len() <= MAX_POLLED) else {
            return clock.sleep_until(until.min(now + step));
        };
        let mut fds: [PollFd<'_>; MAX_POLLED] =
            core::array::from_fn(|i| PollFd::new(buses.get(i).unwrap_or(first).as_fd(), PollFlags::POLLIN));
        let wall_ns = ((until - now).total_micros() as f64 * 1000.0 * clock.scale()) as i64;
        let timeout = nix::sys::time::TimeSpec::new(wall_ns / 1_000_000_000, wall_ns % 1_000_000_000);
        match ppoll(&mut fds[..buses.len()], Some(timeout), None) {
            Ok(_) | Err(Errno::EINTR) => Ok(()),
            Err(e) => Err(e),
        }
    }
}

/// Why [`RtLoop::run`] returned before the controller stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RtError {
    /// The clock's sleep failed.
    Sleep(Errno),
    /// [`Injected::LoopError`] at this cycle.
    Injected(u64),
}

impl core::fmt::Display for RtError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RtError::Sleep(e) => write!(f, "the clock's sleep failed: {e}"),
            RtError::Injected(k) => write!(f, "injected loop error at cycle {k}"),
        }
    }
}

impl std::error::Error for RtError {}

/// Everything the RT loop works on, borrowed for its run: the controller,
/// its buses, what it shares with the supervisor and its rings.
pub struct RtLoop<'a, 'e, const N: usize, D, L, B> {
    /// The cycle.
    pub controller: &'a mut Controller<N, D, L>,
    /// One per interface, in the daemon file's order.
    pub buses: &'a mut [B],
    /// Flags and counters shared with the supervisor.
    pub shared: &'a Shared,
    /// What the loop saw, for the report.
    pub hold: &'a mut HoldStats<N>,
    /// Its rings to the supervisor.
    pub events: &'a mut Events<'e, N>,
    /// The program to start, and the one playing.
    pub program: &'a mut ProgramStart,
    /// Reloaded laws in, replaced ones out.
    pub swaps: &'a mut Swaps<L, D, N>,
    /// How it waits for a cycle's TPDOs after the first.
    pub collect: Collect,
    /// A test-only failure (feature `_fault_injection` of rtarmd).
    pub inject: Option<Injected>,
}

impl<const N: usize, D: Dynamics<N>, L: ControlLaw<N>, B: WaitFrames> RtLoop<'_, '_, N, D, L, B> {
    /// One cycle per period on `clock`'s absolute schedule until the
    /// controller has stopped.
    ///
    /// # Real-time
    /// No allocation, no lock, no log: what it has to say goes through the
    /// rings of [`Events`] (the `alloc` test runs it for 100 000 cycles per
    /// scheme under a counting allocator).
    #[allow(clippy::panic)] // Only the injected panic (a test of the stop after one).
    pub fn run(&mut self, clock: &impl Clock) -> Result<(), RtError> {
        let RtLoop {
            controller: c,
            buses,
            shared,
            hold,
            events,
            program,
            swaps,
            collect,
            inject,
        } = self;
        let (buses, collect, inject) = (&mut **buses, *collect, *inject);
        let sleep_until = |at| clock.sleep_until(at).map_err(RtError::Sleep);
        let period = c.config().period;
        // Poll granularity while collecting TPDOs, once the first is in.
        let step = Duration::from_micros((period.total_micros() / 20).clamp(20, 100));
        let mut next = clock.now() + period;
        let mut scheduled: Option<Instant> = None;
        let mut last_latency_us = 0;
        loop {
            let start = clock.now();
            if let Some(at) = scheduled {
                // Wake-up latency, on the wall clock.
                let late = if start > at {
                    (start - at).total_micros() as f64 * clock.scale()
                } else {
                    0.0
                };
                hold.latency.record(late as u64);
                last_latency_us = late as u32;
            }
            if shared.watchdog.load(Ordering::Relaxed) {
                c.stop_for(StopCause::Internal {
                    fault: InternalFault::Watchdog,
                });
            }
            if shared.stop.load(Ordering::Relaxed) {
                c.request_stop();
            }
            // A reloaded law, taken at the cycle boundary (a still waiting one
            // goes back unused).
            if let Ok(swap) = swaps.rx.pop() {
                let unused = match swap.programs {
                    Some(p) => c.reprogram(p, swap.law, swap.model, swap.live).map(|(p, law)| {
                        let _ = swaps.back.push(Replaced::Programs(p));
                        law
                    }),
                    None => c.reload(swap.law, swap.model, swap.live),
                };
                if let Some(unused) = unused {
                    let _ = swaps.back.push(Replaced::Law(unused));
                }
                if let Some(unused) = swap.relearn.and_then(|r| c.relearn(r)) {
                    let _ = swaps.back.push(Replaced::Learning(unused));
                }
            }
            c.start_cycle(start, buses);
            // Woken by the first frame, then by each (or in steps).
            let mut first = true;
            let report = loop {
                let now = clock.now();
                if let Some(r) = c.poll(now, buses) {
                    break r;
                }
                let until = c.poll_at().unwrap_or(now);
                let waited = if first || collect == Collect::Each {
                    B::wait_frames(buses, clock, step, until)
                } else {
                    clock.sleep_until(until.min(now + step))
                };
                waited.map_err(RtError::Sleep)?;
                first = false;
            };
            shared.heartbeat.store(report.cycle + 1, Ordering::Release);
            // The law a reload replaced this cycle goes back to be dropped.
            let replaced = c.take_replaced();
            hold.torque(&report.torque, replaced.is_some());
            hold.since_reload = if replaced.is_some() {
                0
            } else {
                hold.since_reload.saturating_add(1)
            };
            if let Some(old) = replaced {
                let _ = swaps.back.push(Replaced::Law(old));
                events.push(RtEvent::Reloaded {
                    cycle: report.cycle,
                    reload: c.law_from_reload(),
                });
            }
            if let Some(old) = c.take_relearned() {
                events.push(RtEvent::Relearned {
                    cycle: report.cycle,
                    reload: old.reload,
                });
                let _ = swaps.back.push(Replaced::Learning(old));
            }
            if c.take_limits_written() {
                events.push(RtEvent::LimitsWritten { cycle: report.cycle });
            }
            if let Some(old) = c.take_reprogrammed() {
                events.push(RtEvent::Reprogrammed {
                    cycle: report.cycle,
                    reload: old.reload,
                });
                let _ = swaps.back.push(Replaced::Programs(old));
            }
            if report.mode == Mode::Running {
                hold.enabled_at.get_or_insert(report.cycle);
                hold.running_cycles += 1;
                hold.max_error = hold.max_error.max(report.error.amax());
                hold.saturated_cycles += u64::from(report.saturated);
            }
            if let Some(r) = report.repetition {
                events.push(RtEvent::Repetition(r));
                if let Some((input, repetitions)) = c.learned(r.program) {
                    events.push_learned(r.program, input, repetitions);
                }
            }
            if report.mode == Mode::Running {
                if let Some(asked) = decode_program_request(shared.program_request.swap(0, Ordering::AcqRel))
                {
                    program.pending = Some(asked);
                }
                if let Some(asked) = program.pending.take() {
                    let started = if asked.generation == c.programs_generation() {
                        c.start_program(asked.index, asked.repetitions)
                    } else {
                        Err(StartError::Replaced)
                    };
                    let index = asked.index;
                    match started {
                        Ok(()) => {
                            program.playing = Some(index);
                            let of = c.running_program().map_or(0, |(_, _, of)| of);
                            events.push(RtEvent::Started { program: index, of });
                        }
                        Err(error) => events.push(RtEvent::Refused {
                            program: index,
                            error,
                        }),
                    }
                } else if report.phase == Phase::Idle
                    && let Some(index) = program.playing.take()
                {
                    events.push(RtEvent::Done { program: index });
                    if program.stop_when_done {
                        c.request_stop();
                    }
                }
            }
            if let Mode::Holding { .. } = report.mode {
                hold.stop_cycles += 1;
                hold.max_stop_error = hold.max_stop_error.max(report.error.amax());
            }
            let mode = match report.mode {
                Mode::Enabling => 0,
                Mode::Running => 1,
                Mode::Holding { .. } | Mode::Stopping { .. } | Mode::Disabling { .. } => 2,
                Mode::Stopped { .. } => 3,
            };
            shared.mode.store(mode, Ordering::Release);
            if events.telemetry.is_some() {
                let wall_us = |control: Duration| (control.total_micros() as f64 * clock.scale()) as u32;
                events.record(Record {
                    cycle: report.cycle,
                    t: report.cycle as f64 * period.total_micros() as f64 * 1e-6,
                    mode,
                    phase: report.phase as u8,
                    q: report.measured.q,
                    qd: report.measured.qd,
                    q_desired: report.measured.q + report.error,
                    torque: report.torque,
                    latency_us: last_latency_us,
                    cycle_us: wall_us(clock.now().saturating_duration_since(start)),
                    saturated: report.saturated,
                    complete: report.complete,
                });
            }
            if report.cycle % SNAPSHOT_CYCLES == 0 || c.is_stopped() {
                events.snapshot(Snapshot {
                    cycle: report.cycle,
                    mode: report.mode,
                    phase: report.phase,
                    running: c.running_program(),
                    counters: *c.counters(),
                    latency: hold.latency,
                    drive_states: c.drive_states(),
                    reloads: c.reloads(),
                    q: report.measured.q,
                });
            }
            if c.is_stopped() {
                return Ok(());
            }
            match inject {
                Some(Injected::Panic(k)) if report.cycle == k => panic!("injected panic at cycle {k}"),
                Some(Injected::LoopError(k)) if report.cycle == k => return Err(RtError::Injected(k)),
                _ => {}
            }
            let now = clock.now();
            if now >= next + period {
                // Woke up more than a period late: count, re-base, never burst.
                c.count_overrun();
                if hold.since_reload < RELOAD_OVERRUN_CYCLES {
                    hold.reload_overruns += 1;
                }
                next = now + period;
                scheduled = None;
            } else {
                sleep_until(next)?;
                scheduled = Some(next);
                next += period;
            }
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn a_program_request_survives_its_encoding() {
        assert_eq!(decode_program_request(0), None);
        for (index, repetitions, generation) in
            [(0, None, 0), (3, Some(7), 1), (65_000, Some(u32::MAX), u16::MAX)]
        {
            let r = ProgramRequest {
                index,
                repetitions,
                generation,
            };
            assert_eq!(decode_program_request(encode_program_request(r)), Some(r));
        }
    }

    #[test]
    fn collect_is_parsed_by_its_names_only() {
        for how in Collect::ALL {
            assert_eq!(how.name().parse::<Collect>(), Ok(how));
        }
        assert_eq!(
            "Each".parse::<Collect>(),
            Err("\"Each\": one of each, burst".into())
        );
    }
}
