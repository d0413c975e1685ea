//! The iterations of a law against the in-process plant, with optional ILC
//! on top (the loop of `rtarm simulate`; the law comes from the setup
//! stage, `rtarm_config::setup`).

use super::runner::{RunOptions, RunResult, run};
use crate::plant::{Drive, Friction, Plant, PlantConfig, Sensor};
use rtarm_config::setup::IlcSetup;
use rtarm_core::actuator::DcMotor;
use rtarm_core::control::{Scheme, VoltageDrive};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::{Convergence, IlcControl, IlcError, IlcMemory, Learning};
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;

/// k_t/R of a motor (N·m/V at rest).
pub fn torque_per_volt(motor: &DcMotor) -> f64 {
    motor.torque_constant / motor.resistance
}

/// k_t²/R of a motor: its back-emf as viscous damping (N·m·s/rad).
pub fn back_emf(motor: &DcMotor) -> f64 {
    motor.torque_constant * motor.torque_constant / motor.resistance
}

/// The plant configuration for a serial arm: the actuators' Coulomb and
/// viscous friction (which no law models), 16-bit encoders and 10⁻³ rad/s
/// velocity noise; with `motors`, the DC motors (rotor inertia, viscous and
/// gearbox friction) with `back_emf` (k_t²/R at the joint) as viscous
/// damping behind a voltage amplifier (seed 000 eq. 3.1–3.5; zero for a
/// torque drive).
pub fn serial_plant_config<const N: usize>(
    arm: &ArmModel<N>,
    motors: Option<&[DcMotor; N]>,
    back_emf: &JointVector<N>,
    seed: u64,
) -> PlantConfig<N> {
    let mut config = PlantConfig::<N>::default();
    for i in 0..N {
        config.friction[i] = Friction {
            smoothing: 0.01,
            ..Friction::from_actuator(&arm.actuators[i])
        };
        config.friction[i].viscous += back_emf[i];
    }
    config.drives = motors.map(|m| m.map(|m| Drive::new(m, f64::INFINITY)));
    config.sensors = [Sensor {
        resolution: 2.0 * core::f64::consts::PI / 65536.0,
        position_noise: 0.0,
        velocity_noise: 1e-3,
    }; N];
    config.seed = seed;
    config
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

/// Runs `iterations` iterations of `law`, with ILC on top when `ilc` is
/// given (its learned input restored from and saved to `persistence` when
/// given); each iteration sees new sensor noise (`seed + j`).
/// `progress(j)` is called after iteration j.
#[allow(clippy::too_many_arguments)]
pub fn simulate<const N: usize, M, D, T, F>(
    law: VoltageDrive<Scheme<N>, N>,
    ilc: Option<&IlcSetup<N>>,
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
    let mut out = Vec::with_capacity(iterations);
    let Some(ilc) = ilc else {
        let mut law = law;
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
    let learning = Learning::new(ilc.law).with_filter(ilc.filter);
    let mut law = VoltageDrive {
        law: IlcControl::new(law.law, learning, memory).map_err(SimulateError::Ilc)?,
        back_emf: law.back_emf,
        compensate: law.compensate,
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
