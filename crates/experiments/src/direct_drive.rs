//! Seed 003 (Khosla, CMU DD Arm II): the five model-based schemes on the
//! direct-drive arm.
//!
//! - [`DirectDriveStudy::table_1`]: maximum position and velocity errors of CT, RCT
//!   and IJC ("PD") on trajectory T1, only joint 2 moving (§5.1, Table 1);
//! - [`DirectDriveStudy::feedforward`]: CT, FED and RFED on T2, joints 1 and 2 moving
//!   in opposite directions (§5.1, Fig. 7–8);
//! - [`DirectDriveStudy::sampling_periods`]: CT and IJC on T1 at 2, 3, 4, 5 ms with
//!   the gains fixed (§5.2, Fig. 9–10);
//! - [`DirectDriveStudy::inertia_error`]: CT whose model has every link's mass and
//!   inertia off by a factor (±20 %, §5.2);
//! - [`DirectDriveStudy::identify`]: the controller's model identified from
//!   the plant's own motion the way the paper did it (§3: excite, log,
//!   least squares on the base parameters), for [`DirectDriveStudy::table_1_on`]
//!   and [`DirectDriveStudy::feedforward_on`] to run the laws on it.
//!
//! The plant is the arm file's model itself (the paper identified its
//! arm's parameters, so the model is accurate), plus what no rigid-body
//! model has: the actuators' Coulomb and viscous friction (direct drive:
//! small), resolvers of 2¹⁶ counts per turn and tachometer noise. The
//! controller computes within the sample (no whole-sample delay, as in the
//! paper's architecture, Fig. 1); the zero-order hold is the only lag.
//! All schemes use the same acceleration gains (K_p = ω², K_v = 2ω), so
//! they compare like for like; every law is built by the setup stage
//! (`rtarm_config::setup`) at ω, as `rtarm simulate --omega` and rtarmd
//! `[gains] omega` build it.

use rtarm_config::setup::{self, ControlSpec, DriveMode, GainChoice, SetupError};
use rtarm_config::{AnyArm, ArmFile};
use rtarm_core::control::Reference;
use rtarm_core::control::{Scheme, SchemeKind, VoltageDrive};
use rtarm_core::customized::{self, CustomizedArm6, Selected};
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;
use rtarm_core::trajectory::{Trajectory, ViaPoints, khosla_t1, khosla_t2};
use rtarm_identify::SerialArm;
use rtarm_identify::classes::{StackOptions, base_parameters};
use rtarm_identify::estimation::{EstimateOptions, Log, Segment, estimate};
use rtarm_identify::excitation::{ExciteOptions, FourierTrajectory, excite};
use rtarm_plant::{Friction, Plant, PlantConfig, RunOptions, RunResult, Sensor, run};

type V6 = JointVector<6>;
type Dyn = Selected<6, CustomizedArm6>;

/// What the study needs of its arm file.
const CMU_ARM: &str = "a 6-joint serial arm with generated code (the CMU DD Arm II)";

/// The CMU DD Arm II experiments and their parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct DirectDriveStudy {
    /// The arm file (config/arms/cmu-ddarm2.toml): the laws come from it
    /// through the setup stage.
    pub file: ArmFile,
    /// Its model: the truth, and the controller's model unless a mismatch
    /// is asked for.
    pub arm: ArmModel<6>,
    /// Where T1 and T2 start and end; also the "typical position" of the
    /// constant diagonal inertia J (eq. 6, 9, 10): the file's `[arm] home`.
    pub home: V6,
    /// Travel of the moving joints (rad).
    pub amplitude: f64,
    /// Duration of T1 and T2 (s), out and back.
    pub duration: f64,
    /// Hold after the trajectory (s).
    pub settle: f64,
    /// Closed-loop natural frequency ω (rad/s) of the servo gains
    /// (critically damped).
    pub omega: f64,
    /// The paper's control period (s): 2 ms.
    pub period: f64,
    /// Sensors of every joint.
    pub sensor: Sensor,
    /// Noise seed.
    pub seed: u64,
}

/// One scheme's errors on one trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct SchemeRun {
    /// Scheme name (`ct`, `rct`, `ijc`, `fed`, `rfed`).
    pub scheme: &'static str,
    /// Control period (s).
    pub period: f64,
    /// The run (with its trace).
    pub result: RunResult<6>,
}

