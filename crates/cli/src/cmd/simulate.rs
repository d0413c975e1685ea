//! `rtarm simulate`: one law against the in-process plant (no CAN), for a
//! number of iterations, with optional ILC on top. The work is the
//! rtarm-simulate crate's; this prints it (table or JSON) and writes the
//! CSV.

use std::fmt::Write as _;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use rtarm_config::setup::parse_seconds;
use rtarm_simulate::{Request, Simulation, SimulationReport, SpecError, simulate_file};

use super::{CliError, load_arm, out};

const AFTER_HELP: &str = "\
Trajectory SPEC (joint moves are relative to --home):
  t1[:AMP[@DUR]]          Khosla's T1: joint 2 out by AMP rad and back in DUR (default 1 rad @ 3.75s)
  t2[:AMP[@DUR]]          Khosla's T2: joints 1 and 2 out in opposite directions and back
  scurve:D1,..,Dn[@DUR]   jerk-limited S-curve by (D1..Dn) rad in DUR (default 2s)
  quintic:D1,..,Dn[@DUR]  rest-to-rest quintic by (D1..Dn) in DUR (default 2s)
  semi-ellipse            seed 001's Delta path, (0.2,0,-0.43) m to (-0.2,0,-0.43) m and back (Delta only)
  file:PATH.csv           samples t,q1..,qd1..,qdd1.. (absolute positions), e.g. from rtarm excite
  DUR is seconds, with an optional s or ms suffix.

Gains (the rule rtarmd uses too, docs/gains.md): --kp/--kd[/--ki] as given; else --omega W,
derived at W; else the arm file's [gains.<scheme>], converted once from its units (volt: times
G k_t/R; motor: times G^2); else derived: critically damped at omega = min(80, 0.16/period) rad/s
about M(home). The output says which. ijc/ct/rct/fed/rfed take acceleration units (1/s^2, 1/s);
the others torque units (N*m/rad, N*m/(rad*s), N*m*s/rad).

Drive (--drive): torque is a torque drive (CiA 402 CST, what rtarmd drives); voltage is seed 000's
amplifier (the back-emf is the plant's, feedforward laws compensate it). Default: voltage when
every joint has a [joint.motor] (the palletizer), else torque. Use --drive torque to simulate
exactly what rtarmd runs.

ILC (on top of any scheme): --ilc p-type  u += PHI e(k+l)   --ilc-gain PHI --ilc-lead l
                            --ilc pd-type u += L e + G de    --ilc-gain L --ilc-gain-d G
  gains in N*m/rad (N*m*s/rad), one value or one per joint.
  Designed by default (--ilc-design on): from the arm's model linearised along the trajectory,
  the loop's gains and the period, a zero-phase Q-filter (--ilc-filter ALPHA) per joint, and for
  p-type the gain and lead, are chosen so that sup_w |Q (1 - L P)| < 1 with a margin (monotonic
  convergence, docs/ilc.md), then checked on the whole arm with the joints coupled through M^-1
  (where that fails, every gain is lowered by one factor and the filters widened); the output
  says what was chosen and why. What you give
  (--ilc-gain, --ilc-lead, --ilc-filter) is kept and the rest designed around it.
  --ilc-design off: the fixed defaults PHI = K_p, l = 2/(omega T), L = 0.034 K_p, G = 0.1 K_d
  (seed 001's ratios), with K in torque units, and no Q-filter.
  Guarded by default (--ilc-guard on): the best iteration's input is kept; 3 iterations in a row
  above 1.2x the best RMSE revert to it and halve the learning gain; above 4x the best (or once
  the gain is below 1/64) learning freezes and the best input is held, instead of the run
  stopping on the error bound. The table's guard column says what it did (strike, reverted,
  frozen, held). --ilc-guard off: learn unguarded.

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
    /// Start (and home) joint positions, comma-separated; default: the arm file's [arm] home, else the middle of the limits.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    home: Option<String>,
    /// Derive the gains at this servo bandwidth (rad/s) instead of the default rule.
    #[arg(long, value_name = "W")]
    omega: Option<f64>,
    /// K_p in the scheme's units: one value or one per joint (with --kd).
    #[arg(long, value_name = "LIST")]
    kp: Option<String>,
    /// K_i (pid): one value or one per joint.
    #[arg(long, value_name = "LIST")]
    ki: Option<String>,
    /// K_d in the scheme's units: one value or one per joint (with --kp).
    #[arg(long, value_name = "LIST")]
    kd: Option<String>,
    /// Torque limit per joint (N*m or N), one value or one per joint; default: the arm file's.
    #[arg(long, value_name = "LIST")]
    torque_limit: Option<String>,
    /// torque (CST, as rtarmd) or voltage (seed 000's amplifier); default: see below.
    #[arg(long, value_name = "MODE")]
    drive: Option<String>,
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
    /// Zero-phase Q-filter pole α (0 ≤ α < 1) applied to the learned input; default: designed.
    #[arg(long, value_name = "ALPHA")]
    ilc_filter: Option<f64>,
    /// Guard the learned input (revert, lower the gain, freeze): on or off (default on).
    #[arg(long, value_name = "on|off", value_parser = on_off)]
    ilc_guard: Option<bool>,
    /// Design the Q-filter (and p-type gain and lead) that are not given: on or off (default on).
    #[arg(long, value_name = "on|off", value_parser = on_off)]
    ilc_design: Option<bool>,
    /// Keep what ILC learns in this file: restored before the first
    /// iteration when it exists (same arm, scheme, trajectory and period),
    /// written atomically after the last, so learning survives restarts.
    #[arg(long, value_name = "FILE")]
    ilc_memory: Option<PathBuf>,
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

fn on_off(s: &str) -> Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(format!("{s:?}: on or off")),
    }
}

