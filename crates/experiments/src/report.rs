//! The report of `rtarm experiments`: runs the seeds' experiments and
//! builds the markdown document (tables, captions), the ordering checks
//! and the plots (as data, see [`super::plot`]).
//!
//! One function per seed returns a [`Section`] (so a caller can time or
//! skip them); [`Report::new`] puts the sections behind the table of
//! orderings. Each seed's function only assembles its parts: one function
//! runs the study into a results struct (`Seed003Runs`, ...), one per table
//! or section formats the markdown, one builds the plots and one computes
//! the ordering checks, all from that struct. Nothing here touches the file system except
//! [`Plot::render`], into a path the caller picks.

use std::fmt::{self, Write as _};
use std::path::PathBuf;

use rtarm_config::{AnyArm, ArmFile};
use rtarm_core::control::PdGains;
use rtarm_core::ilc::{Convergence, QFilter};
use rtarm_core::linalg::JointVector;
use rtarm_core::trajectory::TrajectoryError;

use crate::delta::{DeltaStudy, Iteration};
use crate::direct_drive::{DirectDriveStudy, Identification, MismatchRun, SchemeRun};
use crate::palletizer::{DEG_PER_RAD, IlcIteration, PalletizerStudy, SweepCell};
use crate::plot::{Figure, Plot};
use rtarm_plant::RunResult;
use rtarm_plot::{BLUE, Cell, GREEN, HeatMap, LinePlot, ORANGE, PURPLE, RED, Series};

/// One ordering of a paper, checked on the reproduction.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// The claim, e.g. "003: FED beats RFED on T2".
    pub claim: String,
    /// Whether it held; `None` when the reduced run cannot tell.
    pub reproduced: Option<bool>,
    /// The numbers behind the verdict.
    pub measured: String,
}

/// One seed's part of the report.
#[derive(Clone, Debug)]
pub struct Section {
    /// Markdown, from the seed's `##` heading on.
    pub markdown: String,
    /// The plots the markdown links to.
    pub plots: Vec<Plot>,
    /// The orderings checked.
    pub checks: Vec<Check>,
}

/// The whole report: README markdown, plots, checks.
#[derive(Clone, Debug)]
pub struct Report {
    /// The README (orderings table, then the sections).
    pub markdown: String,
    /// Every plot, each with the file name the markdown links to.
    pub plots: Vec<Plot>,
    /// Every ordering checked.
    pub checks: Vec<Check>,
}

/// Why a section could not be built.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ReportError {
    /// The arm file is not the arm the seed needs.
    WrongArm {
        /// The arm file.
        path: PathBuf,
        /// What it lacks.
        need: &'static str,
    },
    /// An experiment did not return a run it should have.
    Missing(&'static str),
    /// The Delta's reference could not be built.
    Delta(TrajectoryError),
    /// The setup stage refused an experiment's law.
    Setup(rtarm_config::setup::SetupError),
    /// Seed 003's identification failed.
    Identify(String),
}

impl From<rtarm_config::setup::SetupError> for ReportError {
    fn from(e: rtarm_config::setup::SetupError) -> Self {
        ReportError::Setup(e)
    }
}

impl fmt::Display for ReportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReportError::WrongArm { path, need } => write!(f, "{}: {need}", path.display()),
            ReportError::Missing(what) => f.write_str(what),
            ReportError::Delta(e) => write!(f, "seed 001: {e}"),
            ReportError::Setup(e) => write!(f, "setup: {e}"),
            ReportError::Identify(e) => write!(f, "seed 003 identification: {e}"),
        }
    }
}

impl std::error::Error for ReportError {}

impl Report {
    /// The README: title, how it was written (`command_out` is the
    /// `--out` shown, `quick` the reduced run), the orderings, the sections.
    pub fn new(command_out: &str, quick: bool, sections: Vec<Section>) -> Report {
        let mut out = String::new();
        let mut body = String::new();
        let mut plots = Vec::new();
        let mut checks = Vec::new();
        for s in sections {
            body += &s.markdown;
            plots.extend(s.plots);
            checks.extend(s.checks);
        }
        let _ = writeln!(out, "# Reproduced experiments\n");
        let _ = writeln!(
            out,
            "Written by `rtarm experiments --out {}`{} from the library experiments in \
             `crates/experiments/src/` (seeded, deterministic: the same command writes the same file). \
             The point is the papers' orderings and ratios, not their hardware numbers; \
             `crates/experiments/tests/seeds.rs` asserts the same orderings. The plots are drawn by \
             `rtarm-plot` (`crates/plot`), each with its title, axes with units and legend.\n",
            command_out,
            if quick { " --quick (reduced run)" } else { "" }
        );
        let _ = writeln!(out, "## Orderings\n");
        let _ = writeln!(out, "| Claim | Result | Measured |");
        let _ = writeln!(out, "|---|---|---|");
        for c in &checks {
            check(&mut out, &c.claim, c.reproduced, &c.measured);
        }
        let _ = writeln!(out);
        out += &body;
        Report {
            markdown: out,
            plots,
            checks,
        }
    }

    /// How many checks came out `Some(true)` and `Some(false)`.
    pub fn tally(&self) -> (usize, usize) {
        let count = |v: bool| self.checks.iter().filter(|c| c.reproduced == Some(v)).count();
        (count(true), count(false))
    }
}

fn section(markdown: String, plots: Vec<Plot>, checks: Vec<(String, Option<bool>, String)>) -> Section {
    Section {
        markdown,
        plots,
        checks: checks
            .into_iter()
            .map(|(claim, reproduced, measured)| Check {
                claim,
                reproduced,
                measured,
            })
            .collect(),
    }
}

fn e(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        "—".into()
    }
}

fn f(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "—".into()
    }
}

fn check(out: &mut String, label: &str, ok: Option<bool>, detail: &str) {
    let mark = match ok {
        Some(true) => "reproduced",
        Some(false) => "**not reproduced**",
        None => "not checked (--quick)",
    };
    let _ = writeln!(out, "| {label} | {mark} | {detail} |");
}

fn max3(v: &JointVector<6>) -> f64 {
    v[0].max(v[1]).max(v[2])
}

fn seconds(r: &RunResult<6>) -> Vec<f64> {
    r.trace.as_ref().map(|t| t.time.clone()).unwrap_or_default()
}

fn error_of(r: &RunResult<6>, joint: usize) -> Vec<f64> {
    r.trace.as_ref().map(|t| t.error(joint)).unwrap_or_default()
}

// ---------------------------------------------------------------- seed 003

/// The sampling periods of seed 003's Fig. 9–10 (s).
const SEED003_PERIODS: [f64; 4] = [0.002, 0.003, 0.004, 0.005];

/// Seed 003's study and runs, which the markdown, plots and checks read.
struct Seed003Runs {
    /// The study, for the parameters the text quotes.
    study: DirectDriveStudy,
    /// CT on T1 (Table 1).
    ct: RunResult<6>,
    /// RCT on T1 (Table 1).
    rct: RunResult<6>,
    /// IJC (PD) on T1 (Table 1).
    ijc: RunResult<6>,
    /// CT on T2.
    t2_ct: RunResult<6>,
    /// FED on T2.
    fed: RunResult<6>,
    /// RFED on T2.
    rfed: RunResult<6>,
    /// CT and IJC on T1 at each of [`SEED003_PERIODS`].
    sampling: Vec<SchemeRun>,
    /// CT on T1 with the model's inertia times 0.8, 1.0 and 1.2.
    mismatch: Vec<MismatchRun>,
    /// The model identified from the plant (§3).
    identified: Identification,
    /// Table 1 (CT, RCT, IJC on T1) with the identified model.
    id_table: [RunResult<6>; 3],
    /// T2 (CT, FED, RFED) with the identified model.
    id_t2: [RunResult<6>; 3],
}

