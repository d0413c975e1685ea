//! `rtarm dynamics`: τ, M, h, g at one state.

use std::fmt::Write as _;
use std::path::PathBuf;

use rtarm_config::{ArmTask, Served};
use rtarm_core::{Dynamics, JointVector};
use serde::Serialize;

use rtarm_config::setup::parse_list;

use super::{CliError, load_arm, out};

#[derive(clap::Args)]
pub struct Args {
    /// Arm description (TOML), e.g. config/arms/puma560.toml.
    #[arg(long, value_name = "FILE")]
    arm: PathBuf,
    /// Joint positions, comma-separated (rad or m), one per joint.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    q: String,
    /// Joint velocities, comma-separated (rad/s or m/s); default all zero.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    qd: Option<String>,
    /// Joint accelerations, comma-separated (rad/s² or m/s²); default all zero.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    qdd: Option<String>,
    /// Print one JSON object: {"tau","mass_matrix","bias","gravity","implementation"}.
    #[arg(long)]
    json: bool,
}

/// The dynamics at one state, as plain vectors; serialises in the order
/// of `rtarm dynamics --json`.
#[derive(Serialize)]
struct Report {
    tau: Vec<f64>,
    mass_matrix: Vec<Vec<f64>>,
    bias: Vec<f64>,
    gravity: Vec<f64>,
    implementation: &'static str,
}

fn evaluate<const N: usize, D: Dynamics<N>>(model: &D, q: &[f64], qd: &[f64], qdd: &[f64]) -> Report {
    let (q, qd, qdd) = (
        JointVector::<N>::from_column_slice(q),
        JointVector::<N>::from_column_slice(qd),
        JointVector::<N>::from_column_slice(qdd),
    );
    let m = model.mass_matrix(&q);
    Report {
        tau: model.inverse_dynamics(&q, &qd, &qdd).as_slice().to_vec(),
        mass_matrix: (0..N).map(|i| (0..N).map(|j| m[(i, j)]).collect()).collect(),
        bias: model.bias(&q, &qd).as_slice().to_vec(),
        gravity: model.gravity(&q).as_slice().to_vec(),
        implementation: model.implementation().name(),
    }
}

/// [`evaluate`] on an arm of any size.
struct Evaluate {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
}

impl ArmTask for Evaluate {
    type Output = Report;

    fn run<const N: usize, D>(self, arm: Served<'_, N, D>) -> Report
    where
        D: Dynamics<N> + Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static,
    {
        evaluate(&arm.dynamics, &self.q, &self.qd, &self.qdd)
    }
}

pub fn run(args: &Args) -> Result<(), CliError> {
    let mut s = String::new();
    let arm = load_arm(&args.arm)?;
    let n = arm.model.dof();
    let zeros = vec!["0"; n].join(",");
    let list = |flag, text: &str| parse_list(flag, text, n, &arm.name).map_err(|e| CliError::Input(e.into()));
    let q = list("--q", &args.q)?;
    let qd = list("--qd", args.qd.as_deref().unwrap_or(&zeros))?;
    let qdd = list("--qdd", args.qdd.as_deref().unwrap_or(&zeros))?;
    let report = arm.model.dispatch(1.0, Evaluate { q, qd, qdd });
    if args.json {
        let _ = writeln!(
            s,
            "{}",
            serde_json::to_string(&report).map_err(|e| CliError::Input(e.into()))?
        );
        return out(format_args!("{s}"));
    }
    let _ = writeln!(
        s,
        "{} ({}), {n} joints, {} dynamics",
        arm.name,
        args.arm.display(),
        report.implementation
    );
    let width = arm.joint_names.iter().map(String::len).max().unwrap_or(0).max(12);
    let _ = write!(s, "{:<14}", "");
    for name in &arm.joint_names {
        let _ = write!(s, " {name:>width$}");
    }
    let _ = writeln!(s);
    for (label, values) in [
        ("tau", &report.tau),
        ("h (Coriolis)", &report.bias),
        ("g (gravity)", &report.gravity),
    ] {
        let _ = write!(s, "{label:<14}");
        for v in values {
            let _ = write!(s, " {v:>width$.6}");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "M(q):");
    for row in &report.mass_matrix {
        let _ = write!(s, "{:<14}", "");
        for v in row {
            let _ = write!(s, " {v:>width$.6}");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "units: N·m (revolute) or N (prismatic); M in kg·m² or kg");
    out(format_args!("{s}"))
}
