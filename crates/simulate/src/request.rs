//! `rtarm simulate` on an arm file: the request (the command line's
//! words) turned into a [`ControlSpec`] for the setup stage
//! (`rtarm_config::setup`, the same one rtarmd uses), the plant, and the
//! iterations, returning a plain [`Simulation`] (its [`SimulationReport`]
//! serialises to the JSON of `rtarm simulate --json`).
//!
//! The controller's model is the setup's: the customized (generated)
//! dynamics when the arm's structure has generated code, else the generic
//! RNEA; with `mismatch` every link's mass and inertia scaled. The plant
//! keeps the file's model, plus what no law models: the actuators'
//! friction, the motors, encoders and noise (serial arms), the gear
//! friction of seed 001 (the Delta). [`SimulationReport::dynamics`] says
//! which implementation served.

use std::fmt;

use rtarm_config::ArmFile;
use rtarm_config::setup::{
    self, ControlSpec, DriveMode, GainChoice, GainsReport, IlcChoice, IlcKind, IlcReport, Setup, SetupError,
    SetupTask, TrajectorySpec, parse_numbers,
};
use rtarm_core::actuator::DcMotor;
use rtarm_core::dynamics::Dynamics;
use rtarm_core::linalg::JointVector;
use serde::Serialize;

use crate::learning::{IlcPersistence, IterationOutcome, SimulateError, simulate};
use rtarm_plant::{
    Failure, Plant, PlantConfig, RunOptions, delta_gear_friction_and_sensor, serial_arm_config,
};

/// What is wrong with a simulation request.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SpecError {
    /// The setup stage refused it (scheme, gains, trajectory, ILC, ...).
    Setup(SetupError),
    /// `--ilc` is neither p-type nor pd-type.
    UnknownIlc(String),
    /// `--drive` is neither torque nor voltage.
    UnknownDrive(String),
    /// `--iterations 0`.
    NoIterations,
    /// `--settle` negative.
    BadSettle,
    /// ILC gains, lead, filter or memory without `--ilc`.
    IlcOptionsWithoutIlc,
    /// `--kp` without `--kd` (or the other way), or with `--omega`.
    GainFlags,
    /// The ILC memory file cannot be used or written.
    Store(rtarm_config::ilc_store::StoreError),
    /// The ILC memory could not be set up.
    Ilc(rtarm_core::ilc::IlcError),
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SpecError::Setup(e) => write!(f, "{e}"),
            SpecError::UnknownIlc(s) => write!(f, "unknown --ilc {s:?}; valid: p-type, pd-type"),
            SpecError::UnknownDrive(s) => write!(f, "unknown --drive {s:?}; valid: torque, voltage"),
            SpecError::NoIterations => f.write_str("--iterations must be at least 1"),
            SpecError::BadSettle => f.write_str("--settle must be >= 0 s"),
            SpecError::IlcOptionsWithoutIlc => f.write_str(
                "--ilc-gain/--ilc-gain-d/--ilc-lead/--ilc-filter/--ilc-guard/--ilc-design/--ilc-memory need --ilc p-type or --ilc pd-type",
            ),
            SpecError::GainFlags => f.write_str("give --kp and --kd (and --ki for pid), or --omega, not both"),
            SpecError::Store(e) => write!(f, "--ilc-memory {e}"),
            SpecError::Ilc(e) => write!(f, "ILC: {e}"),
        }
    }
}

impl std::error::Error for SpecError {}

impl From<SetupError> for SpecError {
    fn from(e: SetupError) -> Self {
        SpecError::Setup(e)
    }
}

