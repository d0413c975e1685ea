//! Programs: named trajectories repeated, started from wherever the arm
//! holds and ending held (issue 10).
//!
//! A [`Program`] is a trajectory sampled at the control period (built off
//! the RT thread by the setup stage, `rtarm_config::setup`), its number of
//! repetitions, a dwell at its start and the peak joint velocity of the
//! moves that bring the arm to its start and back. A [`ProgramRunner`]
//! plays one, cycle by cycle:
//!
//! 1. *approach*: a rest-to-rest quintic from the reference the arm holds
//!    (so the start is bumpless: no step in q_d, q̇_d or q̈_d) to the
//!    program's first sample;
//! 2. *dwell* at the start;
//! 3. *repetition* r: the samples, one per cycle; the tracking error
//!    q_d − q of every sample goes into the repetition's metrics, reported
//!    ([`RepetitionReport`]) with the last sample;
//! 4. when more repetitions follow: *return* (a quintic back to the start
//!    when the trajectory does not end there), *dwell*, the next
//!    repetition; after the last, the arm holds the last sample's position.
//!
//! # Real-time
//! [`ProgramRunner::start`] and [`ProgramRunner::next`] allocate nothing,
//! take no lock and never panic; O(N) per cycle.

use rtarm_core::control::Reference;
use rtarm_core::linalg::JointVector;
use rtarm_core::metrics::TrackingMetrics;
use rtarm_core::trajectory::{Quintic, Trajectory};

/// Below this distance (rad or m, per joint) no move is needed.
const AT_START: f64 = 1e-9;
/// Shortest move to the start or back (s): 15/8 · Δ/v_max, at least this.
const SHORTEST_MOVE: f64 = 0.1;

/// A trajectory to repeat.
#[derive(Debug, Clone, PartialEq)]
pub struct Program<const N: usize> {
    /// Its name in the daemon file.
    pub name: String,
    /// The reference of every cycle of one repetition (at least one).
    pub samples: Vec<Reference<N>>,
    /// Repetitions when started without a count.
    pub repetitions: u32,
    /// Cycles held still at the start before each repetition.
    pub dwell_cycles: u32,
    /// Peak joint velocity of the moves to the start and back (> 0).
    pub move_velocity: JointVector<N>,
}

/// Where a running program is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No program: the arm holds.
    Idle,
    /// Moving to the program's start.
    Approach,
    /// Still at the start before a repetition.
    Dwell,
    /// Following the trajectory.
    Repetition,
    /// Moving back to the start for the next repetition.
    Return,
}

/// Why a program was not started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartError {
    /// No program with this index.
    Unknown(usize),
    /// A program is running.
    Busy,
    /// Zero repetitions asked for.
    NoRepetitions,
    /// The arm is not held by the law (enabling, or stopping).
    NotRunning,
}

impl core::fmt::Display for StartError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StartError::Unknown(i) => write!(f, "no program {i}"),
            StartError::Busy => f.write_str("a program is running"),
            StartError::NoRepetitions => f.write_str("zero repetitions"),
            StartError::NotRunning => f.write_str("the arm is not held by the law"),
        }
    }
}

/// One repetition's tracking, reported with its last sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RepetitionReport<const N: usize> {
    /// Index of the program.
    pub program: usize,
    /// 1-based.
    pub repetition: u32,
    /// Repetitions asked for.
    pub of: u32,
    /// RMSE of q_d − q per joint over the repetition.
    pub rmse: JointVector<N>,
    /// Largest |q_d − q| per joint.
    pub max_error: JointVector<N>,
}