/// Runs seed 003's experiments (Table 1, T2, sampling periods, inertia error) on the CMU DD Arm II file.
fn seed003_runs(file: &ArmFile) -> Result<Seed003Runs, ReportError> {
    if !matches!(file.model, AnyArm::Serial6(_)) {
        return Err(ReportError::WrongArm {
            path: file.path.clone(),
            need: "the CMU DD Arm II has six joints",
        });
    }
    let study = DirectDriveStudy::new(file)?;
    let table = study.table_1()?;
    let t2 = study.feedforward()?;
    let sampling = study.sampling_periods(&SEED003_PERIODS)?;
    let mismatch = study.inertia_error(&[0.8, 1.0, 1.2])?;
    let get = |runs: &[SchemeRun], s: &str| runs.iter().find(|r| r.scheme == s).map(|r| r.result.clone());
    let (Some(ct), Some(rct), Some(ijc)) = (get(&table, "ct"), get(&table, "rct"), get(&table, "ijc")) else {
        return Err(ReportError::Missing("seed 003: a scheme is missing"));
    };
    let (Some(t2_ct), Some(fed), Some(rfed)) = (get(&t2, "ct"), get(&t2, "fed"), get(&t2, "rfed")) else {
        return Err(ReportError::Missing("seed 003: a T2 scheme is missing"));
    };
    let identified = study
        .identify()
        .map_err(|e| ReportError::Identify(e.to_string()))?;
    let three = |runs: Vec<SchemeRun>, names: [&str; 3]| {
        let found: Option<Vec<RunResult<6>>> = names.iter().map(|n| get(&runs, n)).collect();
        found
            .and_then(|v| <[RunResult<6>; 3]>::try_from(v).ok())
            .ok_or(ReportError::Missing(
                "seed 003: a scheme on the identified model is missing",
            ))
    };
    let id_table = three(study.table_1_on(&identified.file)?, ["ct", "rct", "ijc"])?;
    let id_t2 = three(study.feedforward_on(&identified.file)?, ["ct", "fed", "rfed"])?;
    Ok(Seed003Runs {
        study,
        ct,
        rct,
        ijc,
        t2_ct,
        fed,
        rfed,
        sampling,
        mismatch,
        identified,
        id_table,
        id_t2,
    })
}

/// Seed 003's heading and its paragraphs on the arm, the plant and the trajectories.
fn seed003_intro_markdown(runs: &Seed003Runs) -> String {
    let k = &runs.study;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "## Seed 003 — Khosla, model-based control of the CMU DD Arm II\n"
    );
    let _ = writeln!(
        out,
        "Arm: `{}` (6 joints, direct drive). Plant: the arm file's model itself (the paper identified \
         its arm, so the controller's model is accurate) plus the actuators' Coulomb and viscous \
         friction, which no law models, 16-bit resolvers (9.6·10⁻⁵ rad) and 2·10⁻³ rad/s tachometer \
         noise; the law is computed within the sample (zero-order hold, no whole-sample delay). \
         All five schemes use the same acceleration gains K_p = ω², K_v = 2ω with ω = {} rad/s at {} ms.\n",
        k.file.path.display(),
        k.omega,
        k.period * 1e3
    );
    let _ = writeln!(
        out,
        "T1: joint 2 out by {a} rad and back in {d} s (rest-to-rest quintics, peak {v:.2} rad/s), \
         the others hold; T2: joints 1 and 2 by +{a} and −{a} rad and back. Home \
         q = ({h}) rad, then {s} s of hold. Errors are on the true joint positions; Table 1 \
         reports joints 1–3, so do these tables (the wrist is in the JSON of `rtarm simulate`).\n\
         On this scale model the centrifugal torque of joint 2 on joint 1 only exceeds joint 1's \
         Coulomb friction above ~2 rad/s, so T1 runs at 2.5 rad/s (the paper: 1 rad/s); at 1 rad/s \
         RCT and CT tie here.\n",
        a = k.amplitude,
        d = k.duration,
        v = 1.875 * k.amplitude / (k.duration / 2.0),
        h = k
            .home
            .iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", "),
        s = k.settle
    );
    out
}

/// Table 1 (maximum errors of CT, RCT and IJC on T1) and the captions of the T1 joint 2 and joint 3 plots.
fn table_1_markdown(runs: &Seed003Runs) -> String {
    let (ct, rct, ijc) = (&runs.ct, &runs.rct, &runs.ijc);
    let mut out = String::new();
    let _ = writeln!(out, "### Table 1: maximum errors on T1\n");
    let _ = writeln!(
        out,
        "| Joint | CT pos (rad) | CT vel (rad/s) | RCT pos | RCT vel | IJC (PD) pos | IJC vel | paper CT / RCT / PD pos |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
    let paper = [
        ["0.022", "0.034", "0.036"],
        ["0.023", "0.04", "0.032"],
        ["0.008", "0.015", "0.018"],
    ];
    for (j, paper) in paper.iter().enumerate() {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} / {} / {} |",
            j + 1,
            e(ct.max_error[j]),
            e(ct.max_velocity_error[j]),
            e(rct.max_error[j]),
            e(rct.max_velocity_error[j]),
            e(ijc.max_error[j]),
            e(ijc.max_velocity_error[j]),
            paper[0],
            paper[1],
            paper[2]
        );
    }
    let _ = writeln!(
        out,
        "\n![T1 joint 2 error](seed003_t1_joint2_error.png)\n\n*Fig. 6 analogue: joint 2 error q_d − q on T1.*\n"
    );
    let _ = writeln!(
        out,
        "![T1 joint 3 error](seed003_t1_joint3_error.png)\n\n*Joint 3 (horizontal axis, gravity) on T1; \
         IJC has no gravity term.*\n"
    );
    out
}

/// The T2 table (CT, FED, RFED) and the caption of the T2 joint 2 plot.
fn t2_markdown(runs: &Seed003Runs) -> String {
    let (t2ct, fed, rfed) = (&runs.t2_ct, &runs.fed, &runs.rfed);
    let mut out = String::new();
    let _ = writeln!(out, "### T2: CT, FED, RFED (Fig. 7–8)\n");
    let _ = writeln!(
        out,
        "| Joint | CT pos (rad) | FED pos | RFED pos | CT vel (rad/s) | FED vel | RFED vel |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    for j in 0..3 {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} |",
            j + 1,
            e(t2ct.max_error[j]),
            e(fed.max_error[j]),
            e(rfed.max_error[j]),
            e(t2ct.max_velocity_error[j]),
            e(fed.max_velocity_error[j]),
            e(rfed.max_velocity_error[j])
        );
    }
    let _ = writeln!(
        out,
        "\n![T2 joint 2 error](seed003_t2_joint2_error.png)\n\n*Joint 2 error on T2.* CT's joint 2 is \
         worse than FED's here: CT's compliance to the unmodelled friction is M(q)⁻¹/K_p, FED's \
         J⁻¹/K_p, and with the large M₁₂ of T2 the first couples joint 1's friction into joint 2.\n"
    );
    out
}

