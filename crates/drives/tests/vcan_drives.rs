//! rtarm-sim on a real vcan0: each test spawns the binary and plays the
//! master over SocketCAN. Needs vcan0 (`RTARM_VCAN` overrides); scripts/test
//! builds this with `--all-features` and runs it in a guest that has vcan
//! (`scripts/vcan-vm`). Never skipped: without vcan every test fails.
//!
//! Guest timing is emulated, so the tests assert counts and orderings, not
//! latency: the simulator steps its plant once per SYNC, and the master here
//! sends the next SYNC only once it has what it waits for. Tests share the
//! interface and run one at a time.

use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::ds402::{EnableStatus, Enabler, SW_INTERNAL_LIMIT, SW_WARNING, State, index};
use rtarm_canopen::node::DEVICE_TYPE;
use rtarm_canopen::pdo::{MappingEntry, PdoMapping};
use rtarm_canopen::remap::{Direction, PdoRemap};
use rtarm_canopen::sdo::{AbortCode, Client, Completion, Mux, SdoError, Value};
use rtarm_canopen::socketcan::SocketCanBus;
use rtarm_canopen::time::{Duration as CoDuration, Instant};
use rtarm_canopen::units::AxisUnits;
use rtarm_canopen::wire::cob_id::{NodeId, PdoNumber};
use rtarm_canopen::wire::nmt::{NmtCommand, NmtRepr};
use rtarm_core::control::State as JointState;
use rtarm_core::dynamics::Dynamics;
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;
use rtarm_plant::{Friction, Plant, PlantConfig, Sensor};
use rtarm_tests::process::{Proc, one_at_a_time, vcan_iface};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

/// Nominal SYNC period of these tests (ms).
const PERIOD_MS: f64 = 10.0;
/// Encoder resolution passed to the simulator.
const COUNTS_PER_REV: f64 = 131_072.0;
/// Longest wait for any one expected frame (generous: emulated guest).
const PATIENCE: Duration = Duration::from_secs(5);

fn iface() -> String {
    vcan_iface()
}

fn workspace() -> PathBuf {
    rtarm_tests::workspace_dir()
}

fn palletizer_path() -> PathBuf {
    workspace().join("config/arms/palletizer.toml")
}

fn now() -> Instant {
    static START: OnceLock<std::time::Instant> = OnceLock::new();
    let start = *START.get_or_init(std::time::Instant::now);
    Instant::from_micros(start.elapsed().as_micros() as u64)
}

fn node(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}

/// The simulator process (its output collected, killed when dropped).
struct Sim(Proc);

impl Sim {
    fn spawn(args: &[&str]) -> Sim {
        let iface = iface();
        let mut all = vec!["--iface", iface.as_str()];
        all.extend_from_slice(args);
        let bin = Path::new(env!("CARGO_BIN_EXE_rtarm-sim"));
        Sim(Proc::spawn("rtarm-sim", bin, &all, Duration::from_secs(20)))
    }

    fn lines(&self) -> Vec<String> {
        self.0.lines()
    }

    /// SIGTERM, wait for a clean exit; returns everything it printed.
    fn terminate(self) -> Vec<String> {
        let mut p = self.0;
        p.signal("-TERM");
        let (exit, lines) = p.exit();
        assert!(
            exit.success(),
            "rtarm-sim exit {exit:?}; output:\n{}",
            lines.join("\n")
        );
        assert!(
            lines
                .last()
                .is_some_and(|l| l.starts_with("rtarm-sim: stopped after")),
            "summary line last:\n{}",
            lines.join("\n")
        );
        lines
    }
}

