//! rtarmd: the rtarm real-time daemon. Wiring and I/O only (STYLE habit 1):
//! config → SocketCAN buses → bring-up → the RT thread running
//! `rtarm_daemon::Controller` every period, signals and systemd notify
//! around it.

use anyhow::{Context, bail};
use clap::Parser;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::socketcan::{Filter, SocketCanBus};
use rtarm_canopen::time::Duration;
use rtarm_config::setup::{IlcReport, Setup, SetupTask};
use rtarm_core::control::{ControlLaw, Scheme, VoltageDrive};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::Learning;
use rtarm_daemon::bringup::BringupStatus;
use rtarm_daemon::clock::{self, MonotonicClock, RelativeSleep};
use rtarm_daemon::config::{self, HiConfig, IfaceOverride, RunOptions};
use rtarm_daemon::controller::Live;
use rtarm_daemon::fault_record::{FaultRecord, default_state_dir, instance_name, systemd_dir, written_at};
use rtarm_daemon::layout;
use rtarm_daemon::learned::LearnedFile;
use rtarm_daemon::limits::LimitWriter;
use rtarm_daemon::program::{NewPrograms, Phase, Program, ProgramRunner, Relearn, StartError};
use rtarm_daemon::reload;
use rtarm_daemon::rt::{
    Collect, Events, HoldStats, Injected, ProgramRequest, ProgramStart, Replaced, RtEvent, RtLoop, Shared,
    Snapshot, Swap, Swaps, WaitFrames, encode_program_request,
};
use rtarm_daemon::sim;
use rtarm_daemon::status::{self, Request, StatusServer};
use rtarm_daemon::telemetry::{self, Record};
use rtarm_daemon::{Controller, InternalFault, Mode, StopCause};
use sd_notify::NotifyState;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