/// The sampling-period table (CT and IJC at 2–5 ms) and the caption of its plot.
fn sampling_period_markdown(runs: &Seed003Runs) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "### Sampling period 2 → 5 ms, gains fixed (Fig. 9–10)\n");
    let _ = writeln!(
        out,
        "| Period (ms) | CT max error, joints 1–3 (rad) | CT saturated cycles | IJC max error (rad) | IJC saturated cycles |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    for (p, c, i) in sampling_pairs(runs) {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {}{} | {} |",
            p * 1e3,
            e(max3(&c.result.max_error)),
            c.result.saturated_cycles,
            e(max3(&i.result.max_error)),
            if i.result.completed() {
                ""
            } else {
                " (stopped: diverging)"
            },
            i.result.saturated_cycles
        );
    }
    let _ = writeln!(
        out,
        "\n![max error against period](seed003_periods.png)\n\n*Maximum error of joints 1–3 on T1 against \
         the sampling period, gains fixed.*\n"
    );
    out
}

/// The table of CT with the model's inertia off by ±20 % (§5.2).
fn inertia_error_markdown(runs: &Seed003Runs) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "### CT with ±20 % inertia error (§5.2)\n");
    let _ = writeln!(
        out,
        "Every link's mass and inertia in the controller's model times the factor (so D(q), h and g are \
         off by that much); the plant keeps the true arm.\n"
    );
    let _ = writeln!(
        out,
        "| Factor | max error, joints 1–3 (rad) | error at the end (rad) | speed at the end (rad/s) | completed |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    for MismatchRun { factor, result } in &runs.mismatch {
        let _ = writeln!(
            out,
            "| {factor} | {} | {} | {} | {} |",
            e(max3(&result.max_error)),
            e(result.final_error.max()),
            e(final_speed(result).unwrap_or(f64::NAN)),
            result.completed()
        );
    }
    let _ = writeln!(out);
    out
}

/// The largest joint speed at the end of a run's trace, if it has one.
fn final_speed(result: &RunResult<6>) -> Option<f64> {
    result
        .trace
        .as_ref()
        .and_then(|t| t.velocity.last())
        .map(|v| v.amax())
}

/// The period and the CT and IJC runs at each of [`SEED003_PERIODS`] that has both.
fn sampling_pairs(runs: &Seed003Runs) -> Vec<(f64, &SchemeRun, &SchemeRun)> {
    let at = |s: &str, p: f64| {
        runs.sampling
            .iter()
            .find(|r| r.scheme == s && (r.period - p).abs() < 1e-12)
    };
    SEED003_PERIODS
        .iter()
        .filter_map(|&p| match (at("ct", p), at("ijc", p)) {
            (Some(c), Some(i)) => Some((p, c, i)),
            _ => None,
        })
        .collect()
}

/// The maximum errors of joints 1–3 of CT and of IJC, one per period of [`sampling_pairs`].
fn sampling_curves(runs: &Seed003Runs) -> (Vec<f64>, Vec<f64>) {
    let pairs = sampling_pairs(runs);
    let ct_curve = pairs.iter().map(|(_, c, _)| max3(&c.result.max_error)).collect();
    let ijc_curve = pairs.iter().map(|(_, _, i)| max3(&i.result.max_error)).collect();
    (ct_curve, ijc_curve)
}

/// The error of `joint` (0-based) on T1 against time: IJC green, RCT red, CT blue.
fn t1_error_plot(runs: &Seed003Runs, joint: usize) -> LinePlot {
    let t = seconds(&runs.ct);
    let title = match joint {
        1 => "Seed 003, T1: joint 2 error (Fig. 6)".to_string(),
        2 => "Seed 003, T1: joint 3 error (gravity axis)".to_string(),
        j => format!("Seed 003, T1: joint {} error", j + 1),
    };
    LinePlot::new()
        .title(title)
        .x_label("time (s)")
        .y_label(format!("joint {} error q_d − q (rad)", joint + 1))
        .include_zero(true)
        .series(Series::new("IJC (PD)", t.to_vec(), error_of(&runs.ijc, joint)).color(GREEN))
        .series(Series::new("RCT", t.to_vec(), error_of(&runs.rct, joint)).color(RED))
        .series(Series::new("CT", t.to_vec(), error_of(&runs.ct, joint)).color(BLUE))
}

/// The error of joint 2 on T2 against time: RFED red, CT blue, FED orange.
fn t2_joint2_error_plot(runs: &Seed003Runs) -> LinePlot {
    let t = seconds(&runs.fed);
    LinePlot::new()
        .title("Seed 003, T2: joint 2 error (Fig. 7–8)")
        .x_label("time (s)")
        .y_label("joint 2 error q_d − q (rad)")
        .include_zero(true)
        .series(Series::new("RFED", t.to_vec(), error_of(&runs.rfed, 1)).color(RED))
        .series(Series::new("CT", t.to_vec(), error_of(&runs.t2_ct, 1)).color(BLUE))
        .series(Series::new("FED", t.to_vec(), error_of(&runs.fed, 1)).color(ORANGE))
}

/// The maximum error of joints 1–3 against the period (ms): IJC green, CT blue.
fn sampling_period_plot(runs: &Seed003Runs) -> LinePlot {
    let (ct_curve, ijc_curve) = sampling_curves(runs);
    let ms: Vec<f64> = SEED003_PERIODS.iter().map(|p| p * 1e3).collect();
    LinePlot::new()
        .title("Seed 003, T1: maximum error against the sampling period (Fig. 9–10)")
        .x_label("sampling period (ms)")
        .y_label("max error, joints 1–3 (rad)")
        .include_zero(true)
        .series(Series::new("IJC (PD)", ms.to_vec(), ijc_curve).color(GREEN))
        .series(Series::new("CT", ms.to_vec(), ct_curve).color(BLUE))
}

/// Seed 003's plots, with the file names the markdown links to.
fn seed003_plots(runs: &Seed003Runs) -> Vec<Plot> {
    vec![
        Plot {
            file_name: "seed003_t1_joint2_error.png",
            figure: Figure::Line(t1_error_plot(runs, 1)),
        },
        Plot {
            file_name: "seed003_t1_joint3_error.png",
            figure: Figure::Line(t1_error_plot(runs, 2)),
        },
        Plot {
            file_name: "seed003_t2_joint2_error.png",
            figure: Figure::Line(t2_joint2_error_plot(runs)),
        },
        Plot {
            file_name: "seed003_periods.png",
            figure: Figure::Line(sampling_period_plot(runs)),
        },
    ]
}

