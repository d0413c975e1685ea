//! The process-data layout the daemon maps on every drive (CiA 402, in the
//! arm's [`CyclicMode`]), and the SDO writes that set it up.
//!
//! * RPDO1 (0x200 + node), by mode:
//!   - CST: controlword 0x6040 (u16) + target torque 0x6071 (i16, ‰ of
//!     rated torque 0x6076), 4 bytes;
//!   - CSP: controlword + target position 0x607A (i32, counts) + torque
//!     offset 0x60B2 (i16, ‰), 8 bytes;
//!   - CSV: controlword + target velocity 0x60FF (i32, counts/s) + torque
//!     offset 0x60B2 (i16, ‰), 8 bytes;
//! * TPDO1 (0x180 + node): statusword 0x6041 (u16) + position actual 0x6064
//!   (i32, counts), 6 bytes;
//! * TPDO2 (0x280 + node): velocity actual 0x606C (i32, counts/s), 4 bytes.
//!
//! All of transmission type 1: RPDO data act at the next SYNC, TPDOs go out
//! on every SYNC. RPDO2-4 and TPDO3-4 are disabled, so a drive's factory
//! mapping cannot load the bus. The ten TPDO bytes do not fit one frame
//! (statusword + position + velocity), hence two TPDOs.

use rtarm_canopen::ds402::{ModeOfOperation, controlword, index};
use rtarm_canopen::pdo::MappingEntry;
use rtarm_canopen::remap::{self, Direction, PdoRemap};
use rtarm_canopen::sdo::{Mux, Value};
use rtarm_canopen::units::AxisUnits;
use rtarm_canopen::wire::cob_id::{CobId, NodeId, PdoNumber};

/// RPDO1 entries in CST.
pub const RPDO1_CST: [MappingEntry; 2] = [
    MappingEntry::new(index::CONTROLWORD, 0, 16),
    MappingEntry::new(index::TARGET_TORQUE, 0, 16),
];
/// RPDO1 entries in CSP.
pub const RPDO1_CSP: [MappingEntry; 3] = [
    MappingEntry::new(index::CONTROLWORD, 0, 16),
    MappingEntry::new(index::TARGET_POSITION, 0, 32),
    MappingEntry::new(index::TORQUE_OFFSET, 0, 16),
];
/// RPDO1 entries in CSV.
pub const RPDO1_CSV: [MappingEntry; 3] = [
    MappingEntry::new(index::CONTROLWORD, 0, 16),
    MappingEntry::new(index::TARGET_VELOCITY, 0, 32),
    MappingEntry::new(index::TORQUE_OFFSET, 0, 16),
];
/// TPDO1 entries.
pub const TPDO1: [MappingEntry; 2] = [
    MappingEntry::new(index::STATUSWORD, 0, 16),
    MappingEntry::new(index::POSITION_ACTUAL, 0, 32),
];
/// TPDO2 entries.
pub const TPDO2: [MappingEntry; 1] = [MappingEntry::new(index::VELOCITY_ACTUAL, 0, 32)];

/// The CiA 402 cyclic synchronous mode every drive of the arm runs in
/// (`[drives] mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum CyclicMode {
    /// Cyclic synchronous torque (0x6060 = 10): rtarmd's law closes every
    /// loop and sends its torque.
    #[default]
    Cst,
    /// Cyclic synchronous position (8): the drive closes its own loops on
    /// rtarmd's reference position, with the model torque as feedforward.
    Csp,
    /// Cyclic synchronous velocity (9): the drive closes its own velocity
    /// loop on rtarmd's reference velocity, with the model torque as
    /// feedforward.
    Csv,
}

impl CyclicMode {
    /// Every mode, in the order of [`CyclicMode::name`]'s list.
    pub const ALL: [CyclicMode; 3] = [CyclicMode::Cst, CyclicMode::Csp, CyclicMode::Csv];

