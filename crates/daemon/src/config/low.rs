//! The daemon file as written: serde structs, no meaning yet (stage one of
//! two, like `rtarm_config::low`). Every table denies unknown keys, so a
//! typo is an error with its position; values checked later keep their span.

use serde::Deserialize;
use toml::Spanned;

/// The whole `rtarmd` file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowConfig {
    /// Arm file, relative to this file's directory unless absolute.
    pub arm: Spanned<String>,
    /// Control period (ms).
    pub period_ms: Spanned<f64>,
    /// Scheme name (`ct`, `rct`, `ijc`, `fed`, `rfed`, `ff`, `pid`, `pd`,
    /// `passivity`, `pdff`).
    pub scheme: Spanned<String>,
    /// Gains; default: the arm file's `[gains.<scheme>]`, else derived.
    pub gains: Option<Spanned<LowGains>>,
    /// Safety limits.
    #[serde(default)]
    pub limits: LowLimits,
    /// Missing-data tolerance.
    #[serde(default)]
    pub tolerance: LowTolerance,
    /// Drive parameters common to all axes.
    #[serde(default)]
    pub drives: LowDrives,
    /// Heartbeats both ways and the drives' reaction to rtarmd's silence.
    #[serde(default)]
    pub heartbeat: LowHeartbeat,
    /// How a controlled stop ends the motion.
    #[serde(default)]
    pub stop: LowStop,
    /// CAN interfaces, in joint order.
    #[serde(default)]
    pub bus: Vec<Spanned<LowBus>>,
    /// Programs the arm can run.
    #[serde(default)]
    pub program: Vec<Spanned<LowProgram>>,
    /// The program to run once every axis holds.
    pub run: Option<Spanned<String>>,
}

/// `[[program]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowProgram {
    /// Its name (for `run`, `--run` and the reports).
    pub name: Spanned<String>,
    /// `rtarm simulate --trajectory` syntax, moves relative to `start`.
    pub trajectory: Spanned<String>,
    /// Where it starts (per joint); default: the arm's home.
    pub start: Option<Spanned<Vec<f64>>>,
    /// Repetitions, default 1.
    pub repetitions: Option<Spanned<u32>>,
    /// Standstill at the start before each repetition, ms.
    pub dwell_ms: Option<Spanned<u64>>,
    /// Peak speed of the moves to the start and back, as a fraction of
    /// each joint's velocity limit (0, 0.9].
    pub move_speed: Option<Spanned<f64>>,
    /// Learning across repetitions: `p-type` or `pd-type`.
    pub ilc: Option<Spanned<String>>,
    /// Φ (p-type) or Λ (pd-type), joint torque units.
    pub ilc_gain: Option<Spanned<OneOrMany>>,
    /// Γ (pd-type).
    pub ilc_gain_d: Option<Spanned<OneOrMany>>,
    /// Phase lead l (p-type), samples.
    pub ilc_lead: Option<Spanned<usize>>,
    /// Zero-phase Q-filter pole α ∈ [0, 1).
    pub ilc_filter: Option<Spanned<f64>>,
    /// Guard the learned input (default true).
    pub ilc_guard: Option<Spanned<bool>>,
    /// Design the Q-filter (and p-type gain and lead) not given (default true).
    pub ilc_design: Option<Spanned<bool>>,
}

/// `[gains]`: per-joint arrays (one entry per joint) or a bandwidth.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowGains {
    /// K_p.
    pub kp: Option<Spanned<Vec<f64>>>,
    /// K_i (PID).
    pub ki: Option<Spanned<Vec<f64>>>,
    /// K_d (K_v).
    pub kd: Option<Spanned<Vec<f64>>>,
    /// Servo bandwidth ω (rad/s) for derived gains.
    pub omega: Option<Spanned<f64>>,
}

/// A number for every joint, or one per joint.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum OneOrMany {
    /// The same for every joint.
    One(f64),
    /// One per joint.
    Many(Vec<f64>),
}

/// `[limits]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowLimits {
    /// Torque limit per joint (N·m or N); default: the actuator's.
    pub torque: Option<Spanned<OneOrMany>>,
    /// Largest |q_d − q| before a quick stop (rad or m).
    pub following_error: Option<Spanned<OneOrMany>>,
    /// Largest |q̇| per joint; default: the actuator's.
    pub velocity: Option<Spanned<OneOrMany>>,
    /// Joint range [min, max], one for all or one per joint; default: the
    /// actuator's.
    pub position: Option<Spanned<OneOrManyRanges>>,
}

/// One range for every joint, or one per joint.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum OneOrManyRanges {
    /// The same for every joint.
    One([f64; 2]),
    /// One per joint.
    Many(Vec<[f64; 2]>),
}

/// `[tolerance]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowTolerance {
    /// Cycles in a row an axis may miss its TPDOs before a quick stop.
    pub missing_tpdos: Option<Spanned<u32>>,
    /// Part of the period the cycle waits for TPDOs after SYNC (0..1).
    pub collect_fraction: Option<Spanned<f64>>,
}

/// `[drives]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowDrives {
    /// Encoder counts per motor revolution.
    pub counts_per_rev: Option<Spanned<f64>>,
    /// How long bring-up may take (SDO set-up and enabling), ms.
    pub enable_timeout_ms: Option<Spanned<u64>>,
    /// SDO timeout per transfer, ms.
    pub sdo_timeout_ms: Option<Spanned<u64>>,
    /// Times bring-up tries a timed-out SDO transfer again.
    pub sdo_retries: Option<Spanned<u32>>,
    /// Quick stop option code 0x605A written to every drive (1 to 8).
    pub quick_stop_option: Option<Spanned<i16>>,
    /// The CiA 402 mode every drive runs in: `cst` (default), `csp`, `csv`.
    pub mode: Option<Spanned<String>>,
}

/// `[stop]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowStop {
    /// `ss1` (hold while slowing down, then quick stop) or `quick-stop`.
    pub function: Option<Spanned<String>>,
    /// SS1 deceleration time, ms.
    pub ramp_ms: Option<Spanned<u64>>,
    /// SS1 standstill held before the quick stop, ms.
    pub hold_ms: Option<Spanned<u64>>,
    /// How long each stop step (quick stop, then disable voltage) waits
    /// for the drives to confirm it, ms.
    pub timeout_ms: Option<Spanned<u64>>,
}

/// `[heartbeat]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowHeartbeat {
    /// rtarmd's node id (heartbeat 0x700 + id).
    pub master_node: Option<Spanned<u8>>,
    /// Heartbeat period of rtarmd and the drives, ms.
    pub period_ms: Option<Spanned<u64>>,
    /// Silence after which the other side stops, ms.
    pub timeout_ms: Option<Spanned<u64>>,
    /// What a drive does when rtarmd's heartbeat stops (0x6007):
    /// `quick-stop`, `disable-voltage` or `fault`.
    pub on_loss: Option<Spanned<String>>,
}

/// `[[bus]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowBus {
    /// SocketCAN interface.
    pub iface: Spanned<String>,
    /// Bit rate (bit/s), default 1 000 000.
    pub bitrate: Option<Spanned<u32>>,
    /// Node ids, one per joint, taking the joints in order across buses.
    pub nodes: Spanned<Vec<u8>>,
}
