//! `[[program]]` tables and `run`: parsed with the rest of the file, and
//! built for an N-joint arm by the setup stage's trajectory sampling
//! ([`rtarm_config::setup::sample_trajectory`]), every sample checked
//! against the joint limits before anything moves.

use std::ops::Range;

use rtarm_config::ArmFile;
use rtarm_config::setup::{self, IlcChoice, IlcKind, IlcSetup, TrajectorySpec};
use rtarm_core::ilc::Learning;
use rtarm_core::linalg::JointVector;

use super::low::{LowConfig, LowProgram, OneOrMany};
use super::{AxisSpec, Reporter};
use crate::program::Program;

/// Default standstill at a program's start before each repetition (ms).
pub const DEFAULT_DWELL_MS: u64 = 200;
/// Default peak speed of the moves to the start and back, as a fraction of
/// each joint's velocity limit.
pub const DEFAULT_MOVE_SPEED: f64 = 0.25;
/// Largest share of a joint's velocity limit a program may ask for: the
/// rest is the tracking's margin (the arm overshoots q̇_d a little, and
/// beyond the limit rtarmd stops it).
pub const MAX_SPEED_SHARE: f64 = 0.9;

/// A program as the file gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgramSpec {
    /// Its name.
    pub name: String,
    /// The trajectory, parsed.
    pub trajectory: TrajectorySpec,
    /// Where it starts; `None`: the home.
    pub start: Option<Vec<f64>>,
    /// Repetitions when run without a count.
    pub repetitions: u32,
    /// Standstill before each repetition (ms).
    pub dwell_ms: u64,
    /// Fraction of the velocity limits for the moves to the start and back.
    pub move_speed: f64,
    /// Learning across repetitions, as asked for.
    pub ilc: Option<IlcChoice>,
    /// Where the trajectory and the `ilc` key are in the file (for the
    /// errors of [`build`]).
    pub(super) span: Range<usize>,
    pub(super) ilc_span: Range<usize>,
}

impl ProgramSpec {
    /// The same program, wherever it is written in the file.
    pub fn same_as(&self, other: &ProgramSpec) -> bool {
        (
            &self.name,
            &self.trajectory,
            &self.start,
            self.repetitions,
            self.dwell_ms,
            self.move_speed,
            &self.ilc,
        ) == (
            &other.name,
            &other.trajectory,
            &other.start,
            other.repetitions,
            other.dwell_ms,
            other.move_speed,
            &other.ilc,
        )
    }
}

