//! Seed 000 (the parallelogram palletizer): feedforward (eq. 4.1), PID
//! (eq. 4.2, Table 5.2), passivity-based (eq. 4.3) and passivity-based plus
//! P-type ILC with phase lead (eq. 4.8, Table 5.3) on an S-curve; the
//! learning gain × phase lead sweep of Fig. 12.
//!
//! # Units: the paper controls voltages
//!
//! The paper's laws output motor voltages (its Fig. 11 plots the feedforward,
//! feedback and total voltage; eq. 3.5 turns the feedforward torque into a
//! voltage), and it reports errors in degrees. Table 5.2's PID gains are
//! read as V/rad, V/(rad·s), V·s/rad, and Φ of eq. 4.8 as V per degree of
//! error. Through the motor (eq. 3.1–3.3 with L = 0) a voltage v gives the
//! torque (k_t/R)(v − k_t θ̇), so in rtarm's torque units:
//!
//! - a feedback voltage gain K is the torque gain (k_t/R) K;
//! - Φ = 4.5 V/° is Φ_i = 4.5 · (180/π) · k_t,i/R_i N·m/rad (387, 676, 470);
//! - the back-emf is a viscous k_t²/R on the motor shaft (5.1, 8.8,
//!   6.2 N·m·s/rad), which the plant carries
//!   ([`rtarm_core::control::VoltageDrive`]).
//!
//! That reading is what makes the paper's numbers consistent: Table 5.2's
//! PID is stable only with the back-emf damping of a voltage drive, and
//! the P-type ILC's low-frequency convergence bound Φ < 2 K_P is
//! 2 · 189.8 V/rad = 6.6 V/° on joint 2 — the paper's Φ ≤ 7 (eq. 5.3).
//!
//! # What the controller does not know
//!
//! The controller's model is the arm file's rigid body. The feedforward
//! voltage is eq. 3.5 with the electrical part only, v = (R/k_t) τ + k_t θ̇_D:
//! the motors' rotor inertia J, viscous b and gearbox friction τ_fric
//! (Table 5.1) are in the plant and not in the controller, which is why
//! feedforward alone drifts (§5.1) and why there is something to learn.
//!
//! Every law comes from the setup stage (`rtarm_config::setup`) on the arm
//! file, behind a voltage drive: the PID's Table 5.2 gains and the
//! passivity-based law's K_P (Table 5.2) and K_D (critically damped at the
//! start, eq. 4.4; the paper gives none) are the file's `[gains.pid]` and
//! `[gains.passivity]` in V/rad, the torque limits the file's (48 V through
//! each winding). All laws run at Table 5.2's t_s = 10 ms.

use rtarm_config::ArmFile;
use rtarm_config::setup::{self, ControlSpec, DriveMode, Setup, SetupError};
use rtarm_core::actuator::DcMotor;
use rtarm_core::control::{PdGains, Scheme, SchemeKind, VoltageDrive};
use rtarm_core::customized::{self, CustomizedArm3, Selected};
use rtarm_core::ilc::{Convergence, IlcControl, IlcMemory, Learning, LearningLaw, QFilter};
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;
use rtarm_core::trajectory::SCurve;
use rtarm_plant::{Drive, Friction, Plant, PlantConfig, RunOptions, RunResult, Sensor, run};

type V3 = JointVector<3>;
type Dyn = Selected<3, CustomizedArm3>;

/// What the study needs of its arm file.
const PALLETIZER_ARM: &str = "a 3-joint serial arm with generated code (the palletizer)";

/// Degrees per radian, for Φ in V/° and errors in degrees.
pub const DEG_PER_RAD: f64 = 180.0 / core::f64::consts::PI;

/// The palletizer experiments and their parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct PalletizerStudy {
    /// The arm file (config/arms/palletizer.toml): the laws come from it
    /// through the setup stage.
    pub file: ArmFile,
    /// Its rigid-body model: the truth and the controller's model.
    pub arm: ArmModel<3>,
    /// Table 5.1, one per motor (gear ratio 1).
    pub motors: [DcMotor; 3],
    /// Control period (s): Table 5.2's t_s = 10 ms.
    pub period: f64,
    /// Start of the S-curve (motor angles θ, rad).
    pub start: V3,
    /// End of the S-curve.
    pub end: V3,
    /// S-curve duration (s).
    pub duration: f64,
    /// Hold at the end (s).
    pub settle: f64,
    /// Encoders.
    pub sensor: Sensor,
    /// Noise seed.
    pub seed: u64,
    /// Q-filter of the ILC ([`QFilter::None`] as in the paper).
    pub q_filter: QFilter,
}

/// One law's tracking.
#[derive(Clone, Debug, PartialEq)]
pub struct SchemeRun {
    /// `ff`, `pid` or `passivity`.
    pub scheme: &'static str,
    /// The run (with its trace).
    pub result: RunResult<3>,
}

