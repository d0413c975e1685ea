//! `rtarm simulate` as a library: build any scheme by name, put optional
//! ILC on top, run it for a number of iterations against a plant.
//!
//! Scheme names: `ijc`, `ct`, `rct`, `fed`, `rfed` (seed 003, gains in
//! acceleration units, 1/s² and 1/s), `ff`, `pid`, `passivity` (seed 000),
//! `pdff` (seed 001 eq. 4) and `pd` (seed 001 eq. 5 without the learned
//! input), gains in torque units (N·m/rad, N·m/(rad·s), N·m·s/rad).

use super::runner::{RunOptions, RunResult, run};
use crate::plant::{Drive, Friction, Plant, PlantConfig, Sensor};
use rtarm_core::actuator::DcMotor;
use rtarm_core::control::{Command, ControlLaw, Reference, Scheme, State, TorqueLimits};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::{Convergence, IlcControl, IlcError, IlcMemory, Learning, LearningLaw, QFilter};
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;

/// Every scheme name `rtarm simulate --scheme` accepts.
pub const SCHEMES: [&str; 10] = rtarm_core::control::SCHEME_NAMES;

/// Whether a scheme's gains are in acceleration units (seed 003's five).
pub fn acceleration_units(scheme: &str) -> bool {
    matches!(scheme, "ijc" | "ct" | "rct" | "fed" | "rfed")
}

/// Per-joint gains of a scheme: K_p, K_i, K_d (K_v).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains<const N: usize> {
    /// K_p.
    pub kp: JointVector<N>,
    /// K_i (PID only).
    pub ki: JointVector<N>,
    /// K_d.
    pub kd: JointVector<N>,
}

/// A servo bandwidth that suits the control period: ω = 0.16 / T, at
/// most 80 rad/s (seed 003's 80 rad/s at 2 ms).
pub fn default_omega(period: f64) -> f64 {
    (0.16 / period).min(80.0)
}

/// Gains derived from the model: critically damped at `omega`. In
/// acceleration units K_p = ω², K_d = 2ω; in torque units the same times
/// the joint's inertia mᵢ = Mᵢᵢ(`home`) + `extra_inertia`ᵢ (e.g. the rotor),
/// and for the PID K_i = K_p ω / 10.
pub fn default_gains<const N: usize, D: Dynamics<N>>(
    scheme: &str,
    model: &D,
    home: &JointVector<N>,
    extra_inertia: &JointVector<N>,
    omega: f64,
) -> Gains<N> {
    let zero = JointVector::zeros();
    if acceleration_units(scheme) {
        return Gains {
            kp: JointVector::repeat(omega * omega),
            ki: zero,
            kd: JointVector::repeat(2.0 * omega),
        };
    }
    let m = model.mass_matrix(home);
    let inertia = JointVector::<N>::from_fn(|i, _| m[(i, i)] + extra_inertia[i]);
    let kp = inertia * (omega * omega);
    Gains {
        kp,
        ki: if scheme == "pid" {
            kp * (omega / 10.0)
        } else {
            zero
        },
        kd: inertia * (2.0 * omega),
    }
}

/// The law `scheme` with `gains`; J of IJC/FED/RFED is diag M(`home`).
/// `None` for an unknown name.
pub fn build_scheme<const N: usize, D: Dynamics<N>>(
    scheme: &str,
    gains: &Gains<N>,
    model: &D,
    home: &JointVector<N>,
    limits: TorqueLimits<N>,
) -> Option<Scheme<N>> {
    Scheme::by_name(scheme, [gains.kp, gains.ki, gains.kd], model, home, limits)
}

/// Whether a scheme has a model-based feedforward (and so compensates the
/// back-emf along the reference behind a [`VoltageDrive`]).
pub fn has_feedforward(scheme: &str) -> bool {
    !matches!(scheme, "pid" | "pd" | "ijc")
}

