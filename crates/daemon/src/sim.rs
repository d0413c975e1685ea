//! The in-process transport of `rtarmd --sim`: the drive bank of rtarm-sim
//! (the same emulated CiA 402 drives and plant, [`rtarm_drives`]) served in a
//! thread of its own, and in place of each SocketCAN interface of the
//! daemon file a [`SimBus`]: two wait-free frame rings ([`rtrb`]) to and
//! from that thread. Bring-up, the RT loop and every safety check are the
//! ones that run over CAN; only the wire is memory. For machines without
//! CAN and for the latency benchmark.
//!
//! Like rtarm-sim, the plant advances one period (0x1006, written by
//! rtarmd) per SYNC, from q = 0 at rest; the drives' heartbeats, SDO and
//! NMT run on the wall clock. A SYNC reaches the drives once per cycle (the
//! first interface's), and each drive's frames go back on its own
//! interface.

use crate::clock::Clock;
use crate::config::HiConfig;
use rtarm_canopen::bus::{BusError, CanBus, Slot};
use rtarm_canopen::frame::CanFrame;
use rtarm_canopen::time::Instant;
use rtarm_core::dynamics::Dynamics;
use rtarm_drives::arm::{self, DriveOptions};
use rtarm_drives::faults::{FaultyBus, FrameFaults};
use rtarm_drives::{BankConfig, DriveBank, DrivesError};
use rtarm_plant::Plant;
use std::sync::atomic::{AtomicBool, Ordering};

/// Frames each ring holds (a cycle of a 6-axis arm needs about 20).
pub const RING: usize = 512;

/// How long the drives' thread sleeps when no frame is waiting.
pub const IDLE: std::time::Duration = std::time::Duration::from_micros(20);

/// The SYNC identifier (CiA 301 default).
const SYNC_ID: u16 = 0x080;

/// rtarmd's end of one simulated interface; frames stamped on `C` (the wall
/// clock in rtarmd, a test's own time in the tests).
#[derive(Debug)]
pub struct SimBus<C> {
    to_drives: rtrb::Producer<Slot>,
    from_drives: rtrb::Consumer<Slot>,
    clock: C,
}

impl<C: Clock> CanBus for SimBus<C> {
    fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        self.to_drives
            .push((*frame, self.clock.now()))
            .map_err(|_| BusError::Full)
    }

    fn try_recv(&mut self) -> Result<Option<(CanFrame, Instant)>, BusError> {
        Ok(self.from_drives.pop().ok())
    }

    fn stamp_now(&self) -> Option<Instant> {
        Some(self.clock.now())
    }
}

impl<C: Clock> crate::rt::WaitFrames for SimBus<C> {}

/// The drives' end of every simulated interface.
#[derive(Debug)]
pub struct Wire<C> {
    from_master: Vec<rtrb::Consumer<Slot>>,
    to_master: Vec<rtrb::Producer<Slot>>,
    /// The interface of each node id (index: node id).
    bus_of_node: [u8; 128],
    clock: C,
    /// Frames the master could not be given (its ring full).
    lost: u64,
}

impl<C: Clock> CanBus for Wire<C> {
    /// To the interface of the node that sends it (the low 7 bits of every
    /// identifier a drive sends).
    fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let bus = usize::from(self.bus_of_node[usize::from(frame.id() & 0x7F)]);
        let at = self.clock.now();
        match self.to_master.get_mut(bus).map(|r| r.push((*frame, at))) {
            Some(Ok(())) => Ok(()),
            _ => {
                self.lost += 1;
                Err(BusError::Full)
            }
        }
    }

    /// What the master sent, the first interface first; a SYNC only from it.
    fn try_recv(&mut self) -> Result<Option<(CanFrame, Instant)>, BusError> {
        for (b, ring) in self.from_master.iter_mut().enumerate() {
            while let Ok((frame, at)) = ring.pop() {
                if b == 0 || frame.id() != SYNC_ID {
                    return Ok(Some((frame, at)));
                }
            }
        }
        Ok(None)
    }

    fn stamp_now(&self) -> Option<Instant> {
        Some(self.clock.now())
    }
}