const EXAMPLES: &str = "\
What it does, in order:
  1. reads the daemon file (--config) and the arm file it names, checks
     every value and the CAN bus budget (refuses a layout whose frames
     cannot fit the period), and builds the law before anything moves,
     through the same setup stage as `rtarm simulate --drive torque`
     (where the gains come from: docs/gains.md; --check prints them with
     their source, and every axis's gear and limits);
  2. opens the CAN interfaces, sets every drive up by SDO (NMT
     pre-operational, PDO mapping: RPDO1 controlword + target torque,
     TPDO1 statusword + position, TPDO2 velocity; mode CST, or CSP/CSV
     with the model torque as feedforward ([drives] mode); rated torque
     read back and each axis's limits written: max torque 0x6072, software
     position limit 0x607D and max motor speed 0x6080 (5 % beyond rtarmd's);
     heartbeats: each drive beats (0x1017) and watches rtarmd's heartbeat
     (0x1016) with its reaction to silence (0x6007, [heartbeat] on_loss)),
     then NMT start;
  3. starts the RT thread: SCHED_FIFO (--priority), mlockall, absolute
     clock_nanosleep every period: SYNC, TPDOs until the collect deadline
     (woken by each, --collect), the law, RPDOs, and rtarmd's heartbeat. The drives are enabled over
     the PDOs and the arm is held where it was at enable (bumpless).
     systemd READY=1 then. With --run PROGRAM (or the file's `run`) it
     plays a [[program]]: a move from the hold to its start, its
     repetitions (each one's RMSE printed), and it holds the end. If rtarmd dies (kill -9, OOM, a hang), its
     heartbeat stops and every drive stops by itself after timeout_ms;
  4. on a drive fault, EMCY, TPDOs missing beyond the tolerance, a
     following error, a joint limit, a drive's heartbeat lost or a drive
     reset: quick stop on every axis, the cause
     printed, exit code 3. On SIGTERM/SIGINT/SIGQUIT: SS1 (the law holds the
     arm while it comes to a stop, [stop] in the daemon file), then voltage
     disabled on every axis until each drive's statusword shows it, exit
     code 0. SIGABRT (systemd's watchdog): quick stop, exit 3. After every
     stop the drives' states are printed as read back;
     a stop the drives do not confirm is an error (exit 3);
  5. on SIGHUP (systemctl reload) it reads the daemon file again: the
     scheme, its gains and the following-error limit change live (the new
     law built off the RT thread, swapped in at a cycle boundary, its
     torque faded in from the last one sent over 20 cycles); so do the
     programs (added, changed, removed: the new list comes in, with the
     law, when no program runs; an unchanged program carries on what it
     learned), the stop and the TPDO tolerance, and the torque, velocity
     and position limits (rtarmd's at
     the swap, each drive's written to it over SDO and read back while the
     arm runs; a drive that does not take them stops the arm), the
     heartbeat times, on_loss and the quick stop option (written the same
     way) and the arm's model (an identified file of the same arm: other
     inertias and friction); a file that changes anything else fixed at
     start (interfaces, nodes, period, the arm's joints, coupling or gear
     ratios, drive mode, drive parameters, heartbeat.master_node) is
     refused with \"restart needed\", a broken one with its errors; the
     running law goes on either way.

Examples:
  # Validate a file (an installed one is /etc/rtarm/<name>.toml), print
  # its gains, axes and bus budget, touch nothing:
  rtarmd --config config/rtarmd.example.toml --check

  # No CAN at all: rtarm-sim's drives in process (--sim), the file's
  # program pick played (three repetitions learning from each other), then
  # a controlled stop with every drive disabled:
  rtarmd --config config/rtarmd.sim.toml --sim --state-dir /tmp/rtarm --run pick --stop-after-run

  # The palletizer against rtarm-sim on vcan0, 10 ms period (rtarm-sim
  # steps by the 0x1006 rtarmd writes); on a machine too slow for that,
  # such as the emulated guest of scripts/vcan-vm, add --time-scale 5:
  rtarm-sim --iface vcan0 --arm config/arms/palletizer.toml --period 10 &
  rtarmd --config config/rtarmd.sim.toml --simulation --state-dir /tmp/rtarm

  # The same, running the file's program pick (seed 000's S-curve, three
  # repetitions learning from each other, each one's RMSE printed), then
  # holding its end:
  rtarmd --config config/rtarmd.sim.toml --simulation --state-dir /tmp/rtarm --run pick

  # The PUMA 560's six drives on two buses, nodes 11..13 on vcan0 and
  # 14..16 on vcan1, 2 ms period, its program reach played (the guest:
  # --time-scale 25, a cycle of 50 ms of wall clock there too):
  rtarm-sim --iface vcan0 --nodes 11,12,13 --iface vcan1 --nodes 14,15,16 --arm config/arms/puma560.toml --period 2 &
  rtarmd --config config/rtarmd.puma.toml --simulation --state-dir /tmp/rtarm --run reach

  # The real palletizer (1 ms, two interfaces), the first one renamed:
  rtarmd --config config/rtarmd.example.toml --iface-override can0=can2

SCHED_FIFO and mlockall need CAP_SYS_NICE and CAP_IPC_LOCK (the systemd
unit grants them); without them rtarmd refuses to enable the drives (exit
1), unless --simulation says the drives are simulated (rtarm-sim), where a
late cycle harms nothing.

After a stop for any cause but a request (exit 3) the cause is kept in the
state directory (--state-dir): rtarmd then refuses to start (exit 3) until
an operator has checked the arm and acknowledged the fault, with `rtarm
fault-reset --config FILE` or by starting rtarmd once with --ack-fault: the
only way enabling resets a drive found in fault. A drive in fault at start
without an acknowledgement stops the start (exit 3).

Exit codes: 0 stopped on request, 1 runtime error, 2 bad configuration,
3 stopped by a safety cause, or a fault not acknowledged.";

/// The rtarm real-time daemon: closes the control loop over CAN.
#[derive(Debug, Parser)]
#[command(name = "rtarmd", version, about, after_long_help = EXAMPLES)]
struct Cli {
    /// Daemon file (TOML), e.g. /etc/rtarm/can0.toml; see config/rtarmd.example.toml.
    #[arg(long, value_name = "FILE")]
    config: PathBuf,

    /// Use interface NEW instead of OLD (OLD=NEW), or of the only one (NEW). Repeatable.
    #[arg(long, value_name = "[OLD=]NEW")]
    iface_override: Vec<String>,

    /// SCHED_FIFO priority of the RT thread (1..=99).
    #[arg(long, value_name = "PRIO", default_value_t = 80,
          value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: u8,

    /// Validate the configuration, print the gains with their source, every
    /// axis's gear and limits and the bus budget, and exit.
    #[arg(long)]
    check: bool,

    /// The drives are simulated (rtarm-sim): run even when SCHED_FIFO or
    /// mlockall is refused (a warning then). Never on a real arm.
    #[arg(long)]
    simulation: bool,

    /// How the RT loop waits for a cycle's TPDOs once the first is in:
    /// `each` wakes on every frame, so the cycle closes as soon as the last
    /// is in (drives on the wire: the default); `burst` polls in steps of
    /// period/20, so simulated drives sharing rtarmd's CPUs are not
    /// interrupted by a wake-up per frame while they send (the default with
    /// --simulation).
    #[arg(
        long,
        value_name = "HOW",
        value_parser = PossibleValuesParser::new(Collect::ALL.map(Collect::name)).try_map(|s| s.parse::<Collect>())
    )]
    collect: Option<Collect>,

    /// No CAN: rtarm-sim's drives of the arm file run in process, in a
    /// thread of their own, over in-memory frame rings in place of the
    /// daemon file's interfaces (implies --simulation). Bring-up, the RT
    /// loop and every safety check are the same as over CAN.
    #[arg(long)]
    sim: bool,

    /// Slow time down S times for a machine too slow for real time (needs
    /// --simulation): SYNC every S control periods of wall clock, while the
    /// law, the drives' 0x1006 and every time in the daemon file stay in
    /// control time (the drives' heartbeat times are written scaled).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    time_scale: f64,

    /// Run this [[program]] of the daemon file once every axis holds
    /// (instead of the file's `run`); the arm holds its end afterwards.
    #[arg(long, value_name = "PROGRAM")]
    run: Option<String>,

    /// Once the program has ended, stop as on SIGTERM (SS1, every drive
    /// disabled, exit 0) instead of holding its end.
    #[arg(long)]
    stop_after_run: bool,

    /// Write one record per control cycle to FILE (time, mode, program
    /// phase, q, q̇, q_d, error, torque per joint, wake-up latency, cycle
    /// time, flags): CSV (PlotJuggler opens it), or MCAP when FILE ends in
    /// .mcap (JSON messages on /rtarmd/cycle; Foxglove opens it). From a
    /// writer thread: the RT thread never waits for it (a record it cannot
    /// hand over is counted as dropped, in the report).
    #[arg(long, value_name = "FILE")]
    telemetry: Option<PathBuf>,

    /// The status socket (`rtarm status`, `rtarm run`, `rtarm stop`, `rtarm
    /// reload`): a Unix socket, mode 0660. Default:
    /// $RUNTIME_DIRECTORY/<daemon file stem>.sock (systemd's
    /// RuntimeDirectory=, /run/rtarm in the unit), else /run/rtarm/<stem>.sock.
    #[arg(long, value_name = "PATH")]
    socket: Option<PathBuf>,

    /// Acknowledge the fault that stopped the last run (kept in the state
    /// directory): rtarmd refuses to enable the arm until then, and only
    /// with this flag (or `rtarm fault-reset` before the start) does
    /// enabling reset a drive found in fault.
    #[arg(long)]
    ack_fault: bool,

    /// Where the unacknowledged fault is kept, as <DIR>/<daemon file
    /// stem>.fault. Default: $STATE_DIRECTORY (systemd's StateDirectory=,
    /// /var/lib/rtarm in the unit), else /var/lib/rtarm.
    #[arg(long, value_name = "DIR")]
    state_dir: Option<PathBuf>,

    /// Test-only: make the RT loop fail at a cycle, `panic@N` or
    /// `loop-error@N` (feature `_fault_injection`).
    #[cfg(feature = "_fault_injection")]
    #[arg(long, value_name = "KIND@CYCLE", hide = true)]
    inject: Option<String>,

    /// On exit after bring-up started, write a JSON summary of the run to
    /// FILE (exit code, cause, cycles, hold error, counters, drive states; its
    /// fields are in crates/daemon/README.md).
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
}

/// The `--report` file: one JSON object.
#[derive(Debug, serde::Serialize)]
struct Report {
    /// rtarmd's exit code.
    exit: i32,
    /// Why it stopped (`StopCause` text, or the runtime error).
    cause: Option<String>,
    /// Every axis reached operation enabled.
    enabled: bool,
    enabled_at_cycle: Option<u64>,
    running_cycles: u64,
    max_hold_error: f64,
    saturated_cycles: u64,
    /// Cycles the SS1 stop held the arm, and its largest |q_d − q| then.
    stop_cycles: u64,
    max_stop_error: f64,
    cycles: u64,
    missing_tpdos: u64,
    late_tpdos: u64,
    overruns: u64,
    send_full: u64,
    bad_tpdos: u64,
    /// Frames that reached the cycle but were not its own (the kernel
    /// filter passes only the drives' frames, so SDO answers at most).
    other_frames: u64,
    emcy_warnings: u64,
    /// The last warning EMCY: [axis (1-based), code].
    last_warning: Option<[u32; 2]>,
    /// Every drive's CiA 402 state from its last statusword, at exit.
    drive_states: Vec<String>,
    /// Whether every drive showed its power stage off at exit.
    drives_disabled: bool,
    /// Wall-clock time per unit of control time (1: real time).
    time_scale: f64,
    /// How the RT loop waited for a cycle's TPDOs after the first
    /// (`--collect`: `each` or `burst`).
    collect: &'static str,
    /// Every program repetition that ended, in order.
    repetitions: Vec<RepetitionJson>,
    /// Messages from the RT thread lost to a full queue (none expected).
    events_lost: u64,
    /// `--telemetry`: the file, records written and dropped.
    telemetry: Option<serde_json::Value>,
    /// Every reload (SIGHUP), in order.
    reloads: Vec<ReloadJson>,
    /// Over every reload: the largest torque step at the swap beyond the
    /// largest of the 100 cycles before it (N·m or N; negative: smaller).
    reload_step_excess: Option<f64>,
    /// Overruns within 3 cycles after a reload's swap.
    reload_overruns: u64,
    /// The RT loop's wake-up latency on the wall clock, µs: samples, min,
    /// p50, p99, max (percentiles: the upper edge of their bucket).
    latency_us: serde_json::Value,
}

/// One reload in the report.
#[derive(Debug, Clone, serde::Serialize)]
struct ReloadJson {
    /// Whether the new file was taken.
    accepted: bool,
    /// What changed, or why it was refused.
    message: String,
    /// The cycle from which the new law was in control.
    in_control_from_cycle: Option<u64>,
    /// Whether a later reload replaced it, unused, while it waited for the
    /// one before it to take over.
    superseded: bool,
    /// The number it was handed to the RT thread with ([`Live::reload`]).
    #[serde(skip)]
    handed: Option<u64>,
}

/// One repetition in the report.
#[derive(Debug, Clone, serde::Serialize)]
struct RepetitionJson {
    program: String,
    repetition: u32,
    of: u32,
    /// RMSE of q_d − q per joint (rad or m).
    rmse: Vec<f64>,
    /// Their sum.
    rmse_system: f64,
    max_error: Vec<f64>,
    /// With learning: the ILC verdict on it (`first`, `converging`,
    /// `stalled`, `diverging`) and the repetitions learned from so far.
    verdict: Option<&'static str>,
    learned_from: Option<u32>,
    /// With a guarded learning: what the guard did (`best`, `within`,
    /// `strike`, `reverted`, `frozen`, `held`) and the gain scale after it.
    guard: Option<&'static str>,
    gain_scale: Option<f64>,
}

impl Report {
    fn new<const N: usize, D: Dynamics<N>, L: ControlLaw<N>>(
        c: &Controller<N, D, L>,
        hold: &HoldStats<N>,
        time_scale: f64,
        collect: Collect,
    ) -> Report {
        let n = c.counters();
        Report {
            exit: 1,
            cause: None,
            enabled: hold.enabled_at.is_some(),
            enabled_at_cycle: hold.enabled_at,
            running_cycles: hold.running_cycles,
            max_hold_error: hold.max_error,
            saturated_cycles: hold.saturated_cycles,
            stop_cycles: hold.stop_cycles,
            max_stop_error: hold.max_stop_error,
            cycles: n.cycles,
            missing_tpdos: n.missing_tpdos,
            late_tpdos: n.late_tpdos,
            overruns: n.overruns,
            send_full: n.send_full,
            bad_tpdos: n.bad_tpdos,
            other_frames: n.other_frames,
            emcy_warnings: n.emcy_warnings,
            last_warning: c.last_warning().map(|w| [w.axis as u32 + 1, u32::from(w.code)]),
            // What the drives said last, read back from their statuswords.
            drive_states: c.drive_states().iter().map(|s| format!("{s:?}")).collect(),
            drives_disabled: c.drives_disabled(),
            time_scale,
            collect: collect.name(),
            repetitions: Vec::new(),
            events_lost: 0,
            telemetry: None,
            reloads: Vec::new(),
            reload_step_excess: hold.reload_step_excess,
            reload_overruns: hold.reload_overruns,
            latency_us: {
                let h = &hold.latency;
                let (min, max) = h.range().unzip();
                serde_json::json!({"samples": h.samples(), "min": min, "p50": h.percentile(0.5),
                    "p99": h.percentile(0.99), "max": max})
            },
        }
    }
}

fn write_report(path: &std::path::Path, report: &Report) {
    let text = serde_json::to_string(report).unwrap_or_default();
    if let Err(e) = std::fs::write(path, text + "\n") {
        eprintln!("rtarmd: cannot write the report {}: {e}", path.display());
    }
}

/// Telemetry records the ring holds (8 s at 1 ms: the writer takes them
/// every 10 ms).
const TELEMETRY_RING: usize = 8192;

/// The telemetry writer: a record of what comes through `rx` (CSV, or MCAP
/// for a `.mcap` file), until `done` and the ring is empty; the records
/// written.
fn write_telemetry<const N: usize>(
    path: &std::path::Path,
    mut rx: rtrb::Consumer<Record<N>>,
    done: &AtomicBool,
) -> anyhow::Result<u64> {
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let format = telemetry::Format::of(path);
    let mut out = telemetry::Writer::start(std::io::BufWriter::new(file), format, N)?;
    let mut rows = 0u64;
    loop {
        let finished = done.load(Ordering::Acquire);
        while let Ok(r) = rx.pop() {
            out.record(&r)?;
            rows += 1;
        }
        if finished {
            break;
        }
        out.flush()?;
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    out.finish()?;
    Ok(rows)
}

/// Room for this many messages between two supervisor ticks (100 ms).
const EVENT_RING: usize = 1024;
/// Reloaded laws the RT thread has not taken yet (it takes one per cycle).
const RELOADS_PENDING: usize = 4;
/// The learned-input ring holds at least this many values (2 MiB): room
/// for the programs a reload brings, not only those of the start.
const LEARNED_RING_FLOOR: usize = 1 << 18;

/// Reloads on the supervisor's side: re-reads the daemon file, checks what
/// it changes ([`reload::changes`]), builds the new law with the setup
/// stage and hands it to the RT thread; drops the laws it hands back.
struct Reloader<'a, const N: usize, D, L> {
    /// The configuration running now.
    hi: HiConfig,
    cli: &'a Cli,
    tx: rtrb::Producer<Swap<L, D, N>>,
    back: rtrb::Consumer<Replaced<L, N>>,
    /// Reloads handed to the RT thread so far (the last one's number).
    handed: u64,
    /// The programs' learning under the running law.
    learning: Vec<Option<(Learning, IlcReport)>>,
    /// The programs running (or, `pending`, handed over and waiting to
    /// come in).
    programs: Vec<Program<N>>,
    pending: bool,
    /// Values the learned-input ring holds.
    ring: usize,
    /// The drives' rated torques (mN·m), read at bring-up.
    rated: [u32; N],
    dynamics: std::marker::PhantomData<D>,
}

/// A reload's programs, built off the RT thread: the swap, the list, and
/// what it does, for the reload's message.
struct Reprogram<const N: usize> {
    new: Box<NewPrograms<N>>,
    programs: Vec<Program<N>>,
    files: LearnedFiles,
    message: String,
}

/// Per program, where it keeps what it learns, and the learned input's
/// shape (joints, samples).
type LearnedFiles = Vec<Option<(LearnedFile, (usize, usize))>>;

/// A reload's programs for [`Told`]: the reload's number, their names and
/// files, from its [`RtEvent::Reprogrammed`] on.
type NextPrograms = (u64, Vec<String>, LearnedFiles);

/// Each learning program's file for the scheme and period of `hi`.
fn files_of<const N: usize>(hi: &HiConfig, cli: &Cli, programs: &[Program<N>]) -> LearnedFiles {
    let dir = state_dir(cli);
    programs
        .iter()
        .zip(&hi.programs)
        .map(|(p, spec)| {
            p.learning.as_ref().map(|_| {
                (
                    LearnedFile::new(&dir, &cli.config, hi, spec),
                    (N, p.samples.len()),
                )
            })
        })
        .collect()
}

/// What a reload's learning does, for its message: per program, the kept
/// input it restores or the running one carrying on, and its new file.
fn describe_relearn(hi: &HiConfig, r: &Relearn, files: &LearnedFiles) -> String {
    let mut out = String::new();
    for ((spec, file), kept) in hi.programs.iter().zip(files).zip(&r.kept) {
        let Some((file, _)) = file else { continue };
        let from = match kept {
            Some((_, n)) => format!("restores what it learned under this law ({n} repetitions)"),
            None => "learns on from the running input, guard fresh".to_string(),
        };
        out.push_str(&format!(
            "; program {}: learning redesigned for this law, {from}, kept in {}",
            spec.name,
            file.path.display()
        ));
    }
    out
}

impl<const N: usize, D, L> Reloader<'_, N, D, L> {
    /// rtarmd's safety limits under `new`, and the drives' limits to write
    /// when `new` changes them; refused when the arm, last measured `at`,
    /// is outside `new`'s joint ranges.
    fn live(&self, new: &HiConfig, at: Option<&[f64]>) -> Result<Live<N>, String> {
        let config = new
            .controller_config::<N>(&self.rated, false)
            .map_err(|e| e.to_string())?;
        let limits = config.limits;
        for (i, (q, [lo, hi])) in at.unwrap_or(&[]).iter().zip(limits.position).enumerate() {
            if !(lo..=hi).contains(q) {
                return Err(format!(
                    "axis {} ({}) is at {q:.4}, outside the new limits.position [{lo}, {hi}]: move it inside first",
                    i + 1,
                    new.axes[i].name
                ));
            }
        }
        let drives = if reload::same_drive_writes(&self.hi, new) {
            None
        } else {
            let writes = new
                .live_drive_writes::<N>(&self.rated, &self.hi)
                .map_err(|e| e.to_string())?;
            let nodes = core::array::from_fn(|i| (new.axes[i].node, new.axes[i].bus));
            Some(LimitWriter::new(nodes, writes, new.sdo_timeout, new.sdo_retries))
        };
        Ok(Live::of(&config, drives))
    }

    /// The programs of `new` when they differ from the running ones: a
    /// runner for them, each learning program's input carried on from the
    /// running one (the same trajectory and guard; a new law restores its
    /// own kept input first, as [`Reloader::relearn`] does) or restored
    /// from its file.
    fn reprogram<D2: Dynamics<N>>(
        &self,
        new: &HiConfig,
        setup: &Setup<N, D2>,
    ) -> Result<Reprogram<N>, String> {
        let programs = new
            .programs(setup)
            .map_err(|e| format!("program {}: {}", new.programs[e.program].name, e.message))?;
        if let Some(p) = programs.iter().find(|p| 2 * p.learned_len() > self.ring) {
            return Err(format!(
                "restart needed: program {} learns {} values, more than half of the {} the learned-input ring \
                 was sized for at start",
                p.name,
                p.learned_len(),
                self.ring
            ));
        }
        let dt = new.period.total_micros() as f64 * 1e-6;
        let mut runner = ProgramRunner::new(dt, rtarm_core::linalg::JointVector::zeros(), programs.clone())
            .map_err(|e| format!("the programs' learning memory: {e}"))?;
        let running = files_of(&self.hi, self.cli, &self.programs);
        let files = files_of(new, self.cli, &programs);
        let mut carry = Vec::with_capacity(programs.len());
        let mut said = Vec::new();
        for (j, p) in programs.iter().enumerate() {
            let old = self.programs.iter().position(|o| o.name == p.name);
            let what = match old.map(|i| &self.programs[i]) {
                None => "added",
                Some(o) if o == p => "unchanged",
                Some(_) => "changed",
            };
            // The same samples and guard: the running memory fits.
            let fits = old.filter(|&i| {
                let o = &self.programs[i];
                o.samples == p.samples && o.guard == p.guard && o.learning.is_some()
            });
            let (c, learning) = match (&files[j], fits) {
                (None, _) => (None, None),
                (Some((file, _)), Some(i))
                    if running[i].as_ref().is_some_and(|(f, _)| f.path == file.path) =>
                {
                    let fresh = self.programs[i].learning != p.learning;
                    (Some((i, fresh)), Some("carries on its learned input".to_string()))
                }
                (Some((file, shape)), fits) => match file.load(*shape) {
                    Ok(Some((input, n))) => match runner.restore(j, &input, n) {
                        Ok(()) => (None, Some(file.restored(n))),
                        Err(e) => (None, Some(file.refused(e))),
                    },
                    Ok(None) => match fits {
                        Some(i) => (
                            Some((i, true)),
                            Some("learns on from the running input, guard fresh".to_string()),
                        ),
                        None => (None, Some(file.fresh())),
                    },
                    Err(e) => (fits.map(|i| (i, true)), Some(e)),
                },
            };
            carry.push(c);
            said.push(match learning {
                Some(l) => format!("{} {what} ({l})", p.name),
                None => format!("{} {what}", p.name),
            });
        }
        for o in self
            .programs
            .iter()
            .filter(|o| !programs.iter().any(|p| p.name == o.name))
        {
            said.push(format!("{} removed", o.name));
        }
        Ok(Reprogram {
            new: Box::new(NewPrograms {
                runner,
                carry,
                reload: self.handed + 1,
            }),
            programs,
            files,
            message: format!(
                "programs: {}; in with the law when no program runs",
                said.join(", ")
            ),
        })
    }

    /// The programs' learning for the law of `new` when it differs from
    /// the running one's (another scheme, or gains that change the
    /// learning's design), with each program's kept state for `new`'s
    /// scheme, and the files it is kept in from then on.
    fn relearn<D2: Dynamics<N>>(
        &self,
        new: &HiConfig,
        setup: &Setup<N, D2>,
    ) -> Result<Option<(Relearn, LearnedFiles)>, String> {
        let programs = new
            .programs(setup)
            .map_err(|e| format!("program {}: {}", new.programs[e.program].name, e.message))?;
        let running = files_of(&self.hi, self.cli, &programs);
        let files = files_of(new, self.cli, &programs);
        let learning: Vec<_> = programs.into_iter().map(|p| p.learning).collect();
        let same_file = running.iter().zip(&files).all(|(a, b)| match (a, b) {
            (Some((a, _)), Some((b, _))) => a.path == b.path,
            _ => true,
        });
        if learning.iter().all(Option::is_none) || (same_file && self.learning == learning) {
            return Ok(None);
        }
        let kept = files
            .iter()
            .zip(&running)
            .map(|(f, old)| match (f, old) {
                (Some((f, shape)), Some((old, _))) if f.path != old.path => f.load(*shape).ok().flatten(),
                _ => None,
            })
            .collect();
        Ok(Some((
            Relearn {
                learning,
                kept,
                reload: self.handed + 1,
            },
            files,
        )))
    }
}

impl<const N: usize, D: Dynamics<N> + 'static> Reload for Reloader<'_, N, D, VoltageDrive<Scheme<N>, N>> {
    fn scheme(&self) -> String {
        self.hi.spec.scheme.to_string()
    }

    fn reload(&mut self, at: Option<&[f64]>) -> Reloaded {
        // The old laws and programs, dropped here: programs handed back
        // are in (a reload is refused while they wait, so none is unused).
        while let Ok(old) = self.back.pop() {
            if let Replaced::Programs(_) = old {
                self.pending = false;
            }
        }
        let refused = |message: String| Reloaded::answer(false, message);
        if self.pending {
            return refused(
                "the last reload's programs have not come in yet (they wait for the running program to end): \
                 reload after it"
                    .into(),
            );
        }
        // As at start, but `run` only matters then.
        let run = RunOptions {
            run: None,
            ..run_options(self.cli)
        };
        let new = match config::load(&self.cli.config, &run) {
            Ok(new) => new,
            Err(e) => return refused(e.to_string()),
        };
        let live = match reload::changes(&self.hi, &new) {
            Ok(live) if live.is_empty() => return Reloaded::answer(true, "nothing to change".into()),
            Ok(live) => live,
            Err(keys) => return refused(format!("restart needed: {} changed", keys.join(", "))),
        };
        let setup = match rtarm_config::setup::build_as::<N, D>(&new.arm, &new.spec, "the running arm") {
            Ok(s) => s,
            Err(e) => return refused(e.to_string()),
        };
        let limits = match self.live(&new, at) {
            Ok(limits) => Live {
                reload: self.handed + 1,
                ..limits
            },
            Err(e) => return refused(e),
        };
        let reprogram = if reload::same_programs(&self.hi, &new) {
            None
        } else {
            match self.reprogram(&new, &setup) {
                Ok(r) => Some(r),
                Err(e) => return refused(e),
            }
        };
        // New programs come with learning designed for the new law.
        let (relearn, files) = match reprogram
            .as_ref()
            .map_or_else(|| self.relearn(&new, &setup), |_| Ok(None))
        {
            Ok(Some((r, files))) => (Some(r), Some(files)),
            Ok(None) => (None, None),
            Err(e) => return refused(e),
        };
        let learns = relearn
            .as_ref()
            .zip(files.as_ref())
            .map(|(r, files)| describe_relearn(&new, r, files));
        let learning = relearn.as_ref().map(|r| r.learning.clone());
        let (programs, next) = match reprogram {
            Some(r) => (Some(r.new), Some((r.programs, r.files, r.message))),
            None => (None, None),
        };
        let swap = Swap {
            law: setup.law,
            model: setup.model,
            live: limits,
            relearn,
            programs,
        };
        if self.tx.push(swap).is_err() {
            return refused("the RT thread has not taken the previous reloads yet".into());
        }
        self.handed += 1;
        let mut done = Reloaded::answer(true, String::new());
        done.json.handed = Some(self.handed);
        if let Some(learning) = learning {
            self.learning = learning;
            done.files = files.map(|f| (self.handed, f));
        }
        // The programs' entry says how they change.
        let programs_said = next.as_ref().map(|(_, _, message)| message.as_str());
        let said: Vec<&str> = live
            .iter()
            .map(|l| match programs_said {
                Some(m) if l == reload::PROGRAMS => m,
                _ => l.as_str(),
            })
            .collect();
        let gains = setup.gains.report.to_string().replace('\n', "; ");
        done.json.message = format!("{} ({gains}){}", said.join(", "), learns.unwrap_or_default());
        if let Some((programs, files, _)) = next {
            self.learning = programs.iter().map(|p| p.learning.clone()).collect();
            done.programs = Some((
                self.handed,
                programs.iter().map(|p| p.name.clone()).collect(),
                files,
            ));
            self.programs = programs;
            self.pending = true;
        }
        self.hi = new;
        done
    }
}

/// What a reload did: its answer, and what it hands [`Told`]: the files of
/// the programs' learning under the new law ([`RtEvent::Relearned`]), or
/// the new programs' names and files ([`RtEvent::Reprogrammed`]).
struct Reloaded {
    json: ReloadJson,
    files: Option<(u64, LearnedFiles)>,
    programs: Option<NextPrograms>,
}

impl Reloaded {
    /// Accepted or not, with `message`, handing nothing over.
    fn answer(accepted: bool, message: String) -> Reloaded {
        Reloaded {
            json: ReloadJson {
                accepted,
                message,
                in_control_from_cycle: None,
                superseded: false,
                handed: None,
            },
            files: None,
            programs: None,
        }
    }
}

fn notify(state: &[NotifyState]) {
    if let Err(e) = sd_notify::notify(state) {
        eprintln!("rtarmd: systemd notify failed: {e}");
    }
}

fn describe<const N: usize, D: Dynamics<N>>(hi: &HiConfig, setup: &Setup<N, D>) {
    println!(
        "rtarmd: {} ({} axes), scheme {}, period {} ms, {:?} dynamics",
        hi.arm.name,
        hi.axes.len(),
        setup.scheme,
        hi.period.total_micros() as f64 / 1000.0,
        setup.model.implementation()
    );
    if hi.time_scale != 1.0 {
        println!(
            "rtarmd: time scaled by {}: SYNC every {} ms of wall clock for a {} ms control period (simulation)",
            hi.time_scale,
            hi.period.total_micros() as f64 * hi.time_scale / 1000.0,
            hi.period.total_micros() as f64 / 1000.0
        );
    }
    println!(
        "rtarmd: {}",
        setup.gains.report.to_string().replace('\n', "\nrtarmd: ")
    );
    println!("rtarmd: drive mode {}: {}", hi.drive_mode, hi.drive_mode.role());
    if hi.drive_mode == layout::CyclicMode::Csv {
        println!("rtarmd: CSV position loop K {:?} 1/s", hi.csv_position_gain);
    }
    for (b, bus) in hi.buses.iter().enumerate() {
        let nodes: Vec<String> = hi
            .axes
            .iter()
            .filter(|a| a.bus == b)
            .map(|a| format!("{} {}", a.node.raw(), a.name))
            .collect();
        let (c, r) = (bus.budget.collect, bus.budget.rest);
        println!(
            "rtarmd: bus {} {} at {} bit/s: nodes {}; worst case {} of {} bits to collect the TPDOs, \
             {} of {} bits for the RPDOs ({:.0} % of the period)",
            b + 1,
            bus.iface,
            bus.bitrate,
            nodes.join(", "),
            c.worst_bits,
            c.available_bits,
            r.worst_bits,
            r.available_bits,
            bus.budget.worst_load() * 100.0
        );
    }
    for (i, a) in hi.axes.iter().enumerate() {
        let d = &a.drive;
        println!(
            "rtarmd: axis {} {} (node {}): mode {}, gear {}, position [{}, {}], velocity {}, torque {}",
            i + 1,
            a.name,
            a.node.raw(),
            hi.drive_mode.name(),
            d.gear_ratio,
            d.position[0],
            d.position[1],
            d.velocity,
            d.torque
        );
    }
}

/// Every interface, with a kernel filter that passes only the frames of
/// its own drives ([`layout::received_ids`]): another node's or a foreign
/// SYNC never reaches the cycle.
fn open_buses(hi: &HiConfig) -> anyhow::Result<Vec<SocketCanBus>> {
    hi.buses
        .iter()
        .enumerate()
        .map(|(b, bus)| {
            let filters: Vec<Filter> = hi
                .axes
                .iter()
                .filter(|a| a.bus == b)
                .flat_map(|a| layout::received_ids(a.node))
                .map(Filter::exact)
                .collect();
            SocketCanBus::open(&bus.iface, &filters).with_context(|| {
                let iface = &bus.iface;
                format!(
                    "cannot open CAN interface {iface} (is it up? `ip link set up {iface}`; for a virtual one: \
                     modprobe vcan && ip link add dev {iface} type vcan && ip link set up {iface})"
                )
            })
        })
        .collect()
}

/// `--collect`, else `burst` for simulated drives and `each` for real ones.
fn collect(cli: &Cli) -> Collect {
    match cli.collect {
        Some(how) => how,
        None if cli.simulation => Collect::Burst,
        None => Collect::Each,
    }
}

/// The calling thread at SCHED_FIFO `priority`; what was refused.
fn fifo(priority: u8) -> Result<(), String> {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    let value = ThreadPriorityValue::try_from(priority).map(ThreadPriority::Crossplatform);
    let result = match value {
        Ok(p) => set_thread_priority_and_policy(
            thread_native_id(),
            p,
            ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
        )
        .map_err(|e| format!("{e:?}")),
        Err(e) => Err(e.to_string()),
    };
    result.map_err(|e| format!("SCHED_FIFO {priority} refused ({e}; needs CAP_SYS_NICE or an rtprio limit)"))
}

/// Realtime set-up of the calling thread: memory locked, SCHED_FIFO at
/// `priority`. What was refused is an error, unless `simulation` (then a
/// warning).
fn make_realtime(priority: u8, simulation: bool) -> anyhow::Result<()> {
    let mut refused = Vec::new();
    if let Err(e) = clock::lock_memory() {
        refused.push(format!("mlockall failed ({e}; needs CAP_IPC_LOCK)"));
    }
    if let Err(e) = fifo(priority) {
        refused.push(e);
    }
    if refused.is_empty() {
        println!("rtarmd: RT thread at SCHED_FIFO priority {priority}, memory locked");
        return Ok(());
    }
    let what = refused.join("; ");
    if simulation {
        eprintln!("rtarmd: warning: {what}; going on at normal priority (--simulation)");
        Ok(())
    } else {
        bail!(
            "not real-time, so the drives stay disabled: {what}. Run under the systemd unit (it grants \
             both), or pass --simulation for drives emulated by rtarm-sim"
        )
    }
}

/// Bring the drives up on the main thread (1 ms polls).
fn bring_up<const N: usize, B: CanBus>(
    hi: &HiConfig,
    clock: &MonotonicClock,
    buses: &mut [B],
) -> anyhow::Result<[u32; N]> {
    let mut b = hi.bringup::<N>()?;
    loop {
        match b.poll(clock.now(), buses) {
            BringupStatus::InProgress => {}
            BringupStatus::Configured { rated_torque_mnm } => return Ok(rated_torque_mnm),
            BringupStatus::Failed(e) => bail!("bring-up failed: {e}"),
        }
        clock.sleep_until(clock.now() + Duration::from_millis(1))?;
    }
}

#[cfg(not(feature = "_fault_injection"))]
fn injected(_: &Cli) -> Option<Injected> {
    None
}

#[cfg(feature = "_fault_injection")]
fn injected(cli: &Cli) -> Option<Injected> {
    let (kind, at) = cli.inject.as_deref()?.split_once('@')?;
    let at = at.parse().ok()?;
    match kind {
        "panic" => Some(Injected::Panic(at)),
        "loop-error" => Some(Injected::LoopError(at)),
        _ => None,
    }
}

/// The RT thread: real-time set-up (refused: nothing is enabled), the
/// loop, and when the loop fails or panics the stop of every axis run by
/// the same cycle (the drives' synchronous RPDOs need its SYNCs), waking by
/// plain sleeps in case the clock is what failed.
fn rt_thread<const N: usize, D: Dynamics<N>, L: ControlLaw<N>, B: WaitFrames>(
    rt: &mut RtLoop<'_, '_, N, D, L, B>,
    clock: &MonotonicClock,
    cli: &Cli,
) -> anyhow::Result<()> {
    make_realtime(cli.priority, cli.simulation)?;
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| rt.run(clock)));
    let fault = match run {
        Ok(Ok(())) => return Ok(()),
        Ok(Err(e)) => {
            eprintln!("rtarmd: the RT loop failed: {e}; stopping every axis");
            InternalFault::LoopError
        }
        Err(_) => {
            eprintln!("rtarmd: the RT thread panicked; stopping every axis");
            InternalFault::Panic
        }
    };
    rt.controller.stop_for(StopCause::Internal { fault });
    rt.inject = None;
    Ok(rt.run(&RelativeSleep(clock))?)
}

