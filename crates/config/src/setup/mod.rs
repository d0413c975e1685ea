//! The setup stage: from a validated arm file and a control spec to the
//! running law, once, for every front end (rtarmd, `rtarm simulate`,
//! rtarm-sim, the experiments). A law tuned offline is the law the daemon
//! runs: each front end only turns its own input (flags, daemon TOML) into
//! a [`ControlSpec`], and [`build`] does the rest:
//!
//! - the served dynamics (customized code when generated code matches the
//!   arm, else the generic RNEA; the Delta's closed form), the controller's
//!   copy scaled by a model error for mismatch studies;
//! - the home (the typical configuration of J = diag M(home) and of the
//!   derived gains): the spec's, else `[arm] home`, else the middle of the
//!   position limits;
//! - the gains with their source and units ([`gains`], docs/gains.md);
//! - per-axis drive data (gear, direction, limits) and the torque limits;
//! - the law ([`Scheme`]) behind its drive ([`VoltageDrive`]);
//! - the ILC law with its defaults, and the sampled trajectory.
//!
//! [`build`] hands the result, typed by the arm's joint count, to a
//! [`SetupTask`] — the one place a runtime-sized arm meets the
//! const-generic code is [`AnyArm::dispatch`].

pub mod coupled;
pub mod design;
pub mod gains;
mod ilc;
pub mod trajectory;

use std::fmt;

use rtarm_core::control::{SCHEME_NAMES, Scheme, SchemeKind, TorqueLimits, VoltageDrive};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::IlcError;
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;
use rtarm_core::trajectory::TrajectoryError;

pub use gains::{GainChoice, GainsReport, ResolvedGains, default_omega};
pub use ilc::{IlcChoice, IlcKind, IlcReport, IlcSetup, LoopContext, describe_guard};
pub use trajectory::{
    SampledTrajectory, TRAJECTORIES, TrajectorySpec, parse_list, parse_numbers, parse_seconds,
};

use crate::{AnyArm, ArmFile, ArmTask, MotorSpec, Served};

/// How the law's torque reaches the motors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveMode {
    /// A torque (current-controlled) drive: CiA 402 CST, what rtarmd drives.
    Torque,
    /// A voltage amplifier (seed 000 §3): the back-emf k_t²/R is the
    /// plant's, and laws with a feedforward compensate it along the
    /// reference. Needs a `[joint.motor]` on every joint.
    Voltage,
}

impl DriveMode {
    /// The word for it (`--drive`).
    pub fn name(self) -> &'static str {
        match self {
            DriveMode::Torque => "torque",
            DriveMode::Voltage => "voltage",
        }
    }
}

/// What a front end asks for.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlSpec {
    /// The law.
    pub scheme: SchemeKind,
    /// Where its gains come from.
    pub gains: GainChoice,
    /// Control period (s).
    pub period: f64,
    /// The typical configuration; `None`: the arm's ([`ArmFile::home`] or
    /// the middle of the position limits).
    pub home: Option<Vec<f64>>,
    /// Torque limit per joint (one or one per joint); `None`: the actuators'.
    pub torque_limit: Option<Vec<f64>>,
    /// How torque reaches the motors.
    pub drive: DriveMode,
    /// ILC on top.
    pub ilc: Option<IlcChoice>,
    /// The reference, when the front end runs one.
    pub trajectory: Option<TrajectorySpec>,
    /// Relative error of the controller's link masses and inertias (0: the
    /// model is the file's; simulation studies only).
    pub model_error: f64,
}

impl ControlSpec {
    /// `scheme` at `period` s, everything else the default.
    pub fn new(scheme: SchemeKind, period: f64) -> Self {
        ControlSpec {
            scheme,
            gains: GainChoice::Default,
            period,
            home: None,
            torque_limit: None,
            drive: DriveMode::Torque,
            ilc: None,
            trajectory: None,
            model_error: 0.0,
        }
    }
}

/// One axis: a joint and what its drive needs to know.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisSetup {
    /// Joint name from the arm file.
    pub name: String,
    /// Motor angle = G · joint angle; its sign is the motor's direction.
    pub gear_ratio: f64,
    /// Allowed joint range [min, max] (rad or m).
    pub position: [f64; 2],
    /// Largest |q̇| (rad/s or m/s).
    pub velocity: f64,
    /// Torque limit at the joint (N·m or N).
    pub torque: f64,
    /// The DC motor, when the file gives one.
    pub motor: Option<MotorSpec>,
}

impl AxisSetup {
    /// ±1: the sign of the gear ratio.
    pub fn direction(&self) -> f64 {
        if self.gear_ratio < 0.0 { -1.0 } else { 1.0 }
    }
}

