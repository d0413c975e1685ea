//! `rtarm simulate` on an arm file: the trajectory SPEC, the gains (from
//! the file or the model), the ILC law, and the iterations, returning a
//! plain [`Simulation`] (its [`SimulationReport`] serialises to the JSON
//! of `rtarm simulate --json`).
//!
//! The controller's model of a serial arm is the customized (generated)
//! dynamics when its structure has generated code, else the generic RNEA
//! ([`Selected`]); with `mismatch` it is the arm with every link's mass
//! and inertia scaled, which keeps the structure, so the same code serves.
//! The plant keeps the file's [`ArmModel`]. [`SimulationReport::dynamics`]
//! says which implementation served.

use std::fmt;

use rtarm_config::{AnyArm, ArmFile};
use rtarm_core::actuator::DcMotor;
use rtarm_core::control::TorqueLimits;
use rtarm_core::customized::{self, Selected};
use rtarm_core::delta::{DeltaModel, DeltaParameterError};
use rtarm_core::dynamics::{Dynamics, DynamicsError};
use rtarm_core::ilc::{IlcError, QFilter};
use rtarm_core::linalg::{JointVector, Vec3};
use rtarm_core::model::ArmModel;
use rtarm_core::trajectory::{
    CartesianTrajectory, Quintic, SemiEllipseCycle, Trajectory, TrajectoryError, khosla_t1, khosla_t2,
};
use serde::Serialize;

use super::seed000::s_curve_in;
use super::seed001::{Delta, DeltaIk};
use super::simulate::{
    Gains, IlcPersistence, IlcSpec, IterationOutcome, SCHEMES, SimulateError, acceleration_units, back_emf,
    build_scheme, default_gains, default_omega, has_feedforward, serial_plant, simulate, torque_per_volt,
};
use super::{Failure, RunOptions, Sampled};
use crate::{Plant, mismatch};

/// The valid trajectory names, for messages.
pub const TRAJECTORIES: &str = "t1, t2, scurve, quintic, semi-ellipse";

