//! Seed 001 (the ISIR 88 Delta): PD plus model feedforward (eq. 4) against
//! PD plus PD-type ILC (eq. 5–6) over 48 iterations of the semi-ellipse
//! (§4, Table 2, Fig. 18), and a learning gain beyond the convergence bound.
//!
//! # Gains: motor side in the paper, joint side here
//!
//! The paper's gains (K_p = 2.2, K_d = 0.0145, Λ = 0.074, Γ = 0.0015) only
//! give a sensible loop when read on the motor side, torque of the motor
//! per radian of the motor, behind the belt of ratio G = 12: on the joint
//! side that is K = G² K_motor, i.e. K_p = 316.8 N·m/rad,
//! K_d = 2.088 N·m·s/rad (ζ ≈ 0.8 on the arm's ~5·10⁻³ kg·m², where the
//! joint-side reading would give ζ ≈ 0.06), Λ = 10.66 N·m/rad,
//! Γ = 0.216 N·m·s/rad. All four scale by the same G², so the ratios the
//! learning depends on (Λ/K_p, Γ/K_d) are the paper's.
//!
//! # The plant
//!
//! The rigid model is the controller's (seed 001's virtual-work model,
//! eq. 1–3, with the reflected rotor inertia), and the plant adds what the
//! paper says the model lacks: the gear reducer's friction (Coulomb with a
//! Stribeck peak, viscous, and a load-dependent part). Sensors: a motor
//! encoder of 2048 counts per turn behind the 12:1 belt and filtered
//! velocity noise. The 1 ms PC loop computes within the sample (no
//! whole-sample delay): the plant's measurement delay compares q_d(k)
//! with q(k − 1), and the ILC then learns to lead the reference by q̇T —
//! at the semi-ellipse's 9 rad/s that is more than the tracking error.

use rtarm_config::setup::SampledTrajectory;
use rtarm_config::setup::{self, ControlSpec, Setup, SetupError};
use rtarm_config::{AnyArm, ArmFile};
use rtarm_core::control::{PdGains, SchemeKind};
use rtarm_core::delta::DeltaModel;
use rtarm_core::ilc::{Convergence, IlcControl, IlcMemory, Learning, LearningLaw};
use rtarm_core::linalg::Vec3;
use rtarm_core::trajectory::{CartesianTrajectory, SemiEllipseCycle, TrajectoryError};
use rtarm_plant::{Friction, Plant, PlantConfig, RunOptions, RunResult, Sensor, run};

/// What the study needs of its arm file.
const DELTA_ARM: &str = "a Delta (kind = \"delta\")";

/// The Delta experiments and their parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct DeltaStudy {
    /// The arm file (config/arms/delta-isir88.toml): PD and PD + FF come
    /// from it through the setup stage (`[gains.pd]`, `[gains.pdff]`, the
    /// paper's motor-side gains times G²; the actuators' torque limits).
    pub file: ArmFile,
    /// The model: truth and controller.
    pub model: DeltaModel,
    /// The paper's gains, motor side: K_p, K_d, Λ, Γ.
    pub paper_gains: [f64; 4],
    /// Factor from the paper's gains to joint-side torque gains (G²).
    pub gain_scale: f64,
    /// The gear friction the model lacks, per joint.
    pub friction: Friction,
    /// Sensors.
    pub sensor: Sensor,
    /// Measurement delay (samples).
    pub delay: usize,
    /// Control period (s): 1 ms.
    pub period: f64,
    /// Noise seed.
    pub seed: u64,
}

/// One iteration of both laws.
#[derive(Clone, Debug, PartialEq)]
pub struct Iteration {
    /// PD + FF (no learning: it only sees new noise each iteration).
    pub feedforward: TaskErrors,
    /// PD + ILC.
    pub learning: TaskErrors,
    /// The ILC memory's verdict.
    pub convergence: Convergence,
}

/// Tracking of one run in joint and task space.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskErrors {
    /// The run (joint space; trace of the first and last iterations).
    pub joint: RunResult<3>,
    /// RMSE of the platform's x, y, z (m): forward kinematics of the true
    /// joints against the reference (seed 001 eq. 10 per axis).
    pub rmse_xyz: Vec3,
}

impl DeltaStudy {
    /// The defaults of the reproduction on the arm `file` (see the module
    /// docs).
    pub fn new(file: &ArmFile) -> Result<Self, SetupError> {
        let AnyArm::Delta(model) = file.model else {
            return Err(SetupError::WrongArm {
                arm: file.name.clone(),
                need: DELTA_ARM,
            });
        };
        let g = model.parameters().gear_ratio;
        let (friction, sensor) = rtarm_plant::delta_gear_friction_and_sensor(g);
        Ok(DeltaStudy {
            file: file.clone(),
            model,
            paper_gains: [2.2, 0.0145, 0.074, 0.0015],
            gain_scale: g * g,
            friction,
            sensor,
            delay: 0,
            period: 0.001,
            seed: 1,
        })
    }