/// Seed 003's orderings: CT best on T1, FED beats RFED, IJC degrades with the period, CT stable at ±20 %.
fn seed003_checks(runs: &Seed003Runs) -> Vec<(String, Option<bool>, String)> {
    let (ct, rct, ijc) = (&runs.ct, &runs.rct, &runs.ijc);
    let (t2ct, fed, rfed) = (&runs.t2_ct, &runs.fed, &runs.rfed);
    let mismatch = &runs.mismatch;
    let mut checks = Vec::new();
    checks.push((
        "003: CT beats RCT and IJC in max error on T1 (joints 1–3)".to_string(),
        Some(max3(&ct.max_error) < max3(&rct.max_error) && max3(&ct.max_error) < max3(&ijc.max_error)),
        format!(
            "CT {}, RCT {}, IJC {} rad; per joint CT < RCT on {}/3, CT < IJC on {}/3",
            e(max3(&ct.max_error)),
            e(max3(&rct.max_error)),
            e(max3(&ijc.max_error)),
            (0..3).filter(|&j| ct.max_error[j] < rct.max_error[j]).count(),
            (0..3).filter(|&j| ct.max_error[j] < ijc.max_error[j]).count()
        ),
    ));
    checks.push((
        "003: FED beats RFED on T2".to_string(),
        Some(max3(&fed.max_error) < max3(&rfed.max_error)),
        format!(
            "FED {}, RFED {} rad (CT {})",
            e(max3(&fed.max_error)),
            e(max3(&rfed.max_error)),
            e(max3(&t2ct.max_error))
        ),
    ));
    let (ct_curve, ijc_curve) = sampling_curves(runs);
    let (c2, c5, i2, i5) = (
        ct_curve.first().copied().unwrap_or(f64::NAN),
        ct_curve.last().copied().unwrap_or(f64::NAN),
        ijc_curve.first().copied().unwrap_or(f64::NAN),
        ijc_curve.last().copied().unwrap_or(f64::NAN),
    );
    checks.push((
        "003: from 2 to 5 ms the IJC error grows far more than the CT error".to_string(),
        Some(i5 - i2 > 20.0 * (c5 - c2).abs() && i5 > 2.0 * i2),
        format!(
            "CT {} → {} rad (×{:.2}), IJC {} → {} rad (×{:.2})",
            e(c2),
            e(c5),
            c5 / c2,
            e(i2),
            e(i5),
            i5 / i2
        ),
    ));
    let stable = mismatch
        .iter()
        .all(|m| m.result.completed() && final_speed(&m.result).is_some_and(|v| v < 0.01));
    let (id_ct, id_fed, id_rfed) = (&runs.id_table[0], &runs.id_t2[1], &runs.id_t2[2]);
    checks.push((
        "003: CT on the identified model tracks T1 within 1.5× the true model's maximum error".to_string(),
        Some(max3(&id_ct.max_error) <= 1.5 * max3(&ct.max_error)),
        format!(
            "identified {}, true {} rad (×{:.3})",
            e(max3(&id_ct.max_error)),
            e(max3(&ct.max_error)),
            max3(&id_ct.max_error) / max3(&ct.max_error)
        ),
    ));
    checks.push((
        "003: on the identified model, too, FED beats RFED on T2".to_string(),
        Some(max3(&id_fed.max_error) < max3(&id_rfed.max_error)),
        format!(
            "FED {}, RFED {} rad",
            e(max3(&id_fed.max_error)),
            e(max3(&id_rfed.max_error))
        ),
    ));
    checks.push((
        "003: CT stays stable with ±20 % inertia error".to_string(),
        Some(stable),
        mismatch
            .iter()
            .map(|m| format!("×{}: max {}", m.factor, e(max3(&m.result.max_error))))
            .collect::<Vec<_>>()
            .join(", "),
    ));
    checks
}

/// The laws of `names` ordered by max position error at joint `j`
/// (best first), e.g. "CT < RCT < IJC".
fn ordering(runs: [&RunResult<6>; 3], names: [&str; 3], j: usize) -> String {
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| runs[a].max_error[j].total_cmp(&runs[b].max_error[j]));
    order.map(|i| names[i]).join(" < ")
}

/// Table 1 and T2 again with the identified model, and the per-joint
/// orderings under both models.
fn identified_markdown(runs: &Seed003Runs) -> String {
    let id = &runs.identified;
    let mut out = String::new();
    let _ = writeln!(out, "### On the identified model (§3)\n");
    let _ = writeln!(
        out,
        "The paper ran its laws on parameters identified from the arm's own motion; so does this: \
         a Fourier excitation (4 harmonics, condition number {} of the stacked base regressor with \
         unit columns) run for {} s on the plant under CT at {} ms, the log (resolver counts and the \
         torque sent) through `rtarm identify`'s estimation (zero-phase 10 Hz low-pass, weighted \
         least squares on the {} base parameters). {} of them have a standard deviation under 1 %, \
         the worst of them {} at {:.1} % of the truth (the plant's Coulomb friction is a tanh over \
         0.01 rad/s, the model's a step); relative prediction error on the validation quarter {}. \
         The identified file (the source file with the estimate written in, as `rtarm identify \
         --out` writes it) gives every law its model; the plant is the true arm as above. Maximum \
         position errors on T1 and T2, rad:\n",
        f(id.condition, 1),
        f(id.duration, 0),
        runs.study.period * 1e3,
        id.base,
        id.well_excited,
        id.worst_name,
        100.0 * id.worst_well_excited,
        e(id.validation_relative)
    );
    let _ = writeln!(
        out,
        "| Joint | CT (true / identified) | RCT | IJC (PD) | T2: CT | FED | RFED |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    let truth = [&runs.ct, &runs.rct, &runs.ijc];
    let t2 = [&runs.t2_ct, &runs.fed, &runs.rfed];
    let [ict, irct, iijc] = &runs.id_table;
    let [it2, ifed, irfed] = &runs.id_t2;
    let pair = |a: &RunResult<6>, b: &RunResult<6>, j: usize| {
        format!("{} / {}", e(a.max_error[j]), e(b.max_error[j]))
    };
    for j in 0..3 {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} |",
            j + 1,
            pair(truth[0], ict, j),
            pair(truth[1], irct, j),
            pair(truth[2], iijc, j),
            pair(t2[0], it2, j),
            pair(t2[1], ifed, j),
            pair(t2[2], irfed, j)
        );
    }
    let _ = writeln!(
        out,
        "\nPer joint, the laws by maximum position error, best first (true model / identified model):\n"
    );
    let _ = writeln!(out, "| Joint | T1 | T2 |");
    let _ = writeln!(out, "|---|---|---|");
    let id_truth = [ict, irct, iijc];
    let id_t2_runs = [it2, ifed, irfed];
    for j in 0..3 {
        let _ = writeln!(
            out,
            "| {} | {} / {} | {} / {} |",
            j + 1,
            ordering(truth, ["CT", "RCT", "IJC"], j),
            ordering(id_truth, ["CT", "RCT", "IJC"], j),
            ordering(t2, ["CT", "FED", "RFED"], j),
            ordering(id_t2_runs, ["CT", "FED", "RFED"], j)
        );
    }
    out.push('\n');
    out
}

/// Seed 003 on the CMU DD Arm II file: Table 1, T2, the sampling periods,
/// the ±20 % inertia error, and Table 1 and T2 on the identified model.
pub fn seed003(file: &ArmFile) -> Result<Section, ReportError> {
    let runs = seed003_runs(file)?;
    let mut markdown = seed003_intro_markdown(&runs);
    markdown += &table_1_markdown(&runs);
    markdown += &t2_markdown(&runs);
    markdown += &sampling_period_markdown(&runs);
    markdown += &inertia_error_markdown(&runs);
    markdown += &identified_markdown(&runs);
    Ok(section(markdown, seed003_plots(&runs), seed003_checks(&runs)))
}

// ---------------------------------------------------------------- seed 000

/// The table of an ILC run, one row per iteration, under the heading `title`.
fn ilc_table(out: &mut String, title: &str, runs: &[IlcIteration]) {
    let _ = writeln!(out, "{title}\n");
    let _ = writeln!(
        out,
        "| Iteration | joint 1 (°) | joint 2 (°) | joint 3 (°) | system (°) | verdict |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    for (i, it) in runs.iter().enumerate() {
        let r = it.result.rmse * DEG_PER_RAD;
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {:?} |",
            i + 1,
            f(r[0], 5),
            f(r[1], 5),
            f(r[2], 5),
            f(it.result.system_rmse * DEG_PER_RAD, 5),
            it.convergence
        );
    }
    let _ = writeln!(out);
}

