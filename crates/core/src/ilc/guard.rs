//! [`IlcGuard`]: keeps learning converged over thousands of repetitions.
//!
//! P- and PD-type ILC (seed 000 eq. 4.8, seed 001 eq. 6) converge for the
//! first tens of repetitions and then, on a real loop, often diverge
//! slowly: whatever |1 − L·P| > 1 at high frequencies (noise, unmodelled
//! dynamics, the lead past the phase it compensates) grows a little every
//! repetition until it dominates. The guard watches each repetition's
//! system RMSE (seed 000 eq. 5.2) and
//!
//! - keeps the input of the best repetition so far (in caller storage),
//! - counts a *strike* when the RMSE exceeds `margin` × the best; after
//!   `strikes` in a row it *reverts* u to the best input and multiplies
//!   the learning gain by `gain_factor`,
//! - *freezes* learning (u held at the best input; the program goes on)
//!   when the RMSE exceeds `freeze_ratio` × the best or is not finite, or
//!   when the gain would fall below `min_gain_scale`.
//!
//! Its state (best input, best RMSE, gain scale, strikes, frozen) can be
//! saved and restored with the learned input ([`IlcGuard::state`],
//! [`IlcGuard::restore`]).

use super::IlcError;
use super::law::Learning;
use super::memory::{IlcMemory, IterationReport, Outcome};
use crate::model::MAX_JOINTS;

/// When the guard strikes, reverts and freezes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardConfig {
    /// A repetition whose RMSE exceeds `margin` × the best is a strike (> 1).
    pub margin: f64,
    /// Strikes in a row that revert to the best input (≥ 1).
    pub strikes: u32,
    /// The learning gain is multiplied by this on each revert, in (0, 1).
    pub gain_factor: f64,
    /// Learning freezes when the gain scale would fall below this.
    pub min_gain_scale: f64,
    /// Hard bound: an RMSE above `freeze_ratio` × the best freezes
    /// learning at once (> `margin`).
    pub freeze_ratio: f64,
}

impl GuardConfig {
    /// margin 1.2, 3 strikes, gain × 0.5 per revert down to 1/64, hard
    /// bound 4 × the best: the ones `rtarm simulate` and rtarmd use.
    pub const DEFAULT: GuardConfig = GuardConfig {
        margin: 1.2,
        strikes: 3,
        gain_factor: 0.5,
        min_gain_scale: 1.0 / 64.0,
        freeze_ratio: 4.0,
    };

    /// Whether the numbers make sense (finite, margin > 1, strikes ≥ 1,
    /// 0 < factor < 1, 0 < min scale ≤ 1, hard bound > margin).
    pub fn is_valid(&self) -> bool {
        self.margin.is_finite()
            && self.margin > 1.0
            && self.strikes >= 1
            && self.gain_factor > 0.0
            && self.gain_factor < 1.0
            && self.min_gain_scale > 0.0
            && self.min_gain_scale <= 1.0
            && self.freeze_ratio.is_finite()
            && self.freeze_ratio > self.margin
    }
}

impl Default for GuardConfig {
    fn default() -> Self {
        GuardConfig::DEFAULT
    }
}

/// What the guard did at the end of a repetition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuardEvent {
    /// The best repetition so far: its input is kept; learning goes on.
    Best,
    /// Within the margin of the best: learning goes on.
    Within,
    /// Above the margin (strike n of k); learning goes on.
    Strike(u32),
    /// k strikes in a row: u is back to the best input, the gain lowered.
    Reverted,
    /// The hard bound (or the gain floor) was hit: u is back to the best
    /// input and learning stops; the input is held from now on.
    Frozen,
    /// Frozen before: the input is held, nothing learned.
    Held,
}

impl GuardEvent {
    /// Lower-case name: `best`, `within`, `strike`, `reverted`, `frozen`,
    /// `held` (what reports print).
    pub const fn name(self) -> &'static str {
        match self {
            GuardEvent::Best => "best",
            GuardEvent::Within => "within",
            GuardEvent::Strike(_) => "strike",
            GuardEvent::Reverted => "reverted",
            GuardEvent::Frozen => "frozen",
            GuardEvent::Held => "held",
        }
    }

    /// Whether the guard acted (reverted or froze) on this repetition.
    pub const fn acted(self) -> bool {
        matches!(self, GuardEvent::Reverted | GuardEvent::Frozen)
    }
}

/// The guard's verdict on one repetition, in its [`IterationReport`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardReport {
    /// What it did.
    pub event: GuardEvent,
    /// The best system RMSE so far (rad).
    pub best_rmse: f64,
    /// The gain scale for the next update (1 until the first revert).
    pub gain_scale: f64,
    /// Reverts so far.
    pub reverts: u32,
}

