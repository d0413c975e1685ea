//! The daemon's configuration in two stages (STYLE habit 9): the TOML file
//! as written ([`low::LowConfig`], serde, unknown keys refused), then
//! [`HiConfig`]: the arm file loaded and validated (`rtarm-config`), the
//! control part turned into a [`ControlSpec`] for the setup stage
//! (`rtarm_config::setup`, the same one `rtarm simulate` uses: the law,
//! its gains and units, the per-axis drive data and limits come from
//! there, the gain rule is docs/gains.md), the joints given to drives
//! across the buses, and the bus budget checked ([`budget`]). The typed
//! parts that need the joint count N are built before the RT thread starts
//! ([`HiConfig::setup`], [`HiConfig::controller_config`]).
//!
//! Every problem is reported with file, line, column and field, all at once,
//! in the same form as arm files (`rtarm_config::ConfigError`).
//!
//! ```toml
//! arm = "arms/palletizer.toml"   # relative to this file
//! period_ms = 1.0
//! scheme = "ct"
//! [gains]                       # optional
//! omega = 60.0                  # or kp = [..], kd = [..], ki = [..]
//! [limits]
//! following_error = 0.2         # rad (m), one for all or one per joint
//! [tolerance]
//! missing_tpdos = 3
//! [drives]
//! mode = "cst"                  # or "csp", "csv" (CiA 402 0x6060)
//! [[bus]]
//! iface = "can0"
//! nodes = [1, 2, 3]             # joints 1..3, in order
//! ```

pub mod budget;
pub mod low;
pub mod programs;

use std::path::{Path, PathBuf};

use budget::BusBudget;
use low::{LowConfig, OneOrMany, OneOrManyRanges};
use rtarm_canopen::time::Duration;
use rtarm_canopen::units::AxisUnits;
use rtarm_canopen::wire::cob_id::NodeId;
use rtarm_config::setup::{
    self, AxisSetup, ControlSpec, DriveMode, GainChoice, Setup, SetupError, SetupTask,
};
use rtarm_config::{ArmFile, ConfigError, ConfigErrors};
use rtarm_core::control::SchemeKind;
use rtarm_core::linalg::JointVector;
use toml::Spanned;

use crate::controller::{AxisConfig, ControllerConfig, HeartbeatConfig, SafetyLimits, StopFunction};
use crate::layout::{CyclicMode, DriveLimits, Supervision};
use crate::program::Program;
pub use programs::{ProgramError, ProgramSpec};

/// Default bit rate (bit/s).
pub const DEFAULT_BITRATE: u32 = 1_000_000;
/// Default encoder counts per motor revolution (as `rtarm-sim`).
pub const DEFAULT_COUNTS_PER_REV: f64 = 131_072.0;
/// Default following-error limit (rad or m).
pub const DEFAULT_FOLLOWING_ERROR: f64 = 0.1;
/// Default TPDO tolerance (cycles in a row).
pub const DEFAULT_MISSING_TPDOS: u32 = 3;
/// Default number of times bring-up tries a timed-out SDO transfer again.
pub const DEFAULT_SDO_RETRIES: u32 = 2;
/// Default part of the period spent collecting TPDOs.
pub const DEFAULT_COLLECT_FRACTION: f64 = 0.6;
/// Default node id of rtarmd itself (its heartbeat is 0x77F).
pub const DEFAULT_MASTER_NODE: u8 = 127;
const DEFAULT_MASTER: NodeId = match NodeId::new(DEFAULT_MASTER_NODE) {
    Ok(id) => id,
    Err(_) => panic!("127 is a node id"),
};
/// Default heartbeat period (ms), or the control period when longer.
pub const DEFAULT_HEARTBEAT_MS: u64 = 20;
/// Default heartbeat timeout, in heartbeat periods.
pub const DEFAULT_HEARTBEAT_PERIODS: u64 = 3;
/// Default time each stop step waits for the drives (ms).
pub const DEFAULT_STOP_TIMEOUT_MS: u64 = 1000;
/// Default SS1 deceleration time (ms).
pub const DEFAULT_SS1_RAMP_MS: u64 = 200;
/// Default SS1 standstill before the quick stop (ms).
pub const DEFAULT_SS1_HOLD_MS: u64 = 100;
/// Default quick stop option code 0x605A: stop on the quick stop ramp,
/// then switch on disabled.
pub const DEFAULT_QUICK_STOP_OPTION: i16 = 2;

/// An `--iface-override`: interface `from` (or the only one) becomes `to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IfaceOverride {
    /// The interface named in the file; `None`: the file's only bus.
    pub from: Option<String>,
    /// The interface to use instead.
    pub to: String,
}

impl IfaceOverride {
    /// `OLD=NEW` or `NEW`.
    pub fn parse(s: &str) -> IfaceOverride {
        match s.split_once('=') {
            Some((from, to)) => IfaceOverride {
                from: Some(from.to_string()),
                to: to.to_string(),
            },
            None => IfaceOverride {
                from: None,
                to: s.to_string(),
            },
        }
    }
}

/// How this run differs from what the file says: interfaces renamed, and
/// time scaled for a machine too slow for real time (a simulation).
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// `--iface-override`s.
    pub overrides: Vec<IfaceOverride>,
    /// Wall-clock time per unit of control time (`--time-scale`, ≥ 1): SYNC
    /// every `time_scale` periods of wall clock.
    pub time_scale: f64,
    /// `--run`: the program to run once holding, instead of the file's
    /// `run`.
    pub run: Option<String>,
}