/// Seed 000's study and runs, which the markdown, plots and checks read.
struct Seed000Runs {
    /// The study, for the parameters the text quotes.
    study: PalletizerStudy,
    /// k_t/R of each motor (N·m/V).
    torque_per_volt: JointVector<3>,
    /// The learning gain of Φ = 4.5 V/° on each joint (N·m/rad).
    learning_gain: JointVector<3>,
    /// The passivity-based law's K_P and K_D.
    passivity_gains: PdGains<3>,
    /// FF, PID and passivity-based, as the study returned them.
    compare: Vec<crate::palletizer::SchemeRun>,
    /// The FF run of `compare`.
    ff: RunResult<3>,
    /// The PID run of `compare`.
    pid: RunResult<3>,
    /// The passivity-based run of `compare`.
    passivity: RunResult<3>,
    /// Passivity + ILC, Φ = 4.5 V/°, l = 10, no Q-filter, 20 iterations.
    pure: Vec<IlcIteration>,
    /// The same with the zero-phase Q-filter (α = 0.3).
    filtered: Vec<IlcIteration>,
    /// Passivity + ILC with Φ = 12 V/°, past its bound, 6 iterations.
    wild: Vec<IlcIteration>,
    /// The sweep's Φ values (V/°).
    phis: Vec<f64>,
    /// The sweep's leads l (samples).
    leads: Vec<usize>,
    /// The sweep's cells after 5 iterations.
    sweep: Vec<SweepCell>,
}

/// Runs seed 000's experiments (laws, ILC, the Φ × l sweep, 2 × 3 cells when `quick`) on the palletizer file.
fn seed000_runs(file: &ArmFile, quick: bool) -> Result<Seed000Runs, ReportError> {
    if !matches!(file.model, AnyArm::Serial3(_)) {
        return Err(ReportError::WrongArm {
            path: file.path.clone(),
            need: "the palletizer has three joints",
        });
    }
    let mut p = PalletizerStudy::new(file)?;
    let compare = p.compare()?;
    let pure = p.ilc(4.5, 10, 20)?;
    let wild = p.ilc(12.0, 10, 6)?;
    let (phis, leads): (Vec<f64>, Vec<usize>) = if quick {
        (vec![2.0, 4.5, 9.0], vec![0, 10])
    } else {
        (
            (1..=18).map(|i| 0.5 * i as f64).collect(),
            (0..=8).map(|i| 5 * i).collect(),
        )
    };
    let sweep = p.sweep(&phis, &leads, 5)?;
    p.q_filter = QFilter::ForwardBackward { alpha: 0.3 };
    let filtered = p.ilc(4.5, 10, 20)?;
    let torque_per_volt = p.torque_per_volt();
    let learning_gain = p.learning_gain(4.5);
    let passivity_gains = p.passivity_gains()?;
    let get = |s: &str| compare.iter().find(|r| r.scheme == s).map(|r| r.result.clone());
    let (Some(ff), Some(pid), Some(passivity)) = (get("ff"), get("pid"), get("passivity")) else {
        return Err(ReportError::Missing("seed 000: a law is missing"));
    };
    Ok(Seed000Runs {
        study: p,
        torque_per_volt,
        learning_gain,
        passivity_gains,
        compare,
        ff,
        pid,
        passivity,
        pure,
        filtered,
        wild,
        phis,
        leads,
        sweep,
    })
}

