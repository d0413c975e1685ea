//! An in-process test rig: the palletizer's three CiA 402 drives
//! (`rtarm_canopen::node::DriveNode`) on a `MemoryBus`, stepping
//! `rtarm_sim::Plant` one period per SYNC in CST (the rule of rtarm-sim's
//! drive bank, simplified: a drive that is not applying torque brakes the
//! whole arm).
#![allow(dead_code)]

use rtarm_canopen::bus::{CanBus, MemoryBus, Slot};
use rtarm_canopen::ds402::{DriveConfig, Output};
use rtarm_canopen::node::DriveNode;
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::units::AxisUnits;
use rtarm_canopen::wire::cob_id::NodeId;
use rtarm_canopen::wire::sync::SyncRepr;
use rtarm_core::control::{ControlLaw, State};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;
use rtarm_daemon::bringup::{Bringup, BringupStatus};
use rtarm_daemon::config::{self, HiConfig};
use rtarm_daemon::{Controller, CycleReport};
use rtarm_sim::{Friction, Plant, PlantConfig, Sensor};
use std::path::Path;

pub const RATED_MNM: u32 = 10_000;

fn leak(n: usize) -> &'static mut [Slot] {
    Box::leak(vec![Slot::default(); n].into_boxed_slice())
}

pub fn palletizer_config(extra: &str) -> HiConfig {
    let text = format!(
        "arm = \"arms/palletizer.toml\"\nperiod_ms = 1.0\nscheme = \"ct\"\n{extra}\n[[bus]]\niface = \"mem0\"\nnodes = [1, 2, 3]\n"
    );
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/test.toml");
    config::parse(&text, &path, &[]).unwrap()
}

/// The palletizer's served dynamics: its customized code.
pub type Dyn = rtarm_core::customized::Selected<3, rtarm_core::customized::CustomizedArm3>;

/// What rtarmd builds from `hi`: the setup stage's law and model.
pub fn palletizer_setup(hi: &HiConfig) -> rtarm_config::setup::Setup<3, Dyn> {
    rtarm_config::setup::build_as::<3, Dyn>(&hi.arm, &hi.spec)
        .unwrap()
        .expect("the palletizer is a 3-axis arm with generated code")
}

pub fn palletizer_model(hi: &HiConfig) -> ArmModel<3> {
    match &hi.arm.model {
        rtarm_config::AnyArm::Serial3(m) => *m,
        _ => panic!("palletizer is a 3-axis serial arm"),
    }
}

pub struct Rig {
    pub nodes: Vec<DriveNode>,
    pub plant: Plant<3, ArmModel<3>>,
    pub units: AxisUnits,
    pub period: f64,
    pub master: MemoryBus<'static>,
    pub wire: MemoryBus<'static>,
    pub now: Instant,
    /// Frames of this node never reach the master.
    pub mute: Option<u8>,
}

impl Rig {
    pub fn palletizer(hi: &HiConfig, q0: [f64; 3]) -> Rig {
        let model = palletizer_model(hi);
        let mut config = PlantConfig::<3>::default();
        for i in 0..3 {
            config.friction[i] = Friction::from_actuator(&model.actuators[i]);
        }
        let motors: Vec<_> = hi
            .arm
            .motors
            .iter()
            .zip(&model.actuators)
            .map(|(m, a)| rtarm_sim::Drive::new(m.unwrap().dc_motor(a.gear_ratio), f64::INFINITY))
            .collect();
        config.drives = Some(motors.try_into().unwrap());
        config.sensors = [Sensor::IDEAL; 3];
        let mut plant = Plant::new(model, config);
        plant.reset(State::at_rest(JointVector::from(q0)));
        let nodes = (1..=3)
            .map(|n| {
                DriveNode::new(
                    NodeId::new(n).unwrap(),
                    DriveConfig {
                        rated_torque_mnm: RATED_MNM,
                        max_torque_permille: i16::MAX as u16,
                        ..DriveConfig::default()
                    },
                )
            })
            .collect();
        let mut rig = Rig {
            nodes,
            plant,
            units: AxisUnits::from_rated_torque_mnm(hi.counts_per_rev, 1.0, RATED_MNM).unwrap(),
            period: hi.period.total_micros() as f64 * 1e-6,
            master: MemoryBus::new(leak(64), leak(64)),
            wire: MemoryBus::new(leak(64), leak(64)),
            now: Instant::ZERO,
            mute: None,
        };
        // Boot-up: NMT initialising → pre-operational.
        rig.exchange();
        rig
    }