/// Everything built from an arm file and a [`ControlSpec`], for an arm of
/// `N` joints served by dynamics `D`.
#[derive(Clone, Debug, PartialEq)]
pub struct Setup<const N: usize, D> {
    /// The arm's name.
    pub arm: String,
    /// One name per joint.
    pub joint_names: Vec<String>,
    /// The scheme.
    pub scheme: SchemeKind,
    /// Control period (s).
    pub period: f64,
    /// The controller's model (the file's, scaled by the model error).
    pub model: D,
    /// The file's model, served the same way (the truth of a simulation).
    pub truth: D,
    /// The file's serial model (friction, actuators); `None` for the Delta.
    pub serial: Option<ArmModel<N>>,
    /// The typical configuration.
    pub home: JointVector<N>,
    /// The gains, resolved.
    pub gains: ResolvedGains<N>,
    /// The law behind its drive.
    pub law: VoltageDrive<Scheme<N>, N>,
    /// Torque limits per joint (the law saturates against them).
    pub limits: TorqueLimits<N>,
    /// Per-axis drive data.
    pub axes: Vec<AxisSetup>,
    /// How torque reaches the motors.
    pub drive: DriveMode,
    /// The back-emf k_t²/R at each joint (voltage drive; else zero).
    pub back_emf: JointVector<N>,
    /// ILC on top, when asked for.
    pub ilc: Option<IlcSetup<N>>,
    /// The reference, sampled at the period, when asked for.
    pub trajectory: Option<SampledTrajectory<N>>,
    /// The model error the controller's model was built with.
    pub model_error: f64,
}

impl<const N: usize, D: Dynamics<N>> Setup<N, D> {
    /// The ILC law of `choice` on this setup's gains and period, its
    /// learning filter designed along `samples` (the program's reference;
    /// empty: the home): what [`build`] resolves for the spec's `ilc`, for
    /// a front end with several (rtarmd's programs).
    pub fn ilc(
        &self,
        choice: &IlcChoice,
        samples: &[rtarm_core::control::Reference<N>],
    ) -> Result<IlcSetup<N>, SetupError> {
        let context = loop_context(
            &self.model,
            samples,
            &self.home,
            &self.axes,
            &self.back_emf,
            self.scheme,
        );
        ilc::resolve::<N>(choice, &self.gains, self.period, &self.arm, Some(&context))
    }
}

/// The loop as the learning-filter design sees it along `samples` (the
/// home when empty): see [`LoopContext`].
fn loop_context<const N: usize, D: Dynamics<N>>(
    model: &D,
    samples: &[rtarm_core::control::Reference<N>],
    home: &JointVector<N>,
    axes: &[AxisSetup],
    back_emf: &JointVector<N>,
    scheme: SchemeKind,
) -> LoopContext<N> {
    let at_home = gains::joint_inertia(model, home, axes);
    let step = (samples.len() / coupled::POINTS).max(1);
    let masses = samples
        .iter()
        .step_by(step)
        .map(|r| r.q)
        .chain(core::iter::once(*home))
        .map(|q| gains::mass_with_rotors(model, &q, axes))
        .collect();
    let mut lo = at_home;
    let mut hi = at_home;
    // Every 10th sample is plenty for the inertia's range.
    let points = samples.iter().step_by(10).chain(samples.last()).map(|r| r.q);
    for q in points.chain(core::iter::once(*home)) {
        let m = gains::joint_inertia(model, &q, axes);
        // The lightest: a torque at joint i alone, the others free.
        let free = gains::effective_inertia(model, &q, axes).unwrap_or(m);
        lo = lo.inf(&free);
        hi = hi.sup(&m);
    }
    LoopContext {
        inertia: [lo, hi],
        home: at_home,
        masses,
        damping: *back_emf,
        acceleration_units: scheme.gain_units() == rtarm_core::control::GainUnits::Acceleration,
        feedback: scheme.has_feedback(),
    }
}

/// Code that runs on a built [`Setup`], for any joint count: the front
/// end's generic part.
pub trait SetupTask {
    /// What it returns.
    type Output;
    /// Runs on the setup of an `N`-joint arm.
    fn run<const N: usize, D>(self, setup: Setup<N, D>) -> Self::Output
    where
        D: Dynamics<N> + Copy + Send + Sync + PartialEq + fmt::Debug + 'static;
}

