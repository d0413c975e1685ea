//! The control cycle as a state machine that takes time as input (STYLE
//! habit 3), generic over the transport ([`CanBus`]), the dynamics and the
//! law.
//!
//! One cycle, driven by the RT loop (or a test on a fake clock):
//!
//! 1. [`Controller::start_cycle`]`(now, buses)`: frames still queued from the
//!    last cycle are taken first (EMCYs acted on; TPDOs that came after the
//!    last deadline are counted *late*: they do not count as received, but
//!    their values are the freshest measurement and are kept), then SYNC goes out on
//!    every bus; the collection deadline is `now + collect_window`. A TPDO
//!    whose receive timestamp is older than the SYNC (the transport's
//!    [`CanBus::stamp_now`] just before it was sent) is late too, even when
//!    it is read after this drain: data of an earlier SYNC is never this
//!    cycle's;
//! 2. [`Controller::poll`]`(now, buses)`, repeatedly: non-blocking reads;
//!    once every axis has sent TPDO1 and TPDO2, or at the deadline, the
//!    cycle closes: axes still missing are counted, the measured state is
//!    decoded (units from `rtarm-canopen`), safety is checked, the law
//!    computes the torque, RPDO1 goes out to every axis (controlword and,
//!    by the arm's [`CyclicMode`], the target torque, or the target
//!    position or velocity with the torque offset: see *Drive modes*
//!    below), and a [`CycleReport`] is returned.
//!
//! Modes: *enabling* (each axis walked up CiA 402 by its [`Enabler`], the
//! torque sent the model's gravity at the measured q, so each drive holds
//! its joint from the instant it is enabled) → *running* (the law holds the
//! reference; the hold position is where the arm was when every axis was
//! enabled, so the start is bumpless) → on a stop requested or a joint
//! limit with [`StopFunction::Ss1`] (the default), *holding* (the law
//! tracks a reference that ramps the velocity to zero and stands still,
//! then *disabling*) → *stopping* (quick stop 0x02 to every axis until each
//! shows its power stage off — switch on disabled, not ready, fault — or
//! `stop_timeout`) → *disabling* (disable voltage 0x00, cycle after cycle:
//! a synchronous RPDO acts only at the next SYNC, so the cycle goes on
//! until every statusword shows the power stage off, or `stop_timeout`
//! again) → *stopped* ([`Controller::drives_disabled`] says whether the
//! drives confirmed it; [`Controller::drive_states`] what they said). A
//! drive fault, an EMCY classified as a fault (see *Emergencies* below),
//! TPDOs missing more cycles in a row than tolerated, a drive's heartbeat
//! lost or a drive reset (NMT), a following error, a failed enable, or a
//! bus failure quick-stops every axis at once (also out of *holding*), with
//! the [`StopCause`] kept; [`Controller::request_stop`] (SIGTERM) stops
//! with [`StopCause::Requested`].
//!
//! # Drive modes
//!
//! In CST the law's torque is the target torque 0x6071. In CSP and CSV the
//! drive closes its own loops: the target position 0x607A (CSP) is the
//! reference q_d, the target velocity 0x60FF (CSV) is q̇_d plus rtarmd's
//! position loop K (q_d − q) (a velocity alone lets the position drift:
//! the palletizer's S-curve lost 2e-3 rad per repetition), and the torque
//! offset 0x60B2 is the model torque along the reference, inverse dynamics
//! M(q_d) q̈_d + C(q_d, q̇_d) q̇_d + g(q_d), plus a program's learned
//! input, saturated at the law's limits; the law itself is not evaluated
//! (its feedback would fight the drive's). While enabling, the target
//! position is the measured one and the target velocity 0, with the
//! gravity at the measured q as the offset, so each drive holds its joint
//! from the instant it is enabled. SS1 ramps down from the reference (not
//! the measurement: the drive's set-point stays continuous). From a quick
//! stop on the drive decelerates by itself (0x605A), and rtarmd keeps the
//! set-point where it was: the last target position and offset (CSP), the
//! offset and a zero velocity (CSV).
//!
//! # Emergencies: fault or warning
//!
//! A drive sends an EMCY (CiA 301 §7.2.7) both when it faults and when a
//! warning condition starts (the simulator's torque limit: 0x8311 while the
//! drive stays enabled, statusword bits 7 and 11). The code alone does not
//! tell the two apart (0x8311 "excess torque" is a fault on some drives and
//! a warning on others), and neither does the error register (bit 0,
//! generic error, is set for both). CiA 402 makes the statusword the
//! authority on the drive's state, so an EMCY with a non-zero code is held
//! until the first TPDO1 that arrives *after* it (a frame the drive sent
//! after the EMCY, so it shows the state the EMCY announced) and then
//! classified by [`classify_emcy`] (rtarm-canopen):
//!
//! 1. statusword bit 3 (fault: *fault* or *fault reaction active*) →
//!    **fault**: every axis stops with [`StopCause::Emcy`];
//! 2. statusword bit 7 (warning) → **warning**: counted in
//!    [`Counters::emcy_warnings`], kept in [`Controller::last_warning`],
//!    the law keeps running;
//! 3. an error reset EMCY (code 0x0000) from the same drive came after it
//!    → **warning**: the condition came and went without a fault;
//! 4. error register 0 → **warning**: the drive reports no error condition
//!    active (CiA 301 1001h);
//! 5. otherwise → **fault**: an unexplained error condition stops.
//!
//! A fault EMCY whose statusword never arrives is stopped by the
//! missing-TPDO tolerance; a fault statusword without any EMCY by
//! [`StopCause::DriveFault`]. A drive sends the TPDOs of a SYNC before the
//! EMCY of the fault it found at that SYNC, so the fault statusword
//! usually stops every axis first ([`StopCause::DriveFault`]); the EMCY,
//! classified at the next cycle while stopping, then replaces that cause
//! with [`StopCause::Emcy`] for the same axis (the reaction is not
//! delayed, the cause is named by the drive).
//!
//! # Real-time
//! [`start_cycle`](Controller::start_cycle) and [`poll`](Controller::poll)
//! allocate nothing, take no lock, log nothing and never panic; their cost is
//! bounded: at most `MAX_FRAMES_PER_POLL` (64) reads per bus per call, N + 2
//! sends per bus per cycle, one law evaluation per cycle.

use core::fmt;
use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::{BusError, CanBus};
use rtarm_canopen::ds402::{EnableError, EnableStatus, Enabler, State, controlword};
use rtarm_canopen::emcy::{EmcyClass, classify_emcy};
use rtarm_canopen::heartbeat::{self, HeartbeatEvent};
use rtarm_canopen::pdo::PdoMapping;
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::units::AxisUnits;
use rtarm_canopen::wire::cob_id::{CobId, NodeId, PdoNumber};
use rtarm_canopen::wire::emcy::EmcyRepr;
use rtarm_canopen::wire::heartbeat::NmtState;
use rtarm_canopen::wire::sync::SyncRepr;
use rtarm_core::control::{ControlLaw, Reference, State as JointState};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::linalg::JointVector;

use crate::layout::{self, CyclicMode};
use crate::limits::{LimitWriter, Progress};
use crate::program::{NewPrograms, Phase, Program, ProgramRunner, Relearn, RepetitionReport, StartError};
use rtarm_core::ilc::IlcError;

/// Most frames one call reads per bus.
pub const MAX_FRAMES_PER_POLL: usize = 64;
/// Cycles in a row a transmit queue may be full (a frame lost each): one
/// more stops every axis with [`BusError::Full`].
pub const FULL_QUEUE_CYCLES: u32 = 3;
/// Cycles over which a reloaded law takes over ([`Controller::reload`]):
/// the torque difference at the swap fades out linearly over these.
pub const RELOAD_BLEND_CYCLES: u32 = 20;

/// One axis: which drive, on which bus, and its units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisConfig {
    /// Drive node id.
    pub node: NodeId,
    /// Index of its bus in the `buses` slice.
    pub bus: usize,
    /// Counts ↔ rad, ‰ ↔ N·m (with |G|).
    pub units: AxisUnits,
    /// Sign of the gear ratio (motor direction): q = direction · counts · scale.
    pub direction: f64,
}