/// What is wrong with a simulation request.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SpecError {
    /// `--scheme` is not one of [`SCHEMES`].
    UnknownScheme(String),
    /// The trajectory name is not one of [`TRAJECTORIES`].
    UnknownTrajectory(String),
    /// `--ilc` is neither p-type nor pd-type.
    UnknownIlc(String),
    /// A duration that is not a positive number of seconds.
    BadDuration {
        /// Where it was given.
        flag: &'static str,
        /// The text.
        text: String,
    },
    /// An entry of a list is not a finite number.
    BadNumber {
        /// The flag, without dashes.
        flag: &'static str,
        /// Entry number, from 1.
        entry: usize,
        /// The entry.
        text: String,
    },
    /// A list has the wrong number of values.
    JointCount {
        /// The flag, without dashes.
        flag: &'static str,
        /// Values given.
        given: usize,
        /// Joints of the arm.
        expected: usize,
        /// The arm's name.
        arm: String,
    },
    /// `t1:AMP` / `t2:AMP` with AMP not a number.
    BadAmplitude {
        /// Trajectory name.
        name: String,
        /// The text.
        text: String,
    },
    /// `scurve` / `quintic` without the move.
    MissingMove {
        /// Trajectory name.
        name: String,
        /// Joints of the arm.
        joints: usize,
    },
    /// The semi-ellipse on a serial arm.
    SemiEllipseOnSerial {
        /// The arm's name.
        arm: String,
    },
    /// `--iterations 0`.
    NoIterations,
    /// `--mismatch` not above -1.
    BadMismatch,
    /// `--settle` negative.
    BadSettle,
    /// The Q-filter pole is outside [0, 1).
    BadFilter(f64),
    /// ILC gains or lead without `--ilc`.
    IlcOptionsWithoutIlc,
    /// The ILC memory file cannot be used or written.
    Store(crate::ilc_store::StoreError),
    /// `--ilc-lead` with the pd-type law.
    LeadWithPdType,
    /// The trajectory could not be built.
    Trajectory(TrajectoryError),
    /// The Delta's home above the centre is out of reach.
    Unreachable(DynamicsError),
    /// The mismatched Delta model is invalid.
    Mismatch(DeltaParameterError),
    /// The ILC memory or law could not be set up.
    Ilc(IlcError),
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SpecError::UnknownScheme(s) => write!(f, "unknown scheme {s:?}; valid: {}", SCHEMES.join(", ")),
            SpecError::UnknownTrajectory(s) => {
                write!(f, "unknown trajectory {s:?}; valid: {TRAJECTORIES} (see --help)")
            }
            SpecError::UnknownIlc(s) => write!(f, "unknown --ilc {s:?}; valid: p-type, pd-type"),
            SpecError::BadDuration { flag, text } => {
                write!(
                    f,
                    "{flag}: {text:?} is not a positive duration (e.g. 1ms, 0.002, 2s)"
                )
            }
            SpecError::BadNumber { flag, entry, text } => {
                write!(f, "--{flag}: entry {entry} is {text:?}, not a finite number")
            }
            SpecError::JointCount {
                flag,
                given,
                expected,
                arm,
            } => write!(f, "--{flag} has {given} values, {arm} has {expected} joints"),
            SpecError::BadAmplitude { name, text } => {
                write!(f, "--trajectory {name}: amplitude {text:?} is not a number")
            }
            SpecError::MissingMove { name, joints } => write!(
                f,
                "--trajectory {name}: give the move, e.g. {name}:{}@2s",
                vec!["0.5"; *joints].join(",")
            ),
            SpecError::SemiEllipseOnSerial { arm } => write!(
                f,
                "semi-ellipse is the Delta's task-space path (seed 001); {arm} is a serial arm. \
                 Use t1, t2, scurve or quintic."
            ),
            SpecError::NoIterations => f.write_str("--iterations must be at least 1"),
            SpecError::BadMismatch => f.write_str("--mismatch must be a number above -1 (e.g. 0.2 or -0.2)"),
            SpecError::BadSettle => f.write_str("--settle must be ≥ 0 s"),
            SpecError::BadFilter(a) => write!(f, "--ilc-filter {a}: the pole must be in [0, 1)"),
            SpecError::Store(e) => write!(f, "--ilc-memory {e}"),
            SpecError::IlcOptionsWithoutIlc => f.write_str(
                "--ilc-gain/--ilc-gain-d/--ilc-lead/--ilc-memory need --ilc p-type or --ilc pd-type",
            ),
            SpecError::LeadWithPdType => f.write_str("--ilc-lead belongs to --ilc p-type"),
            SpecError::Trajectory(e) => write!(f, "--trajectory: {e}"),
            SpecError::Unreachable(e) => write!(f, "the Delta cannot reach (0, 0, -0.43) m: {e}"),
            SpecError::Mismatch(e) => write!(f, "--mismatch: {e}"),
            SpecError::Ilc(e) => write!(f, "ILC: {e}"),
        }
    }
}

impl std::error::Error for SpecError {}

/// A simulation request, as the command line gives it.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// Scheme name (one of [`SCHEMES`]).
    pub scheme: String,
    /// Trajectory SPEC (see [`TrajectorySpec::parse`]).
    pub trajectory: String,
    /// Iterations of the trajectory.
    pub iterations: usize,
    /// Control period (s), e.g. from [`parse_seconds`].
    pub period: f64,
    /// Relative error of the controller's link masses and inertias.
    pub mismatch: f64,
    /// Home joint positions, comma-separated; `None` for the default.
    pub home: Option<String>,
    /// Hold at the end (s).
    pub settle: f64,
    /// `p-type` or `pd-type`.
    pub ilc: Option<String>,
    /// Φ or Λ: one value or one per joint, comma-separated.
    pub ilc_gain: Option<String>,
    /// Γ: one value or one per joint.
    pub ilc_gain_d: Option<String>,
    /// Phase lead l (samples).
    pub ilc_lead: Option<usize>,
    /// Q-filter pole α.
    pub ilc_filter: Option<f64>,
    /// Sensor noise seed.
    pub seed: u64,
    /// Keep every sample (for a CSV).
    pub record: bool,
    /// ILC memory file: restored before the run when it exists, saved after.
    pub ilc_memory: Option<std::path::PathBuf>,
}