    /// The setup stage's law `scheme` (a torque drive at the period).
    pub fn law(&self, scheme: SchemeKind) -> Result<Setup<3, DeltaModel>, SetupError> {
        setup::build_as::<3, DeltaModel>(&self.file, &ControlSpec::new(scheme, self.period), DELTA_ARM)
    }

    /// K_p, K_d of the PD (joint side, N·m/rad and N·m·s/rad).
    pub fn pd_gains(&self) -> Result<PdGains<3>, SetupError> {
        let g = self.law(SchemeKind::Pd)?.gains;
        Ok(PdGains::new(g.kp, g.kd))
    }

    /// Λ, Γ (joint side).
    pub fn learning_gains(&self) -> (f64, f64) {
        (
            self.paper_gains[2] * self.gain_scale,
            self.paper_gains[3] * self.gain_scale,
        )
    }

    /// The plant: the model plus gear friction, sensors and delay.
    pub fn plant(&self) -> Plant<3, DeltaModel> {
        let config = PlantConfig {
            friction: [self.friction; 3],
            drives: None,
            sensors: [self.sensor; 3],
            delay: self.delay,
            max_substep: 1e-4,
            seed: self.seed,
        };
        Plant::new(self.model, config)
    }

    /// Seed 001's semi-ellipse, sampled at the control period.
    pub fn trajectory(&self) -> Result<SampledTrajectory<3>, TrajectoryError> {
        let path = CartesianTrajectory::new(self.model, SemiEllipseCycle::seed_001(), 1e-2)?;
        Ok(SampledTrajectory::new(&path, self.period))
    }

    fn task_errors(&self, joint: RunResult<3>, reference: &SampledTrajectory<3>) -> TaskErrors {
        let mut sum = Vec3::zeros();
        let mut n = 0usize;
        if let Some(trace) = &joint.trace {
            for (k, q) in trace.actual.iter().enumerate() {
                let desired = reference.samples().get(k).map(|r| r.q);
                let (Some(qd), Ok(p)) = (desired, self.model.forward_kinematics(q)) else {
                    continue;
                };
                let Ok(pd) = self.model.forward_kinematics(&qd) else {
                    continue;
                };
                let e = pd - p;
                sum += e.component_mul(&e);
                n += 1;
            }
        }
        let rmse_xyz = if n == 0 {
            Vec3::repeat(f64::NAN)
        } else {
            (sum / n as f64).map(f64::sqrt)
        };
        TaskErrors { joint, rmse_xyz }
    }

    fn options(&self) -> RunOptions {
        RunOptions {
            period: self.period,
            settle: 0.0,
            record: true,
            error_bound: 0.5,
        }
    }

    /// Table 2 / Fig. 18: `iterations` runs of PD + FF and of PD + ILC with
    /// learning gains Λ, Γ multiplied by `gain_factor` (1 for the paper's).
    /// Traces are kept for the first and last iteration only.
    pub fn compare(&self, iterations: usize, gain_factor: f64) -> Result<Vec<Iteration>, SetupError> {
        let reference = self.trajectory().map_err(SetupError::Trajectory)?;
        let mut plant = self.plant();
        let mut ff = self.law(SchemeKind::PdFeedforward)?.law;
        let samples = self.options().cycles(&reference);
        let mut storage = vec![0.0; IlcMemory::required_len(3, samples)];
        let (lambda, gamma) = self.learning_gains();
        let learning = Learning::new(LearningLaw::pd_type(lambda * gain_factor, gamma * gain_factor));
        let pd = self.law(SchemeKind::Pd)?.law.law;
        let memory = IlcMemory::new(&mut storage, 3, samples).map_err(SetupError::Ilc)?;
        let mut ilc = IlcControl::new(pd, learning, memory).map_err(SetupError::Ilc)?;
        let mut out = Vec::with_capacity(iterations);
        for j in 0..iterations {
            let options = self.options();
            let keep = j == 0 || j + 1 == iterations;
            let seed = self.seed + j as u64;
            let r_ff = run(&mut ff, &self.model, &mut plant, &reference, &options, seed);
            let r_ilc = run(&mut ilc, &self.model, &mut plant, &reference, &options, seed);
            let failed = !r_ilc.completed();
            let report = ilc.end_iteration();
            let mut feedforward = self.task_errors(r_ff, &reference);
            let mut learning = self.task_errors(r_ilc, &reference);
            if !keep {
                feedforward.joint.trace = None;
                learning.joint.trace = None;
            }
            out.push(Iteration {
                feedforward,
                learning,
                convergence: if failed {
                    Convergence::Diverging
                } else {
                    report.convergence
                },
            });
            if failed {
                break;
            }
        }
        Ok(out)
    }
}
