//! The iterations of a law against the in-process plant, with optional ILC
//! on top (the loop of `rtarm simulate`; the law comes from the setup
//! stage, `rtarm_config::setup`).

use rtarm_config::setup::IlcSetup;
use rtarm_core::control::{Scheme, VoltageDrive};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::{Convergence, GuardReport, IlcControl, IlcError, IlcGuard, IlcMemory, Learning};
use rtarm_plant::{Plant, RunOptions, RunResult, run};

/// One iteration of a simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationOutcome<const N: usize> {
    /// The run.
    pub result: RunResult<N>,
    /// The ILC memory's verdict (None without ILC).
    pub convergence: Option<Convergence>,
    /// The guard's verdict (None without ILC or unguarded).
    pub guard: Option<GuardReport>,
}

/// Where the learned ILC input lives between runs: restored from `path`
/// before the first iteration when the file exists (it must have been
/// learned on the same `trajectory` and shape), saved after the last.
#[derive(Clone, Copy, Debug)]
pub struct IlcPersistence<'p> {
    /// The memory file (see [`rtarm_config::ilc_store`]).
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
    Store(rtarm_config::ilc_store::StoreError),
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
                guard: None,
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
    let mut guard_storage = vec![
        0.0;
        if ilc.guard.is_some() {
            IlcGuard::required_len(N, samples)
        } else {
            0
        }
    ];
    let mut guard = match ilc.guard {
        Some(config) => {
            Some(IlcGuard::new(&mut guard_storage, N, samples, config).map_err(SimulateError::Ilc)?)
        }
        None => None,
    };
    if let Some(p) = persistence
        && p.path.exists()
    {
        match guard.as_mut() {
            Some(g) => rtarm_config::ilc_store::restore_with_guard(p.path, &mut memory, g, p.trajectory),
            None => rtarm_config::ilc_store::restore(p.path, &mut memory, p.trajectory),
        }
        .map_err(SimulateError::Store)?;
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
        let report = match guard.as_mut() {
            Some(g) => law.law.end_iteration_guarded(g),
            None => law.law.end_iteration(),
        };
        out.push(IterationOutcome {
            result,
            convergence: Some(if failed {
                Convergence::Diverging
            } else {
                report.convergence
            }),
            guard: report.guard,
        });
        progress(j);
        if failed {
            break;
        }
    }
    if let Some(p) = persistence {
        match guard.as_ref() {
            Some(g) => rtarm_config::ilc_store::save_with_guard(p.path, law.law.memory(), g, p.trajectory),
            None => rtarm_config::ilc_store::save(p.path, law.law.memory(), p.trajectory),
        }
        .map_err(SimulateError::Store)?;
    }
    Ok(out)
}