fn input(e: SpecError) -> CliError {
    match e {
        // The file system failed, not the user's arguments.
        SpecError::Store(rtarm_config::ilc_store::StoreError::Io(..)) => {
            CliError::Runtime(anyhow::anyhow!("{e}"))
        }
        e => CliError::Input(anyhow::anyhow!("{e}")),
    }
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

fn write_csv(path: &Path, sim: &Simulation) -> Result<(), CliError> {
    let mut s = String::from("iteration,t");
    for prefix in ["q_d", "q", "tau"] {
        for j in 1..=sim.joints {
            let _ = write!(s, ",{prefix}{j}");
        }
    }
    s.push('\n');
    for (i, rows) in sim.samples.iter().enumerate() {
        for k in 0..rows.time.len() {
            let _ = write!(s, "{},{:.6}", i + 1, rows.time[k]);
            for v in [&rows.desired[k], &rows.actual[k], &rows.torque[k]] {
                for x in v {
                    let _ = write!(s, ",{x:.9e}");
                }
            }
            s.push('\n');
        }
    }
    std::fs::write(path, s)
        .with_context(|| format!("cannot write {}", path.display()))
        .map_err(CliError::Runtime)
}

fn table(report: &SimulationReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} ({}), scheme {}, {} dynamics, {} drive, trajectory {} ({:.3} s), period {} ms, mismatch {:+}",
        report.arm,
        report.file,
        report.scheme,
        report.dynamics,
        report.drive,
        report.trajectory,
        report.duration,
        report.period * 1e3,
        report.mismatch
    );
    let _ = writeln!(s, "{}", report.gains);
    let list = |v: &[f64]| v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ");
    if let Some(ilc) = &report.ilc {
        let _ = writeln!(
            s,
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
        let _ = writeln!(
            s,
            "  Q-filter: {}",
            ilc.filter.map_or("none".to_string(), |a| format!(
                "zero-phase first order, pole {a:.4}"
            ))
        );
        if let Some(d) = &ilc.design {
            let _ = writeln!(s, "  design: {d}");
        }
        let _ = writeln!(s, "  guard: {}", ilc.guard.as_deref().unwrap_or("off"));
    }
    let n = report.joints.len();
    let legend: Vec<String> = report
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| format!("j{} {j}", i + 1))
        .collect();
    let _ = writeln!(s, "joints: {}", legend.join(", "));
    let _ = write!(s, "{:>4}", "iter");
    for i in 1..=n {
        let _ = write!(s, " {:>11}", format!("rmse j{i}"));
    }
    let _ = write!(s, " {:>11}", "system");
    for i in 1..=n {
        let _ = write!(s, " {:>11}", format!("max j{i}"));
    }
    let _ = writeln!(s, "  verdict");
    for (i, it) in report.iterations.iter().enumerate() {
        let _ = write!(s, "{:>4}", i + 1);
        for v in &it.rmse {
            let _ = write!(s, " {v:>11.4e}");
        }
        let _ = write!(s, " {:>11.4e}", it.rmse_system);
        for v in &it.max_error {
            let _ = write!(s, " {v:>11.4e}");
        }
        let mut verdict = match (&it.failure, &it.convergence) {
            (Some(f), _) => f.clone(),
            (None, Some(c)) => c.clone(),
            (None, None) => String::new(),
        };
        if let (Some(g), Some(scale)) = (it.guard, it.gain_scale) {
            let _ = write!(verdict, ", guard {g}");
            if scale < 1.0 {
                let _ = write!(verdict, " (gain x{scale})");
            }
        }
        let _ = writeln!(s, "  {verdict}");
    }
    let _ = writeln!(
        s,
        "units: rad (m for prismatic joints); {n} joints; errors on the true state"
    );
    s
}

pub fn run(args: &Args) -> Result<(), CliError> {
    let request = Request {
        scheme: args.scheme.clone(),
        trajectory: args.trajectory.clone(),
        iterations: args.iterations,
        period: parse_seconds("--period", &args.period).map_err(|e| input(e.into()))?,
        mismatch: args.mismatch,
        home: args.home.clone(),
        omega: args.omega,
        kp: args.kp.clone(),
        ki: args.ki.clone(),
        kd: args.kd.clone(),
        torque_limit: args.torque_limit.clone(),
        drive: args.drive.clone(),
        settle: args.settle,
        ilc: args.ilc.clone(),
        ilc_gain: args.ilc_gain.clone(),
        ilc_gain_d: args.ilc_gain_d.clone(),
        ilc_lead: args.ilc_lead,
        ilc_filter: args.ilc_filter,
        ilc_guard: args.ilc_guard,
        ilc_design: args.ilc_design,
        seed: args.seed,
        record: args.csv.is_some(),
        ilc_memory: args.ilc_memory.clone(),
    };
    request.validate().map_err(input)?;
    let file = load_arm(&args.arm)?;
    let progress = Progress::new(args.iterations);
    let sim = simulate_file(&file, &request, &mut |done| progress.show(done)).map_err(input)?;
    if let Some(path) = &args.csv {
        write_csv(path, &sim)?;
    }
    if args.json {
        let json = serde_json::to_string(&sim.report)
            .context("cannot encode the report")
            .map_err(CliError::Runtime)?;
        out(format_args!("{json}\n"))
    } else {
        out(format_args!("{}", table(&sim.report)))
    }
}