impl Request {
    /// Checks what does not need the arm.
    pub fn validate(&self) -> Result<(), SpecError> {
        if !SCHEMES.contains(&self.scheme.as_str()) {
            return Err(SpecError::UnknownScheme(self.scheme.clone()));
        }
        if self.iterations == 0 {
            return Err(SpecError::NoIterations);
        }
        if !self.mismatch.is_finite() || self.mismatch <= -1.0 {
            return Err(SpecError::BadMismatch);
        }
        if !self.settle.is_finite() || self.settle < 0.0 {
            return Err(SpecError::BadSettle);
        }
        Ok(())
    }
}

/// Seconds from "1ms", "2 ms", "0.5s", "0.002", "10us".
pub fn parse_seconds(flag: &'static str, text: &str) -> Result<f64, SpecError> {
    let t = text.trim();
    let (number, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("us") {
        (n, 1e-6)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    match number.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v * scale),
        _ => Err(SpecError::BadDuration {
            flag,
            text: text.to_string(),
        }),
    }
}

/// A comma-separated list of `expected` finite numbers given to `--flag`.
pub fn parse_list(flag: &'static str, text: &str, expected: usize, arm: &str) -> Result<Vec<f64>, SpecError> {
    let values: Vec<f64> = text
        .split(',')
        .enumerate()
        .map(|(i, s)| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| SpecError::BadNumber {
                    flag,
                    entry: i + 1,
                    text: s.to_string(),
                })
        })
        .collect::<Result<_, _>>()?;
    if values.len() != expected {
        return Err(SpecError::JointCount {
            flag,
            given: values.len(),
            expected,
            arm: arm.to_string(),
        });
    }
    Ok(values)
}

/// A parsed trajectory SPEC (joint moves relative to the home).
#[derive(Clone, Debug, PartialEq)]
pub enum TrajectorySpec {
    /// Khosla's T1: joint 2 out by `amplitude` and back in `duration`.
    T1 {
        /// rad.
        amplitude: f64,
        /// s.
        duration: f64,
    },
    /// Khosla's T2: joints 1 and 2 in opposite directions and back.
    T2 {
        /// rad.
        amplitude: f64,
        /// s.
        duration: f64,
    },
    /// Jerk-limited S-curve by `delta`.
    SCurve {
        /// Per joint.
        delta: Vec<f64>,
        /// s.
        duration: f64,
    },
    /// Rest-to-rest quintic by `delta`.
    Quintic {
        /// Per joint.
        delta: Vec<f64>,
        /// s.
        duration: f64,
    },
    /// Seed 001's Delta path.
    SemiEllipse,
}

impl TrajectorySpec {
    /// Parses `t1[:AMP[@DUR]]`, `t2[:AMP[@DUR]]`, `scurve:D1,..,Dn[@DUR]`,
    /// `quintic:D1,..,Dn[@DUR]` or `semi-ellipse` for an arm of `joints`
    /// joints named `arm`.
    pub fn parse(text: &str, joints: usize, arm: &str) -> Result<Self, SpecError> {
        let (name, rest) = text.split_once(':').unwrap_or((text, ""));
        let (body, duration) = match rest.split_once('@') {
            Some((b, d)) => (b, Some(parse_seconds("--trajectory duration", d)?)),
            None => (rest, None),
        };
        let amplitude = || -> Result<f64, SpecError> {
            if body.is_empty() {
                return Ok(1.0);
            }
            body.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| SpecError::BadAmplitude {
                    name: name.to_string(),
                    text: body.to_string(),
                })
        };
        let delta = || -> Result<Vec<f64>, SpecError> {
            if body.is_empty() {
                return Err(SpecError::MissingMove {
                    name: name.to_string(),
                    joints,
                });
            }
            parse_list("trajectory", body, joints, arm)
        };
        Ok(match name.trim() {
            "t1" => TrajectorySpec::T1 {
                amplitude: amplitude()?,
                duration: duration.unwrap_or(3.75),
            },
            "t2" => TrajectorySpec::T2 {
                amplitude: amplitude()?,
                duration: duration.unwrap_or(3.75),
            },
            "scurve" => TrajectorySpec::SCurve {
                delta: delta()?,
                duration: duration.unwrap_or(2.0),
            },
            "quintic" => TrajectorySpec::Quintic {
                delta: delta()?,
                duration: duration.unwrap_or(2.0),
            },
            "semi-ellipse" => TrajectorySpec::SemiEllipse,
            other => return Err(SpecError::UnknownTrajectory(other.to_string())),
        })
    }
}