/// Why the setup stage refused a spec.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SetupError {
    /// The scheme name is not one of [`SCHEME_NAMES`].
    UnknownScheme(String),
    /// The period is not a positive number of seconds.
    BadPeriod(f64),
    /// The model error is not above −1.
    BadModelError(f64),
    /// A duration that is not a positive number of seconds.
    BadDuration {
        /// What it was.
        what: &'static str,
        /// The text.
        text: String,
    },
    /// An entry of a list is not a finite number.
    BadNumber {
        /// What the list is.
        what: &'static str,
        /// Entry number, from 1.
        entry: usize,
        /// The entry.
        text: String,
    },
    /// A list has the wrong number of values.
    JointCount {
        /// What the list is.
        what: &'static str,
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
    /// The trajectory name is not one of [`TRAJECTORIES`].
    UnknownTrajectory(String),
    /// A `file:` trajectory could not be read or is malformed.
    TrajectoryFile {
        /// The path given.
        path: String,
        /// What is wrong.
        problem: String,
    },
    /// The semi-ellipse on a serial arm.
    SemiEllipseOnSerial {
        /// The arm's name.
        arm: String,
    },
    /// The trajectory could not be built.
    Trajectory(TrajectoryError),
    /// A gain is negative or not finite.
    BadGain {
        /// kp, ki or kd.
        what: &'static str,
    },
    /// A servo bandwidth that is not a positive number.
    BadBandwidth(f64),
    /// The file's gain units cannot be converted for this scheme or arm.
    FileGainUnits {
        /// The scheme.
        scheme: SchemeKind,
        /// The file's units.
        units: &'static str,
        /// Why not.
        why: &'static str,
    },
    /// A torque limit that is not a positive number.
    BadTorqueLimit,
    /// The home is outside a joint's position limits.
    HomeOutOfRange {
        /// Joint, from 1.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// A voltage drive on an arm without a motor on every joint.
    VoltageWithoutMotors {
        /// The arm's name.
        arm: String,
    },
    /// The arm is not the one the caller is for (another joint count or
    /// kind of dynamics).
    WrongArm {
        /// The arm's name.
        arm: String,
        /// What the caller needs.
        need: &'static str,
    },
    /// The Q-filter pole is outside [0, 1).
    BadFilter(f64),
    /// A phase lead with the pd-type law.
    LeadWithPdType,
    /// Γ with the p-type law.
    GainDWithPType,
    /// The ILC law could not be built.
    Ilc(IlcError),
}

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SetupError::UnknownScheme(s) => {
                write!(f, "unknown scheme {s:?}; valid: {}", SCHEME_NAMES.join(", "))
            }
            SetupError::BadPeriod(p) => write!(f, "period {p} s: must be a positive number"),
            SetupError::BadModelError(e) => {
                write!(f, "model error {e}: must be a number above -1 (e.g. 0.2 or -0.2)")
            }
            SetupError::BadDuration { what, text } => {
                write!(
                    f,
                    "{what}: {text:?} is not a positive duration (e.g. 1ms, 0.002, 2s)"
                )
            }
            SetupError::BadNumber { what, entry, text } => {
                write!(f, "{what}: entry {entry} is {text:?}, not a finite number")
            }
            SetupError::JointCount {
                what,
                given,
                expected,
                arm,
            } => write!(f, "{what} has {given} values, {arm} has {expected} joints"),
            SetupError::BadAmplitude { name, text } => {
                write!(f, "trajectory {name}: amplitude {text:?} is not a number")
            }
            SetupError::MissingMove { name, joints } => write!(
                f,
                "trajectory {name}: give the move, e.g. {name}:{}@2s",
                vec!["0.5"; *joints].join(",")
            ),
            SetupError::UnknownTrajectory(s) => {
                write!(f, "unknown trajectory {s:?}; valid: {TRAJECTORIES}")
            }
            SetupError::TrajectoryFile { path, problem } => write!(f, "trajectory file:{path}: {problem}"),
            SetupError::SemiEllipseOnSerial { arm } => write!(
                f,
                "semi-ellipse is the Delta's task-space path (seed 001); {arm} is a serial arm. \
                 Use t1, t2, scurve or quintic."
            ),
            SetupError::Trajectory(e) => write!(f, "trajectory: {e}"),
            SetupError::BadGain { what } => write!(f, "{what}: gains must be finite and >= 0"),
            SetupError::BadBandwidth(w) => write!(f, "omega {w}: must be a positive number of rad/s"),
            SetupError::FileGainUnits { scheme, units, why } => {
                write!(f, "[gains.{scheme}] units = {units:?}: {why}")
            }
            SetupError::BadTorqueLimit => f.write_str("torque limits must be positive numbers"),
            SetupError::HomeOutOfRange { joint, value } => {
                write!(f, "home: joint {joint} at {value} is outside its position limits")
            }
            SetupError::VoltageWithoutMotors { arm } => write!(
                f,
                "a voltage drive needs a [joint.motor] (R, k_t) on every joint; {arm} has not"
            ),
            SetupError::WrongArm { arm, need } => write!(f, "{arm} is not {need}"),
            SetupError::BadFilter(a) => write!(f, "ILC filter {a}: the pole must be in [0, 1)"),
            SetupError::LeadWithPdType => f.write_str("a phase lead belongs to the p-type ILC law"),
            SetupError::GainDWithPType => {
                f.write_str("a derivative learning gain belongs to the pd-type ILC law")
            }
            SetupError::Ilc(e) => write!(f, "ILC: {e}"),
        }
    }
}