/// Safety limits, per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits<const N: usize> {
    /// Largest |q_d − q| (rad or m).
    pub following_error: JointVector<N>,
    /// Allowed joint range [min, max].
    pub position: [[f64; 2]; N],
    /// Largest |q̇|.
    pub velocity: JointVector<N>,
    /// Cycles in a row an axis may miss its TPDOs; one more stops.
    pub missing_tpdos: u32,
}

/// Heartbeats both ways (CiA 301): rtarmd produces one on every bus, and
/// consumes every drive's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeartbeatConfig {
    /// rtarmd's node id.
    pub master: NodeId,
    /// rtarmd's heartbeat period (the drives' is the same, set at bring-up).
    pub period: Duration,
    /// A drive silent this long stops every axis.
    pub timeout: Duration,
}

/// How a controlled stop ends the motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopFunction {
    /// Quick stop at once: each drive's own quick stop (0x605A), then
    /// voltage off.
    QuickStop,
    /// IEC 61800-5-2 SS1: the law keeps holding the arm (with its gravity
    /// compensation) while the reference ramps the velocity down to zero in
    /// `ramp`, holds it still for `hold`, then voltage off (safe torque
    /// off, the brakes take the load).
    Ss1 {
        /// Deceleration time.
        ramp: Duration,
        /// Standstill held before the quick stop.
        hold: Duration,
    },
}

/// Everything a [`Controller`] needs besides model and law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig<const N: usize> {
    /// The axes in joint order.
    pub axes: [AxisConfig; N],
    /// Control period.
    pub period: Duration,
    /// How long after SYNC the cycle waits for TPDOs.
    pub collect_window: Duration,
    /// How long enabling may take.
    pub enable_timeout: Duration,
    /// How long a stop waits for the drives to reach switch on disabled
    /// before disabling voltage anyway.
    pub stop_timeout: Duration,
    /// Safety limits.
    pub limits: SafetyLimits<N>,
    /// Heartbeats.
    pub heartbeat: HeartbeatConfig,
    /// How a stop requested, or for a joint limit, ends the motion (other
    /// causes quick-stop at once).
    pub stop: StopFunction,
    /// Fault resets enabling may try on a drive found in fault: 0 unless an
    /// operator acknowledged the fault (`rtarmd --ack-fault`).
    pub fault_resets: u8,
    /// The CiA 402 mode every drive runs in (the RPDO1 layout of
    /// [`CyclicMode::rpdo1`]).
    pub mode: CyclicMode,
    /// CSV: the gain K (1/s) of rtarmd's position loop around each drive's
    /// velocity loop, v = q̇_d + K (q_d − q).
    pub csv_position_gain: JointVector<N>,
}

/// What a reload changes besides the law and its model: rtarmd's safety
/// limits, how it stops and how long it collects TPDOs, and the drives' own
/// limits to write while the arm runs (`None`: unchanged).
#[derive(Debug)]
pub struct Live<const N: usize> {
    /// rtarmd's checks from the swap on (the TPDO tolerance among them).
    pub limits: SafetyLimits<N>,
    /// [`ControllerConfig::stop`] and [`ControllerConfig::stop_timeout`].
    pub stop: (StopFunction, Duration),
    /// [`ControllerConfig::collect_window`] (the daemon file's budget
    /// checked it against the period).
    pub collect_window: Duration,
    /// rtarmd's heartbeat and its drives' ([`ControllerConfig::heartbeat`];
    /// a change comes with `drives` writing the drives' times).
    pub heartbeat: HeartbeatConfig,
    /// The drives' max torque, position and speed limits, and how they
    /// watch rtarmd.
    pub drives: Option<LimitWriter<N>>,
    /// The reload's number, which [`Controller::law_from_reload`] says
    /// once its law is in control (0: none).
    pub reload: u64,
}

impl<const N: usize> Live<N> {
    /// What `config` says, with `drives` to write.
    pub fn of(config: &ControllerConfig<N>, drives: Option<LimitWriter<N>>) -> Live<N> {
        Live {
            limits: config.limits,
            stop: (config.stop, config.stop_timeout),
            collect_window: config.collect_window,
            heartbeat: config.heartbeat,
            drives,
            reload: 0,
        }
    }
}

/// Why every axis was stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum StopCause {
    /// Controlled stop asked for (SIGTERM, SIGINT).
    Requested,
    /// An axis reported fault (or fault reaction active).
    DriveFault {
        /// Axis index.
        axis: usize,
        /// Statusword.
        statusword: u16,
    },
    /// An axis left operation enabled without a fault.
    DriveLeftOperation {
        /// Axis index.
        axis: usize,
        /// Its state.
        state: State,
    },
    /// An axis sent an emergency message classified as a fault
    /// ([`classify_emcy`]).
    Emcy {
        /// Axis index.
        axis: usize,
        /// Emergency error code.
        code: u16,
        /// Error register (1001h) sent with it.
        error_register: u8,
    },
    /// An axis missed its TPDOs more cycles in a row than tolerated.
    MissingTpdos {
        /// Axis index.
        axis: usize,
        /// Cycles in a row.
        cycles: u32,
    },
    /// |q_d − q| beyond the limit.
    FollowingError {
        /// Axis index.
        axis: usize,
        /// q_d − q.
        error: f64,
    },
    /// Joint outside its range.
    PositionLimit {
        /// Axis index.
        axis: usize,
        /// Measured q.
        q: f64,
    },
    /// Joint faster than its limit.
    VelocityLimit {
        /// Axis index.
        axis: usize,
        /// Measured q̇.
        qd: f64,
    },
    /// Enabling an axis failed.
    EnableFailed {
        /// Axis index.
        axis: usize,
        /// Why.
        error: EnableError,
    },
    /// A bus failed.
    Bus {
        /// Bus index.
        bus: usize,
        /// The error.
        error: BusError,
    },
    /// An axis's drive sent no heartbeat within the consumer time.
    HeartbeatLost {
        /// Axis index.
        axis: usize,
        /// The consumer time (ms).
        timeout_ms: u64,
    },
    /// rtarmd itself failed: the RT thread panicked or its loop returned an
    /// error (the caller says which and runs the stop).
    Internal {
        /// What failed.
        fault: InternalFault,
    },
    /// An axis's drive reported an NMT state other than operational in its
    /// heartbeat (boot-up: it was reset and lost its set-up).
    NmtState {
        /// Axis index.
        axis: usize,
        /// The state it reported.
        state: NmtState,
    },
    /// A reload's new limits could not be written to an axis's drive
    /// ([`crate::limits`]): it runs on limits rtarmd no longer enforces.
    DriveLimits {
        /// Axis index.
        axis: usize,
        /// The object.
        mux: rtarm_canopen::sdo::Mux,
        /// Why.
        why: crate::limits::LimitFailure,
    },
}

/// A failure of rtarmd itself ([`StopCause::Internal`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InternalFault {
    /// A panic in the RT thread.
    Panic,
    /// The RT loop failed (a clock or sleep error).
    LoopError,
    /// systemd's watchdog fired (SIGABRT): rtarmd did not tell it it was
    /// alive in time.
    Watchdog,
}

impl StopCause {
    /// Whether the arm is still under the law's control, so a stop for this
    /// cause may hold it while it slows down ([`StopFunction::Ss1`]): every
    /// drive enabled, every measurement fresh.
    pub const fn allows_holding(&self) -> bool {
        matches!(
            self,
            StopCause::Requested | StopCause::PositionLimit { .. } | StopCause::VelocityLimit { .. }
        )
    }
}