/// Where the gains came from and what they are.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GainsReport {
    /// The arm file's section, or how they were derived.
    pub source: String,
    /// Units of `kp`, `ki`, `kd`.
    pub units: &'static str,
    /// K_p per joint.
    pub kp: Vec<f64>,
    /// K_i per joint.
    pub ki: Vec<f64>,
    /// K_d per joint.
    pub kd: Vec<f64>,
}

/// The ILC law on top.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IlcReport {
    /// Law and its equation.
    pub law: String,
    /// Φ or Λ per joint.
    pub gain: Vec<f64>,
    /// Γ per joint (pd-type), else empty.
    pub gain_d: Vec<f64>,
    /// Phase lead (p-type), else 0.
    pub lead: usize,
    /// Q-filter pole.
    pub filter: Option<f64>,
}

/// One iteration's errors.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IterationReport {
    /// RMSE per joint.
    pub rmse: Vec<f64>,
    /// Sum of the joints' RMSE (seed 000 eq. 5.2).
    pub rmse_system: f64,
    /// Maximum error per joint.
    pub max_error: Vec<f64>,
    /// Maximum velocity error per joint.
    pub max_velocity_error: Vec<f64>,
    /// Control cycles run.
    pub samples: usize,
    /// Cycles with a saturated torque.
    pub saturated_cycles: usize,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
    /// The ILC memory's verdict, lower case.
    pub convergence: Option<String>,
}

/// What `rtarm simulate` reports (the JSON object of `--json`, in this
/// field order).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimulationReport {
    /// Arm name.
    pub arm: String,
    /// Arm file.
    pub file: String,
    /// Scheme name.
    pub scheme: String,
    /// The implementation of the controller's model ("generic", or the
    /// customized code's name).
    pub dynamics: &'static str,
    /// The trajectory SPEC.
    pub trajectory: String,
    /// Trajectory duration (s).
    pub duration: f64,
    /// Control period (s).
    pub period: f64,
    /// Model mismatch.
    pub mismatch: f64,
    /// Joint names.
    pub joints: Vec<String>,
    /// The gains.
    pub gains: GainsReport,
    /// The ILC law, if any.
    pub ilc: Option<IlcReport>,
    /// One entry per iteration run.
    pub iterations: Vec<IterationReport>,
}

/// Every sample of one iteration, per joint as plain vectors.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SampleRows {
    /// Time of each sample (s).
    pub time: Vec<f64>,
    /// q_d per sample.
    pub desired: Vec<Vec<f64>>,
    /// True q per sample.
    pub actual: Vec<Vec<f64>>,
    /// Applied torque per sample.
    pub torque: Vec<Vec<f64>>,
}

/// The report and, with [`Request::record`], every sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    /// Summary.
    pub report: SimulationReport,
    /// Joints of the arm.
    pub joints: usize,
    /// Per iteration, when recorded.
    pub samples: Vec<SampleRows>,
}

/// Runs `request` on `file`'s arm; `progress(done)` after each iteration.
pub fn simulate_file(
    file: &ArmFile,
    request: &Request,
    progress: &mut dyn FnMut(usize),
) -> Result<Simulation, SpecError> {
    request.validate()?;
    let common = Common {
        request,
        file,
        progress,
    };
    match &file.model {
        AnyArm::Serial1(m) => run_serial(common, m, customized::select1),
        AnyArm::Serial2(m) => run_serial(common, m, customized::select2),
        AnyArm::Serial3(m) => run_serial(common, m, customized::select3),
        AnyArm::Serial4(m) => run_serial(common, m, customized::select4),
        AnyArm::Serial5(m) => run_serial(common, m, customized::select5),
        AnyArm::Serial6(m) => run_serial(common, m, customized::select6),
        AnyArm::Serial7(m) => run_serial(common, m, customized::select7),
        AnyArm::Delta(m) => run_delta(common, m),
    }
}

/// Everything about the run that does not depend on N.
struct Common<'a> {
    request: &'a Request,
    file: &'a ArmFile,
    progress: &'a mut dyn FnMut(usize),
}

