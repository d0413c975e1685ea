//! `rtarm excite`: an exciting trajectory for identification (finite
//! Fourier series within the joint limits, low condition number of the
//! stacked base regressor). The search is rtarm-identify's; this prints its
//! progress and writes the CSV.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context as _, anyhow};
use rtarm_config::setup::parse_seconds;
use rtarm_identify::SerialArm;
use rtarm_identify::classes::{StackOptions, base_parameters};
use rtarm_identify::excitation::{ExciteOptions, excite, to_csv};

use super::{CliError, load_arm, out};

const AFTER_HELP: &str = "\
The trajectory: q_i(t) = q_i0 + sum_l a_il/(w l) sin(w l t) - b_il/(w l) cos(w l t), w = 2 pi/PERIOD
(Swevers et al. 1997), about the middle of each joint's position range, scaled joint by joint to
--margin of its position and velocity limits (the arm file's; 2 rad/s where it has none) and of
--acceleration (arm files have no acceleration limit); candidates whose torque with the file's
parameters exceeds --margin of a torque limit are refused. Random search over the coefficients,
then local refinement, for the smallest condition number of the stacked base regressor (columns
scaled to unit norm; `rtarm identify --classes` lists the base parameters). Deterministic for a
--seed. The CSV (t,q1..,qd1..,qdd1..) is the `file:` trajectory of `rtarm simulate`.

Examples:
  rtarm excite --arm config/arms/cmu-ddarm2.toml --harmonics 3 --candidates 5 --refinements 10 --out excite.csv";

#[derive(clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Arm description (TOML), e.g. config/arms/cmu-ddarm2.toml.
    #[arg(long, value_name = "FILE")]
    arm: PathBuf,
    /// Write the trajectory here (CSV: t,q1..,qd1..,qdd1..).
    #[arg(long, value_name = "FILE.csv")]
    out: Option<PathBuf>,
    /// Fundamental period of the series, e.g. 10s.
    #[arg(long, value_name = "T", default_value = "10s")]
    period: String,
    /// Harmonics per joint.
    #[arg(long, value_name = "N", default_value_t = 5)]
    harmonics: usize,
    /// Length of the written trajectory (default: two periods).
    #[arg(long, value_name = "T")]
    duration: Option<String>,
    /// Sample step of the written trajectory.
    #[arg(long, value_name = "T", default_value = "1ms")]
    step: String,
    /// Acceleration limit per joint (rad/s^2 or m/s^2).
    #[arg(long, value_name = "A", default_value_t = 5.0)]
    acceleration: f64,
    /// Fraction of each limit the trajectory may use.
    #[arg(long, value_name = "X", default_value_t = 0.9)]
    margin: f64,
    /// Random candidates.
    #[arg(long, value_name = "N", default_value_t = 30)]
    candidates: usize,
    /// Local refinement steps.
    #[arg(long, value_name = "N", default_value_t = 150)]
    refinements: usize,
    /// Seed of the search.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

pub fn run(args: &Args) -> Result<(), CliError> {
    let input = |e: rtarm_config::setup::SetupError| CliError::Input(anyhow!("{e}"));
    let period = parse_seconds("--period", &args.period).map_err(input)?;
    let step = parse_seconds("--step", &args.step).map_err(input)?;
    let duration = match &args.duration {
        Some(d) => parse_seconds("--duration", d).map_err(input)?,
        None => 2.0 * period,
    };
    let margin_ok = args.margin > 0.0 && args.margin <= 1.0;
    if args.harmonics == 0 || !margin_ok || args.acceleration.is_nan() || args.acceleration <= 0.0 {
        return Err(CliError::Input(anyhow!(
            "--harmonics must be at least 1, --margin in (0, 1], --acceleration positive"
        )));
    }
    let file = load_arm(&args.arm)?;
    let arm =
        SerialArm::from_file(&file).map_err(|e| CliError::Input(anyhow!("{}: {e}", args.arm.display())))?;
    let base = base_parameters(&arm, &StackOptions::default());
    let options = ExciteOptions {
        period,
        harmonics: args.harmonics,
        candidates: args.candidates.max(1),
        refinements: args.refinements,
        seed: args.seed,
        acceleration: args.acceleration,
        margin: args.margin,
        ..ExciteOptions::default()
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} base parameters; Fourier series, period {period} s, {} harmonics",
        arm.name,
        base.len(),
        args.harmonics
    );
    for (name, l) in arm.joint_names.iter().zip(&arm.limits) {
        let _ = writeln!(
            s,
            "  {name}: position [{:.4}, {:.4}], velocity {} ({}), acceleration {} (--acceleration)",
            l.position[0],
            l.position[1],
            l.velocity,
            if l.velocity_from_file {
                "arm file"
            } else {
                "default: none in the arm file"
            },
            args.acceleration
        );
    }
    out(format_args!("{s}"))?;
    let result = excite(&arm, &base, &options, &mut |line| {
        eprintln!("rtarm excite: {line}")
    });
    let mut s = String::new();
    let _ = writeln!(
        s,
        "condition number of the stacked base regressor (unit columns): {:.1} (best random candidate {:.1}); unscaled {:.3e}",
        result.condition, result.condition_random, result.condition_unscaled
    );
    if result.torque_ratio > 0.0 {
        let _ = writeln!(
            s,
            "largest torque along it with the file's model: {:.0} % of a limit",
            100.0 * result.torque_ratio
        );
    }
    if let Some(path) = &args.out {
        std::fs::write(path, to_csv(&result.trajectory, step, duration))
            .with_context(|| format!("cannot write {}", path.display()))
            .map_err(CliError::Runtime)?;
        let _ = writeln!(
            s,
            "wrote {} ({duration} s every {step} s); next: rtarm simulate --arm {} --scheme ct --trajectory file:{} --csv log.csv, then rtarm identify --arm {} --data log.csv",
            path.display(),
            args.arm.display(),
            path.display(),
            args.arm.display()
        );
    }
    out(format_args!("{s}"))
}
