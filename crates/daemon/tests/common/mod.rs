//! An in-process test rig: the palletizer's three emulated CiA 402 drives
//! (rtarm-drives' drive bank, the same drives `rtarm-sim` runs on vcan),
//! stepping the plant one period per SYNC. At 1 ms three axes do not fit
//! one 1 Mbit/s bus (docs/safety.md, the bus budget), so the master has two
//! `MemoryBus`es as in [`palletizer_config`]: nodes 1 and 2 on the first,
//! node 3 on the second. The drives share one wire; what each master bus
//! sent reaches them (a SYNC once: the first bus's, so the plant steps once
//! per cycle), and each drive's frames go back on its own bus.
#![allow(dead_code)]

use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::{CanBus, MemoryBus, Slot};
use rtarm_canopen::ds402::State;
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::wire::cob_id::NodeId;
use rtarm_core::control::ControlLaw;
use rtarm_core::control::{Scheme, VoltageDrive};
use rtarm_core::dynamics::Dynamics;
use rtarm_daemon::bringup::{BringupError, BringupStatus};
use rtarm_daemon::config::{self, HiConfig};
use rtarm_daemon::{Controller, CycleReport, Mode, StopCause};
use rtarm_drives::arm::{self, DriveOptions};
use rtarm_drives::faults::{FaultyBus, FrameFaults};
use rtarm_drives::{BankConfig, DriveBank};
use rtarm_plant::Plant;
use std::path::Path;

fn leak(n: usize) -> &'static mut [Slot] {
    Box::leak(vec![Slot::default(); n].into_boxed_slice())
}

pub fn palletizer_config(extra: &str) -> HiConfig {
    palletizer_config_with("ct", extra)
}

/// [`palletizer_config`] under `scheme`.
pub fn palletizer_config_with(scheme: &str, extra: &str) -> HiConfig {
    let text = format!(
        "arm = \"arms/palletizer.toml\"\nperiod_ms = 1.0\nscheme = \"{scheme}\"\n{extra}\n[[bus]]\niface = \"mem0\"\nnodes = [1, 2]\n[[bus]]\niface = \"mem1\"\nnodes = [3]\n"
    );
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/test.toml");
    config::parse(&text, &path, &config::RunOptions::default()).unwrap()
}

/// The palletizer's served dynamics: its customized code.
pub type Dyn = rtarm_core::customized::Selected<3, rtarm_core::customized::CustomizedArm3>;

/// What rtarmd builds from `hi`: the setup stage's law and model.
pub fn palletizer_setup(hi: &HiConfig) -> rtarm_config::setup::Setup<3, Dyn> {
    rtarm_config::setup::build_as::<3, Dyn>(&hi.arm, &hi.spec, "the palletizer (3 joints, generated code)")
        .unwrap()
}

pub struct Rig {
    pub bank: DriveBank<3, Dyn>,
    /// The rated torques the drives report (0x6076, mN·m).
    pub rated_torque_mnm: [u32; 3],
    /// The master's two buses (nodes 1, 2 on the first; 3 on the second).
    pub masters: [MemoryBus<'static>; 2],
    pub wire: FaultyBus<MemoryBus<'static>>,
    pub now: Instant,
    /// Frames of this node never reach the master.
    pub mute: Option<u8>,
    /// This node's SDO answers never reach the master.
    pub mute_sdo: Option<u8>,
    /// The master's first bus sends nothing: its transmit queue fills.
    pub jam: bool,
    /// The drives' frames reach the master stamped just before the SYNC
    /// that made them (as if left over from the previous SYNC).
    pub stale: bool,
    /// This node answers an upload of supported drive modes 0x6502 with
    /// these modes instead (a drive that lacks some).
    pub supported_modes: Option<(u8, u32)>,
    /// Every heartbeat on the wire: the node and when (rtarmd's once, as
    /// its first bus sent it).
    pub beats: Vec<(u8, Instant)>,
}

impl Rig {
    /// The palletizer's drives as nodes 1, 2, 3, the arm at rest at `q0`.
    pub fn palletizer(hi: &HiConfig, q0: [f64; 3]) -> Rig {
        let nodes: Vec<NodeId> = hi.axes.iter().map(|a| a.node).collect();
        let options = DriveOptions {
            counts_per_rev: hi.counts_per_rev,
            rated_torque: None,
        };
        let setup = arm::setup(&hi.arm, &nodes, options).unwrap();
        let rated_torque_mnm = core::array::from_fn(|i| setup.axes[i].rated_torque_mnm);
        let plant = Plant::new(
            palletizer_setup(hi).truth,
            arm::plant_config::<3>(&setup).unwrap(),
        );
        let config = BankConfig {
            period: hi.period.total_micros() as f64 * 1e-6,
            faults: Vec::new(),
            q0: q0.to_vec(),
        };
        let mut rig = Rig {
            bank: DriveBank::new(plant, setup.axes, config).unwrap(),
            rated_torque_mnm,
            masters: [
                MemoryBus::new(leak(64), leak(64)),
                MemoryBus::new(leak(64), leak(64)),
            ],
            wire: FaultyBus::new(MemoryBus::new(leak(64), leak(64)), FrameFaults::NONE),
            now: Instant::ZERO,
            mute: None,
            mute_sdo: None,
            jam: false,
            stale: false,
            supported_modes: None,
            beats: Vec::new(),
        };
        // Boot-up: NMT initialising → pre-operational.
        rig.exchange();
        rig
    }