/// Per-joint values from a one-or-N list.
fn per_joint<const N: usize>(flag: &'static str, text: &str, arm: &str) -> Result<JointVector<N>, SpecError> {
    let n = if text.contains(',') { N } else { 1 };
    let v = parse_list(flag, text, n, arm)?;
    Ok(JointVector::<N>::from_fn(|i, _| if n == 1 { v[0] } else { v[i] }))
}

struct Prepared<const N: usize> {
    gains: Gains<N>,
    report: GainsReport,
    /// K_p, K_d as torque gains (for the ILC defaults).
    torque_kp: JointVector<N>,
    torque_kd: JointVector<N>,
    omega: f64,
}

const TORQUE_UNITS: &str = "N*m/rad, N*m/(rad*s), N*m*s/rad";
const ACCELERATION_UNITS: &str = "1/s^2, 1/s";

/// Gains from the file or the model. `file_scale` converts the file's
/// torque-unit gains to joint torque (k_t/R for voltage drives, G² for the
/// Delta, 1 otherwise).
fn prepare_gains<const N: usize, M: Dynamics<N>>(
    common: &Common,
    model: &M,
    home: &JointVector<N>,
    extra_inertia: &JointVector<N>,
    file_scale: &JointVector<N>,
    file_units: &'static str,
) -> Prepared<N> {
    let scheme = common.request.scheme.as_str();
    let omega = default_omega(common.request.period);
    let accel = acceleration_units(scheme);
    let derived = default_gains(scheme, model, home, extra_inertia, omega);
    let m = model.mass_matrix(home);
    let inertia = JointVector::<N>::from_fn(|i, _| m[(i, i)] + extra_inertia[i]);
    let from_file = common.file.gains.get(scheme).filter(|_| scheme != "ff");
    let units = if accel { ACCELERATION_UNITS } else { TORQUE_UNITS };
    let (gains, source, units) = match from_file {
        Some(g) => {
            let pick = |v: &Option<Vec<f64>>, default: &JointVector<N>, scale: bool| {
                v.as_ref().map_or(*default, |v| {
                    JointVector::<N>::from_fn(|i, _| v[i] * if scale && !accel { file_scale[i] } else { 1.0 })
                })
            };
            let gains = Gains {
                kp: pick(&g.kp, &derived.kp, true),
                ki: pick(&g.ki, &JointVector::zeros(), true),
                kd: pick(&g.kd, &derived.kd, true),
            };
            (
                gains,
                format!(
                    "[gains.{scheme}] in {} ({file_units})",
                    common.file.path.display()
                ),
                units,
            )
        }
        None if scheme == "ff" => (derived, "none (feedforward only)".to_string(), "-"),
        None => (
            derived,
            format!("derived from the model: critically damped at omega = {omega:.1} rad/s about M(home)"),
            units,
        ),
    };
    let (torque_kp, torque_kd) = if accel {
        (gains.kp.component_mul(&inertia), gains.kd.component_mul(&inertia))
    } else if scheme == "ff" {
        (inertia * (omega * omega), inertia * (2.0 * omega))
    } else {
        (gains.kp, gains.kd)
    };
    let report = GainsReport {
        source,
        units,
        kp: gains.kp.as_slice().to_vec(),
        ki: gains.ki.as_slice().to_vec(),
        kd: gains.kd.as_slice().to_vec(),
    };
    Prepared {
        gains,
        report,
        torque_kp,
        torque_kd,
        omega,
    }
}

/// The ILC law, its Q-filter, and what to report about them.
type PreparedIlc<const N: usize> = ((IlcSpec<N>, QFilter), IlcReport);

