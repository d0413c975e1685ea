//! Master ↔ drive scenarios on the in-memory bus: SDO round trips and
//! aborts, timeouts, PDO remapping by SDO, NMT transitions seen in
//! heartbeats, the CiA 402 enable sequence through a real `Drive`, fault
//! and fault reset. Time is a fake clock advanced by the test.

use rtarm_canopen::bus::{CanBus, MemoryBus, Slot, deliver};
use rtarm_canopen::ds402::{self, EnableStatus, Enabler, Output, State, index};
use rtarm_canopen::emcy::{Emergency, Listener};
use rtarm_canopen::heartbeat::{self, HeartbeatEvent};
use rtarm_canopen::nmt::{self, Command};
use rtarm_canopen::node::{DEVICE_TYPE, DriveNode};
use rtarm_canopen::pdo::{MappingEntry, PdoMapping};
use rtarm_canopen::remap::{Direction, PdoRemap};
use rtarm_canopen::sdo::{AbortCode, Client, Completion, Mux, SdoError, Value};
use rtarm_canopen::sync;
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::wire::cob_id::{NodeId, PdoNumber};
use rtarm_canopen::wire::heartbeat::NmtState;
use rtarm_canopen::wire::sdo::SdoRequest;
use rtarm_canopen::{CanFrame, ds402::DriveConfig};

const NODE: u8 = 5;
const PERIOD: Duration = Duration::from_millis(1);

fn node_id() -> NodeId {
    NodeId::new(NODE).unwrap()
}

struct Storage {
    slots: [[Slot; 64]; 4],
}

impl Storage {
    fn new() -> Storage {
        Storage {
            slots: [[Slot::default(); 64]; 4],
        }
    }
}

/// The master's view: SDO client, heartbeat consumer, EMCY listener, PDO
/// layouts, and what it last received.
struct World<'a> {
    now: Instant,
    master: MemoryBus<'a>,
    drive_bus: MemoryBus<'a>,
    node: DriveNode,
    client: Client,
    hb: heartbeat::Consumer,
    emcy: Listener,
    sync: sync::Producer,
    rpdo: PdoMapping,
    tpdo: PdoMapping,
    tpdo_values: Option<[u32; 3]>,
    hb_events: [Option<HeartbeatEvent>; 16],
    hb_count: usize,
    emergencies: [Option<Emergency>; 8],
    emcy_count: usize,
}

