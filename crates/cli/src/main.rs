//! `rtarm`: the command-line tool. Thin: parse arguments, call the
//! libraries, print. Exit codes: 0 ok, 1 runtime failure, 2 bad input.

mod cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// rtarm: a hard-real-time robot-arm controller. This tool inspects arm
/// files and their dynamics, runs control laws against the simulated arm,
/// reproduces the papers' experiments, plots CSV files, and talks to a running rtarmd
/// (status, run, stop, reload, fault-reset).
///
/// Arm files live in config/arms/ (PUMA 560, CMU DD Arm II scale model,
/// palletizer, Delta ISIR 88). Every subcommand has --help with an example.
#[derive(Parser)]
#[command(name = "rtarm", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print τ, M(q), h(q, q̇) and g(q) of an arm at one state.
    ///
    /// Example: rtarm dynamics --arm config/arms/puma560.toml --q 0,0.5,-0.3,0,0.2,0 --qd 1,0,0,0,0,0
    Dynamics(cmd::dynamics::Args),
    /// Count multiplications, additions and trigonometric calls per
    /// inverse-dynamics call: textbook, generic and customized code.
    ///
    /// Example: rtarm ops --arm config/arms/cmu-ddarm2.toml
    Ops(cmd::ops::Args),
    /// Run a control law against the simulated plant (in process, no CAN)
    /// and print per-iteration RMSE and maximum error.
    ///
    /// Example: rtarm simulate --arm config/arms/cmu-ddarm2.toml --scheme ct --trajectory t1 --period 2ms
    Simulate(Box<cmd::simulate::Args>),
    /// Identification (seed 003): the parameter classes and base parameters
    /// of an arm's structure, or the parameters estimated from a log.
    ///
    /// Example: rtarm identify --classes --arm config/arms/puma560.toml
    Identify(cmd::identify::Args),
    /// Write an exciting trajectory for identification (Fourier series within
    /// the joint limits, low condition number of the base regressor).
    ///
    /// Example: rtarm excite --arm config/arms/cmu-ddarm2.toml --harmonics 3 --candidates 5 --refinements 10 --out excite.csv
    Excite(cmd::excite::Args),
    /// Reproduce the seeds' experiments and write docs/results/ (tables, PNG plots).
    ///
    /// Example: rtarm experiments --out docs/results
    Experiments(cmd::experiments::Args),
    /// Plot columns of a CSV file (rtarmd --telemetry, rtarm simulate --csv,
    /// any CSV with a header row) as a PNG line plot with axes, ticks and legend.
    ///
    /// Example: rtarm plot tel.csv --x t --y error1,error2,error3 --out tel.png
    Plot(cmd::plot::Args),
    /// Ask a running rtarmd how it is: state, scheme, program, wake-up
    /// latency, counters, last repetition's RMSE, drive states.
    ///
    /// Example: rtarm status --socket /run/rtarm/can0.sock --json
    Status(cmd::daemon::StatusArgs),
    /// Have a running rtarmd play one of its daemon file's [[program]]s.
    ///
    /// Example: rtarm run pick --repetitions 10
    Run(cmd::daemon::RunArgs),
    /// Stop a running rtarmd's arm as SIGTERM does (SS1, drives disabled).
    ///
    /// Example: rtarm stop
    Stop(cmd::daemon::PlainArgs),
    /// Have a running rtarmd read its daemon file again (scheme, gains,
    /// limits, programs, stop, tolerance, heartbeat times and the arm's
    /// model change live, the programs once none runs, the limits and
    /// heartbeats written to the drives; interfaces, nodes, period, the
    /// arm's kinematics, the drive mode and parameters and rtarmd's own
    /// node id need a restart). Prints what changed, or why the file was
    /// refused (file:line:col), once rtarmd has built it.
    ///
    /// Example: rtarm reload --timeout 120
    Reload(cmd::daemon::ReloadArgs),
    /// Acknowledge the fault that stopped an rtarmd (exit 3, kept in its
    /// state directory): once the arm is checked, its next start enables
    /// it, resetting drives found in fault (as `rtarmd --ack-fault`).
    ///
    /// Example: rtarm fault-reset --config /etc/rtarm/can0.toml
    FaultReset(cmd::daemon::FaultResetArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Dynamics(args) => cmd::dynamics::run(&args),
        Command::Ops(args) => cmd::ops::run(&args),
        Command::Simulate(args) => cmd::simulate::run(&args),
        Command::Experiments(args) => cmd::experiments::run(&args),
        Command::Identify(args) => cmd::identify::run(&args),
        Command::Excite(args) => cmd::excite::run(&args),
        Command::Plot(args) => cmd::plot::run(&args),
        Command::Status(args) => cmd::daemon::status(&args),
        Command::Run(args) => cmd::daemon::run(&args),
        Command::Stop(args) => cmd::daemon::stop(&args),
        Command::Reload(args) => cmd::daemon::reload(&args),
        Command::FaultReset(args) => cmd::daemon::fault_reset(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rtarm: {e:#}");
            ExitCode::from(e.exit_code())
        }
    }
}