fn prepare_ilc<const N: usize>(
    common: &Common,
    prepared: &Prepared<N>,
) -> Result<Option<PreparedIlc<N>>, SpecError> {
    let r = common.request;
    let arm = &common.file.name;
    let filter = match r.ilc_filter {
        None => QFilter::None,
        Some(a) if (0.0..1.0).contains(&a) => QFilter::ForwardBackward { alpha: a },
        Some(a) => return Err(SpecError::BadFilter(a)),
    };
    let Some(kind) = r.ilc.as_deref() else {
        if r.ilc_gain.is_some() || r.ilc_gain_d.is_some() || r.ilc_lead.is_some() || r.ilc_memory.is_some() {
            return Err(SpecError::IlcOptionsWithoutIlc);
        }
        return Ok(None);
    };
    let gain = |text: &Option<String>, default: JointVector<N>, flag: &'static str| match text {
        Some(t) => per_joint::<N>(flag, t, arm),
        None => Ok(default),
    };
    let (spec, report) = match kind {
        "p-type" => {
            let g = gain(&r.ilc_gain, prepared.torque_kp, "ilc-gain")?;
            let lead = r
                .ilc_lead
                .unwrap_or_else(|| (2.0 / (prepared.omega * r.period)).round() as usize);
            (
                IlcSpec::PType { gain: g, lead },
                IlcReport {
                    law: "p-type (seed 000 eq. 4.8)".into(),
                    gain: g.as_slice().to_vec(),
                    gain_d: Vec::new(),
                    lead,
                    filter: r.ilc_filter,
                },
            )
        }
        "pd-type" => {
            if r.ilc_lead.is_some() {
                return Err(SpecError::LeadWithPdType);
            }
            let l = gain(&r.ilc_gain, prepared.torque_kp * 0.034, "ilc-gain")?;
            let g = gain(&r.ilc_gain_d, prepared.torque_kd * 0.1, "ilc-gain-d")?;
            (
                IlcSpec::PdType { lambda: l, gamma: g },
                IlcReport {
                    law: "pd-type (seed 001 eq. 6)".into(),
                    gain: l.as_slice().to_vec(),
                    gain_d: g.as_slice().to_vec(),
                    lead: 0,
                    filter: r.ilc_filter,
                },
            )
        }
        other => return Err(SpecError::UnknownIlc(other.to_string())),
    };
    Ok(Some(((spec, filter), report)))
}

fn failure_name(f: &Failure) -> String {
    match f {
        Failure::Plant(e) => format!("plant: {e}"),
        Failure::ErrorBound => "error bound exceeded (diverging)".into(),
    }
}

fn iteration_reports<const N: usize>(outcomes: &[IterationOutcome<N>]) -> Vec<IterationReport> {
    outcomes
        .iter()
        .map(|o| IterationReport {
            rmse: o.result.rmse.as_slice().to_vec(),
            rmse_system: o.result.system_rmse,
            max_error: o.result.max_error.as_slice().to_vec(),
            max_velocity_error: o.result.max_velocity_error.as_slice().to_vec(),
            samples: o.result.samples,
            saturated_cycles: o.result.saturated_cycles,
            failure: o.result.failure.as_ref().map(failure_name),
            convergence: o.convergence.map(|c| format!("{c:?}").to_lowercase()),
        })
        .collect()
}

fn sample_rows<const N: usize>(outcomes: &[IterationOutcome<N>]) -> Vec<SampleRows> {
    let rows = |v: &[JointVector<N>]| v.iter().map(|x| x.as_slice().to_vec()).collect();
    outcomes
        .iter()
        .filter_map(|o| o.result.trace.as_ref())
        .map(|t| SampleRows {
            time: t.time.clone(),
            desired: rows(&t.desired),
            actual: rows(&t.actual),
            torque: rows(&t.torque),
        })
        .collect()
}

/// Runs the prepared law and fills the report.
#[allow(clippy::too_many_arguments)]
fn execute<const N: usize, M: Dynamics<N>, D: Dynamics<N>, T: Trajectory<N>>(
    common: Common,
    model: &M,
    plant: &mut Plant<N, D>,
    trajectory: &T,
    home: &JointVector<N>,
    limits: TorqueLimits<N>,
    prepared: Prepared<N>,
    drive: (JointVector<N>, bool),
) -> Result<Simulation, SpecError> {
    let r = common.request;
    let law = build_scheme(&r.scheme, &prepared.gains, model, home, limits)
        .ok_or_else(|| SpecError::UnknownScheme(r.scheme.clone()))?;
    let ilc = prepare_ilc(&common, &prepared)?;
    let options = RunOptions {
        period: r.period,
        settle: r.settle,
        record: r.record,
        error_bound: 1.0,
    };
    let (ilc_spec, ilc_report) = match ilc {
        Some((s, rep)) => (Some(s), Some(rep)),
        None => (None, None),
    };
    let progress = common.progress;
    let owner = format!(
        "{} {} {} {}s",
        common.file.path.display(),
        r.scheme,
        r.trajectory,
        r.period
    );
    let persistence = r.ilc_memory.as_deref().map(|path| IlcPersistence {
        path,
        trajectory: &owner,
    });
    let outcomes = simulate(
        law,
        drive,
        ilc_spec,
        persistence,
        model,
        plant,
        trajectory,
        &options,
        r.iterations,
        r.seed,
        |j| progress(j + 1),
    )
    .map_err(|e| match e {
        SimulateError::Ilc(e) => SpecError::Ilc(e),
        SimulateError::Store(e) => SpecError::Store(e),
    })?;
    let report = SimulationReport {
        arm: common.file.name.clone(),
        file: common.file.path.display().to_string(),
        scheme: r.scheme.clone(),
        dynamics: model.implementation().name(),
        trajectory: r.trajectory.clone(),
        duration: trajectory.duration(),
        period: r.period,
        mismatch: r.mismatch,
        joints: common.file.joint_names.clone(),
        gains: prepared.report,
        ilc: ilc_report,
        iterations: iteration_reports(&outcomes),
    };
    Ok(Simulation {
        report,
        joints: N,
        samples: sample_rows(&outcomes),
    })
}