/// rtarmd for an arm of any size: `--check` prints and stops, else [`run`].
struct Daemon<'a> {
    hi: &'a HiConfig,
    cli: &'a Cli,
    shared: &'a Shared,
    record: &'a FaultRecord,
    /// The fault of an earlier run, acknowledged for this one.
    earlier_fault: Option<&'a LastFault>,
}

/// The last fault that stopped the arm, for `rtarm status`: this run's,
/// or the earlier run's that was acknowledged for it.
#[derive(Debug, Clone)]
struct LastFault {
    cause: String,
    at: Option<std::time::SystemTime>,
    acknowledged: bool,
}

impl LastFault {
    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "cause": self.cause,
            "at": self.at.map(rtarm_daemon::fault_record::utc),
            "acknowledged": self.acknowledged,
        })
    }
}

impl SetupTask for Daemon<'_> {
    type Output = anyhow::Result<i32>;

    fn run<const N: usize, D>(self, setup: Setup<N, D>) -> Self::Output
    where
        D: Dynamics<N> + Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static,
    {
        describe(self.hi, &setup);
        let programs = self
            .hi
            .programs(&setup)
            .map_err(|e| anyhow::anyhow!("program {}: {}", self.hi.programs[e.program].name, e.message))?;
        describe_programs(self.hi, &programs);
        if self.cli.check {
            println!("rtarmd: configuration OK");
            return Ok(0);
        }
        self.start(setup, programs)
    }
}