    /// Master → drives, drives act (a SYNC runs the plant step), drives →
    /// master.
    pub fn exchange(&mut self) {
        while let Some((f, t)) = self.master.take_sent() {
            self.wire.inject(f, t).unwrap();
        }
        self.wire.set_time(self.now);
        while let Ok(Some((f, _))) = self.wire.try_recv() {
            let sync = SyncRepr::from_frame(&f).is_ok();
            for node in &mut self.nodes {
                node.receive(&f);
            }
            if sync {
                self.on_sync();
            }
        }
        for node in &mut self.nodes {
            node.poll(self.now, &mut self.wire).unwrap();
        }
        while let Some((f, t)) = self.wire.take_sent() {
            if self.mute.is_some_and(|n| f.id() & 0x7F == u16::from(n)) {
                continue;
            }
            self.master.inject(f, t).unwrap();
        }
    }

    fn on_sync(&mut self) {
        let s = self.plant.measure();
        for (i, node) in self.nodes.iter_mut().enumerate() {
            let (p, v) = (
                self.units.rad_to_counts(s.q[i]),
                self.units.rad_per_s_to_counts_per_s(s.qd[i]),
            );
            node.drive().set_actual(p, v, 0);
            node.poll(self.now, &mut self.wire).unwrap();
        }
        let mut tau = JointVector::<3>::zeros();
        let mut all = true;
        for (i, node) in self.nodes.iter_mut().enumerate() {
            match node.drive().output() {
                Output::Torque { permille } => tau[i] = self.units.permille_to_nm(permille),
                _ => all = false,
            }
        }
        if all {
            self.plant.step(&tau, self.period).unwrap();
        } else {
            // Brakes: the arm stays where it is.
            let q = self.plant.state().q;
            self.plant.reset(State::at_rest(q));
        }
    }

    pub fn buses(&mut self) -> &mut [MemoryBus<'static>] {
        core::slice::from_mut(&mut self.master)
    }

    /// Bring-up to NMT operational, 1 ms steps; returns the rated torques.
    pub fn bring_up(&mut self, hi: &HiConfig) -> [u32; 3] {
        let mut b = Bringup::<3>::new(hi.bringup_nodes().unwrap(), hi.sdo_timeout, hi.enable_timeout);
        for _ in 0..10_000 {
            let now = self.now;
            let status = b.poll(now, self.buses());
            self.exchange();
            self.now += Duration::from_millis(1);
            match status {
                BringupStatus::InProgress => {}
                BringupStatus::Configured { rated_torque_mnm } => return rated_torque_mnm,
                BringupStatus::Failed(e) => panic!("bring-up failed: {e}"),
            }
        }
        panic!("bring-up did not finish");
    }

    /// One control cycle: SYNC, the drives answer, the cycle closes.
    pub fn cycle<D: Dynamics<3>, L: ControlLaw<3>>(&mut self, c: &mut Controller<3, D, L>) -> CycleReport<3> {
        let t = self.now;
        c.start_cycle(t, self.buses());
        self.exchange();
        let report = match c.poll(t + Duration::from_micros(100), self.buses()) {
            Some(r) => r,
            None => c.poll(c.poll_at().unwrap(), self.buses()).unwrap(),
        };
        self.now += Duration::from_micros((self.period * 1e6).round() as u64);
        report
    }
}
