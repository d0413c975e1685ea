//! A complete drive-side CANopen node: NMT slave with boot-up, the
//! communication cycle period the master sets (0x1006), heartbeat
//! producer (0x1017) and consumer (0x1016, with the CiA 402 abort
//! connection option 0x6007 as its reaction), identity (0x1018), expedited SDO server, RPDO/TPDO
//! with SDO-configurable mapping, SYNC consumer, EMCY producer and the
//! CiA 402 [`Drive`] — what the simulator runs per emulated axis, and what
//! the scenario tests drive the master side against.
//!
//! The dictionary it answers is described for tools in `docs/rtarm-sim.eds`
//! (checked against this code by `tests/eds.rs`).
//!
//! Synchronous semantics (CiA 301): RPDOs of transmission type 0..=240 are
//! latched on arrival and written to the dictionary when the next SYNC is
//! received, *before* that SYNC's TPDOs are built; so a controlword sent
//! after SYNC k is acted on at SYNC k+1 and its effect is in TPDO k+1.

use crate::bus::{BusError, CanBus};
use crate::ds402::{self, Drive, DriveConfig, State};
use crate::emcy;
use crate::frame::CanFrame;
use crate::heartbeat;
use crate::nmt::{self, Reset};
use crate::pdo::{PdoObjects, Received, check_mappable};
use crate::sdo::{self, ObjectDictionary};
use crate::stats::IgnoredFrames;
use crate::sync;
use crate::time::{Duration, Instant};
use crate::wire::cob_id::{CobId, NodeId};
use crate::wire::emcy::EmcyRepr;
use crate::wire::sdo::{AbortCode, Value};

/// Device type 0x1000 of a CiA 402 servo drive.
pub const DEVICE_TYPE: u32 = 0x0002_0192;
/// EMCY inhibit time of a [`DriveNode`].
const EMCY_INHIBIT: Duration = Duration::from_millis(1);
/// Shortest communication cycle period 0x1006 a node accepts (µs).
pub const MIN_CYCLE_PERIOD_US: u32 = 100;
/// Longest communication cycle period 0x1006 a node accepts (µs).
pub const MAX_CYCLE_PERIOD_US: u32 = 1_000_000;
/// Entries of the consumer heartbeat time 0x1016 (sub 1..=this).
pub const HEARTBEAT_CONSUMERS: usize = 2;
/// Error register 0x1001 bit 4: communication error.
const ERROR_REGISTER_COMMUNICATION: u8 = 0x10;
/// Error register 0x1001 bit 0: generic error (set while any error or
/// warning is active).
pub const ERROR_REGISTER_GENERIC: u8 = 0x01;

/// Identity object 0x1018 (sub 1..=4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Identity {
    /// Sub 1: vendor-ID (0 = not registered with CiA).
    pub vendor_id: u32,
    /// Sub 2: product code.
    pub product_code: u32,
    /// Sub 3: revision number (major << 16 | minor).
    pub revision: u32,
    /// Sub 4: serial number.
    pub serial: u32,
}

impl Identity {
    /// The rtarm simulated drive: vendor 0, product code "RSIM"
    /// (0x5253_494D), revision 1.0, serial 0.
    pub const RTARM_SIM: Identity = Identity {
        vendor_id: 0,
        product_code: 0x5253_494D,
        revision: 0x0001_0000,
        serial: 0,
    };

    fn read(&self, sub: u8) -> Result<Value, AbortCode> {
        match sub {
            0 => Ok(Value::u8(4)),
            1 => Ok(Value::u32(self.vendor_id)),
            2 => Ok(Value::u32(self.product_code)),
            3 => Ok(Value::u32(self.revision)),
            4 => Ok(Value::u32(self.serial)),
            _ => Err(AbortCode::NO_SUB),
        }
    }
}

/// The object dictionary of a [`DriveNode`]: communication objects 0x1000,
/// 0x1001, 0x1017, 0x1018, the PDO parameters and the CiA 402 objects of
/// the drive.
#[derive(Debug, Clone)]
pub struct NodeObjects {
    /// PDO communication and mapping parameters.
    pub pdo: PdoObjects,
    /// CiA 402 state machine and profile objects.
    pub drive: Drive,
    /// Identity 0x1018 (read-only over SDO).
    pub identity: Identity,
    heartbeat_ms: u16,
    heartbeat_changed: bool,
    /// Communication cycle period 0x1006 (µs, 0 = not set).
    cycle_period_us: u32,
    /// 0x1016 sub 1..: node id << 16 | consumer time (ms); 0 = unused.
    consumers: [u32; HEARTBEAT_CONSUMERS],
    consumers_changed: bool,
    warning: Option<u16>,
}