/// One line per program: its trajectory, repetitions and where it starts.
fn describe_programs<const N: usize>(hi: &HiConfig, programs: &[Program<N>]) {
    for (i, (p, spec)) in programs.iter().zip(&hi.programs).enumerate() {
        let start: Vec<String> = p.samples[0].q.iter().map(|q| format!("{q:.4}")).collect();
        let seconds = (p.samples.len() - 1) as f64 * hi.period.total_micros() as f64 * 1e-6;
        println!(
            "rtarmd: program {} {}: {:?}, {} repetition(s) of {seconds:.3} s from [{}], dwell {} ms{}",
            i + 1,
            p.name,
            spec.trajectory,
            p.repetitions,
            start.join(", "),
            spec.dwell_ms,
            if hi.run == Some(i) {
                "; runs once holding"
            } else {
                ""
            }
        );
        if let Some((_, ilc)) = &p.learning {
            println!(
                "rtarmd: program {}: learns: {}, gain [{}], lead {}, Q-filter poles [{}]; design: {}; guard: {}",
                p.name,
                ilc.law,
                shown(&ilc.gain, 4),
                ilc.lead,
                shown(&ilc.filter_per_joint, 4),
                ilc.design.as_deref().unwrap_or("off"),
                ilc.guard.as_deref().unwrap_or("off")
            );
        }
    }
}

