//! A complete drive-side CANopen node: NMT slave with boot-up, heartbeat
//! producer (0x1017), expedited SDO server, RPDO/TPDO with SDO-configurable
//! mapping, SYNC consumer, EMCY producer and the CiA 402 [`Drive`] — what
//! the simulator runs per emulated axis, and what the scenario tests drive
//! the master side against.

use crate::bus::{BusError, CanBus};
use crate::ds402::{Drive, DriveConfig, State};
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

/// The object dictionary of a [`DriveNode`]: communication objects 0x1000,
/// 0x1001, 0x1017, the PDO parameters and the CiA 402 objects of the drive.
#[derive(Debug, Clone)]
pub struct NodeObjects {
    /// PDO communication and mapping parameters.
    pub pdo: PdoObjects,
    /// CiA 402 state machine and profile objects.
    pub drive: Drive,
    heartbeat_ms: u16,
    heartbeat_changed: bool,
}

impl NodeObjects {
    /// Producer heartbeat time 0x1017 in ms (0 = off).
    pub const fn heartbeat_ms(&self) -> u16 {
        self.heartbeat_ms
    }

    fn error_register(&self) -> u8 {
        u8::from(self.drive.error_code() != 0)
    }
}

impl ObjectDictionary for NodeObjects {
    fn read(&mut self, index: u16, sub: u8) -> Result<Value, AbortCode> {
        let value = match index {
            0x1000 => Value::u32(DEVICE_TYPE),
            0x1001 => Value::u8(self.error_register()),
            0x1017 => Value::u16(self.heartbeat_ms),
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
            0x1000 | 0x1001 => {
                self.read(index, sub)?;
                Err(AbortCode::READ_ONLY)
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
    sync_pending: bool,
    last_error: u16,
    ignored: IgnoredFrames,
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
                heartbeat_ms: 0,
                heartbeat_changed: false,
            },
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
            error_register: 0x01,
            vendor: [0; 5],
        });
    }

    fn reset(&mut self, reset: Reset) {
        self.objects.pdo = PdoObjects::new(self.node);
        self.objects.heartbeat_ms = 0;
        self.heartbeat.set_period(None);
        self.sync_pending = false;
        if reset == Reset::Node {
            self.objects.drive = Drive::new(self.config);
        }
    }

    /// Offer a frame received from the bus.
    ///
    /// # Real-time
    /// No allocation, no panic; bounded by one SDO access or one RPDO
    /// (≤ 8 object writes).
    pub fn receive(&mut self, frame: &CanFrame) {
        match CobId::classify(frame.id()) {
            CobId::Nmt => {
                self.nmt.receive(frame);
                if let Some(r) = self.nmt.take_reset() {
                    self.reset(r);
                }
            }
            CobId::Sync => {
                if self.sync.receive(frame).is_some() && self.nmt.pdo_allowed() {
                    self.sync_pending = true;
                }
            }
            CobId::SdoRx(n) if n == self.node => {
                if self.nmt.sdo_allowed() {
                    self.sdo.receive(frame, &mut self.objects);
                }
            }
            CobId::Unknown(_) => self.ignored.count(crate::wire::Error::WrongId),
            _ => {
                if self.nmt.pdo_allowed() {
                    let NodeObjects { pdo, drive, .. } = &mut self.objects;
                    let _: Received = pdo.receive(frame, drive);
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
        self.objects.drive.poll(now);
        let error = self.objects.drive.error_code();
        if error == 0 && self.last_error != 0 && self.objects.drive.state() != State::Fault {
            self.emcy.report(EmcyRepr {
                error_code: EmcyRepr::NO_ERROR,
                error_register: 0,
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