impl NodeObjects {
    /// Producer heartbeat time 0x1017 in ms (0 = off).
    pub const fn heartbeat_ms(&self) -> u16 {
        self.heartbeat_ms
    }

    /// Communication cycle period 0x1006 in µs as the master set it (0 =
    /// not set): the time between SYNCs.
    pub const fn cycle_period_us(&self) -> u32 {
        self.cycle_period_us
    }

    /// Consumer heartbeat time 0x1016 entry `i`: the node watched and the
    /// consumer time (ms); `None` when unused (node or time 0).
    pub fn consumer(&self, i: usize) -> Option<(u8, u16)> {
        let v = *self.consumers.get(i)?;
        let (node, ms) = ((v >> 16) as u8, v as u16);
        (node != 0 && ms != 0).then_some((node, ms))
    }

    /// A 0x1016 entry as written: reserved bits clear, a node id 1..=127
    /// when the time is set, no node watched twice.
    fn check_consumer(&self, sub: u8, v: u32) -> Result<(), AbortCode> {
        let (node, ms) = ((v >> 16) as u8, v as u16);
        if v >> 24 != 0 || (ms != 0 && !(1..=127).contains(&node)) {
            return Err(AbortCode::INVALID_VALUE);
        }
        let watched_twice = (0..HEARTBEAT_CONSUMERS)
            .filter(|&i| i + 1 != usize::from(sub))
            .any(|i| self.consumer(i).is_some_and(|(n, _)| n == node));
        if ms != 0 && watched_twice {
            return Err(AbortCode::PARAMETER_INCOMPATIBLE);
        }
        Ok(())
    }

    /// Error register 0x1001: bit 0 (generic) while the drive has an error
    /// code or a warning is active.
    pub fn error_register(&self) -> u8 {
        if self.drive.error_code() != 0 || self.warning.is_some() {
            ERROR_REGISTER_GENERIC
        } else {
            0
        }
    }
}

impl ObjectDictionary for NodeObjects {
    fn read(&mut self, index: u16, sub: u8) -> Result<Value, AbortCode> {
        let value = match index {
            0x1000 => Value::u32(DEVICE_TYPE),
            0x1001 => Value::u8(self.error_register()),
            0x1016 => {
                return match sub {
                    0 => Ok(Value::u8(HEARTBEAT_CONSUMERS as u8)),
                    s => match self.consumers.get(usize::from(s) - 1) {
                        Some(v) => Ok(Value::u32(*v)),
                        None => Err(AbortCode::NO_SUB),
                    },
                };
            }
            0x1006 => Value::u32(self.cycle_period_us),
            0x1017 => Value::u16(self.heartbeat_ms),
            0x1018 => return self.identity.read(sub),
            _ => {
                if let Some(r) = self.pdo.read(index, sub) {
                    return r;
                }
                return self.drive.read(index, sub);
            }
        };
        if sub != 0 {
            return Err(AbortCode::NO_SUB);
        }
        Ok(value)
    }

    fn write(&mut self, index: u16, sub: u8, value: Value) -> Result<(), AbortCode> {
        match index {
            0x1000 | 0x1001 | 0x1018 => {
                self.read(index, sub)?;
                Err(AbortCode::READ_ONLY)
            }
            0x1016 => {
                self.read(index, sub)?;
                if sub == 0 {
                    return Err(AbortCode::READ_ONLY);
                }
                let v = value.as_u32()?;
                self.check_consumer(sub, v)?;
                self.consumers[usize::from(sub) - 1] = v;
                self.consumers_changed = true;
                Ok(())
            }
            0x1006 => {
                self.read(index, sub)?;
                self.cycle_period_us = match value.as_u32()? {
                    us @ (0 | MIN_CYCLE_PERIOD_US..=MAX_CYCLE_PERIOD_US) => us,
                    us if us < MIN_CYCLE_PERIOD_US => return Err(AbortCode::VALUE_TOO_LOW),
                    _ => return Err(AbortCode::VALUE_TOO_HIGH),
                };
                Ok(())
            }
            0x1017 => {
                self.read(index, sub)?;
                self.heartbeat_ms = value.as_u16()?;
                self.heartbeat_changed = true;
                Ok(())
            }
            _ => {
                let NodeObjects { pdo, drive, .. } = self;
                if let Some(r) = pdo.write(index, sub, value, |e| check_mappable(drive, e)) {
                    return r;
                }
                drive.write(index, sub, value)
            }
        }
    }
}