impl fmt::Display for StopCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            StopCause::Requested => f.write_str("stop requested"),
            StopCause::DriveFault { axis, statusword } => {
                write!(f, "axis {}: drive fault (statusword {statusword:#06x})", axis + 1)
            }
            StopCause::DriveLeftOperation { axis, state } => {
                write!(f, "axis {}: drive left operation enabled ({state:?})", axis + 1)
            }
            StopCause::Emcy {
                axis,
                code,
                error_register,
            } => write!(
                f,
                "axis {}: EMCY {code:#06x} (error register {error_register:#04x})",
                axis + 1
            ),
            StopCause::MissingTpdos { axis, cycles } => {
                write!(f, "axis {}: no TPDOs for {cycles} cycles in a row", axis + 1)
            }
            StopCause::FollowingError { axis, error } => {
                write!(
                    f,
                    "axis {}: following error {error:.5} beyond the limit",
                    axis + 1
                )
            }
            StopCause::PositionLimit { axis, q } => {
                write!(f, "axis {}: position {q:.5} outside the joint range", axis + 1)
            }
            StopCause::VelocityLimit { axis, qd } => {
                write!(f, "axis {}: velocity {qd:.5} beyond the limit", axis + 1)
            }
            StopCause::EnableFailed { axis, error } => write!(f, "axis {}: {error}", axis + 1),
            StopCause::Bus { bus, error } => write!(f, "bus {}: {error}", bus + 1),
            StopCause::Internal {
                fault: InternalFault::Panic,
            } => f.write_str("rtarmd's RT thread panicked"),
            StopCause::Internal {
                fault: InternalFault::LoopError,
            } => f.write_str("rtarmd's RT loop failed"),
            StopCause::Internal {
                fault: InternalFault::Watchdog,
            } => f.write_str("the systemd watchdog fired (SIGABRT)"),
            StopCause::HeartbeatLost { axis, timeout_ms } => {
                write!(f, "axis {}: no heartbeat for {timeout_ms} ms", axis + 1)
            }
            StopCause::NmtState {
                axis,
                state: NmtState::BootUp,
            } => write!(f, "axis {}: the drive booted (it was reset)", axis + 1),
            StopCause::NmtState { axis, state } => {
                write!(f, "axis {}: the drive left NMT operational ({state:?})", axis + 1)
            }
            StopCause::DriveLimits { axis, mux, why } => write!(
                f,
                "axis {}: the reload's values are not in the drive ({:#06x}:{}: {why})",
                axis + 1,
                mux.index,
                mux.sub
            ),
        }
    }
}

/// The controller's mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Walking the drives up to operation enabled.
    Enabling,
    /// The law is in control.
    Running,
    /// SS1: the law holds the arm while the reference comes to a stop
    /// ([`StopFunction::Ss1`]); then *disabling*.
    Holding {
        /// Why.
        cause: StopCause,
        /// Since when.
        since: Instant,
    },
    /// Quick stop sent; waiting for the drives to stop.
    Stopping {
        /// Why.
        cause: StopCause,
        /// Since when.
        since: Instant,
    },
    /// Disable voltage sent; waiting for every drive to show its power
    /// stage off (RPDOs act at the next SYNC, so the cycle goes on).
    Disabling {
        /// Why.
        cause: StopCause,
        /// Since when.
        since: Instant,
    },
    /// The stop is over: every drive showed its power stage off
    /// ([`Controller::drives_disabled`]), or `stop_timeout` passed.
    Stopped {
        /// Why.
        cause: StopCause,
    },
}

/// Cumulative counters (never reset, never hidden).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Cycles closed.
    pub cycles: u64,
    /// Axis-cycles whose TPDO1 or TPDO2 had not arrived at the deadline.
    pub missing_tpdos: u64,
    /// TPDOs that arrived after their cycle's deadline.
    pub late_tpdos: u64,
    /// Cycles started before the previous one closed, or (counted by the
    /// RT loop) periods whose wake-up came after the next period began.
    pub overruns: u64,
    /// Sends that failed with a full queue (the frame was lost).
    pub send_full: u64,
    /// Frames received that were not for the cycle (SDO, heartbeat, ...).
    pub other_frames: u64,
    /// TPDOs that did not match the mapping (wrong length).
    pub bad_tpdos: u64,
    /// EMCYs classified as warnings ([`classify_emcy`]): counted, not
    /// stopped for.
    pub emcy_warnings: u64,
}

/// The last EMCY classified as a warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmcyWarning {
    /// Axis index.
    pub axis: usize,
    /// Emergency error code.
    pub code: u16,
    /// Error register sent with it.
    pub error_register: u8,
    /// The statusword that classified it.
    pub statusword: u16,
}

/// An EMCY waiting for the statusword that classifies it.
#[derive(Debug, Clone, Copy, Default)]
struct PendingEmcy {
    code: u16,
    error_register: u8,
    /// First statusword received after the EMCY.
    statusword_after: Option<u16>,
    /// An error reset EMCY followed.
    reset_after: bool,
}

/// What one cycle did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleReport<const N: usize> {
    /// Cycle number (0-based).
    pub cycle: u64,
    /// Mode after the cycle.
    pub mode: Mode,
    /// Axes whose TPDOs were missing this cycle.
    pub missing: u32,
    /// True when every TPDO arrived before the deadline.
    pub complete: bool,
    /// Measured state used this cycle.
    pub measured: JointState<N>,
    /// q_d − q this cycle.
    pub error: JointVector<N>,
    /// Torque sent (N·m or N): the target torque in CST (0 when not
    /// running), the torque offset 0x60B2 in CSP and CSV.
    pub torque: JointVector<N>,
    /// The law clipped the torque on some joint.
    pub saturated: bool,
    /// Where the program is after the cycle.
    pub phase: Phase,
    /// The repetition that ended with this cycle.
    pub repetition: Option<RepetitionReport<N>>,
}

/// What a cycle sends: a controlword and a torque per axis.
#[derive(Debug, Clone, Copy)]
struct CycleCommand<const N: usize> {
    controlwords: [u16; N],
    /// N·m or N; 0 when not running.
    torque: JointVector<N>,
    /// The law clipped the torque on some joint.
    saturated: bool,
}

impl<const N: usize> CycleCommand<N> {
    /// `controlwords` with zero torque.
    fn without_torque(controlwords: [u16; N]) -> Self {
        CycleCommand {
            controlwords,
            torque: JointVector::zeros(),
            saturated: false,
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct AxisRx {
    statusword: u16,
    position: i32,
    velocity: i32,
    got_tpdo1: bool,
    got_tpdo2: bool,
    ever: bool,
    missing_in_a_row: u32,
    emcy: Option<PendingEmcy>,
    /// The drive's heartbeat said it was reset or left NMT operational.
    nmt_left: Option<NmtState>,
    /// A reload's shorter consumer time, from the drive's next heartbeat
    /// on (the first at its new period).
    timeout_next: Option<Duration>,
}

/// The control cycle of N axes: see the module docs.
#[derive(Debug)]
pub struct Controller<const N: usize, D, L> {
    model: D,
    law: L,
    config: ControllerConfig<N>,
    rpdo: PdoMapping,
    tpdo1: PdoMapping,
    tpdo2: PdoMapping,
    enablers: [Enabler; N],
    rx: [AxisRx; N],
    mode: Mode,
    reference: Reference<N>,
    measured: JointState<N>,
    deadline: Option<Instant>,
    /// A stop asked for from outside, acted on at the next close.
    stop_requested: Option<StopCause>,
    counters: Counters,
    last_warning: Option<EmcyWarning>,
    heartbeat: heartbeat::Producer,
    watch: [heartbeat::Consumer; N],
    /// The measured state when SS1 began (CSP, CSV: the reference's).
    ss1_from: JointState<N>,
    /// CSP, CSV: the set-point (target position or velocity, drive units)
    /// and the torque offset (N·m) of the last RPDO.
    setpoint: [i32; N],
    offset: JointVector<N>,
    /// A bus whose transmit queue was full since the last close, and the
    /// cycles in a row that happened.
    full: Option<usize>,
    full_in_a_row: u32,
    /// Per bus (index < N), the receive-timestamp clock just before this
    /// cycle's SYNC went out: a frame stamped earlier belongs to an earlier
    /// SYNC, whenever it is read.
    sync_stamps: [Option<Instant>; N],
    dt: f64,
    /// The programs the arm can run, the one running, and the repetition
    /// that ended this cycle.
    runner: ProgramRunner<N>,
    repetition: Option<RepetitionReport<N>>,
    /// A reloaded law (and its following-error limit) waiting for the next
    /// law cycle, the law it replaced, and the take-over.
    incoming: Option<(L, D, Live<N>)>,
    replaced: Option<L>,
    blend: Option<Blend<N>>,
    reloads: u64,
    law_from_reload: u64,
    /// A reload's learning waiting for the law to take over and the
    /// repetition to end, and, once swapped in, the learning it replaced.
    relearning: Option<Relearn>,
    relearned: Option<Relearn>,
    /// A reload's programs with its law, model and live part, waiting for
    /// no program to run; once swapped in, the programs they replaced;
    /// and how many lists were swapped in (a start asked for names its
    /// program in one).
    reprogram: Option<(Box<NewPrograms<N>>, L, D, Live<N>)>,
    reprogrammed: Option<Box<NewPrograms<N>>>,
    generation: u16,
    /// A reload's drive limits being written, and whether the last one is
    /// done (told once).
    writer: Option<LimitWriter<N>>,
    limits_written: bool,
    /// A reload's heartbeat, taken once every drive holds its times (in
    /// the meantime the shorter period and the longer timeout), and
    /// whether to beat at the next close (the period changed).
    heartbeat_next: Option<HeartbeatConfig>,
    beat_now: bool,
}

impl<const N: usize> Blend<N> {
    /// 1 at the swap, 0 after [`RELOAD_BLEND_CYCLES`].
    fn fade(&self) -> f64 {
        1.0 - f64::from(self.k) / f64::from(RELOAD_BLEND_CYCLES)
    }
}

/// A reloaded law taking over: at the swap both laws see the same state;
/// the old one's torque minus the new one's fades out over
/// [`RELOAD_BLEND_CYCLES`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Blend<const N: usize> {
    /// τ_old − τ_new at the swap.
    offset: JointVector<N>,
    /// Cycles since the swap.
    k: u32,
}

/// Why a [`Controller`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ControllerError {
    /// The period is zero.
    ZeroPeriod,
    /// The collect window is not shorter than the period.
    CollectWindow,
    /// Two axes share a node id on one bus.
    DuplicateNode(u8),
}

impl fmt::Display for ControllerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControllerError::ZeroPeriod => f.write_str("the control period must be positive"),
            ControllerError::CollectWindow => {
                f.write_str("the TPDO collect window must be shorter than the period")
            }
            ControllerError::DuplicateNode(n) => write!(f, "node {n} is used by two axes on one bus"),
        }
    }
}