/// `values` with `digits` decimals, comma separated.
fn shown(values: &[f64], digits: usize) -> String {
    let v: Vec<String> = values.iter().map(|x| format!("{x:.digits$}")).collect();
    v.join(", ")
}

impl Daemon<'_> {
    /// The buses (SocketCAN, or with --sim the in-process drives' rings and
    /// their thread), then [`run`] on them.
    fn start<const N: usize, D: Dynamics<N> + Copy + Send + 'static>(
        &self,
        setup: Setup<N, D>,
        programs: Vec<Program<N>>,
    ) -> anyhow::Result<i32> {
        // Bring-up on the wall clock; the cycle in control time.
        let wall = MonotonicClock::new();
        if !self.cli.sim {
            return run(self, setup.model, setup.law, programs, wall, open_buses(self.hi)?);
        }
        let bank =
            sim::drive_bank::<N, D>(self.hi, setup.truth).map_err(|e| anyhow::anyhow!("--sim: {e}"))?;
        let (buses, wire) = sim::connect(self.hi, wall);
        let drives = sim::SimDrives::new(bank, wire);
        println!(
            "rtarmd: --sim: rtarm-sim's drives in process (the plant at rest at q = 0), a ring pair per \
             interface in place of CAN"
        );
        let stop = AtomicBool::new(false);
        std::thread::scope(|s| {
            let drives = std::thread::Builder::new()
                .name("rtarmd-sim".into())
                .spawn_scoped(s, || {
                    // Drives answer on time whatever the machine does:
                    // real-time too, just below the RT thread.
                    let priority = self.cli.priority.saturating_sub(1).max(1);
                    if let Err(e) = fifo(priority) {
                        eprintln!("rtarmd: --sim: warning: the simulated drives' thread: {e}");
                    }
                    sim::serve(drives, &stop)
                })
                .context("starting the simulated drives")?;
            let code = run(self, setup.model, setup.law, programs, wall, buses);
            stop.store(true, Ordering::Release);
            match drives.join() {
                Ok(served) => {
                    let states: Vec<String> = served
                        .states
                        .iter()
                        .map(|(n, s)| format!("node {n} {s:?}"))
                        .collect();
                    println!(
                        "rtarmd: --sim: the drives read back {}; {} SYNCs, {:.3} s simulated, {} frames lost",
                        states.join(", "),
                        served.syncs,
                        served.time,
                        served.lost
                    );
                }
                Err(_) => eprintln!("rtarmd: --sim: the simulated drives' thread panicked"),
            }
            code
        })
    }
}

/// Bring-up on `buses`, the RT thread, the supervisor, and the report.
fn run<const N: usize, D: Dynamics<N> + Copy + Send + 'static, B: WaitFrames + Send>(
    daemon: &Daemon<'_>,
    model: D,
    law: VoltageDrive<Scheme<N>, N>,
    programs: Vec<Program<N>>,
    wall: MonotonicClock,
    mut buses: Vec<B>,
) -> anyhow::Result<i32> {
    let Daemon {
        hi,
        cli,
        shared,
        record,
        earlier_fault,
    } = *daemon;
    let clock = wall.scaled(hi.time_scale);
    let rated = bring_up::<N, B>(hi, &wall, &mut buses)?;
    println!(
        "rtarmd: drives configured ({}, rated torques {rated:?} mN·m), enabling",
        hi.drive_mode.name().to_uppercase()
    );
    let mut told = Told::<N>::new(hi, cli, &programs);
    told.last_fault = earlier_fault.cloned();
    let mut c = Controller::new(model, law, hi.controller_config(&rated, cli.ack_fault)?)?
        .with_programs(programs)
        .map_err(|e| anyhow::anyhow!("the programs' learning memory: {e}"))?;
    let mut told = told.restore(&mut c);
    let mut hold = HoldStats::default();
    let (mut tx, rx) = rtrb::RingBuffer::<RtEvent<N>>::new(EVENT_RING);
    // Room for two learned states of the longest program.
    let longest = c.programs().iter().map(|p| p.learned_len()).max().unwrap_or(0);
    let ring = (2 * longest).max(LEARNED_RING_FLOOR);
    let (mut inputs_tx, inputs_rx) = rtrb::RingBuffer::<f64>::new(ring);
    let (mut snapshots_tx, snapshots_rx) = rtrb::RingBuffer::<Snapshot<N>>::new(8);
    told.connect(rx, inputs_rx, snapshots_rx);
    let (swap_tx, swap_rx) = rtrb::RingBuffer::<Swap<_, D, N>>::new(RELOADS_PENDING);
    let (back_tx, back_rx) = rtrb::RingBuffer::new(RELOADS_PENDING);
    let mut swaps = Swaps {
        rx: swap_rx,
        back: back_tx,
    };
    let mut reloader = Reloader::<N, D, _> {
        hi: hi.clone(),
        cli,
        tx: swap_tx,
        back: back_rx,
        handed: 0,
        learning: c.programs().iter().map(|p| p.learning.clone()).collect(),
        programs: c.programs().to_vec(),
        pending: false,
        ring,
        rated,
        dynamics: std::marker::PhantomData,
    };
    let mut start = ProgramStart {
        pending: hi.run.map(|index| ProgramRequest {
            index,
            repetitions: None,
            generation: 0,
        }),
        playing: None,
        stop_when_done: cli.stop_after_run,
    };
    let socket = socket_path(cli);
    let mut server = match StatusServer::bind(&socket, 0o660) {
        Ok(server) => {
            println!("rtarmd: status socket {}", socket.display());
            Some(server)
        }
        Err(e) => {
            eprintln!(
                "rtarmd: no status socket at {}: {e} (--socket PATH); the arm runs without it",
                socket.display()
            );
            None
        }
    };
    // --telemetry: a ring and the writer thread that empties it.
    let (mut telemetry_tx, telemetry_rx) = match &cli.telemetry {
        Some(_) => {
            let (tx, rx) = rtrb::RingBuffer::<Record<N>>::new(TELEMETRY_RING);
            (Some(tx), Some(rx))
        }
        None => (None, None),
    };
    let telemetry_done = AtomicBool::new(false);
    let mut telemetry_report = None;
    let result = std::thread::scope(|s| {
        let writer = match (&cli.telemetry, telemetry_rx) {
            (Some(path), Some(rx)) => Some(
                std::thread::Builder::new()
                    .name("rtarmd-telemetry".into())
                    .spawn_scoped(s, || write_telemetry(path, rx, &telemetry_done))
                    .context("starting the telemetry writer")?,
            ),
            _ => None,
        };
        let rt = std::thread::Builder::new()
            .name("rtarmd-rt".into())
            .spawn_scoped(s, || {
                let mut events = Events {
                    tx: &mut tx,
                    inputs: &mut inputs_tx,
                    snapshots: &mut snapshots_tx,
                    lost: &shared.events_lost,
                    telemetry: telemetry_tx.as_mut(),
                    dropped: &shared.telemetry_dropped,
                };
                let mut rt = RtLoop {
                    controller: &mut c,
                    buses: &mut buses,
                    shared,
                    hold: &mut hold,
                    events: &mut events,
                    program: &mut start,
                    swaps: &mut swaps,
                    collect: collect(cli),
                    inject: injected(cli),
                };
                rt_thread(&mut rt, &clock, cli)
            })
            .context("starting the RT thread")?;
        supervise(
            s,
            shared,
            &rt,
            &mut told,
            &mut reloader,
            server.as_mut(),
            hi.time_scale,
        );
        let rt = rt.join().map_err(|_| anyhow::anyhow!("the RT thread panicked"));
        telemetry_done.store(true, Ordering::Release);
        if let (Some(w), Some(path)) = (writer, &cli.telemetry) {
            let written = w
                .join()
                .unwrap_or_else(|_| Err(anyhow::anyhow!("the telemetry writer panicked")));
            let dropped = shared.telemetry_dropped.load(Ordering::Relaxed);
            telemetry_report = Some(match written {
                Ok(records) => {
                    println!(
                        "rtarmd: telemetry: {records} cycles in {}, {dropped} dropped",
                        path.display()
                    );
                    serde_json::json!({"path": path, "records": records, "dropped": dropped})
                }
                Err(e) => {
                    eprintln!("rtarmd: telemetry to {}: {e:#}", path.display());
                    serde_json::json!({"path": path, "error": format!("{e:#}"), "dropped": dropped})
                }
            });
        }
        rt?
    });
    // What the RT thread said after the supervisor's last look, and every
    // learned state written before rtarmd exits.
    told.take();
    told.finish_saving();
    let n = c.counters();
    println!(
        "rtarmd: stopped after {} cycles ({} running, largest hold error {:.6}); TPDOs missing {}, \
         late {}; overruns {}; sends lost {}; warning EMCYs {}",
        n.cycles,
        hold.running_cycles,
        hold.max_error,
        n.missing_tpdos,
        n.late_tpdos,
        n.overruns,
        n.send_full,
        n.emcy_warnings
    );
    if let Some(w) = c.last_warning() {
        println!(
            "rtarmd: last warning: axis {}: EMCY {:#06x} (statusword {:#06x}), kept running",
            w.axis + 1,
            w.code,
            w.statusword
        );
    }
    let mut report = Report::new(&c, &hold, hi.time_scale, collect(cli));
    report.telemetry = telemetry_report;
    report.repetitions = told.repetitions;
    report.reloads = told.reloads;
    report.events_lost = shared.events_lost.load(Ordering::Relaxed);
    let states = report.drive_states.join(", ");
    let outcome = match (result, c.mode()) {
        (Err(e), _) => Err(e),
        (Ok(()), Mode::Stopped { cause }) if !report.drives_disabled => {
            eprintln!(
                "rtarmd: {cause}; stop NOT verified: the drives' statuswords read back {}; power may still be on",
                states
            );
            Ok((3, format!("{cause}; stop not verified: drives in {}", states)))
        }
        (
            Ok(()),
            Mode::Stopped {
                cause: rtarm_daemon::StopCause::Requested,
            },
        ) => {
            println!(
                "rtarmd: controlled stop, drives disabled (statuswords read back: {})",
                states
            );
            Ok((0, rtarm_daemon::StopCause::Requested.to_string()))
        }
        (Ok(()), Mode::Stopped { cause }) => {
            eprintln!(
                "rtarmd: quick stop of every axis: {cause}; drives read back: {}",
                states
            );
            Ok((3, cause.to_string()))
        }
        (Ok(()), other) => Err(anyhow::anyhow!("the RT loop ended in {other:?}")),
    };
    match &outcome {
        Ok((code, cause)) => (report.exit, report.cause) = (*code, Some(cause.clone())),
        Err(e) => report.cause = Some(format!("{e:#}")),
    }
    if let Ok((3, cause)) = &outcome {
        match record.write(cause) {
            Ok(()) => eprintln!(
                "rtarmd: kept in {}: rtarmd will not enable the arm again until an operator has \
                 checked it and started rtarmd once with --ack-fault",
                record.path().display()
            ),
            Err(e) => eprintln!(
                "rtarmd: cannot keep the fault in {}: {e}; a restart will not know of it",
                record.path().display()
            ),
        }
    }
    if let Some(path) = &cli.report {
        write_report(path, &report);
    }
    outcome.map(|(code, _)| code)
}