    /// Master → drives, drives act (a SYNC runs the plant step), drives →
    /// master.
    pub fn exchange(&mut self) {
        for (b, master) in self.masters.iter_mut().enumerate() {
            if b == 0 && self.jam {
                continue;
            }
            while let Some((f, t)) = master.take_sent() {
                if b == 0 && (0x701..=0x77F).contains(&f.id()) {
                    self.beats.push(((f.id() - 0x700) as u8, t));
                }
                // One SYNC per cycle for the shared wire.
                if b == 0 || f.id() != 0x080 {
                    self.wire.inner().inject(f, t).unwrap();
                }
            }
        }
        self.wire.inner().set_time(self.now);
        while let Ok(Some((f, _))) = self.wire.inner().try_recv() {
            self.bank.receive(self.now, &f, &mut self.wire);
        }
        self.bank.poll(self.now, &mut self.wire);
        while let Some((f, t)) = self.wire.inner().take_sent() {
            let node = f.id() & 0x7F;
            if (0x701..=0x77F).contains(&f.id()) {
                self.beats.push((node as u8, t));
            }
            if self.mute.is_some_and(|n| node == u16::from(n))
                || self.mute_sdo.is_some_and(|n| f.id() == 0x580 + u16::from(n))
            {
                continue;
            }
            let f = self.rewrite_modes(f);
            let t = if self.stale {
                Instant::from_micros(t.total_micros().saturating_sub(1))
            } else {
                t
            };
            self.masters[usize::from(node == 3)].inject(f, t).unwrap();
        }
    }

    /// `f`, or the SDO upload reply of 0x6502 with [`Rig::supported_modes`].
    fn rewrite_modes(&self, f: CanFrame) -> CanFrame {
        let Some((node, modes)) = self.supported_modes else {
            return f;
        };
        // Expedited 4-byte upload reply (0x43) of 0x6502 sub 0.
        if f.id() != 0x580 + u16::from(node) || f.data().get(..4) != Some(&[0x43, 0x02, 0x65, 0x00]) {
            return f;
        }
        let mut data = [0u8; 8];
        data[..4].copy_from_slice(&f.data()[..4]);
        data[4..].copy_from_slice(&modes.to_le_bytes());
        CanFrame::new(f.id(), &data).unwrap()
    }

    pub fn buses(&mut self) -> &mut [MemoryBus<'static>] {
        &mut self.masters
    }

    /// Bring-up to NMT operational, 1 ms steps; returns the rated torques.
    pub fn bring_up(&mut self, hi: &HiConfig) -> [u32; 3] {
        self.try_bring_up(hi)
            .unwrap_or_else(|e| panic!("bring-up failed: {e}"))
    }