/// One emulated (or embedded) CiA 402 drive on the bus.
#[derive(Debug)]
pub struct DriveNode {
    node: NodeId,
    config: DriveConfig,
    /// NMT slave state.
    pub nmt: nmt::Slave,
    /// Heartbeat producer (period from 0x1017).
    pub heartbeat: heartbeat::Producer,
    /// Expedited SDO server.
    pub sdo: sdo::Server,
    /// SYNC consumer.
    pub sync: sync::Consumer,
    /// EMCY producer.
    pub emcy: emcy::Producer,
    /// The object dictionary.
    pub objects: NodeObjects,
    /// Heartbeat consumers of the 0x1016 entries.
    watch: [Option<heartbeat::Consumer>; HEARTBEAT_CONSUMERS],
    /// Master heartbeats lost and not yet taken ([`DriveNode::take_lost_master`]).
    lost: Option<LostMaster>,
    sync_pending: bool,
    last_error: u16,
    ignored: IgnoredFrames,
}

/// A heartbeat the node consumed timed out (0x1016), and what the drive did
/// about it (0x6007).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LostMaster {
    /// The node whose heartbeat stopped.
    pub producer: u8,
    /// Its consumer time (ms).
    pub consumer_ms: u16,
    /// Abort connection option code 0x6007 applied.
    pub option: i16,
    /// The drive state before and after the reaction.
    pub states: (State, State),
}

/// What [`DriveNode::receive`] did with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handled {
    /// An NMT command (for this node or not).
    Nmt,
    /// A valid SYNC. `applied` latched RPDOs were written; TPDOs are sent
    /// by the next [`DriveNode::poll`] (both only when operational).
    Sync {
        /// Latched RPDOs written to the dictionary at this SYNC.
        applied: usize,
    },
    /// An SDO request to this node (answered by the next poll).
    Sdo,
    /// A heartbeat of a node watched by 0x1016.
    Heartbeat,
    /// A PDO frame while operational (see [`Received`]).
    Pdo(Received),
    /// Anything else: other nodes' frames, PDOs while not operational,
    /// bad SYNCs, unknown ids (counted).
    Ignored,
}

impl DriveNode {
    /// A node in NMT initialising (boot-up at the first poll) with a drive in
    /// "not ready to switch on", heartbeat off, PDOs of the predefined
    /// connection set with empty mappings.
    pub fn new(node: NodeId, config: DriveConfig) -> DriveNode {
        DriveNode {
            node,
            config,
            nmt: nmt::Slave::new(node),
            heartbeat: heartbeat::Producer::new(node, None),
            sdo: sdo::Server::new(node),
            sync: sync::Consumer::new(),
            emcy: emcy::Producer::new(node, EMCY_INHIBIT),
            objects: NodeObjects {
                pdo: PdoObjects::new(node),
                drive: Drive::new(config),
                identity: Identity::RTARM_SIM,
                heartbeat_ms: 0,
                heartbeat_changed: false,
                cycle_period_us: 0,
                consumers: [0; HEARTBEAT_CONSUMERS],
                consumers_changed: false,
                warning: None,
            },
            watch: [None; HEARTBEAT_CONSUMERS],
            lost: None,
            sync_pending: false,
            last_error: 0,
            ignored: IgnoredFrames::default(),
        }
    }

    /// The node id.
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// The CiA 402 drive.
    pub fn drive(&mut self) -> &mut Drive {
        &mut self.objects.drive
    }

    /// Frames with identifiers outside the predefined connection set.
    /// Per-service counters are on the service fields (`sdo.ignored()`, ...).
    pub const fn ignored(&self) -> &IgnoredFrames {
        &self.ignored
    }

    /// Report a drive fault: CiA 402 fault reaction and an EMCY with `code`.
    pub fn set_fault(&mut self, code: u16) {
        self.objects.drive.set_fault(code);
        self.last_error = code;
        self.emcy.report(EmcyRepr {
            error_code: code,
            error_register: self.objects.error_register(),
            vendor: [0; 5],
        });
    }

