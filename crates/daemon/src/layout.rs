//! The process-data layout the daemon maps on every drive (CST, CiA 402),
//! and the SDO writes that set it up.
//!
//! * RPDO1 (0x200 + node): controlword 0x6040 (u16) + target torque 0x6071
//!   (i16, ‰ of rated torque 0x6076), 4 bytes;
//! * TPDO1 (0x180 + node): statusword 0x6041 (u16) + position actual 0x6064
//!   (i32, counts), 6 bytes;
//! * TPDO2 (0x280 + node): velocity actual 0x606C (i32, counts/s), 4 bytes.
//!
//! All of transmission type 1: RPDO data act at the next SYNC, TPDOs go out
//! on every SYNC. RPDO2-4 and TPDO3-4 are disabled, so a drive's factory
//! mapping cannot load the bus. The ten TPDO bytes do not fit one frame
//! (statusword + position + velocity), hence two TPDOs.

use rtarm_canopen::ds402::{controlword, index};
use rtarm_canopen::pdo::MappingEntry;
use rtarm_canopen::remap::{self, Direction, PdoRemap};
use rtarm_canopen::sdo::{Mux, Value};
use rtarm_canopen::units::AxisUnits;
use rtarm_canopen::wire::cob_id::{CobId, NodeId, PdoNumber};

/// RPDO1 entries.
pub const RPDO1: [MappingEntry; 2] = [
    MappingEntry::new(index::CONTROLWORD, 0, 16),
    MappingEntry::new(index::TARGET_TORQUE, 0, 16),
];
/// TPDO1 entries.
pub const TPDO1: [MappingEntry; 2] = [
    MappingEntry::new(index::STATUSWORD, 0, 16),
    MappingEntry::new(index::POSITION_ACTUAL, 0, 32),
];
/// TPDO2 entries.
pub const TPDO2: [MappingEntry; 1] = [MappingEntry::new(index::VELOCITY_ACTUAL, 0, 32)];

/// Data bytes of the frames one axis costs per cycle: RPDO1, TPDO1, TPDO2.
pub const AXIS_FRAME_BYTES: [u32; 3] = [4, 6, 4];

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

/// Modes of operation 0x6060 value for cyclic synchronous torque.
pub const MODE_CST: i8 = 10;
/// Supported drive modes 0x6502 bit of CST.
pub const SUPPORTS_CST: u32 = 1 << 9;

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

/// One SDO transfer of the set-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Write a value.
    Write(Mux, Value),
    /// Read supported drive modes 0x6502 and check CST.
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

/// Number of set-up steps per axis.
pub const SETUP_STEPS: usize = 39;

/// Step `k` (0-based) of the set-up of `node`, `None` past the end: the
/// power stage off, the checks, the drive's torque limit, the three PDO
/// remappings in CiA 301 order
/// ([`PdoRemap`]), the other PDOs off, CST with zero torque, the drive's
/// own [`DriveLimits`], then the [`Supervision`] (last, so a drive watches
/// rtarmd only once it is set up).
///
/// # Real-time
/// Constant time, no allocation (a table, not run in the cycle anyway).
pub fn setup_step(k: usize, node: NodeId, limits: &DriveLimits, watch: &Supervision) -> Option<Step> {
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
        PdoRemap::new(Direction::Receive, PdoNumber::P1, node, &RPDO1),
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
            Value::i8(MODE_CST),
        ))),
        1 => Some(write((Mux::new(index::TARGET_TORQUE, 0), Value::i16(0)))),
        2 => Some(write((
            Mux::new(index::SOFTWARE_POSITION_LIMIT, 1),
            Value::i32(limits.position_counts[0]),
        ))),
        3 => Some(write((
            Mux::new(index::SOFTWARE_POSITION_LIMIT, 2),
            Value::i32(limits.position_counts[1]),
        ))),
        4 => Some(write((
            Mux::new(index::MAX_MOTOR_SPEED, 0),
            Value::u32(limits.speed_counts_per_s),
        ))),
        5 => Some(write((Mux::new(0x1006, 0), Value::u32(watch.cycle_period_us)))),
        6 => Some(write((
            Mux::new(index::QUICK_STOP_OPTION, 0),
            Value::i16(watch.quick_stop_option),
        ))),
        7 => Some(write((
            Mux::new(index::ABORT_CONNECTION_OPTION, 0),
            Value::i16(watch.abort_connection),
        ))),
        8 => Some(write((Mux::new(0x1017, 0), Value::u16(watch.heartbeat_ms)))),
        // Consumer heartbeat time: node id << 16 | time (CiA 301).
        9 => Some(write((
            Mux::new(0x1016, 1),
            Value::u32(u32::from(watch.master.raw()) << 16 | u32::from(watch.timeout_ms)),
        ))),
        _ => None,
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
        let setup_step = |k| setup_step(k, node, &limits, &watch);
        for k in 0..SETUP_STEPS {
            assert!(setup_step(k).is_some(), "step {k}");
        }
        assert_eq!(setup_step(SETUP_STEPS), None);
        // The drive watches node 127 for 60 ms, last.
        assert_eq!(
            setup_step(SETUP_STEPS - 1),
            Some(Step::Write(Mux::new(0x1016, 1), Value::u32(0x007F_003C)))
        );
        // RPDO1 is enabled on 0x205 with the CST entries.
        assert_eq!(
            setup_step(10),
            Some(Step::Write(Mux::new(0x1400, 1), Value::u32(0x205)))
        );
        assert_eq!(
            setup_step(6),
            Some(Step::Write(Mux::new(0x1600, 1), Value::u32(0x6040_0010)))
        );
        assert_eq!(
            setup_step(23),
            Some(Step::Write(Mux::new(0x1801, 1), Value::u32(0x285)))
        );
        assert_eq!(received_ids(node), [0x185, 0x285, 0x085, 0x705, 0x585]);
        let bytes: u32 = TPDO1.iter().chain(&TPDO2).map(|e| u32::from(e.bits()) / 8).sum();
        assert_eq!(bytes, AXIS_FRAME_BYTES[1] + AXIS_FRAME_BYTES[2]);
    }
}
