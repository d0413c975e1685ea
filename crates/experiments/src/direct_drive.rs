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
//!   inertia off by a factor (±20 %, §5.2).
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
use rtarm_core::control::{Scheme, SchemeKind, VoltageDrive};
use rtarm_core::customized::{self, CustomizedArm6, Selected};
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;
use rtarm_core::trajectory::{ViaPoints, khosla_t1, khosla_t2};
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
        let spec = ControlSpec {
            gains: GainChoice::Bandwidth {
                omega: self.omega,
                from: "seed 003 reproduction".into(),
            },
            drive: DriveMode::Torque,
            model_error,
            ..ControlSpec::new(scheme, period)
        };
        let s = setup::build_as::<6, Dyn>(&self.file, &spec, CMU_ARM)?;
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
        schemes: &[SchemeKind],
        trajectory: &ViaPoints<6, 3>,
    ) -> Result<Vec<SchemeRun>, SetupError> {
        let mut plant = self.plant();
        schemes
            .iter()
            .map(|&scheme| {
                let (_, model, mut law) = self.setup(scheme, self.period, 0.0)?;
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
        use SchemeKind::*;
        self.run_schemes(
            &[ComputedTorque, ReducedComputedTorque, IndependentJoint],
            &self.t1(),
        )
    }

    /// Fig. 7–8: CT, FED and RFED on T2.
    pub fn feedforward(&self) -> Result<Vec<SchemeRun>, SetupError> {
        use SchemeKind::*;
        self.run_schemes(
            &[ComputedTorque, FeedforwardDynamics, ReducedFeedforward],
            &self.t2(),
        )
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
