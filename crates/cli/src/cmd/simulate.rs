//! `rtarm simulate`: one law against the in-process plant (no CAN), for a
//! number of iterations, with optional ILC on top.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use rtarm_config::{AnyArm, ArmFile};
use rtarm_core::actuator::DcMotor;
use rtarm_core::control::TorqueLimits;
use rtarm_core::delta::DeltaModel;
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::QFilter;
use rtarm_core::linalg::{JointVector, Vec3};
use rtarm_core::model::ArmModel;
use rtarm_core::trajectory::{
    CartesianTrajectory, Quintic, SemiEllipseCycle, Trajectory, khosla_t1, khosla_t2,
};
use rtarm_sim::Plant;
use rtarm_sim::experiments::seed000::s_curve_in;
use rtarm_sim::experiments::seed001::{Delta, DeltaIk};
use rtarm_sim::experiments::simulate::{
    Gains, IlcSpec, IterationOutcome, SCHEMES, acceleration_units, back_emf, build_scheme, default_gains,
    default_omega, has_feedforward, serial_plant, simulate, torque_per_volt,
};
use rtarm_sim::experiments::{Failure, RunOptions, Sampled};
use rtarm_sim::mismatch;
use serde::Serialize;

use super::{CliError, load_arm, parse_vector};

const AFTER_HELP: &str = "\
Trajectory SPEC (joint moves are relative to --home):
  t1[:AMP[@DUR]]          Khosla's T1: joint 2 out by AMP rad and back in DUR (default 1 rad @ 3.75s)
  t2[:AMP[@DUR]]          Khosla's T2: joints 1 and 2 out in opposite directions and back
  scurve:D1,..,Dn[@DUR]   jerk-limited S-curve by (D1..Dn) rad in DUR (default 2s)
  quintic:D1,..,Dn[@DUR]  rest-to-rest quintic by (D1..Dn) in DUR (default 2s)
  semi-ellipse            seed 001's Delta path, (0.2,0,-0.43) m to (-0.2,0,-0.43) m and back (Delta only)
  DUR is seconds, with an optional s or ms suffix.

Gains: from the arm file's [gains.<scheme>] when present, else derived from the model
(critically damped at omega = min(80, 0.16/period) rad/s about M(home)); the output says which.
ijc/ct/rct/fed/rfed take acceleration units (1/s^2, 1/s); the others torque units (N*m/rad,
N*m*s/rad, N*m/(rad*s)). An arm with DC motors on every joint ([joint.motor], the palletizer) is
driven through voltage amplifiers and its file gains are volts per rad (seed 000 Table 5.2),
converted by k_t/R. The Delta's file gains are the paper's motor-side gains, times G^2.