    /// As [`Rig::bring_up`], or how it failed.
    pub fn try_bring_up(&mut self, hi: &HiConfig) -> Result<[u32; 3], BringupError> {
        let mut b = hi.bringup::<3>().unwrap();
        for _ in 0..10_000 {
            let now = self.now;
            let status = b.poll(now, self.buses());
            self.exchange();
            self.now += Duration::from_millis(1);
            match status {
                BringupStatus::InProgress => {}
                BringupStatus::Configured { rated_torque_mnm } => return Ok(rated_torque_mnm),
                BringupStatus::Failed(e) => return Err(e),
            }
        }
        panic!("bring-up did not finish");
    }

    /// One control cycle: SYNC, the drives answer, the cycle closes.
    pub fn cycle<D: Dynamics<3>, L: ControlLaw<3>>(&mut self, c: &mut Controller<3, D, L>) -> CycleReport<3> {
        let t = self.now;
        for m in &mut self.masters {
            m.set_time(t);
        }
        c.start_cycle(t, self.buses());
        self.exchange();
        let report = match c.poll(t + Duration::from_micros(100), self.buses()) {
            Some(r) => r,
            None => c.poll(c.poll_at().unwrap(), self.buses()).unwrap(),
        };
        self.now += c.config().period;
        report
    }
}

/// Each emulated drive's CiA 402 state, read from the drive itself.
pub fn states(rig: &mut Rig) -> Vec<State> {
    rig.bank
        .nodes_mut()
        .iter_mut()
        .map(|n| n.drive().state())
        .collect()
}

/// The palletizer brought up and held (50 cycles, running).
pub fn running(extra: &str) -> (Rig, Controller<3, Dyn, VoltageDrive<Scheme<3>, 3>>) {
    let hi = palletizer_config(extra);
    let mut rig = Rig::palletizer(&hi, [0.0, 0.2, 0.1]);
    let rated = rig.bring_up(&hi);
    let setup = palletizer_setup(&hi);
    let (dynamics, law) = (setup.model, setup.law);
    let mut c = Controller::new(dynamics, law, hi.controller_config(&rated, false).unwrap()).unwrap();
    for _ in 0..50 {
        rig.cycle(&mut c);
    }
    assert_eq!(c.mode(), Mode::Running);
    (rig, c)
}

/// The law rtarmd builds for the palletizer.
pub type Law = VoltageDrive<Scheme<3>, 3>;

/// The palletizer of `hi` at rest at `q0`, brought up, with `hi`'s
/// programs, and held for 150 cycles (running, no program yet).
pub fn held_with_programs(hi: &HiConfig, q0: [f64; 3]) -> (Rig, Controller<3, Dyn, Law>) {
    let mut rig = Rig::palletizer(hi, q0);
    let rated = rig.bring_up(hi);
    let mut c = with_programs(hi, &rated);
    assert_eq!(
        c.start_program(0, None).err(),
        (!c.programs().is_empty()).then_some(rtarm_daemon::program::StartError::NotRunning)
    );
    for _ in 0..150 {
        rig.cycle(&mut c);
    }
    assert_eq!(c.mode(), Mode::Running);
    (rig, c)
}

/// rtarmd's controller for `hi` on drives of `rated` torques, with `hi`'s
/// programs.
pub fn with_programs(hi: &HiConfig, rated: &[u32; 3]) -> Controller<3, Dyn, Law> {
    let setup = palletizer_setup(hi);
    let programs = hi.programs(&setup).unwrap();
    Controller::new(
        setup.model,
        setup.law,
        hi.controller_config(rated, false).unwrap(),
    )
    .unwrap()
    .with_programs(programs)
    .unwrap()
}

/// Cycles until the controller has stopped (one more after); its cause.
pub fn run_until_stopped(
    rig: &mut Rig,
    c: &mut Controller<3, impl Dynamics<3>, impl rtarm_core::control::ControlLaw<3>>,
) -> StopCause {
    // SS1 of a requested stop: 300 ms by default.
    for _ in 0..1000 {
        let r = rig.cycle(c);
        if let Mode::Stopped { cause } = r.mode {
            // One more cycle sends disable voltage again and changes nothing.
            rig.cycle(c);
            return cause;
        }
    }
    panic!("not stopped: {:?}", c.mode());
}