/// A law behind a voltage amplifier (seed 000 §3): the law's torque τ is
/// sent as the voltage v = (R/k_t) τ + k_t θ̇_D (eq. 3.5, electrical part,
/// back-emf compensated along the reference) when `compensate` is set, or
/// v = (R/k_t) τ when the law is itself a voltage (a PID). The motor then
/// produces (k_t/R)(v − k_t θ̇) = τ + (k_t²/R)(θ̇_D − θ̇): the command here
/// is τ + (k_t²/R) θ̇_D, and the plant carries the viscous k_t²/R
/// ([`serial_plant`]). With `back_emf` zero it is the law itself.
#[derive(Clone, Debug)]
pub struct VoltageDrive<L, const N: usize> {
    /// The law (torque units).
    pub law: L,
    /// k_t²/R per motor (N·m·s/rad).
    pub back_emf: JointVector<N>,
    /// Add the back-emf compensation k_t θ̇_D.
    pub compensate: bool,
}

impl<L: ControlLaw<N>, const N: usize> ControlLaw<N> for VoltageDrive<L, N> {
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        dt: f64,
    ) -> Command<N> {
        let c = self.law.torque(model, reference, measured, dt);
        if !self.compensate {
            return c;
        }
        // seed 000 eq. 3.5: v = R/k_t τ + k_t θ̇_D, as the torque k_t/R · v
        self.law
            .limits()
            .apply(c.requested + self.back_emf.component_mul(&reference.qd))
    }

    fn limits(&self) -> &TorqueLimits<N> {
        self.law.limits()
    }

    fn reset(&mut self) {
        self.law.reset();
    }
}

/// k_t/R of a motor (N·m/V at rest).
pub fn torque_per_volt(motor: &DcMotor) -> f64 {
    motor.torque_constant / motor.resistance
}

/// k_t²/R of a motor: its back-emf as viscous damping (N·m·s/rad).
pub fn back_emf(motor: &DcMotor) -> f64 {
    motor.torque_constant * motor.torque_constant / motor.resistance
}

/// The plant for a serial arm file: the rigid model as truth, plus the
/// actuators' Coulomb and viscous friction (which no law models), 16-bit
/// encoders and 10⁻³ rad/s velocity noise; with `motors`, DC motors behind
/// voltage amplifiers (rotor inertia, viscous and gearbox friction, and the
/// back-emf, seed 000 eq. 3.1–3.5).
pub fn serial_plant<const N: usize>(
    arm: &ArmModel<N>,
    motors: Option<&[DcMotor; N]>,
    seed: u64,
) -> Plant<N, ArmModel<N>> {
    let mut config = PlantConfig::<N>::default();
    for i in 0..N {
        config.friction[i] = Friction {
            smoothing: 0.01,
            ..Friction::from_actuator(&arm.actuators[i])
        };
        if let Some(m) = motors {
            config.friction[i].viscous += back_emf(&m[i]);
        }
    }
    config.drives = motors.map(|m| m.map(|m| Drive::new(m, f64::INFINITY)));
    config.sensors = [Sensor {
        resolution: 2.0 * core::f64::consts::PI / 65536.0,
        position_noise: 0.0,
        velocity_noise: 1e-3,
    }; N];
    config.seed = seed;
    Plant::new(arm.without_friction(), config)
}

/// ILC on top of the scheme.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IlcSpec<const N: usize> {
    /// P-type with phase lead (seed 000 eq. 4.8): Φ (torque units), l (samples).
    PType {
        /// Φ per joint.
        gain: JointVector<N>,
        /// l.
        lead: usize,
    },
    /// PD-type (seed 001 eq. 6): Λ, Γ per joint (torque units).
    PdType {
        /// Λ per joint.
        lambda: JointVector<N>,
        /// Γ per joint.
        gamma: JointVector<N>,
    },
}

/// One iteration of a simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationOutcome<const N: usize> {
    /// The run.
    pub result: RunResult<N>,
    /// The ILC memory's verdict (None without ILC).
    pub convergence: Option<Convergence>,
}