ILC (on top of any scheme): --ilc p-type  u += PHI e(k+l)   --ilc-gain PHI --ilc-lead l
                            --ilc pd-type u += L e + G de    --ilc-gain L --ilc-gain-d G
  gains in N*m/rad (N*m*s/rad), one value or one per joint; defaults PHI = K_p, l = 2/(omega T),
  L = 0.034 K_p, G = 0.1 K_d (seed 001's ratios), with K in torque units.

Examples:
  rtarm simulate --arm config/arms/cmu-ddarm2.toml --scheme ct --trajectory t1 --period 2ms
  rtarm simulate --arm config/arms/palletizer.toml --scheme passivity --trajectory scurve:1.2,0.4,-0.3@2s \\
      --period 10ms --iterations 20 --ilc p-type --ilc-lead 10
  rtarm simulate --arm config/arms/delta-isir88.toml --scheme pd --trajectory semi-ellipse \\
      --iterations 48 --ilc pd-type --json";

#[derive(clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Arm description (TOML), e.g. config/arms/cmu-ddarm2.toml.
    #[arg(long, value_name = "FILE")]
    arm: PathBuf,
    /// Control law: ijc, ct, rct, fed, rfed, ff, pid, passivity, pdff, pd.
    #[arg(long, value_name = "NAME")]
    scheme: String,
    /// Reference trajectory (see below).
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    trajectory: String,
    /// Iterations of the trajectory (the plant restarts on the reference each time).
    #[arg(long, value_name = "N", default_value_t = 1)]
    iterations: usize,
    /// Control period, e.g. 1ms, 2ms, 0.005.
    #[arg(long, value_name = "T", default_value = "1ms")]
    period: String,
    /// Relative error of the controller's model: every link's mass and inertia times (1 + X).
    #[arg(long, value_name = "X", default_value_t = 0.0, allow_hyphen_values = true)]
    mismatch: f64,
    /// Start (and home) joint positions, comma-separated; default: middle of the limits (Delta: above the centre).
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    home: Option<String>,
    /// Hold the end of the trajectory this long, seconds.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    settle: f64,
    /// ILC on top of the scheme: p-type or pd-type.
    #[arg(long, value_name = "TYPE")]
    ilc: Option<String>,
    /// Learning gain: Φ (p-type) or Λ (pd-type); one value or one per joint.
    #[arg(long, value_name = "LIST")]
    ilc_gain: Option<String>,
    /// Γ of the pd-type law; one value or one per joint.
    #[arg(long, value_name = "LIST")]
    ilc_gain_d: Option<String>,
    /// Phase lead l of the p-type law (samples).
    #[arg(long, value_name = "L")]
    ilc_lead: Option<usize>,
    /// Zero-phase Q-filter pole α (0 ≤ α < 1) applied to the learned input.
    #[arg(long, value_name = "ALPHA")]
    ilc_filter: Option<f64>,
    /// Sensor noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write every sample of every iteration (t, q_d, q, τ) to this CSV file.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

fn input(message: impl std::fmt::Display) -> CliError {
    CliError::Input(anyhow::anyhow!("{message}"))
}

/// Seconds from "1ms", "2 ms", "0.5s", "0.002".
pub fn parse_seconds(flag: &str, text: &str) -> Result<f64, CliError> {
    let t = text.trim();
    let (number, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("us") {
        (n, 1e-6)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    match number.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v * scale),
        _ => Err(input(format!(
            "{flag}: {text:?} is not a positive duration (e.g. 1ms, 0.002, 2s)"
        ))),
    }
}

/// A parsed `--trajectory`.
#[derive(Clone, Debug, PartialEq)]
enum TrajectorySpec {
    T1 { amplitude: f64, duration: f64 },
    T2 { amplitude: f64, duration: f64 },
    SCurve { delta: Vec<f64>, duration: f64 },
    Quintic { delta: Vec<f64>, duration: f64 },
    SemiEllipse,
}

const TRAJECTORIES: &str = "t1, t2, scurve, quintic, semi-ellipse";

fn parse_trajectory(text: &str, joints: usize, arm: &str) -> Result<TrajectorySpec, CliError> {
    let (name, rest) = text.split_once(':').unwrap_or((text, ""));
    let (body, duration) = match rest.split_once('@') {
        Some((b, d)) => (b, Some(parse_seconds("--trajectory duration", d)?)),
        None => (rest, None),
    };
    let amplitude = || -> Result<f64, CliError> {
        if body.is_empty() {
            return Ok(1.0);
        }
        body.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| input(format!("--trajectory {name}: amplitude {body:?} is not a number")))
    };
    let delta = || -> Result<Vec<f64>, CliError> {
        if body.is_empty() {
            return Err(input(format!(
                "--trajectory {name}: give the move, e.g. {name}:{}@2s",
                vec!["0.5"; joints].join(",")
            )));
        }
        parse_vector("trajectory", body, joints, arm)
    };
    Ok(match name.trim() {
        "t1" => TrajectorySpec::T1 {
            amplitude: amplitude()?,
            duration: duration.unwrap_or(3.75),
        },
        "t2" => TrajectorySpec::T2 {
            amplitude: amplitude()?,
            duration: duration.unwrap_or(3.75),
        },
        "scurve" => TrajectorySpec::SCurve {
            delta: delta()?,
            duration: duration.unwrap_or(2.0),
        },
        "quintic" => TrajectorySpec::Quintic {
            delta: delta()?,
            duration: duration.unwrap_or(2.0),
        },
        "semi-ellipse" => TrajectorySpec::SemiEllipse,
        other => {
            return Err(input(format!(
                "unknown trajectory {other:?}; valid: {TRAJECTORIES} (see --help)"
            )));
        }
    })
}

/// Where the gains came from, for the output.
#[derive(Clone, Debug, Serialize)]
struct GainsReport {
    source: String,
    units: &'static str,
    kp: Vec<f64>,
    ki: Vec<f64>,
    kd: Vec<f64>,
}