/// One ILC iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct IlcIteration {
    /// The run (trace of the first and last iterations only).
    pub result: RunResult<3>,
    /// The memory's verdict at the end of the iteration.
    pub convergence: Convergence,
}

/// One cell of the Φ × l sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepCell {
    /// Φ (V/°).
    pub phi: f64,
    /// l (samples).
    pub lead: usize,
    /// System RMSE (rad) of the last iteration run.
    pub system_rmse: f64,
    /// Whether the memory reported divergence, or a run hit the error bound.
    pub diverged: bool,
}

impl PalletizerStudy {
    /// The defaults of the reproduction on the arm `file`: Table 5.1
    /// motors, Table 5.2 PID at 10 ms, an S-curve from θ = (0, 0, 0) to
    /// (1.2, 0.4, −0.3) rad in 2 s, then 0.5 s hold; 16-bit encoders.
    pub fn new(file: &ArmFile) -> Result<Self, SetupError> {
        let wrong = || SetupError::VoltageWithoutMotors {
            arm: file.name.clone(),
        };
        let rtarm_config::AnyArm::Serial3(arm) = &file.model else {
            return Err(SetupError::WrongArm {
                arm: file.name.clone(),
                need: PALLETIZER_ARM,
            });
        };
        let motors: Vec<DcMotor> = file
            .motors
            .iter()
            .zip(&file.actuators)
            .map(|(m, a)| m.map(|m| m.dc_motor(a.gear_ratio)))
            .collect::<Option<_>>()
            .ok_or_else(wrong)?;
        Ok(PalletizerStudy {
            file: file.clone(),
            arm: *arm,
            motors: motors.try_into().map_err(|_| wrong())?,
            period: 0.01,
            start: V3::zeros(),
            end: V3::new(1.2, 0.4, -0.3),
            duration: 2.0,
            settle: 0.5,
            sensor: Sensor {
                resolution: 2.0 * core::f64::consts::PI / 65536.0,
                position_noise: 0.0,
                velocity_noise: 1e-3,
            },
            seed: 0,
            q_filter: QFilter::None,
        })
    }

    /// The setup stage's `scheme` behind the voltage drive, about the
    /// start of the S-curve.
    fn setup(&self, scheme: SchemeKind) -> Result<Setup<3, Dyn>, SetupError> {
        let spec = ControlSpec {
            drive: DriveMode::Voltage,
            home: Some(self.start.as_slice().to_vec()),
            ..ControlSpec::new(scheme, self.period)
        };
        setup::build_as::<3, Dyn>(&self.file, &spec, PALLETIZER_ARM)
    }

    /// The setup stage's law `scheme` behind the voltage drive.
    pub fn law(&self, scheme: SchemeKind) -> Result<VoltageDrive<Scheme<3>, 3>, SetupError> {
        Ok(self.setup(scheme)?.law)
    }

    /// The passivity-based law's K_P, K_D (N·m/rad, N·m·s/rad).
    pub fn passivity_gains(&self) -> Result<PdGains<3>, SetupError> {
        let g = self.setup(SchemeKind::PassivityBased)?.gains;
        Ok(PdGains::new(g.kp, g.kd))
    }

    /// k_t/R per motor: torque per volt at rest (N·m/V).
    pub fn torque_per_volt(&self) -> V3 {
        V3::from_fn(|i, _| self.motors[i].torque_constant / self.motors[i].resistance)
    }

    /// k_t²/R per motor: the back-emf damping (N·m·s/rad).
    pub fn back_emf(&self) -> V3 {
        V3::from_fn(|i, _| {
            let m = &self.motors[i];
            m.torque_constant * m.torque_constant / m.resistance
        })
    }

    /// Φ in V/° as per-joint torque gains (N·m/rad).
    pub fn learning_gain(&self, phi: f64) -> V3 {
        self.torque_per_volt() * (phi * DEG_PER_RAD)
    }

    /// The plant: the rigid arm, the DC motors (J, b, gearbox friction) and
    /// the back-emf of the voltage drive.
    pub fn plant(&self) -> Plant<3, Dyn> {
        let mut config = PlantConfig::<3>::default();
        let back_emf = self.back_emf();
        for i in 0..3 {
            config.friction[i] = Friction {
                viscous: back_emf[i],
                smoothing: 0.01,
                ..Friction::NONE
            };
        }
        config.drives = Some(self.motors.map(|m| Drive::new(m, f64::INFINITY)));
        config.sensors = [self.sensor; 3];
        config.seed = self.seed;
        Plant::new(dynamics(&self.arm), config)
    }

    /// The S-curve (jerk-limited, [`SCurve::in_duration`]).
    pub fn trajectory(&self) -> SCurve<3> {
        SCurve::in_duration(self.start, self.end, self.duration)
    }