impl<const N: usize> RepetitionReport<N> {
    /// The sum of the joints' RMSEs (the seeds' system RMSE).
    pub fn rmse_system(&self) -> f64 {
        self.rmse.sum()
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Step<const N: usize> {
    Move {
        path: Quintic<N>,
        k: u32,
        cycles: u32,
        approach: bool,
    },
    Dwell {
        k: u32,
    },
    Run {
        k: usize,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Active<const N: usize> {
    program: usize,
    of: u32,
    done: u32,
    step: Step<N>,
}

/// Plays programs cycle by cycle: see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProgramRunner<const N: usize> {
    dt: f64,
    active: Option<Active<N>>,
    hold: Reference<N>,
    metrics: TrackingMetrics<N>,
}

impl<const N: usize> ProgramRunner<N> {
    /// Idle, holding `q`, for a control period of `dt` s.
    pub fn new(dt: f64, q: JointVector<N>) -> Self {
        ProgramRunner {
            dt,
            active: None,
            hold: Reference::hold(q),
            metrics: TrackingMetrics::new(),
        }
    }

    /// Holds `q` from now on (idle only: a running program keeps its own).
    pub fn hold_at(&mut self, q: JointVector<N>) {
        if self.active.is_none() {
            self.hold = Reference::hold(q);
        }
    }

    /// The phase now.
    pub fn phase(&self) -> Phase {
        match self.active.map(|a| a.step) {
            None => Phase::Idle,
            Some(Step::Move { approach: true, .. }) => Phase::Approach,
            Some(Step::Move { .. }) => Phase::Return,
            Some(Step::Dwell { .. }) => Phase::Dwell,
            Some(Step::Run { .. }) => Phase::Repetition,
        }
    }

    /// The running program's index and its current repetition (1-based;
    /// the next one while approaching, dwelling or returning).
    pub fn running(&self) -> Option<(usize, u32, u32)> {
        self.active.map(|a| (a.program, a.done + 1, a.of))
    }

    /// Starts program `index` of `programs` for `repetitions` (`None`: its
    /// own count) from the reference held now.
    pub fn start(
        &mut self,
        programs: &[Program<N>],
        index: usize,
        repetitions: Option<u32>,
    ) -> Result<(), StartError> {
        if self.active.is_some() {
            return Err(StartError::Busy);
        }
        let p = programs.get(index).ok_or(StartError::Unknown(index))?;
        let of = repetitions.unwrap_or(p.repetitions);
        if of == 0 {
            return Err(StartError::NoRepetitions);
        }
        let first = p.samples.first().map_or(self.hold.q, |s| s.q);
        self.active = Some(Active {
            program: index,
            of,
            done: 0,
            step: self.move_to(p, self.hold.q, first, true),
        });
        Ok(())
    }

    /// A move from `from` to `to` at the program's velocity, or the dwell
    /// when already there.
    fn move_to(&self, p: &Program<N>, from: JointVector<N>, to: JointVector<N>, approach: bool) -> Step<N> {
        let mut duration: f64 = 0.0;
        let mut far = false;
        for i in 0..N {
            let d = (to[i] - from[i]).abs();
            far |= d > AT_START;
            // Peak velocity of a rest-to-rest quintic: 15/8 · Δ/T.
            duration = duration.max(1.875 * d / p.move_velocity[i]);
        }
        if !far {
            return Step::Dwell { k: 0 };
        }
        let duration = duration.max(SHORTEST_MOVE);
        let cycles = (duration / self.dt).ceil() as u32;
        match Quintic::new(from, to, f64::from(cycles) * self.dt) {
            Ok(path) => Step::Move {
                path,
                k: 0,
                cycles,
                approach,
            },
            // Not finite: nothing to move along; hold where it is.
            Err(_) => Step::Dwell { k: 0 },
        }
    }

    /// This cycle's reference, with `measured_q` of this cycle: while a
    /// repetition runs, q_d − q goes into its metrics, and its last sample
    /// returns the repetition's report.
    pub fn next(
        &mut self,
        programs: &[Program<N>],
        measured_q: &JointVector<N>,
    ) -> (Reference<N>, Option<RepetitionReport<N>>) {
        let Some(mut a) = self.active else {
            return (self.hold, None);
        };
        let Some(p) = programs.get(a.program) else {
            self.active = None;
            return (self.hold, None);
        };
        let last = p.samples.len().saturating_sub(1);
        let start = p.samples.first().map_or(self.hold.q, |s| s.q);
        let mut report = None;
        let reference = match a.step {
            Step::Move {
                path,
                k,
                cycles,
                approach,
            } => {
                let r = path.sample(f64::from(k) * self.dt);
                a.step = if k + 1 >= cycles {
                    Step::Dwell { k: 0 }
                } else {
                    Step::Move {
                        path,
                        k: k + 1,
                        cycles,
                        approach,
                    }
                };
                r
            }
            Step::Dwell { k } => {
                a.step = if k + 1 >= p.dwell_cycles {
                    self.metrics.reset();
                    Step::Run { k: 0 }
                } else {
                    Step::Dwell { k: k + 1 }
                };
                Reference::hold(start)
            }
            Step::Run { k } => {
                let r = p.samples.get(k).copied().unwrap_or(self.hold);
                self.metrics.update_with(&r.q, measured_q);
                if k < last {
                    a.step = Step::Run { k: k + 1 };
                } else {
                    a.done += 1;
                    report = Some(RepetitionReport {
                        program: a.program,
                        repetition: a.done,
                        of: a.of,
                        rmse: self.metrics.rmse(),
                        max_error: self.metrics.max_error(),
                    });
                    a.step = self.move_to(p, r.q, start, false);
                    if a.done >= a.of {
                        // Done: hold the end.
                        self.hold = Reference::hold(r.q);
                        self.active = None;
                        return (r, report);
                    }
                }
                r
            }
        };
        self.active = Some(a);
        (reference, report)
    }
}

#[cfg(test)]
mod test {
    use super::*;

    const DT: f64 = 0.001;

    fn ramp(from: f64, to: f64, n: usize) -> Program<2> {
        let samples = (0..n)
            .map(|k| {
                let s = k as f64 / (n - 1) as f64;
                Reference::hold(JointVector::<2>::new(from + (to - from) * s, -from))
            })
            .collect();
        Program {
            name: "ramp".into(),
            samples,
            repetitions: 2,
            dwell_cycles: 5,
            move_velocity: JointVector::from_element(1.0),
        }
    }

    /// Runs until idle: (references, phases, reports).
    fn play(
        runner: &mut ProgramRunner<2>,
        programs: &[Program<2>],
    ) -> (Vec<Reference<2>>, Vec<Phase>, Vec<RepetitionReport<2>>) {
        let (mut refs, mut phases, mut reports) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..100_000 {
            if runner.phase() == Phase::Idle {
                break;
            }
            phases.push(runner.phase());
            // A measurement 1e-3 behind on joint 0.
            let q = refs.last().map_or(JointVector::zeros(), |r: &Reference<2>| r.q);
            let (r, rep) = runner.next(programs, &(q - JointVector::<2>::new(1e-3, 0.0)));
            refs.push(r);
            reports.extend(rep);
        }
        (refs, phases, reports)
    }

    #[test]
    fn a_program_starts_where_the_arm_holds_and_ends_holding_its_end() {
        let programs = [ramp(0.5, 1.0, 200)];
        let mut runner = ProgramRunner::new(DT, JointVector::<2>::new(0.2, 0.1));
        runner.start(&programs, 0, None).unwrap();
        assert_eq!(runner.start(&programs, 0, None), Err(StartError::Busy));
        let (refs, phases, reports) = play(&mut runner, &programs);
        // Bumpless: the first reference is the hold, at rest.
        assert_eq!(refs[0], Reference::hold(JointVector::<2>::new(0.2, 0.1)));
        // No step anywhere: consecutive q_d within v_max · dt (plus the
        // ramp's own step).
        for w in refs.windows(2) {
            let step = (w[1].q - w[0].q).amax();
            assert!(step <= 1.0 * DT * 1.001 + 0.5 / 199.0, "{step}");
        }
        // Approach, dwell, repetition, return, dwell, repetition.
        let mut order = phases.clone();
        order.dedup();
        assert_eq!(
            order,
            [
                Phase::Approach,
                Phase::Dwell,
                Phase::Repetition,
                Phase::Return,
                Phase::Dwell,
                Phase::Repetition
            ]
        );
        assert_eq!(phases.iter().filter(|p| **p == Phase::Repetition).count(), 400);
        assert_eq!(phases.iter().filter(|p| **p == Phase::Dwell).count(), 10);
        // Two reports, 1e-3 on joint 0 (the measurement lags q_d by that
        // plus the ramp's step), 1/2 and 2/2.
        assert_eq!(reports.len(), 2);
        assert_eq!((reports[0].repetition, reports[0].of), (1, 2));
        assert_eq!((reports[1].repetition, reports[1].of), (2, 2));
        for r in &reports {
            assert!(r.rmse[0] > 1e-3 && r.rmse[0] < 1e-3 + 0.5 / 199.0 * 1.01, "{r:?}");
            assert!(r.max_error[0] >= r.rmse[0]);
        }
        // Idle, holding the end.
        let (r, none) = runner.next(&programs, &JointVector::zeros());
        assert_eq!(r, Reference::hold(JointVector::<2>::new(1.0, -0.5)));
        assert!(none.is_none());
    }

    #[test]
    fn a_trajectory_that_returns_to_its_start_repeats_without_a_return_move() {
        let mut p = ramp(0.0, 0.0, 50);
        p.repetitions = 3;
        let programs = [p];
        let mut runner = ProgramRunner::new(DT, JointVector::zeros());
        runner.start(&programs, 0, None).unwrap();
        let (_, phases, reports) = play(&mut runner, &programs);
        assert!(!phases.contains(&Phase::Approach) && !phases.contains(&Phase::Return));
        assert_eq!(reports.len(), 3);
    }

    #[test]
    fn starting_needs_a_program_and_a_repetition() {
        let programs = [ramp(0.0, 1.0, 10)];
        let mut runner = ProgramRunner::new(DT, JointVector::zeros());
        assert_eq!(runner.start(&programs, 1, None), Err(StartError::Unknown(1)));
        assert_eq!(
            runner.start(&programs, 0, Some(0)),
            Err(StartError::NoRepetitions)
        );
        runner.start(&programs, 0, Some(1)).unwrap();
        assert_eq!(runner.running(), Some((0, 1, 1)));
    }
}
