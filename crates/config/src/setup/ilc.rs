//! ILC on top of the law: the learning law with its defaults resolved from
//! the gains (seed 000 eq. 4.8, seed 001 eq. 6).

use rtarm_core::ilc::{GuardConfig, LearningLaw, QFilter};
use rtarm_core::linalg::{JointMatrix, JointVector};
use serde::Serialize;

use super::SetupError;
use super::coupled::{self, ArmLoop};
use super::design::{self, JointLaw};
use super::gains::{ResolvedGains, per_joint};

/// What the learning-filter design needs of the loop ([`design`]): the
/// joints' inertia range along the program, at the home, the damping a
/// voltage drive adds, and the law's gain units.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopContext<const N: usize> {
    /// Lightest and heaviest mᵢ on the trajectory: the lightest is the
    /// effective 1/(M⁻¹)ᵢᵢ (a torque at joint i with the others free,
    /// the coupling a computed torque law leaves), the heaviest Mᵢᵢ.
    pub inertia: [JointVector<N>; 2],
    /// mᵢ at the home (the derived gains' inertia).
    pub home: JointVector<N>,
    /// M with the rotors at points along the program and the home: the
    /// coupled check ([`coupled`]).
    pub masses: Vec<JointMatrix<N>>,
    /// The back-emf k_t²/R at each joint (voltage drive; else zero).
    pub damping: JointVector<N>,
    /// Whether the law's gains are accelerations (the law multiplies by M).
    pub acceleration_units: bool,
    /// Whether the law has a feedback part (without, nothing to design around).
    pub feedback: bool,
}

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
    /// Q-filter pole per joint, when designed.
    pub filter_per_joint: Vec<f64>,
    /// The designed ρ = sup |Q(1 − LP)| per joint (empty: not designed).
    pub convergence_bound: Vec<f64>,
    /// ρ of the whole arm, the joints coupled through M⁻¹ (None: not designed).
    pub coupled_bound: Option<f64>,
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
    context: Option<&LoopContext<N>>,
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
                filter_per_joint: Vec::new(),
                convergence_bound: Vec::new(),
                coupled_bound: None,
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
                filter_per_joint: Vec::new(),
                convergence_bound: Vec::new(),
                coupled_bound: None,
                guard: None,
                design: None,
            };
            (law, report)
        }
    };
    let (law, filter, mut report) = match context {
        Some(c) if choice.design && c.feedback => designed(choice, gains, period, arm, c, report)?,
        Some(_) if choice.design => {
            let mut report = report;
            report.design = Some("off: the law has no feedback to design around; fixed defaults".into());
            (law, filter, report)
        }
        _ => (law, filter, report),
    };
    let guard = choice.guard.then_some(GuardConfig::DEFAULT);
    report.guard = guard.as_ref().map(describe_guard);
    Ok(IlcSetup {
        law,
        filter,
        guard,
        report,
    })
}

