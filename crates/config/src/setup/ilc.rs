//! ILC on top of the law: the learning law with its defaults resolved from
//! the gains (seed 000 eq. 4.8, seed 001 eq. 6).

use rtarm_core::ilc::{GuardConfig, LearningLaw, QFilter};
use rtarm_core::linalg::JointVector;
use serde::Serialize;

use super::SetupError;
use super::gains::{ResolvedGains, per_joint};

/// Which learning law.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IlcKind {
    /// P-type with phase lead, u += Φ e(k + l) (seed 000 eq. 4.8).
    PType,
    /// PD-type, u += Λ e + Γ ė (seed 001 eq. 6).
    PdType,
}

impl IlcKind {
    /// `p-type` or `pd-type`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "p-type" => Some(IlcKind::PType),
            "pd-type" => Some(IlcKind::PdType),
            _ => None,
        }
    }
}

/// What the front end asks for; `None`s take the defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct IlcChoice {
    /// The law.
    pub kind: IlcKind,
    /// Φ (p-type) or Λ (pd-type), joint torque units; one or one per joint.
    pub gain: Option<Vec<f64>>,
    /// Γ (pd-type).
    pub gain_d: Option<Vec<f64>>,
    /// l (p-type), samples.
    pub lead: Option<usize>,
    /// Zero-phase Q-filter pole α ∈ [0, 1).
    pub filter: Option<f64>,
    /// Guard the learned input ([`rtarm_core::ilc::IlcGuard`] with
    /// [`GuardConfig::DEFAULT`]); `false`: learn unguarded.
    pub guard: bool,
    /// Design what is not given (the Q-filter, and the gain and lead of
    /// the p-type law) for monotonic convergence (`setup::design`);
    /// `false`: the fixed defaults below.
    pub design: bool,
}

impl IlcChoice {
    /// `kind` with every default: designed, guarded.
    pub fn new(kind: IlcKind) -> Self {
        IlcChoice {
            kind,
            gain: None,
            gain_d: None,
            lead: None,
            filter: None,
            guard: true,
            design: true,
        }
    }
}

/// The ILC law on top, as reported (`rtarm simulate --json` "ilc").
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IlcReport {
    /// Law and its equation.
    pub law: String,
    /// Φ or Λ per joint.
    pub gain: Vec<f64>,
    /// Γ per joint (pd-type), else empty.
    pub gain_d: Vec<f64>,
    /// Phase lead (p-type), else 0.
    pub lead: usize,
    /// Q-filter pole.
    pub filter: Option<f64>,
    /// The guard, in words (None: unguarded).
    pub guard: Option<String>,
    /// What the design chose and why (None: design off).
    pub design: Option<String>,
}

/// The guard's settings in words, as reports print them.
pub fn describe_guard(g: &GuardConfig) -> String {
    format!(
        "best input kept; {} repetitions in a row above {}x the best RMSE revert to it and scale the \
         gain by {} (floor {}); above {}x the best learning freezes",
        g.strikes, g.margin, g.gain_factor, g.min_gain_scale, g.freeze_ratio
    )
}

/// The ILC law, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct IlcSetup<const N: usize> {
    /// The update law.
    pub law: LearningLaw,
    /// The Q-filter.
    pub filter: QFilter,
    /// The guard around the learned input (None: unguarded).
    pub guard: Option<GuardConfig>,
    /// What to print.
    pub report: IlcReport,
}

/// Defaults: Φ = K_p and l = round(2 / (ω T)); Λ = 0.034 K_p, Γ = 0.1 K_d
/// (seed 001's ratios Λ/K_p, Γ/K_d), with K in joint torque units.
pub(super) fn resolve<const N: usize>(
    choice: &IlcChoice,
    gains: &ResolvedGains<N>,
    period: f64,
    arm: &str,
) -> Result<IlcSetup<N>, SetupError> {
    let filter = match choice.filter {
        None => QFilter::None,
        Some(a) if (0.0..1.0).contains(&a) => QFilter::ForwardBackward { alpha: a },
        Some(a) => return Err(SetupError::BadFilter(a)),
    };
    let gain = |v: &Option<Vec<f64>>, what: &'static str, default: JointVector<N>| match v {
        Some(v) => per_joint::<N>(what, v, arm),
        None => Ok(default),
    };
    let (law, report) = match choice.kind {
        IlcKind::PType => {
            if choice.gain_d.is_some() {
                return Err(SetupError::GainDWithPType);
            }
            let g = gain(&choice.gain, "ILC gain", gains.torque_kp)?;
            let lead = choice
                .lead
                .unwrap_or_else(|| (2.0 / (gains.omega * period)).round() as usize);
            let law = LearningLaw::phase_lead_per_joint(g.as_slice(), &[lead; N]).map_err(SetupError::Ilc)?;
            let report = IlcReport {
                law: "p-type (seed 000 eq. 4.8)".into(),
                gain: g.as_slice().to_vec(),
                gain_d: Vec::new(),
                lead,
                filter: choice.filter,
                guard: None,
                design: None,
            };
            (law, report)
        }
        IlcKind::PdType => {
            if choice.lead.is_some() {
                return Err(SetupError::LeadWithPdType);
            }
            let l = gain(&choice.gain, "ILC gain", gains.torque_kp * 0.034)?;
            let g = gain(&choice.gain_d, "ILC gain_d", gains.torque_kd * 0.1)?;
            let law = LearningLaw::pd_type_per_joint(l.as_slice(), g.as_slice()).map_err(SetupError::Ilc)?;
            let report = IlcReport {
                law: "pd-type (seed 001 eq. 6)".into(),
                gain: l.as_slice().to_vec(),
                gain_d: g.as_slice().to_vec(),
                lead: 0,
                filter: choice.filter,
                guard: None,
                design: None,
            };
            (law, report)
        }
    };
    let guard = choice.guard.then_some(GuardConfig::DEFAULT);
    let mut report = report;
    report.guard = guard.as_ref().map(describe_guard);
    Ok(IlcSetup {
        law,
        filter,
        guard,
        report,
    })
}