impl Default for RunOptions {
    fn default() -> RunOptions {
        RunOptions {
            overrides: Vec::new(),
            time_scale: 1.0,
            run: None,
        }
    }
}

impl RunOptions {
    /// With these overrides, real time.
    pub fn overrides(overrides: Vec<IfaceOverride>) -> RunOptions {
        RunOptions {
            overrides,
            ..RunOptions::default()
        }
    }
}

/// Largest `--time-scale`.
pub const MAX_TIME_SCALE: f64 = 1000.0;

/// One CAN interface.
#[derive(Debug, Clone, PartialEq)]
pub struct BusSpec {
    /// SocketCAN interface.
    pub iface: String,
    /// Bit rate (bit/s).
    pub bitrate: u32,
    /// Its budget at the configured period (of wall clock: scaled).
    pub budget: BusBudget,
}

/// One axis: a joint and its drive.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSpec {
    /// Joint name from the arm file.
    pub name: String,
    /// Drive node id.
    pub node: NodeId,
    /// Index into [`HiConfig::buses`].
    pub bus: usize,
    /// The setup stage's drive data (gear, direction, limits).
    pub drive: AxisSetup,
}

/// The validated, built configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct HiConfig {
    /// The daemon file.
    pub path: PathBuf,
    /// The arm, loaded and validated.
    pub arm: ArmFile,
    /// Control period.
    pub period: Duration,
    /// What the setup stage builds the law from.
    pub spec: ControlSpec,
    /// Following-error limit per joint.
    pub following_error: Vec<f64>,
    /// TPDO tolerance.
    pub missing_tpdos: u32,
    /// How long after SYNC the cycle waits for TPDOs.
    pub collect_window: Duration,
    /// Encoder counts per motor revolution.
    pub counts_per_rev: f64,
    /// Bring-up and enable timeout.
    pub enable_timeout: Duration,
    /// SDO timeout.
    pub sdo_timeout: Duration,
    /// Times bring-up tries a timed-out SDO transfer again.
    pub sdo_retries: u32,
    /// The CiA 402 mode every drive runs in (`[drives] mode`).
    pub drive_mode: CyclicMode,
    /// CSV: the gain of rtarmd's position loop per joint (1/s), K_p / K_d
    /// of the law's gains as built at start.
    pub csv_position_gain: Vec<f64>,
    /// Heartbeats both ways and the drives' reaction to rtarmd's silence.
    pub supervision: Supervision,
    /// How a controlled stop ends the motion.
    pub stop: StopFunction,
    /// How long each stop step waits for the drives to confirm it.
    pub stop_timeout: Duration,
    /// Wall-clock time per unit of control time (1: real time).
    pub time_scale: f64,
    /// The interfaces.
    pub buses: Vec<BusSpec>,
    /// The axes in joint order.
    pub axes: Vec<AxisSpec>,
    /// The `[[program]]`s.
    pub programs: Vec<ProgramSpec>,
    /// The program to run once every axis holds (`run`, `--run`).
    pub run: Option<usize>,
}

struct Reporter<'a> {
    path: &'a Path,
    text: &'a str,
    errors: Vec<ConfigError>,
}

impl Reporter<'_> {
    fn push(&mut self, span: std::ops::Range<usize>, field: &str, message: impl Into<String>) {
        let offset = span.start.min(self.text.len());
        let before = self.text.get(..offset).unwrap_or("");
        let line = before.matches('\n').count() + 1;
        let start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before.get(start..).map_or(0, |s| s.chars().count()) + 1;
        self.errors.push(ConfigError {
            path: self.path.to_path_buf(),
            line,
            column,
            field: field.to_string(),
            message: message.into(),
        });
    }

    fn whole(&mut self, field: &str, message: impl Into<String>) {
        self.errors.push(ConfigError {
            path: self.path.to_path_buf(),
            line: 0,
            column: 0,
            field: field.to_string(),
            message: message.into(),
        });
    }
}

/// Reads, validates and builds the daemon file at `path`, with interface
/// overrides applied before the bus budget is checked (on the wall-clock
/// period: with a time scale, the scaled one).
pub fn load(path: &Path, run: &RunOptions) -> Result<HiConfig, ConfigErrors> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigErrors::unreadable(path, &e))?;
    parse(&text, path, run)
}

/// As [`load`], from the file's text; `path` names it in messages and
/// anchors a relative `arm` path.
pub fn parse(text: &str, path: &Path, run: &RunOptions) -> Result<HiConfig, ConfigErrors> {
    let mut r = Reporter {
        path,
        text,
        errors: Vec::new(),
    };
    let low: LowConfig = match toml::from_str(text) {
        Ok(low) => low,
        Err(e) => {
            r.push(e.span().unwrap_or(0..0), "", e.message().trim_end());
            return Err(ConfigErrors(r.errors));
        }
    };
    if !(run.time_scale.is_finite() && (1.0..=MAX_TIME_SCALE).contains(&run.time_scale)) {
        r.whole(
            "--time-scale",
            format!("{}: must be 1 to {MAX_TIME_SCALE}", run.time_scale),
        );
        return Err(ConfigErrors(r.errors));
    }
    match build(&low, path, run, &mut r) {
        Some(hi) if r.errors.is_empty() => Ok(hi),
        _ => Err(ConfigErrors(r.errors)),
    }
}