    /// Raise (`Some(code)`) or clear (`None`) a warning: a condition that
    /// is not a fault, such as the torque limit reached. On a change it
    /// sets statusword bit 7 and error register bit 0 and sends an EMCY
    /// with `code`; clearing the last condition sends EMCY 0x0000 (error
    /// reset) unless the drive has a fault. Repeating the same warning
    /// sends nothing.
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn set_warning(&mut self, code: Option<u16>) {
        if code == self.objects.warning {
            return;
        }
        self.objects.warning = code;
        self.objects.drive.set_warning(code.is_some());
        let error_code = match code {
            Some(c) => c,
            None if self.objects.drive.error_code() != 0 => return,
            None => EmcyRepr::NO_ERROR,
        };
        self.emcy.report(EmcyRepr {
            error_code,
            error_register: self.objects.error_register(),
            vendor: [0; 5],
        });
    }

    /// The active warning, if any.
    pub const fn warning(&self) -> Option<u16> {
        self.objects.warning
    }

    /// The last lost heartbeat (0x1016) and the reaction to it, once.
    pub fn take_lost_master(&mut self) -> Option<LostMaster> {
        self.lost.take()
    }

    /// Set the identity object 0x1018.
    pub fn set_identity(&mut self, identity: Identity) {
        self.objects.identity = identity;
    }

    fn reset(&mut self, reset: Reset) {
        self.objects.pdo = PdoObjects::new(self.node);
        self.objects.heartbeat_ms = 0;
        self.objects.cycle_period_us = 0;
        self.heartbeat.set_period(None);
        self.objects.consumers = [0; HEARTBEAT_CONSUMERS];
        self.watch = [None; HEARTBEAT_CONSUMERS];
        self.sync_pending = false;
        if reset == Reset::Node {
            self.objects.drive = Drive::new(self.config);
            self.objects.warning = None;
            self.last_error = 0;
        }
    }

    /// Offer a frame received from the bus at `now`. A valid SYNC while operational
    /// writes the latched synchronous RPDOs to the dictionary at once and
    /// makes the next [`poll`](Self::poll) send the TPDOs.
    ///
    /// # Real-time
    /// No allocation, no panic; bounded by one SDO access or one RPDO
    /// (≤ 8 object writes), or at a SYNC the latched RPDOs (≤ 32).
    pub fn receive(&mut self, now: Instant, frame: &CanFrame) -> Handled {
        match CobId::classify(frame.id()) {
            CobId::Nmt => {
                self.nmt.receive(frame);
                if let Some(r) = self.nmt.take_reset() {
                    self.reset(r);
                }
                Handled::Nmt
            }
            CobId::Sync => {
                if self.sync.receive(frame).is_none() {
                    return Handled::Ignored;
                }
                let mut applied = 0;
                if self.nmt.pdo_allowed() {
                    let NodeObjects { pdo, drive, .. } = &mut self.objects;
                    applied = pdo.apply_latched(drive);
                    self.sync_pending = true;
                }
                Handled::Sync { applied }
            }
            CobId::SdoRx(n) if n == self.node => {
                if self.nmt.sdo_allowed() {
                    self.sdo.receive(frame, &mut self.objects);
                    Handled::Sdo
                } else {
                    Handled::Ignored
                }
            }
            CobId::Heartbeat(_) => {
                let mut watched = false;
                for c in self.watch.iter_mut().flatten() {
                    if frame.id() == CobId::Heartbeat(c.node()).raw() {
                        // Boot-ups and state changes of the master are not
                        // ours to act on; only its silence is.
                        let _ = c.receive(now, frame);
                        watched = true;
                    }
                }
                if watched {
                    Handled::Heartbeat
                } else {
                    Handled::Ignored
                }
            }
            CobId::Unknown(_) => {
                self.ignored.count(crate::wire::Error::WrongId);
                Handled::Ignored
            }
            _ => {
                if self.nmt.pdo_allowed() {
                    let NodeObjects { pdo, drive, .. } = &mut self.objects;
                    match pdo.receive(frame, drive) {
                        Received::NotMine => Handled::Ignored,
                        r => Handled::Pdo(r),
                    }
                } else {
                    Handled::Ignored
                }
            }
        }
    }