/// The supervisor's side of the RT thread's rings: prints what it says,
/// keeps each repetition for the report, saves the learned inputs.
struct Told<const N: usize> {
    names: Vec<String>,
    /// Per program: where its learned input is kept, and its shape.
    files: LearnedFiles,
    /// The files of reloads' learning, each from its [`RtEvent::Relearned`]
    /// on, by reload number (one not taken is passed over by a later one).
    next_files: Vec<(u64, LearnedFiles)>,
    /// Reloads' programs, likewise from their [`RtEvent::Reprogrammed`]
    /// on, and how many lists came in so far (`rtarm run` names a program
    /// in the list the names are of).
    next_programs: Vec<NextPrograms>,
    generation: u16,
    /// The last reload whose learning, and whose programs, the RT thread
    /// said it swapped in (a reload's files may come after that: the
    /// reload runs in a thread of its own).
    learning_in: u64,
    programs_in: u64,
    /// A program started and not yet done, as the RT thread said (its
    /// events come every tick; the snapshots every 10 cycles).
    playing: bool,
    /// Writes learned states in a thread of its own: a slow disk (an
    /// fsync on flash can take seconds) never holds up the status socket,
    /// the watchdog or the RT thread's rings.
    saver: Option<(std::sync::mpsc::Sender<Save>, std::thread::JoinHandle<()>)>,
    /// The last fault: an earlier run's (acknowledged), or this run's from
    /// the first snapshot that shows it.
    last_fault: Option<LastFault>,
    rx: Option<rtrb::Consumer<RtEvent<N>>>,
    inputs: Option<rtrb::Consumer<f64>>,
    repetitions: Vec<RepetitionJson>,
    reloads: Vec<ReloadJson>,
    /// A reload's law in control before the reload thread was seen to end
    /// (the RT thread swaps at the next cycle): its number and cycle.
    in_control_early: Option<(u64, u64)>,
    /// The RT loop's latest snapshot.
    latest: Option<Snapshot<N>>,
    snapshots: Option<rtrb::Consumer<Snapshot<N>>>,
}

impl<const N: usize> Told<N> {
    fn new(hi: &HiConfig, cli: &Cli, programs: &[Program<N>]) -> Told<N> {
        let names = programs.iter().map(|p| p.name.clone()).collect();
        Told::of(names, files_of(hi, cli, programs))
    }

    /// For the programs `names`, their learned inputs kept in `files`,
    /// the RT thread's rings not yet given.
    fn of(names: Vec<String>, files: LearnedFiles) -> Told<N> {
        Told {
            names,
            files,
            next_files: Vec::new(),
            next_programs: Vec::new(),
            generation: 0,
            learning_in: 0,
            programs_in: 0,
            playing: false,
            saver: None,
            last_fault: None,
            rx: None,
            inputs: None,
            repetitions: Vec::new(),
            reloads: Vec::new(),
            in_control_early: None,
            latest: None,
            snapshots: None,
        }
    }

    /// Puts every program's saved input back into `c`, saying what it did.
    fn restore<D: Dynamics<N>, L: ControlLaw<N>>(self, c: &mut Controller<N, D, L>) -> Told<N> {
        for (i, file) in self.files.iter().enumerate() {
            let Some((file, shape)) = file else { continue };
            let name = &self.names[i];
            match file.load(*shape) {
                Ok(None) => println!("rtarmd: program {name}: {}", file.fresh()),
                Ok(Some((input, repetitions))) => match c.restore_learned(i, &input, repetitions) {
                    Ok(()) => println!("rtarmd: program {name}: {}", file.restored(repetitions)),
                    Err(e) => eprintln!("rtarmd: program {name}: {}", file.refused(e)),
                },
                Err(e) => eprintln!("rtarmd: program {name}: {e}"),
            }
        }
        self
    }

    fn connect(
        &mut self,
        rx: rtrb::Consumer<RtEvent<N>>,
        inputs: rtrb::Consumer<f64>,
        snapshots: rtrb::Consumer<Snapshot<N>>,
    ) {
        self.rx = Some(rx);
        self.inputs = Some(inputs);
        self.snapshots = Some(snapshots);
    }

    fn name(&self, i: usize) -> &str {
        self.names.get(i).map_or("?", String::as_str)
    }

    /// Everything the RT thread said since the last call.
    fn take(&mut self) {
        while let Some(s) = self.snapshots.as_mut().and_then(|r| r.pop().ok()) {
            if let Mode::Holding { cause, .. }
            | Mode::Stopping { cause, .. }
            | Mode::Disabling { cause, .. }
            | Mode::Stopped { cause } = s.mode
                && cause != StopCause::Requested
                && self.last_fault.as_ref().is_none_or(|f| f.acknowledged)
            {
                self.last_fault = Some(LastFault {
                    cause: cause.to_string(),
                    at: Some(std::time::SystemTime::now()),
                    acknowledged: false,
                });
            }
            self.latest = Some(s);
        }
        let show = |v: &[f64]| -> String {
            let s: Vec<String> = v.iter().map(|x| format!("{x:.3e}")).collect();
            s.join(", ")
        };
        while let Some(event) = self.rx.as_mut().and_then(|rx| rx.pop().ok()) {
            match event {
                RtEvent::Started { program, of } => {
                    self.playing = true;
                    println!(
                        "rtarmd: program {}: started, {of} repetition(s)",
                        self.name(program)
                    );
                }
                RtEvent::Refused {
                    error: StartError::Replaced,
                    ..
                } => eprintln!(
                    "rtarmd: a program asked for before a reload: not started: {}",
                    StartError::Replaced
                ),
                RtEvent::Refused { program, error } => {
                    eprintln!("rtarmd: program {}: not started: {error}", self.name(program));
                }
                RtEvent::Repetition(r) => {
                    let j = RepetitionJson {
                        program: self.name(r.program).to_string(),
                        repetition: r.repetition,
                        of: r.of,
                        rmse: r.rmse.iter().copied().collect(),
                        rmse_system: r.rmse_system(),
                        max_error: r.max_error.iter().copied().collect(),
                        verdict: r.learning.map(|(v, _)| v.name()),
                        learned_from: r.learning.map(|(_, n)| n),
                        guard: r.guard.map(|g| g.event.name()),
                        gain_scale: r.guard.map(|g| g.gain_scale),
                    };
                    let learning = match (r.learning, r.guard) {
                        (Some((verdict, n)), Some(g)) => format!(
                            "; ILC {}, learned from {n}, guard {} (gain x{})",
                            verdict.name(),
                            g.event.name(),
                            g.gain_scale
                        ),
                        (Some((verdict, n)), None) => format!("; ILC {}, learned from {n}", verdict.name()),
                        _ => String::new(),
                    };
                    println!(
                        "rtarmd: program {} repetition {}/{}: rmse [{}] (system {:.3e}), max [{}]{learning}",
                        j.program,
                        j.repetition,
                        j.of,
                        show(&j.rmse),
                        j.rmse_system,
                        show(&j.max_error)
                    );
                    self.repetitions.push(j);
                }
                RtEvent::Learned {
                    program,
                    repetitions,
                    len,
                } => self.save(program, repetitions, len),
                RtEvent::Done { program } => {
                    self.playing = false;
                    println!("rtarmd: program {}: done, holding its end", self.name(program));
                }
                RtEvent::Reloaded { cycle, reload } => {
                    // Laws come in in reload order: one handed over before
                    // this one and not in never will be.
                    let mut superseded = 0;
                    for r in self.reloads.iter_mut().filter(|r| {
                        r.handed.is_some_and(|h| h < reload)
                            && r.in_control_from_cycle.is_none()
                            && !r.superseded
                    }) {
                        r.superseded = true;
                        superseded += 1;
                    }
                    let replaced = match superseded {
                        0 => "",
                        _ => " (it replaced the one that waited for the last to take over)",
                    };
                    println!("rtarmd: reload: the new law is in control from cycle {cycle}{replaced}");
                    match self.reloads.iter_mut().rev().find(|r| r.handed == Some(reload)) {
                        Some(r) => r.in_control_from_cycle = Some(cycle),
                        None => self.in_control_early = Some((reload, cycle)),
                    }
                }
                RtEvent::Reprogrammed { cycle, reload } => {
                    self.programs_in = reload;
                    println!("rtarmd: reload: the new programs are in from cycle {cycle}");
                    self.settle();
                }
                RtEvent::LimitsWritten { cycle } => {
                    println!(
                        "rtarmd: reload: every drive holds the values written to it (read back) from cycle {cycle}"
                    );
                }
                RtEvent::Relearned { cycle, reload } => {
                    self.learning_in = reload;
                    self.settle();
                    println!("rtarmd: reload: the programs learn for the new law from cycle {cycle}");
                }
            }
        }
    }

    /// Keeps reload `r` for the report and the status, with the cycle its
    /// law came in at if the RT thread said so first.
    fn reloaded(&mut self, mut r: ReloadJson) {
        if let Some((reload, cycle)) = self.in_control_early
            && r.handed == Some(reload)
        {
            r.in_control_from_cycle = Some(cycle);
            self.in_control_early = None;
        }
        self.reloads.push(r);
    }

    /// Takes each reload's files and program names once the RT thread has
    /// swapped its part in, in reload order (a learning one not taken is
    /// passed over by the one after it).
    fn settle(&mut self) {
        loop {
            let files = self
                .next_files
                .first()
                .filter(|(n, _)| *n <= self.learning_in)
                .map(|(n, _)| *n);
            let programs = self
                .next_programs
                .first()
                .filter(|(n, ..)| *n <= self.programs_in)
                .map(|(n, ..)| *n);
            match (files, programs) {
                (Some(f), p) if p.is_none_or(|p| f < p) => self.files = self.next_files.remove(0).1,
                (_, Some(_)) => {
                    let (_, names, files) = self.next_programs.remove(0);
                    self.names = names;
                    self.files = files;
                    self.generation = self.generation.wrapping_add(1);
                    println!("rtarmd: programs: {}", self.names.join(", "));
                }
                _ => return,
            }
        }
    }