    fn options(&self) -> RunOptions {
        RunOptions {
            period: self.period,
            settle: self.settle,
            record: true,
            error_bound: 1.0,
        }
    }

    /// §5.1–5.3: FF only, PID, passivity-based.
    pub fn compare(&self) -> Result<Vec<SchemeRun>, SetupError> {
        let model = dynamics(&self.arm);
        let mut plant = self.plant();
        let trajectory = self.trajectory();
        let options = self.options();
        [
            SchemeKind::Feedforward,
            SchemeKind::Pid,
            SchemeKind::PassivityBased,
        ]
        .into_iter()
        .map(|scheme| {
            let mut law = self.law(scheme)?;
            Ok(SchemeRun {
                scheme: scheme.name(),
                result: run(&mut law, &model, &mut plant, &trajectory, &options, self.seed),
            })
        })
        .collect()
    }

    /// §5.4: passivity-based plus P-type ILC with phase lead, Φ in V/°,
    /// lead l in samples, for `iterations` iterations (the first is the
    /// passivity-based law alone, u = 0). Traces are kept for the first and
    /// the last iteration.
    pub fn ilc(&self, phi: f64, lead: usize, iterations: usize) -> Result<Vec<IlcIteration>, SetupError> {
        self.learn(phi, lead, iterations, true)
    }

    fn learn(
        &self,
        phi: f64,
        lead: usize,
        iterations: usize,
        record: bool,
    ) -> Result<Vec<IlcIteration>, SetupError> {
        let passivity = self.law(SchemeKind::PassivityBased)?;
        let model = dynamics(&self.arm);
        let mut plant = self.plant();
        let trajectory = self.trajectory();
        let mut options = self.options();
        let samples = options.cycles(&trajectory);
        let mut storage = vec![0.0; IlcMemory::required_len(3, samples)];
        let memory = IlcMemory::new(&mut storage, 3, samples).map_err(SetupError::Ilc)?;
        let gain = self.learning_gain(phi);
        let law = LearningLaw::phase_lead_per_joint(gain.as_slice(), &[lead; 3]).map_err(SetupError::Ilc)?;
        let ilc = IlcControl::new(
            passivity.law,
            Learning::new(law).with_filter(self.q_filter),
            memory,
        )
        .map_err(SetupError::Ilc)?;
        let mut drive = VoltageDrive {
            law: ilc,
            back_emf: passivity.back_emf,
            compensate: passivity.compensate,
        };
        let mut out = Vec::with_capacity(iterations);
        for j in 0..iterations {
            options.record = record && (j == 0 || j + 1 == iterations);
            let result = run(
                &mut drive,
                &model,
                &mut plant,
                &trajectory,
                &options,
                self.seed + j as u64,
            );
            let failed = !result.completed();
            let report = drive.law.end_iteration();
            out.push(IlcIteration {
                convergence: if failed {
                    Convergence::Diverging
                } else {
                    report.convergence
                },
                result,
            });
            if failed {
                break;
            }
        }
        Ok(out)
    }

    /// Fig. 12: for each Φ (V/°) and l (samples), `iterations` iterations of
    /// passivity + ILC; the system RMSE of the last one.
    pub fn sweep(
        &self,
        phis: &[f64],
        leads: &[usize],
        iterations: usize,
    ) -> Result<Vec<SweepCell>, SetupError> {
        let pairs: Vec<(usize, f64)> = leads
            .iter()
            .flat_map(|&lead| phis.iter().map(move |&phi| (lead, phi)))
            .collect();
        // The cells are independent runs: split over the cores, in order.
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let chunk = pairs.len().div_ceil(threads).max(1);
        std::thread::scope(|scope| {
            let parts: Vec<_> = pairs
                .chunks(chunk)
                .map(|part| {
                    scope.spawn(move || {
                        part.iter()
                            .map(|&(lead, phi)| self.sweep_cell(phi, lead, iterations))
                            .collect::<Result<Vec<_>, _>>()
                    })
                })
                .collect();
            let mut cells = Vec::with_capacity(pairs.len());
            for part in parts {
                cells.extend(part.join().expect("a sweep thread panicked")?);
            }
            Ok(cells)
        })
    }

    /// One cell of [`Self::sweep`].
    fn sweep_cell(&self, phi: f64, lead: usize, iterations: usize) -> Result<SweepCell, SetupError> {
        let runs = self.learn(phi, lead, iterations, false)?;
        let diverged = runs.iter().any(|r| r.convergence == Convergence::Diverging);
        let system_rmse = runs.last().map_or(f64::NAN, |r| r.result.system_rmse);
        Ok(SweepCell {
            phi,
            lead,
            system_rmse: if runs.len() < iterations {
                f64::INFINITY
            } else {
                system_rmse
            },
            diverged,
        })
    }
}

fn dynamics(arm: &ArmModel<3>) -> Dyn {
    Selected::new(arm, customized::select3(arm))
}