/// CT with a wrong model.
#[derive(Clone, Debug, PartialEq)]
pub struct MismatchRun {
    /// Factor on every link's mass and inertia in the controller's model.
    pub factor: f64,
    /// The run.
    pub result: RunResult<6>,
}

/// The controller's model identified from the plant (seed 003 §3).
#[derive(Clone, Debug)]
pub struct Identification {
    /// The identified arm file (the source file with the estimate written
    /// in, as `rtarm identify --out` writes it).
    pub file: ArmFile,
    /// Condition number of the excitation's stacked base regressor (unit columns).
    pub condition: f64,
    /// Seconds of excitation logged.
    pub duration: f64,
    /// Base parameters estimated.
    pub base: usize,
    /// Of them, those with a standard deviation under 1 % (well excited).
    pub well_excited: usize,
    /// The largest relative error of a well-excited one against the truth.
    pub worst_well_excited: f64,
    /// Its name (`FV3`, ...).
    pub worst_name: String,
    /// Relative prediction error ‖τ − Ŷ φ̂‖ / ‖τ‖ on the validation part.
    pub validation_relative: f64,
}

/// Why the identification could not be made.
#[derive(Clone, Debug, PartialEq)]
pub enum IdentificationError {
    /// The setup stage refused the logging law.
    Setup(SetupError),
    /// The identification itself.
    Identify(rtarm_identify::IdentifyError),
    /// The identified file does not load.
    File(String),
}

impl From<SetupError> for IdentificationError {
    fn from(e: SetupError) -> Self {
        IdentificationError::Setup(e)
    }
}

impl From<rtarm_identify::IdentifyError> for IdentificationError {
    fn from(e: rtarm_identify::IdentifyError) -> Self {
        IdentificationError::Identify(e)
    }
}

impl std::fmt::Display for IdentificationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IdentificationError::Setup(e) => write!(f, "the logging law: {e}"),
            IdentificationError::Identify(e) => write!(f, "{e}"),
            IdentificationError::File(e) => write!(f, "the identified file does not load: {e}"),
        }
    }
}

/// A Fourier excitation as a 6-joint reference, `duration` long.
struct Excitation6<'a> {
    trajectory: &'a FourierTrajectory,
    duration: f64,
}

impl Trajectory<6> for Excitation6<'_> {
    fn sample(&self, t: f64) -> Reference<6> {
        let [q, qd, qdd] = self.trajectory.sample(t.min(self.duration));
        Reference {
            q: V6::from_column_slice(&q),
            qd: V6::from_column_slice(&qd),
            qdd: V6::from_column_slice(&qdd),
        }
    }

    fn duration(&self) -> f64 {
        self.duration
    }
}

impl DirectDriveStudy {
    /// The defaults of the reproduction for the arm `file`: its home (0,
    /// 0.6, 0.5, 0, 0.6, 0) rad; T1/T2 of 1.5 rad out and back in 2.25 s
    /// (peak 2.5 rad/s: on this scale model the centrifugal torque of joint
    /// 2 on joint 1 only exceeds joint 1's Coulomb friction above ~2 rad/s,
    /// so at the paper's 1 rad/s RCT and CT tie); 0.5 s hold; ω = 80 rad/s,
    /// critically damped (the stiffest servo that stays well damped for
    /// every scheme at 2 ms), 2 ms.
    pub fn new(file: &ArmFile) -> Result<Self, SetupError> {
        let AnyArm::Serial6(arm) = &file.model else {
            return Err(SetupError::WrongArm {
                arm: file.name.clone(),
                need: CMU_ARM,
            });
        };
        let mut k = DirectDriveStudy {
            file: file.clone(),
            arm: *arm,
            home: V6::zeros(),
            amplitude: 1.5,
            duration: 2.25,
            settle: 0.5,
            omega: 80.0,
            period: 0.002,
            sensor: Sensor {
                resolution: 2.0 * core::f64::consts::PI / 65536.0,
                position_noise: 0.0,
                velocity_noise: 2e-3,
            },
            seed: 3,
        };
        k.home = k.setup(SchemeKind::ComputedTorque, k.period, 0.0)?.0;
        Ok(k)
    }

    /// The setup stage's law `scheme` at `period` with the controller's
    /// link masses off by `model_error`: (home, model, law).
    fn setup(
        &self,
        scheme: SchemeKind,
        period: f64,
        model_error: f64,
    ) -> Result<(V6, Dyn, VoltageDrive<Scheme<6>, 6>), SetupError> {
        self.setup_on(&self.file, scheme, period, model_error)
    }