fn per_joint(
    value: Option<&Spanned<OneOrMany>>,
    default: &[f64],
    field: &str,
    n: usize,
    r: &mut Reporter<'_>,
    positive: bool,
) -> Vec<f64> {
    let Some(v) = value else {
        return default.to_vec();
    };
    let out = match v.get_ref() {
        OneOrMany::One(x) => vec![*x; n],
        OneOrMany::Many(xs) if xs.len() == n => xs.clone(),
        OneOrMany::Many(xs) => {
            r.push(v.span(), field, format!("{} values for {n} joints", xs.len()));
            return default.to_vec();
        }
    };
    if positive && out.iter().any(|x| x.is_nan() || *x <= 0.0) {
        r.push(v.span(), field, "every value must be a positive number");
    }
    out
}

fn gains_array(
    v: &Option<Spanned<Vec<f64>>>,
    field: &str,
    n: usize,
    r: &mut Reporter<'_>,
) -> Option<Vec<f64>> {
    let v = v.as_ref()?;
    if v.get_ref().len() != n {
        r.push(
            v.span(),
            field,
            format!("{} values for {n} joints", v.get_ref().len()),
        );
    } else if v.get_ref().iter().any(|x| !x.is_finite() || *x < 0.0) {
        r.push(v.span(), field, "gains must be finite and ≥ 0");
    }
    Some(v.get_ref().clone())
}

/// Stage two: meaning, from the file as written; every problem goes to `r`.
fn build(low: &LowConfig, path: &Path, run: &RunOptions, r: &mut Reporter<'_>) -> Option<HiConfig> {
    let arm = arm(low, path, r);
    let period = period(low, r);
    let scheme = match setup::parse_scheme(low.scheme.get_ref()) {
        Ok(s) => s,
        Err(e) => {
            r.push(low.scheme.span(), "scheme", e.to_string());
            SchemeKind::ComputedTorque
        }
    };
    let (missing_tpdos, collect_window) = tolerance(low, period, r);
    let (counts_per_rev, enable_timeout, sdo_timeout) = drive_parameters(low, r);
    let sdo_retries = match &low.drives.sdo_retries {
        None => DEFAULT_SDO_RETRIES,
        Some(v) if *v.get_ref() <= 10 => *v.get_ref(),
        Some(v) => {
            r.push(v.span(), "drives.sdo_retries", "must be 0 to 10");
            DEFAULT_SDO_RETRIES
        }
    };
    let drive_mode = drive_mode(low, r);
    let (buses, nodes) = buses(low, run, drive_mode, period, collect_window, r);
    let supervision = supervision(low, period, &nodes, r);
    if f64::from(supervision.timeout_ms) * run.time_scale > f64::from(u16::MAX) {
        r.whole(
            "--time-scale",
            format!(
                "{} × the heartbeat timeout of {} ms does not fit a drive's consumer time (65535 ms)",
                run.time_scale, supervision.timeout_ms
            ),
        );
    }
    let stop = stop_function(low, r);
    let stop_timeout = stop_millis(
        &low.stop.timeout_ms,
        "stop.timeout_ms",
        DEFAULT_STOP_TIMEOUT_MS,
        10,
        r,
    );
    let arm = arm?;
    let n = arm.model.dof();
    if nodes.len() != n {
        let span = low.bus.first().map_or(0..0, |b| b.span());
        r.push(
            span,
            "bus",
            format!(
                "{} has {n} joints but the buses list {} node ids (one per joint, in joint order)",
                arm.path.display(),
                nodes.len()
            ),
        );
        return None;
    }
    // The control part, for the setup stage.
    let torque_limit = low.limits.torque.as_ref().map(|v| match v.get_ref() {
        OneOrMany::One(x) => vec![*x],
        OneOrMany::Many(xs) => xs.clone(),
    });
    let spec = ControlSpec {
        gains: gain_choice(low, n, path, r),
        torque_limit,
        // rtarmd drives CiA 402 drives in CST: torque in.
        drive: DriveMode::Torque,
        ..ControlSpec::new(scheme, period.total_micros() as f64 * 1e-6)
    };
    let axes = axes(low, &arm, &spec, &nodes, counts_per_rev, r)?;
    let (programs, run_index) = programs::parse(low, &arm, run.run.as_deref(), r);
    // Everything the setup stage checks (gain units, home, ILC), once here.
    let mut csv_position_gain = vec![0.0; n];
    if r.errors.is_empty() {
        match setup::build(&arm, &spec, Check) {
            Ok(k) => csv_position_gain = k,
            Err(e) => {
                let (span, field) = match &low.gains {
                    Some(g) => (g.span(), "gains"),
                    None => (low.scheme.span(), "scheme"),
                };
                r.push(span, field, e.to_string());
            }
        }
    }
    let following_error = per_joint(
        low.limits.following_error.as_ref(),
        &vec![DEFAULT_FOLLOWING_ERROR; n],
        "limits.following_error",
        n,
        r,
        true,
    );
    let hi = HiConfig {
        path: path.to_path_buf(),
        arm,
        period,
        spec,
        following_error,
        missing_tpdos,
        collect_window,
        counts_per_rev,
        enable_timeout,
        sdo_timeout,
        sdo_retries,
        drive_mode,
        csv_position_gain,
        supervision,
        stop,
        stop_timeout,
        time_scale: run.time_scale,
        buses,
        axes,
        programs,
        run: run_index,
    };
    // Every program sampled and checked against the limits, once here.
    if r.errors.is_empty()
        && let Ok(Err(e)) = hi.setup(ProgramsCheck(&hi))
    {
        let p = &hi.programs[e.program];
        let span = if e.key == "ilc" {
            p.ilc_span.clone()
        } else {
            p.span.clone()
        };
        r.push(
            span,
            &format!("program[{}].{}", e.program + 1, e.key),
            format!("program {}: {}", p.name, e.message),
        );
    }
    Some(hi)
}