    /// The daemon file's name: `cst`, `csp`, `csv`.
    pub const fn name(self) -> &'static str {
        match self {
            CyclicMode::Cst => "cst",
            CyclicMode::Csp => "csp",
            CyclicMode::Csv => "csv",
        }
    }

    /// The mode of a daemon file's name.
    pub fn from_name(name: &str) -> Option<CyclicMode> {
        CyclicMode::ALL.into_iter().find(|m| m.name() == name)
    }

    /// CiA 402's name of the mode.
    pub const fn long_name(self) -> &'static str {
        match self {
            CyclicMode::Cst => "cyclic synchronous torque",
            CyclicMode::Csp => "cyclic synchronous position",
            CyclicMode::Csv => "cyclic synchronous velocity",
        }
    }

    /// Modes of operation 0x6060 (CiA 402: 10 CST, 8 CSP, 9 CSV).
    pub fn modes_of_operation(self) -> i8 {
        i8::from(match self {
            CyclicMode::Cst => ModeOfOperation::CyclicSynchronousTorque,
            CyclicMode::Csp => ModeOfOperation::CyclicSynchronousPosition,
            CyclicMode::Csv => ModeOfOperation::CyclicSynchronousVelocity,
        })
    }

    /// Its bit in supported drive modes 0x6502 (CiA 402: CSP 7, CSV 8, CST 9).
    pub const fn supported_bit(self) -> u8 {
        match self {
            CyclicMode::Csp => 7,
            CyclicMode::Csv => 8,
            CyclicMode::Cst => 9,
        }
    }

    /// Whether supported drive modes 0x6502 = `modes` has the mode.
    pub const fn is_supported_by(self, modes: u32) -> bool {
        modes & (1 << self.supported_bit()) != 0
    }

    /// RPDO1's entries in this mode.
    pub const fn rpdo1(self) -> &'static [MappingEntry] {
        match self {
            CyclicMode::Cst => &RPDO1_CST,
            CyclicMode::Csp => &RPDO1_CSP,
            CyclicMode::Csv => &RPDO1_CSV,
        }
    }

    /// Data bytes of the frames one axis costs per cycle: RPDO1, TPDO1,
    /// TPDO2.
    pub const fn axis_frame_bytes(self) -> [u32; 3] {
        [
            mapping_bytes(self.rpdo1()),
            mapping_bytes(&TPDO1),
            mapping_bytes(&TPDO2),
        ]
    }

    /// Who closes which loop, and what RPDO1 carries, in words.
    pub const fn role(self) -> &'static str {
        match self {
            CyclicMode::Cst => "rtarmd's law closes every loop; RPDO1 controlword + target torque 0x6071",
            CyclicMode::Csp => {
                "each drive closes its position loop on q_d; RPDO1 controlword + target position 0x607A \
                 + torque offset 0x60B2 (the model torque along the reference)"
            }
            CyclicMode::Csv => {
                "each drive closes its velocity loop on q̇_d + K (q_d − q), rtarmd the position loop (K = \
                 K_p / K_d); RPDO1 controlword + target velocity 0x60FF + torque offset 0x60B2 (the model \
                 torque along the reference)"
            }
        }
    }
}

impl core::fmt::Display for CyclicMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let short = match self {
            CyclicMode::Cst => "CST",
            CyclicMode::Csp => "CSP",
            CyclicMode::Csv => "CSV",
        };
        write!(
            f,
            "{short} ({}, 0x6060 = {})",
            self.long_name(),
            self.modes_of_operation()
        )
    }
}

/// Data bytes of a PDO with `entries`.
const fn mapping_bytes(entries: &[MappingEntry]) -> u32 {
    let mut bits = 0;
    let mut i = 0;
    while i < entries.len() {
        bits += entries[i].bits() as u32;
        i += 1;
    }
    bits / 8
}

/// The identifiers rtarmd takes from `node`: TPDO1, TPDO2, EMCY, its
/// heartbeat and its SDO responses (the kernel filter of each bus: no other
/// frame reaches the cycle).
pub fn received_ids(node: NodeId) -> [u16; 5] {
    [
        CobId::Tpdo(PdoNumber::P1, node).raw(),
        CobId::Tpdo(PdoNumber::P2, node).raw(),
        CobId::Emcy(node).raw(),
        CobId::Heartbeat(node).raw(),
        CobId::SdoTx(node).raw(),
    ]
}

/// Max torque 0x6072 (‰ of the rated motor torque `rated_mnm`) for a
/// joint torque limit `limit` (N·m) behind a gear of `gear` (|G|): rounded
/// down, so the drive never allows more than the limit; at least 1 ‰.
pub fn max_torque_permille(limit: f64, gear: f64, rated_mnm: u32) -> u16 {
    let motor_nm = limit / gear.abs();
    let permille = motor_nm * 1.0e6 / f64::from(rated_mnm.max(1));
    if permille.is_nan() {
        return 1;
    }
    permille.floor().clamp(1.0, f64::from(u16::MAX)) as u16
}