    /// Advance time to `now` and send what is due: boot-up, TPDOs after a
    /// SYNC, SDO response, EMCY, heartbeat. Stops at the first bus error
    /// (what was not sent is retried on the next poll, except TPDOs of a
    /// SYNC, which are dropped like a real drive that missed its slot).
    ///
    /// # Real-time
    /// No allocation, no panic; at most 8 `try_send`.
    pub fn poll<B: CanBus + ?Sized>(&mut self, now: Instant, bus: &mut B) -> Result<(), BusError> {
        self.nmt.poll(bus)?;
        if self.objects.heartbeat_changed {
            self.objects.heartbeat_changed = false;
            let ms = u64::from(self.objects.heartbeat_ms);
            self.heartbeat.set_period(Some(Duration::from_millis(ms)));
        }
        self.watch_heartbeats(now);
        self.objects.drive.poll(now);
        let error = self.objects.drive.error_code();
        if error == 0 && self.last_error != 0 && self.objects.drive.state() != State::Fault {
            // Fault reset: EMCY error reset, or the warning still active.
            self.emcy.report(EmcyRepr {
                error_code: self.objects.warning.unwrap_or(EmcyRepr::NO_ERROR),
                error_register: self.objects.error_register(),
                vendor: [0; 5],
            });
        }
        self.last_error = error;
        if core::mem::take(&mut self.sync_pending) {
            let NodeObjects { pdo, drive, .. } = &mut self.objects;
            pdo.on_sync(drive, bus)?;
        }
        self.sdo.poll(bus)?;
        self.emcy.poll(now, bus)?;
        self.heartbeat.poll(now, self.nmt.heartbeat_state(), bus)?;
        Ok(())
    }
}

