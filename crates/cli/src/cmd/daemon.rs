//! `rtarm status|run|stop|reload`: talk to a running rtarmd on its status
//! socket (one JSON request line, one JSON answer line; the protocol is in
//! crates/daemon/README.md); `rtarm fault-reset`: acknowledge the fault
//! that stopped one, in its state directory.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, anyhow};

use super::{CliError, out};

/// Where rtarmd listens when started by its unit: /run/rtarm/<instance>.sock.
const RUNTIME_DIR: &str = "/run/rtarm";
/// Longest wait for an answer (but a reload's: `rtarm reload --timeout`).
const ANSWER_TIMEOUT: Duration = Duration::from_secs(5);

#[derive(clap::Args)]
pub struct Socket {
    /// rtarmd's status socket [default: the only *.sock in /run/rtarm].
    #[arg(long, value_name = "PATH")]
    socket: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct StatusArgs {
    #[command(flatten)]
    socket: Socket,
    /// Print the answer as one JSON object: {"ok", "state", "stop_cause",
    /// "scheme", "cycle", "time_scale", "program", "latency_us": {"samples",
    /// "min", "p50", "p99", "max", "histogram"}, "overruns", "missing_tpdos",
    /// "late_tpdos", "send_full", "emcy_warnings", "last_repetition",
    /// "drive_states", "reloads", "last_reload": {"accepted", "message",
    /// "in_control_from_cycle", "superseded"} or null, "last_fault":
    /// {"cause", "at" (UTC, ISO 8601), "acknowledged"} or null: this run's
    /// fault, else the earlier run's acknowledged for it}.
    #[arg(long)]
    json: bool,
    /// Ask again every second until interrupted.
    #[arg(long)]
    watch: bool,
}

#[derive(clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    socket: Socket,
    /// A [[program]] of the running daemon file.
    program: String,
    /// Repetitions [default: the program's own].
    #[arg(long, value_name = "N")]
    repetitions: Option<u32>,
}

#[derive(clap::Args)]
pub struct PlainArgs {
    #[command(flatten)]
    socket: Socket,
}

#[derive(clap::Args)]
pub struct ReloadArgs {
    #[command(flatten)]
    socket: Socket,
    /// Wait this long for rtarmd's answer, which comes once the new file is
    /// parsed, checked and built (about 0.25 s for the CMU arm in a release
    /// build; longer on a slow machine or with learning to redesign).
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0)]
    timeout: f64,
}

impl Socket {
    fn path(&self) -> Result<PathBuf, CliError> {
        if let Some(p) = &self.socket {
            return Ok(p.clone());
        }
        let found: Vec<PathBuf> = std::fs::read_dir(RUNTIME_DIR)
            .map(|dir| {
                dir.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "sock"))
                    .collect()
            })
            .unwrap_or_default();
        match found.as_slice() {
            [one] => Ok(one.clone()),
            [] => Err(CliError::Input(anyhow!(
                "no rtarmd status socket in {RUNTIME_DIR} (is rtarmd running? give --socket PATH)"
            ))),
            many => Err(CliError::Input(anyhow!(
                "several rtarmd sockets in {RUNTIME_DIR}: {}; pick one with --socket",
                many.iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))),
        }
    }

    /// Sends `request`, returns the answer; `ok: false` is an error.
    fn ask(&self, request: serde_json::Value) -> Result<serde_json::Value, CliError> {
        self.ask_within(request, ANSWER_TIMEOUT, "")
    }

    /// [`Socket::ask`] waiting `timeout`; `pending` ends the message when
    /// no answer came.
    fn ask_within(
        &self,
        request: serde_json::Value,
        timeout: Duration,
        pending: &str,
    ) -> Result<serde_json::Value, CliError> {
        let path = self.path()?;
        let stream = UnixStream::connect(&path)
            .with_context(|| format!("cannot reach rtarmd at {}", path.display()))
            .map_err(CliError::Runtime)?;
        stream
            .set_read_timeout(Some(timeout))
            .map_err(|e| CliError::Runtime(e.into()))?;
        let mut writer = stream.try_clone().map_err(|e| CliError::Runtime(e.into()))?;
        writeln!(writer, "{request}").map_err(|e| CliError::Runtime(e.into()))?;
        let mut line = String::new();
        let read = BufReader::new(stream).read_line(&mut line);
        if read.is_err() || line.is_empty() {
            let why = match read {
                Err(e)
                    if !matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    format!(" ({e})")
                }
                Err(_) => format!(" within {:.3} s", timeout.as_secs_f64()),
                Ok(_) => " (it closed the connection)".into(),
            };
            return Err(CliError::Runtime(anyhow!(
                "no answer from rtarmd at {}{why}{pending}",
                path.display()
            )));
        }
        let answer: serde_json::Value = serde_json::from_str(&line)
            .with_context(|| format!("rtarmd answered something that is not JSON: {line:?}"))
            .map_err(CliError::Runtime)?;
        if answer["ok"] != true {
            let why = answer["error"]
                .as_str()
                .or(answer["message"].as_str())
                .unwrap_or("refused");
            return Err(CliError::Runtime(anyhow!("rtarmd: {why}")));
        }
        Ok(answer)
    }
}

pub fn status(args: &StatusArgs) -> Result<(), CliError> {
    loop {
        let a = args.socket.ask(serde_json::json!({"cmd": "status"}))?;
        let text = if args.json { format!("{a}\n") } else { describe(&a) };
        out(format_args!("{text}"))?;
        if !args.watch {
            return Ok(());
        }
        std::thread::sleep(Duration::from_secs(1));
    }
}

