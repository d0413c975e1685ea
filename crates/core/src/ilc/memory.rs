//! [`IlcMemory`]: the learned input and the current iteration's errors, in
//! caller-provided storage.

use super::IlcError;
use super::law::{Learning, LearningLaw, QFilter};
use crate::model::MAX_JOINTS;

/// How the iterations are going, judged on the system RMSE (seed 000
/// eq. 5.2) of each iteration against the previous one and the best one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Convergence {
    /// No iteration finished yet.
    NotStarted,
    /// One iteration finished; nothing to compare with.
    First,
    /// The error fell since the previous iteration.
    Converging,
    /// The error did not fall, but is within the divergence ratio of the best.
    Stalled,
    /// The error exceeds the divergence ratio times the best, or is not finite.
    Diverging,
}

impl Convergence {
    /// Lower-case name: `not-started`, `first`, `converging`, `stalled`,
    /// `diverging` (what reports print).
    pub const fn name(self) -> &'static str {
        match self {
            Convergence::NotStarted => "not-started",
            Convergence::First => "first",
            Convergence::Converging => "converging",
            Convergence::Stalled => "stalled",
            Convergence::Diverging => "diverging",
        }
    }
}

/// What [`IlcMemory::end_iteration`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterationReport {
    /// Index of the iteration that just ended (0 for the first).
    pub iteration: u32,
    /// Samples recorded in it.
    pub samples: usize,
    /// Its system RMSE: Σ over joints of the position-error RMSE (rad).
    pub system_rmse: f64,
    /// The verdict.
    pub convergence: Convergence,
    /// Whether u was updated (false when frozen or nothing was recorded).
    pub updated: bool,
    /// The guard's verdict, when the iteration ended under an
    /// [`super::IlcGuard`].
    pub guard: Option<super::GuardReport>,
}

/// How an iteration ends for the learned input (chosen by the guard).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Outcome {
    /// The learning law with its gains scaled by this, then the Q-filter.
    Update(f64),
    /// u replaced by the guard's best input.
    Revert,
    /// u kept as it is.
    Hold,
}

/// Learned feedforward u (joints × samples) plus the position and velocity
/// errors recorded during the current iteration, all in one caller-provided
/// storage `S` of at least [`IlcMemory::required_len`] values: a borrowed
/// `&mut [f64]` (or array) here, an owned `Vec<f64>` where there is an
/// allocator (like smoltcp's managed buffers).
///
/// Layout (sample-major, so one cycle touches one contiguous row):
/// `[u | e | ė]`, each `samples × joints`, element (k, j) at `k * joints + j`.
/// Only `u` is state that survives iterations; [`IlcMemory::as_slice`] and
/// [`IlcMemory::load_from`] save and restore it.
///
/// A trajectory shorter than `samples` uses the first samples only; an
/// iteration's length is the highest sample recorded + 1.
#[derive(Debug)]
pub struct IlcMemory<S> {
    storage: S,
    joints: usize,
    samples: usize,
    recorded: usize,
    iteration: u32,
    best: f64,
    last: f64,
    convergence: Convergence,
}

impl IlcMemory<()> {
    /// Values of storage needed for `joints` × `samples`.
    pub const fn required_len(joints: usize, samples: usize) -> usize {
        3 * joints * samples
    }
}

impl<S: AsRef<[f64]> + AsMut<[f64]>> IlcMemory<S> {
    /// Takes `storage` (zeroed here) for `joints` ≤ [`MAX_JOINTS`] and
    /// `samples` ≥ 1.
    pub fn new(mut storage: S, joints: usize, samples: usize) -> Result<Self, IlcError> {
        if joints == 0 || samples == 0 {
            return Err(IlcError::InvalidShape);
        }
        if joints > MAX_JOINTS {
            return Err(IlcError::TooManyJoints);
        }
        let needed = joints
            .checked_mul(samples)
            .and_then(|n| n.checked_mul(3))
            .ok_or(IlcError::InvalidShape)?;
        if storage.as_ref().len() < needed {
            return Err(IlcError::BufferTooSmall { needed });
        }
        storage.as_mut()[..needed].fill(0.0);
        Ok(IlcMemory {
            storage,
            joints,
            samples,
            recorded: 0,
            iteration: 0,
            best: f64::INFINITY,
            last: f64::INFINITY,
            convergence: Convergence::NotStarted,
        })
    }

    /// Joints per sample.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Capacity in samples.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Samples recorded in the current iteration.
    pub fn recorded(&self) -> usize {
        self.recorded
    }