#[derive(Clone, Debug, Serialize)]
struct IlcReport {
    law: String,
    gain: Vec<f64>,
    gain_d: Vec<f64>,
    lead: usize,
    filter: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
struct IterationReport {
    rmse: Vec<f64>,
    rmse_system: f64,
    max_error: Vec<f64>,
    max_velocity_error: Vec<f64>,
    samples: usize,
    saturated_cycles: usize,
    failure: Option<String>,
    convergence: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
struct Report {
    arm: String,
    file: String,
    scheme: String,
    dynamics: &'static str,
    trajectory: String,
    duration: f64,
    period: f64,
    mismatch: f64,
    joints: Vec<String>,
    gains: GainsReport,
    ilc: Option<IlcReport>,
    iterations: Vec<IterationReport>,
}

/// Everything about the run that does not depend on N.
struct Common<'a> {
    args: &'a Args,
    file: &'a ArmFile,
    period: f64,
}

/// Per-joint values from a one-or-N list.
fn per_joint<const N: usize>(flag: &str, text: &str, arm: &str) -> Result<JointVector<N>, CliError> {
    let n = if text.contains(',') { N } else { 1 };
    let v = parse_vector(flag, text, n, arm)?;
    Ok(JointVector::<N>::from_fn(|i, _| if n == 1 { v[0] } else { v[i] }))
}

struct Prepared<const N: usize> {
    gains: Gains<N>,
    report: GainsReport,
    /// K_p, K_d as torque gains (for the ILC defaults).
    torque_kp: JointVector<N>,
    torque_kd: JointVector<N>,
    omega: f64,
}

/// Gains from the file or the model. `file_scale` converts the file's
/// torque-unit gains to joint torque (k_t/R for voltage drives, G² for the
/// Delta, 1 otherwise).
fn prepare_gains<const N: usize, M: Dynamics<N>>(
    common: &Common,
    model: &M,
    home: &JointVector<N>,
    extra_inertia: &JointVector<N>,
    file_scale: &JointVector<N>,
    file_units: &'static str,
) -> Result<Prepared<N>, CliError> {
    let scheme = common.args.scheme.as_str();
    let omega = default_omega(common.period);
    let accel = acceleration_units(scheme);
    let derived = default_gains(scheme, model, home, extra_inertia, omega);
    let m = model.mass_matrix(home);
    let inertia = JointVector::<N>::from_fn(|i, _| m[(i, i)] + extra_inertia[i]);
    let from_file = common.file.gains.get(scheme).filter(|_| scheme != "ff");
    let (gains, source, units) = match from_file {
        Some(g) => {
            let pick = |v: &Option<Vec<f64>>, default: &JointVector<N>, scale: bool| {
                v.as_ref().map_or(*default, |v| {
                    JointVector::<N>::from_fn(|i, _| v[i] * if scale && !accel { file_scale[i] } else { 1.0 })
                })
            };
            let gains = Gains {
                kp: pick(&g.kp, &derived.kp, true),
                ki: pick(&g.ki, &JointVector::zeros(), true),
                kd: pick(&g.kd, &derived.kd, true),
            };
            (
                gains,
                format!(
                    "[gains.{scheme}] in {} ({file_units})",
                    common.file.path.display()
                ),
                if accel {
                    "1/s^2, 1/s"
                } else {
                    "N*m/rad, N*m/(rad*s), N*m*s/rad"
                },
            )
        }
        None if scheme == "ff" => (derived, "none (feedforward only)".to_string(), "-"),
        None => (
            derived,
            format!("derived from the model: critically damped at omega = {omega:.1} rad/s about M(home)"),
            if accel {
                "1/s^2, 1/s"
            } else {
                "N*m/rad, N*m/(rad*s), N*m*s/rad"
            },
        ),
    };
    let (torque_kp, torque_kd) = if accel {
        (gains.kp.component_mul(&inertia), gains.kd.component_mul(&inertia))
    } else if scheme == "ff" {
        (inertia * (omega * omega), inertia * (2.0 * omega))
    } else {
        (gains.kp, gains.kd)
    };
    let report = GainsReport {
        source,
        units,
        kp: gains.kp.as_slice().to_vec(),
        ki: gains.ki.as_slice().to_vec(),
        kd: gains.kd.as_slice().to_vec(),
    };
    Ok(Prepared {
        gains,
        report,
        torque_kp,
        torque_kd,
        omega,
    })
}

/// The ILC law, its Q-filter, and what to report about them.
type PreparedIlc<const N: usize> = ((IlcSpec<N>, QFilter), IlcReport);

fn prepare_ilc<const N: usize>(
    common: &Common,
    prepared: &Prepared<N>,
) -> Result<Option<PreparedIlc<N>>, CliError> {
    let args = common.args;
    let arm = &common.file.name;
    let filter = match args.ilc_filter {
        None => QFilter::None,
        Some(a) if (0.0..1.0).contains(&a) => QFilter::ForwardBackward { alpha: a },
        Some(a) => return Err(input(format!("--ilc-filter {a}: the pole must be in [0, 1)"))),
    };
    let Some(kind) = args.ilc.as_deref() else {
        if args.ilc_gain.is_some() || args.ilc_gain_d.is_some() || args.ilc_lead.is_some() {
            return Err(input(
                "--ilc-gain/--ilc-gain-d/--ilc-lead need --ilc p-type or --ilc pd-type",
            ));
        }
        return Ok(None);
    };
    let gain = |text: &Option<String>, default: JointVector<N>, flag: &str| match text {
        Some(t) => per_joint::<N>(flag, t, arm),
        None => Ok(default),
    };
    let (spec, report) = match kind {
        "p-type" => {
            let g = gain(&args.ilc_gain, prepared.torque_kp, "ilc-gain")?;
            let lead = args
                .ilc_lead
                .unwrap_or_else(|| (2.0 / (prepared.omega * common.period)).round() as usize);
            (
                IlcSpec::PType { gain: g, lead },
                IlcReport {
                    law: "p-type (seed 000 eq. 4.8)".into(),
                    gain: g.as_slice().to_vec(),
                    gain_d: Vec::new(),
                    lead,
                    filter: args.ilc_filter,
                },
            )
        }
        "pd-type" => {
            if args.ilc_lead.is_some() {
                return Err(input("--ilc-lead belongs to --ilc p-type"));
            }
            let l = gain(&args.ilc_gain, prepared.torque_kp * 0.034, "ilc-gain")?;
            let g = gain(&args.ilc_gain_d, prepared.torque_kd * 0.1, "ilc-gain-d")?;
            (
                IlcSpec::PdType { lambda: l, gamma: g },
                IlcReport {
                    law: "pd-type (seed 001 eq. 6)".into(),
                    gain: l.as_slice().to_vec(),
                    gain_d: g.as_slice().to_vec(),
                    lead: 0,
                    filter: args.ilc_filter,
                },
            )
        }
        other => return Err(input(format!("unknown --ilc {other:?}; valid: p-type, pd-type"))),
    };
    Ok(Some(((spec, filter), report)))
}

/// A progress bar on stderr, only when stderr is a terminal.
struct Progress {
    total: usize,
    enabled: bool,
}

impl Progress {
    fn new(total: usize) -> Self {
        Progress {
            total,
            enabled: total > 1 && std::io::stderr().is_terminal(),
        }
    }

