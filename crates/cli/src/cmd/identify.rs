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
predicted, or with --validation-data LOG all of --data estimates and that separate log is predicted.
--physical constrains every link to a positive-definite pseudo-inertia (a mass density exists)
by a log-barrier interior-point method, and writes those standard parameters to --out.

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
    /// Estimate from this log (rtarmd telemetry CSV or `rtarm simulate --csv`).
    #[arg(long, value_name = "LOG.csv")]
    data: Option<PathBuf>,
    /// Write the identified arm file here (with --data).
    #[arg(long, value_name = "MODEL.toml")]
    out: Option<PathBuf>,
    /// Low-pass cut-off of the zero-phase filter (Hz).
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    cutoff: f64,
    /// Fraction of each log segment kept out for validation (its end);
    /// 0 with --validation-data.
    #[arg(long, value_name = "X", default_value_t = 0.25)]
    validation: f64,
    /// Leave out each joint's samples slower than this (rad/s or m/s), in
    /// the estimate and the validation: about a velocity reversal the
    /// friction is no Coulomb step.
    #[arg(long, value_name = "SPEED", default_value_t = 0.0)]
    min_speed: f64,
    /// Validate on this separate log instead (all of --data estimates).
    #[arg(long, value_name = "LOG.csv")]
    validation_data: Option<PathBuf>,
    /// Physically consistent estimate: every link's pseudo-inertia positive
    /// definite (Wensing, Kim & Slotine 2017), what the data cannot see kept
    /// at the arm file's values.
    #[arg(long)]
    physical: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

fn serial(args: &Args) -> Result<SerialArm, CliError> {
    let file = load_arm(&args.arm)?;
    SerialArm::from_file(&file).map_err(|e| CliError::Input(anyhow!("{}: {e}", args.arm.display())))
}

pub fn run(args: &Args) -> Result<(), CliError> {
    match (&args.data, args.classes) {
        (Some(data), false) => estimate(args, data),
        (None, true) => classes(args),
        _ => Err(CliError::Input(anyhow!(
            "say what to identify: --classes (the structure's parameter classes) or --data LOG (estimate)"
        ))),
    }
}