    /// Iterations finished.
    pub fn iteration(&self) -> u32 {
        self.iteration
    }

    /// The latest verdict.
    pub fn convergence(&self) -> Convergence {
        self.convergence
    }

    fn span(&self) -> usize {
        self.joints * self.samples
    }

    /// `[u | e | ė]`: the part of the storage in use.
    fn data(&self) -> &[f64] {
        let n = 3 * self.span();
        &self.storage.as_ref()[..n]
    }

    fn data_mut(&mut self) -> &mut [f64] {
        let n = 3 * self.span();
        &mut self.storage.as_mut()[..n]
    }

    /// The learned input u_j(k) for sample `k` (one value per joint), or
    /// `None` beyond the capacity.
    ///
    /// # Real-time
    /// O(1), no allocation, no panics.
    pub fn input(&self, k: usize) -> Option<&[f64]> {
        if k >= self.samples {
            return None;
        }
        self.data().get(k * self.joints..(k + 1) * self.joints)
    }

    /// Records the errors e_j(k) = q_d − q and ė_j(k) of sample `k`.
    ///
    /// # Real-time
    /// O(joints), no allocation, no panics.
    pub fn record(&mut self, k: usize, error: &[f64], error_rate: &[f64]) -> Result<(), IlcError> {
        if k >= self.samples {
            return Err(IlcError::SampleOutOfRange);
        }
        if error.len() != self.joints || error_rate.len() != self.joints {
            return Err(IlcError::LengthMismatch {
                expected: self.joints,
                found: error.len().min(error_rate.len()),
            });
        }
        let (span, joints) = (self.span(), self.joints);
        let row = k * joints;
        let data = self.data_mut();
        data[span + row..span + row + joints].copy_from_slice(error);
        data[2 * span + row..2 * span + row + joints].copy_from_slice(error_rate);
        self.recorded = self.recorded.max(k + 1);
        Ok(())
    }

    /// System RMSE of the errors recorded in the current iteration (seed
    /// 000 eq. 5.2; 0 before a sample is recorded).
    ///
    /// # Real-time
    /// O(joints × recorded), no allocation, no panics.
    pub fn recorded_system_rmse(&self) -> f64 {
        if self.recorded == 0 {
            return 0.0;
        }
        let span = self.span();
        let n = self.recorded as f64;
        let mut total = 0.0;
        for j in 0..self.joints {
            let mut sum = 0.0;
            for k in 0..self.recorded {
                let e = self.data()[span + k * self.joints + j];
                sum += e * e;
            }
            // seed 000 eq. 5.1 per joint, summed as eq. 5.2
            total += libm::sqrt(sum / n);
        }
        total
    }

    /// Ends the iteration: judges convergence, applies the learning law and
    /// the Q-filter to u over the recorded length, clears the errors.
    ///
    /// # Real-time
    /// O(joints × recorded × (1 + Q width)), no allocation, no panics. Call
    /// it between iterations (for 3 joints × 1000 samples it is a few
    /// thousand multiply-adds).
    pub fn end_iteration(&mut self, learning: &Learning) -> IterationReport {
        self.finish_iteration(learning, Outcome::Update(1.0), &[])
    }

    /// [`IlcMemory::end_iteration`] with the guard's `outcome`; `best` is
    /// the guard's best input (used by [`Outcome::Revert`], same length as u).
    pub(super) fn finish_iteration(
        &mut self,
        learning: &Learning,
        outcome: Outcome,
        best: &[f64],
    ) -> IterationReport {
        let length = self.recorded;
        if length == 0 {
            return IterationReport {
                iteration: self.iteration,
                samples: 0,
                system_rmse: 0.0,
                convergence: self.convergence,
                updated: false,
                guard: None,
            };
        }
        let rmse = self.recorded_system_rmse();
        self.convergence = if !rmse.is_finite() {
            Convergence::Diverging
        } else if self.iteration == 0 || !self.best.is_finite() {
            Convergence::First
        } else if rmse > learning.divergence_ratio * self.best {
            Convergence::Diverging
        } else if rmse < self.last {
            Convergence::Converging
        } else {
            Convergence::Stalled
        };
        if rmse.is_finite() && rmse < self.best {
            self.best = rmse;
        }
        self.last = rmse;
        let frozen = learning.freeze_when_diverging && self.convergence == Convergence::Diverging;
        let updated = match outcome {
            Outcome::Update(scale) if !frozen => {
                self.update(&learning.law.scaled(scale), length);
                self.filter(&learning.filter, length);
                true
            }
            Outcome::Revert => {
                let span = self.span();
                if best.len() == span {
                    self.data_mut()[..span].copy_from_slice(best);
                }
                false
            }
            Outcome::Update(_) | Outcome::Hold => false,
        };
        let span = self.span();
        self.data_mut()[span..].fill(0.0);
        self.recorded = 0;
        let report = IterationReport {
            iteration: self.iteration,
            samples: length,
            system_rmse: rmse,
            convergence: self.convergence,
            updated,
            guard: None,
        };
        self.iteration = self.iteration.saturating_add(1);
        report
    }

