//! `rtarm identify`: the parameter classes and base parameters of an arm's
//! structure (`--classes`), or the base and friction parameters estimated
//! from a log (`--data`). The work is rtarm-identify's; this prints it.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::anyhow;
use rtarm_core::dynamics::regressor::Parameter;
use rtarm_identify::SerialArm;
use rtarm_identify::classes::{ParameterClass, StackOptions, base_parameters};
use serde_json::json;

use super::{CliError, load_arm, out};

const AFTER_HELP: &str = "\
Standard parameters, 14 per joint (Khalil's names, joint frames of the arm file, inertia about the
joint-frame origin): M MX MY MZ XX XY XZ YY YZ ZZ, then IA (rotor inertia G^2 Jm), FV (viscous),
FC+ and FC- (Coulomb for qd > 0 and qd < 0). Classes (seed 003 section 3): identifiable alone,
only in combination (folded into a base parameter: ZZR1 = ZZ1 + IA1 + YY2 + ...), unidentifiable
(no effect on any torque). Computed numerically from the regressor stacked at random states within
the joint limits (docs/identification.md).

Estimation (--data): the log is rtarmd's telemetry CSV (q, qd, torque columns) or `rtarm simulate
--csv` (q, tau). Positions (and velocities when logged) are low-pass filtered forwards and
backwards (zero phase), differentiated by central differences, the torque and the regressor are
filtered alike, and the base plus friction parameters are estimated by least squares weighted by
each joint's residual noise; the last --validation fraction of the samples is kept out and
predicted.

Examples:
  rtarm identify --classes --arm config/arms/puma560.toml
  rtarm identify --classes --arm config/arms/cmu-ddarm2.toml --json";

#[derive(clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Arm description (TOML), e.g. config/arms/puma560.toml.
    #[arg(long, value_name = "FILE")]
    arm: PathBuf,
    /// Print the parameter classes and the base parameters of the arm's structure.
    #[arg(long)]
    classes: bool,
    /// Random states stacked for the rank test.
    #[arg(long, value_name = "N", default_value_t = 120)]
    states: usize,
    /// Seed of the random states.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

fn serial(args: &Args) -> Result<SerialArm, CliError> {
    let file = load_arm(&args.arm)?;
    SerialArm::from_file(&file).map_err(|e| CliError::Input(anyhow!("{}: {e}", args.arm.display())))
}

pub fn run(args: &Args) -> Result<(), CliError> {
    if !args.classes {
        return Err(CliError::Input(anyhow!(
            "say what to identify: --classes (the structure's parameter classes)"
        )));
    }
    classes(args)
}

fn classes(args: &Args) -> Result<(), CliError> {
    if args.states < 2 {
        return Err(CliError::Input(anyhow!("--states must be at least 2")));
    }
    let arm = serial(args)?;
    let options = StackOptions {
        states: args.states,
        seed: args.seed,
    };
    let b = base_parameters(&arm, &options);
    let phib = b.regroup(&arm.standard);
    let names = |class: ParameterClass| -> Vec<String> {
        b.of_class(class)
            .iter()
            .map(|c| Parameter::at(*c).to_string())
            .collect()
    };
    if args.json {
        let standard: Vec<_> = (0..arm.parameter_count())
            .map(|c| {
                json!({
                    "name": Parameter::at(c).to_string(),
                    "joint": c / 14 + 1,
                    "class": b.classes[c].name(),
                    "value": arm.standard[c],
                })
            })
            .collect();
        let base: Vec<_> = (0..b.len())
            .map(|i| {
                let terms: Vec<_> = b
                    .expression(i)
                    .into_iter()
                    .map(|(c, k)| json!({"parameter": Parameter::at(c).to_string(), "coefficient": k}))
                    .collect();
                json!({"name": b.name(i), "value": phib[i], "terms": terms})
            })
            .collect();
        let v = json!({
            "arm": arm.name,
            "joints": arm.joints(),
            "standard_count": arm.parameter_count(),
            "base_count": b.len(),
            "states": b.states,
            "rank_gap": [b.smallest_kept, b.largest_dropped],
            "standard": standard,
            "base": base,
        });
        return out(format_args!("{v}\n"));
    }
    let mut s = String::new();
    let friction = b
        .base
        .iter()
        .filter(|&&c| Parameter::at(c).kind.is_friction())
        .count();
    let _ = writeln!(
        s,
        "{}: {} standard parameters ({} joints x 14), {} base parameters ({} inertial and rotor, {} friction)",
        arm.name,
        arm.parameter_count(),
        arm.joints(),
        b.len(),
        b.len() - friction,
        friction
    );
    let _ = writeln!(
        s,
        "rank test: {} random states; kept columns' smallest residual {:.3e}, dropped columns' largest {:.3e}",
        b.states, b.smallest_kept, b.largest_dropped
    );
    for (class, title) in [
        (ParameterClass::Identifiable, "identifiable alone"),
        (ParameterClass::Combined, "only in combination"),
        (ParameterClass::Unidentifiable, "unidentifiable"),
    ] {
        let list = names(class);
        let _ = writeln!(s, "{title} ({}): {}", list.len(), list.join(" "));
    }
    let _ = writeln!(s, "base parameters (value from the arm file):");
    for (i, value) in phib.iter().enumerate() {
        let _ = writeln!(s, "  {value:>13.6e}  {}", b.formula(i));
    }
    out(format_args!("{s}"))
}