/// A number from the summary line, e.g. `summary(&lines, "dropped")`.
fn summary(lines: &[String], key: &str) -> u64 {
    let last = lines.last().unwrap();
    let at = last
        .find(&format!("{key} "))
        .unwrap_or_else(|| panic!("{key} in {last}"));
    last[at + key.len() + 1..]
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// The test's master: one socket, an inbox of frames not yet looked at.
struct Master {
    bus: SocketCanBus,
    inbox: VecDeque<CanFrame>,
}

impl Master {
    /// Open before spawning the simulator, so that no boot-up is missed.
    fn open() -> Master {
        let name = iface();
        let mut bus = SocketCanBus::open(&name, &[]).unwrap_or_else(|e| {
            panic!(
                "open {name}: {e}; these tests need vcan: run them through scripts/test or scripts/vcan-vm"
            )
        });
        bus.set_wait(Some(Duration::from_millis(2))).unwrap();
        Master {
            bus,
            inbox: VecDeque::new(),
        }
    }

    fn send(&mut self, f: &CanFrame) {
        self.bus.try_send(f).unwrap();
    }

    fn sync(&mut self) {
        self.send(&CanFrame::new(0x080, &[]).unwrap());
    }

    fn nmt(&mut self, command: NmtCommand, node: u8) {
        self.send(&NmtRepr { command, node }.to_frame());
    }

    fn socket_frame(&mut self) -> Option<CanFrame> {
        self.bus.try_recv().unwrap().map(|(f, _)| f)
    }

    /// The next frame (inbox first), waiting up to `limit`.
    fn next(&mut self, limit: Duration) -> Option<CanFrame> {
        if let Some(f) = self.inbox.pop_front() {
            return Some(f);
        }
        let t0 = std::time::Instant::now();
        while t0.elapsed() < limit {
            if let Some(f) = self.socket_frame() {
                return Some(f);
            }
        }
        None
    }

    /// Frames up to and including the first one `done` accepts.
    fn until(&mut self, what: &str, mut done: impl FnMut(&CanFrame) -> bool) -> Vec<CanFrame> {
        let mut seen = Vec::new();
        let t0 = std::time::Instant::now();
        loop {
            let left = PATIENCE.saturating_sub(t0.elapsed());
            match self.next(left) {
                Some(f) => {
                    let stop = done(&f);
                    seen.push(f);
                    if stop {
                        return seen;
                    }
                }
                None => panic!("waiting for {what}: not within {PATIENCE:?}; got {seen:?}"),
            }
        }
    }

    /// Everything that arrives within `d`.
    fn collect_for(&mut self, d: Duration) -> Vec<CanFrame> {
        let mut seen: Vec<CanFrame> = self.inbox.drain(..).collect();
        let t0 = std::time::Instant::now();
        while t0.elapsed() < d {
            if let Some(f) = self.socket_frame() {
                seen.push(f);
            }
        }
        seen
    }

    fn boot_ups(&mut self, sim: &Sim, nodes: &[u8]) {
        let mut missing: Vec<u16> = nodes.iter().map(|n| 0x700 + u16::from(*n)).collect();
        let t0 = std::time::Instant::now();
        while !missing.is_empty() {
            match self.next(Duration::from_millis(100)) {
                Some(f) if f.data() == [0x00] => missing.retain(|id| *id != f.id()),
                _ => {}
            }
            assert!(
                t0.elapsed() < PATIENCE * 2,
                "no boot-up from {missing:03X?}; rtarm-sim said:\n{}",
                sim.lines().join("\n")
            );
        }
    }

    /// One expedited SDO transfer; other frames go to the inbox.
    fn transfer(&mut self, n: u8, start: impl FnOnce(&mut Client, Instant)) -> Result<Completion, SdoError> {
        self.transfer_within(n, PATIENCE, start)
    }

    fn transfer_within(
        &mut self,
        n: u8,
        timeout: Duration,
        start: impl FnOnce(&mut Client, Instant),
    ) -> Result<Completion, SdoError> {
        let mut client = Client::new(node(n), CoDuration::from_millis(timeout.as_millis() as u64));
        start(&mut client, now());
        let mut other = Vec::new();
        let result = loop {
            client.poll(now(), &mut self.bus).unwrap();
            if let Some(r) = client.take_result() {
                break r;
            }
            if let Some(f) = self.socket_frame()
                && !client.receive(&f)
            {
                other.push(f);
            }
        };
        self.inbox.extend(other);
        result
    }

    fn read(&mut self, n: u8, index: u16, sub: u8) -> Result<Value, SdoError> {
        match self.transfer(n, |c, t| c.upload(t, Mux::new(index, sub)).unwrap())? {
            Completion::Uploaded(v) => Ok(v),
            other => panic!("upload of {index:#06x} completed as {other:?}"),
        }
    }

    fn write(&mut self, n: u8, index: u16, sub: u8, value: Value) -> Result<(), SdoError> {
        match self.transfer(n, |c, t| c.download(t, Mux::new(index, sub), value).unwrap())? {
            Completion::Downloaded => Ok(()),
            other => panic!("download to {index:#06x} completed as {other:?}"),
        }
    }

    fn must_write(&mut self, n: u8, index: u16, sub: u8, value: Value) {
        self.write(n, index, sub, value)
            .unwrap_or_else(|e| panic!("node {n}: write {index:#06x}:{sub}: {e}"));
    }

    /// Map PDO `comm` (0x1400.. / 0x1800..) with `entries` by SDO, the
    /// CiA 301 way: disable, clear, entries, count, enable.
    /// Apply `remap` by SDO; the mapping it sets.
    fn map(&mut self, remap: PdoRemap<'_>) -> PdoMapping {
        let n = remap.node.raw();
        for (mux, value) in remap.writes() {
            self.must_write(n, mux.index, mux.sub, value);
        }
        PdoMapping::new(remap.entries).unwrap()
    }

    /// Send SYNC, then return each node's frame with id `tpdo(node)`
    /// (in `nodes` order); other frames stay in the inbox.
    fn sync_and_collect(&mut self, nodes: &[u8], tpdo: impl Fn(u8) -> u16) -> Vec<CanFrame> {
        self.sync();
        let mut got: Vec<Option<CanFrame>> = vec![None; nodes.len()];
        let mut keep = Vec::new();
        self.until("TPDOs after SYNC", |f| {
            match nodes.iter().position(|n| tpdo(*n) == f.id()) {
                Some(i) if got[i].is_none() => got[i] = Some(*f),
                _ => keep.push(*f),
            }
            got.iter().all(Option::is_some)
        });
        self.inbox.extend(keep);
        got.into_iter().map(Option::unwrap).collect()
    }
}

const CST_RPDO: [MappingEntry; 2] = [MappingEntry::new(0x6040, 0, 16), MappingEntry::new(0x6071, 0, 16)];
const CST_TPDO: [MappingEntry; 3] = [
    MappingEntry::new(0x6041, 0, 16),
    MappingEntry::new(0x6064, 0, 32),
    MappingEntry::new(0x6077, 0, 16),
];

/// The CST layout rtarmd maps (CiA 402) on `n`; TPDO2 = velocity actual.
fn configure_cst(m: &mut Master, n: u8) -> (PdoMapping, PdoMapping) {
    let node = NodeId::new(n).unwrap();
    let rpdo = m.map(PdoRemap::new(Direction::Receive, PdoNumber::P1, node, &CST_RPDO));
    let tpdo = m.map(PdoRemap::new(Direction::Transmit, PdoNumber::P1, node, &CST_TPDO));
    let velocity = [MappingEntry::new(0x606C, 0, 32)];
    m.map(PdoRemap::new(Direction::Transmit, PdoNumber::P2, node, &velocity));
    m.must_write(n, index::MODES_OF_OPERATION, 0, Value::i8(10));
    (rpdo, tpdo)
}

fn unpack(mapping: &PdoMapping, f: &CanFrame) -> Vec<u32> {
    let mut v = vec![0; mapping.len()];
    mapping
        .unpack(f.data(), &mut v)
        .unwrap_or_else(|e| panic!("{f:?}: {e}"));
    v
}

fn rpdo(mapping: &PdoMapping, n: u8, cw: u16, torque: i16) -> CanFrame {
    mapping
        .to_frame(0x200 + u16::from(n), &[u32::from(cw), torque as u16 as u32])
        .unwrap()
}

/// Enable by SDO: shutdown, switch on, enable operation; checks each state.
fn enable_by_sdo(m: &mut Master, n: u8) {
    for (cw, state) in [
        (0x06, State::ReadyToSwitchOn),
        (0x07, State::SwitchedOn),
        (0x0F, State::OperationEnabled),
    ] {
        m.must_write(n, index::CONTROLWORD, 0, Value::u16(cw));
        let sw = m.read(n, index::STATUSWORD, 0).unwrap().as_u16().unwrap();
        assert_eq!(State::from_statusword(sw), state, "node {n} after {cw:#04x}");
    }
}

#[test]
fn sdo_round_trips_and_abort_on_unknown_object() {
    let _vcan = one_at_a_time();
    let mut m = Master::open();
    let arm = palletizer_path();
    let sim = Sim::spawn(&["--arm", arm.to_str().unwrap(), "--nodes", "21,22,23"]);
    m.boot_ups(&sim, &[21, 22, 23]);
    for n in [21, 22, 23] {
        assert_eq!(m.read(n, 0x1000, 0), Ok(Value::u32(DEVICE_TYPE)));
        assert_eq!(m.read(n, 0x1018, 0), Ok(Value::u8(4)));
        assert_eq!(
            m.read(n, 0x1018, 4),
            Ok(Value::u32(u32::from(n))),
            "serial = node id"
        );
        assert_eq!(m.read(n, index::SUPPORTED_DRIVE_MODES, 0), Ok(Value::u32(0x380)));
        // Rated torque τ_max / (3 |G|), so that 0x6072 = 3000 ‰ is the
        // actuator's limit (the palletizer: 48 V · k_t/R at G = 1).
        let limit = rtarm_config::load_arm(&arm).unwrap().actuators[usize::from(n - 21)].torque;
        let rated = (limit / 3.0 * 1000.0).round() as u32;
        assert_eq!(m.read(n, index::RATED_TORQUE, 0), Ok(Value::u32(rated)));
        let sw = m.read(n, index::STATUSWORD, 0).unwrap().as_u16().unwrap();
        assert_eq!(State::from_statusword(sw), State::SwitchOnDisabled);
    }
    m.must_write(22, index::TARGET_TORQUE, 0, Value::i16(-1234));
    assert_eq!(m.read(22, index::TARGET_TORQUE, 0), Ok(Value::i16(-1234)));
    assert_eq!(
        m.read(21, index::TARGET_TORQUE, 0),
        Ok(Value::i16(0)),
        "nodes are separate"
    );
    m.must_write(23, index::TARGET_POSITION, 0, Value::i32(-7_000_000));
    assert_eq!(m.read(23, index::TARGET_POSITION, 0), Ok(Value::i32(-7_000_000)));
    let abort = |code| SdoError::Abort(AbortCode(code));
    assert_eq!(m.read(21, 0x2000, 0), Err(abort(0x0602_0000)));
    assert_eq!(m.read(21, 0x6041, 1), Err(abort(0x0609_0011)));
    assert_eq!(m.write(21, 0x6041, 0, Value::u16(0)), Err(abort(0x0601_0002)));
    assert_eq!(m.write(21, 0x6071, 0, Value::u32(0)), Err(abort(0x0607_0012)));
    assert_eq!(m.write(21, 0x6060, 0, Value::i8(3)), Err(abort(0x0609_0030)));
    let lines = sim.terminate();
    assert!(
        lines[0].contains("3 axes, nodes 21 waist, 22 upper-arm, 23 forearm")
            && lines[0].contains("no faults"),
        "{lines:?}"
    );
}

#[test]
fn nmt_transitions_seen_in_heartbeats() {
    let _vcan = one_at_a_time();
    let mut m = Master::open();
    let arm = palletizer_path();
    let sim = Sim::spawn(&["--arm", arm.to_str().unwrap(), "--nodes", "24,25,26"]);
    m.boot_ups(&sim, &[24, 25, 26]);
    m.must_write(25, 0x1017, 0, Value::u16(20));
    let hb = |f: &CanFrame| (f.id() == 0x719).then(|| f.data()[0]);
    m.until("first heartbeat", |f| hb(f) == Some(0x7F));
    let mut states = vec![0x7F];
    for (cmd, state) in [
        (NmtCommand::Start, 0x05),
        (NmtCommand::Stop, 0x04),
        (NmtCommand::EnterPreOperational, 0x7F),
        (NmtCommand::Start, 0x05),
    ] {
        m.nmt(cmd, 25);
        m.until("heartbeat with the new state", |f| hb(f) == Some(state));
        states.push(state);
    }
    assert_eq!(
        m.read(24, 0x1000, 0),
        Ok(Value::u32(DEVICE_TYPE)),
        "node 24 not addressed"
    );
    m.nmt(NmtCommand::Stop, 0);
    m.until("stopped", |f| hb(f) == Some(0x04));
    // A stopped node serves no SDO: the transfer times out.
    let silent = m.transfer_within(24, Duration::from_millis(300), |c, t| {
        c.upload(t, Mux::new(0x1000, 0)).unwrap()
    });
    assert_eq!(silent, Err(SdoError::Timeout));
    m.nmt(NmtCommand::EnterPreOperational, 0);
    m.until("pre-operational", |f| hb(f) == Some(0x7F));
    // Reset communication: boot-up again, heartbeat back to 0x1017 = 0.
    m.nmt(NmtCommand::ResetCommunication, 25);
    m.until("boot-up after reset", |f| f.id() == 0x719 && f.data() == [0x00]);
    let after = m.collect_for(Duration::from_millis(200));
    assert!(
        after.iter().all(|f| f.id() != 0x719),
        "no heartbeat after reset: {after:?}"
    );
    assert_eq!(m.read(25, 0x1017, 0), Ok(Value::u16(0)));
    assert_eq!(states, [0x7F, 0x05, 0x04, 0x7F, 0x05]);
    sim.terminate();
}

#[test]
fn pdo_remapping_by_sdo() {
    let _vcan = one_at_a_time();
    let mut m = Master::open();
    let arm = palletizer_path();
    let sim = Sim::spawn(&[
        "--arm",
        arm.to_str().unwrap(),
        "--nodes",
        "27,28,29",
        "--q0",
        "0.1,-0.2,0.3",
    ]);
    m.boot_ups(&sim, &[27, 28, 29]);
    // Nothing is mapped yet: no PDO is active, a SYNC brings no TPDO.
    m.nmt(NmtCommand::Start, 0);
    m.sync();
    m.read(27, 0x1001, 0).unwrap();
    let quiet = m.collect_for(Duration::from_millis(50));
    assert!(
        quiet.iter().all(|f| !(0x180..0x500).contains(&(f.id() & 0x780))),
        "{quiet:?}"
    );
    // Mapping while the PDO is valid, or of a missing object, is refused.
    assert_eq!(
        m.write(27, 0x1A00, 1, Value::u32(0x6041_0010)),
        Err(SdoError::Abort(AbortCode::UNSUPPORTED_ACCESS))
    );
    m.must_write(27, 0x1800, 1, Value::u32(0x8000_01B0));
    m.must_write(27, 0x1A00, 0, Value::u8(0));
    m.must_write(27, 0x1A00, 1, Value::u32(0x2000_0010));
    assert_eq!(
        m.write(27, 0x1A00, 0, Value::u8(1)),
        Err(SdoError::Abort(AbortCode::NO_OBJECT))
    );
    m.must_write(27, 0x1A00, 1, Value::u32(0x6041_0020));
    assert_eq!(
        m.write(27, 0x1A00, 0, Value::u8(1)),
        Err(SdoError::Abort(AbortCode::NOT_MAPPABLE))
    );
    // TPDO1 on a new COB-ID 0x1B0 with mode display + position; TPDO3 with
    // statusword only, every second SYNC.
    let node27 = NodeId::new(27).unwrap();
    let t1_entries = [MappingEntry::new(0x6061, 0, 8), MappingEntry::new(0x6064, 0, 32)];
    let t1 = m.map(PdoRemap::new(Direction::Transmit, PdoNumber::P1, node27, &t1_entries).with_cob_id(0x1B0));
    let t3_entries = [MappingEntry::new(0x6041, 0, 16)];
    let t3 = m.map(PdoRemap::new(
        Direction::Transmit,
        PdoNumber::P3,
        node27,
        &t3_entries,
    ));
    m.must_write(27, 0x1802, 2, Value::u8(2));
    assert_eq!(m.read(27, 0x1A00, 2), Ok(Value::u32(0x6064_0020)));
    assert_eq!(m.read(27, 0x1800, 1), Ok(Value::u32(0x1B0)));
    m.must_write(27, index::MODES_OF_OPERATION, 0, Value::i8(9));
    let units = AxisUnits::new(COUNTS_PER_REV, 1.0, 10.0).unwrap();
    let mut t3_count = 0;
    m.inbox.clear();
    for _ in 0..6 {
        let f = m.sync_and_collect(&[27], |_| 0x1B0);
        assert_eq!(f[0].len(), 5);
        let v = unpack(&t1, &f[0]);
        assert_eq!(v[0] as u8 as i8, 9, "mode display");
        // Held by the brake (not enabled) at q0 = 0.1 rad.
        assert_eq!(v[1] as i32, units.rad_to_counts(0.1));
        // Barrier: the SDO answer comes after this SYNC's TPDOs.
        m.read(27, 0x1001, 0).unwrap();
        let rest: Vec<CanFrame> = m.inbox.drain(..).collect();
        for f in rest.iter().filter(|f| f.id() == 0x39B) {
            let sw = unpack(&t3, f)[0] as u16;
            assert_eq!(State::from_statusword(sw), State::SwitchOnDisabled);
            t3_count += 1;
        }
        assert!(rest.iter().all(|f| f.id() != 0x19B), "old TPDO1 id gone");
    }
    assert_eq!(t3_count, 3, "transmission type 2: every second SYNC");
    // PDOs only while operational.
    m.nmt(NmtCommand::EnterPreOperational, 27);
    m.sync();
    m.read(27, 0x1001, 0).unwrap();
    let rest = m.collect_for(Duration::from_millis(50));
    assert!(
        rest.iter().all(|f| f.id() != 0x1B0 && f.id() != 0x39B),
        "{rest:?}"
    );
    sim.terminate();
}

#[test]
fn enable_sequence_and_fault_reset_over_pdos() {
    let _vcan = one_at_a_time();
    let mut m = Master::open();
    let arm = palletizer_path();
    let nodes = [31u8, 32, 33];
    // Node 32 faults at SYNC 30 (0.3 s at 10 ms).
    let sim = Sim::spawn(&[
        "--arm",
        arm.to_str().unwrap(),
        "--nodes",
        "31,32,33",
        "--period",
        "10",
        "--drive-fault",
        "0.3:0x3210@32",
    ]);
    m.boot_ups(&sim, &nodes);
    let mut maps = Vec::new();
    for n in nodes {
        maps.push(configure_cst(&mut m, n));
    }
    m.nmt(NmtCommand::Start, 0);
    let mut enablers: Vec<Enabler> = nodes
        .iter()
        .map(|_| Enabler::new(CoDuration::from_millis(60_000), 3))
        .collect();
    let mut seen: Vec<Vec<State>> = vec![Vec::new(); 3];
    let mut emcys = Vec::new();
    let mut enabled_at = [None; 3];
    for k in 0..60u64 {
        let tpdos = m.sync_and_collect(&nodes, |n| 0x180 + u16::from(n));
        for (i, n) in nodes.iter().enumerate() {
            let v = unpack(&maps[i].1, &tpdos[i]);
            let state = State::from_statusword(v[0] as u16);
            if seen[i].last() != Some(&state) {
                seen[i].push(state);
            }
            let (mut cw, status) = enablers[i].update(now(), v[0] as u16);
            if let EnableStatus::Failed(e) = status {
                // Losing operation enabled (the fault) restarts the sequence.
                assert_eq!(*n, 32, "only node 32 faults: {e:?}");
                enablers[i].restart();
                cw = enablers[i].update(now(), v[0] as u16).0;
            }
            if status == EnableStatus::Enabled && enabled_at[i].is_none() {
                enabled_at[i] = Some(k);
            }
            m.send(&rpdo(&maps[i].0, *n, cw, 0));
        }
        emcys.extend(m.inbox.drain(..).filter(|f| (0x081..=0x0FF).contains(&f.id())));
    }
    use State::*;
    for (i, s) in seen.iter().enumerate() {
        let walk = [SwitchOnDisabled, ReadyToSwitchOn, SwitchedOn, OperationEnabled];
        assert_eq!(&s[..4], walk, "node {}: {s:?}", nodes[i]);
        // Three transitions, each acted on at the SYNC after the command.
        assert!(enabled_at[i].unwrap() >= 3, "{enabled_at:?}");
    }
    assert_eq!(seen[0].len(), 4);
    assert_eq!(seen[2].len(), 4);
    // Node 32: fault at 0.3 s, fault reset, enabled again.
    assert_eq!(
        &seen[1][4..],
        [
            Fault,
            SwitchOnDisabled,
            ReadyToSwitchOn,
            SwitchedOn,
            OperationEnabled
        ],
        "{:?}",
        seen[1]
    );
    let codes: Vec<(u16, u16, u8)> = emcys
        .iter()
        .map(|f| {
            (
                f.id(),
                u16::from_le_bytes([f.data()[0], f.data()[1]]),
                f.data()[2],
            )
        })
        .collect();
    assert_eq!(
        codes,
        [(0x0A0, 0x3210, 0x01), (0x0A0, 0x0000, 0x00)],
        "fault, then error reset"
    );
    let lines = sim.terminate();
    assert!(
        lines
            .iter()
            .any(|l| l.contains("t=0.300 s (SYNC 30): node 32: drive fault 0x3210")),
        "{lines:?}"
    );
}

/// The plant the simulator builds from an arm file (the rule of its
/// `drives/arm.rs`), rebuilt here from the file and the public plant API.
fn palletizer_plant() -> (ArmModel<3>, Plant<3, ArmModel<3>>) {
    let arm = rtarm_config::load_arm(&palletizer_path()).unwrap();
    let rtarm_config::AnyArm::Serial3(model) = arm.model else {
        panic!("palletizer is a 3-axis serial arm");
    };
    let mut config = PlantConfig::<3>::default();
    for i in 0..3 {
        config.friction[i] = Friction::from_actuator(&model.actuators[i]);
    }
    let motors: Vec<_> = arm
        .motors
        .iter()
        .zip(&model.actuators)
        .map(|(m, a)| {
            let m = m.expect("the palletizer file gives every motor");
            rtarm_plant::Drive::new(m.dc_motor(a.gear_ratio), f64::INFINITY)
        })
        .collect();
    config.drives = Some(motors.try_into().unwrap());
    config.sensors = [Sensor::IDEAL; 3];
    (model, Plant::new(model, config))
}

#[test]
fn cst_loop_moves_the_arm_as_the_plant_model_predicts() {
    let _vcan = one_at_a_time();
    let mut m = Master::open();
    let arm = palletizer_path();
    let nodes = [34u8, 35, 36];
    let sim = Sim::spawn(&[
        "--arm",
        arm.to_str().unwrap(),
        "--nodes",
        "34,35,36",
        "--period",
        "10",
    ]);
    m.boot_ups(&sim, &nodes);
    let mut maps = Vec::new();
    let mut units = Vec::new();
    for n in nodes {
        maps.push(configure_cst(&mut m, n));
        let rated = m.read(n, index::RATED_TORQUE, 0).unwrap().as_u32().unwrap();
        units.push(AxisUnits::from_rated_torque_mnm(COUNTS_PER_REV, 1.0, rated).unwrap());
        enable_by_sdo(&mut m, n);
    }
    m.nmt(NmtCommand::Start, 0);
    let (model, mut plant) = palletizer_plant();
    // Track a slow sine with PD + gravity on the measured state.
    let cycles = 150;
    let period = PERIOD_MS / 1000.0;
    let mut sent: Vec<[i16; 3]> = Vec::new();
    let mut received: Vec<[(i32, i32); 3]> = Vec::new();
    for k in 0..cycles {
        let t1 = m.sync_and_collect(&nodes, |n| 0x180 + u16::from(n));
        let t2 = m.sync_and_collect_pending(&nodes);
        let mut q = JointVector::<3>::zeros();
        let mut qd = JointVector::<3>::zeros();
        let mut row = [(0, 0); 3];
        for i in 0..3 {
            let v = unpack(&maps[i].1, &t1[i]);
            assert_eq!(State::from_statusword(v[0] as u16), State::OperationEnabled);
            let vel = i32::from_le_bytes(t2[i].data().try_into().unwrap());
            row[i] = (v[1] as i32, vel);
            q[i] = units[i].counts_to_rad(v[1] as i32);
            qd[i] = units[i].counts_per_s_to_rad_per_s(vel);
        }
        received.push(row);
        let t = k as f64 * period;
        let qr = JointVector::<3>::from_fn(|i, _| {
            0.3 * (1.0 + i as f64 * 0.5) * (2.0 * std::f64::consts::PI * 0.5 * t).sin()
        });
        let tau = model.gravity(&q) + (qr - q) * 150.0 - qd * 20.0;
        let mut cmd = [0i16; 3];
        for i in 0..3 {
            cmd[i] = units[i].nm_to_permille(tau[i]);
            m.send(&rpdo(&maps[i].0, nodes[i], 0x0F, cmd[i]));
        }
        sent.push(cmd);
    }
    // The same plant in process: TPDO k is the state after k steps; step j
    // applies the torque sent after SYNC j−1 (0 before any was sent).
    let mut worst = 0;
    let mut travel = 0;
    plant.reset(JointState::at_rest(JointVector::zeros()));
    for (k, row) in received.iter().enumerate() {
        let s = plant.measure();
        for i in 0..3 {
            let expect = (
                units[i].rad_to_counts(s.q[i]),
                units[i].rad_per_s_to_counts_per_s(s.qd[i]),
            );
            worst = worst.max((expect.0 - row[i].0).abs());
            travel = travel.max(row[i].0.abs());
            assert!(
                (expect.0 - row[i].0).abs() <= 1 && (expect.1 - row[i].1).abs() <= 1,
                "SYNC {k} axis {i}: simulator {:?}, plant {expect:?}",
                row[i]
            );
        }
        let command = if k == 0 { [0; 3] } else { sent[k - 1] };
        let tau = JointVector::<3>::from_fn(|i, _| units[i].permille_to_nm(command[i]));
        plant.step(&tau, period).unwrap();
    }
    assert!(travel > 5_000, "the arm moved (max {travel} counts)");
    println!("CST over vcan: {cycles} SYNCs, largest difference to the in-process plant {worst} counts");
    sim.terminate();
}

impl Master {
    /// TPDO2 (velocity) of each node, already sent with the last SYNC's TPDO1s.
    fn sync_and_collect_pending(&mut self, nodes: &[u8]) -> Vec<CanFrame> {
        let mut got: Vec<Option<CanFrame>> = vec![None; nodes.len()];
        let mut keep = Vec::new();
        self.until("TPDO2s", |f| {
            match nodes.iter().position(|n| 0x280 + u16::from(*n) == f.id()) {
                Some(i) if got[i].is_none() => got[i] = Some(*f),
                _ => keep.push(*f),
            }
            got.iter().all(Option::is_some)
        });
        self.inbox.extend(keep);
        got.into_iter().map(Option::unwrap).collect()
    }
}

#[test]
fn injected_faults_produce_their_emcy_and_state() {
    let _vcan = one_at_a_time();
    let mut m = Master::open();
    let arm = palletizer_path();
    let nodes = [41u8, 42, 43];
    let sim = Sim::spawn(&[
        "--arm",
        arm.to_str().unwrap(),
        "--nodes",
        "41,42,43",
        "--period",
        "10",
        // 10 N·m rated: 1 ‰ is 10 mN·m below.
        "--rated-torque",
        "10",
        "--torque-limit",
        "0.1:2.0@43",
        "--encoder-glitch",
        "0.2:1000000@42",
        "--drive-fault",
        "0.3:0x5530@41",
        "--heartbeat-stop",
        "0.5@41",
    ]);
    m.boot_ups(&sim, &nodes);
    let mut maps = Vec::new();
    for n in nodes {
        maps.push(configure_cst(&mut m, n));
        enable_by_sdo(&mut m, n);
        m.must_write(n, 0x1017, 0, Value::u16(20));
    }
    m.nmt(NmtCommand::Start, 0);
    let mut beating = vec![0x729u16, 0x72A, 0x72B];
    m.until("operational heartbeats", |f| {
        if f.data() == [0x05] {
            beating.retain(|id| *id != f.id());
        }
        beating.is_empty()
    });
    m.inbox.clear();
    // (SYNC, node, statusword, position, torque) and every other frame, in order.
    let mut tpdos = Vec::new();
    let mut stream = Vec::new();
    for k in 0..70u32 {
        let t1 = m.sync_and_collect(&nodes, |n| 0x180 + u16::from(n));
        stream.push(format!("TPDO {k}"));
        for (i, f) in t1.iter().enumerate() {
            let v = unpack(&maps[i].1, f);
            tpdos.push((k, nodes[i], v[0] as u16, v[1] as i32, v[2] as u16 as i16));
            // Node 43 asks 5 N·m (500 ‰), from SYNC 60 on 1 N·m.
            let torque = if nodes[i] == 43 {
                if k < 60 { 500 } else { 100 }
            } else {
                0
            };
            m.send(&rpdo(&maps[i].0, nodes[i], 0x0F, torque));
        }
        // Barrier, then keep the other frames in arrival order.
        m.read(41, 0x1001, 0).unwrap();
        stream.extend(
            m.inbox
                .drain(..)
                .filter(|f| f.id() & 0x780 != 0x180 && f.id() & 0x780 != 0x280)
                .map(|f| format!("{:03X} {:02X?}", f.id(), f.data())),
        );
    }
    let at = |k: u32, n: u8| *tpdos.iter().find(|t| t.0 == k && t.1 == n).unwrap();
    // Torque limit on 43 from SYNC 10: TPDO 11 on shows the clipped torque,
    // bits 11 (internal limit) and 7 (warning), still operation enabled.
    assert_eq!(at(10, 43).4, 500);
    assert_eq!(at(10, 43).2 & SW_INTERNAL_LIMIT, 0);
    for k in 11..=61 {
        let (_, _, sw, _, torque) = at(k, 43);
        assert_eq!(torque, 200, "SYNC {k}: clipped to 2 N·m");
        assert_eq!(
            sw & (SW_INTERNAL_LIMIT | SW_WARNING),
            SW_INTERNAL_LIMIT | SW_WARNING
        );
        assert_eq!(State::from_statusword(sw), State::OperationEnabled);
    }
    assert_eq!(at(62, 43).4, 100);
    assert_eq!(at(62, 43).2 & (SW_INTERNAL_LIMIT | SW_WARNING), 0);
    // Encoder glitch on 42 at SYNC 20: that sample is off by 10⁶ counts, and
    // the drive faults; the brake then holds the joint.
    let jump = |a: i32, b: i32| (a - b).abs();
    assert!(jump(at(20, 42).3, at(19, 42).3) > 900_000);
    assert!(jump(at(21, 42).3, at(19, 42).3) < 100_000);
    assert_eq!(State::from_statusword(at(19, 42).2), State::OperationEnabled);
    assert_eq!(State::from_statusword(at(20, 42).2), State::Fault);
    assert_eq!(at(25, 42).3, at(30, 42).3, "braked");
    // Drive fault on 41 at SYNC 30.
    assert_eq!(State::from_statusword(at(29, 41).2), State::OperationEnabled);
    assert_eq!(State::from_statusword(at(30, 41).2), State::Fault);
    assert_eq!(m.read(41, 0x603F, 0), Ok(Value::u16(0x5530)));
    assert_eq!(m.read(41, 0x1001, 0), Ok(Value::u8(0x01)));
    // The EMCYs, each after the TPDOs of the SYNC it happened at.
    let pos = |needle: &str| {
        stream
            .iter()
            .position(|s| s == needle)
            .unwrap_or_else(|| panic!("{needle} not in {stream:#?}"))
    };
    let emcy = |id: u16, code: u16, reg: u8| {
        let [lo, hi] = code.to_le_bytes();
        pos(&format!("{id:03X} {:02X?}", [lo, hi, reg, 0, 0, 0, 0, 0]))
    };
    let limit = emcy(0x0AB, 0x8311, 0x01);
    let glitch = emcy(0x0AA, 0x7305, 0x01);
    let fault = emcy(0x0A9, 0x5530, 0x01);
    let cleared = emcy(0x0AB, 0x0000, 0x00);
    assert!(pos("TPDO 10") < limit && limit < pos("TPDO 11"));
    assert!(pos("TPDO 20") < glitch && glitch < pos("TPDO 21"));
    assert!(pos("TPDO 30") < fault && fault < pos("TPDO 31"));
    // 1 N·m sent after SYNC 60 acts at SYNC 61: back within the limit.
    assert!(pos("TPDO 61") < cleared && cleared < pos("TPDO 62"));
    let emcy_count = stream.iter().filter(|s| s.starts_with("0A")).count();
    assert_eq!(emcy_count, 4, "{stream:#?}");
    // Heartbeat of 41 stops at SYNC 50; 42 and 43 go on.
    let hb = |from: usize, to: usize, id: &str| stream[from..to].iter().filter(|s| s.starts_with(id)).count();
    assert!(hb(0, pos("TPDO 50"), "729") > 0, "node 41 had heartbeats before");
    let end = stream.len();
    let tail = m.collect_for(Duration::from_millis(300));
    // (one already on its way when SYNC 50 came may land after its TPDOs)
    assert_eq!(hb(pos("TPDO 51"), end, "729"), 0, "{stream:#?}");
    assert!(tail.iter().all(|f| f.id() != 0x729), "{tail:?}");
    for id in [0x72A, 0x72B] {
        assert!(
            tail.iter().filter(|f| f.id() == id).count() >= 3,
            "{id:#x} alive: {tail:?}"
        );
    }
    let lines = sim.terminate();
    for needle in [
        "t=0.100 s (SYNC 10): node 43: torque limit down to 2 N·m",
        "t=0.200 s (SYNC 20): node 42: encoder glitch of 1000000 counts",
        "t=0.300 s (SYNC 30): node 41: drive fault 0x5530",
        "t=0.500 s (SYNC 50): node 41: heartbeat stops",
        "node 43: torque limit reached",
    ] {
        assert!(
            lines.iter().any(|l| l.contains(needle)),
            "{needle:?} in {lines:#?}"
        );
    }
    assert!(summary(&lines, "heartbeats silenced") > 0);
}

#[test]
fn dropped_and_delayed_tpdos_are_missing_or_late_by_the_delay() {
    let _vcan = one_at_a_time();
    let mut m = Master::open();
    let arm = palletizer_path();
    let nodes = [44u8, 45, 46];
    let sim = Sim::spawn(&[
        "--arm",
        arm.to_str().unwrap(),
        "--nodes",
        "44,45,46",
        "--drop",
        "15",
        "--delay",
        "10:2",
        "--fault-frames",
        "tpdo",
        "--seed",
        "3",
    ]);
    m.boot_ups(&sim, &nodes);
    let mut maps = Vec::new();
    for n in nodes {
        let node = NodeId::new(n).unwrap();
        let r = m.map(PdoRemap::new(Direction::Receive, PdoNumber::P1, node, &CST_RPDO));
        // TPDO1: the torque actual only, which names the SYNC it is from.
        let torque = [MappingEntry::new(0x6077, 0, 16)];
        let t = m.map(PdoRemap::new(Direction::Transmit, PdoNumber::P1, node, &torque));
        m.must_write(n, index::MODES_OF_OPERATION, 0, Value::i8(10));
        enable_by_sdo(&mut m, n);
        maps.push((r, t));
    }
    m.nmt(NmtCommand::Start, 0);
    let syncs = 200u32;
    // Torque sent after SYNC k: 100 + k ‰, acting over [t_{k+1}, t_{k+2}],
    // reported in TPDO k+2. So a TPDO's torque tells its SYNC.
    let mut origin_seen = vec![[0u32; 3]; syncs as usize + 2];
    let mut late = [0u32; 3];
    for k in 0..syncs {
        m.sync();
        // Barrier: SDO answers come after every undelayed TPDO of this SYNC.
        m.read(44, 0x1001, 0).unwrap();
        for f in m.inbox.drain(..).collect::<Vec<_>>() {
            let Some(i) = nodes.iter().position(|n| 0x180 + u16::from(*n) == f.id()) else {
                continue;
            };
            let torque = i16::from_le_bytes([f.data()[0], f.data()[1]]);
            if torque == 0 {
                assert!(
                    k < 2 + 3,
                    "torque 0 only before the first command acts (SYNC {k})"
                );
                continue;
            }
            let origin = (torque - 100) as u32 + 2;
            origin_seen[origin as usize][i] += 1;
            match i64::from(k) - i64::from(origin) {
                0 => {}
                2 => late[i] += 1,
                d => panic!("node {}: TPDO of SYNC {origin} arrived {d} SYNCs late", nodes[i]),
            }
        }
        for (i, n) in nodes.iter().enumerate() {
            m.send(&rpdo(&maps[i].0, *n, 0x0F, 100 + k as i16));
        }
    }
    let lines = sim.terminate();
    let (dropped, delayed) = (summary(&lines, "dropped"), summary(&lines, "delayed"));
    let mut missing = 0u64;
    for (origin, seen) in origin_seen.iter().enumerate().take(syncs as usize).skip(2) {
        for (i, &count) in seen.iter().enumerate() {
            assert!(count <= 1, "node {}: TPDO of SYNC {origin} twice", nodes[i]);
            missing += u64::from(count == 0);
        }
    }
    // SYNCs 0 and 1 carry torque 0 (not counted): their TPDOs still went
    // through the injector, so count them from the drop/delay totals too.
    let late_total: u64 = late.iter().map(|&l| u64::from(l)).sum();
    assert!(
        late_total > 0 && missing > 0,
        "late {late_total}, missing {missing}"
    );
    // Every TPDO the simulator dropped or delayed is missing or late; a
    // delayed one is never lost, except those still held when it stopped
    // (the last two SYNCs) and the uncounted first two SYNCs.
    let decided = dropped + delayed;
    let accounted = missing + late_total;
    assert!(
        decided >= accounted && decided <= accounted + 2 * 3,
        "dropped {dropped} + delayed {delayed} vs missing {missing} + late {late_total}"
    );
    let n = u64::from(syncs) * 3;
    assert!(
        dropped * 100 > n * 8 && dropped * 100 < n * 22,
        "about 15 %: {dropped} of {n}"
    );
    assert!(
        delayed * 100 > n * 4 && delayed * 100 < n * 16,
        "about 10 %: {delayed} of {n}"
    );
}