/// Seed 000's heading and its paragraphs on the voltage reading of the gains and on the plant.
fn seed000_intro_markdown(runs: &Seed000Runs) -> String {
    let p = &runs.study;
    let pg = &runs.passivity_gains;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "## Seed 000 — the parallelogram palletizer: FF, PID, passivity-based, ILC\n"
    );
    let _ = writeln!(
        out,
        "Arm: `{}`. The paper's laws output motor **voltages** and it reports errors in degrees, so \
         Table 5.2's PID gains are read as V/rad and Φ as V/°. Through the motor (eq. 3.1–3.3, L = 0) \
         a voltage gain K is the torque gain (k_t/R)·K with k_t/R = ({}) N·m/V, and the back-emf is a \
         viscous k_t²/R on each shaft, which the plant carries. Φ = 4.5 V/° is Φ_i = 4.5·(180/π)·k_t/R \
         = ({}) N·m/rad. That reading makes the paper consistent: Table 5.2's PID is unstable in \
         current (torque) mode on this arm and stable with the back-emf damping, and P-type ILC's \
         low-frequency bound Φ < 2 K_P is 2·189.8/57.3 = 6.6 V/° on joint 2 — the paper's Φ ≤ 7.\n",
        p.file.path.display(),
        runs.torque_per_volt
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(", "),
        runs.learning_gain
            .iter()
            .map(|v| format!("{v:.0}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        out,
        "Plant: the rigid arm plus the Table 5.1 motors (rotor inertia J, viscous b, gearbox friction \
         τ_fric), none of which the controller models: its feedforward voltage is eq. 3.5's electrical part \
         v = (R/k_t)τ + k_t θ̇_D on the rigid-body torque. 16-bit encoders, all laws at t_s = {} ms. \
         S-curve: θ from ({}) to ({}) rad in {} s (jerk phases 1/8, acceleration phases 1/4 of it), then \
         {} s hold. Passivity-based: K_P from Table 5.2 (({}) N·m/rad), K_D for a damping ratio of 1 \
         at the start (({}) N·m·s/rad; the paper gives none), both from the arm file's [gains.passivity].\n",
        p.period * 1e3,
        p.start
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(", "),
        p.end
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(", "),
        p.duration,
        p.settle,
        pg.kp
            .iter()
            .map(|v| format!("{v:.1}"))
            .collect::<Vec<_>>()
            .join(", "),
        pg.kv
            .iter()
            .map(|v| format!("{v:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    out
}

/// The table of FF, PID and passivity-based (§5.1–5.3) and the caption of the joint 1 error plot.
fn law_comparison_markdown(runs: &Seed000Runs) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "### FF, PID, passivity-based (§5.1–5.3)\n");
    let _ = writeln!(
        out,
        "| Law | RMSE joint 1 (°) | joint 2 | joint 3 | system (eq. 5.2) | max joint 1 (°) | max 2 | max 3 | paper RMSE 1/2/3 (°) |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|");
    let paper = [
        ("ff", "4.6 / 0.6 / 0.2"),
        ("pid", "0.3 / 0.3 / 0.3"),
        ("passivity", "0.026 / 0.001 / 0.001"),
    ];
    for run in &runs.compare {
        let r = run.result.rmse * DEG_PER_RAD;
        let m = run.result.max_error * DEG_PER_RAD;
        let ref_text = paper
            .iter()
            .find(|(s, _)| *s == run.scheme)
            .map_or("", |(_, t)| t);
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            run.scheme,
            f(r[0], 4),
            f(r[1], 4),
            f(r[2], 4),
            f(run.result.system_rmse * DEG_PER_RAD, 4),
            f(m[0], 4),
            f(m[1], 4),
            f(m[2], 4),
            ref_text
        );
    }
    let _ = writeln!(
        out,
        "\n![joint 1 error](seed000_joint1_error.png)\n\n*Fig. 8/10 analogue: joint 1 error of PID and \
         passivity-based. (FF alone drifts to {:.1}°, off this scale.)*\n",
        runs.ff.max_error[0] * DEG_PER_RAD
    );
    out
}

/// The two ILC tables (without and with the Q-filter) and the caption of the ILC plot.
fn ilc_markdown(runs: &Seed000Runs) -> String {
    let mut out = String::new();
    ilc_table(
        &mut out,
        "### Passivity-based + P-type ILC, Φ = 4.5 V/°, l = 10, no Q-filter (the paper's law, Table 5.3)",
        &runs.pure,
    );
    ilc_table(
        &mut out,
        "### The same with a zero-phase Q-filter (forward–backward first order, α = 0.3)",
        &runs.filtered,
    );
    let _ = writeln!(
        out,
        "![ILC system RMSE](seed000_ilc.png)\n\n*Fig. 13 analogue: the system RMSE against the iteration, \
         log scale. Without a Q-filter the error falls ~37× in 5 iterations, then the unfiltered law \
         slowly learns high frequencies (the lead over-compensates above the loop's bandwidth) and \
         creeps back up; the paper stops at 20 iterations with no sign of it.*\n"
    );
    out
}

/// The Φ × l sweep table (Fig. 12), the caption of its heat map and its best cell.
fn sweep_markdown(runs: &Seed000Runs) -> String {
    let (phis, leads) = (&runs.phis, &runs.leads);
    let mut out = String::new();
    let _ = writeln!(out, "### Φ × l sweep after 5 iterations (Fig. 12)\n");
    let _ = writeln!(
        out,
        "System RMSE (°) after 5 iterations of passivity + ILC, no Q-filter; the first iteration \
         (u = 0) is {}°. \"div\" marks a diverging run (RMSE above twice the best, or the error bound hit).\n",
        f(
            runs.pure
                .first()
                .map_or(f64::NAN, |i| i.result.system_rmse * DEG_PER_RAD),
            4
        )
    );
    let mut header = String::from("| l \\ Φ (V/°) |");
    let mut rule = String::from("|---|");
    for phi in phis {
        let _ = write!(header, " {phi} |");
        rule += "---|";
    }
    let _ = writeln!(out, "{header}\n{rule}");
    for lead in leads {
        let mut row = format!("| {lead} |");
        for phi in phis {
            let text = match sweep_cell(runs, *phi, *lead) {
                Some(c) if c.diverged => "div".to_string(),
                Some(c) => f(c.system_rmse * DEG_PER_RAD, 4),
                None => "—".into(),
            };
            let _ = write!(row, " {text} |");
        }
        let _ = writeln!(out, "{row}");
    }
    let best_text = best_sweep_cell(runs).map_or("—".into(), |b| {
        format!(
            "Φ = {} V/°, l = {} ({}°)",
            b.phi,
            b.lead,
            f(b.system_rmse * DEG_PER_RAD, 4)
        )
    });
    let _ = writeln!(
        out,
        "\n![sweep heat map](seed000_sweep.png)\n\n*The table as a heat map (log colour scale).* Best cell: \
         {best_text}; the paper's best is Φ = 4.5, l = 10.\n"
    );
    out
}

/// The sweep's cell at (`phi`, `lead`), if it was run.
fn sweep_cell(runs: &Seed000Runs, phi: f64, lead: usize) -> Option<SweepCell> {
    runs.sweep
        .iter()
        .find(|c| c.lead == lead && c.phi == phi)
        .copied()
}

/// The sweep's non-diverged cell of least system RMSE (the first such in row-major order).
fn best_sweep_cell(runs: &Seed000Runs) -> Option<SweepCell> {
    let mut best: Option<SweepCell> = None;
    for lead in &runs.leads {
        for phi in &runs.phis {
            if let Some(c) = sweep_cell(runs, *phi, *lead)
                && !c.diverged
                && best.is_none_or(|b| c.system_rmse < b.system_rmse)
            {
                best = Some(c);
            }
        }
    }
    best
}

/// The table of ILC with Φ = 12 V/°, past the bound Φ ≤ 7 (eq. 5.3).
fn phi_past_bound_markdown(runs: &Seed000Runs) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "### Φ = 12 V/°, past the bound Φ ≤ 7 (eq. 5.3)\n");
    let _ = writeln!(out, "| Iteration | system RMSE (°) | verdict |");
    let _ = writeln!(out, "|---|---|---|");
    for (i, it) in runs.wild.iter().enumerate() {
        let _ = writeln!(
            out,
            "| {} | {} | {:?} |",
            i + 1,
            f(it.result.system_rmse * DEG_PER_RAD, 4),
            it.convergence
        );
    }
    let _ = writeln!(out);
    out
}

/// The error of `joint` (0-based) of a palletizer run in degrees.
fn error_deg(r: &RunResult<3>, joint: usize) -> Vec<f64> {
    r.trace
        .as_ref()
        .map(|t| t.error(joint).iter().map(|v| v * DEG_PER_RAD).collect())
        .unwrap_or_default()
}

/// The system RMSE (°) of each ILC iteration.
fn system_rmse_deg(runs: &[IlcIteration]) -> Vec<f64> {
    runs.iter().map(|i| i.result.system_rmse * DEG_PER_RAD).collect()
}

/// The iteration numbers 1, 2, …, `n` as abscissae.
fn iteration_numbers(n: usize) -> Vec<f64> {
    (1..=n).map(|i| i as f64).collect()
}

/// The error of joint 1 (°) against time: PID red, passivity-based blue.
fn joint1_error_plot(runs: &Seed000Runs) -> LinePlot {
    let t = runs.ff.trace.as_ref().map(|t| t.time.clone()).unwrap_or_default();
    LinePlot::new()
        .title("Seed 000: joint 1 error, PID and passivity-based (Fig. 8/10)")
        .x_label("time (s)")
        .y_label("joint 1 error (°)")
        .include_zero(true)
        .series(Series::new("PID", t.to_vec(), error_deg(&runs.pid, 0)).color(RED))
        .series(Series::new("passivity-based", t.to_vec(), error_deg(&runs.passivity, 0)).color(BLUE))
}

/// The ILC's system RMSE against the iteration, log scale: no Q-filter red, Q-filter blue.
fn ilc_rmse_plot(runs: &Seed000Runs) -> LinePlot {
    LinePlot::new()
        .title("Seed 000: passivity + P-type ILC, Φ = 4.5 V/°, l = 10 (Fig. 13)")
        .x_label("iteration")
        .y_label("system RMSE (°)")
        .log_y(true)
        .series(
            Series::new(
                "no Q-filter",
                iteration_numbers(runs.pure.len()),
                system_rmse_deg(&runs.pure),
            )
            .color(RED),
        )
        .series(
            Series::new(
                "Q-filter α = 0.3",
                iteration_numbers(runs.filtered.len()),
                system_rmse_deg(&runs.filtered),
            )
            .color(BLUE),
        )
}