/// A `[stop]` time in ms: `least` to 10000, else `default` and an error.
fn stop_millis(
    v: &Option<Spanned<u64>>,
    field: &str,
    default: u64,
    least: u64,
    r: &mut Reporter<'_>,
) -> Duration {
    match v {
        None => Duration::from_millis(default),
        Some(v) if (least..=10_000).contains(v.get_ref()) => Duration::from_millis(*v.get_ref()),
        Some(v) => {
            r.push(v.span(), field, format!("must be {least} to 10000 ms"));
            Duration::from_millis(default)
        }
    }
}

/// `[stop]`: SS1 by default (an arm under gravity is held while it slows
/// down), or the drives' quick stop at once.
fn stop_function(low: &LowConfig, r: &mut Reporter<'_>) -> StopFunction {
    let st = &low.stop;
    let ramp = stop_millis(&st.ramp_ms, "stop.ramp_ms", DEFAULT_SS1_RAMP_MS, 1, r);
    let hold = stop_millis(&st.hold_ms, "stop.hold_ms", DEFAULT_SS1_HOLD_MS, 0, r);
    match st.function.as_ref().map(|v| (v.get_ref().as_str(), v.span())) {
        None | Some(("ss1", _)) => StopFunction::Ss1 { ramp, hold },
        Some(("quick-stop", _)) => StopFunction::QuickStop,
        Some((other, span)) => {
            r.push(
                span,
                "stop.function",
                format!("{other:?}: say ss1 (hold while slowing down, then torque off) or quick-stop"),
            );
            StopFunction::Ss1 { ramp, hold }
        }
    }
}

/// `[heartbeat] on_loss`: what a drive does without rtarmd, and its abort
/// connection option code (0x6007).
pub const ON_LOSS: [(&str, i16); 3] = [("fault", 1), ("disable-voltage", 2), ("quick-stop", 3)];

/// `[heartbeat]` and `[drives] quick_stop_option`: how the drives watch
/// rtarmd, and rtarmd them.
fn supervision(low: &LowConfig, period: Duration, nodes: &[NodeOnBus], r: &mut Reporter<'_>) -> Supervision {
    let hb = &low.heartbeat;
    let master = match &hb.master_node {
        None if nodes.iter().any(|(n, _, _)| *n == DEFAULT_MASTER) => {
            r.whole(
                "heartbeat.master_node",
                format!(
                    "node {DEFAULT_MASTER_NODE} (rtarmd's default) is a drive's: give [heartbeat] master_node"
                ),
            );
            None
        }
        None => Some(DEFAULT_MASTER),
        Some(v) => match NodeId::new(*v.get_ref()) {
            Ok(id) if nodes.iter().any(|(n, _, _)| *n == id) => {
                r.push(
                    v.span(),
                    "heartbeat.master_node",
                    format!("node {} is a drive's; rtarmd needs an id of its own", v.get_ref()),
                );
                None
            }
            Ok(id) => Some(id),
            Err(_) => {
                r.push(v.span(), "heartbeat.master_node", "must be a node id, 1 to 127");
                None
            }
        },
    };
    let period_ms = period.total_micros().div_ceil(1000);
    let heartbeat_ms = match &hb.period_ms {
        None => DEFAULT_HEARTBEAT_MS.max(period_ms),
        Some(v) if (period_ms..=10_000).contains(v.get_ref()) => *v.get_ref(),
        Some(v) => {
            r.push(
                v.span(),
                "heartbeat.period_ms",
                format!("must be the control period ({period_ms} ms) to 10000 ms: rtarmd beats once per cycle at most"),
            );
            DEFAULT_HEARTBEAT_MS.max(period_ms)
        }
    };
    let timeout_ms = match &hb.timeout_ms {
        None => DEFAULT_HEARTBEAT_PERIODS * heartbeat_ms,
        Some(v) if (2 * heartbeat_ms..=60_000).contains(v.get_ref()) => *v.get_ref(),
        Some(v) => {
            r.push(
                v.span(),
                "heartbeat.timeout_ms",
                format!(
                    "must be 2 heartbeat periods ({} ms) to 60000 ms: one late heartbeat must not stop the arm",
                    2 * heartbeat_ms
                ),
            );
            DEFAULT_HEARTBEAT_PERIODS * heartbeat_ms
        }
    };
    let abort_connection = match hb.on_loss.as_ref() {
        None => 3,
        Some(v) => match ON_LOSS.iter().find(|(name, _)| name == v.get_ref()) {
            Some((_, code)) => *code,
            None => {
                r.push(
                    v.span(),
                    "heartbeat.on_loss",
                    format!(
                        "{:?}: say quick-stop, disable-voltage or fault (what a drive does without rtarmd)",
                        v.get_ref()
                    ),
                );
                3
            }
        },
    };
    let quick_stop_option = match &low.drives.quick_stop_option {
        None => DEFAULT_QUICK_STOP_OPTION,
        Some(v) if (0..=8).contains(v.get_ref()) => *v.get_ref(),
        Some(v) => {
            r.push(
                v.span(),
                "drives.quick_stop_option",
                "a CiA 402 quick stop option code is 0 to 8",
            );
            DEFAULT_QUICK_STOP_OPTION
        }
    };
    Supervision {
        cycle_period_us: u32::try_from(period.total_micros()).unwrap_or(u32::MAX),
        master: master.unwrap_or(DEFAULT_MASTER),
        heartbeat_ms: heartbeat_ms as u16,
        timeout_ms: timeout_ms.min(u64::from(u16::MAX)) as u16,
        abort_connection,
        quick_stop_option,
    }
}