/// How every drive watches rtarmd and what it does without it, written at
/// bring-up: the SYNC period it can expect (communication cycle period
/// 0x1006), heartbeat producer 0x1017, consumer 0x1016 of rtarmd's
/// heartbeat, abort connection option 0x6007, quick stop option 0x605A.
/// Times are the drives' (wall clock): with a time scale, scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Supervision {
    /// 0x1006: the control period (µs), the time the drives (and a
    /// simulated plant) take between SYNCs.
    pub cycle_period_us: u32,
    /// rtarmd's node id (its heartbeat is 0x700 + this).
    pub master: NodeId,
    /// Heartbeat period of rtarmd and of every drive (ms).
    pub heartbeat_ms: u16,
    /// Silence after which either side stops (ms).
    pub timeout_ms: u16,
    /// 0x6007: 1 fault, 2 disable voltage, 3 quick stop.
    pub abort_connection: i16,
    /// 0x605A.
    pub quick_stop_option: i16,
}

/// The joint limits a drive enforces itself (a second line behind
/// rtarmd's checks, and the only one when rtarmd is gone): the software
/// position limit 0x607D and the max motor speed 0x6080, in the drive's
/// units, a [`DRIVE_LIMIT_MARGIN`] beyond rtarmd's own so that rtarmd's stop
/// comes first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriveLimits {
    /// 0x607D sub 1 and 2 (counts).
    pub position_counts: [i32; 2],
    /// 0x6080 (counts/s, the units of 0x606C).
    pub speed_counts_per_s: u32,
}

/// How far beyond rtarmd's limits a drive's own lie: this part of the
/// joint range on either side, and of the velocity limit.
pub const DRIVE_LIMIT_MARGIN: f64 = 0.05;

impl DriveLimits {
    /// For a joint range `position` (rad or m) and velocity limit
    /// `velocity`, with `units` (counts ↔ rad) and the motor `direction`
    /// (q = direction · counts · scale).
    pub fn new(position: [f64; 2], velocity: f64, units: &AxisUnits, direction: f64) -> DriveLimits {
        let margin = DRIVE_LIMIT_MARGIN * (position[1] - position[0]);
        let [a, b] = [position[0] - margin, position[1] + margin].map(|q| units.rad_to_counts(direction * q));
        let speed = units.rad_per_s_to_counts_per_s(velocity * (1.0 + DRIVE_LIMIT_MARGIN));
        DriveLimits {
            position_counts: [a.min(b), a.max(b)],
            speed_counts_per_s: speed.unsigned_abs(),
        }
    }
}

/// Write `k` (0..3) of a drive's own limits: 0x607D sub 1 and 2, then
/// 0x6080; `None` past the end. At bring-up ([`setup_step`]) and when a
/// reload changes them ([`crate::limits::LimitWriter`]).
pub fn limit_write(k: usize, limits: &DriveLimits) -> Option<(Mux, Value)> {
    match k {
        0 => Some((
            Mux::new(index::SOFTWARE_POSITION_LIMIT, 1),
            Value::i32(limits.position_counts[0]),
        )),
        1 => Some((
            Mux::new(index::SOFTWARE_POSITION_LIMIT, 2),
            Value::i32(limits.position_counts[1]),
        )),
        2 => Some((
            Mux::new(index::MAX_MOTOR_SPEED, 0),
            Value::u32(limits.speed_counts_per_s),
        )),
        _ => None,
    }
}

/// Write `k` (0..4) of how a drive watches rtarmd: quick stop option
/// 0x605A, abort connection option 0x6007, heartbeat producer 0x1017, then
/// consumer 0x1016 sub 1 of rtarmd's heartbeat; `None` past the end. At
/// bring-up ([`setup_step`]) and when a reload changes them
/// ([`crate::limits::LimitWriter`]).
pub fn supervision_write(k: usize, watch: &Supervision) -> Option<(Mux, Value)> {
    match k {
        0 => Some((
            Mux::new(index::QUICK_STOP_OPTION, 0),
            Value::i16(watch.quick_stop_option),
        )),
        1 => Some((
            Mux::new(index::ABORT_CONNECTION_OPTION, 0),
            Value::i16(watch.abort_connection),
        )),
        2 => Some((Mux::new(0x1017, 0), Value::u16(watch.heartbeat_ms))),
        // Consumer heartbeat time: node id << 16 | time (CiA 301).
        3 => Some((
            Mux::new(0x1016, 1),
            Value::u32(u32::from(watch.master.raw()) << 16 | u32::from(watch.timeout_ms)),
        )),
        _ => None,
    }
}

