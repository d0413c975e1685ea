//! `rtarm experiments`: runs the seeds' experiments and writes the report
//! (`rtarm_experiments::report`) as README.md and PNG plots.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use rtarm_config::ArmFile;
use rtarm_experiments::report::{self, Report, ReportError};

use super::{CliError, load_arm, out};

#[derive(clap::Args)]
pub struct Args {
    /// Directory to write README.md and the PNG plots into.
    #[arg(long, value_name = "DIR", default_value = "docs/results")]
    out: PathBuf,
    /// Directory of the arm files (cmu-ddarm2, palletizer, delta-isir88).
    #[arg(long, value_name = "DIR", default_value = "config/arms")]
    arms: PathBuf,
    /// A reduced run (fewer iterations, a 2 × 3 sweep) for tests; the
    /// orderings that need the full run are then reported as not checked.
    #[arg(long)]
    quick: bool,
}

fn load(dir: &Path, name: &str) -> Result<ArmFile, CliError> {
    load_arm(&dir.join(name))
}

fn wrong_arm(e: ReportError) -> CliError {
    CliError::Input(anyhow::anyhow!("{e}"))
}

pub fn run(args: &Args) -> Result<(), CliError> {
    let cmu = load(&args.arms, "cmu-ddarm2.toml")?;
    let pallet = load(&args.arms, "palletizer.toml")?;
    let delta = load(&args.arms, "delta-isir88.toml")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))
        .map_err(CliError::Runtime)?;
    let clock = Instant::now();
    // The seeds are independent: each in a thread of its own, the report
    // in seed order.
    let done = |seed: &str, section| {
        eprintln!(
            "rtarm: seed {seed} done in {:.1} s",
            clock.elapsed().as_secs_f64()
        );
        section
    };
    let sections = std::thread::scope(|scope| {
        let seeds = [
            scope.spawn(|| done("003", report::seed003(&cmu))),
            scope.spawn(|| done("000", report::seed000(&pallet, args.quick))),
            scope.spawn(|| done("001", report::seed001(&delta, args.quick))),
        ];
        seeds
            .map(|s| s.join().expect("a seed's thread panicked"))
            .into_iter()
            .collect::<Result<Vec<_>, _>>()
    })
    .map_err(wrong_arm)?;

    let report = Report::new(&args.out.display().to_string(), args.quick, sections);
    for plot in &report.plots {
        let path = args.out.join(plot.file_name);
        plot.render(&path)
            .with_context(|| format!("cannot draw {}", path.display()))
            .map_err(CliError::Runtime)?;
    }
    let readme = args.out.join("README.md");
    std::fs::write(&readme, &report.markdown)
        .with_context(|| format!("cannot write {}", readme.display()))
        .map_err(CliError::Runtime)?;
    let (reproduced, missed) = report.tally();
    out(format_args!(
        "wrote {} and {} plots in {:.1} s; {} of {} orderings reproduced{}\n",
        readme.display(),
        report.plots.len(),
        clock.elapsed().as_secs_f64(),
        reproduced,
        report.checks.len(),
        if missed > 0 {
            format!(", {missed} NOT reproduced (see the README)")
        } else {
            String::new()
        }
    ))
}