    fn update(&mut self, law: &LearningLaw, length: usize) {
        let (joints, span) = (self.joints, self.span());
        let (u, rest) = self.data_mut().split_at_mut(span);
        let (e, ed) = rest.split_at_mut(span);
        for j in 0..joints {
            for k in 0..length {
                let delta = match law {
                    LearningLaw::PhaseLead { gain, lead } => {
                        let ahead = (k + lead[j]).min(length - 1);
                        // seed 000 eq. 4.8: u_{j+1}(k) = u_j(k) + Φ e_j(k + l)
                        gain[j] * e[ahead * joints + j]
                    }
                    LearningLaw::PdType { lambda, gamma } => {
                        // seed 001 eq. 6: u_{k+1} = u_k + Λ ẽ_k + Γ ẽ̇_k
                        lambda[j] * e[k * joints + j] + gamma[j] * ed[k * joints + j]
                    }
                };
                u[k * joints + j] += delta;
            }
        }
    }

    fn filter(&mut self, filter: &QFilter, length: usize) {
        let (joints, span) = (self.joints, self.span());
        let (u, rest) = self.data_mut().split_at_mut(span);
        match *filter {
            QFilter::None => {}
            QFilter::ForwardBackward { .. } | QFilter::ForwardBackwardPerJoint { .. } => {
                for j in 0..joints {
                    let alpha = match *filter {
                        QFilter::ForwardBackwardPerJoint { alpha } => alpha[j],
                        QFilter::ForwardBackward { alpha } => alpha,
                        _ => 0.0,
                    };
                    let a = alpha.clamp(0.0, 0.999_999);
                    // Q(e^{iθ}) = (1 − α)² / (1 − 2α cos θ + α²): forward then backward, zero phase.
                    for k in 1..length {
                        u[k * joints + j] = a * u[(k - 1) * joints + j] + (1.0 - a) * u[k * joints + j];
                    }
                    for k in (0..length - 1).rev() {
                        u[k * joints + j] = a * u[(k + 1) * joints + j] + (1.0 - a) * u[k * joints + j];
                    }
                }
            }
            QFilter::MovingAverage { half_width } => {
                // The error rows are consumed already: use them as scratch.
                let scratch = &mut rest[..span];
                scratch[..length * joints].copy_from_slice(&u[..length * joints]);
                for j in 0..joints {
                    for k in 0..length {
                        let lo = k.saturating_sub(half_width);
                        let hi = (k + half_width).min(length - 1);
                        let mut sum = 0.0;
                        for m in lo..=hi {
                            sum += scratch[m * joints + j];
                        }
                        u[k * joints + j] = sum / (hi - lo + 1) as f64;
                    }
                }
            }
        }
    }

    /// The learned input u, `samples × joints`, sample-major: what to save.
    pub fn as_slice(&self) -> &[f64] {
        &self.data()[..self.span()]
    }

    /// Restores u saved by [`IlcMemory::as_slice`] (same shape), and starts
    /// a fresh iteration count and convergence history.
    pub fn load_from(&mut self, saved: &[f64]) -> Result<(), IlcError> {
        let span = self.span();
        if saved.len() != span {
            return Err(IlcError::LengthMismatch {
                expected: span,
                found: saved.len(),
            });
        }
        let data = self.data_mut();
        data[..span].copy_from_slice(saved);
        data[span..].fill(0.0);
        self.recorded = 0;
        self.iteration = 0;
        self.best = f64::INFINITY;
        self.last = f64::INFINITY;
        self.convergence = Convergence::NotStarted;
        Ok(())
    }

    /// Forgets everything learned.
    pub fn clear(&mut self) {
        self.data_mut().fill(0.0);
        self.recorded = 0;
        self.iteration = 0;
        self.best = f64::INFINITY;
        self.last = f64::INFINITY;
        self.convergence = Convergence::NotStarted;
    }
}