fn home_of<const N: usize>(common: &Common, default: JointVector<N>) -> Result<JointVector<N>, SpecError> {
    match &common.request.home {
        Some(text) => Ok(JointVector::<N>::from_column_slice(&parse_list(
            "home",
            text,
            N,
            &common.file.name,
        )?)),
        None => Ok(default),
    }
}

/// The joint-space trajectory, sampled at the control period (one type
/// for all of them).
fn joint_trajectory<const N: usize>(
    spec: &TrajectorySpec,
    home: &JointVector<N>,
    period: f64,
) -> Result<Sampled<N>, SpecError> {
    let bad = SpecError::Trajectory;
    Ok(match spec {
        TrajectorySpec::T1 { amplitude, duration } => {
            Sampled::new(&khosla_t1(*home, *amplitude, *duration).map_err(bad)?, period)
        }
        TrajectorySpec::T2 { amplitude, duration } => {
            Sampled::new(&khosla_t2(*home, *amplitude, *duration).map_err(bad)?, period)
        }
        TrajectorySpec::SCurve { delta, duration } => {
            let end = home + JointVector::<N>::from_column_slice(delta);
            Sampled::new(&s_curve_in(*home, end, *duration), period)
        }
        TrajectorySpec::Quintic { delta, duration } => {
            let end = home + JointVector::<N>::from_column_slice(delta);
            Sampled::new(&Quintic::new(*home, end, *duration).map_err(bad)?, period)
        }
        TrajectorySpec::SemiEllipse => return Err(SpecError::SemiEllipseOnSerial { arm: String::new() }),
    })
}

fn run_serial<const N: usize, C: Dynamics<N>>(
    common: Common,
    arm: &ArmModel<N>,
    select: fn(&ArmModel<N>) -> Option<C>,
) -> Result<Simulation, SpecError> {
    let r = common.request;
    let spec = TrajectorySpec::parse(&r.trajectory, N, &common.file.name)?;
    if spec == TrajectorySpec::SemiEllipse {
        return Err(SpecError::SemiEllipseOnSerial {
            arm: common.file.name.clone(),
        });
    }
    let default_home = JointVector::<N>::from_fn(|i, _| {
        let [lo, hi] = arm.actuators[i].position;
        if lo.is_finite() && hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            0.0
        }
    });
    let home = home_of(&common, default_home)?;
    let motors: Option<[DcMotor; N]> = if common.file.motors.iter().all(Option::is_some) {
        let list: Vec<DcMotor> = common
            .file
            .motors
            .iter()
            .zip(arm.actuators.iter())
            .filter_map(|(m, a)| m.map(|m| m.dc_motor(a.gear_ratio)))
            .collect();
        list.try_into().ok()
    } else {
        None
    };
    // The controller's model: the (mismatched) arm, served by generated
    // code when its structure has some (scaling masses keeps it).
    let scaled = mismatch::scale_link_mass(arm, 1.0 + r.mismatch);
    let controller = Selected::new(&scaled, select(&scaled));
    let mut plant = serial_plant(arm, motors.as_ref(), r.seed);
    let trajectory = joint_trajectory(&spec, &home, r.period)?;
    let (extra, scale, units, drive) = match &motors {
        Some(m) => {
            let g2 = |i: usize| m[i].gear_ratio * m[i].gear_ratio;
            (
                JointVector::<N>::from_fn(|i, _| g2(i) * m[i].inertia),
                JointVector::<N>::from_fn(|i, _| torque_per_volt(&m[i]) * m[i].gear_ratio),
                "volts per rad, times k_t/R",
                (
                    JointVector::<N>::from_fn(|i, _| g2(i) * back_emf(&m[i])),
                    has_feedforward(&r.scheme),
                ),
            )
        }
        None => (
            JointVector::zeros(),
            JointVector::repeat(1.0),
            "torque units",
            (JointVector::zeros(), false),
        ),
    };
    let prepared = prepare_gains(&common, &controller, &home, &extra, &scale, units);
    let limits = TorqueLimits::from_actuators(&arm.actuators);
    execute(
        common,
        &controller,
        &mut plant,
        &trajectory,
        &home,
        limits,
        prepared,
        drive,
    )
}