    fn show(&self, done: usize) {
        if !self.enabled {
            return;
        }
        let width = 30;
        let filled = done * width / self.total.max(1);
        let mut err = std::io::stderr();
        let _ = write!(
            err,
            "\r[{}{}] {done}/{} iterations",
            "#".repeat(filled),
            " ".repeat(width - filled),
            self.total
        );
        if done == self.total {
            let _ = writeln!(err);
        }
        let _ = err.flush();
    }
}

fn failure_name(f: &Failure) -> String {
    match f {
        Failure::Plant(e) => format!("plant: {e}"),
        Failure::ErrorBound => "error bound exceeded (diverging)".into(),
    }
}

fn iteration_reports<const N: usize>(outcomes: &[IterationOutcome<N>]) -> Vec<IterationReport> {
    outcomes
        .iter()
        .map(|o| IterationReport {
            rmse: o.result.rmse.as_slice().to_vec(),
            rmse_system: o.result.system_rmse,
            max_error: o.result.max_error.as_slice().to_vec(),
            max_velocity_error: o.result.max_velocity_error.as_slice().to_vec(),
            samples: o.result.samples,
            saturated_cycles: o.result.saturated_cycles,
            failure: o.result.failure.as_ref().map(failure_name),
            convergence: o.convergence.map(|c| format!("{c:?}").to_lowercase()),
        })
        .collect()
}

fn write_csv<const N: usize>(path: &PathBuf, outcomes: &[IterationOutcome<N>]) -> Result<(), CliError> {
    let mut out = String::from("iteration,t");
    for prefix in ["q_d", "q", "tau"] {
        for j in 1..=N {
            out += &format!(",{prefix}{j}");
        }
    }
    out.push('\n');
    for (i, o) in outcomes.iter().enumerate() {
        let Some(trace) = &o.result.trace else { continue };
        for k in 0..trace.time.len() {
            out += &format!("{},{:.6}", i + 1, trace.time[k]);
            for v in [&trace.desired[k], &trace.actual[k], &trace.torque[k]] {
                for x in v.iter() {
                    out += &format!(",{x:.9e}");
                }
            }
            out.push('\n');
        }
    }
    std::fs::write(path, out).map_err(|e| input(format!("cannot write {}: {e}", path.display())))
}

/// Runs the prepared law and fills the report.
#[allow(clippy::too_many_arguments)]
fn execute<const N: usize, M: Dynamics<N>, D: Dynamics<N>, T: Trajectory<N>>(
    common: &Common,
    model: &M,
    plant: &mut Plant<N, D>,
    trajectory: &T,
    home: &JointVector<N>,
    limits: TorqueLimits<N>,
    prepared: Prepared<N>,
    drive: (JointVector<N>, bool),
) -> Result<Report, CliError> {
    let args = common.args;
    let law = build_scheme(&args.scheme, &prepared.gains, model, home, limits).ok_or_else(|| {
        input(format!(
            "unknown scheme {:?}; valid: {}",
            args.scheme,
            SCHEMES.join(", ")
        ))
    })?;
    let ilc = prepare_ilc(common, &prepared)?;
    let options = RunOptions {
        period: common.period,
        settle: args.settle,
        record: args.csv.is_some(),
        error_bound: 1.0,
    };
    let progress = Progress::new(args.iterations);
    let (ilc_spec, ilc_report) = match ilc {
        Some((s, r)) => (Some(s), Some(r)),
        None => (None, None),
    };
    let outcomes = simulate(
        law,
        drive,
        ilc_spec,
        model,
        plant,
        trajectory,
        &options,
        args.iterations,
        args.seed,
        |j| progress.show(j + 1),
    )
    .map_err(|e| input(format!("ILC: {e}")))?;
    if let Some(path) = &args.csv {
        write_csv(path, &outcomes)?;
    }
    Ok(Report {
        arm: common.file.name.clone(),
        file: common.file.path.display().to_string(),
        scheme: args.scheme.clone(),
        dynamics: model.implementation().name(),
        trajectory: args.trajectory.clone(),
        duration: trajectory.duration(),
        period: common.period,
        mismatch: args.mismatch,
        joints: common.file.joint_names.clone(),
        gains: prepared.report,
        ilc: ilc_report,
        iterations: iteration_reports(&outcomes),
    })
}

fn home_of<const N: usize>(common: &Common, default: JointVector<N>) -> Result<JointVector<N>, CliError> {
    match &common.args.home {
        Some(text) => Ok(JointVector::<N>::from_column_slice(&parse_vector(
            "home",
            text,
            N,
            &common.file.name,
        )?)),
        None => Ok(default),
    }
}

/// The joint-space trajectory, sampled at the control period (one type
/// for all of them).
fn joint_trajectory<const N: usize>(
    spec: &TrajectorySpec,
    home: &JointVector<N>,
    period: f64,
) -> Result<Sampled<N>, CliError> {
    let bad = |e: rtarm_core::trajectory::TrajectoryError| input(format!("--trajectory: {e}"));
    Ok(match spec {
        TrajectorySpec::T1 { amplitude, duration } => {
            Sampled::new(&khosla_t1(*home, *amplitude, *duration).map_err(bad)?, period)
        }
        TrajectorySpec::T2 { amplitude, duration } => {
            Sampled::new(&khosla_t2(*home, *amplitude, *duration).map_err(bad)?, period)
        }
        TrajectorySpec::SCurve { delta, duration } => {
            let end = home + JointVector::<N>::from_column_slice(delta);
            Sampled::new(&s_curve_in(*home, end, *duration), period)
        }
        TrajectorySpec::Quintic { delta, duration } => {
            let end = home + JointVector::<N>::from_column_slice(delta);
            Sampled::new(&Quintic::new(*home, end, *duration).map_err(bad)?, period)
        }
        TrajectorySpec::SemiEllipse => return Err(input("semi-ellipse needs the Delta")),
    })
}

fn run_serial<const N: usize>(common: &Common, arm: &ArmModel<N>) -> Result<Report, CliError> {
    let spec = parse_trajectory(&common.args.trajectory, N, &common.file.name)?;
    if spec == TrajectorySpec::SemiEllipse {
        return Err(input(format!(
            "semi-ellipse is the Delta's task-space path (seed 001); {} is a serial arm. \
             Use t1, t2, scurve or quintic.",
            common.file.name
        )));
    }
    let default_home = JointVector::<N>::from_fn(|i, _| {
        let [lo, hi] = arm.actuators[i].position;
        if lo.is_finite() && hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            0.0
        }
    });
    let home = home_of(common, default_home)?;
    let motors: Option<[DcMotor; N]> = if common.file.motors.iter().all(Option::is_some) {
        let list: Vec<DcMotor> = common
            .file
            .motors
            .iter()
            .zip(arm.actuators.iter())
            .filter_map(|(m, a)| {
                m.map(|m| DcMotor {
                    resistance: m.resistance,
                    inductance: m.inductance,
                    inertia: m.inertia,
                    viscous: m.viscous,
                    torque_constant: m.torque_constant,
                    gear_friction: m.friction,
                    gear_ratio: a.gear_ratio,
                })
            })
            .collect();
        list.try_into().ok()
    } else {
        None
    };
    let controller = mismatch::scale_link_mass(arm, 1.0 + common.args.mismatch);
    let mut plant = serial_plant(arm, motors.as_ref(), common.args.seed);
    let trajectory = joint_trajectory(&spec, &home, common.period)?;
    let (extra, scale, units, drive) = match &motors {
        Some(m) => {
            let g2 = |i: usize| m[i].gear_ratio * m[i].gear_ratio;
            (
                JointVector::<N>::from_fn(|i, _| g2(i) * m[i].inertia),
                JointVector::<N>::from_fn(|i, _| torque_per_volt(&m[i]) * m[i].gear_ratio),
                "volts per rad, times k_t/R",
                (
                    JointVector::<N>::from_fn(|i, _| g2(i) * back_emf(&m[i])),
                    has_feedforward(&common.args.scheme),
                ),
            )
        }
        None => (
            JointVector::zeros(),
            JointVector::repeat(1.0),
            "torque units",
            (JointVector::zeros(), false),
        ),
    };
    let prepared = prepare_gains(common, &controller, &home, &extra, &scale, units)?;
    let limits = TorqueLimits::from_actuators(&arm.actuators);
    execute(
        common,
        &controller,
        &mut plant,
        &trajectory,
        &home,
        limits,
        prepared,
        drive,
    )
}