/// The status for people.
fn describe(a: &serde_json::Value) -> String {
    let mut s = format!(
        "state {}, scheme {}, cycle {}",
        a["state"].as_str().unwrap_or("?"),
        a["scheme"].as_str().unwrap_or("?"),
        a["cycle"]
    );
    if let Some(cause) = a["stop_cause"].as_str() {
        s += &format!(" (stop: {cause})");
    }
    if a["time_scale"].as_f64().is_some_and(|t| t != 1.0) {
        s += &format!(", time scaled ×{}", a["time_scale"]);
    }
    s.push('\n');
    match a["program"].as_object() {
        Some(p) => {
            s += &format!(
                "program {} repetition {}/{} ({})\n",
                p["name"].as_str().unwrap_or("?"),
                p["repetition"],
                p["of"],
                p["phase"].as_str().unwrap_or("?")
            )
        }
        None => s += "program: none (holding)\n",
    }
    let l = &a["latency_us"];
    s += &format!(
        "wake-up latency µs: min {} p50 {} p99 {} max {} ({} cycles)\n",
        l["min"], l["p50"], l["p99"], l["max"], l["samples"]
    );
    s += &format!(
        "overruns {}, TPDOs missing {} late {}, sends lost {}, warning EMCYs {}, reloads {}\n",
        a["overruns"], a["missing_tpdos"], a["late_tpdos"], a["send_full"], a["emcy_warnings"], a["reloads"]
    );
    if let Some(r) = a["last_repetition"].as_object() {
        s += &format!(
            "last repetition: {} {}/{}: system RMSE {:.3e} rad, per joint {}\n",
            r["program"].as_str().unwrap_or("?"),
            r["repetition"],
            r["of"],
            r["rmse_system"].as_f64().unwrap_or(f64::NAN),
            r["rmse"]
        );
    }
    if let Some(r) = a["last_reload"].as_object() {
        let taken = if r["accepted"] == true { "taken" } else { "refused" };
        s += &format!("last reload: {taken}: {}\n", r["message"].as_str().unwrap_or("?"));
    }
    if let Some(f) = a["last_fault"].as_object() {
        let acknowledged = if f["acknowledged"] == true {
            ", acknowledged"
        } else {
            ""
        };
        s += &format!(
            "last fault: {} (at {}{acknowledged})\n",
            f["cause"].as_str().unwrap_or("?"),
            f["at"].as_str().unwrap_or("?")
        );
    }
    s += &format!("drives: {}\n", a["drive_states"]);
    s
}

pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let a = args.socket.ask(serde_json::json!({
        "cmd": "run", "program": args.program, "repetitions": args.repetitions
    }))?;
    out(format_args!("{}\n", a["message"].as_str().unwrap_or("ok")))
}

pub fn stop(args: &PlainArgs) -> Result<(), CliError> {
    let a = args.socket.ask(serde_json::json!({"cmd": "stop"}))?;
    out(format_args!("{}\n", a["message"].as_str().unwrap_or("ok")))
}

pub fn reload(args: &ReloadArgs) -> Result<(), CliError> {
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(CliError::Input(anyhow!(
            "--timeout {}: give a positive number of seconds",
            args.timeout
        )));
    }
    let a = args.socket.ask_within(
        serde_json::json!({"cmd": "reload"}),
        Duration::from_secs_f64(args.timeout),
        "; the reload may still be running: `rtarm status` shows its outcome as the last reload",
    )?;
    out(format_args!("{}\n", a["message"].as_str().unwrap_or("ok")))
}

#[derive(clap::Args)]
pub struct FaultResetArgs {
    /// The instance's daemon file, e.g. /etc/rtarm/can0.toml (its stem names
    /// the fault record, <state dir>/can0.fault).
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// rtarmd's state directory [default: $STATE_DIRECTORY, else /var/lib/rtarm,
    /// as rtarmd's].
    #[arg(long, value_name = "DIR")]
    state_dir: Option<PathBuf>,
}

/// `rtarm fault-reset`: acknowledge the fault that stopped an rtarmd (kept
/// in its state directory): its next start enables the arm, resetting
/// drives found in fault, as `rtarmd --ack-fault` does.
pub fn fault_reset(args: &FaultResetArgs) -> Result<(), CliError> {
    use rtarm_daemon::fault_record::{FaultRecord, default_state_dir, instance_name};
    let dir = args.state_dir.clone().unwrap_or_else(default_state_dir);
    let name = instance_name(&args.config);
    let record = FaultRecord::new(&dir, &args.config);
    let ago = record
        .recorded_at()
        .and_then(|t| t.elapsed().ok())
        .map_or_else(String::new, |d| format!(" (kept {} s ago)", d.as_secs()));
    let failed = |e: std::io::Error, path: &std::path::Path| {
        CliError::Runtime(anyhow!(
            "{}: {e} (is the state directory right? --state-dir)",
            path.display()
        ))
    };
    match record.acknowledge() {
        Ok(Some(cause)) => out(format_args!(
            "{name}: acknowledged the fault that stopped rtarmd{ago}: {cause}\n\
             the next start of rtarmd with {} enables the arm and resets drives found in fault \
             (systemctl start rtarmd@{name})\n",
            args.config.display()
        )),
        Ok(None) if record.ack_path().exists() => out(format_args!(
            "{name}: already acknowledged ({}); waiting for rtarmd's next start\n",
            record.ack_path().display()
        )),
        Ok(None) => out(format_args!(
            "{name}: no fault recorded in {}: nothing to acknowledge\n",
            dir.display()
        )),
        Err(e) => Err(failed(e, record.path())),
    }
}