/// The heat map of the Φ × l sweep: system RMSE (°) on a log scale, diverged cells marked.
fn sweep_heat_map(runs: &Seed000Runs) -> HeatMap {
    let columns = runs.phis.iter().map(|p| format!("{p}")).collect();
    let rows = runs.leads.iter().map(|l| format!("{l}")).collect();
    let mut map = HeatMap::new(columns, rows)
        .title("Seed 000: Φ × l sweep, system RMSE after 5 iterations (Fig. 12)")
        .x_label("learning gain Φ (V/°)")
        .y_label("lead l (samples)")
        .colour_label("system RMSE (°)")
        .marked_label("diverged")
        .log_colour(true);
    for (row, lead) in runs.leads.iter().enumerate() {
        for (column, phi) in runs.phis.iter().enumerate() {
            let cell = match sweep_cell(runs, *phi, *lead) {
                Some(c) if c.diverged || !c.system_rmse.is_finite() => Cell::Marked,
                Some(c) => Cell::Value(c.system_rmse * DEG_PER_RAD),
                None => Cell::Empty,
            };
            // Inside the grid by construction.
            let _ = map.set(column, row, cell);
        }
    }
    map
}

/// Seed 000's plots, with the file names the markdown links to.
fn seed000_plots(runs: &Seed000Runs) -> Vec<Plot> {
    vec![
        Plot {
            file_name: "seed000_joint1_error.png",
            figure: Figure::Line(joint1_error_plot(runs)),
        },
        Plot {
            file_name: "seed000_ilc.png",
            figure: Figure::Line(ilc_rmse_plot(runs)),
        },
        Plot {
            file_name: "seed000_sweep.png",
            figure: Figure::Heat(sweep_heat_map(runs)),
        },
    ]
}

/// Seed 000's orderings: passivity < PID < FF, ILC lowers the RMSE ≥ 10×, ILC past its bound diverges.
fn seed000_checks(runs: &Seed000Runs) -> Vec<(String, Option<bool>, String)> {
    let (ff, pid, pas) = (&runs.ff, &runs.pid, &runs.passivity);
    let (pure, filtered, wild) = (&runs.pure, &runs.filtered, &runs.wild);
    let first = pure.first().map_or(f64::NAN, |i| i.result.system_rmse);
    let best_pure = pure
        .iter()
        .map(|i| i.result.system_rmse)
        .fold(f64::INFINITY, f64::min);
    let last_filtered = filtered.last().map_or(f64::NAN, |i| i.result.system_rmse);
    vec![
        (
            "000: passivity-based < PID < FF in system RMSE".to_string(),
            Some(pas.system_rmse < pid.system_rmse && pid.system_rmse < ff.system_rmse),
            format!(
                "passivity {}°, PID {}°, FF {}°",
                f(pas.system_rmse * DEG_PER_RAD, 4),
                f(pid.system_rmse * DEG_PER_RAD, 4),
                f(ff.system_rmse * DEG_PER_RAD, 3)
            ),
        ),
        (
            "000: passivity + ILC lowers the system RMSE ≥ 10× within 20 iterations".to_string(),
            Some(best_pure < first / 10.0),
            format!(
                "no Q-filter: best ×{:.1} (×{:.1} at iteration 20); Q-filter: ×{:.1} at iteration 20",
                first / best_pure,
                first / pure.last().map_or(f64::NAN, |i| i.result.system_rmse),
                first / last_filtered
            ),
        ),
        (
            "000: ILC with Φ past its bound diverges and is reported as diverging".to_string(),
            Some(wild.iter().any(|i| i.convergence == Convergence::Diverging)),
            format!(
                "Φ = 12 V/°: {} → {}° (reported {})",
                f(
                    wild.first()
                        .map_or(f64::NAN, |i| i.result.system_rmse * DEG_PER_RAD),
                    4
                ),
                f(
                    wild.last()
                        .map_or(f64::NAN, |i| i.result.system_rmse * DEG_PER_RAD),
                    2
                ),
                wild.last()
                    .map_or("nothing".to_string(), |i| format!("{:?}", i.convergence))
            ),
        ),
    ]
}

/// Seed 000 on the palletizer file: FF, PID, passivity, ILC and the Φ × l
/// sweep (2 × 3 cells when `quick`).
pub fn seed000(file: &ArmFile, quick: bool) -> Result<Section, ReportError> {
    let runs = seed000_runs(file, quick)?;
    let mut markdown = seed000_intro_markdown(&runs);
    markdown += &law_comparison_markdown(&runs);
    markdown += &ilc_markdown(&runs);
    markdown += &sweep_markdown(&runs);
    markdown += &phi_past_bound_markdown(&runs);
    Ok(section(markdown, seed000_plots(&runs), seed000_checks(&runs)))
}

// ---------------------------------------------------------------- seed 001

/// Seed 001's study and runs, which the markdown, plots and checks read.
struct Seed001Runs {
    /// The study, for the parameters the text quotes.
    study: DeltaStudy,
    /// Whether this is the reduced run (the orderings are then not checked).
    quick: bool,
    /// The PD gains on the joint side.
    pd_gains: PdGains<3>,
    /// The ILC's Λ (N·m/rad).
    lambda: f64,
    /// The ILC's Γ (N·m·s/rad).
    gamma: f64,
    /// The joint torque limit of the arm file (N·m), at which the laws saturate.
    torque_limit: f64,
    /// PD + FF and PD + ILC at the paper's gains, 48 iterations (12 when `quick`).
    iterations: Vec<Iteration>,
    /// The same with Λ, Γ sixty times the paper's, 6 iterations.
    wild: Vec<Iteration>,
}

/// Runs seed 001's experiments (48 iterations, 12 when `quick`, and the diverging run) on the Delta file.
fn seed001_runs(file: &ArmFile, quick: bool) -> Result<Seed001Runs, ReportError> {
    if !matches!(file.model, AnyArm::Delta(_)) {
        return Err(ReportError::WrongArm {
            path: file.path.clone(),
            need: "not a Delta",
        });
    }
    let d = DeltaStudy::new(file)?;
    let n = if quick { 12 } else { 48 };
    let iterations = d.compare(n, 1.0)?;
    let wild = d.compare(6, 60.0)?;
    let pd_gains = d.pd_gains()?;
    let (lambda, gamma) = d.learning_gains();
    let torque_limit = d.law(rtarm_core::control::SchemeKind::Pd)?.limits.max[0];
    Ok(Seed001Runs {
        study: d,
        quick,
        pd_gains,
        lambda,
        gamma,
        torque_limit,
        iterations,
        wild,
    })
}

/// Seed 001's heading and its paragraphs on the gains and on the plant.
fn seed001_intro_markdown(runs: &Seed001Runs) -> String {
    let d = &runs.study;
    let pd = &runs.pd_gains;
    let mut out = String::new();
    let _ = writeln!(out, "## Seed 001 — the Delta: PD + FF against PD + PD-type ILC\n");
    let _ = writeln!(
        out,
        "Arm: `{}`. The paper's gains K_p = 2.2, K_d = 0.0145, Λ = 0.074, Γ = 0.0015 only make a sensible \
         loop on the motor side (motor torque per motor radian behind the 12:1 belt): on the joint side \
         they are G² = {} times larger, K_p = {:.1} N·m/rad, K_d = {:.3} N·m·s/rad (damping ratio ≈ 0.8; \
         read on the joint side it would be ≈ 0.06), Λ = {:.2} N·m/rad, Γ = {:.3} N·m·s/rad. All four \
         scale alike, so Λ/K_p and Γ/K_d, which set the learning rate, are the paper's.\n",
        d.file.path.display(),
        d.gain_scale,
        pd.kp[0],
        pd.kv[0],
        runs.lambda,
        runs.gamma
    );
    let _ = writeln!(
        out,
        "Plant: the virtual-work model (eq. 1–3) plus the gear friction the model lacks — Coulomb {} N·m \
         with a Stribeck peak of {} N·m below {} rad/s, viscous {} N·m·s/rad, and {} of the transmitted \
         torque; a 2048-count motor encoder behind the belt, {} rad/s velocity noise, 1 ms, computed \
         within the sample. Reference: the semi-ellipse (0.20, 0, −0.43) m → (−0.20, 0, −0.43) m → back, \
         parabolic profile at 10 m/s² (0.88 s). Each iteration sees new sensor noise. RMSE per axis \
         (eq. 10) of the platform position from the forward kinematics of the true joints.\n",
        d.friction.coulomb,
        d.friction.stiction,
        d.friction.stribeck_velocity,
        d.friction.viscous,
        d.friction.load,
        d.sensor.velocity_noise
    );
    out
}

