//! Iterative learning control on top of any feedback law.
//!
//! Each iteration j runs the same trajectory; the learned feedforward
//! u_j(k) is added to the feedback law's torque at sample k, and the
//! errors are recorded. At the iteration boundary
//! ([`IlcControl::end_iteration`]) u is updated by
//!
//! - P-type with phase lead (seed 000 eq. 4.8): u_{j+1}(k) = u_j(k) + Φ e_j(k+l), or
//! - PD-type (seed 001 eq. 6): u_{k+1} = u_k + Λ ẽ_k + Γ ẽ̇_k,
//!
//! optionally followed by a zero-phase Q-filter. u lives in a
//! caller-provided buffer ([`IlcMemory`]), can be saved and restored, and
//! the iterations' system RMSE is watched for divergence ([`Convergence`]).
//! Over thousands of repetitions an [`IlcGuard`] keeps the best
//! repetition's input and reverts to it, lowers the gain, or freezes
//! learning when the error grows again.
//!
//! ```
//! use rtarm_core::ilc::{IlcMemory, Learning, LearningLaw};
//! let mut storage = [0.0; IlcMemory::required_len(2, 100)];
//! let mut memory = IlcMemory::new(&mut storage, 2, 100).unwrap();
//! memory.record(0, &[0.1, 0.0], &[0.0, 0.0]).unwrap();
//! let report = memory.end_iteration(&Learning::new(LearningLaw::phase_lead(4.5, 0)));
//! assert_eq!(report.samples, 1);
//! assert!((memory.input(0).unwrap()[0] - 0.45).abs() < 1e-15);
//! ```

mod guard;
mod law;
mod memory;

pub use guard::{GuardConfig, GuardEvent, GuardReport, GuardState, IlcGuard};
pub use law::{Learning, LearningLaw, QFilter};
pub use memory::{Convergence, IlcMemory, IterationReport};

use crate::control::{Command, ControlLaw, Reference, State, TorqueLimits, errors};
use crate::dynamics::Dynamics;
use crate::linalg::JointVector;

/// What went wrong with ILC storage or data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum IlcError {
    /// The storage slice is shorter than `needed` values.
    BufferTooSmall {
        /// Values required.
        needed: usize,
    },
    /// Zero joints or zero samples (or the size overflows).
    InvalidShape,
    /// More joints than [`crate::MAX_JOINTS`].
    TooManyJoints,
    /// A slice has the wrong length.
    LengthMismatch {
        /// Length required.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// A sample index beyond the memory's capacity.
    SampleOutOfRange,
    /// A [`GuardConfig`] whose numbers do not make sense
    /// ([`GuardConfig::is_valid`]).
    InvalidGuard,
}

impl core::fmt::Display for IlcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            IlcError::BufferTooSmall { needed } => write!(f, "ILC buffer too small: {needed} values needed"),
            IlcError::InvalidShape => write!(f, "ILC memory needs at least one joint and one sample"),
            IlcError::TooManyJoints => write!(f, "too many joints for ILC"),
            IlcError::LengthMismatch { expected, found } => {
                write!(f, "length mismatch: expected {expected}, found {found}")
            }
            IlcError::SampleOutOfRange => write!(f, "sample index beyond the ILC memory"),
            IlcError::InvalidGuard => write!(
                f,
                "ILC guard: margin > 1, strikes >= 1, 0 < gain factor < 1, 0 < gain floor <= 1, hard bound > margin"
            ),
        }
    }
}

/// A feedback law plus learned feedforward: τ(k) = law(k) + u_j(k)
/// (seed 001 eq. 5 with the PD as `law`; seed 000 with the passivity-based
/// law). The sum is saturated against the law's limits.
///
/// Samples are counted by calls to [`ControlLaw::torque`]; sample k of
/// every iteration must correspond to the same reference time. Past the
/// memory's capacity u = 0 and nothing is recorded
/// ([`IlcControl::overflowed`]).
#[derive(Debug)]
pub struct IlcControl<L, S, const N: usize> {
    /// The feedback law.
    pub law: L,
    /// The update law, Q-filter and divergence rule.
    pub learning: Learning,
    memory: IlcMemory<S>,
    sample: usize,
    overflowed: bool,
}

impl<L: ControlLaw<N>, S: AsRef<[f64]> + AsMut<[f64]>, const N: usize> IlcControl<L, S, N> {
    /// Wraps `law`; `memory` must have N joints.
    pub fn new(law: L, learning: Learning, memory: IlcMemory<S>) -> Result<Self, IlcError> {
        if memory.joints() != N {
            return Err(IlcError::LengthMismatch {
                expected: N,
                found: memory.joints(),
            });
        }
        Ok(IlcControl {
            law,
            learning,
            memory,
            sample: 0,
            overflowed: false,
        })
    }

    /// The memory (to save it, or to read the convergence).
    pub fn memory(&self) -> &IlcMemory<S> {
        &self.memory
    }

    /// The memory, mutably (to restore it).
    pub fn memory_mut(&mut self) -> &mut IlcMemory<S> {
        &mut self.memory
    }

    /// Gives the memory back.
    pub fn into_memory(self) -> IlcMemory<S> {
        self.memory
    }

    /// Samples run in this iteration.
    pub fn sample(&self) -> usize {
        self.sample
    }

    /// Whether this iteration ran past the memory's capacity.
    pub fn overflowed(&self) -> bool {
        self.overflowed
    }

    /// Ends the iteration: updates u, resets the feedback law's state
    /// (integrators) and the sample counter.
    ///
    /// # Real-time
    /// See [`IlcMemory::end_iteration`]; call between iterations.
    pub fn end_iteration(&mut self) -> IterationReport {
        let report = self.memory.end_iteration(&self.learning);
        self.law.reset();
        self.sample = 0;
        self.overflowed = false;
        report
    }

    /// [`IlcControl::end_iteration`] under `guard` ([`IlcGuard::end_iteration`]).
    ///
    /// # Real-time
    /// See [`IlcGuard::end_iteration`]; call between iterations.
    pub fn end_iteration_guarded<G: AsRef<[f64]> + AsMut<[f64]>>(
        &mut self,
        guard: &mut IlcGuard<G>,
    ) -> IterationReport {
        let report = guard.end_iteration(&mut self.memory, &self.learning);
        self.law.reset();
        self.sample = 0;
        self.overflowed = false;
        report
    }
}

impl<L: ControlLaw<N>, S: AsRef<[f64]> + AsMut<[f64]>, const N: usize> ControlLaw<N> for IlcControl<L, S, N> {
    /// # Real-time
    /// The wrapped law's cost plus O(N); no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        dt: f64,
    ) -> Command<N> {
        let feedback = self.law.torque(model, reference, measured, dt);
        let k = self.sample;
        let learned = match self.memory.input(k) {
            Some(u) => JointVector::<N>::from_fn(|i, _| u.get(i).copied().unwrap_or(0.0)),
            None => {
                self.overflowed = true;
                JointVector::zeros()
            }
        };
        let (e, ed) = errors(reference, measured);
        if self.memory.record(k, e.as_slice(), ed.as_slice()).is_err() {
            self.overflowed = true;
        }
        self.sample = self.sample.saturating_add(1);
        // seed 001 eq. 5: τ_k = K_p q̃_k + K_d q̃̇_k + u_k (feedback law + learned input)
        self.law.limits().apply(feedback.requested + learned)
    }

    fn limits(&self) -> &TorqueLimits<N> {
        self.law.limits()
    }

    fn reset(&mut self) {
        self.law.reset();
        self.sample = 0;
        self.overflowed = false;
    }
}
