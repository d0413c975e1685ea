//! Where a law's gains come from, and their units: the rule of
//! docs/gains.md, written here once for every front end.
//!
//! 1. Given by the front end (rtarmd `[gains] kp/kd/ki`, `rtarm simulate
//!    --kp/--kd/--ki`): taken as they are, in the scheme's units.
//! 2. A bandwidth ω given by the front end (`[gains] omega`, `--omega`):
//!    derived at ω (rule 4).
//! 3. Otherwise the arm file's `[gains.<scheme>]`, converted once from its
//!    `units`: `joint` as is, `volt` times G · k_t/R, `motor` times G².
//! 4. Otherwise derived: critically damped at ω = min(0.16 / T, 80) rad/s.
//!    Acceleration units K_p = ω², K_d = 2ω; torque units the same times
//!    mᵢ = Mᵢᵢ(home) + G² J_motor; the PID's K_i = K_p ω / 10.

use rtarm_core::control::{GainUnits, SchemeKind};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::linalg::{JointMatrix, JointVector};
use serde::Serialize;

use super::{AxisSetup, SetupError};
use crate::{ArmFile, FileGainUnits};

/// What the front end asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum GainChoice {
    /// The arm file's `[gains.<scheme>]`, else derived (rules 3, 4).
    Default,
    /// Derived at ω rad/s; `from` says where ω was given.
    Bandwidth {
        /// ω (rad/s).
        omega: f64,
        /// E.g. "--omega" or "[gains] omega in rtarmd.toml".
        from: String,
    },
    /// Per joint (one value or one per joint) in the scheme's units.
    Given {
        /// K_p.
        kp: Vec<f64>,
        /// K_i (empty: zero).
        ki: Vec<f64>,
        /// K_d.
        kd: Vec<f64>,
        /// E.g. "--kp/--kd" or "[gains] in rtarmd.toml".
        from: String,
    },
}

/// The gains as reported (`rtarm simulate --json` "gains", `rtarmd --check`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GainsReport {
    /// Where they came from.
    pub source: String,
    /// Units of `kp`, `ki`, `kd`.
    pub units: &'static str,
    /// K_p per joint.
    pub kp: Vec<f64>,
    /// K_i per joint.
    pub ki: Vec<f64>,
    /// K_d per joint.
    pub kd: Vec<f64>,
}

impl std::fmt::Display for GainsReport {
    /// Two lines, as both `rtarm simulate` and `rtarmd --check` print them.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let list = |v: &[f64]| v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ");
        writeln!(f, "gains: {} [{}]", self.source, self.units)?;
        write!(
            f,
            "  kp [{}]  ki [{}]  kd [{}]",
            list(&self.kp),
            list(&self.ki),
            list(&self.kd)
        )
    }
}

/// The gains resolved for one law.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedGains<const N: usize> {
    /// K_p, K_i, K_d in the scheme's units.
    pub kp: JointVector<N>,
    /// K_i.
    pub ki: JointVector<N>,
    /// K_d.
    pub kd: JointVector<N>,
    /// K_p as a joint torque gain (N·m/rad): the ILC defaults scale it.
    pub torque_kp: JointVector<N>,
    /// K_d as a joint torque gain.
    pub torque_kd: JointVector<N>,
    /// The servo bandwidth of the derived gains (also for FF and the ILC lead).
    pub omega: f64,
    /// What to print.
    pub report: GainsReport,
}

/// The default servo bandwidth for a control period `period` (s):
/// ω = min(0.16 / T, 80) rad/s.
pub fn default_omega(period: f64) -> f64 {
    (0.16 / period).min(80.0)
}

/// `values` (one, or one per joint) as a joint vector.
pub(super) fn per_joint<const N: usize>(
    what: &'static str,
    values: &[f64],
    arm: &str,
) -> Result<JointVector<N>, SetupError> {
    match values.len() {
        1 => Ok(JointVector::repeat(values[0])),
        n if n == N => Ok(JointVector::from_column_slice(values)),
        n => Err(SetupError::JointCount {
            what,
            given: n,
            expected: N,
            arm: arm.to_string(),
        }),
    }
}