/// The arm file `arm` names, relative to the daemon file's directory.
fn arm(low: &LowConfig, path: &Path, r: &mut Reporter<'_>) -> Option<ArmFile> {
    let arm_rel = Path::new(low.arm.get_ref());
    let arm_path = if arm_rel.is_absolute() {
        arm_rel.to_path_buf()
    } else {
        path.parent().unwrap_or(Path::new(".")).join(arm_rel)
    };
    match rtarm_config::load_arm(&arm_path) {
        Ok(a) => Some(a),
        Err(errors) => {
            let list: Vec<String> = errors.0.iter().map(ToString::to_string).collect();
            r.push(
                low.arm.span(),
                "arm",
                format!("the arm file is not usable:\n  {}", list.join("\n  ")),
            );
            None
        }
    }
}

/// `period_ms`, within 0.1 to 1000 ms.
fn period(low: &LowConfig, r: &mut Reporter<'_>) -> Duration {
    let period_ms = *low.period_ms.get_ref();
    if period_ms.is_finite() && (0.1..=1000.0).contains(&period_ms) {
        Duration::from_micros((period_ms * 1000.0).round() as u64)
    } else {
        r.push(
            low.period_ms.span(),
            "period_ms",
            "the period must be 0.1 to 1000 ms",
        );
        Duration::from_millis(1)
    }
}

/// `[tolerance]`: missing TPDOs in a row, and the collect window.
fn tolerance(low: &LowConfig, period: Duration, r: &mut Reporter<'_>) -> (u32, Duration) {
    let tol = &low.tolerance;
    let missing_tpdos = tol
        .missing_tpdos
        .as_ref()
        .map_or(DEFAULT_MISSING_TPDOS, |v| *v.get_ref());
    let fraction = match &tol.collect_fraction {
        None => DEFAULT_COLLECT_FRACTION,
        Some(v) if (0.05..=0.95).contains(v.get_ref()) => *v.get_ref(),
        Some(v) => {
            r.push(
                v.span(),
                "tolerance.collect_fraction",
                "must be 0.05 to 0.95 of the period",
            );
            DEFAULT_COLLECT_FRACTION
        }
    };
    let collect_window = Duration::from_micros((period.total_micros() as f64 * fraction) as u64);

    (missing_tpdos, collect_window)
}

/// `[drives]`: counts per revolution, enable and SDO timeouts.
fn drive_parameters(low: &LowConfig, r: &mut Reporter<'_>) -> (f64, Duration, Duration) {
    let drives = &low.drives;
    let counts_per_rev = drives
        .counts_per_rev
        .as_ref()
        .map_or(DEFAULT_COUNTS_PER_REV, |v| *v.get_ref());
    if !(counts_per_rev.is_finite() && counts_per_rev > 0.0)
        && let Some(v) = &drives.counts_per_rev
    {
        r.push(v.span(), "drives.counts_per_rev", "must be a positive number");
    }
    let timeout = |v: &Option<Spanned<u64>>, field: &str, default: u64, r: &mut Reporter<'_>| match v {
        None => Duration::from_millis(default),
        Some(v) if *v.get_ref() == 0 => {
            r.push(v.span(), field, "must be at least 1 ms");
            Duration::from_millis(default)
        }
        Some(v) => Duration::from_millis(*v.get_ref()),
    };
    let enable_timeout = timeout(&drives.enable_timeout_ms, "drives.enable_timeout_ms", 5000, r);
    let sdo_timeout = timeout(&drives.sdo_timeout_ms, "drives.sdo_timeout_ms", 500, r);

    (counts_per_rev, enable_timeout, sdo_timeout)
}

/// `[drives] mode`: CST unless the file says otherwise.
fn drive_mode(low: &LowConfig, r: &mut Reporter<'_>) -> CyclicMode {
    let Some(v) = &low.drives.mode else {
        return CyclicMode::default();
    };
    CyclicMode::from_name(v.get_ref()).unwrap_or_else(|| {
        r.push(
            v.span(),
            "drives.mode",
            format!(
                "{:?}: say cst (cyclic synchronous torque), csp (position) or csv (velocity)",
                v.get_ref()
            ),
        );
        CyclicMode::default()
    })
}

/// A node id, its bus, and the span of its `nodes` list.
type NodeOnBus = (NodeId, usize, std::ops::Range<usize>);