impl std::error::Error for SetupError {}

/// The scheme called `name`.
pub fn parse_scheme(name: &str) -> Result<SchemeKind, SetupError> {
    SchemeKind::from_name(name).ok_or_else(|| SetupError::UnknownScheme(name.to_string()))
}

/// The arm's per-axis drive data, with `torque_limit` (one or one per
/// joint) replacing the actuators' torque limits when given.
pub fn axes(file: &ArmFile, torque_limit: Option<&[f64]>) -> Result<Vec<AxisSetup>, SetupError> {
    let n = file.actuators.len();
    let limit = |i: usize| -> Result<Option<f64>, SetupError> {
        let Some(list) = torque_limit else {
            return Ok(None);
        };
        let v = match list.len() {
            1 => list[0],
            len if len == n => list[i],
            len => {
                return Err(SetupError::JointCount {
                    what: "torque limit",
                    given: len,
                    expected: n,
                    arm: file.name.clone(),
                });
            }
        };
        if v.is_nan() || v <= 0.0 {
            return Err(SetupError::BadTorqueLimit);
        }
        Ok(Some(v))
    };
    file.actuators
        .iter()
        .enumerate()
        .map(|(i, a)| {
            Ok(AxisSetup {
                name: file
                    .joint_names
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("joint{}", i + 1)),
                gear_ratio: a.gear_ratio,
                position: a.position,
                velocity: a.velocity,
                torque: limit(i)?.unwrap_or(a.torque),
                motor: file.motors.get(i).copied().flatten(),
            })
        })
        .collect()
}

/// The home of `spec` on `file`: the spec's, else `[arm] home`, else the
/// middle of each joint's finite position limits (0 without).
fn home<const N: usize>(
    file: &ArmFile,
    spec: &ControlSpec,
    axes: &[AxisSetup],
) -> Result<JointVector<N>, SetupError> {
    let given = spec.home.as_ref().or(file.home.as_ref());
    let home = match given {
        Some(v) => gains::per_joint::<N>("home", v, &file.name)?,
        None => JointVector::from_fn(|i, _| {
            let [lo, hi] = axes.get(i).map_or([0.0, 0.0], |a| a.position);
            if lo.is_finite() && hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                0.0
            }
        }),
    };
    for (i, a) in axes.iter().enumerate().take(N) {
        let [lo, hi] = a.position;
        if !home[i].is_finite() || home[i] < lo || home[i] > hi {
            return Err(SetupError::HomeOutOfRange {
                joint: i + 1,
                value: home[i],
            });
        }
    }
    Ok(home)
}

/// Builds the setup of `spec` on `file` and runs `task` on it.
pub fn build<T: SetupTask>(file: &ArmFile, spec: &ControlSpec, task: T) -> Result<T::Output, SetupError> {
    if !(spec.period.is_finite() && spec.period > 0.0) {
        return Err(SetupError::BadPeriod(spec.period));
    }
    if !(spec.model_error.is_finite() && spec.model_error > -1.0) {
        return Err(SetupError::BadModelError(spec.model_error));
    }
    let axes = axes(file, spec.torque_limit.as_deref())?;
    if spec.drive == DriveMode::Voltage && axes.iter().any(|a| a.motor.is_none()) {
        return Err(SetupError::VoltageWithoutMotors {
            arm: file.name.clone(),
        });
    }
    file.model.dispatch(
        1.0 + spec.model_error,
        Assemble {
            file,
            spec,
            axes,
            task,
        },
    )
}