/// One [`SimBus`] per interface of `hi` and the drives' [`Wire`], stamping
/// frames on `clock`.
pub fn connect<C: Clock + Clone>(hi: &HiConfig, clock: C) -> (Vec<SimBus<C>>, Wire<C>) {
    let mut bus_of_node = [0u8; 128];
    for a in &hi.axes {
        bus_of_node[usize::from(a.node.raw())] = u8::try_from(a.bus).unwrap_or(0);
    }
    let mut buses = Vec::new();
    let (mut from_master, mut to_master) = (Vec::new(), Vec::new());
    for _ in &hi.buses {
        let (to_drives, rx) = rtrb::RingBuffer::new(RING);
        let (tx, from_drives) = rtrb::RingBuffer::new(RING);
        buses.push(SimBus {
            to_drives,
            from_drives,
            clock: clock.clone(),
        });
        from_master.push(rx);
        to_master.push(tx);
    }
    let wire = Wire {
        from_master,
        to_master,
        bus_of_node,
        clock,
        lost: 0,
    };
    (buses, wire)
}

/// The drives of `hi`'s axes on a plant of dynamics `truth`, at rest at
/// q = 0, as rtarm-sim builds them from the same arm file.
pub fn drive_bank<const N: usize, D: Dynamics<N>>(
    hi: &HiConfig,
    truth: D,
) -> Result<DriveBank<N, D>, DrivesError> {
    let nodes: Vec<_> = hi.axes.iter().map(|a| a.node).collect();
    let options = DriveOptions {
        counts_per_rev: hi.counts_per_rev,
        rated_torque: None,
    };
    let setup = arm::setup(&hi.arm, &nodes, options)?;
    let plant = Plant::new(truth, arm::plant_config::<N>(&setup)?);
    let config = BankConfig {
        period: hi.period.total_micros() as f64 * 1e-6,
        faults: Vec::new(),
        q0: vec![0.0; N],
    };
    DriveBank::new(plant, setup.axes, config)
}

/// What the drives' thread saw, at its end.
#[derive(Debug, Clone)]
pub struct Served {
    /// SYNCs the plant stepped on, and the simulated time they make.
    pub syncs: u64,
    /// Simulated time (s).
    pub time: f64,
    /// Each drive's node id and CiA 402 state, read from the drive.
    pub states: Vec<(u8, rtarm_canopen::ds402::State)>,
    /// Frames the master's rings had no room for.
    pub lost: u64,
}

/// The drive bank on the drives' end of the rings.
#[derive(Debug)]
pub struct SimDrives<const N: usize, D, C> {
    bank: DriveBank<N, D>,
    wire: FaultyBus<Wire<C>>,
}

impl<const N: usize, D: Dynamics<N>, C: Clock> SimDrives<N, D, C> {
    /// `bank` on `wire`.
    pub fn new(bank: DriveBank<N, D>, wire: Wire<C>) -> Self {
        SimDrives {
            bank,
            wire: FaultyBus::new(wire, FrameFaults::NONE),
        }
    }

    /// Every frame the master sent since the last step, then the drives'
    /// time-driven work (heartbeats, EMCY), their events printed; whether
    /// there was no frame.
    pub fn step(&mut self) -> bool {
        let mut idle = true;
        while let Ok(Some((frame, _))) = self.wire.inner().try_recv() {
            idle = false;
            let now = self.wire.inner().clock.now();
            self.bank.receive(now, &frame, &mut self.wire);
        }
        let now = self.wire.inner().clock.now();
        self.bank.poll(now, &mut self.wire);
        for event in self.bank.take_events() {
            println!("rtarmd --sim: drives: {event}");
        }
        idle
    }

    /// The drive bank (its plant, its drives).
    pub fn bank_mut(&mut self) -> &mut DriveBank<N, D> {
        &mut self.bank
    }

    /// What the drives saw, read from them.
    pub fn served(&mut self) -> Served {
        let states = self
            .bank
            .nodes_mut()
            .iter_mut()
            .map(|n| (n.node().raw(), n.drive().state()))
            .collect();
        Served {
            syncs: self.bank.syncs(),
            time: self.bank.time(),
            states,
            lost: self.wire.inner().lost,
        }
    }
}

/// Serves `drives` until `stop`, sleeping [`IDLE`] when no frame came.
pub fn serve<const N: usize, D: Dynamics<N>, C: Clock>(
    mut drives: SimDrives<N, D, C>,
    stop: &AtomicBool,
) -> Served {
    while !stop.load(Ordering::Acquire) {
        if drives.step() {
            std::thread::sleep(IDLE);
        }
    }
    drives.served()
}