impl core::error::Error for ControllerError {}

fn mapping(entries: &[rtarm_canopen::pdo::MappingEntry]) -> PdoMapping {
    // The layout's tables are valid mappings (tested in layout.rs).
    PdoMapping::new(entries).unwrap_or(PdoMapping::EMPTY)
}

impl<const N: usize, D: Dynamics<N>, L: ControlLaw<N>> Controller<N, D, L> {
    /// A controller in *enabling*: call [`start_cycle`](Self::start_cycle)
    /// and [`poll`](Self::poll) once the drives are configured and started
    /// ([`crate::bringup`]).
    pub fn new(model: D, law: L, config: ControllerConfig<N>) -> Result<Self, ControllerError> {
        if config.period == Duration::ZERO {
            return Err(ControllerError::ZeroPeriod);
        }
        if config.collect_window >= config.period {
            return Err(ControllerError::CollectWindow);
        }
        for (i, a) in config.axes.iter().enumerate() {
            if config.axes[..i]
                .iter()
                .any(|b| b.bus == a.bus && b.node == a.node)
            {
                return Err(ControllerError::DuplicateNode(a.node.raw()));
            }
        }
        let dt = config.period.total_micros() as f64 * 1e-6;
        Ok(Controller {
            model,
            law,
            rpdo: mapping(config.mode.rpdo1()),
            tpdo1: mapping(&layout::TPDO1),
            tpdo2: mapping(&layout::TPDO2),
            enablers: core::array::from_fn(|_| Enabler::new(config.enable_timeout, config.fault_resets)),
            rx: [AxisRx::default(); N],
            mode: Mode::Enabling,
            reference: Reference::hold(JointVector::zeros()),
            measured: JointState::at_rest(JointVector::zeros()),
            deadline: None,
            stop_requested: None,
            counters: Counters::default(),
            last_warning: None,
            heartbeat: heartbeat::Producer::new(config.heartbeat.master, Some(config.heartbeat.period)),
            watch: core::array::from_fn(|i| {
                heartbeat::Consumer::new(config.axes[i].node, config.heartbeat.timeout)
            }),
            ss1_from: JointState::at_rest(JointVector::zeros()),
            setpoint: [0; N],
            offset: JointVector::zeros(),
            full: None,
            full_in_a_row: 0,
            sync_stamps: [None; N],
            runner: ProgramRunner::idle(dt),
            repetition: None,
            incoming: None,
            replaced: None,
            law_from_reload: 0,
            blend: None,
            reloads: 0,
            relearning: None,
            relearned: None,
            reprogram: None,
            reprogrammed: None,
            generation: 0,
            writer: None,
            limits_written: false,
            heartbeat_next: None,
            beat_now: false,
            dt,
            config,
        })
    }

    /// With these programs to run ([`Controller::start_program`]), their
    /// learning memories allocated here: off the RT thread
    /// (`HiConfig::programs`).
    pub fn with_programs(mut self, programs: Vec<Program<N>>) -> Result<Self, IlcError> {
        self.runner = ProgramRunner::new(self.dt, JointVector::zeros(), programs)?;
        Ok(self)
    }

    /// The programs.
    pub fn programs(&self) -> &[Program<N>] {
        self.runner.programs()
    }

    /// Program `index`'s learned input and the repetitions it came from
    /// ([`ProgramRunner::learned`]).
    pub fn learned(&self, index: usize) -> Option<(&[f64], u32)> {
        self.runner.learned(index)
    }

    /// Puts a saved learned input back ([`ProgramRunner::restore`]).
    pub fn restore_learned(&mut self, index: usize, input: &[f64], repetitions: u32) -> Result<(), IlcError> {
        self.runner.restore(index, input, repetitions)
    }

    /// Puts `law` in control at the next cycle the law runs, on `model`
    /// (the arm's dynamics: a reload may bring an identified model), with `live`'s
    /// safety limits (and its drive limits written from then on, one SDO
    /// transfer at a time after the cycle's RPDOs; one that fails stops the
    /// arm, [`StopCause::DriveLimits`]). Bumpless: in that
    /// cycle the old law and the new one both compute their torque from the
    /// same measurement, and the old one's minus the new one's is added,
    /// fading out linearly over [`RELOAD_BLEND_CYCLES`] (so no integrator or
    /// feedforward of the new law needs presetting). A reload waits until
    /// the previous one has taken over (a reload every few cycles would
    /// otherwise keep a held torque difference in the loop); one still
    /// waiting when another comes is returned here, unused. The law it
    /// replaces comes back from [`Controller::take_replaced`] after the
    /// swap, to be dropped off the RT thread.
    ///
    /// # Real-time
    /// Moves: no allocation, O(size of L).
    pub fn reload(&mut self, law: L, model: D, live: Live<N>) -> Option<L> {
        self.incoming.replace((law, model, live)).map(|(l, ..)| l)
    }

    /// The arm's dynamics the law runs on.
    pub fn model(&self) -> &D {
        &self.model
    }

    /// rtarmd's safety limits now.
    pub fn safety_limits(&self) -> &SafetyLimits<N> {
        &self.config.limits
    }

    /// Whether a reload's drive limits have all been written since the last
    /// call.
    pub fn take_limits_written(&mut self) -> bool {
        core::mem::take(&mut self.limits_written)
    }

    /// The law a reload replaced, once, after the cycle that swapped it.
    pub fn take_replaced(&mut self) -> Option<L> {
        self.replaced.take()
    }

    /// With a reload's law ([`Controller::reload`]), the programs'
    /// learning for it ([`Relearn`]): swapped in once that law is in
    /// control and no repetition runs ([`ProgramRunner::relearn`]); one
    /// still waiting is returned, unused.
    ///
    /// # Real-time
    /// Moves: no allocation.
    pub fn relearn(&mut self, learning: Relearn) -> Option<Relearn> {
        self.relearning.replace(learning)
    }

    /// The learning a [`Controller::relearn`] replaced, once, after the
    /// cycle that swapped it in (to be dropped off the RT thread).
    pub fn take_relearned(&mut self) -> Option<Relearn> {
        self.relearned.take()
    }

    /// With a reload's programs ([`NewPrograms`]) and its law: both swapped
    /// in at the first cycle under the law with no program running (at
    /// once when the arm holds, else after the running program's end) and
    /// no reloaded law still taking over; the law bumplessly, as by
    /// [`Controller::reload`]. Ones still waiting are returned, unused.
    ///
    /// # Real-time
    /// Moves: no allocation.
    pub fn reprogram(
        &mut self,
        programs: Box<NewPrograms<N>>,
        law: L,
        model: D,
        live: Live<N>,
    ) -> Option<(Box<NewPrograms<N>>, L)> {
        self.reprogram
            .replace((programs, law, model, live))
            .map(|(p, l, ..)| (p, l))
    }