/// The guard's scalar state, to save with the learned input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardState {
    /// The best system RMSE so far (∞: none yet).
    pub best_rmse: f64,
    /// The learning gain's scale now.
    pub gain_scale: f64,
    /// Strikes in a row now.
    pub strikes: u32,
    /// Reverts so far.
    pub reverts: u32,
    /// Whether learning is frozen.
    pub frozen: bool,
}

impl GuardState {
    /// Nothing seen yet: best ∞, gain scale 1, not frozen.
    pub const FRESH: GuardState = GuardState {
        best_rmse: f64::INFINITY,
        gain_scale: 1.0,
        strikes: 0,
        reverts: 0,
        frozen: false,
    };
}

/// The guard around an [`IlcMemory`]'s learned input: see the module docs.
/// The best input lives in caller storage `S` of at least
/// [`IlcGuard::required_len`] values (samples × joints, the layout of
/// [`IlcMemory::as_slice`]).
#[derive(Debug)]
pub struct IlcGuard<S> {
    storage: S,
    span: usize,
    config: GuardConfig,
    state: GuardState,
}

impl IlcGuard<()> {
    /// Values of storage needed for `joints` × `samples`.
    pub const fn required_len(joints: usize, samples: usize) -> usize {
        joints * samples
    }
}

impl<S: AsRef<[f64]> + AsMut<[f64]>> IlcGuard<S> {
    /// Takes `storage` (zeroed here) for a memory of `joints` × `samples`.
    pub fn new(mut storage: S, joints: usize, samples: usize, config: GuardConfig) -> Result<Self, IlcError> {
        if joints == 0 || samples == 0 {
            return Err(IlcError::InvalidShape);
        }
        if joints > MAX_JOINTS {
            return Err(IlcError::TooManyJoints);
        }
        let span = joints.checked_mul(samples).ok_or(IlcError::InvalidShape)?;
        if storage.as_ref().len() < span {
            return Err(IlcError::BufferTooSmall { needed: span });
        }
        if !config.is_valid() {
            return Err(IlcError::InvalidGuard);
        }
        storage.as_mut()[..span].fill(0.0);
        Ok(IlcGuard {
            storage,
            span,
            config,
            state: GuardState::FRESH,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &GuardConfig {
        &self.config
    }

    /// The scalar state (to save).
    pub fn state(&self) -> GuardState {
        self.state
    }

    /// The best repetition's input (samples × joints; zero before one).
    pub fn best_input(&self) -> &[f64] {
        &self.storage.as_ref()[..self.span]
    }

    /// Puts back a state and best input saved from [`IlcGuard::state`] and
    /// [`IlcGuard::best_input`].
    pub fn restore(&mut self, best: &[f64], state: GuardState) -> Result<(), IlcError> {
        if best.len() != self.span {
            return Err(IlcError::LengthMismatch {
                expected: self.span,
                found: best.len(),
            });
        }
        self.storage.as_mut()[..self.span].copy_from_slice(best);
        self.state = state;
        Ok(())
    }

    /// Forgets the best input and starts fresh (gain scale 1, not frozen).
    pub fn clear(&mut self) {
        self.storage.as_mut()[..self.span].fill(0.0);
        self.state = GuardState::FRESH;
    }

    /// Ends the iteration of `memory` under the guard: judges the
    /// repetition's RMSE against the best, then updates u with the
    /// learning gain scaled by the guard's scale, or reverts u to the best
    /// input, or holds it; the verdict is in the report's `guard`.
    ///
    /// # Real-time
    /// [`IlcMemory::end_iteration`]'s cost plus one copy of u (samples ×
    /// joints) when the repetition is the best or a revert; no allocation,
    /// no panics. Call between iterations.
    pub fn end_iteration<M: AsRef<[f64]> + AsMut<[f64]>>(
        &mut self,
        memory: &mut IlcMemory<M>,
        learning: &Learning,
    ) -> IterationReport {
        if memory.recorded() == 0 || memory.as_slice().len() != self.span {
            return memory.end_iteration(learning);
        }
        let rmse = memory.recorded_system_rmse();
        let c = self.config;
        let s = &mut self.state;
        let has_best = s.best_rmse.is_finite();
        let (event, outcome) = if s.frozen {
            (GuardEvent::Held, Outcome::Hold)
        } else if !rmse.is_finite() || (has_best && rmse > c.freeze_ratio * s.best_rmse) {
            // Hard bound: back to the best input (zero before one) and stop learning.
            s.frozen = true;
            (GuardEvent::Frozen, Outcome::Revert)
        } else if rmse < s.best_rmse {
            s.best_rmse = rmse;
            s.strikes = 0;
            let best = &mut self.storage.as_mut()[..self.span];
            best.copy_from_slice(memory.as_slice());
            (GuardEvent::Best, Outcome::Update(s.gain_scale))
        } else if rmse > c.margin * s.best_rmse {
            s.strikes += 1;
            if s.strikes < c.strikes {
                (GuardEvent::Strike(s.strikes), Outcome::Update(s.gain_scale))
            } else {
                s.strikes = 0;
                s.reverts = s.reverts.saturating_add(1);
                let scale = s.gain_scale * c.gain_factor;
                if scale < c.min_gain_scale {
                    s.frozen = true;
                    (GuardEvent::Frozen, Outcome::Revert)
                } else {
                    s.gain_scale = scale;
                    (GuardEvent::Reverted, Outcome::Revert)
                }
            }
        } else {
            s.strikes = 0;
            (GuardEvent::Within, Outcome::Update(s.gain_scale))
        };
        let state = self.state;
        let mut report = memory.finish_iteration(learning, outcome, &self.storage.as_ref()[..self.span]);
        report.guard = Some(GuardReport {
            event,
            best_rmse: state.best_rmse,
            gain_scale: state.gain_scale,
            reverts: state.reverts,
        });
        report
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::ilc::LearningLaw;

    const J: usize = 1;
    const K: usize = 4;

    /// Runs one repetition whose error is `e` at every sample.
    fn repetition<M: AsRef<[f64]> + AsMut<[f64]>, G: AsRef<[f64]> + AsMut<[f64]>>(
        memory: &mut IlcMemory<M>,
        guard: &mut IlcGuard<G>,
        learning: &Learning,
        e: f64,
    ) -> IterationReport {
        for k in 0..K {
            memory.record(k, &[e], &[0.0]).unwrap();
        }
        guard.end_iteration(memory, learning)
    }

    fn parts() -> ([f64; 3 * J * K], [f64; J * K]) {
        ([0.0; 3 * J * K], [0.0; J * K])
    }

    #[test]
    fn the_best_input_is_kept_and_learning_scales_with_the_gain() {
        let (mut m, mut g) = parts();
        let mut memory = IlcMemory::new(&mut m[..], J, K).unwrap();
        let mut guard = IlcGuard::new(&mut g[..], J, K, GuardConfig::DEFAULT).unwrap();
        let learning = Learning::new(LearningLaw::phase_lead(1.0, 0));
        let r = repetition(&mut memory, &mut guard, &learning, 0.1);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Best);
        // The best is the input that produced the best RMSE (zero), not the update.
        assert!(guard.best_input().iter().all(|v| *v == 0.0));
        assert!((memory.input(0).unwrap()[0] - 0.1).abs() < 1e-15);
        let r = repetition(&mut memory, &mut guard, &learning, 0.05);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Best);
        assert!((guard.best_input()[0] - 0.1).abs() < 1e-15);
        assert!((guard.state().best_rmse - 0.05).abs() < 1e-15);
        // Within the margin: learning goes on at full gain.
        let r = repetition(&mut memory, &mut guard, &learning, 0.055);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Within);
        assert!((memory.input(0).unwrap()[0] - 0.205).abs() < 1e-12);
    }

    #[test]
    fn k_strikes_in_a_row_revert_to_the_best_input_and_halve_the_gain() {
        let (mut m, mut g) = parts();
        let mut memory = IlcMemory::new(&mut m[..], J, K).unwrap();
        let mut guard = IlcGuard::new(&mut g[..], J, K, GuardConfig::DEFAULT).unwrap();
        let learning = Learning::new(LearningLaw::phase_lead(1.0, 0));
        repetition(&mut memory, &mut guard, &learning, 0.1);
        repetition(&mut memory, &mut guard, &learning, 0.01); // best, u = 0.1 kept
        let events: [GuardEvent; 4] = core::array::from_fn(|_| {
            repetition(&mut memory, &mut guard, &learning, 0.02)
                .guard
                .unwrap()
                .event
        });
        // Strikes 1, 2, then the revert; a strike run broken by a good
        // repetition starts again.
        assert_eq!(
            events,
            [
                GuardEvent::Strike(1),
                GuardEvent::Strike(2),
                GuardEvent::Reverted,
                GuardEvent::Strike(1)
            ]
        );
        assert_eq!(guard.state().gain_scale, 0.5);
        assert_eq!(guard.state().reverts, 1);
        // After the revert u was the best input; the next update was at half gain.
        assert!((memory.input(0).unwrap()[0] - (0.1 + 0.5 * 0.02)).abs() < 1e-12);
        let r = repetition(&mut memory, &mut guard, &learning, 0.011);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Within);
        let r = repetition(&mut memory, &mut guard, &learning, 0.02);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Strike(1), "the run restarted");
    }

    #[test]
    fn the_hard_bound_freezes_the_best_input_and_holds_it() {
        let (mut m, mut g) = parts();
        let mut memory = IlcMemory::new(&mut m[..], J, K).unwrap();
        let mut guard = IlcGuard::new(&mut g[..], J, K, GuardConfig::DEFAULT).unwrap();
        let learning = Learning::new(LearningLaw::phase_lead(1.0, 0));
        repetition(&mut memory, &mut guard, &learning, 0.1);
        repetition(&mut memory, &mut guard, &learning, 0.01);
        let r = repetition(&mut memory, &mut guard, &learning, 0.05);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Frozen);
        assert!(!r.updated);
        assert!((memory.input(0).unwrap()[0] - 0.1).abs() < 1e-15);
        for e in [0.3, f64::NAN, 0.001] {
            let r = repetition(&mut memory, &mut guard, &learning, e);
            assert_eq!(r.guard.unwrap().event, GuardEvent::Held);
            assert!(!r.updated);
            assert!((memory.input(0).unwrap()[0] - 0.1).abs() < 1e-15);
        }
        assert!(guard.state().frozen);
        // A NaN repetition freezes a fresh guard too.
        let (mut m, mut g) = parts();
        let mut memory = IlcMemory::new(&mut m[..], J, K).unwrap();
        let mut guard = IlcGuard::new(&mut g[..], J, K, GuardConfig::DEFAULT).unwrap();
        let r = repetition(&mut memory, &mut guard, &learning, f64::NAN);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Frozen);
        assert!(memory.as_slice().iter().all(|v| *v == 0.0));
    }

    #[test]
    fn the_gain_floor_freezes_learning() {
        let (mut m, mut g) = parts();
        let mut memory = IlcMemory::new(&mut m[..], J, K).unwrap();
        let config = GuardConfig {
            strikes: 1,
            min_gain_scale: 0.3,
            ..GuardConfig::DEFAULT
        };
        let mut guard = IlcGuard::new(&mut g[..], J, K, config).unwrap();
        let learning = Learning::new(LearningLaw::phase_lead(1.0, 0));
        repetition(&mut memory, &mut guard, &learning, 0.01);
        let r = repetition(&mut memory, &mut guard, &learning, 0.02);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Reverted);
        let r = repetition(&mut memory, &mut guard, &learning, 0.02);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Frozen, "0.25 < 0.3");
        assert_eq!(guard.state().gain_scale, 0.5);
    }

    #[test]
    fn state_and_best_input_come_back_after_a_restore() {
        let (mut m, mut g) = parts();
        let mut memory = IlcMemory::new(&mut m[..], J, K).unwrap();
        let mut guard = IlcGuard::new(&mut g[..], J, K, GuardConfig::DEFAULT).unwrap();
        let learning = Learning::new(LearningLaw::phase_lead(1.0, 0));
        repetition(&mut memory, &mut guard, &learning, 0.1);
        repetition(&mut memory, &mut guard, &learning, 0.01);
        let (best, state) = (
            <[f64; J * K]>::try_from(guard.best_input()).unwrap(),
            guard.state(),
        );
        let (mut m2, mut g2) = parts();
        let mut memory2 = IlcMemory::new(&mut m2[..], J, K).unwrap();
        memory2.load_from(memory.as_slice()).unwrap();
        let mut guard2 = IlcGuard::new(&mut g2[..], J, K, GuardConfig::DEFAULT).unwrap();
        assert_eq!(
            guard2.restore(&best[1..], state),
            Err(IlcError::LengthMismatch {
                expected: 4,
                found: 3
            })
        );
        guard2.restore(&best, state).unwrap();
        // The first repetition after the restart is judged against the saved best.
        let r = repetition(&mut memory2, &mut guard2, &learning, 0.02);
        assert_eq!(r.guard.unwrap().event, GuardEvent::Strike(1));
    }

    #[test]
    fn bad_configurations_and_storage_are_refused() {
        let mut g = [0.0; 3];
        assert_eq!(
            IlcGuard::new(&mut g[..], J, K, GuardConfig::DEFAULT).unwrap_err(),
            IlcError::BufferTooSmall { needed: 4 }
        );
        let mut g = [0.0; 4];
        for bad in [
            GuardConfig {
                margin: 1.0,
                ..GuardConfig::DEFAULT
            },
            GuardConfig {
                strikes: 0,
                ..GuardConfig::DEFAULT
            },
            GuardConfig {
                gain_factor: 1.0,
                ..GuardConfig::DEFAULT
            },
            GuardConfig {
                freeze_ratio: 1.1,
                ..GuardConfig::DEFAULT
            },
        ] {
            assert!(IlcGuard::new(&mut g[..], J, K, bad).is_err(), "{bad:?}");
        }
    }
}