/// The programs and the index of the one `run` (or `--run`) names.
pub(super) fn parse(
    low: &LowConfig,
    arm: &ArmFile,
    run: Option<&str>,
    r: &mut Reporter<'_>,
) -> (Vec<ProgramSpec>, Option<usize>) {
    let n = arm.model.dof();
    let mut programs: Vec<ProgramSpec> = Vec::new();
    for (i, p) in low.program.iter().enumerate() {
        let p = p.get_ref();
        let field = |key: &str| format!("program[{}].{key}", i + 1);
        let name = p.name.get_ref().trim().to_string();
        if name.is_empty() || name.chars().any(char::is_whitespace) {
            r.push(p.name.span(), &field("name"), "a name is one word, not empty");
        } else if programs.iter().any(|q| q.name == name) {
            r.push(
                p.name.span(),
                &field("name"),
                format!("a second program named {name:?}"),
            );
        }
        let trajectory = match TrajectorySpec::parse(p.trajectory.get_ref(), n, &arm.name) {
            Ok(t) => t,
            Err(e) => {
                r.push(p.trajectory.span(), &field("trajectory"), e.to_string());
                continue;
            }
        };
        let start = match &p.start {
            Some(s) if s.get_ref().len() != n => {
                r.push(
                    s.span(),
                    &field("start"),
                    format!("{} values for {n} joints", s.get_ref().len()),
                );
                None
            }
            Some(s) if s.get_ref().iter().any(|v| !v.is_finite()) => {
                r.push(s.span(), &field("start"), "every value must be finite");
                None
            }
            Some(s) => Some(s.get_ref().clone()),
            None => None,
        };
        let repetitions = match &p.repetitions {
            None => 1,
            Some(v) if *v.get_ref() >= 1 => *v.get_ref(),
            Some(v) => {
                r.push(v.span(), &field("repetitions"), "at least 1");
                1
            }
        };
        let dwell_ms = match &p.dwell_ms {
            None => DEFAULT_DWELL_MS,
            Some(v) if *v.get_ref() <= 60_000 => *v.get_ref(),
            Some(v) => {
                r.push(v.span(), &field("dwell_ms"), "at most 60000 ms");
                DEFAULT_DWELL_MS
            }
        };
        let move_speed = match &p.move_speed {
            None => DEFAULT_MOVE_SPEED,
            Some(v) if *v.get_ref() > 0.0 && *v.get_ref() <= MAX_SPEED_SHARE => *v.get_ref(),
            Some(v) => {
                r.push(
                    v.span(),
                    &field("move_speed"),
                    format!(
                        "a fraction of the velocity limits, above 0 and at most {MAX_SPEED_SHARE} (the rest \
                         is the tracking's margin: beyond a limit rtarmd stops the arm)"
                    ),
                );
                DEFAULT_MOVE_SPEED
            }
        };
        let ilc = ilc_choice(p, &field, r);
        programs.push(ProgramSpec {
            name,
            trajectory,
            start,
            repetitions,
            dwell_ms,
            move_speed,
            ilc,
            span: p.trajectory.span(),
            ilc_span: p.ilc.as_ref().map_or(p.trajectory.span(), |v| v.span()),
        });
    }
    let names = || {
        if programs.is_empty() {
            "there is no [[program]]".to_string()
        } else {
            let list: Vec<&str> = programs.iter().map(|p| p.name.as_str()).collect();
            format!("programs: {}", list.join(", "))
        }
    };
    let index = match (run, &low.run) {
        (Some(name), _) => {
            let found = programs.iter().position(|p| p.name == name);
            if found.is_none() {
                r.whole("--run", format!("no program named {name:?} ({})", names()));
            }
            found
        }
        (None, Some(name)) => {
            let found = programs.iter().position(|p| p.name == *name.get_ref());
            if found.is_none() {
                r.push(
                    name.span(),
                    "run",
                    format!("no program named {:?} ({})", name.get_ref(), names()),
                );
            }
            found
        }
        (None, None) => None,
    };
    (programs, index)
}

/// The program's `ilc*` keys; the numbers are checked with the gains, by
/// the setup stage ([`build`]).
fn ilc_choice(p: &LowProgram, field: &dyn Fn(&str) -> String, r: &mut Reporter<'_>) -> Option<IlcChoice> {
    let list = |v: &Option<toml::Spanned<OneOrMany>>| {
        v.as_ref().map(|v| match v.get_ref() {
            OneOrMany::One(x) => vec![*x],
            OneOrMany::Many(xs) => xs.clone(),
        })
    };
    let Some(name) = &p.ilc else {
        let stray = [
            p.ilc_gain.as_ref().map(|v| ("ilc_gain", v.span())),
            p.ilc_gain_d.as_ref().map(|v| ("ilc_gain_d", v.span())),
            p.ilc_lead.as_ref().map(|v| ("ilc_lead", v.span())),
            p.ilc_filter.as_ref().map(|v| ("ilc_filter", v.span())),
            p.ilc_guard.as_ref().map(|v| ("ilc_guard", v.span())),
            p.ilc_design.as_ref().map(|v| ("ilc_design", v.span())),
        ];
        for (key, span) in stray.into_iter().flatten() {
            r.push(span, &field(key), "set ilc = \"p-type\" or \"pd-type\" to learn");
        }
        return None;
    };
    let Some(kind) = IlcKind::from_name(name.get_ref()) else {
        r.push(
            name.span(),
            &field("ilc"),
            format!("unknown ILC law {:?}: p-type or pd-type", name.get_ref()),
        );
        return None;
    };
    Some(IlcChoice {
        kind,
        gain: list(&p.ilc_gain),
        gain_d: list(&p.ilc_gain_d),
        lead: p.ilc_lead.as_ref().map(|v| *v.get_ref()),
        filter: p.ilc_filter.as_ref().map(|v| *v.get_ref()),
        guard: p.ilc_guard.as_ref().is_none_or(|v| *v.get_ref()),
        design: p.ilc_design.as_ref().is_none_or(|v| *v.get_ref()),
    })
}