    /// [`Self::setup`] with the controller's model from `model` (the plant
    /// keeps the true arm).
    fn setup_on(
        &self,
        model: &ArmFile,
        scheme: SchemeKind,
        period: f64,
        model_error: f64,
    ) -> Result<(V6, Dyn, VoltageDrive<Scheme<6>, 6>), SetupError> {
        let spec = ControlSpec {
            gains: GainChoice::Bandwidth {
                omega: self.omega,
                from: "seed 003 reproduction".into(),
            },
            drive: DriveMode::Torque,
            model_error,
            ..ControlSpec::new(scheme, period)
        };
        let s = setup::build_as::<6, Dyn>(model, &spec, CMU_ARM)?;
        Ok((s.home, s.model, s.law))
    }

    /// The plant: the true arm with its actuators' friction and the sensors.
    pub fn plant(&self) -> Plant<6, Dyn> {
        let mut config = PlantConfig::<6>::default();
        for (f, a) in config.friction.iter_mut().zip(self.arm.actuators.iter()) {
            *f = Friction {
                smoothing: 0.01,
                ..Friction::from_actuator(a)
            };
        }
        config.sensors = [self.sensor; 6];
        config.seed = self.seed;
        Plant::new(dynamics(&self.arm), config)
    }

    /// Trajectory T1: joint 2 out by `amplitude` and back.
    pub fn t1(&self) -> ViaPoints<6, 3> {
        khosla_t1(self.home, self.amplitude, self.duration).expect("T1 needs N ≥ 2; the arm has 6 joints")
    }

    /// Trajectory T2: joints 1 and 2 out in opposite directions and back.
    pub fn t2(&self) -> ViaPoints<6, 3> {
        khosla_t2(self.home, self.amplitude, self.duration).expect("T2 needs N ≥ 2; the arm has 6 joints")
    }

    fn options(&self, period: f64) -> RunOptions {
        RunOptions {
            period,
            settle: self.settle,
            record: true,
            error_bound: 1.0,
        }
    }

    fn run_schemes(
        &self,
        model: &ArmFile,
        schemes: &[SchemeKind],
        trajectory: &ViaPoints<6, 3>,
    ) -> Result<Vec<SchemeRun>, SetupError> {
        let mut plant = self.plant();
        schemes
            .iter()
            .map(|&scheme| {
                let (_, model, mut law) = self.setup_on(model, scheme, self.period, 0.0)?;
                let options = self.options(self.period);
                Ok(SchemeRun {
                    scheme: scheme.name(),
                    period: self.period,
                    result: run(&mut law, &model, &mut plant, trajectory, &options, self.seed),
                })
            })
            .collect()
    }

    /// Table 1: CT, RCT and IJC on T1.
    pub fn table_1(&self) -> Result<Vec<SchemeRun>, SetupError> {
        self.table_1_on(&self.file)
    }

    /// Table 1 with the laws' model from `model` (e.g. [`Self::identify`]'s).
    pub fn table_1_on(&self, model: &ArmFile) -> Result<Vec<SchemeRun>, SetupError> {
        use SchemeKind::*;
        self.run_schemes(
            model,
            &[ComputedTorque, ReducedComputedTorque, IndependentJoint],
            &self.t1(),
        )
    }

    /// Fig. 7–8: CT, FED and RFED on T2.
    pub fn feedforward(&self) -> Result<Vec<SchemeRun>, SetupError> {
        self.feedforward_on(&self.file)
    }

    /// Fig. 7–8 with the laws' model from `model`.
    pub fn feedforward_on(&self, model: &ArmFile) -> Result<Vec<SchemeRun>, SetupError> {
        use SchemeKind::*;
        self.run_schemes(
            model,
            &[ComputedTorque, FeedforwardDynamics, ReducedFeedforward],
            &self.t2(),
        )
    }