    /// `rtarm status --json`: the state, scheme, program, loop latency,
    /// counters, last repetition, drive states, stop cause.
    fn status(&self, scheme: &str, time_scale: f64) -> serde_json::Value {
        let Some(s) = &self.latest else {
            return serde_json::json!({
                "ok": true, "state": "starting", "scheme": scheme,
                "last_fault": self.last_fault.as_ref().map(LastFault::json),
            });
        };
        let (state, cause) = match s.mode {
            Mode::Enabling => ("enabling", None),
            Mode::Running => ("running", None),
            Mode::Holding { cause, .. } | Mode::Stopping { cause, .. } | Mode::Disabling { cause, .. } => {
                ("stopping", Some(cause.to_string()))
            }
            Mode::Stopped { cause } => ("stopped", Some(cause.to_string())),
        };
        let phase = |p: Phase| match p {
            Phase::Idle => "idle",
            Phase::Approach => "approach",
            Phase::Dwell => "dwell",
            Phase::Repetition => "repetition",
            Phase::Return => "return",
        };
        let program = s.running.map(|(i, repetition, of)| {
            serde_json::json!({"name": self.name(i), "repetition": repetition, "of": of, "phase": phase(s.phase)})
        });
        let h = &s.latency;
        let (min, max) = h.range().unzip();
        let histogram: Vec<[u64; 2]> = h.nonzero().map(|(edge, n)| [edge, u64::from(n)]).collect();
        let n = &s.counters;
        serde_json::json!({
            "ok": true,
            "state": state,
            "stop_cause": cause,
            "scheme": scheme,
            "cycle": s.cycle,
            "time_scale": time_scale,
            "program": program,
            "latency_us": {
                "samples": h.samples(),
                "min": min, "p50": h.percentile(0.5), "p99": h.percentile(0.99), "max": max,
                "histogram": histogram,
            },
            "overruns": n.overruns,
            "missing_tpdos": n.missing_tpdos,
            "late_tpdos": n.late_tpdos,
            "send_full": n.send_full,
            "emcy_warnings": n.emcy_warnings,
            "last_repetition": self.repetitions.last(),
            "drive_states": s.drive_states.iter().map(|d| format!("{d:?}")).collect::<Vec<_>>(),
            "reloads": s.reloads,
            "last_reload": self.reloads.last(),
            "last_fault": self.last_fault.as_ref().map(LastFault::json),
        })
    }

    /// Takes `len` values of program `program`'s input out of the ring and
    /// keeps them in its file.
    fn save(&mut self, program: usize, repetitions: u32, len: usize) {
        let Some(inputs) = self.inputs.as_mut() else {
            return;
        };
        let input: Vec<f64> = match inputs.read_chunk(len) {
            Ok(chunk) => {
                let (a, b) = chunk.as_slices();
                let v = [a, b].concat();
                chunk.commit_all();
                v
            }
            Err(_) => return,
        };
        let Some(Some((file, shape))) = self.files.get(program) else {
            return;
        };
        let save = Save {
            name: self.name(program).to_string(),
            file: file.clone(),
            shape: *shape,
            repetitions,
            input,
        };
        let (tx, _) = self.saver.get_or_insert_with(|| {
            let (tx, rx) = std::sync::mpsc::channel::<Save>();
            let thread = std::thread::Builder::new()
                .name("rtarmd-save".into())
                .spawn(move || {
                    // The latest state of each file wins: older ones queued
                    // behind it are skipped.
                    while let Ok(mut save) = rx.recv() {
                        while let Ok(next) = rx.try_recv() {
                            if next.file != save.file {
                                save.write();
                            }
                            save = next;
                        }
                        save.write();
                    }
                })
                .expect("spawning the saver thread");
            (tx, thread)
        });
        // The thread ends only when `tx` is dropped.
        let _ = tx.send(save);
    }

    /// Waits for every learned state handed to the saver to be written.
    fn finish_saving(&mut self) {
        if let Some((tx, thread)) = self.saver.take() {
            drop(tx);
            let _ = thread.join();
        }
    }
}

/// A learned state to write ([`LearnedFile::save`]).
struct Save {
    name: String,
    file: LearnedFile,
    shape: (usize, usize),
    repetitions: u32,
    input: Vec<f64>,
}

impl Save {
    fn write(&self) {
        if let Err(e) = self.file.save(self.shape, self.repetitions, &self.input) {
            eprintln!("rtarmd: program {}: cannot keep what it learned: {e}", self.name);
        }
    }
}

/// What the supervisor needs of reloads: do one (`at`: the joint
/// positions last measured), and say the scheme now.
trait Reload {
    fn reload(&mut self, at: Option<&[f64]>) -> Reloaded;
    fn scheme(&self) -> String;
}

/// systemd notify from the main thread: READY once holding, WATCHDOG while
/// the RT loop's heartbeat moves, STOPPING on a stop, RELOADING and READY
/// around a reload (SIGHUP or the status socket); the RT thread's messages
/// printed; the status socket served. Ticks every [`SUPERVISOR_TICK`].
fn supervise<'scope, 'env, T, const N: usize>(
    scope: &'scope std::thread::Scope<'scope, 'env>,
    shared: &Shared,
    rt: &std::thread::ScopedJoinHandle<'_, T>,
    told: &mut Told<N>,
    reloader: &'env mut (dyn Reload + Send),
    mut server: Option<&mut StatusServer>,
    time_scale: f64,
) {
    let mut reloads = Reloads {
        scheme: reloader.scheme(),
        idle: Some(reloader),
        job: None,
        again: false,
    };
    let watchdog = sd_notify::watchdog_enabled();
    // Watchdog pings at most every 100 ms (a quarter of the timeout).
    let ping = watchdog.map_or(std::time::Duration::from_millis(100), |w| {
        (w / 4).min(std::time::Duration::from_millis(100))
    });
    let (mut ready, mut stopping, mut last, mut pinged) = (false, false, 0, std::time::Instant::now());
    while !rt.is_finished() {
        std::thread::sleep(SUPERVISOR_TICK);
        let mode = shared.mode.load(Ordering::Acquire);
        if mode == 1 && !ready {
            ready = true;
            println!("rtarmd: every axis enabled, holding");
            notify(&[NotifyState::Ready, NotifyState::Status("holding")]);
        }
        if (mode >= 2 || shared.stop.load(Ordering::Relaxed)) && !stopping {
            stopping = true;
            notify(&[NotifyState::Stopping]);
        }
        let hangup = shared.hangup.swap(false, Ordering::Relaxed);
        if hangup && mode >= 2 {
            println!("rtarmd: SIGHUP while stopping: no reload");
        } else if hangup {
            reloads.start(scope, told, None);
        }
        if let Some((r, Some(t))) = reloads.finished(scope, told)
            && let Some(server) = server.as_deref_mut()
        {
            server.answer(t, &serde_json::json!({"ok": r.accepted, "message": r.message}));
        }
        if pinged.elapsed() >= ping {
            pinged = std::time::Instant::now();
            let beat = shared.heartbeat.load(Ordering::Acquire);
            if watchdog.is_some() && beat != last {
                notify(&[NotifyState::Watchdog]);
            }
            last = beat;
        }
        told.take();
        if let Some(server) = server.as_deref_mut() {
            let mut asked = None;
            let busy = reloads.job.is_some();
            server.poll(&mut |request, ticket| {
                answer(
                    request,
                    shared,
                    told,
                    &reloads.scheme,
                    busy || asked.is_some(),
                    time_scale,
                )
                .unwrap_or_else(|| {
                    let t = ticket();
                    asked = Some(t);
                    status::Answer::Later(t)
                })
            });
            if asked.is_some() {
                reloads.start(scope, told, asked);
            }
        }
    }
    // One still running ends before the report.
    while reloads.job.is_some() {
        std::thread::sleep(SUPERVISOR_TICK);
        reloads.finished(scope, told);
    }
}

/// Reloads in a thread of their own (the setup stage can take a few
/// hundred ms: an ILC design on a 6-axis arm): the status socket, the
/// watchdog and the RT thread's messages are served meanwhile. One at a
/// time; a SIGHUP during one runs another after it.
struct Reloads<'scope, 'env> {
    /// The scheme in control, for the status.
    scheme: String,
    idle: Option<&'env mut (dyn Reload + Send)>,
    job: Option<std::thread::ScopedJoinHandle<'scope, ReloadDone<'env>>>,
    again: bool,
}

/// What a reload thread hands back: the reloader, what the reload did,
/// the scheme after it, and the request that asked for it.
struct ReloadDone<'env> {
    reloader: &'env mut (dyn Reload + Send),
    reloaded: Reloaded,
    scheme: String,
    ticket: Option<status::Ticket>,
}

impl<'scope, 'env> Reloads<'scope, 'env> {
    /// Starts one (RELOADING=1 to systemd), or another after the running one.
    fn start<const N: usize>(
        &mut self,
        scope: &'scope std::thread::Scope<'scope, 'env>,
        told: &Told<N>,
        ticket: Option<status::Ticket>,
    ) {
        let Some(reloader) = self.idle.take() else {
            self.again = true;
            return;
        };
        let mut reloading = vec![NotifyState::Reloading];
        reloading.extend(NotifyState::monotonic_usec_now().ok());
        notify(&reloading);
        let at: Option<Vec<f64>> = told.latest.map(|s| s.q.as_slice().to_vec());
        let job = move || {
            let reloader = reloader;
            let reloaded = reloader.reload(at.as_deref());
            ReloadDone {
                scheme: reloader.scheme(),
                reloader,
                reloaded,
                ticket,
            }
        };
        match std::thread::Builder::new()
            .name("rtarmd-reload".into())
            .spawn_scoped(scope, job)
        {
            Ok(handle) => self.job = Some(handle),
            Err(e) => {
                eprintln!("rtarmd: cannot start the reload thread ({e}): no reload");
                notify(&[NotifyState::Ready]);
            }
        }
    }

    /// The reload that ended since the last call, and the ticket of the
    /// request that asked for it: said to systemd (READY=1) and the
    /// journal, kept for the report, its files and programs handed to
    /// `told`.
    fn finished<const N: usize>(
        &mut self,
        scope: &'scope std::thread::Scope<'scope, 'env>,
        told: &mut Told<N>,
    ) -> Option<(ReloadJson, Option<status::Ticket>)> {
        if !self.job.as_ref().is_some_and(|h| h.is_finished()) {
            return None;
        }
        let handle = self.job.take()?;
        let Ok(done) = handle.join() else {
            eprintln!("rtarmd: the reload thread panicked: no more reloads");
            notify(&[NotifyState::Ready]);
            return None;
        };
        told.next_files.extend(done.reloaded.files);
        told.next_programs.extend(done.reloaded.programs);
        told.settle();
        let r = done.reloaded.json;
        if r.accepted {
            println!("rtarmd: reload: {}", r.message);
        } else {
            eprintln!("rtarmd: reload refused, the running law goes on: {}", r.message);
        }
        told.reloaded(r.clone());
        notify(&[NotifyState::Ready]);
        self.scheme = done.scheme;
        self.idle = Some(done.reloader);
        if std::mem::take(&mut self.again) {
            self.start(scope, told, None);
        }
        Some((r, done.ticket))
    }
}