    /// The programs a [`Controller::reprogram`] replaced, once, after the
    /// cycle that swapped the new ones in (to be dropped off the RT thread).
    pub fn take_reprogrammed(&mut self) -> Option<Box<NewPrograms<N>>> {
        self.reprogrammed.take()
    }

    /// Program lists swapped in by [`Controller::reprogram`] (wrapping).
    pub fn programs_generation(&self) -> u16 {
        self.generation
    }

    /// Laws put in control by [`Controller::reload`].
    pub const fn reloads(&self) -> u64 {
        self.reloads
    }

    /// The number ([`Live::reload`]) of the reload whose law is in control:
    /// a waiting one replaced by a later one never is.
    pub const fn law_from_reload(&self) -> u64 {
        self.law_from_reload
    }

    /// The running program: (index, repetition, of).
    pub fn running_program(&self) -> Option<(usize, u32, u32)> {
        self.runner.running()
    }

    /// Starts program `index` (`repetitions`, else its own count) from the
    /// reference held now: only while running (holding) and idle.
    ///
    /// # Real-time
    /// No allocation; O(N).
    pub fn start_program(&mut self, index: usize, repetitions: Option<u32>) -> Result<(), StartError> {
        if self.mode != Mode::Running {
            return Err(StartError::NotRunning);
        }
        self.runner.start(index, repetitions)
    }

    /// The current mode.
    pub const fn mode(&self) -> Mode {
        self.mode
    }

    /// True from the first cycle of a stop on.
    pub const fn is_stopping(&self) -> bool {
        !matches!(self.mode, Mode::Enabling | Mode::Running)
    }

    /// True once voltage is disabled on every axis.
    pub const fn is_stopped(&self) -> bool {
        matches!(self.mode, Mode::Stopped { .. })
    }

    /// The counters.
    pub const fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The last EMCY classified as a warning.
    pub const fn last_warning(&self) -> Option<EmcyWarning> {
        self.last_warning
    }

    /// The reference the law tracks.
    pub const fn reference(&self) -> &Reference<N> {
        &self.reference
    }

    /// The configuration.
    pub const fn config(&self) -> &ControllerConfig<N> {
        &self.config
    }

    /// Ask for a controlled stop (quick stop, then disable voltage) at the
    /// next cycle close.
    ///
    /// # Real-time
    /// Sets a flag.
    pub fn request_stop(&mut self) {
        self.stop_for(StopCause::Requested);
    }

    /// Stop every axis for `cause` at the next cycle close (a cause the
    /// controller cannot see itself: [`StopCause::Internal`]). The first
    /// cause asked for is kept.
    ///
    /// # Real-time
    /// Sets a field.
    pub fn stop_for(&mut self, cause: StopCause) {
        self.stop_requested.get_or_insert(cause);
    }

    /// Count an overrun seen by the caller (a wake-up after the next
    /// period had begun).
    ///
    /// # Real-time
    /// Increments a counter.
    pub fn count_overrun(&mut self) {
        self.counters.overruns += 1;
    }

    fn axis_of(&self, bus: usize, node: NodeId) -> Option<usize> {
        self.config
            .axes
            .iter()
            .position(|a| a.bus == bus && a.node == node)
    }

    /// Take one frame from bus `bus` received by `now`; `late` marks TPDOs
    /// as late.
    fn take(&mut self, now: Instant, bus: usize, frame: &CanFrame, late: bool) {
        let (n, node) = match CobId::classify(frame.id()) {
            CobId::Tpdo(n @ (PdoNumber::P1 | PdoNumber::P2), node) => (n, node),
            CobId::Heartbeat(node) => {
                match self.axis_of(bus, node) {
                    // A drive that was reset, or left operational, stops
                    // every axis at the close.
                    Some(i) => {
                        let event = self.watch[i].receive(now, frame);
                        if let Some(t) = self.rx[i].timeout_next.take() {
                            self.watch[i].set_timeout(t);
                        }
                        match event {
                            Some(HeartbeatEvent::BootUp) => self.rx[i].nmt_left = Some(NmtState::BootUp),
                            Some(HeartbeatEvent::StateChanged {
                                from: Some(NmtState::Operational),
                                to,
                            }) => self.rx[i].nmt_left = Some(to),
                            _ => {}
                        }
                    }
                    None => self.counters.other_frames += 1,
                }
                return;
            }
            CobId::Emcy(node) => {
                if let (Some(i), Ok((_, repr))) = (self.axis_of(bus, node), EmcyRepr::from_frame(frame)) {
                    let pending = &mut self.rx[i].emcy;
                    match pending {
                        Some(p) if repr.is_reset() => p.reset_after = true,
                        None if !repr.is_reset() => {
                            *pending = Some(PendingEmcy {
                                code: repr.error_code,
                                error_register: repr.error_register,
                                ..PendingEmcy::default()
                            });
                        }
                        // The first EMCY is the one classified; a reset
                        // with nothing pending ends a warning.
                        _ => {}
                    }
                }
                return;
            }
            CobId::SdoTx(_) if self.writer.as_mut().is_some_and(|w| w.receive(bus, frame)) => return,
            _ => {
                self.counters.other_frames += 1;
                return;
            }
        };
        let Some(i) = self.axis_of(bus, node) else {
            self.counters.other_frames += 1;
            return;
        };
        if late {
            // Too late for its cycle, but the freshest measurement there
            // is: its values are kept (the next cycle uses them if its own
            // TPDOs miss the deadline), it does not count as received.
            self.counters.late_tpdos += 1;
        }
        let mut v = [0u32; 2];
        let map = if n == PdoNumber::P1 {
            &self.tpdo1
        } else {
            &self.tpdo2
        };
        if map.unpack(frame.data(), &mut v).is_err() {
            self.counters.bad_tpdos += 1;
            return;
        }
        let rx = &mut self.rx[i];
        if n == PdoNumber::P1 {
            rx.statusword = v[0] as u16;
            rx.position = v[1] as i32;
            rx.got_tpdo1 |= !late;
            if let Some(p) = &mut rx.emcy {
                p.statusword_after.get_or_insert(rx.statusword);
            }
        } else {
            rx.velocity = v[0] as i32;
            rx.got_tpdo2 |= !late;
        }
    }

    /// Read up to [`MAX_FRAMES_PER_POLL`] frames per bus.
    fn drain<B: CanBus>(&mut self, now: Instant, buses: &mut [B], late: bool) -> Option<StopCause> {
        for (b, bus) in buses.iter_mut().enumerate() {
            for _ in 0..MAX_FRAMES_PER_POLL {
                match bus.try_recv() {
                    Ok(Some((frame, at))) => {
                        // Received before this cycle's SYNC: not this cycle's.
                        let stale = self.sync_stamps.get(b).copied().flatten().is_some_and(|s| at < s);
                        self.take(now, b, &frame, late || stale);
                    }
                    Ok(None) => break,
                    Err(BusError::Full) => break,
                    Err(error) => return Some(StopCause::Bus { bus: b, error }),
                }
            }
        }
        None
    }

    fn enter_stop(&mut self, now: Instant, cause: StopCause) {
        let ss1 = matches!(self.config.stop, StopFunction::Ss1 { .. }) && cause.allows_holding();
        if self.mode == Mode::Running && ss1 {
            self.ss1_from = match self.config.mode {
                CyclicMode::Cst => self.measured,
                // The drive follows the reference: ramp down from it.
                CyclicMode::Csp | CyclicMode::Csv => JointState {
                    q: self.reference.q,
                    qd: self.reference.qd,
                },
            };
            self.mode = Mode::Holding { cause, since: now };
        } else if matches!(self.mode, Mode::Holding { .. }) && !cause.allows_holding() {
            // Holding is no longer possible: quick stop, for this cause.
            self.mode = Mode::Stopping { cause, since: now };
        } else if matches!(self.mode, Mode::Enabling | Mode::Running) {
            self.mode = Mode::Stopping { cause, since: now };
        } else if let Mode::Stopping { cause: kept, .. } = &mut self.mode
            && let StopCause::DriveFault { axis, .. } = *kept
            && let StopCause::Emcy { axis: emcy_axis, .. } = cause
            && axis == emcy_axis
        {
            // A drive sends the TPDOs of a SYNC before the EMCY of a fault
            // it found at that SYNC: the fault statusword stops first, and
            // the EMCY that follows names the cause.
            *kept = cause;
        }
    }