impl<'a> World<'a> {
    fn new(s: &'a mut Storage) -> World<'a> {
        let [a, b, c, d] = &mut s.slots;
        World {
            now: Instant::ZERO,
            master: MemoryBus::new(a, b),
            drive_bus: MemoryBus::new(c, d),
            node: DriveNode::new(node_id(), DriveConfig::default()),
            client: Client::new(node_id(), Duration::from_millis(20)),
            hb: heartbeat::Consumer::new(node_id(), Duration::from_millis(25)),
            emcy: Listener::new(),
            sync: sync::Producer::new(PERIOD, None),
            rpdo: PdoMapping::EMPTY,
            tpdo: PdoMapping::EMPTY,
            tpdo_values: None,
            hb_events: [None; 16],
            hb_count: 0,
            emergencies: [None; 8],
            emcy_count: 0,
        }
    }

    /// Let frames travel until the bus is quiet: drive polls and receives,
    /// master receives and dispatches.
    fn settle(&mut self) {
        for _ in 0..4 {
            self.master.set_time(self.now);
            self.drive_bus.set_time(self.now);
            self.client.poll(self.now, &mut self.master).unwrap();
            self.node.poll(self.now, &mut self.drive_bus).unwrap();
            deliver(&mut [&mut self.master, &mut self.drive_bus]);
            while let Some((f, _)) = self.drive_bus.try_recv().unwrap() {
                self.node.receive(self.now, &f);
            }
            self.node.poll(self.now, &mut self.drive_bus).unwrap();
            deliver(&mut [&mut self.master, &mut self.drive_bus]);
            while let Some((f, t)) = self.master.try_recv().unwrap() {
                self.dispatch(&f, t);
            }
        }
        if let Some(e) = self.hb.poll(self.now) {
            self.push_hb(e);
        }
    }

    fn push_hb(&mut self, e: HeartbeatEvent) {
        if let Some(slot) = self.hb_events.get_mut(self.hb_count) {
            *slot = Some(e);
        }
        self.hb_count += 1;
    }

    fn dispatch(&mut self, f: &CanFrame, t: Instant) {
        if self.client.receive(f) {
            return;
        }
        if let Some(e) = self.hb.receive(t, f) {
            self.push_hb(e);
            return;
        }
        if let Some(e) = self.emcy.receive(f) {
            self.emergencies[self.emcy_count] = Some(e);
            self.emcy_count += 1;
            return;
        }
        if f.id() == 0x180 + u16::from(NODE) {
            let mut v = [0u32; 3];
            self.tpdo.unpack(f.data(), &mut v).unwrap();
            self.tpdo_values = Some(v);
        }
    }

    fn advance(&mut self, d: Duration) {
        self.now += d;
        self.settle();
    }

    /// Run one SDO transfer to completion (or timeout) on the fake clock.
    fn transfer(&mut self, start: impl FnOnce(&mut Client, Instant)) -> Result<Completion, SdoError> {
        start(&mut self.client, self.now);
        for _ in 0..100 {
            self.settle();
            if let Some(r) = self.client.take_result() {
                return r;
            }
            self.now += Duration::from_micros(500);
        }
        panic!("SDO transfer neither finished nor timed out");
    }

    fn write(&mut self, index: u16, sub: u8, value: Value) -> Result<(), SdoError> {
        self.transfer(|c, now| c.download(now, Mux::new(index, sub), value).unwrap())
            .map(|c| assert_eq!(c, Completion::Downloaded))
    }

    fn read(&mut self, index: u16, sub: u8) -> Result<Value, SdoError> {
        match self.transfer(|c, now| c.upload(now, Mux::new(index, sub)).unwrap())? {
            Completion::Uploaded(v) => Ok(v),
            other => panic!("upload completed as {other:?}"),
        }
    }

    /// Configure the CST layout rtarmd maps (CiA 402) by SDO: RPDO1 = controlword +
    /// target torque, TPDO1 = statusword + position + torque, every SYNC.
    fn configure_cst(&mut self) {
        let rpdo = [MappingEntry::new(0x6040, 0, 16), MappingEntry::new(0x6071, 0, 16)];
        let tpdo = [
            MappingEntry::new(0x6041, 0, 16),
            MappingEntry::new(0x6064, 0, 32),
            MappingEntry::new(0x6077, 0, 16),
        ];
        let node = NodeId::new(NODE).unwrap();
        let remaps = [
            PdoRemap::new(Direction::Receive, PdoNumber::P1, node, &rpdo),
            PdoRemap::new(Direction::Transmit, PdoNumber::P1, node, &tpdo),
        ];
        for (mux, value) in remaps.iter().flat_map(PdoRemap::writes) {
            self.write(mux.index, mux.sub, value).unwrap();
        }
        self.write(index::MODES_OF_OPERATION, 0, Value::i8(10)).unwrap();
        self.rpdo = PdoMapping::new(&rpdo).unwrap();
        self.tpdo = PdoMapping::new(&tpdo).unwrap();
    }

    fn boot_and_start(&mut self) {
        self.hb.arm(self.now);
        self.settle(); // boot-up
        self.configure_cst();
        nmt::send_command(&mut self.master, Command::Start, None).unwrap();
        self.settle();
    }

    /// One control cycle: SYNC, TPDO back, RPDO with `cw` and `torque` out.
    fn cycle(&mut self, cw: u16, torque: i16) -> u16 {
        self.now += PERIOD;
        self.master.set_time(self.now);
        self.tpdo_values = None;
        self.sync.send_now(&mut self.master).unwrap();
        self.settle();
        let sw = self.tpdo_values.expect("TPDO after SYNC")[0] as u16;
        let frame = self
            .rpdo
            .to_frame(0x200 + u16::from(NODE), &[u32::from(cw), torque as u16 as u32])
            .unwrap();
        self.master.try_send(&frame).unwrap();
        self.settle();
        sw
    }

    /// Run the enable sequence over PDOs; returns the cycles it took.
    fn enable(&mut self, enabler: &mut Enabler) -> usize {
        let mut cw = 0;
        for cycle in 0..50 {
            let sw = self.cycle(cw, 0);
            let (next, status) = enabler.update(self.now, sw);
            match status {
                EnableStatus::Enabled => return cycle,
                EnableStatus::Failed(e) => panic!("enable failed: {e:?}"),
                EnableStatus::InProgress => cw = next,
            }
        }
        panic!("not enabled in 50 cycles");
    }
}

#[test]
fn sdo_round_trip_client_server() {
    let mut s = Storage::new();
    let mut w = World::new(&mut s);
    w.settle();
    assert_eq!(w.read(0x1000, 0), Ok(Value::u32(DEVICE_TYPE)));
    assert_eq!(w.read(index::STATUSWORD, 0), Ok(Value::u16(0x0240)));
    w.write(index::TARGET_TORQUE, 0, Value::i16(-123)).unwrap();
    assert_eq!(w.read(index::TARGET_TORQUE, 0), Ok(Value::i16(-123)));
    w.write(index::CONTROLWORD, 0, Value::u16(ds402::controlword::SHUTDOWN))
        .unwrap();
    assert_eq!(w.node.drive().state(), State::ReadyToSwitchOn);
    assert_eq!(w.client.ignored().total(), 0);
    assert_eq!(w.node.sdo.ignored().total(), 0);
}

#[test]
fn sdo_aborts_with_cia301_codes() {
    let mut s = Storage::new();
    let mut w = World::new(&mut s);
    w.settle();
    fn abort<T>(code: AbortCode) -> Result<T, SdoError> {
        Err(SdoError::Abort(code))
    }
    assert_eq!(w.read(0x2000, 0), abort(AbortCode(0x0602_0000)));
    assert_eq!(w.read(index::STATUSWORD, 7), abort(AbortCode(0x0609_0011)));
    assert_eq!(
        w.write(index::STATUSWORD, 0, Value::u16(0)),
        abort(AbortCode(0x0601_0002))
    );
    assert_eq!(w.write(0x1000, 0, Value::u32(0)), abort(AbortCode(0x0601_0002)));
    assert_eq!(
        w.write(index::TARGET_TORQUE, 0, Value::u32(0)),
        abort(AbortCode(0x0607_0012))
    );
    assert_eq!(
        w.write(index::MODES_OF_OPERATION, 0, Value::i8(3)),
        abort(AbortCode(0x0609_0030))
    );
    // Mapping while the PDO is valid, then a non-existent object.
    assert_eq!(
        w.write(0x1600, 1, Value::u32(0x6040_0010)),
        abort(AbortCode::UNSUPPORTED_ACCESS)
    );
    w.write(0x1400, 1, Value::u32(0x8000_0205)).unwrap();
    w.write(0x1600, 1, Value::u32(0x2000_0010)).unwrap();
    assert_eq!(w.write(0x1600, 0, Value::u8(1)), abort(AbortCode::NO_OBJECT));
    w.write(0x1600, 1, Value::u32(0x6040_0020)).unwrap();
    assert_eq!(w.write(0x1600, 0, Value::u8(1)), abort(AbortCode::NOT_MAPPABLE));

    // A segmented download initiate is answered with 0x0504_0001.
    let seg = SdoRequest::Other {
        command: 0x21,
        mux: Mux::new(0x1008, 0),
    }
    .to_frame(node_id());
    w.master.try_send(&seg).unwrap();
    w.settle();
    assert_eq!(
        w.client.ignored().malformed,
        1,
        "unsolicited response counted by the idle client"
    );
    assert_eq!(w.node.sdo.ignored().malformed, 1);
}

#[test]
fn sdo_timeout_sends_abort_0x05040000() {
    let mut s = Storage::new();
    let [a, b, ..] = &mut s.slots;
    let mut bus = MemoryBus::new(a, b);
    let mut client = Client::new(node_id(), Duration::from_millis(20));
    let t0 = Instant::from_millis(3);
    client.upload(t0, Mux::new(0x6041, 0)).unwrap();
    assert_eq!(client.upload(t0, Mux::new(0x6041, 0)), Err(SdoError::Busy));
    client.poll(t0, &mut bus).unwrap();
    assert_eq!(
        bus.take_sent().unwrap().0.data(),
        &[0x40, 0x41, 0x60, 0, 0, 0, 0, 0]
    );
    assert_eq!(client.poll_at(), Some(Instant::from_millis(23)));
    client.poll(Instant::from_micros(22_999), &mut bus).unwrap();
    assert!(client.take_result().is_none());
    client.poll(Instant::from_millis(23), &mut bus).unwrap();
    assert_eq!(client.take_result(), Some(Err(SdoError::Timeout)));
    let (abort, _) = bus.take_sent().unwrap();
    assert_eq!(abort.id(), 0x605);
    assert_eq!(abort.data(), &[0x80, 0x41, 0x60, 0x00, 0x00, 0x00, 0x04, 0x05]);
    assert!(!client.is_busy());
}

#[test]
fn nmt_transitions_seen_in_heartbeats() {
    let mut s = Storage::new();
    let mut w = World::new(&mut s);
    w.settle();
    assert_eq!(w.hb_events[0], Some(HeartbeatEvent::BootUp));
    w.write(0x1017, 0, Value::u16(10)).unwrap();
    w.advance(Duration::from_millis(10));
    assert_eq!(w.hb.state(), Some(NmtState::PreOperational));
    for (cmd, state) in [
        (Command::Start, NmtState::Operational),
        (Command::Stop, NmtState::Stopped),
        (Command::EnterPreOperational, NmtState::PreOperational),
    ] {
        nmt::send_command(&mut w.master, cmd, Some(node_id())).unwrap();
        for _ in 0..10 {
            w.advance(Duration::from_millis(1));
        }
        assert_eq!(w.hb.state(), Some(state), "after {cmd:?}");
    }
    // Reset communication: boot-up again, heartbeat back to 0x1017 = 0, so
    // the consumer times out 25 ms after the last heartbeat.
    nmt::send_command(&mut w.master, Command::ResetCommunication, None).unwrap();
    w.settle();
    for _ in 0..40 {
        w.advance(Duration::from_millis(1));
    }
    let events: Vec<_> = w.hb_events.iter().flatten().copied().collect();
    let changes: Vec<NmtState> = events
        .iter()
        .filter_map(|e| match e {
            HeartbeatEvent::StateChanged { to, .. } => Some(*to),
            _ => None,
        })
        .collect();
    assert_eq!(
        changes,
        [
            NmtState::PreOperational,
            NmtState::Operational,
            NmtState::Stopped,
            NmtState::PreOperational
        ]
    );
    assert_eq!(events.iter().filter(|e| **e == HeartbeatEvent::BootUp).count(), 2);
    assert_eq!(events.last(), Some(&HeartbeatEvent::Timeout));
    assert_eq!(w.node.objects.heartbeat_ms(), 0);
}

#[test]
fn pdo_remap_by_sdo_then_pack_unpack() {
    let mut s = Storage::new();
    let mut w = World::new(&mut s);
    w.boot_and_start();
    // The mapping reads back as written.
    assert_eq!(w.read(0x1A00, 0), Ok(Value::u8(3)));
    assert_eq!(w.read(0x1A00, 2), Ok(Value::u32(0x6064_0020)));
    assert_eq!(w.read(0x1600, 2), Ok(Value::u32(0x6071_0010)));
    assert_eq!(w.read(0x1800, 2), Ok(Value::u8(1)));
    w.node.drive().set_actual(-70_000, 0, 41);
    w.cycle(0, -500);
    let tpdo = w.tpdo_values.unwrap();
    assert_eq!(tpdo[1] as i32, -70_000);
    assert_eq!(tpdo[2] as u16 as i16, 41);
    // RPDO1 is synchronous (type 1): latched, not yet in the dictionary.
    assert_eq!(w.read(index::TARGET_TORQUE, 0), Ok(Value::i16(0)));
    assert!(w.node.objects.pdo.rpdo[0].has_latched());
    // The next SYNC applies it (and latches this cycle's -400).
    w.cycle(0, -400);
    assert_eq!(w.read(index::TARGET_TORQUE, 0), Ok(Value::i16(-500)));
    // An RPDO of the wrong length is counted and ignored.
    w.master
        .try_send(&CanFrame::new(0x205, &[0x0F, 0, 1]).unwrap())
        .unwrap();
    w.settle();
    assert_eq!(w.node.objects.pdo.ignored().wrong_length, 1);
    w.cycle(0, -300);
    assert_eq!(w.read(index::TARGET_TORQUE, 0), Ok(Value::i16(-400)));
    // Event-driven (type 255): written on arrival. Changing the type drops
    // the latched -300.
    w.write(0x1400, 2, Value::u8(255)).unwrap();
    assert!(!w.node.objects.pdo.rpdo[0].has_latched());
    let frame = w.rpdo.to_frame(0x205, &[0, 77]).unwrap();
    w.master.try_send(&frame).unwrap();
    w.settle();
    assert_eq!(w.read(index::TARGET_TORQUE, 0), Ok(Value::i16(77)));
    w.cycle(0, 78);
    assert_eq!(w.read(index::TARGET_TORQUE, 0), Ok(Value::i16(78)));
}

#[test]
fn enable_sequence_through_real_drive_then_torque() {
    let mut s = Storage::new();
    let mut w = World::new(&mut s);
    w.boot_and_start();
    let mut enabler = Enabler::new(Duration::from_millis(100), 2);
    let cycles = w.enable(&mut enabler);
    assert!(
        cycles >= 3,
        "three transitions need at least three cycles, took {cycles}"
    );
    assert_eq!(w.node.drive().state(), State::OperationEnabled);
    let sw = w.cycle(ds402::controlword::ENABLE_OPERATION, 250);
    assert_eq!(State::from_statusword(sw), State::OperationEnabled);
    // Sent after this SYNC: acted on at the next one.
    assert_eq!(w.node.drive().output(), Output::Torque { permille: 0 });
    w.cycle(ds402::controlword::ENABLE_OPERATION, 250);
    assert_eq!(w.node.drive().output(), Output::Torque { permille: 250 });
}

#[test]
fn fault_emcy_and_fault_reset() {
    let mut s = Storage::new();
    let mut w = World::new(&mut s);
    w.boot_and_start();
    w.enable(&mut Enabler::new(Duration::from_millis(100), 2));
    w.node.set_fault(0x2310);
    let sw = w.cycle(ds402::controlword::ENABLE_OPERATION, 100);
    assert_eq!(State::from_statusword(sw), State::Fault);
    assert_eq!(w.node.drive().output(), Output::Disabled);
    let first = w.emergencies[0].unwrap();
    assert_eq!(
        (first.node, first.repr.error_code, first.repr.error_register),
        (node_id(), 0x2310, 0x01)
    );
    assert_eq!(w.read(0x603F, 0), Ok(Value::u16(0x2310)));
    assert_eq!(w.read(0x1001, 0), Ok(Value::u8(0x01)));

    let mut enabler = Enabler::new(Duration::from_millis(100), 3);
    w.enable(&mut enabler);
    assert_eq!(w.node.drive().state(), State::OperationEnabled);
    assert_eq!(w.read(0x603F, 0), Ok(Value::u16(0)));
    let reset = w.emergencies[1].unwrap();
    assert!(
        reset.repr.is_reset(),
        "EMCY error reset after the fault is cleared"
    );
    assert_eq!(w.emcy.ignored().total(), 0);
}