/// A simulation request, as the command line gives it.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Request {
    /// Scheme name (one of `rtarm_core::control::SCHEME_NAMES`).
    pub scheme: String,
    /// Trajectory SPEC (see [`TrajectorySpec::parse`]).
    pub trajectory: String,
    /// Iterations of the trajectory.
    pub iterations: usize,
    /// Control period (s), e.g. from [`setup::parse_seconds`].
    pub period: f64,
    /// Relative error of the controller's link masses and inertias.
    pub mismatch: f64,
    /// Home joint positions, comma-separated; `None` for the arm's.
    pub home: Option<String>,
    /// Servo bandwidth for derived gains (rad/s).
    pub omega: Option<f64>,
    /// K_p, K_i, K_d: one value or one per joint, comma-separated.
    pub kp: Option<String>,
    /// K_i.
    pub ki: Option<String>,
    /// K_d.
    pub kd: Option<String>,
    /// Torque limit per joint (one or one per joint), replacing the file's.
    pub torque_limit: Option<String>,
    /// `torque` or `voltage`; `None`: voltage when every joint has a
    /// motor, else torque.
    pub drive: Option<String>,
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
    /// Guard the learned input (`None`: on).
    pub ilc_guard: Option<bool>,
    /// Design the Q-filter (and the p-type gain and lead) that are not
    /// given (`None`: on).
    pub ilc_design: Option<bool>,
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
        setup::parse_scheme(&self.scheme)?;
        if self.iterations == 0 {
            return Err(SpecError::NoIterations);
        }
        if !self.settle.is_finite() || self.settle < 0.0 {
            return Err(SpecError::BadSettle);
        }
        Ok(())
    }

    /// The control spec of this request on `file`: what the setup stage
    /// builds the law from (rtarmd turns its file into the same).
    pub fn control_spec(&self, file: &ArmFile) -> Result<ControlSpec, SpecError> {
        self.validate()?;
        let n = file.joint_names.len();
        let list =
            |what: &'static str, v: &Option<String>| v.as_deref().map(|t| parse_numbers(what, t)).transpose();
        let gains = match (
            list("--kp", &self.kp)?,
            list("--ki", &self.ki)?,
            list("--kd", &self.kd)?,
            self.omega,
        ) {
            (None, None, None, None) => GainChoice::Default,
            (None, None, None, Some(omega)) => GainChoice::Bandwidth {
                omega,
                from: "--omega".into(),
            },
            (Some(kp), ki, Some(kd), None) => GainChoice::Given {
                kp,
                ki: ki.unwrap_or_default(),
                kd,
                from: "--kp/--ki/--kd".into(),
            },
            _ => return Err(SpecError::GainFlags),
        };
        let drive = match self.drive.as_deref() {
            None if file.motors.iter().all(Option::is_some) => DriveMode::Voltage,
            None | Some("torque") => DriveMode::Torque,
            Some("voltage") => DriveMode::Voltage,
            Some(other) => return Err(SpecError::UnknownDrive(other.to_string())),
        };
        let ilc = match self.ilc.as_deref() {
            None => {
                if self.ilc_gain.is_some()
                    || self.ilc_gain_d.is_some()
                    || self.ilc_lead.is_some()
                    || self.ilc_filter.is_some()
                    || self.ilc_guard.is_some()
                    || self.ilc_design.is_some()
                    || self.ilc_memory.is_some()
                {
                    return Err(SpecError::IlcOptionsWithoutIlc);
                }
                None
            }
            Some(name) => Some(IlcChoice {
                kind: IlcKind::from_name(name).ok_or_else(|| SpecError::UnknownIlc(name.to_string()))?,
                gain: list("--ilc-gain", &self.ilc_gain)?,
                gain_d: list("--ilc-gain-d", &self.ilc_gain_d)?,
                lead: self.ilc_lead,
                filter: self.ilc_filter,
                guard: self.ilc_guard.unwrap_or(true),
                design: self.ilc_design.unwrap_or(true),
            }),
        };
        Ok(ControlSpec {
            scheme: setup::parse_scheme(&self.scheme)?,
            gains,
            period: self.period,
            home: list("--home", &self.home)?,
            torque_limit: list("--torque-limit", &self.torque_limit)?,
            drive,
            ilc,
            trajectory: Some(TrajectorySpec::parse(&self.trajectory, n, &file.name)?),
            model_error: self.mismatch,
        })
    }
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
    /// The guard's verdict (`best`, `within`, `strike`, `reverted`,
    /// `frozen`, `held`), when guarded.
    pub guard: Option<&'static str>,
    /// The learning gain's scale after this iteration, when guarded.
    pub gain_scale: Option<f64>,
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
    /// How torque reached the motors: "torque" (a torque drive, as rtarmd
    /// drives CST) or "voltage" (seed 000's amplifiers).
    pub drive: &'static str,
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
            convergence: o.convergence.map(|c| c.name().to_string()),
            guard: o.guard.map(|g| g.event.name()),
            gain_scale: o.guard.map(|g| g.gain_scale),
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