/// Table 2 (RMSE of PD + FF and PD + ILC at the paper's iterations) and the caption of the RMSE plot.
fn table_2_markdown(runs: &Seed001Runs) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "### Table 2\n");
    let _ = writeln!(
        out,
        "| Iteration | PD+FF x (mm) | PD+FF z (mm) | PD+ILC x (mm) | PD+ILC z (mm) | paper FF x / z | paper ILC x / z |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    let paper = [
        (1, "0.49 / 0.43", "0.81 / 0.58"),
        (10, "0.48 / 0.42", "0.48 / 0.41"),
        (30, "0.47 / 0.42", "0.39 / 0.29"),
        (40, "0.48 / 0.43", "0.37 / 0.30"),
        (48, "0.47 / 0.42", "0.38 / 0.31"),
    ];
    for (i, pf, pl) in paper {
        let Some(it) = runs.iterations.get(i - 1) else {
            continue;
        };
        let _ = writeln!(
            out,
            "| {i} | {} | {} | {} | {} | {pf} | {pl} |",
            f(it.feedforward.rmse_xyz.x * 1e3, 3),
            f(it.feedforward.rmse_xyz.z * 1e3, 3),
            f(it.learning.rmse_xyz.x * 1e3, 3),
            f(it.learning.rmse_xyz.z * 1e3, 3)
        );
    }
    let _ = writeln!(
        out,
        "\n![RMSE against iteration](seed001_rmse.png)\n\n*Fig. 18 analogue: RMSE of x and z against the \
         iteration.*\n"
    );
    out
}

/// The table of PD + ILC with Λ, Γ sixty times the paper's, past the bound.
fn learning_gains_past_bound_markdown(runs: &Seed001Runs) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "### Λ, Γ sixty times the paper's (Λ ≈ 2 K_p, past the bound)\n\n\
         The laws saturate at the arm file's joint torque limit ({:.1} N·m; the paper's path needs at most \
         1.4 N·m). Only this diverging run reaches it, from its third iteration: since the laws come from \
         the setup stage (issue 8) its numbers differ from the earlier, unlimited run; no other number \
         changed.\n",
        runs.torque_limit
    );
    let _ = writeln!(out, "| Iteration | PD+ILC x (mm) | z (mm) | verdict |");
    let _ = writeln!(out, "|---|---|---|---|");
    for (i, it) in runs.wild.iter().enumerate() {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:?} |",
            i + 1,
            f(it.learning.rmse_xyz.x * 1e3, 3),
            f(it.learning.rmse_xyz.z * 1e3, 3),
            it.convergence
        );
    }
    let _ = writeln!(out);
    out
}

/// One RMSE (mm), picked by `pick` (in m), per iteration of the paper-gain run.
fn rmse_mm(runs: &Seed001Runs, pick: fn(&Iteration) -> f64) -> Vec<f64> {
    runs.iterations.iter().map(|i| pick(i) * 1e3).collect()
}

/// The RMSE (mm) against the iteration: PD + FF x red, z orange; PD + ILC x blue, z purple.
fn rmse_plot(runs: &Seed001Runs) -> LinePlot {
    let iters = iteration_numbers(runs.iterations.len());
    let series =
        |name: &str, pick: fn(&Iteration) -> f64| Series::new(name, iters.to_vec(), rmse_mm(runs, pick));
    LinePlot::new()
        .title("Seed 001: Delta, RMSE against the iteration (Fig. 18)")
        .x_label("iteration")
        .y_label("RMSE of the platform position (mm)")
        .include_zero(true)
        .series(series("PD+FF x", |i| i.feedforward.rmse_xyz.x).color(RED))
        .series(series("PD+FF z", |i| i.feedforward.rmse_xyz.z).color(ORANGE))
        .series(series("PD+ILC x", |i| i.learning.rmse_xyz.x).color(BLUE))
        .series(series("PD+ILC z", |i| i.learning.rmse_xyz.z).color(PURPLE))
}

/// Seed 001's plot, with the file name the markdown links to.
fn seed001_plots(runs: &Seed001Runs) -> Vec<Plot> {
    vec![Plot {
        file_name: "seed001_rmse.png",
        figure: Figure::Line(rmse_plot(runs)),
    }]
}

/// Seed 001's orderings: ILC starts worse, overtakes and ends lower (x, z), and diverges past its bound.
fn seed001_checks(runs: &Seed001Runs) -> Vec<(String, Option<bool>, String)> {
    let ffx = rmse_mm(runs, |i| i.feedforward.rmse_xyz.x);
    let ffz = rmse_mm(runs, |i| i.feedforward.rmse_xyz.z);
    let lx = rmse_mm(runs, |i| i.learning.rmse_xyz.x);
    let lz = rmse_mm(runs, |i| i.learning.rmse_xyz.z);
    let mut checks = Vec::new();
    for (name, ff, l) in [("x", &ffx, &lx), ("z", &ffz, &lz)] {
        let starts_worse = l.first() > ff.first();
        let over = l.iter().zip(ff.iter()).position(|(a, b)| a < b);
        let ends = l.last().zip(ff.last()).map(|(a, b)| *a < 0.85 * b);
        let ok = if runs.quick {
            None
        } else {
            Some(starts_worse && over.is_some_and(|o| o < 15) && ends == Some(true))
        };
        checks.push((
            format!("001: PD + ILC starts worse than PD + FF, overtakes within 15 iterations, ends ≥ 15 % lower ({name})"),
            ok,
            format!(
                "iteration 1: ILC {} vs FF {} mm; ILC ahead from iteration {}; iteration {}: ILC {} vs FF {} mm",
                f(l[0], 3),
                f(ff[0], 3),
                over.map_or("—".into(), |o| (o + 1).to_string()),
                l.len(),
                f(*l.last().unwrap_or(&f64::NAN), 3),
                f(*ff.last().unwrap_or(&f64::NAN), 3)
            ),
        ));
    }
    checks.push((
        "001: PD-type ILC past its bound is reported as diverging".to_string(),
        Some(runs.wild.iter().any(|i| i.convergence == Convergence::Diverging)),
        format!(
            "verdicts {:?}",
            runs.wild.iter().map(|i| i.convergence).collect::<Vec<_>>()
        ),
    ));
    checks
}

/// Seed 001 on the Delta file: PD + FF against PD + ILC over 48
/// iterations (12 when `quick`, and the orderings are then not checked).
pub fn seed001(file: &ArmFile, quick: bool) -> Result<Section, ReportError> {
    let runs = seed001_runs(file, quick)?;
    let mut markdown = seed001_intro_markdown(&runs);
    markdown += &table_2_markdown(&runs);
    markdown += &learning_gains_past_bound_markdown(&runs);
    Ok(section(markdown, seed001_plots(&runs), seed001_checks(&runs)))
}