fn run_delta(common: &Common, model: &DeltaModel) -> Result<Report, CliError> {
    let spec = parse_trajectory(&common.args.trajectory, 3, &common.file.name)?;
    let centre = model
        .inverse_kinematics(&Vec3::new(0.0, 0.0, -0.43))
        .map_err(|e| input(format!("the Delta cannot reach (0, 0, -0.43) m: {e}")))?;
    let home = home_of(common, centre)?;
    let mut params = *model.parameters();
    let f = 1.0 + common.args.mismatch;
    params.platform_mass *= f;
    params.upper_arm_mass *= f;
    params.forearm_mass *= f;
    params.elbow_mass *= f;
    params.upper_arm_inertia *= f;
    let controller = DeltaModel::new(params).map_err(|e| input(format!("--mismatch: {e}")))?;
    let mut plant = Delta::new(*model).plant();
    plant.config.seed = common.args.seed;
    let trajectory = match spec {
        TrajectorySpec::SemiEllipse => {
            let path = CartesianTrajectory::new(DeltaIk(model), SemiEllipseCycle::seed_001(), 1e-2)
                .map_err(|e| input(format!("semi-ellipse: {e}")))?;
            Sampled::new(&path, common.period)
        }
        other => joint_trajectory(&other, &home, common.period)?,
    };
    let g = model.parameters().gear_ratio;
    let prepared = prepare_gains(
        common,
        &controller,
        &home,
        &JointVector::zeros(),
        &JointVector::repeat(g * g),
        "the paper's motor-side gains, times G^2",
    )?;
    let drive = (JointVector::zeros(), false);
    execute(
        common,
        &controller,
        &mut plant,
        &trajectory,
        &home,
        TorqueLimits::unlimited(),
        prepared,
        drive,
    )
}