fn run_delta(common: Common, model: &DeltaModel) -> Result<Simulation, SpecError> {
    let r = common.request;
    let spec = TrajectorySpec::parse(&r.trajectory, 3, &common.file.name)?;
    let centre = model
        .inverse_kinematics(&Vec3::new(0.0, 0.0, -0.43))
        .map_err(SpecError::Unreachable)?;
    let home = home_of(&common, centre)?;
    let mut params = *model.parameters();
    let f = 1.0 + r.mismatch;
    params.platform_mass *= f;
    params.upper_arm_mass *= f;
    params.forearm_mass *= f;
    params.elbow_mass *= f;
    params.upper_arm_inertia *= f;
    let controller = DeltaModel::new(params).map_err(SpecError::Mismatch)?;
    let mut plant = Delta::new(*model).plant();
    plant.config.seed = r.seed;
    let trajectory = match spec {
        TrajectorySpec::SemiEllipse => {
            let path = CartesianTrajectory::new(DeltaIk(model), SemiEllipseCycle::seed_001(), 1e-2)
                .map_err(SpecError::Trajectory)?;
            Sampled::new(&path, r.period)
        }
        other => joint_trajectory(&other, &home, r.period)?,
    };
    let g = model.parameters().gear_ratio;
    let prepared = prepare_gains(
        &common,
        &controller,
        &home,
        &JointVector::zeros(),
        &JointVector::repeat(g * g),
        "the paper's motor-side gains, times G^2",
    );
    let drive = (JointVector::zeros(), false);
    execute(
        common,
        &controller,
        &mut plant,
        &trajectory,
        &home,
        TorqueLimits::unlimited(),
        prepared,
        drive,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_take_units() {
        assert_eq!(parse_seconds("--period", "2ms"), Ok(0.002));
        assert_eq!(parse_seconds("--period", "0.5s"), Ok(0.5));
        assert_eq!(parse_seconds("--period", "0.002"), Ok(0.002));
        assert!(parse_seconds("--period", "-1ms").is_err());
        assert!(parse_seconds("--period", "fast").is_err());
    }

    #[test]
    fn trajectory_specs_parse_with_defaults_and_say_what_is_wrong() {
        assert_eq!(
            TrajectorySpec::parse("t1", 6, "arm"),
            Ok(TrajectorySpec::T1 {
                amplitude: 1.0,
                duration: 3.75
            })
        );
        assert_eq!(
            TrajectorySpec::parse("scurve:1,2,3@500ms", 3, "arm"),
            Ok(TrajectorySpec::SCurve {
                delta: vec![1.0, 2.0, 3.0],
                duration: 0.5
            })
        );
        assert!(matches!(
            TrajectorySpec::parse("quintic:1,2", 3, "arm"),
            Err(SpecError::JointCount {
                given: 2,
                expected: 3,
                ..
            })
        ));
        assert!(matches!(
            TrajectorySpec::parse("scurve", 3, "arm"),
            Err(SpecError::MissingMove { .. })
        ));
        let e = TrajectorySpec::parse("circle", 3, "arm").unwrap_err();
        assert!(e.to_string().contains(TRAJECTORIES), "{e}");
    }
}