/// How often the supervisor looks: the status socket's answer time.
const SUPERVISOR_TICK: std::time::Duration = std::time::Duration::from_millis(2);

/// The status socket's answer to `request`; `None`: a reload to start
/// (answered when it ends), unless one is `reloading` already.
fn answer<const N: usize>(
    request: Request,
    shared: &Shared,
    told: &mut Told<N>,
    scheme: &str,
    reloading: bool,
    time_scale: f64,
) -> Option<status::Answer> {
    let mode = shared.mode.load(Ordering::Acquire);
    let now = status::Answer::Now;
    Some(match request {
        Request::Status => now(told.status(scheme, time_scale)),
        Request::Stop => {
            shared.stop.store(true, Ordering::Relaxed);
            now(serde_json::json!({"ok": true, "message": "stopping: SS1, then every drive disabled"}))
        }
        Request::Reload if mode >= 2 => now(status::error("stopping: no reload")),
        Request::Reload if reloading => now(status::error(
            "a reload is running: ask again once it is done (rtarm status shows the last one)",
        )),
        Request::Reload => return None,
        Request::Run { program, repetitions } => {
            let Some(index) = told.names.iter().position(|n| *n == program) else {
                let names = told.names.join(", ");
                return Some(now(status::error(&format!(
                    "no program named {program:?} (programs: {names})"
                ))));
            };
            if mode != 1 {
                return Some(now(status::error(
                    "the arm is not held by the law (enabling or stopping)",
                )));
            }
            if told.playing {
                return Some(now(status::error("a program is running")));
            }
            shared.program_request.store(
                encode_program_request(ProgramRequest {
                    index,
                    repetitions,
                    generation: told.generation,
                }),
                Ordering::Release,
            );
            now(
                serde_json::json!({"ok": true, "message": format!("program {program} asked for; `rtarm status` shows it")}),
            )
        }
    })
}

/// `--socket`, else `<$RUNTIME_DIRECTORY or /run/rtarm>/<daemon file stem>.sock`.
fn socket_path(cli: &Cli) -> PathBuf {
    match &cli.socket {
        Some(p) => p.clone(),
        None => systemd_dir("RUNTIME_DIRECTORY", "/run/rtarm")
            .join(format!("{}.sock", instance_name(&cli.config))),
    }
}

/// `--state-dir`, else systemd's `$STATE_DIRECTORY` (its first entry),
/// else /var/lib/rtarm.
fn state_dir(cli: &Cli) -> PathBuf {
    match &cli.state_dir {
        Some(dir) => dir.clone(),
        None => default_state_dir(),
    }
}

/// Before anything moves: an unacknowledged fault refuses the start (exit
/// 3, which the unit does not restart), unless `ack` (--ack-fault) clears
/// it; a fault `rtarm fault-reset` acknowledged is taken as `ack`. Whether
/// enabling may reset a drive found in fault.
fn acknowledge(
    record: &FaultRecord,
    config: &std::path::Path,
    ack: bool,
) -> Result<(bool, Option<LastFault>), i32> {
    let path = record.path().display();
    let at = [record.ack_path(), record.path().to_path_buf()]
        .iter()
        .find_map(|p| written_at(p));
    let mut fault = None;
    let reset = match record.take_acknowledged() {
        Ok(Some(cause)) => {
            println!(
                "rtarmd: fault acknowledged with rtarm fault-reset: {cause}; drives found in fault will be reset"
            );
            fault = Some(LastFault {
                cause,
                at,
                acknowledged: true,
            });
            true
        }
        Ok(None) => false,
        Err(e) => {
            eprintln!(
                "rtarmd: cannot read the acknowledgement {}: {e}",
                record.ack_path().display()
            );
            return Err(1);
        }
    };
    match (record.read(), ack || reset) {
        (Err(e), _) => {
            eprintln!("rtarmd: cannot read the fault record {path}: {e} (see --state-dir)");
            Err(1)
        }
        (Ok(Some(cause)), false) => {
            eprintln!(
                "rtarmd: the last run stopped for a fault that nobody acknowledged: {cause} ({path}).\n\
                 rtarmd: find and fix its cause, then acknowledge it: `rtarm fault-reset --config {} \
                 --state-dir {}` (or start rtarmd once with --ack-fault)",
                config.display(),
                record
                    .path()
                    .parent()
                    .map_or(std::path::Path::new("."), |d| d)
                    .display()
            );
            Err(3)
        }
        (Ok(Some(cause)), true) => match record.clear() {
            Ok(()) => {
                println!("rtarmd: fault acknowledged: {cause}; drives found in fault will be reset");
                Ok((
                    true,
                    Some(LastFault {
                        cause,
                        at,
                        acknowledged: true,
                    }),
                ))
            }
            Err(e) => {
                eprintln!("rtarmd: cannot clear the fault record {path}: {e}");
                Err(1)
            }
        },
        (Ok(None), true) => {
            if !reset {
                println!("rtarmd: no fault recorded; --ack-fault lets enabling reset drives found in fault");
            }
            Ok((true, fault))
        }
        (Ok(None), false) => Ok((false, None)),
    }
}

/// How this run differs from the daemon file, from the command line.
fn run_options(cli: &Cli) -> RunOptions {
    RunOptions {
        overrides: cli
            .iface_override
            .iter()
            .map(|s| IfaceOverride::parse(s))
            .collect(),
        time_scale: cli.time_scale,
        run: cli.run.clone(),
    }
}

fn main() {
    let mut cli = Cli::parse();
    cli.simulation |= cli.sim;
    if cli.time_scale != 1.0 && !cli.simulation {
        eprintln!(
            "rtarmd: --time-scale {} slows the loop down: only for simulated drives (add --simulation)",
            cli.time_scale
        );
        std::process::exit(2);
    }
    let hi = match config::load(&cli.config, &run_options(&cli)) {
        Ok(hi) if cli.stop_after_run && hi.run.is_none() => {
            eprintln!(
                "rtarmd: --stop-after-run: no program to run (--run PROGRAM, or `run` in {})",
                cli.config.display()
            );
            std::process::exit(2);
        }
        Ok(hi) => hi,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    for w in &hi.arm.warnings {
        eprintln!("rtarmd: {}: {w}", hi.arm.path.display());
    }
    // A panic prints its message only: a backtrace (RUST_BACKTRACE) can take
    // seconds to resolve, and the stop of the arm comes first.
    std::panic::set_hook(Box::new(|info| eprintln!("rtarmd: {info}")));
    let shared = Shared::default();
    use signal_hook::consts::{SIGABRT, SIGHUP, SIGINT, SIGQUIT, SIGTERM};
    // SIGHUP (what `systemctl reload` sends) must not kill a daemon that
    // holds an arm: it is taken, said, and the law runs on (reload is to come).
    if let Err(e) = signal_hook::flag::register(SIGHUP, Arc::clone(&shared.hangup)) {
        eprintln!("rtarmd: installing signal handlers: {e}");
        std::process::exit(1);
    }
    // systemd's watchdog sends SIGABRT when the loop stopped telling it it
    // is alive: if the loop still runs, it stops the arm for it (a loop
    // that is stuck cannot; the drives' heartbeat consumers stop then).
    if let Err(e) = signal_hook::flag::register(SIGABRT, Arc::clone(&shared.watchdog)) {
        eprintln!("rtarmd: installing signal handlers: {e}");
        std::process::exit(1);
    }
    for signal in [SIGINT, SIGTERM, SIGQUIT] {
        if let Err(e) = signal_hook::flag::register(signal, Arc::clone(&shared.stop)) {
            eprintln!("rtarmd: installing signal handlers: {e}");
            std::process::exit(1);
        }
    }
    let record = FaultRecord::new(&state_dir(&cli), &cli.config);
    let mut earlier_fault = None;
    if !cli.check {
        // What is learned and a kept fault are written there later: refuse
        // now, before anything moves, if it cannot be.
        if let Err(e) = std::fs::create_dir_all(state_dir(&cli)) {
            eprintln!("rtarmd: state directory {}: {e}", state_dir(&cli).display());
            std::process::exit(2);
        }
        match acknowledge(&record, &cli.config, cli.ack_fault) {
            Ok((ack, fault)) => (cli.ack_fault, earlier_fault) = (ack, fault),
            Err(code) => std::process::exit(code),
        }
    }
    let task = Daemon {
        hi: &hi,
        cli: &cli,
        shared: &shared,
        record: &record,
        earlier_fault: earlier_fault.as_ref(),
    };
    let code = match hi.setup(task).map_err(anyhow::Error::from).and_then(|r| r) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("rtarmd: {e:#}");
            notify(&[NotifyState::Stopping]);
            1
        }
    };
    std::process::exit(code);
}

#[cfg(test)]
mod test {
    use super::*;

    /// A [`Told`] with no programs, reading RT events from `rx`.
    fn told(rx: rtrb::Consumer<RtEvent<3>>) -> Told<3> {
        Told {
            rx: Some(rx),
            ..Told::of(Vec::new(), Vec::new())
        }
    }

    fn reload(accepted: bool, handed: Option<u64>) -> ReloadJson {
        ReloadJson {
            handed,
            ..Reloaded::answer(accepted, String::new()).json
        }
    }

    /// The RT thread swaps a reload's law in at its next cycle, which may
    /// be told before the reload thread is seen to end: the cycle is still
    /// that reload's, not the one before it's. One a later one replaced
    /// while it waited is said to be superseded, the refused one not.
    #[test]
    fn a_law_in_control_before_its_reload_ended_is_that_reloads() {
        let (mut tx, rx) = rtrb::RingBuffer::new(8);
        let mut told = told(rx);
        told.reloaded(reload(true, Some(1)));
        tx.push(RtEvent::Reloaded { cycle: 10, reload: 1 }).unwrap();
        told.take();
        told.reloaded(reload(false, None));
        // Reload 2's law is in before reload 2 is kept.
        tx.push(RtEvent::Reloaded { cycle: 40, reload: 2 }).unwrap();
        told.take();
        told.reloaded(reload(true, Some(2)));
        // Reload 3's law never came in (a later one replaced it waiting).
        told.reloaded(reload(true, Some(3)));
        tx.push(RtEvent::Reloaded { cycle: 90, reload: 4 }).unwrap();
        told.take();
        told.reloaded(reload(true, Some(4)));
        let cycles: Vec<_> = told.reloads.iter().map(|r| r.in_control_from_cycle).collect();
        assert_eq!(cycles, [Some(10), None, Some(40), None, Some(90)]);
        let superseded: Vec<_> = told.reloads.iter().map(|r| r.superseded).collect();
        assert_eq!(superseded, [false, false, false, true, false]);
    }
}