fn estimate(args: &Args, data: &std::path::Path) -> Result<(), CliError> {
    use rtarm_identify::estimation::{EstimateOptions, read_log};
    let bad_options = args.cutoff.is_nan()
        || args.cutoff <= 0.0
        || !(0.0..1.0).contains(&args.validation)
        || !(args.min_speed >= 0.0 && args.min_speed.is_finite());
    if bad_options {
        return Err(CliError::Input(anyhow!(
            "--cutoff must be positive, --validation in [0, 1), --min-speed 0 or more"
        )));
    }
    let file = load_arm(&args.arm)?;
    let arm =
        SerialArm::from_file(&file).map_err(|e| CliError::Input(anyhow!("{}: {e}", args.arm.display())))?;
    let b = base_parameters(
        &arm,
        &StackOptions {
            states: args.states,
            seed: args.seed,
        },
    );
    let text = std::fs::read_to_string(data)
        .map_err(|e| CliError::Input(anyhow!("cannot read {}: {e}", data.display())))?;
    let input = |e: rtarm_identify::IdentifyError| CliError::Input(anyhow!("{}: {e}", data.display()));
    let log = read_log(&text, arm.joints()).map_err(input)?;
    let options = EstimateOptions {
        cutoff: args.cutoff,
        validation: if args.validation_data.is_some() {
            0.0
        } else {
            args.validation
        },
        physical: args.physical,
        min_speed: args.min_speed,
    };
    let mut e = rtarm_identify::estimation::estimate(&arm, &b, &log, &options).map_err(input)?;
    let prior = b.regroup(&arm.standard);
    if let Some(path) = &args.validation_data {
        let text = std::fs::read_to_string(path)
            .map_err(|err| CliError::Input(anyhow!("cannot read {}: {err}", path.display())))?;
        let input =
            |err: rtarm_identify::IdentifyError| CliError::Input(anyhow!("{}: {err}", path.display()));
        let vlog = read_log(&text, arm.joints()).map_err(input)?;
        let (relative, rms) =
            rtarm_identify::estimation::validate(&arm, &b, &vlog, &e.values, &options).map_err(input)?;
        e.validation_relative = relative;
        e.validation_rms = rms;
        let (_, file_rms) =
            rtarm_identify::estimation::validate(&arm, &b, &vlog, &prior, &options).map_err(input)?;
        e.file_rms = file_rms;
    }
    let written = match &args.out {
        Some(path) => {
            let source = std::fs::read_to_string(&args.arm)
                .map_err(|err| CliError::Input(anyhow!("cannot read {}: {err}", args.arm.display())))?;
            let provenance = format!("{} from {}", args.arm.display(), data.display());
            let w = match &e.physical {
                Some(p) => rtarm_identify::model_file::identified_file_from_standard(
                    &source,
                    &file,
                    &arm,
                    &p.standard,
                    &format!("{provenance}, physically consistent"),
                ),
                None => rtarm_identify::model_file::identified_file(
                    &source,
                    &file,
                    &arm,
                    &b,
                    &e.values,
                    &provenance,
                ),
            }
            .map_err(input)?;
            rtarm_config::parse_arm(&w.text, path)
                .map_err(|err| CliError::Runtime(anyhow!("the identified file does not load: {err}")))?;
            std::fs::write(path, &w.text)
                .map_err(|err| CliError::Runtime(anyhow!("cannot write {}: {err}", path.display())))?;
            Some((path.clone(), w.notes))
        }
        None => None,
    };
    if args.json {
        let params: Vec<_> = (0..b.len())
            .map(|i| json!({"name": b.name(i), "estimate": e.values[i], "std": e.std[i], "file": prior[i]}))
            .collect();
        let v = json!({
            "arm": arm.name,
            "log": log.format,
            "samples": e.samples,
            "decimation": e.decimation,
            "condition": e.condition,
            "noise": e.noise,
            "validation_rms": e.validation_rms,
            "file_validation_rms": e.file_rms,
            "validation_relative": e.validation_relative,
            "estimation_relative": e.estimation_relative,
            "validation_log": args.validation_data.as_ref().map(|p| p.display().to_string()),
            "physical": e.physical.as_ref().map(|p| json!({
                "unconstrained": p.unconstrained,
                "weighted_residual": p.residual,
                "margin": p.margin,
                "steps": p.steps,
            })),
            "base": params,
            "written": written.as_ref().map(|(p, _)| p.display().to_string()),
        });
        return out(format_args!("{v}\n"));
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} base parameters from {} ({}, {} segment(s)); {} samples to estimate, {} to validate (every {}th, cut-off {} Hz)",
        arm.name,
        b.len(),
        data.display(),
        log.format,
        log.segments.len(),
        e.samples[0],
        e.samples[1],
        e.decimation,
        args.cutoff
    );
    let _ = writeln!(
        s,
        "condition number of the weighted base regressor (unit columns): {:.1}",
        e.condition
    );
    let _ = writeln!(
        s,
        "{:>8} {:>14} {:>11} {:>8} {:>14}",
        "base", "estimate", "std", "std %", "arm file"
    );
    for (i, file_value) in prior.iter().enumerate() {
        let _ = writeln!(
            s,
            "{:>8} {:>14.6e} {:>11.3e} {:>8.2} {:>14.6e}",
            b.name(i),
            e.values[i],
            e.std[i],
            100.0 * e.std[i] / e.values[i].abs().max(f64::MIN_POSITIVE),
            file_value
        );
    }
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        s,
        "torque noise per joint (estimation residual): [{}]",
        list(&e.noise)
    );
    if let Some(p) = &e.physical {
        let _ = writeln!(
            s,
            "physically consistent ({} Newton steps): weighted residual {:.4e} (unconstrained {:.4e}, +{:.2} %); smallest pseudo-inertia eigenvalue / largest per link: [{}]",
            p.steps,
            p.residual[1],
            p.residual[0],
            100.0 * (p.residual[1] / p.residual[0].max(f64::MIN_POSITIVE) - 1.0),
            list(&p.margin)
        );
    }
    let on = match &args.validation_data {
        Some(p) => format!(" (on {})", p.display()),
        None => String::new(),
    };
    let _ = writeln!(s, "validation rms per joint{on}: [{}]", list(&e.validation_rms));
    let _ = writeln!(
        s,
        "  the arm file's own parameters there: [{}]",
        list(&e.file_rms)
    );
    let _ = writeln!(
        s,
        "relative prediction error: validation {:.3e}, estimation {:.3e}",
        e.validation_relative, e.estimation_relative
    );
    if let Some((path, notes)) = written {
        let _ = writeln!(
            s,
            "wrote {} (served by {} dynamics)",
            path.display(),
            served_by(&path)
        );
        for n in notes {
            let _ = writeln!(s, "  note: {n}");
        }
    }
    out(format_args!("{s}"))
}

/// `k` to 12 significant digits: a regrouping coefficient is a product of
/// the file's lengths and masses, found numerically (1 comes out as
/// 1.0000000000000009).
fn digits_12(k: f64) -> f64 {
    format!("{k:.11e}").parse().unwrap_or(k)
}

/// Which dynamics serve the arm file at `path` (the setup stage's choice).
fn served_by(path: &std::path::Path) -> &'static str {
    rtarm_config::load_arm(path).map_or("no", |f| f.model.implementation().name())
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
                    .map(|(c, k)| {
                        json!({"parameter": Parameter::at(c).to_string(), "coefficient": digits_12(k)})
                    })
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

#[cfg(test)]
mod test {
    use super::digits_12;

    #[test]
    fn regrouping_coefficients_keep_12_significant_digits() {
        assert_eq!(digits_12(1.0000000000000009), 1.0);
        // −a₂² of the PUMA 560 (a₂ = 0.4318 m).
        assert_eq!(digits_12(-0.18645124000000003), -0.18645124);
        assert_eq!(digits_12(1.234567890123456e-5), 1.23456789012e-5);
        assert_eq!(digits_12(0.0), 0.0);
    }
}