impl DriveNode {
    /// The heartbeat consumers of 0x1016: rebuilt when it was written
    /// (monitoring starts at the producer's first heartbeat, CiA 301); a
    /// timeout runs the drive's abort connection reaction (0x6007) and
    /// sends EMCY 0x8130 unless that reaction is a fault, which sends it.
    fn watch_heartbeats(&mut self, now: Instant) {
        if core::mem::take(&mut self.objects.consumers_changed) {
            for (i, w) in self.watch.iter_mut().enumerate() {
                *w = self.objects.consumer(i).and_then(|(node, ms)| {
                    let node = NodeId::new(node).ok()?;
                    Some(heartbeat::Consumer::new(
                        node,
                        Duration::from_millis(u64::from(ms)),
                    ))
                });
            }
        }
        for i in 0..HEARTBEAT_CONSUMERS {
            let Some(c) = &mut self.watch[i] else {
                continue;
            };
            if c.poll(now) != Some(heartbeat::HeartbeatEvent::Timeout) {
                continue;
            }
            let (producer, consumer_ms) = self.objects.consumer(i).unwrap_or_default();
            let drive = &mut self.objects.drive;
            let before = drive.state();
            let option = drive.abort_connection_option();
            drive.abort_connection();
            let after = drive.state();
            if option == 1 {
                self.last_error = ds402::ABORT_CONNECTION_FAULT;
            }
            self.emcy.report(EmcyRepr {
                error_code: ds402::ABORT_CONNECTION_FAULT,
                error_register: self.objects.error_register() | ERROR_REGISTER_COMMUNICATION,
                vendor: [0; 5],
            });
            self.lost = Some(LostMaster {
                producer,
                consumer_ms,
                option,
                states: (before, after),
            });
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::bus::{MemoryBus, Slot};
    use crate::ds402::{SW_INTERNAL_LIMIT, SW_WARNING, index};
    use crate::wire::sdo::{Mux, SdoRequest};

    fn sdo(node: &mut DriveNode, bus: &mut MemoryBus<'_>, req: SdoRequest) -> CanFrame {
        node.receive(Instant::ZERO, &req.to_frame(node.node()));
        node.poll(Instant::ZERO, bus).unwrap();
        bus.take_sent().unwrap().0
    }

    fn write(node: &mut DriveNode, bus: &mut MemoryBus<'_>, index: u16, sub: u8, value: Value) {
        let f = sdo(
            node,
            bus,
            SdoRequest::Download {
                mux: Mux::new(index, sub),
                value,
            },
        );
        assert_eq!(
            f.data()[0],
            0x60,
            "download {index:#06x}:{sub} acknowledged: {f:?}"
        );
    }

    #[test]
    fn identity_and_error_register_objects() {
        let (mut tx, mut rx) = ([Slot::default(); 8], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut node = DriveNode::new(NodeId::new(4).unwrap(), DriveConfig::default());
        node.set_identity(Identity {
            serial: 0x0102_0304,
            ..Identity::RTARM_SIM
        });
        node.poll(Instant::ZERO, &mut bus).unwrap();
        assert_eq!(bus.take_sent().unwrap().0, CanFrame::new(0x704, &[0]).unwrap());
        let up = |sub| SdoRequest::Upload {
            mux: Mux::new(0x1018, sub),
        };
        // Golden bytes: 0x43 = 4-byte upload reply, index LE, sub, value LE.
        assert_eq!(
            sdo(&mut node, &mut bus, up(0)).data(),
            &[0x4F, 0x18, 0x10, 0, 4, 0, 0, 0]
        );
        assert_eq!(
            sdo(&mut node, &mut bus, up(2)).data(),
            &[0x43, 0x18, 0x10, 2, 0x4D, 0x49, 0x53, 0x52]
        );
        assert_eq!(
            sdo(&mut node, &mut bus, up(4)).data(),
            &[0x43, 0x18, 0x10, 4, 0x04, 0x03, 0x02, 0x01]
        );
        // Sub 5 does not exist; identity is read-only.
        assert_eq!(
            sdo(&mut node, &mut bus, up(5)).data(),
            &[0x80, 0x18, 0x10, 5, 0x11, 0, 0x09, 0x06]
        );
        let w = SdoRequest::Download {
            mux: Mux::new(0x1018, 4),
            value: Value::u32(1),
        };
        assert_eq!(
            sdo(&mut node, &mut bus, w).data(),
            &[0x80, 0x18, 0x10, 4, 0x02, 0, 0x01, 0x06]
        );
        // Max torque 0x6072 reads back the config default and is writable.
        let mt = SdoRequest::Upload {
            mux: Mux::new(index::MAX_TORQUE, 0),
        };
        assert_eq!(
            sdo(&mut node, &mut bus, mt).data(),
            &[0x4B, 0x72, 0x60, 0, 0xB8, 0x0B, 0, 0]
        );
        write(&mut node, &mut bus, index::MAX_TORQUE, 0, Value::u16(1500));
        assert_eq!(node.drive().max_torque_permille(), 1500);
    }

    /// CiA 301 synchronous RPDO: a controlword sent after SYNC k is acted
    /// on at SYNC k+1, before that SYNC's TPDO is built.
    #[test]
    fn synchronous_rpdo_takes_effect_at_next_sync_before_tpdo() {
        let (mut tx, mut rx) = ([Slot::default(); 16], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut node = DriveNode::new(NodeId::new(2).unwrap(), DriveConfig::default());
        node.poll(Instant::ZERO, &mut bus).unwrap();
        bus.take_sent();
        // RPDO1 = controlword, TPDO1 = statusword (predefined ids, type 1).
        write(&mut node, &mut bus, 0x1400, 1, Value::u32(0x8000_0202));
        write(&mut node, &mut bus, 0x1600, 1, Value::u32(0x6040_0010));
        write(&mut node, &mut bus, 0x1600, 0, Value::u8(1));
        write(&mut node, &mut bus, 0x1400, 1, Value::u32(0x202));
        write(&mut node, &mut bus, 0x1800, 1, Value::u32(0x8000_0182));
        write(&mut node, &mut bus, 0x1A00, 1, Value::u32(0x6041_0010));
        write(&mut node, &mut bus, 0x1A00, 0, Value::u8(1));
        write(&mut node, &mut bus, 0x1800, 1, Value::u32(0x182));
        // Not operational: RPDOs and SYNCs do nothing.
        let rpdo = CanFrame::new(0x202, &[0x06, 0x00]).unwrap();
        let sync = CanFrame::new(0x080, &[]).unwrap();
        assert_eq!(node.receive(Instant::ZERO, &rpdo), Handled::Ignored);
        assert_eq!(node.receive(Instant::ZERO, &sync), Handled::Sync { applied: 0 });
        node.poll(Instant::ZERO, &mut bus).unwrap();
        assert_eq!(bus.pending_tx(), 0);
        node.receive(Instant::ZERO, &CanFrame::new(0x000, &[0x01, 0x02]).unwrap());

        assert_eq!(
            node.receive(Instant::ZERO, &rpdo),
            Handled::Pdo(Received::Latched(crate::wire::cob_id::PdoNumber::P1))
        );
        assert_eq!(
            node.drive().state(),
            State::SwitchOnDisabled,
            "latched, not applied"
        );
        assert_eq!(node.receive(Instant::ZERO, &sync), Handled::Sync { applied: 1 });
        assert_eq!(node.drive().state(), State::ReadyToSwitchOn);
        node.poll(Instant::ZERO, &mut bus).unwrap();
        // TPDO of this SYNC already shows ready to switch on (0x21 | remote | voltage).
        assert_eq!(
            bus.take_sent().unwrap().0,
            CanFrame::new(0x182, &[0x31, 0x02]).unwrap()
        );
        // A second RPDO before the SYNC replaces the first.
        node.receive(Instant::ZERO, &CanFrame::new(0x202, &[0x07, 0x00]).unwrap());
        node.receive(Instant::ZERO, &CanFrame::new(0x202, &[0x0F, 0x00]).unwrap());
        assert_eq!(node.receive(Instant::ZERO, &sync), Handled::Sync { applied: 1 });
        assert_eq!(node.drive().state(), State::OperationEnabled);
        // No new RPDO: nothing applied at the next SYNC.
        assert_eq!(node.receive(Instant::ZERO, &sync), Handled::Sync { applied: 0 });
    }

    #[test]
    fn warning_sets_bits_and_sends_emcy_once() {
        let (mut tx, mut rx) = ([Slot::default(); 16], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut node = DriveNode::new(NodeId::new(3).unwrap(), DriveConfig::default());
        node.poll(Instant::ZERO, &mut bus).unwrap();
        bus.take_sent();
        node.set_warning(Some(0x8311));
        node.set_warning(Some(0x8311));
        node.drive().set_internal_limit(true);
        let sw = node.drive().statusword();
        assert_eq!(
            sw & (SW_WARNING | SW_INTERNAL_LIMIT),
            SW_WARNING | SW_INTERNAL_LIMIT
        );
        assert_eq!(
            State::from_statusword(sw),
            State::SwitchOnDisabled,
            "a warning is not a state"
        );
        assert_eq!(node.objects.error_register(), ERROR_REGISTER_GENERIC);
        node.poll(Instant::from_millis(1), &mut bus).unwrap();
        assert_eq!(
            bus.take_sent().unwrap().0,
            CanFrame::new(0x083, &[0x11, 0x83, 0x01, 0, 0, 0, 0, 0]).unwrap()
        );
        assert_eq!(bus.pending_tx(), 0, "the repeated warning sends nothing");
        node.set_warning(None);
        node.poll(Instant::from_millis(3), &mut bus).unwrap();
        assert_eq!(bus.take_sent().unwrap().0, CanFrame::new(0x083, &[0; 8]).unwrap());
        assert_eq!(node.drive().statusword() & SW_WARNING, 0);
        assert_eq!(node.objects.error_register(), 0);

        // A warning cleared while in fault sends no error reset; the fault
        // reset later does.
        node.set_warning(Some(0x8311));
        node.set_fault(0x2310);
        node.set_warning(None);
        node.poll(Instant::from_millis(5), &mut bus).unwrap();
        node.poll(Instant::from_millis(7), &mut bus).unwrap();
        let codes: [u16; 2] = core::array::from_fn(|_| {
            let f = bus.take_sent().unwrap().0;
            u16::from_le_bytes([f.data()[0], f.data()[1]])
        });
        assert_eq!(codes, [0x8311, 0x2310]);
        assert_eq!(bus.pending_tx(), 0);
        node.drive().set_controlword(0x80);
        node.poll(Instant::from_millis(9), &mut bus).unwrap();
        assert_eq!(bus.take_sent().unwrap().0, CanFrame::new(0x083, &[0; 8]).unwrap());
    }

    /// CiA 301 consumer + CiA 402 0x6007: the drive watches the master's
    /// heartbeat from its first one on and quick-stops by itself when it
    /// stops, with EMCY 0x8130; heartbeats that go on never trigger it.
    #[test]
    fn lost_master_heartbeat_quick_stops_the_drive() {
        let (mut tx, mut rx) = ([Slot::default(); 16], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut node = DriveNode::new(NodeId::new(2).unwrap(), DriveConfig::default());
        node.poll(Instant::ZERO, &mut bus).unwrap();
        bus.take_sent();
        // Master node 127, consumer time 30 ms; reaction: quick stop.
        write(&mut node, &mut bus, 0x1016, 1, Value::u32(0x007F_001E));
        write(
            &mut node,
            &mut bus,
            index::ABORT_CONNECTION_OPTION,
            0,
            Value::i16(3),
        );
        for cw in [0x06, 0x0F] {
            node.drive().set_controlword(cw);
        }
        assert_eq!(node.drive().state(), State::OperationEnabled);
        let master = CanFrame::new(0x77F, &[0x05]).unwrap();
        // Not armed before the first heartbeat: silence alone does nothing.
        node.poll(Instant::from_millis(100), &mut bus).unwrap();
        assert_eq!(node.drive().state(), State::OperationEnabled);
        for ms in (100..=400).step_by(20) {
            let now = Instant::from_millis(ms);
            assert_eq!(node.receive(now, &master), Handled::Heartbeat);
            node.poll(now, &mut bus).unwrap();
        }
        assert_eq!(node.drive().state(), State::OperationEnabled, "beating");
        assert_eq!(bus.pending_tx(), 0);
        // Another node's heartbeat does not count for the master's.
        let other = CanFrame::new(0x703, &[0x05]).unwrap();
        assert_eq!(node.receive(Instant::from_millis(420), &other), Handled::Ignored);
        node.poll(Instant::from_millis(430), &mut bus).unwrap();
        assert_eq!(node.drive().state(), State::OperationEnabled, "30 ms not passed");
        node.poll(Instant::from_micros(430_001), &mut bus).unwrap();
        assert_eq!(node.drive().state(), State::QuickStopActive);
        assert_eq!(
            bus.take_sent().unwrap().0,
            CanFrame::new(0x082, &[0x30, 0x81, 0x10, 0, 0, 0, 0, 0]).unwrap()
        );
        assert_eq!(
            node.take_lost_master(),
            Some(LostMaster {
                producer: 127,
                consumer_ms: 30,
                option: 3,
                states: (State::OperationEnabled, State::QuickStopActive),
            })
        );
        assert_eq!(node.take_lost_master(), None, "taken once");
        // The quick stop ends in switch on disabled (0x605A = 2).
        node.poll(Instant::from_millis(445), &mut bus).unwrap();
        assert_eq!(node.drive().state(), State::SwitchOnDisabled);
    }

    #[test]
    fn abort_connection_options_and_consumer_entries() {
        let (mut tx, mut rx) = ([Slot::default(); 16], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut node = DriveNode::new(NodeId::new(5).unwrap(), DriveConfig::default());
        node.poll(Instant::ZERO, &mut bus).unwrap();
        bus.take_sent();
        let abort = |node: &mut DriveNode, bus: &mut MemoryBus<'_>, index, sub, value| {
            let f = sdo(
                node,
                bus,
                SdoRequest::Download {
                    mux: Mux::new(index, sub),
                    value,
                },
            );
            assert_eq!(f.data()[0], 0x80, "{index:#06x}:{sub} refused");
            u32::from_le_bytes([f.data()[4], f.data()[5], f.data()[6], f.data()[7]])
        };
        // Sub 0 is the entry count, read-only; reserved bits, node 0 and a
        // node watched twice are refused; a cleared entry is fine.
        assert_eq!(abort(&mut node, &mut bus, 0x1016, 0, Value::u8(1)), 0x0601_0002);
        assert_eq!(
            abort(&mut node, &mut bus, 0x1016, 1, Value::u32(0x0100_0010)),
            0x0609_0030
        );
        assert_eq!(
            abort(&mut node, &mut bus, 0x1016, 1, Value::u32(0x0000_0010)),
            0x0609_0030
        );
        assert_eq!(abort(&mut node, &mut bus, 0x1016, 3, Value::u32(0)), 0x0609_0011);
        write(&mut node, &mut bus, 0x1016, 1, Value::u32(0x0001_0064));
        assert_eq!(
            abort(&mut node, &mut bus, 0x1016, 2, Value::u32(0x0001_0032)),
            0x0604_0043
        );
        write(&mut node, &mut bus, 0x1016, 1, Value::u32(0x0001_0032));
        write(&mut node, &mut bus, 0x1016, 2, Value::u32(0));
        assert_eq!(node.objects.consumer(0), Some((1, 50)));
        assert_eq!(node.objects.consumer(1), None);
        assert_eq!(
            abort(
                &mut node,
                &mut bus,
                index::ABORT_CONNECTION_OPTION,
                0,
                Value::i16(4)
            ),
            0x0609_0030
        );
        // Option 1 (the default): fault 0x8130; option 2: voltage off.
        for (option, state) in [
            (1, State::Fault),
            (2, State::SwitchOnDisabled),
            (0, State::OperationEnabled),
        ] {
            let mut d = Drive::new(DriveConfig {
                abort_connection_option: option,
                ..DriveConfig::default()
            });
            d.poll(Instant::ZERO);
            for cw in [0x06, 0x0F] {
                d.set_controlword(cw);
            }
            assert_eq!(d.abort_connection(), option != 0, "option {option}");
            d.poll(Instant::from_millis(1));
            assert_eq!(d.state(), state, "option {option}");
        }
    }
}