    /// Begin a cycle at `now`: take what is queued, send SYNC on every bus.
    ///
    /// # Real-time
    /// No allocation, lock or panic; at most 64 reads and one send per bus.
    pub fn start_cycle<B: CanBus>(&mut self, now: Instant, buses: &mut [B]) {
        if self.deadline.is_some() {
            // The previous cycle never closed.
            self.counters.overruns += 1;
        }
        if self.counters.cycles == 0 {
            // Every drive beats from its set-up on: watch from now. And be
            // watched from the first cycle, before any drive is enabled.
            for w in &mut self.watch {
                w.arm(now);
            }
            self.heartbeat.start(now);
        }
        if let Some(cause) = self.drain(now, buses, true) {
            self.enter_stop(now, cause);
        }
        for rx in &mut self.rx {
            rx.got_tpdo1 = false;
            rx.got_tpdo2 = false;
        }
        let sync = SyncRepr { counter: None }.to_frame();
        for (b, bus) in buses.iter_mut().enumerate() {
            if let Some(stamp) = self.sync_stamps.get_mut(b) {
                *stamp = bus.stamp_now();
            }
            self.send(now, b, bus, &sync);
        }
        self.deadline = Some(now + self.config.collect_window);
    }

    /// When [`poll`](Self::poll) closes the cycle at the latest (`None`
    /// outside a cycle).
    pub const fn poll_at(&self) -> Option<Instant> {
        self.deadline
    }

    /// Read TPDOs; close the cycle when every axis has reported or at the
    /// deadline, returning its report (`None`: still collecting).
    ///
    /// # Real-time
    /// No allocation, lock or panic; at most 64 reads per bus, and at the
    /// close one law evaluation and N sends.
    pub fn poll<B: CanBus>(&mut self, now: Instant, buses: &mut [B]) -> Option<CycleReport<N>> {
        let deadline = self.deadline?;
        if let Some(cause) = self.drain(now, buses, false) {
            self.enter_stop(now, cause);
        }
        let complete = self.rx.iter().all(|r| r.got_tpdo1 && r.got_tpdo2);
        if !complete && now < deadline {
            return None;
        }
        self.deadline = None;
        Some(self.close(now, buses, complete))
    }

    /// Closes the cycle: TPDO and EMCY accounting, decoding, the mode's
    /// step (safety checks, the law) and RPDO1 to every axis.
    fn close<B: CanBus>(&mut self, now: Instant, buses: &mut [B], complete: bool) -> CycleReport<N> {
        let cycle = self.counters.cycles;
        self.counters.cycles += 1;
        let (missing, mut cause) = self.account_axes();
        let (heartbeat, sends) = (self.watch_heartbeats(now), self.account_sends());
        if let Some(c) = heartbeat.or(sends) {
            cause.get_or_insert(c);
        }
        self.decode_measurement();
        match self.stop_requested {
            // rtarmd's own failure is the root of whatever the drives did
            // about it meanwhile (their heartbeat reaction, say).
            Some(c @ StopCause::Internal { .. }) if !self.is_stopping() => cause = Some(c),
            Some(c) => {
                cause.get_or_insert(c);
            }
            None => {}
        }
        if let Some(c) = cause {
            self.enter_stop(now, c);
        }
        let mut command = self.step_mode(now);
        let setpoints = self.setpoints(&mut command);
        self.send_rpdos(now, buses, &command.controlwords, &command.torque, &setpoints);
        // After the RPDOs, where the bus budget counts it.
        if core::mem::take(&mut self.beat_now) {
            self.heartbeat.start(now);
        }
        if self.heartbeat.due(now) {
            let beat = self.heartbeat.frame(NmtState::Operational);
            for (b, bus) in buses.iter_mut().enumerate() {
                self.send(now, b, bus, &beat);
            }
        }
        // A reload's drive limits, one frame at most, while the law runs.
        if self.mode == Mode::Running
            && let Some(w) = self.writer.as_mut()
        {
            match w.poll(now, buses) {
                Progress::Writing => {}
                Progress::Done => {
                    self.writer = None;
                    self.limits_written = true;
                    if let Some(h) = self.heartbeat_next.take() {
                        self.set_heartbeat(h);
                    }
                }
                Progress::Failed { axis, mux, why } => {
                    self.writer = None;
                    self.stop_for(StopCause::DriveLimits { axis, mux, why });
                }
            }
        }
        CycleReport {
            cycle,
            mode: self.mode,
            missing,
            complete,
            measured: self.measured,
            error: self.reference.q - self.measured.q,
            torque: command.torque,
            saturated: command.saturated,
            phase: self.runner.phase(),
            repetition: self.repetition.take(),
        }
    }

    /// Counts missing TPDOs and classifies pending EMCYs, axis by axis: the
    /// number of axes missing and the first stop cause.
    fn account_axes(&mut self) -> (u32, Option<StopCause>) {
        let mut missing = 0;
        let mut cause = None;
        for i in 0..N {
            if let Some(cycles) = self.account_tpdos(i) {
                missing += 1;
                if cycles > self.config.limits.missing_tpdos {
                    cause.get_or_insert(StopCause::MissingTpdos { axis: i, cycles });
                }
            }
            if let Some(c) = self.classify_pending_emcy(i) {
                cause.get_or_insert(c);
            }
        }
        (missing, cause)
    }

    /// The first drive whose heartbeat timed out, or said it was reset or
    /// left operational.
    fn watch_heartbeats(&mut self, now: Instant) -> Option<StopCause> {
        let mut cause = None;
        for (axis, (w, rx)) in self.watch.iter_mut().zip(&mut self.rx).enumerate() {
            let timeout_ms = w.timeout().total_micros() / 1000;
            let c = match (w.poll(now), rx.nmt_left.take()) {
                (Some(HeartbeatEvent::Timeout), _) => StopCause::HeartbeatLost { axis, timeout_ms },
                (_, Some(state)) => StopCause::NmtState { axis, state },
                _ => continue,
            };
            cause.get_or_insert(c);
        }
        cause
    }

    /// Counts axis `i`'s TPDOs: `None` when both came, else the cycles in a
    /// row it has missed them.
    fn account_tpdos(&mut self, i: usize) -> Option<u32> {
        let rx = &mut self.rx[i];
        if rx.got_tpdo1 && rx.got_tpdo2 {
            rx.missing_in_a_row = 0;
            rx.ever = true;
            None
        } else {
            self.counters.missing_tpdos += 1;
            rx.missing_in_a_row += 1;
            Some(rx.missing_in_a_row)
        }
    }

    /// Classifies axis `i`'s EMCY once a statusword came after it: the stop
    /// cause of a fault; a warning is counted and kept.
    fn classify_pending_emcy(&mut self, i: usize) -> Option<StopCause> {
        let rx = &mut self.rx[i];
        let p = rx.emcy?;
        let sw = p.statusword_after?;
        rx.emcy = None;
        match classify_emcy(p.code, p.error_register, sw, p.reset_after) {
            EmcyClass::Fault => Some(StopCause::Emcy {
                axis: i,
                code: p.code,
                error_register: p.error_register,
            }),
            EmcyClass::Warning => {
                self.counters.emcy_warnings += 1;
                self.last_warning = Some(EmcyWarning {
                    axis: i,
                    code: p.code,
                    error_register: p.error_register,
                    statusword: sw,
                });
                None
            }
        }
    }

    /// Joint positions and velocities from the last TPDOs (stale values are
    /// held while within the tolerance).
    fn decode_measurement(&mut self) {
        for i in 0..N {
            let (a, rx) = (&self.config.axes[i], &self.rx[i]);
            self.measured.q[i] = a.direction * a.units.counts_to_rad(rx.position);
            self.measured.qd[i] = a.direction * a.units.counts_per_s_to_rad_per_s(rx.velocity);
        }
    }

