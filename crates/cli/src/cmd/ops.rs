//! `rtarm ops`: operations per inverse-dynamics call, generic vs customized.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::anyhow;
use serde::Serialize;

use super::{CliError, load_arm, out};

#[derive(clap::Args)]
pub struct Args {
    /// Arm description (TOML), e.g. config/arms/cmu-ddarm2.toml.
    #[arg(long, value_name = "FILE")]
    arm: PathBuf,
    /// Print one JSON object: {"arm", "dof", "generic", "customized",
    /// "luh_walker_paul", "reduction_vs_generic", "reduction_vs_luh_walker_paul",
    /// "customized_functions", "base"}; "base" is the code over base
    /// parameters: {"base_parameters", "friction_parameters",
    /// "inverse_dynamics", "friction", "functions", "with_file_zeros",
    /// "file_zeros"}.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Output<'a> {
    arm: &'a str,
    #[serde(flatten)]
    report: &'a rtarm_codegen::OpReport,
    base: &'a rtarm_codegen::BaseReport,
}

pub fn run(args: &Args) -> Result<(), CliError> {
    let mut s = String::new();
    let arm = load_arm(&args.arm)?;
    let report = rtarm_codegen::op_counts_any(&arm.model)
        .ok_or_else(|| {
            CliError::Input(anyhow!(
                "{}: {} is not a serial chain; its closed-form model has no Newton–Euler recursion to count",
                args.arm.display(),
                arm.name
            ))
        })?
        .map_err(|e| CliError::Input(anyhow!("{}: {e}", args.arm.display())))?;
    let base = rtarm_codegen::base_op_counts(&arm)
        .ok_or_else(|| CliError::Input(anyhow!("{}: not a serial chain", args.arm.display())))?
        .map_err(|e| CliError::Input(anyhow!("{}: base parameters: {e}", args.arm.display())))?;
    if args.json {
        let json = Output {
            arm: &arm.name,
            report: &report,
            base: &base,
        };
        let _ = writeln!(
            s,
            "{}",
            serde_json::to_string(&json).map_err(|e| CliError::Input(e.into()))?
        );
        return out(format_args!("{s}"));
    }
    let (g, c, l) = (&report.generic, &report.customized, &report.luh_walker_paul);
    let _ = writeln!(
        s,
        "{}: operations per inverse-dynamics call ({} joints)",
        arm.name, report.dof
    );
    let _ = writeln!(s, "{:<36} {:>6} {:>6} {:>6}", "", "mul", "add", "trig");
    let _ = writeln!(
        s,
        "{:<36} {:>6} {:>6} {:>6}",
        "Luh–Walker–Paul (150n−48, 131n−48)", l.mul, l.add, "-"
    );
    let _ = writeln!(
        s,
        "{:<36} {:>6} {:>6} {:>6}",
        "generic RNEA (rtarm-core)", g.mul, g.add, g.trig
    );
    let _ = writeln!(
        s,
        "{:<36} {:>6} {:>6} {:>6}",
        "customized (generated)", c.mul, c.add, c.trig
    );
    let b = &base.inverse_dynamics;
    let _ = writeln!(
        s,
        "{:<36} {:>6} {:>6} {:>6}",
        format!("customized, {} base parameters", base.base_parameters),
        b.mul,
        b.add,
        b.trig
    );
    let z = &base.with_file_zeros;
    let _ = writeln!(
        s,
        "{:<36} {:>6} {:>6} {:>6}",
        format!("  with its {} zero φ_b folded", base.file_zeros),
        z.mul,
        z.add,
        z.trig
    );
    let (rl, rg) = (&report.reduction_vs_luh_walker_paul, &report.reduction_vs_generic);
    let _ = writeln!(
        s,
        "reduction vs Luh–Walker–Paul: {:.1} % mul, {:.1} % add, {:.1} % total (Khosla reports about 56 % on the CMU DD Arm II)",
        rl.mul, rl.add, rl.total
    );
    let _ = writeln!(
        s,
        "reduction vs generic:         {:.1} % mul, {:.1} % add, {:.1} % total",
        rg.mul, rg.add, rg.total
    );
    let _ = writeln!(
        s,
        "counted from the code: the generic RNEA on an instrumented scalar, the generated code's statements"
    );
    let _ = writeln!(
        s,
        "customized folds the file's zero parameters; the base-parameter code takes any φ_b (identified values) and its friction adds {} mul, {} add",
        base.friction.mul, base.friction.add
    );
    out(format_args!("{s}"))
}