/// One SDO transfer of the set-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Write a value.
    Write(Mux, Value),
    /// Read supported drive modes 0x6502 and check the arm's mode.
    CheckModes,
    /// Read rated torque 0x6076 (mN·m) for the units.
    ReadRatedTorque,
    /// Write max torque 0x6072 (‰ of the rated torque just read): the
    /// axis's torque limit, enforced by the drive itself.
    WriteMaxTorque,
}

impl Step {
    /// The object the step touches.
    pub const fn mux(&self) -> Mux {
        match self {
            Step::Write(mux, _) => *mux,
            Step::CheckModes => Mux::new(index::SUPPORTED_DRIVE_MODES, 0),
            Step::ReadRatedTorque => Mux::new(index::RATED_TORQUE, 0),
            Step::WriteMaxTorque => Mux::new(index::MAX_TORQUE, 0),
        }
    }
}

/// Number of set-up steps per axis in `mode` (one per RPDO1 entry more
/// than 37).
pub const fn setup_steps(mode: CyclicMode) -> usize {
    37 + mode.rpdo1().len()
}

/// Step `k` (0-based) of the set-up of `node` in `mode`, `None` past the
/// end: the power stage off, the checks, the drive's torque limit, the
/// three PDO remappings in CiA 301 order ([`PdoRemap`]), the other PDOs
/// off, the mode with a zero set-point (CST: target torque; CSP: torque
/// offset, the target position comes with the first RPDO; CSV: target
/// velocity), the drive's own [`DriveLimits`], then the [`Supervision`]
/// (last, so a drive watches rtarmd only once it is set up).
///
/// # Real-time
/// Constant time, no allocation (a table, not run in the cycle anyway).
pub fn setup_step(
    k: usize,
    node: NodeId,
    mode: CyclicMode,
    limits: &DriveLimits,
    watch: &Supervision,
) -> Option<Step> {
    let write = |(mux, value): (Mux, Value)| Step::Write(mux, value);
    let head = [
        // Power stage off first: a drive left enabled by an earlier run
        // must not keep its last torque while we remap.
        Step::Write(
            Mux::new(index::CONTROLWORD, 0),
            Value::u16(controlword::DISABLE_VOLTAGE),
        ),
        Step::CheckModes,
        Step::ReadRatedTorque,
        Step::WriteMaxTorque,
    ];
    if let Some(step) = head.get(k) {
        return Some(*step);
    }
    let mut k = k - head.len();
    let remaps = [
        PdoRemap::new(Direction::Receive, PdoNumber::P1, node, mode.rpdo1()),
        PdoRemap::new(Direction::Transmit, PdoNumber::P1, node, &TPDO1),
        PdoRemap::new(Direction::Transmit, PdoNumber::P2, node, &TPDO2),
    ];
    for remap in &remaps {
        if k < remap.len() {
            return remap.write(k).map(write);
        }
        k -= remap.len();
    }
    let off = [
        (Direction::Receive, PdoNumber::P2),
        (Direction::Receive, PdoNumber::P3),
        (Direction::Receive, PdoNumber::P4),
        (Direction::Transmit, PdoNumber::P3),
        (Direction::Transmit, PdoNumber::P4),
    ];
    if let Some((direction, number)) = off.get(k) {
        return Some(write(remap::disable(*direction, *number, node)));
    }
    match k - off.len() {
        0 => Some(write((
            Mux::new(index::MODES_OF_OPERATION, 0),
            Value::i8(mode.modes_of_operation()),
        ))),
        1 => Some(write(match mode {
            CyclicMode::Cst => (Mux::new(index::TARGET_TORQUE, 0), Value::i16(0)),
            CyclicMode::Csp => (Mux::new(index::TORQUE_OFFSET, 0), Value::i16(0)),
            CyclicMode::Csv => (Mux::new(index::TARGET_VELOCITY, 0), Value::i32(0)),
        })),
        k @ 2..=4 => limit_write(k - 2, limits).map(write),
        5 => Some(write((Mux::new(0x1006, 0), Value::u32(watch.cycle_period_us)))),
        k => supervision_write(k - 6, watch).map(write),
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn setup_table_is_dense_and_ends() {
        let node = NodeId::new(5).unwrap();
        let watch = Supervision {
            cycle_period_us: 1000,
            master: NodeId::new(127).unwrap(),
            heartbeat_ms: 20,
            timeout_ms: 60,
            abort_connection: 3,
            quick_stop_option: 2,
        };
        let units = AxisUnits::new(4096.0, 10.0, 1.0).unwrap();
        // Range [-1, 1] rad widened by 0.1 rad each side; 2 rad/s by 5 %;
        // a reversed motor swaps the ends.
        let limits = DriveLimits::new([-1.0, 1.0], 2.0, &units, -1.0);
        let count = |q: f64| units.rad_to_counts(q);
        assert_eq!(limits.position_counts, [count(-1.1), count(1.1)]);
        assert_eq!(
            limits.speed_counts_per_s as i32,
            units.rad_per_s_to_counts_per_s(2.1)
        );
        for mode in CyclicMode::ALL {
            let setup_step = |k| setup_step(k, node, mode, &limits, &watch);
            let steps = setup_steps(mode);
            for k in 0..steps {
                assert!(setup_step(k).is_some(), "{mode}: step {k}");
            }
            assert_eq!(setup_step(steps), None, "{mode}");
            // The drive watches node 127 for 60 ms, last.
            assert_eq!(
                setup_step(steps - 1),
                Some(Step::Write(Mux::new(0x1016, 1), Value::u32(0x007F_003C)))
            );
            // RPDO1 starts with the controlword and is enabled on 0x205
            // after its entries; the mode comes after the PDOs.
            let entries = mode.rpdo1().len();
            assert_eq!(
                setup_step(6),
                Some(Step::Write(Mux::new(0x1600, 1), Value::u32(0x6040_0010)))
            );
            assert_eq!(
                setup_step(8 + entries),
                Some(Step::Write(Mux::new(0x1400, 1), Value::u32(0x205)))
            );
            assert_eq!(
                setup_step(27 + entries),
                Some(Step::Write(
                    Mux::new(0x6060, 0),
                    Value::i8(mode.modes_of_operation())
                ))
            );
            // Every RPDO1 fits one classic CAN frame.
            let [rpdo, tpdo1, tpdo2] = mode.axis_frame_bytes();
            assert!(rpdo <= 8, "{mode}: {rpdo} bytes");
            assert_eq!((tpdo1, tpdo2), (6, 4));
        }
        let cst = |k| setup_step(k, node, CyclicMode::Cst, &limits, &watch);
        assert_eq!(cst(23), Some(Step::Write(Mux::new(0x1801, 1), Value::u32(0x285))));
        // CSP: target position (i32) and torque offset (i16) after the
        // controlword, 8 bytes; CSV the target velocity in its place.
        let csp = |k| setup_step(k, node, CyclicMode::Csp, &limits, &watch);
        assert_eq!(
            csp(7),
            Some(Step::Write(Mux::new(0x1600, 2), Value::u32(0x607A_0020)))
        );
        assert_eq!(
            csp(8),
            Some(Step::Write(Mux::new(0x1600, 3), Value::u32(0x60B2_0010)))
        );
        let csv = |k| setup_step(k, node, CyclicMode::Csv, &limits, &watch);
        assert_eq!(
            csv(7),
            Some(Step::Write(Mux::new(0x1600, 2), Value::u32(0x60FF_0020)))
        );
        assert_eq!(CyclicMode::ALL.map(|m| m.axis_frame_bytes()[0]), [4, 8, 8]);
        assert_eq!(CyclicMode::ALL.map(|m| m.modes_of_operation()), [10, 8, 9]);
        assert_eq!(CyclicMode::ALL.map(|m| m.is_supported_by(0x380)), [true; 3]);
        assert!(!CyclicMode::Csp.is_supported_by(0x300));
        assert_eq!(CyclicMode::from_name("csv"), Some(CyclicMode::Csv));
        assert_eq!(CyclicMode::from_name("CSV"), None);
        assert_eq!(received_ids(node), [0x185, 0x285, 0x085, 0x705, 0x585]);
    }
}