fn print_table(report: &Report) {
    println!(
        "{} ({}), scheme {}, {} dynamics, trajectory {} ({:.3} s), period {} ms, mismatch {:+}",
        report.arm,
        report.file,
        report.scheme,
        report.dynamics,
        report.trajectory,
        report.duration,
        report.period * 1e3,
        report.mismatch
    );
    println!("gains: {} [{}]", report.gains.source, report.gains.units);
    let list = |v: &[f64]| v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ");
    println!(
        "  kp [{}]  ki [{}]  kd [{}]",
        list(&report.gains.kp),
        list(&report.gains.ki),
        list(&report.gains.kd)
    );
    if let Some(ilc) = &report.ilc {
        println!(
            "ILC: {}, gain [{}]{}{}",
            ilc.law,
            list(&ilc.gain),
            if ilc.gain_d.is_empty() {
                String::new()
            } else {
                format!(", gain_d [{}]", list(&ilc.gain_d))
            },
            if ilc.law.starts_with("p-type") {
                format!(", lead {}", ilc.lead)
            } else {
                String::new()
            },
        );
    }
    let n = report.joints.len();
    print!("{:>4}", "iter");
    for j in &report.joints {
        print!(" {:>11}", format!("rmse {}", short(j)));
    }
    print!(" {:>11}", "system");
    for j in &report.joints {
        print!(" {:>11}", format!("max {}", short(j)));
    }
    println!("  verdict");
    for (i, it) in report.iterations.iter().enumerate() {
        print!("{:>4}", i + 1);
        for v in &it.rmse {
            print!(" {v:>11.4e}");
        }
        print!(" {:>11.4e}", it.rmse_system);
        for v in &it.max_error {
            print!(" {v:>11.4e}");
        }
        let verdict = match (&it.failure, &it.convergence) {
            (Some(f), _) => f.clone(),
            (None, Some(c)) => c.clone(),
            (None, None) => String::new(),
        };
        println!("  {verdict}");
    }
    println!("units: rad (m for prismatic joints); {n} joints; errors on the true state");
}