/// Where the learned ILC input lives between runs: restored from `path`
/// before the first iteration when the file exists (it must have been
/// learned on the same `trajectory` and shape), saved after the last.
#[derive(Clone, Copy, Debug)]
pub struct IlcPersistence<'p> {
    /// The memory file (see [`crate::ilc_store`]).
    pub path: &'p std::path::Path,
    /// What the memory belongs to (arm, trajectory, period).
    pub trajectory: &'p str,
}

/// Why [`simulate`] stopped before running.
#[derive(Clone, Debug, PartialEq)]
pub enum SimulateError {
    /// The ILC memory could not be built.
    Ilc(IlcError),
    /// The ILC memory file could not be read or written.
    Store(crate::ilc_store::StoreError),
}

/// Runs `iterations` iterations of `law` (behind `drive`'s voltage
/// interface when its `back_emf` is non-zero), with ILC on top when
/// `ilc` is given (its learned input restored from and saved to
/// `persistence` when given); each iteration sees new sensor noise
/// (`seed + j`). `progress(j)` is called after iteration j.
#[allow(clippy::too_many_arguments)]
pub fn simulate<const N: usize, M, D, T, F>(
    law: Scheme<N>,
    drive: (JointVector<N>, bool),
    ilc: Option<(IlcSpec<N>, QFilter)>,
    persistence: Option<IlcPersistence<'_>>,
    model: &M,
    plant: &mut Plant<N, D>,
    trajectory: &T,
    options: &RunOptions,
    iterations: usize,
    seed: u64,
    mut progress: F,
) -> Result<Vec<IterationOutcome<N>>, SimulateError>
where
    M: Dynamics<N>,
    D: Dynamics<N>,
    T: rtarm_core::trajectory::Trajectory<N>,
    F: FnMut(usize),
{
    let (back_emf, compensate) = drive;
    let mut out = Vec::with_capacity(iterations);
    let Some((spec, filter)) = ilc else {
        let mut law = VoltageDrive {
            law,
            back_emf,
            compensate,
        };
        for j in 0..iterations {
            let result = run(&mut law, model, plant, trajectory, options, seed + j as u64);
            let failed = !result.completed();
            out.push(IterationOutcome {
                result,
                convergence: None,
            });
            progress(j);
            if failed {
                break;
            }
        }
        return Ok(out);
    };
    let samples = options.cycles(trajectory);
    let mut storage = vec![0.0; IlcMemory::required_len(N, samples)];
    let mut memory = IlcMemory::new(&mut storage, N, samples).map_err(SimulateError::Ilc)?;
    if let Some(p) = persistence
        && p.path.exists()
    {
        crate::ilc_store::restore(p.path, &mut memory, p.trajectory).map_err(SimulateError::Store)?;
    }
    let rule = match spec {
        IlcSpec::PType { gain, lead } => LearningLaw::phase_lead_per_joint(gain.as_slice(), &vec![lead; N]),
        IlcSpec::PdType { lambda, gamma } => {
            LearningLaw::pd_type_per_joint(lambda.as_slice(), gamma.as_slice())
        }
    }
    .map_err(SimulateError::Ilc)?;
    let learning = Learning::new(rule).with_filter(filter);
    let mut law = VoltageDrive {
        law: IlcControl::new(law, learning, memory).map_err(SimulateError::Ilc)?,
        back_emf,
        compensate,
    };
    for j in 0..iterations {
        let result = run(&mut law, model, plant, trajectory, options, seed + j as u64);
        let failed = !result.completed();
        let report = law.law.end_iteration();
        out.push(IterationOutcome {
            result,
            convergence: Some(if failed {
                Convergence::Diverging
            } else {
                report.convergence
            }),
        });
        progress(j);
        if failed {
            break;
        }
    }
    if let Some(p) = persistence {
        crate::ilc_store::save(p.path, law.law.memory(), p.trajectory).map_err(SimulateError::Store)?;
    }
    Ok(out)
}