/// The `[[bus]]` tables with the overrides applied, each checked against
/// the bus budget of `mode`'s frames at `period` with a collect window of
/// `collect`, and the nodes in joint order.
fn buses(
    low: &LowConfig,
    run: &RunOptions,
    mode: CyclicMode,
    period: Duration,
    collect: Duration,
    r: &mut Reporter<'_>,
) -> (Vec<BusSpec>, Vec<NodeOnBus>) {
    let overrides = &run.overrides;
    // The wire sees wall-clock time.
    let scaled =
        |d: Duration| Duration::from_micros((d.total_micros() as f64 * run.time_scale).round() as u64);
    let (period, collect) = (scaled(period), scaled(collect));
    if low.bus.is_empty() {
        r.whole("bus", "at least one [[bus]] with iface and nodes is needed");
    }
    let mut buses = Vec::new();
    let mut nodes: Vec<NodeOnBus> = Vec::new();
    for (b, spanned) in low.bus.iter().enumerate() {
        let bus = spanned.get_ref();
        let field = format!("bus[{}]", b + 1);
        let bitrate = bus.bitrate.as_ref().map_or(DEFAULT_BITRATE, |v| *v.get_ref());
        if bitrate == 0 || bitrate > 1_000_000 {
            let span = bus.bitrate.as_ref().map_or(spanned.span(), |v| v.span());
            r.push(
                span,
                &format!("{field}.bitrate"),
                "classic CAN runs at 1 to 1 000 000 bit/s",
            );
        }
        for n in bus.nodes.get_ref() {
            match NodeId::new(*n) {
                Ok(id) if nodes.iter().any(|(m, mb, _)| *m == id && *mb == b) => r.push(
                    bus.nodes.span(),
                    &format!("{field}.nodes"),
                    format!("node {n} twice on one bus"),
                ),
                Ok(id) => nodes.push((id, b, bus.nodes.span())),
                Err(_) => r.push(
                    bus.nodes.span(),
                    &format!("{field}.nodes"),
                    format!("{n} is not a node id (1..=127)"),
                ),
            }
        }
        let mut iface = bus.iface.get_ref().clone();
        for o in overrides {
            match &o.from {
                Some(from) if *from == iface => iface = o.to.clone(),
                None if low.bus.len() == 1 => iface = o.to.clone(),
                _ => {}
            }
        }
        let axes = u32::try_from(bus.nodes.get_ref().len()).unwrap_or(u32::MAX);
        let (period_us, collect_us) = (period.total_micros(), collect.total_micros());
        let budget = BusBudget::new(axes, mode, bitrate, period_us, collect_us);
        if !budget.fits() {
            let us = |bits: u64| bits * 1_000_000 / u64::from(bitrate.max(1));
            let (c, rest) = (budget.collect, budget.rest);
            r.push(
                spanned.span(),
                &field,
                format!(
                    "{axes} axes in {} on {iface} at {bitrate} bit/s: SYNC and TPDOs need up to {} bits ({} µs) of the \
                     {collect_us} µs collect window, the RPDOs and rtarmd's heartbeat {} bits ({} µs) of the {} µs \
                     left in the {} ms period (worst-case bit stuffing; at most {} axes fit): use another interface, \
                     fewer axes per bus, a longer period, or another [tolerance] collect_fraction",
                    mode.name().to_uppercase(),
                    c.worst_bits,
                    us(u64::from(c.worst_bits)),
                    rest.worst_bits,
                    us(u64::from(rest.worst_bits)),
                    period_us - collect_us,
                    period_us as f64 / 1000.0,
                    budget.max_axes()
                ),
            );
        }
        buses.push(BusSpec {
            iface,
            bitrate,
            budget,
        });
    }
    for o in overrides {
        match &o.from {
            Some(from) if !low.bus.iter().any(|b| b.get_ref().iface.get_ref() == from) => {
                r.whole("--iface-override", format!("no [[bus]] has iface {from:?}"))
            }
            None if low.bus.len() != 1 => r.whole(
                "--iface-override",
                format!("the file has {} buses: say which one, OLD=NEW", low.bus.len()),
            ),
            _ => {}
        }
    }

    (buses, nodes)
}

/// `[gains]`: a bandwidth, gains as given, or the default rule.
fn gain_choice(low: &LowConfig, n: usize, path: &Path, r: &mut Reporter<'_>) -> GainChoice {
    match &low.gains {
        None => GainChoice::Default,
        Some(g) => {
            let g_ref = g.get_ref();
            let kp = gains_array(&g_ref.kp, "gains.kp", n, r);
            let ki = gains_array(&g_ref.ki, "gains.ki", n, r);
            let kd = gains_array(&g_ref.kd, "gains.kd", n, r);
            match (kp, kd, &g_ref.omega) {
                (None, None, Some(w)) if ki.is_none() => {
                    if !(w.get_ref().is_finite() && *w.get_ref() > 0.0) {
                        r.push(w.span(), "gains.omega", "must be a positive number of rad/s");
                    }
                    GainChoice::Bandwidth {
                        omega: *w.get_ref(),
                        from: format!("[gains] omega in {}", path.display()),
                    }
                }
                (Some(kp), Some(kd), None) => GainChoice::Given {
                    kp,
                    ki: ki.unwrap_or_default(),
                    kd,
                    from: format!("[gains] in {}", path.display()),
                },
                _ => {
                    r.push(
                        g.span(),
                        "gains",
                        "give either omega, or kp and kd (and ki for pid)",
                    );
                    GainChoice::Default
                }
            }
        }
    }
}