    /// This cycle's controlwords and torque for the mode, which it advances.
    fn step_mode(&mut self, now: Instant) -> CycleCommand<N> {
        match self.mode {
            Mode::Enabling => {
                let controlwords = self.enable_axes(now);
                CycleCommand {
                    controlwords,
                    torque: self.holding_torque(),
                    saturated: false,
                }
            }
            Mode::Running => self.run_law(now),
            Mode::Holding { cause, since } => self.hold_to_stop(now, cause, since),
            Mode::Stopping { cause, since } => {
                CycleCommand::without_torque(self.settle_stop(now, cause, since))
            }
            Mode::Disabling { cause, since } => {
                CycleCommand::without_torque(self.disable_voltage(now, cause, since))
            }
            Mode::Stopped { .. } => CycleCommand::without_torque([controlword::DISABLE_VOLTAGE; N]),
        }
    }

    /// Walks every axis heard from up CiA 402: running once all are enabled
    /// (holding where the arm is), stopping when one fails.
    fn enable_axes(&mut self, now: Instant) -> [u16; N] {
        let mut controlwords = [controlword::DISABLE_VOLTAGE; N];
        let mut all = true;
        let mut failed = None;
        for (i, cw_out) in controlwords.iter_mut().enumerate() {
            if !self.rx[i].ever {
                all = false;
                *cw_out = controlword::DISABLE_VOLTAGE;
                continue;
            }
            let (cw, status) = self.enablers[i].update(now, self.rx[i].statusword);
            *cw_out = cw;
            match status {
                EnableStatus::Enabled => {}
                EnableStatus::InProgress => all = false,
                EnableStatus::Failed(error) => {
                    all = false;
                    failed.get_or_insert(StopCause::EnableFailed { axis: i, error });
                }
            }
        }
        if let Some(c) = failed {
            self.enter_stop(now, c);
            return [controlword::QUICK_STOP; N];
        }
        if all {
            // Bumpless: hold where the arm is.
            self.reference = Reference::hold(self.measured.q);
            self.runner.hold_at(self.measured.q);
            self.mode = Mode::Running;
        }
        controlwords
    }

    /// The law's torque with operation enabled, or a quick stop when a drive
    /// state or a limit check fails.
    fn run_law(&mut self, now: Instant) -> CycleCommand<N> {
        if let Some(c) = self.check_running(true) {
            self.enter_stop(now, c);
            return match self.mode {
                Mode::Holding { cause, since } => self.hold_to_stop(now, cause, since),
                _ => CycleCommand::without_torque([controlword::QUICK_STOP; N]),
            };
        }
        if self.incoming.is_none()
            && self.blend.is_none()
            && let Some((mut programs, law, model, live)) = self.reprogram.take()
        {
            if self.runner.replace(&mut programs) {
                self.generation = self.generation.wrapping_add(1);
                self.reprogrammed = Some(programs);
                self.incoming = Some((law, model, live));
            } else {
                self.reprogram = Some((programs, law, model, live));
            }
        }
        let cycle = self.runner.next(&self.measured);
        self.reference = cycle.reference;
        self.repetition = cycle.repetition;
        let command = self.law_command(&cycle.feedforward);
        if self.incoming.is_none()
            && let Some(mut r) = self.relearning.take()
        {
            if self.runner.relearn(&mut r) {
                self.relearned = Some(r);
            } else {
                self.relearning = Some(r);
            }
        }
        command
    }

    /// The law's torque for the reference plus the learned input, saturated
    /// (seed 001 eq. 5: τ_k = feedback + u_k), operation enabled; in CSP
    /// and CSV the model torque instead ([`Controller::model_command`]).
    fn law_command(&mut self, feedforward: &JointVector<N>) -> CycleCommand<N> {
        if self.config.mode != CyclicMode::Cst {
            return self.model_command(feedforward);
        }
        let mut command = self
            .law
            .torque(&self.model, &self.reference, &self.measured, self.dt);
        // A reload, once the last one has taken over: the new law on the
        // same state, the difference kept.
        if self.blend.is_none() && self.take_over() {
            let fresh = self
                .law
                .torque(&self.model, &self.reference, &self.measured, self.dt);
            self.blend = Some(Blend {
                offset: command.requested - fresh.requested,
                k: 0,
            });
            command = fresh;
        }
        let mut requested = command.requested + feedforward;
        if let Some(b) = self.blend.as_mut() {
            requested += b.offset * b.fade();
            b.k += 1;
            if b.k >= RELOAD_BLEND_CYCLES {
                self.blend = None;
            }
        }
        if requested != command.requested {
            command = self.law.limits().apply(requested);
        }
        CycleCommand {
            controlwords: [controlword::ENABLE_OPERATION; N],
            torque: command.torque,
            saturated: command.any_saturated(),
        }
    }

    /// Puts a reloaded law in control, with its following-error limit, and
    /// keeps the one it replaces for [`Controller::take_replaced`]: whether
    /// there was one.
    fn take_over(&mut self) -> bool {
        let Some((mut law, model, live)) = self.incoming.take() else {
            return false;
        };
        core::mem::swap(&mut self.law, &mut law);
        self.model = model;
        self.config.limits = live.limits;
        (self.config.stop, self.config.stop_timeout) = live.stop;
        // The window of the cycles from the next one on (the daemon file's
        // is always shorter than the period).
        if live.collect_window < self.config.period {
            self.config.collect_window = live.collect_window;
        }
        if let Some(mut writer) = live.drives {
            if let Some(running) = self.writer.take() {
                writer.continue_from(running);
            }
            self.writer = Some(writer);
        }
        if live.heartbeat != self.config.heartbeat {
            // Until every drive holds the new times, either may be a
            // drive's: beat as often and wait as long as both need.
            let now = self.config.heartbeat;
            self.set_heartbeat(HeartbeatConfig {
                period: now.period.min(live.heartbeat.period),
                timeout: now.timeout.max(live.heartbeat.timeout),
                ..live.heartbeat
            });
            self.heartbeat_next = Some(live.heartbeat);
        }
        self.replaced = Some(law);
        self.reloads += 1;
        self.law_from_reload = live.reload;
        true
    }

    /// rtarmd's heartbeat period and its drives' consumer time from now
    /// on (a shorter one from each drive's next heartbeat); a new period
    /// beats at the next close (so the gap to the last beat is no longer
    /// than the old period).
    fn set_heartbeat(&mut self, h: HeartbeatConfig) {
        if h.period != self.config.heartbeat.period {
            self.heartbeat.set_period(Some(h.period));
            self.beat_now = true;
        }
        for (w, rx) in self.watch.iter_mut().zip(&mut self.rx) {
            // A shorter time counts from the drive's next heartbeat: the
            // last may be one of its old, longer period.
            rx.timeout_next = (h.timeout < w.timeout()).then_some(h.timeout);
            if rx.timeout_next.is_none() {
                w.set_timeout(h.timeout);
            }
        }
        self.config.heartbeat = h;
    }

    /// CSP and CSV: the torque offset 0x60B2 for the drive's own loops on
    /// the reference, operation enabled. A reload takes over at once: the
    /// law is not evaluated, only its limits are used.
    fn model_command(&mut self, learned: &JointVector<N>) -> CycleCommand<N> {
        self.take_over();
        let r = &self.reference;
        // Model feedforward: inverse dynamics along (q_d, q̇_d, q̈_d) (seed 000 eq. 4.1 on the reference), + u_k (seed 001 eq. 5).
        let requested = self.model.inverse_dynamics(&r.q, &r.qd, &r.qdd) + learned;
        let command = self.law.limits().apply(requested);
        CycleCommand {
            controlwords: [controlword::ENABLE_OPERATION; N],
            torque: command.torque,
            saturated: command.any_saturated(),
        }
    }