/// The resolution with the learning filter designed ([`design`]): what the
/// user gave is kept, the rest chosen per joint.
fn designed<const N: usize>(
    choice: &IlcChoice,
    gains: &ResolvedGains<N>,
    period: f64,
    arm: &str,
    c: &LoopContext<N>,
    mut report: IlcReport,
) -> Result<(LearningLaw, QFilter, IlcReport), SetupError> {
    let given = |v: &Option<Vec<f64>>, what: &'static str| {
        v.as_ref().map(|v| per_joint::<N>(what, v, arm)).transpose()
    };
    let gain = given(&choice.gain, "ILC gain")?;
    let mut joints = Vec::with_capacity(N);
    let mut all_loops = Vec::with_capacity(N);
    let mut laws = Vec::with_capacity(N);
    for i in 0..N {
        let loops = design::joint_loops(
            i,
            c.inertia,
            &c.home,
            &gains.torque_kp,
            &gains.torque_kd,
            &c.damping,
            c.acceleration_units,
        );
        let law = match choice.kind {
            IlcKind::PType => JointLaw::PType {
                gain: gain.map(|g| g[i]),
                lead: choice.lead,
                kp: gains.torque_kp[i],
            },
            IlcKind::PdType => JointLaw::PdType {
                lambda: report.gain[i],
                gamma: report.gain_d[i],
            },
        };
        joints.push(design::design_joint(&loops, period, law, choice.filter));
        all_loops.push(loops);
        laws.push(law);
    }
    let arm_loops: Vec<ArmLoop> = c
        .masses
        .iter()
        .map(|m| {
            ArmLoop::new(
                nalgebra::DMatrix::from_column_slice(N, N, m.as_slice()),
                gains.kp.as_slice(),
                gains.kd.as_slice(),
                c.damping.as_slice(),
                c.acceleration_units,
            )
        })
        .collect();
    let arm = coupled::design_arm(
        &coupled::responses(&arm_loops, period),
        period,
        coupled::PerJoint {
            loops: &all_loops,
            laws: &laws,
            designs: &joints,
            stiffness: gains.kp.as_slice(),
        },
        choice.gain.is_none() && choice.gain_d.is_none(),
        choice.filter,
    );
    let coupled::ArmDesign {
        joints,
        gain_scale,
        rho: coupled_rho,
        target: coupled_target,
        met: coupled_met,
    } = arm;
    if let IlcKind::PdType = choice.kind {
        for (i, d) in joints.iter().enumerate() {
            report.gain[i] = d.gain;
            report.gain_d[i] *= gain_scale;
        }
    }
    let law = match choice.kind {
        IlcKind::PType => {
            let g: Vec<f64> = joints.iter().map(|d| d.gain).collect();
            let l: Vec<usize> = joints.iter().map(|d| d.lead).collect();
            report.gain = g.clone();
            report.lead = l.iter().copied().max().unwrap_or(0);
            LearningLaw::phase_lead_per_joint(&g, &l).map_err(SetupError::Ilc)?
        }
        IlcKind::PdType => {
            LearningLaw::pd_type_per_joint(&report.gain, &report.gain_d).map_err(SetupError::Ilc)?
        }
    };
    let mut alpha = [0.0; rtarm_core::MAX_JOINTS];
    for (a, d) in alpha.iter_mut().zip(&joints) {
        *a = d.alpha;
    }
    let filter = if joints.iter().all(|d| d.alpha == 0.0) {
        QFilter::None
    } else {
        QFilter::ForwardBackwardPerJoint { alpha }
    };
    report.filter_per_joint = joints.iter().map(|d| d.alpha).collect();
    report.convergence_bound = joints.iter().map(|d| d.rho).collect();
    report.coupled_bound = Some(coupled_rho);
    let what: Vec<String> = joints
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let lead = if choice.kind == IlcKind::PType {
                format!(" lead {}", d.lead)
            } else {
                String::new()
            };
            format!(
                "j{}: gain {:.4}{lead} pole {:.3} -> rho {:.3} {} {:.3}{}",
                i + 1,
                d.gain,
                d.alpha,
                d.rho,
                if d.met { "<=" } else { ">" },
                d.target,
                if d.met { "" } else { " (NOT met)" }
            )
        })
        .collect();
    report.design = Some(format!(
        "sup|Q(1 - L P)| <= 1 - {} (monotonic convergence, docs/ilc.md) for P = 1/(m s^2 + c s + k) \
         sampled at {} s, m over the trajectory [{}]; kept as given: {}; {}",
        design::MARGIN,
        period,
        (0..N)
            .map(|i| format!("{:.4}..{:.4}", c.inertia[0][i], c.inertia[1][i]))
            .collect::<Vec<_>>()
            .join(", "),
        {
            let mut kept = Vec::new();
            if choice.gain.is_some() {
                kept.push("gain");
            }
            if choice.gain_d.is_some() {
                kept.push("gain_d");
            }
            if choice.lead.is_some() {
                kept.push("lead");
            }
            if choice.filter.is_some() {
                kept.push("filter");
            }
            if kept.is_empty() {
                "nothing".to_string()
            } else {
                kept.join(", ")
            }
        },
        what.join("; ")
    ));
    if let Some(d) = report.design.as_mut() {
        d.push_str(&format!(
            "; coupled through M^-1 at {} points: gains x{} -> rho {:.3} {} {:.3}{}",
            c.masses.len(),
            gain_scale,
            coupled_rho,
            if coupled_met { "<=" } else { ">" },
            coupled_target,
            if coupled_met { "" } else { " (NOT met)" }
        ));
    }
    Ok((law, filter, report))
}