/// One axis per node, with the setup stage's drive data.
fn axes(
    low: &LowConfig,
    arm: &ArmFile,
    spec: &ControlSpec,
    nodes: &[NodeOnBus],
    counts_per_rev: f64,
    r: &mut Reporter<'_>,
) -> Option<Vec<AxisSpec>> {
    let drives = match setup::axes(arm, spec.torque_limit.as_deref()) {
        Ok(d) => d,
        Err(e) => {
            let span = low.limits.torque.as_ref().map_or(0..0, |v| v.span());
            r.push(span, "limits.torque", e.to_string());
            return None;
        }
    };
    let n = drives.len();
    let velocity = low.limits.velocity.as_ref().map(|v| {
        let inf = vec![f64::INFINITY; n];
        per_joint(Some(v), &inf, "limits.velocity", n, r, true)
    });
    let position = low.limits.position.as_ref().and_then(|v| {
        let list = match v.get_ref() {
            OneOrManyRanges::One(x) => vec![*x; n],
            OneOrManyRanges::Many(xs) if xs.len() == n => xs.clone(),
            OneOrManyRanges::Many(xs) => {
                r.push(
                    v.span(),
                    "limits.position",
                    format!("{} ranges for {n} joints", xs.len()),
                );
                return None;
            }
        };
        if list
            .iter()
            .any(|[lo, hi]| lo.partial_cmp(hi) != Some(std::cmp::Ordering::Less))
        {
            r.push(
                v.span(),
                "limits.position",
                "every range must be [min, max] with min < max",
            );
        }
        Some(list)
    });
    let axes: Vec<AxisSpec> = nodes
        .iter()
        .zip(drives)
        .enumerate()
        .map(|(i, ((node, bus, _), mut drive))| {
            if let Some(v) = &velocity {
                drive.velocity = v[i];
            }
            if let Some(p) = &position {
                drive.position = p[i];
            }
            AxisSpec {
                name: drive.name.clone(),
                node: *node,
                bus: *bus,
                drive,
            }
        })
        .collect();
    let missing = |field: &str, what: &str, object: &str, i: usize, a: &AxisSpec| {
        format!(
            "joint {} ({}) has no finite {what}; rtarmd enforces it and writes it to the drive ({object}): \
             give [limits] {field} here or the actuator's {field} in {}",
            i + 1,
            a.name,
            arm.path.display()
        )
    };
    let span_of = |v: Option<std::ops::Range<usize>>| v.unwrap_or(low.arm.span());
    for (i, a) in axes.iter().enumerate() {
        if AxisUnits::new(counts_per_rev, a.drive.gear_ratio.abs(), 1.0).is_err() {
            r.whole(
                &format!("joint[{}]", i + 1),
                "the gear ratio must be non-zero and finite",
            );
        }
        if !a.drive.torque.is_finite() {
            let span = span_of(low.limits.torque.as_ref().map(|v| v.span()));
            r.push(
                span,
                "limits.torque",
                missing("torque", "torque limit", "0x6072", i, a),
            );
        }
        if !(a.drive.velocity.is_finite() && a.drive.velocity > 0.0) {
            let span = span_of(low.limits.velocity.as_ref().map(|v| v.span()));
            r.push(
                span,
                "limits.velocity",
                missing("velocity", "velocity limit", "0x6080", i, a),
            );
        }
        if !a.drive.position.iter().all(|x| x.is_finite()) {
            let span = span_of(low.limits.position.as_ref().map(|v| v.span()));
            r.push(
                span,
                "limits.position",
                missing("position", "position range", "0x607D", i, a),
            );
        }
    }
    Some(axes)
}

/// The setup-stage check of [`parse`]: builds, keeps the CSV position
/// gain of each joint, K_p / K_d of the law's gains (1/s in torque and in
/// acceleration units; ω/2 for critically damped gains), 0 where the law
/// has no K_d.
struct Check;

impl SetupTask for Check {
    type Output = Vec<f64>;
    fn run<const N: usize, D>(self, setup: Setup<N, D>) -> Vec<f64> {
        let (kp, kd) = (setup.gains.kp, setup.gains.kd);
        (0..N)
            .map(|i| {
                let k = kp[i] / kd[i];
                if k.is_finite() && k > 0.0 { k } else { 0.0 }
            })
            .collect()
    }
}

/// The programs' check of [`parse`]: builds them on the setup's home.
struct ProgramsCheck<'a>(&'a HiConfig);

impl SetupTask for ProgramsCheck<'_> {
    type Output = Result<(), ProgramError>;
    fn run<const N: usize, D>(self, setup: Setup<N, D>) -> Self::Output
    where
        D: rtarm_core::dynamics::Dynamics<N> + Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static,
    {
        self.0.programs(&setup).map(drop)
    }
}