    /// CSP, CSV: this cycle's set-point per axis (target position or
    /// velocity, drive units), by the mode the cycle left the controller
    /// in: enabling, the measured position or 0; under the law (running,
    /// SS1), the reference; stopping or stopped, the last position and the
    /// last torque offset kept in `command`, or 0 velocity. CST: unused.
    fn setpoints(&mut self, command: &mut CycleCommand<N>) -> [i32; N] {
        let mode = self.config.mode;
        if mode == CyclicMode::Cst {
            return self.setpoint;
        }
        let stopping = matches!(
            self.mode,
            Mode::Stopping { .. } | Mode::Disabling { .. } | Mode::Stopped { .. }
        );
        if stopping {
            command.torque = self.offset;
        } else {
            self.offset = command.torque;
        }
        for i in 0..N {
            let a = &self.config.axes[i];
            self.setpoint[i] = match (mode, self.mode) {
                (CyclicMode::Csp, Mode::Enabling) => self.rx[i].position,
                (CyclicMode::Csp, Mode::Running | Mode::Holding { .. }) => {
                    a.units.rad_to_counts(a.direction * self.reference.q[i])
                }
                (CyclicMode::Csv, Mode::Running | Mode::Holding { .. }) => {
                    let (r, k) = (&self.reference, self.config.csv_position_gain[i]);
                    // v = q̇_d + K (q_d − q): the position loop around the drive's velocity loop.
                    let v = r.qd[i] + k * (r.q[i] - self.measured.q[i]);
                    a.units.rad_per_s_to_counts_per_s(a.direction * v)
                }
                (CyclicMode::Csp, _) => self.setpoint[i],
                _ => 0,
            };
        }
        self.setpoint
    }

    /// The torque sent while enabling, so a drive starts holding its joint
    /// at the instant it is enabled: the model's gravity at the measured q
    /// (zero until every axis has reported).
    fn holding_torque(&self) -> JointVector<N> {
        if self.rx.iter().all(|r| r.ever) {
            self.model.gravity(&self.measured.q)
        } else {
            JointVector::zeros()
        }
    }

    /// SS1: the law tracks a reference that brings the velocity at the stop
    /// to zero in `ramp` (constant deceleration) and then holds still; after
    /// `ramp + hold`, disable voltage. A drive leaving operation or the
    /// error beyond the following-error limit quick-stops at once.
    fn hold_to_stop(&mut self, now: Instant, cause: StopCause, since: Instant) -> CycleCommand<N> {
        let StopFunction::Ss1 { ramp, hold } = self.config.stop else {
            self.mode = Mode::Stopping { cause, since: now };
            return CycleCommand::without_torque([controlword::QUICK_STOP; N]);
        };
        let t_ramp = ramp.total_micros() as f64 * 1e-6;
        let t = ((now - since).total_micros() as f64 * 1e-6).min(t_ramp);
        let (q0, v0) = (self.ss1_from.q, self.ss1_from.qd);
        // q(t) = q0 + v0 (t − t²/2T), q̇ = v0 (1 − t/T), q̈ = −v0/T while t < T.
        let decelerating = t < t_ramp;
        self.reference = Reference {
            q: q0 + v0 * (t - t * t / (2.0 * t_ramp)),
            qd: v0 * (1.0 - t / t_ramp),
            qdd: if decelerating {
                -v0 / t_ramp
            } else {
                JointVector::zeros()
            },
        };
        if let Some(c) = self.check_running(false) {
            self.mode = Mode::Stopping { cause: c, since: now };
            return CycleCommand::without_torque([controlword::QUICK_STOP; N]);
        }
        if now - since >= ramp + hold {
            // Standing still: torque off (STO), the brakes take the load.
            self.mode = Mode::Disabling { cause, since: now };
            return CycleCommand::without_torque([controlword::DISABLE_VOLTAGE; N]);
        }
        self.law_command(&JointVector::zeros())
    }

    /// Quick stop until every drive has its power stage off or
    /// `stop_timeout` has passed (a drive whose quick stop option keeps it
    /// in quick stop active), then voltage disabled.
    fn settle_stop(&mut self, now: Instant, cause: StopCause, since: Instant) -> [u16; N] {
        if self.drives_disabled() {
            self.mode = Mode::Stopped { cause };
            [controlword::DISABLE_VOLTAGE; N]
        } else if now - since >= self.config.stop_timeout {
            self.mode = Mode::Disabling { cause, since: now };
            [controlword::DISABLE_VOLTAGE; N]
        } else {
            [controlword::QUICK_STOP; N]
        }
    }

    /// Disable voltage until every drive shows its power stage off, or
    /// `stop_timeout` has passed (then stopped, not verified).
    fn disable_voltage(&mut self, now: Instant, cause: StopCause, since: Instant) -> [u16; N] {
        if self.drives_disabled() || now - since >= self.config.stop_timeout {
            self.mode = Mode::Stopped { cause };
        }
        [controlword::DISABLE_VOLTAGE; N]
    }

    /// Whether the last statusword of every axis shows its power stage off:
    /// switch on disabled, not ready to switch on, or fault.
    pub fn drives_disabled(&self) -> bool {
        self.rx.iter().all(|r| {
            matches!(
                State::from_statusword(r.statusword),
                State::SwitchOnDisabled | State::Fault | State::NotReadyToSwitchOn
            )
        })
    }

    /// The CiA 402 state of every axis, from its last statusword.
    pub fn drive_states(&self) -> [State; N] {
        core::array::from_fn(|i| State::from_statusword(self.rx[i].statusword))
    }

    /// Drive states and limits while running.
    /// `joint_limits`: the position and velocity limits too (not while SS1
    /// brings a joint that crossed one to a stop).
    fn check_running(&self, joint_limits: bool) -> Option<StopCause> {
        let limits = &self.config.limits;
        for i in 0..N {
            let sw = self.rx[i].statusword;
            match State::from_statusword(sw) {
                State::OperationEnabled => {}
                State::Fault | State::FaultReactionActive => {
                    return Some(StopCause::DriveFault {
                        axis: i,
                        statusword: sw,
                    });
                }
                state => return Some(StopCause::DriveLeftOperation { axis: i, state }),
            }
            let (q, qd) = (self.measured.q[i], self.measured.qd[i]);
            let [lo, hi] = limits.position[i];
            if joint_limits && !(lo..=hi).contains(&q) {
                return Some(StopCause::PositionLimit { axis: i, q });
            }
            if joint_limits && qd.abs() > limits.velocity[i] {
                return Some(StopCause::VelocityLimit { axis: i, qd });
            }
            let e = self.reference.q[i] - q;
            if e.abs() > limits.following_error[i] {
                return Some(StopCause::FollowingError { axis: i, error: e });
            }
        }
        None
    }

    /// Send `frame` on bus `b`: a full queue is counted (the frame is
    /// lost), any other error stops every axis.
    fn send<B: CanBus>(&mut self, now: Instant, b: usize, bus: &mut B, frame: &CanFrame) {
        match bus.try_send(frame) {
            Ok(()) => {}
            Err(BusError::Full) => {
                self.counters.send_full += 1;
                self.full.get_or_insert(b);
            }
            Err(error) => self.enter_stop(now, StopCause::Bus { bus: b, error }),
        }
    }

    /// A transmit queue full (ENOBUFS) in more than [`FULL_QUEUE_CYCLES`]
    /// cycles in a row: the frames the drives need are being lost.
    fn account_sends(&mut self) -> Option<StopCause> {
        let Some(bus) = self.full.take() else {
            self.full_in_a_row = 0;
            return None;
        };
        self.full_in_a_row += 1;
        (self.full_in_a_row > FULL_QUEUE_CYCLES).then_some(StopCause::Bus {
            bus,
            error: BusError::Full,
        })
    }

    /// RPDO1 to every axis: controlword `cw`, then in CST the target
    /// torque 0x6071 (`torque`), in CSP and CSV the target position 0x607A
    /// or velocity 0x60FF (`setpoints`) and the torque offset 0x60B2
    /// (`torque`).
    fn send_rpdos<B: CanBus>(
        &mut self,
        now: Instant,
        buses: &mut [B],
        cw: &[u16; N],
        torque: &JointVector<N>,
        setpoints: &[i32; N],
    ) {
        for i in 0..N {
            let a = self.config.axes[i];
            let permille = u32::from(a.units.nm_to_permille(a.direction * torque[i]) as u16);
            let (cw, target) = (u32::from(cw[i]), setpoints[i] as u32);
            let cst = [cw, permille];
            let cyclic = [cw, target, permille];
            let values: &[u32] = match self.config.mode {
                CyclicMode::Cst => &cst,
                CyclicMode::Csp | CyclicMode::Csv => &cyclic,
            };
            let id = CobId::Rpdo(PdoNumber::P1, a.node).raw();
            let Ok(frame) = self.rpdo.to_frame(id, values) else {
                continue;
            };
            if let Some(bus) = buses.get_mut(a.bus) {
                self.send(now, a.bus, bus, &frame);
            }
        }
    }
}