fn check_gains<const N: usize>(what: &'static str, v: &JointVector<N>) -> Result<(), SetupError> {
    if v.iter().all(|x| x.is_finite() && *x >= 0.0) {
        Ok(())
    } else {
        Err(SetupError::BadGain { what })
    }
}

/// Joint torque per unit of the file's gain, per joint.
fn file_factor<const N: usize>(
    scheme: SchemeKind,
    units: FileGainUnits,
    axes: &[AxisSetup],
) -> Result<JointVector<N>, SetupError> {
    if units != FileGainUnits::Joint && scheme.gain_units() == GainUnits::Acceleration {
        return Err(SetupError::FileGainUnits {
            scheme,
            units: units.name(),
            why: "its gains are accelerations (1/s^2, 1/s); write them with units = \"joint\"",
        });
    }
    let mut factor = JointVector::<N>::repeat(1.0);
    for (i, a) in axes.iter().enumerate().take(N) {
        factor[i] = match units {
            FileGainUnits::Joint => 1.0,
            FileGainUnits::Motor => a.gear_ratio * a.gear_ratio,
            FileGainUnits::Volt => match &a.motor {
                Some(m) => a.gear_ratio.abs() * m.torque_constant / m.resistance,
                None => {
                    return Err(SetupError::FileGainUnits {
                        scheme,
                        units: units.name(),
                        why: "volt gains need a [joint.motor] (R, k_t) on every joint",
                    });
                }
            },
        };
    }
    Ok(factor)
}

fn units_text(units: FileGainUnits) -> &'static str {
    match units {
        FileGainUnits::Joint => "the scheme's units",
        FileGainUnits::Volt => "volt: V per rad at the joint, times G k_t/R",
        FileGainUnits::Motor => "motor: motor torque per motor rad, times G^2",
    }
}

/// K_p, K_i, K_d of one rule, with the bandwidth and the source text.
type Chosen<const N: usize> = (f64, [JointVector<N>; 3], String);

/// The joint's inertia mᵢ about `home`: the model's Mᵢᵢ plus a motor rotor
/// the model lacks, G² J_motor.
pub(super) fn joint_inertia<const N: usize, D: Dynamics<N>>(
    model: &D,
    home: &JointVector<N>,
    axes: &[AxisSetup],
) -> JointVector<N> {
    let m = model.mass_matrix(home);
    JointVector::<N>::from_fn(|i, _| {
        let rotor = axes
            .get(i)
            .and_then(|a| a.motor.map(|mo| a.gear_ratio * a.gear_ratio * mo.inertia))
            .unwrap_or(0.0);
        m[(i, i)] + rotor
    })
}

/// M(q) with the motor rotors' G² J on its diagonal.
pub(super) fn mass_with_rotors<const N: usize, D: Dynamics<N>>(
    model: &D,
    q: &JointVector<N>,
    axes: &[AxisSetup],
) -> JointMatrix<N> {
    let mut m = model.mass_matrix(q);
    for i in 0..N {
        m[(i, i)] += axes
            .get(i)
            .and_then(|a| a.motor.map(|mo| a.gear_ratio * a.gear_ratio * mo.inertia))
            .unwrap_or(0.0);
    }
    m
}

/// The joint's effective inertia at `q` with the other joints free,
/// 1 / (M⁻¹)ᵢᵢ (M with the rotors' G² J on its diagonal): what a torque
/// at joint i alone accelerates. At most Mᵢᵢ; `None` when M is singular.
pub(super) fn effective_inertia<const N: usize, D: Dynamics<N>>(
    model: &D,
    q: &JointVector<N>,
    axes: &[AxisSetup],
) -> Option<JointVector<N>> {
    let inv = mass_with_rotors(model, q, axes).try_inverse()?;
    Some(JointVector::<N>::from_fn(|i, _| 1.0 / inv[(i, i)]))
}

/// Rule 4: critically damped at `omega`; `from` says where ω was given.
fn derived<const N: usize>(
    scheme: SchemeKind,
    inertia: &JointVector<N>,
    omega: f64,
    from: &str,
) -> Chosen<N> {
    let scale = match scheme.gain_units() {
        GainUnits::Acceleration => JointVector::<N>::repeat(1.0),
        GainUnits::Torque => *inertia,
    };
    let kp = scale * (omega * omega);
    let ki = if scheme.has_integral() {
        kp * (omega / 10.0)
    } else {
        JointVector::zeros()
    };
    let source =
        format!("derived from the model: critically damped at omega = {omega:.1} rad/s about M(home){from}");
    (omega, [kp, ki, scale * (2.0 * omega)], source)
}

