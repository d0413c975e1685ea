//! Learning update laws and the zero-phase Q-filter.

use super::IlcError;
use crate::model::MAX_JOINTS;

/// How u_{j+1} is formed from u_j and the errors of iteration j.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LearningLaw {
    /// P-type with phase lead (seed 000 eq. 4.8):
    /// u_{j+1}(k) = u_j(k) + Φ e_j(k + l), per joint Φᵢ and lᵢ (samples).
    /// Near the end of the iteration, k + l is clamped to the last sample.
    PhaseLead {
        /// Φᵢ (N·m/rad); joints beyond the arm's are ignored.
        gain: [f64; MAX_JOINTS],
        /// lᵢ (samples).
        lead: [usize; MAX_JOINTS],
    },
    /// PD-type (seed 001 eq. 6): u_{k+1} = u_k + Λ ẽ_k + Γ ẽ̇_k, per joint.
    PdType {
        /// Λᵢ (N·m/rad).
        lambda: [f64; MAX_JOINTS],
        /// Γᵢ (N·m·s/rad).
        gamma: [f64; MAX_JOINTS],
    },
}

fn per_joint<T: Copy + Default>(values: &[T]) -> Result<[T; MAX_JOINTS], IlcError> {
    if values.len() > MAX_JOINTS {
        return Err(IlcError::TooManyJoints);
    }
    let mut out = [T::default(); MAX_JOINTS];
    out[..values.len()].copy_from_slice(values);
    Ok(out)
}

impl LearningLaw {
    /// Seed 000 Table 5.3: Φ = 4.5, l = 10 on every joint.
    pub const SEED_000: LearningLaw = LearningLaw::PhaseLead {
        gain: [4.5; MAX_JOINTS],
        lead: [10; MAX_JOINTS],
    };

    /// Seed 001 §4: Λ = 0.074, Γ = 0.0015 on every joint.
    pub const SEED_001: LearningLaw = LearningLaw::PdType {
        lambda: [0.074; MAX_JOINTS],
        gamma: [0.0015; MAX_JOINTS],
    };

    /// P-type with the same Φ and l on every joint.
    pub fn phase_lead(gain: f64, lead: usize) -> Self {
        LearningLaw::PhaseLead {
            gain: [gain; MAX_JOINTS],
            lead: [lead; MAX_JOINTS],
        }
    }

    /// P-type with per-joint Φ and l (at most [`MAX_JOINTS`] each).
    pub fn phase_lead_per_joint(gain: &[f64], lead: &[usize]) -> Result<Self, IlcError> {
        Ok(LearningLaw::PhaseLead {
            gain: per_joint(gain)?,
            lead: per_joint(lead)?,
        })
    }

    /// PD-type with the same Λ and Γ on every joint.
    pub fn pd_type(lambda: f64, gamma: f64) -> Self {
        LearningLaw::PdType {
            lambda: [lambda; MAX_JOINTS],
            gamma: [gamma; MAX_JOINTS],
        }
    }

    /// The same law with every learning gain (Φ, or Λ and Γ) times
    /// `scale`; the lead is kept. What the guard lowers the gain with.
    pub fn scaled(self, scale: f64) -> Self {
        match self {
            LearningLaw::PhaseLead { gain, lead } => LearningLaw::PhaseLead {
                gain: gain.map(|g| g * scale),
                lead,
            },
            LearningLaw::PdType { lambda, gamma } => LearningLaw::PdType {
                lambda: lambda.map(|l| l * scale),
                gamma: gamma.map(|g| g * scale),
            },
        }
    }

    /// PD-type with per-joint Λ and Γ.
    pub fn pd_type_per_joint(lambda: &[f64], gamma: &[f64]) -> Result<Self, IlcError> {
        Ok(LearningLaw::PdType {
            lambda: per_joint(lambda)?,
            gamma: per_joint(gamma)?,
        })
    }
}

/// A zero-phase low-pass Q applied to the learned input between
/// iterations: u_{j+1} = Q(u_j + L e_j). It bounds the learning bandwidth
/// so noise and unmodelled high-frequency dynamics are not learned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QFilter {
    /// No filtering.
    None,
    /// First-order IIR y_k = α y_{k−1} + (1 − α) x_k run forward, then
    /// backward over the result (zero phase), 0 ≤ α < 1.
    ForwardBackward {
        /// Pole α.
        alpha: f64,
    },
    /// [`QFilter::ForwardBackward`] with a pole per joint (what the
    /// learning-filter design of rtarm-config chooses).
    ForwardBackwardPerJoint {
        /// Pole αᵢ per joint; joints beyond the arm's are ignored.
        alpha: [f64; MAX_JOINTS],
    },
    /// Centred moving average over 2w + 1 samples (shrinking at the ends).
    MovingAverage {
        /// Half-width w (samples).
        half_width: usize,
    },
}

/// Everything the learning update needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Learning {
    /// The update law.
    pub law: LearningLaw,
    /// The Q-filter.
    pub filter: QFilter,
    /// An iteration whose system RMSE exceeds this ratio times the best so
    /// far is reported as [`super::Convergence::Diverging`].
    pub divergence_ratio: f64,
    /// Skip the update (keep u_j) while diverging.
    pub freeze_when_diverging: bool,
}

impl Learning {
    /// `law`, no Q-filter, divergence at 2× the best RMSE, never frozen.
    pub fn new(law: LearningLaw) -> Self {
        Learning {
            law,
            filter: QFilter::None,
            divergence_ratio: 2.0,
            freeze_when_diverging: false,
        }
    }

    /// The same with a Q-filter.
    pub fn with_filter(mut self, filter: QFilter) -> Self {
        self.filter = filter;
        self
    }
}