    /// Seed 003 §3 as the paper did it: a Fourier excitation chosen for a
    /// low condition number of the base regressor, run twice over on the
    /// plant (its friction, resolvers and tachometer noise) under CT at
    /// the study's period; the log (resolver counts, the torque sent) goes
    /// through `rtarm identify`'s estimation (zero-phase filtering,
    /// weighted least squares on the base parameters) and the estimate is
    /// written into the arm file.
    pub fn identify(&self) -> Result<Identification, IdentificationError> {
        let arm = SerialArm::from_file(&self.file)?;
        let base = base_parameters(&arm, &StackOptions::default());
        let options = ExciteOptions {
            harmonics: 4,
            candidates: 10,
            refinements: 40,
            seed: self.seed,
            ..ExciteOptions::default()
        };
        let excitation = excite(&arm, &base, &options, &mut |_| {});
        let duration = 2.0 * excitation.trajectory.period;
        let reference = Excitation6 {
            trajectory: &excitation.trajectory,
            duration,
        };
        let (_, model, mut law) = self.setup(SchemeKind::ComputedTorque, self.period, 0.0)?;
        let options = RunOptions {
            settle: 0.0,
            ..self.options(self.period)
        };
        let result = run(
            &mut law,
            &model,
            &mut self.plant(),
            &reference,
            &options,
            self.seed,
        );
        let trace = result
            .trace
            .ok_or_else(|| IdentificationError::File("the excitation run kept no trace".into()))?;
        // What the resolvers report, not the true angle.
        let counts = |q: f64| (q / self.sensor.resolution).round() * self.sensor.resolution;
        let segment = Segment {
            time: trace.time.clone(),
            q: (0..6)
                .map(|j| trace.actual.iter().map(|q| counts(q[j])).collect())
                .collect(),
            qd: None,
            torque: (0..6)
                .map(|j| trace.torque.iter().map(|t| t[j]).collect())
                .collect(),
        };
        let log = Log {
            format: "seed 003 excitation",
            segments: vec![segment],
        };
        let e = estimate(&arm, &base, &log, &EstimateOptions::default())?;
        let truth = base.regroup(&arm.standard);
        let well: Vec<(f64, usize)> = (0..base.len())
            .filter(|&i| e.std[i] < 0.01 * e.values[i].abs())
            .map(|i| ((e.values[i] - truth[i]).abs() / truth[i].abs(), i))
            .collect();
        let worst = well
            .iter()
            .copied()
            .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
        let source = std::fs::read_to_string(&self.file.path)
            .map_err(|err| IdentificationError::File(format!("{}: {err}", self.file.path.display())))?;
        let written = rtarm_identify::model_file::identified_file(
            &source,
            &self.file,
            &arm,
            &base,
            &e.values,
            "seed 003 reproduction (rtarm experiments)",
        )?;
        let path = self.file.path.with_file_name("cmu-ddarm2.identified.toml");
        let file = rtarm_config::parse_arm(&written.text, &path)
            .map_err(|err| IdentificationError::File(err.to_string()))?;
        Ok(Identification {
            file,
            condition: excitation.condition,
            duration,
            base: base.len(),
            well_excited: well.len(),
            worst_well_excited: worst.0,
            worst_name: base.name(worst.1),
            validation_relative: e.validation_relative,
        })
    }

    /// Fig. 9–10: CT and IJC on T1 at each period, gains fixed.
    pub fn sampling_periods(&self, periods: &[f64]) -> Result<Vec<SchemeRun>, SetupError> {
        let mut plant = self.plant();
        let t1 = self.t1();
        let mut out = Vec::new();
        for scheme in [SchemeKind::ComputedTorque, SchemeKind::IndependentJoint] {
            for &period in periods {
                let (_, model, mut law) = self.setup(scheme, period, 0.0)?;
                let result = run(
                    &mut law,
                    &model,
                    &mut plant,
                    &t1,
                    &self.options(period),
                    self.seed,
                );
                out.push(SchemeRun {
                    scheme: scheme.name(),
                    period,
                    result,
                });
            }
        }
        Ok(out)
    }

    /// §5.2: CT on T1 with every link's mass and inertia in the
    /// controller's model multiplied by each factor (the plant keeps the
    /// true arm).
    pub fn inertia_error(&self, factors: &[f64]) -> Result<Vec<MismatchRun>, SetupError> {
        let mut plant = self.plant();
        let t1 = self.t1();
        factors
            .iter()
            .map(|&factor| {
                let (_, model, mut law) =
                    self.setup(SchemeKind::ComputedTorque, self.period, factor - 1.0)?;
                Ok(MismatchRun {
                    factor,
                    result: run(
                        &mut law,
                        &model,
                        &mut plant,
                        &t1,
                        &self.options(self.period),
                        self.seed,
                    ),
                })
            })
            .collect()
    }
}

/// The customized dynamics of the arm when its structure has generated
/// code, else the generic RNEA.
fn dynamics(arm: &ArmModel<6>) -> Dyn {
    Selected::new(arm, customized::select6(arm))
}