/// Why a typed part could not be built from a [`HiConfig`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum BuildError {
    /// The joint count is not the N asked for.
    Dimension {
        /// N asked for.
        expected: usize,
        /// Joints configured.
        found: usize,
    },
    /// An axis's scale factors are not usable (zero rated torque, gear ratio).
    Units {
        /// Axis index.
        axis: usize,
    },
    /// The setup stage refused the configuration (checked at load already).
    Setup(SetupError),
}

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BuildError::Dimension { expected, found } => {
                write!(f, "{found} joints configured, {expected} expected")
            }
            BuildError::Units { axis } => write!(
                f,
                "axis {}: counts per rev, gear ratio and rated torque must be positive",
                axis + 1
            ),
            BuildError::Setup(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for BuildError {}

fn vector<const N: usize>(v: &[f64]) -> JointVector<N> {
    JointVector::from_fn(|i, _| v.get(i).copied().unwrap_or(0.0))
}

impl HiConfig {
    fn check<const N: usize>(&self) -> Result<(), BuildError> {
        if self.axes.len() == N {
            Ok(())
        } else {
            Err(BuildError::Dimension {
                expected: N,
                found: self.axes.len(),
            })
        }
    }

    /// Builds the setup (law, gains, limits) and runs `task` on it: the
    /// same stage `rtarm simulate` runs.
    pub fn setup<T: SetupTask>(&self, task: T) -> Result<T::Output, BuildError> {
        setup::build(&self.arm, &self.spec, task).map_err(BuildError::Setup)
    }

    /// The programs for the N-joint arm of `setup` (its home, its gains
    /// for the learning laws), sampled at the period and checked against
    /// the limits.
    pub fn programs<const N: usize, D: rtarm_core::dynamics::Dynamics<N>>(
        &self,
        setup: &Setup<N, D>,
    ) -> Result<Vec<Program<N>>, ProgramError> {
        let period = self.period.total_micros() as f64 * 1e-6;
        let ilc = |choice: &rtarm_config::setup::IlcChoice, samples: &[rtarm_core::control::Reference<N>]| {
            setup.ilc(choice, samples)
        };
        programs::build(&self.programs, &self.arm, &self.axes, &setup.home, period, &ilc)
    }

    /// The bring-up of the axes ([`crate::bringup::Bringup`]): their
    /// nodes and buses, and each drive's torque limit.
    pub fn bringup<const N: usize>(&self) -> Result<crate::bringup::Bringup<N>, BuildError> {
        self.check::<N>()?;
        let nodes = core::array::from_fn(|i| (self.axes[i].node, self.axes[i].bus));
        let torque =
            core::array::from_fn(|i| (self.axes[i].drive.torque, self.axes[i].drive.gear_ratio.abs()));
        let limits = self.drive_limits::<N>()?;
        Ok(crate::bringup::Bringup::new(
            nodes,
            torque,
            limits,
            self.sdo_timeout,
            self.sdo_retries,
            self.enable_timeout,
            self.drive_watch(),
            self.drive_mode,
        ))
    }

    /// How the drives watch rtarmd, in their times: they live on the wall
    /// clock, so with a time scale the heartbeat times are scaled.
    fn drive_watch(&self) -> Supervision {
        let wall = |ms: u16| (f64::from(ms) * self.time_scale).round().min(f64::from(u16::MAX)) as u16;
        Supervision {
            heartbeat_ms: wall(self.supervision.heartbeat_ms),
            timeout_ms: wall(self.supervision.timeout_ms),
            ..self.supervision
        }
    }

    /// Each drive's own position and speed limits ([`DriveLimits`]).
    fn drive_limits<const N: usize>(&self) -> Result<[DriveLimits; N], BuildError> {
        let mut limits = [DriveLimits {
            position_counts: [0, 0],
            speed_counts_per_s: u32::MAX,
        }; N];
        for (axis, (l, a)) in limits.iter_mut().zip(&self.axes).enumerate() {
            let d = &a.drive;
            let units = AxisUnits::new(self.counts_per_rev, d.gear_ratio.abs(), 1.0)
                .map_err(|_| BuildError::Units { axis })?;
            *l = DriveLimits::new(d.position, d.velocity, &units, d.direction());
        }
        Ok(limits)
    }

    /// What a reload writes to the drives while the arm runs: each one's
    /// max torque (‰ of the rated torque read at bring-up, mN·m per axis),
    /// its own [`DriveLimits`], and how it watches rtarmd if that differs
    /// from `running`'s ([`crate::limits::LimitWriter`]).
    pub fn live_drive_writes<const N: usize>(
        &self,
        rated_torque_mnm: &[u32; N],
        running: &HiConfig,
    ) -> Result<[crate::limits::DriveWrites; N], BuildError> {
        self.check::<N>()?;
        let limits = self.drive_limits::<N>()?;
        Ok(core::array::from_fn(|i| {
            let d = &self.axes[i].drive;
            crate::limits::DriveWrites {
                max_torque_permille: crate::layout::max_torque_permille(
                    d.torque,
                    d.gear_ratio.abs(),
                    rated_torque_mnm[i],
                ),
                limits: limits[i],
                watch: (self.supervision != running.supervision).then(|| self.drive_watch()),
            }
        }))
    }

    /// The controller's configuration, with the rated torques read at
    /// bring-up (mN·m per axis); `ack_fault`: an operator acknowledged a
    /// fault, so enabling may reset a drive found in fault.
    pub fn controller_config<const N: usize>(
        &self,
        rated_torque_mnm: &[u32; N],
        ack_fault: bool,
    ) -> Result<ControllerConfig<N>, BuildError> {
        self.check::<N>()?;
        let mut list = Vec::with_capacity(N);
        for (i, a) in self.axes.iter().enumerate() {
            let rated = rated_torque_mnm.get(i).copied().unwrap_or(0);
            let units =
                AxisUnits::from_rated_torque_mnm(self.counts_per_rev, a.drive.gear_ratio.abs(), rated)
                    .map_err(|_| BuildError::Units { axis: i })?;
            list.push(AxisConfig {
                node: a.node,
                bus: a.bus,
                units,
                direction: a.drive.direction(),
            });
        }
        let axes: [AxisConfig; N] = list.try_into().map_err(|_| BuildError::Dimension {
            expected: N,
            found: self.axes.len(),
        })?;
        Ok(ControllerConfig {
            axes,
            period: self.period,
            collect_window: self.collect_window,
            enable_timeout: self.enable_timeout,
            stop_timeout: self.stop_timeout,
            heartbeat: HeartbeatConfig {
                master: self.supervision.master,
                period: Duration::from_millis(u64::from(self.supervision.heartbeat_ms)),
                timeout: Duration::from_millis(u64::from(self.supervision.timeout_ms)),
            },
            stop: self.stop,
            // A reset acts at the next SYNC: a drive may show fault one
            // cycle more, hence 2 (rtarm_canopen::ds402::Enabler).
            fault_resets: if ack_fault { 2 } else { 0 },
            mode: self.drive_mode,
            csv_position_gain: vector(&self.csv_position_gain),
            limits: SafetyLimits {
                following_error: vector(&self.following_error),
                position: core::array::from_fn(|i| self.axes[i].drive.position),
                velocity: JointVector::from_fn(|i, _| self.axes[i].drive.velocity),
                missing_tpdos: self.missing_tpdos,
            },
        })
    }
}