fn short(name: &str) -> String {
    name.chars().take(6).collect()
}

pub fn run(args: &Args) -> Result<(), CliError> {
    if !SCHEMES.contains(&args.scheme.as_str()) {
        return Err(input(format!(
            "unknown scheme {:?}; valid: {}",
            args.scheme,
            SCHEMES.join(", ")
        )));
    }
    if args.iterations == 0 {
        return Err(input("--iterations must be at least 1"));
    }
    if !args.mismatch.is_finite() || args.mismatch <= -1.0 {
        return Err(input("--mismatch must be a number above -1 (e.g. 0.2 or -0.2)"));
    }
    if !args.settle.is_finite() || args.settle < 0.0 {
        return Err(input("--settle must be ≥ 0 s"));
    }
    let file = load_arm(&args.arm)?;
    let common = Common {
        args,
        file: &file,
        period: parse_seconds("--period", &args.period)?,
    };
    let report = match &file.model {
        AnyArm::Serial1(m) => run_serial(&common, m),
        AnyArm::Serial2(m) => run_serial(&common, m),
        AnyArm::Serial3(m) => run_serial(&common, m),
        AnyArm::Serial4(m) => run_serial(&common, m),
        AnyArm::Serial5(m) => run_serial(&common, m),
        AnyArm::Serial6(m) => run_serial(&common, m),
        AnyArm::Serial7(m) => run_serial(&common, m),
        AnyArm::Delta(m) => run_delta(&common, m),
    }?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&report).map_err(|e| CliError::Input(e.into()))?
        );
    } else {
        print_table(&report);
    }
    Ok(())
}