/// The trajectory of `spec` on `file` from `start` (the moves of `t1`,
/// `scurve`, ... are relative to it; the Delta's semi-ellipse is where its
/// path is), sampled every `period` s: what [`build`] samples from the
/// home, for a front end that runs several (rtarmd's programs).
pub fn sample_trajectory<const N: usize>(
    file: &ArmFile,
    spec: &TrajectorySpec,
    start: &JointVector<N>,
    period: f64,
) -> Result<SampledTrajectory<N>, SetupError> {
    if !(period.is_finite() && period > 0.0) {
        return Err(SetupError::BadPeriod(period));
    }
    let delta_path = match (&file.model, spec) {
        (AnyArm::Delta(m), TrajectorySpec::SemiEllipse) => Some(trajectory::semi_ellipse(m, period)?),
        _ => None,
    };
    trajectory::sample(spec, start, period, delta_path.as_ref(), &file.name)
}

/// [`build`] for a caller that knows the arm's joint count `N` and its
/// served dynamics `D` (tests, tools for one arm): the setup itself, or
/// [`SetupError::WrongArm`] (saying `need`) when the arm has another shape.
pub fn build_as<const N: usize, D: 'static>(
    file: &ArmFile,
    spec: &ControlSpec,
    need: &'static str,
) -> Result<Setup<N, D>, SetupError> {
    struct Typed<const N: usize, D>(std::marker::PhantomData<D>);
    impl<const N: usize, D: 'static> SetupTask for Typed<N, D> {
        type Output = Option<Setup<N, D>>;
        fn run<const M: usize, E>(self, setup: Setup<M, E>) -> Self::Output
        where
            E: Dynamics<M> + Copy + Send + Sync + PartialEq + fmt::Debug + 'static,
        {
            let any: Box<dyn std::any::Any> = Box::new(setup);
            any.downcast::<Setup<N, D>>().ok().map(|b| *b)
        }
    }
    build(file, spec, Typed::<N, D>(std::marker::PhantomData))?.ok_or_else(|| SetupError::WrongArm {
        arm: file.name.clone(),
        need,
    })
}

struct Assemble<'a, T> {
    file: &'a ArmFile,
    spec: &'a ControlSpec,
    axes: Vec<AxisSetup>,
    task: T,
}

impl<T: SetupTask> ArmTask for Assemble<'_, T> {
    type Output = Result<T::Output, SetupError>;

    fn run<const N: usize, D>(self, arm: Served<'_, N, D>) -> Self::Output
    where
        D: Dynamics<N> + Copy + Send + Sync + PartialEq + fmt::Debug + 'static,
    {
        let Assemble {
            file,
            spec,
            axes,
            task,
        } = self;
        let home = home::<N>(file, spec, &axes)?;
        let gains = gains::resolve(
            file,
            spec.scheme,
            &spec.gains,
            &arm.model,
            &home,
            &axes,
            spec.period,
        )?;
        let limits = TorqueLimits::new(JointVector::from_fn(|i, _| {
            axes.get(i).map_or(f64::INFINITY, |a| a.torque)
        }));
        let back_emf = match spec.drive {
            DriveMode::Torque => JointVector::zeros(),
            DriveMode::Voltage => JointVector::from_fn(|i, _| {
                axes.get(i)
                    .and_then(|a| a.motor.map(|m| a.gear_ratio * a.gear_ratio * m.back_emf()))
                    .unwrap_or(0.0)
            }),
        };
        let scheme = Scheme::new(
            spec.scheme,
            [gains.kp, gains.ki, gains.kd],
            &arm.model,
            &home,
            limits,
        );
        let law = VoltageDrive {
            law: scheme,
            back_emf,
            compensate: spec.drive == DriveMode::Voltage && spec.scheme.has_feedforward(),
        };
        let trajectory = match &spec.trajectory {
            Some(t) => Some(sample_trajectory(file, t, &home, spec.period)?),
            None => None,
        };
        let ilc = match &spec.ilc {
            Some(choice) => {
                let samples = trajectory.as_ref().map_or(&[][..], |t| t.samples());
                let context = loop_context(&arm.model, samples, &home, &axes, &back_emf, spec.scheme);
                Some(ilc::resolve::<N>(
                    choice,
                    &gains,
                    spec.period,
                    &file.name,
                    Some(&context),
                ))
                .transpose()?
            }
            None => None,
        };
        Ok(task.run(Setup {
            arm: file.name.clone(),
            joint_names: file.joint_names.clone(),
            scheme: spec.scheme,
            period: spec.period,
            model: arm.model,
            truth: arm.dynamics,
            serial: arm.serial.copied(),
            home,
            gains,
            law,
            limits,
            axes,
            drive: spec.drive,
            back_emf,
            ilc,
            trajectory,
            model_error: spec.model_error,
        }))
    }
}