/// Resolves a program's learning law along its samples (the setup's
/// [`setup::Setup::ilc`]).
pub type ResolveIlc<'a, const N: usize> =
    dyn Fn(&IlcChoice, &[rtarm_core::control::Reference<N>]) -> Result<IlcSetup<N>, setup::SetupError> + 'a;

/// Why a program cannot run on the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgramError {
    /// Index of the program.
    pub program: usize,
    /// The key it is about: `trajectory` or `ilc`.
    pub key: &'static str,
    /// What is wrong.
    pub message: String,
}

/// The programs for an N-joint arm with its `home`, sampled every
/// `period` s, each sample within the axes' position and velocity limits;
/// `ilc` resolves a program's learning law (the setup's [`setup::Setup::ilc`]).
pub fn build<const N: usize>(
    specs: &[ProgramSpec],
    arm: &ArmFile,
    axes: &[AxisSpec],
    home: &JointVector<N>,
    period: f64,
    ilc: &ResolveIlc<'_, N>,
) -> Result<Vec<Program<N>>, ProgramError> {
    let mut out = Vec::with_capacity(specs.len());
    for (index, spec) in specs.iter().enumerate() {
        let fail = |message: String| ProgramError {
            program: index,
            key: "trajectory",
            message,
        };
        let start = match &spec.start {
            Some(s) => JointVector::from_fn(|i, _| s.get(i).copied().unwrap_or(0.0)),
            None => *home,
        };
        let sampled = setup::sample_trajectory(arm, &spec.trajectory, &start, period)
            .map_err(|e| fail(e.to_string()))?;
        for (k, s) in sampled.samples().iter().enumerate() {
            for (i, a) in axes.iter().enumerate().take(N) {
                let [lo, hi] = a.drive.position;
                let (q, v) = (s.q[i], s.qd[i]);
                let at = k as f64 * period;
                if !(lo..=hi).contains(&q) {
                    return Err(fail(format!(
                        "at t = {at:.3} s joint {} ({}) is at {q:.4}, outside its range [{lo}, {hi}]",
                        i + 1,
                        a.name
                    )));
                }
                if v.abs() > MAX_SPEED_SHARE * a.drive.velocity {
                    return Err(fail(format!(
                        "at t = {at:.3} s joint {} ({}) moves at {v:.4}, beyond {:.0} % of its velocity \
                         limit {} (the rest is the tracking's margin)",
                        i + 1,
                        a.name,
                        MAX_SPEED_SHARE * 100.0,
                        a.drive.velocity
                    )));
                }
            }
        }
        let move_velocity =
            JointVector::from_fn(|i, _| axes.get(i).map_or(1.0, |a| a.drive.velocity) * spec.move_speed);
        let (learning, guard) = match &spec.ilc {
            Some(choice) => {
                let resolved = ilc(choice, sampled.samples()).map_err(|e| ProgramError {
                    program: index,
                    key: "ilc",
                    message: e.to_string(),
                })?;
                (
                    Some((
                        Learning::new(resolved.law).with_filter(resolved.filter),
                        resolved.report,
                    )),
                    resolved.guard,
                )
            }
            None => (None, None),
        };
        out.push(Program {
            learning,
            guard,
            name: spec.name.clone(),
            samples: sampled.samples().to_vec(),
            repetitions: spec.repetitions,
            dwell_cycles: (spec.dwell_ms as f64 * 1e-3 / period).round() as u32,
            move_velocity,
        });
    }
    Ok(out)
}