/// Runs `request` on `file`'s arm; `progress(done)` after each iteration.
pub fn simulate_file(
    file: &ArmFile,
    request: &Request,
    progress: &mut dyn FnMut(usize),
) -> Result<Simulation, SpecError> {
    let spec = request.control_spec(file)?;
    setup::build(
        file,
        &spec,
        Run {
            file,
            request,
            progress,
        },
    )?
}

struct Run<'a> {
    file: &'a ArmFile,
    request: &'a Request,
    progress: &'a mut dyn FnMut(usize),
}

/// The plant of `setup`: the file's model with what no law models.
fn plant<const N: usize, D: Dynamics<N> + Copy>(setup: &Setup<N, D>, seed: u64) -> Plant<N, D> {
    let config = match &setup.serial {
        Some(arm) => {
            let motors: Option<[DcMotor; N]> = setup
                .axes
                .iter()
                .map(|a| a.motor.map(|m| m.dc_motor(a.gear_ratio)))
                .collect::<Option<Vec<_>>>()
                .and_then(|m| m.try_into().ok());
            serial_arm_config(arm, motors.as_ref(), &setup.back_emf, seed)
        }
        None => {
            let gear = setup.axes.first().map_or(1.0, |a| a.gear_ratio);
            let (friction, sensor) = delta_gear_friction_and_sensor(gear);
            PlantConfig {
                friction: [friction; N],
                sensors: [sensor; N],
                seed,
                ..PlantConfig::default()
            }
        }
    };
    Plant::new(setup.truth, config)
}

impl SetupTask for Run<'_> {
    type Output = Result<Simulation, SpecError>;

    fn run<const N: usize, D>(self, setup: Setup<N, D>) -> Self::Output
    where
        D: Dynamics<N> + Copy + Send + Sync + PartialEq + fmt::Debug + 'static,
    {
        let Run {
            file,
            request: r,
            progress,
        } = self;
        let mut plant = plant(&setup, r.seed);
        let Some(trajectory) = &setup.trajectory else {
            return Err(SpecError::Setup(SetupError::UnknownTrajectory(
                r.trajectory.clone(),
            )));
        };
        let options = RunOptions {
            period: r.period,
            settle: r.settle,
            record: r.record,
            error_bound: 1.0,
        };
        let owner = format!(
            "{} {} {} {}s",
            file.path.display(),
            r.scheme,
            r.trajectory,
            r.period
        );
        let persistence = r.ilc_memory.as_deref().map(|path| IlcPersistence {
            path,
            trajectory: &owner,
        });
        let outcomes = simulate(
            setup.law,
            setup.ilc.as_ref(),
            persistence,
            &setup.model,
            &mut plant,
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
            arm: file.name.clone(),
            file: file.path.display().to_string(),
            scheme: r.scheme.clone(),
            dynamics: setup.model.implementation().name(),
            drive: setup.drive.name(),
            trajectory: r.trajectory.clone(),
            duration: rtarm_core::trajectory::Trajectory::duration(trajectory),
            period: r.period,
            mismatch: r.mismatch,
            joints: file.joint_names.clone(),
            gains: setup.gains.report.clone(),
            ilc: setup.ilc.as_ref().map(|i| i.report.clone()),
            iterations: iteration_reports(&outcomes),
        };
        Ok(Simulation {
            report,
            joints: N,
            samples: sample_rows(&outcomes),
        })
    }
}