/// Rule 1: as given, one value or one per joint.
fn given<const N: usize>(
    [kp, ki, kd]: [&[f64]; 3],
    from: &str,
    period: f64,
    arm: &str,
) -> Result<Chosen<N>, SetupError> {
    let kp = per_joint::<N>("kp", kp, arm)?;
    let kd = per_joint::<N>("kd", kd, arm)?;
    let ki = if ki.is_empty() {
        JointVector::zeros()
    } else {
        per_joint::<N>("ki", ki, arm)?
    };
    Ok((default_omega(period), [kp, ki, kd], format!("given: {from}")))
}

/// Rule 3: the file's `[gains.<scheme>]` converted from its units.
fn from_file<const N: usize>(
    file: &ArmFile,
    scheme: SchemeKind,
    gains: &crate::Gains,
    axes: &[AxisSetup],
    omega: f64,
) -> Result<Chosen<N>, SetupError> {
    let factor = file_factor::<N>(scheme, gains.units, axes)?;
    let pick = |v: &Option<Vec<f64>>| {
        v.as_ref().map_or(JointVector::zeros(), |v| {
            JointVector::<N>::from_fn(|i, _| v.get(i).copied().unwrap_or(0.0) * factor[i])
        })
    };
    let source = format!(
        "[gains.{scheme}] in {} ({})",
        file.path.display(),
        units_text(gains.units)
    );
    Ok((omega, [pick(&gains.kp), pick(&gains.ki), pick(&gains.kd)], source))
}

/// Resolves the gains of `scheme` for `model` about `home` (the rule above).
pub(super) fn resolve<const N: usize, D: Dynamics<N>>(
    file: &ArmFile,
    scheme: SchemeKind,
    choice: &GainChoice,
    model: &D,
    home: &JointVector<N>,
    axes: &[AxisSetup],
    period: f64,
) -> Result<ResolvedGains<N>, SetupError> {
    let units = scheme.gain_units();
    let inertia = joint_inertia(model, home, axes);
    let (omega, [kp, ki, kd], source) = match choice {
        GainChoice::Given { kp, ki, kd, from } => given::<N>([kp, ki, kd], from, period, &file.name)?,
        GainChoice::Bandwidth { omega, from } => {
            if !(omega.is_finite() && *omega > 0.0) {
                return Err(SetupError::BadBandwidth(*omega));
            }
            derived(scheme, &inertia, *omega, &format!(" ({from})"))
        }
        GainChoice::Default => {
            let omega = default_omega(period);
            match file.gains.get(scheme.name()).filter(|_| scheme.has_feedback()) {
                Some(g) => from_file::<N>(file, scheme, g, axes, omega)?,
                None => derived(scheme, &inertia, omega, ""),
            }
        }
    };
    let (kp, ki, kd, source) = if scheme.has_feedback() {
        (kp, ki, kd, source)
    } else {
        let z = JointVector::zeros();
        (z, z, z, "none (feedforward only)".to_string())
    };
    check_gains("kp", &kp)?;
    check_gains("ki", &ki)?;
    check_gains("kd", &kd)?;
    let (torque_kp, torque_kd) = match (scheme.has_feedback(), units) {
        (false, _) => (inertia * (omega * omega), inertia * (2.0 * omega)),
        (true, GainUnits::Acceleration) => (kp.component_mul(&inertia), kd.component_mul(&inertia)),
        (true, GainUnits::Torque) => (kp, kd),
    };
    let report = GainsReport {
        source,
        units: if scheme.has_feedback() {
            units.describe()
        } else {
            "-"
        },
        kp: kp.as_slice().to_vec(),
        ki: ki.as_slice().to_vec(),
        kd: kd.as_slice().to_vec(),
    };
    Ok(ResolvedGains {
        kp,
        ki,
        kd,
        torque_kp,
        torque_kd,
        omega,
        report,
    })
}
