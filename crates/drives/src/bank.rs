//! The drive bank: one emulated CiA 402 drive ([`DriveNode`]) per axis of
//! a simulated arm ([`Plant`]), stepped in lockstep with SYNC, with fault
//! injection ([`faults`]). Built from an arm file by [`arm`].
//!
//! At every SYNC k (simulated time t_k = k · period), in this order:
//!
//! 1. delayed frames that are due go out ([`FaultyBus::on_sync`]);
//! 2. each node takes the SYNC: latched synchronous RPDOs are written to
//!    its dictionary (CiA 301: targets sent after SYNC k−1 act at SYNC k);
//! 3. faults scheduled at or before t_k fire (EMCY, fault state, ...);
//! 4. the actual values (0x6064, 0x606C, 0x6077) are set from the plant's
//!    state at t_k and the TPDOs are sent;
//! 5. each drive's output (CST torque, CSV/CSP loop, stop, or brake) is
//!    computed and the plant is integrated over one nominal period, to
//!    t_{k+1}, whatever the wall-clock time between SYNCs.
//!
//! So the TPDOs of SYNC k carry the state after k plant steps, and a torque
//! sent after SYNC k acts over [t_{k+1}, t_{k+2}] and shows in TPDO k+2.
//! Without SYNC the plant does not move. A drive that is not powered
//! (not operation enabled, quick stop or fault reaction) holds its joint
//! with its brake: the joint is kept at the angle where the brake closed,
//! at rest, by the torque that keeps it there, so the free joints move as
//! if it were rigid.
//!
//! Everything else (SDO, NMT, heartbeats, EMCY inhibit, quick-stop time)
//! runs on the wall clock the caller passes as `now`.
//!
//! On several buses ([`DriveBank::on_buses`]) each bus's SYNC k does steps
//! 1, 2 and 4 for its own nodes (faults fire at the first of them), all
//! with the plant's state at t_k, and step 5 comes once every bus has had
//! its SYNC k, or when a bus's SYNC k+1 comes first: a bus without SYNC
//! does not hold the others, its drives miss that step's targets.

use crate::arm::{AxisSpec, DrivesError};
use crate::faults::{ENCODER_FAULT_CODE, Fault, FaultKind, FaultyBus, TORQUE_LIMIT_CODE};
use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::ds402::{DriveConfig, Output};
use rtarm_canopen::node::{DriveNode, Identity, LostMaster};
use rtarm_canopen::time::Instant;
use rtarm_canopen::wire::sync::SyncRepr;
use rtarm_core::control::State;
use rtarm_core::dynamics::{Dynamics, DynamicsError, Terms};
use rtarm_core::linalg::JointVector;
use rtarm_plant::Plant;
use std::fmt;

/// EMCY code when the plant cannot be integrated: 0x6100, internal
/// software (the simulation failed, e.g. a non-positive-definite M(q)).
pub const PLANT_FAILURE_CODE: u16 = 0x6100;

/// Something the bank reports to its user (one status line each).
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A scheduled fault fired.
    Injected {
        /// SYNC index k.
        sync: u64,
        /// Simulated time t_k (s).
        time: f64,
        /// Node hit.
        node: u8,
        /// The fault.
        kind: FaultKind,
    },
    /// An axis started or stopped clipping its torque command.
    TorqueLimited {
        /// SYNC index.
        sync: u64,
        /// Node.
        node: u8,
        /// Clipping now.
        on: bool,
    },
    /// A drive lost the heartbeat it consumes (0x1016: its master) and
    /// reacted as its abort connection option 0x6007 says.
    MasterLost {
        /// Simulated time t_k (s) of the last SYNC.
        time: f64,
        /// The drive.
        node: u8,
        /// What it lost and did.
        lost: LostMaster,
    },
    /// A drive's own limit (0x607D position, 0x6080 speed) faulted it.
    DriveLimit {
        /// SYNC index.
        sync: u64,
        /// Node.
        node: u8,
        /// The fault's error code.
        code: u16,
    },
    /// The master set the communication cycle period 0x1006: the plant
    /// now steps `to` seconds per SYNC.
    Period {
        /// SYNC index.
        sync: u64,
        /// Step before (s).
        from: f64,
        /// Step now (s).
        to: f64,
    },
    /// The nodes' 0x1006 disagree: the plant's step stays as it was.
    PeriodConflict {
        /// SYNC index.
        sync: u64,
    },
    /// A bus-off is due: the user of the bank sends the error frame (the
    /// bank's bus is any [`CanBus`]).
    BusOff {
        /// SYNC index k.
        sync: u64,
        /// Simulated time t_k (s).
        time: f64,
    },
    /// The plant could not be integrated; every drive faulted.
    PlantFailed {
        /// SYNC index.
        sync: u64,
        /// Why.
        error: DynamicsError,
    },
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Event::Injected {
                sync,
                time,
                node,
                kind,
            } => {
                write!(f, "t={time:.3} s (SYNC {sync}): node {node}: {kind}")
            }
            Event::TorqueLimited { sync, node, on: true } => {
                write!(
                    f,
                    "SYNC {sync}: node {node}: torque limit reached (EMCY {TORQUE_LIMIT_CODE:#06x})"
                )
            }
            Event::TorqueLimited {
                sync,
                node,
                on: false,
            } => {
                write!(f, "SYNC {sync}: node {node}: torque back within its limit")
            }
            Event::MasterLost { time, node, lost } => {
                let reaction = match lost.option {
                    0 => "no action",
                    1 => "fault 0x8130",
                    2 => "disable voltage",
                    _ => "quick stop",
                };
                write!(
                    f,
                    "t={time:.3} s: node {node}: heartbeat of node {} lost ({} ms consumer time): {reaction} \
                     (0x6007 = {}), {:?} -> {:?}",
                    lost.producer, lost.consumer_ms, lost.option, lost.states.0, lost.states.1
                )
            }
            Event::DriveLimit { sync, node, code } => {
                let what = if *code == rtarm_canopen::ds402::OVERSPEED_FAULT {
                    "faster than its max motor speed 0x6080"
                } else {
                    "outside its software position limit 0x607D"
                };
                write!(f, "SYNC {sync}: node {node}: {what}: fault {code:#06x}")
            }
            Event::Period { sync, from, to } => write!(
                f,
                "SYNC {sync}: the master set the cycle period 0x1006 = {:.0} µs: the plant steps {} ms per SYNC (was {} ms)",
                to * 1e6,
                to * 1e3,
                from * 1e3
            ),
            Event::PeriodConflict { sync } => write!(
                f,
                "SYNC {sync}: the nodes' cycle periods 0x1006 differ; the plant's step is unchanged"
            ),
            Event::BusOff { sync, time } => {
                write!(f, "t={time:.3} s (SYNC {sync}): bus-off error frame sent")
            }
            Event::PlantFailed { sync, error } => {
                write!(
                    f,
                    "SYNC {sync}: plant failed ({error}); every drive faults with {PLANT_FAILURE_CODE:#06x}"
                )
            }
        }
    }
}

/// Settings of a [`DriveBank`].
#[derive(Debug, Clone)]
pub struct BankConfig {
    /// Nominal SYNC period (s): the plant advances this much per SYNC.
    pub period: f64,
    /// Faults to inject.
    pub faults: Vec<Fault>,
    /// Initial joint positions (rad or m).
    pub q0: Vec<f64>,
}

/// N emulated drives on one plant.
#[derive(Debug)]
pub struct DriveBank<const N: usize, D> {
    nodes: Vec<DriveNode>,
    axes: Vec<AxisSpec>,
    plant: Plant<N, D>,
    /// The plant's step per SYNC (s): the master's 0x1006 once it set one.
    period: f64,
    /// Bandwidth of the drives' own velocity/position loops (rad/s).
    bandwidth: f64,
    faults: Vec<(Fault, bool)>,
    syncs: u64,
    /// Simulated time t_k (s) at SYNC k.
    time: f64,
    brake: [Option<f64>; N],
    delivered: JointVector<N>,
    glitch: [i32; N],
    previous_target: [Option<f64>; N],
    limited: [bool; N],
    failed: bool,
    period_conflict: bool,
    /// The master's 0x1006 adopted (µs).
    master_period: Option<u32>,
    events: Vec<Event>,
    /// Each node's bus (an index into the caller's buses).
    bus_of: Vec<usize>,
    /// Per bus: its SYNC of the step under way came.
    synced: Vec<bool>,
}

impl<const N: usize, D: Dynamics<N>> DriveBank<N, D> {
    /// One drive per axis of `axes` (length N) on `plant`.
    pub fn new(mut plant: Plant<N, D>, axes: Vec<AxisSpec>, config: BankConfig) -> Result<Self, DrivesError> {
        let dimension = |what, given| DrivesError::Dimension {
            what,
            given,
            expected: N,
        };
        if axes.len() != N {
            return Err(dimension("axes", axes.len()));
        }
        if !(config.period.is_finite() && config.period > 0.0) {
            return Err(DrivesError::BadPeriod);
        }
        let mut q0 = JointVector::<N>::zeros();
        if !config.q0.is_empty() {
            if config.q0.len() != N {
                return Err(dimension("initial positions", config.q0.len()));
            }
            for (i, q) in config.q0.iter().enumerate() {
                q0[i] = *q;
            }
        }
        plant.reset(State::at_rest(q0));
        let nodes = axes
            .iter()
            .map(|a| {
                let mut node = DriveNode::new(
                    a.node,
                    DriveConfig {
                        rated_torque_mnm: a.rated_torque_mnm,
                        max_torque_permille: a.max_torque_permille,
                        ..DriveConfig::default()
                    },
                );
                node.set_identity(Identity {
                    serial: u32::from(a.node.raw()),
                    ..Identity::RTARM_SIM
                });
                node
            })
            .collect();
        Ok(DriveBank {
            nodes,
            axes,
            plant,
            period: config.period,
            bandwidth: loop_bandwidth(config.period),
            faults: config.faults.into_iter().map(|f| (f, false)).collect(),
            syncs: 0,
            time: 0.0,
            brake: core::array::from_fn(|i| Some(q0[i])),
            delivered: JointVector::zeros(),
            glitch: [0; N],
            previous_target: [None; N],
            limited: [false; N],
            failed: false,
            period_conflict: false,
            master_period: None,
            events: Vec::new(),
            bus_of: vec![0; N],
            synced: vec![false],
        })
    }

    /// The nodes on several buses: `bus_of[i]` is axis i's, an index into
    /// the buses passed to [`DriveBank::receive_on`] and
    /// [`DriveBank::poll_all`] (every one of `0..=max` used).
    pub fn on_buses(mut self, bus_of: Vec<usize>) -> Result<Self, DrivesError> {
        if bus_of.len() != N {
            return Err(DrivesError::Dimension {
                what: "bus assignments",
                given: bus_of.len(),
                expected: N,
            });
        }
        let buses = bus_of.iter().max().map_or(1, |m| m + 1);
        if (0..buses).any(|b| !bus_of.contains(&b)) {
            return Err(DrivesError::EmptyBus);
        }
        self.synced = vec![false; buses];
        self.bus_of = bus_of;
        Ok(self)
    }

    /// Buses the nodes are on.
    pub fn buses(&self) -> usize {
        self.synced.len()
    }

    /// The nodes, in axis order.
    pub fn nodes(&self) -> &[DriveNode] {
        &self.nodes
    }

    /// The nodes, for a test that stages a condition on a drive directly
    /// (a fault, a warning) instead of scheduling it.
    pub fn nodes_mut(&mut self) -> &mut [DriveNode] {
        &mut self.nodes
    }

    /// The plant.
    pub fn plant(&self) -> &Plant<N, D> {
        &self.plant
    }

    /// The plant, for a test that moves the arm directly (e.g. to stage a
    /// following error).
    pub fn plant_mut(&mut self) -> &mut Plant<N, D> {
        &mut self.plant
    }

    /// SYNCs received so far.
    pub fn syncs(&self) -> u64 {
        self.syncs
    }

    /// Simulated time (s): the sum of the periods of the SYNCs so far.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The plant's step per SYNC now (s).
    pub const fn period(&self) -> f64 {
        self.period
    }

    /// Take the master's communication cycle period 0x1006 as the plant's
    /// step when it set one (every node the same; nodes that disagree are
    /// an event and change nothing).
    fn adopt_master_period(&mut self) {
        let mut set = self
            .nodes
            .iter()
            .map(|n| n.objects.cycle_period_us())
            .filter(|us| *us != 0);
        let Some(us) = set.next() else {
            return;
        };
        if self.master_period == Some(us) {
            return;
        }
        if set.any(|other| other != us) {
            if !self.period_conflict {
                self.period_conflict = true;
                self.events.push(Event::PeriodConflict { sync: self.syncs });
            }
            return;
        }
        let period = f64::from(us) * 1e-6;
        self.master_period = Some(us);
        self.events.push(Event::Period {
            sync: self.syncs,
            from: self.period,
            to: period,
        });
        self.period = period;
        self.bandwidth = loop_bandwidth(period);
    }

    /// Events since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// Offer one received frame (at wall-clock `now`), then poll every node.
    /// A valid SYNC runs the whole SYNC step of the module docs. One bus.
    pub fn receive<B: CanBus>(&mut self, now: Instant, frame: &CanFrame, bus: &mut FaultyBus<B>) {
        self.receive_on(now, 0, frame, core::slice::from_mut(bus));
    }

    /// [`DriveBank::receive`] of a frame that came on `buses[bus]`: the
    /// nodes on that bus take it.
    pub fn receive_on<B: CanBus>(
        &mut self,
        now: Instant,
        bus: usize,
        frame: &CanFrame,
        buses: &mut [FaultyBus<B>],
    ) {
        let is_sync = SyncRepr::from_frame(frame).is_ok();
        if is_sync {
            buses[bus].on_sync();
        }
        for (node, _) in self
            .nodes
            .iter_mut()
            .zip(&self.bus_of)
            .filter(|(_, b)| **b == bus)
        {
            node.receive(now, frame);
        }
        if is_sync {
            self.on_sync(now, bus, buses);
        }
        self.poll_all(now, buses);
    }

    /// Let every node send what is due at `now` (boot-up, SDO responses,
    /// EMCY, heartbeats). Bus errors lose the frame (counted by the bus).
    /// One bus.
    pub fn poll<B: CanBus>(&mut self, now: Instant, bus: &mut FaultyBus<B>) {
        self.poll_all(now, core::slice::from_mut(bus));
    }

    /// [`DriveBank::poll`], each node on its bus.
    pub fn poll_all<B: CanBus>(&mut self, now: Instant, buses: &mut [FaultyBus<B>]) {
        let time = self.time();
        for (node, b) in self.nodes.iter_mut().zip(&self.bus_of) {
            // The bus counts errors; a node retries what it can.
            let _ = node.poll(now, &mut buses[*b]);
            if let Some(lost) = node.take_lost_master() {
                self.events.push(Event::MasterLost {
                    time,
                    node: node.node().raw(),
                    lost,
                });
            }
        }
    }

    fn fire_faults<B: CanBus>(&mut self, buses: &mut [FaultyBus<B>]) {
        let k = self.syncs;
        let t = self.time;
        for (fault, fired) in &mut self.faults {
            // Fire at the first SYNC whose time reaches `at` (1 ns slack
            // for times given as multiples of the period).
            if *fired || t + 1e-9 < fault.at {
                continue;
            }
            *fired = true;
            if fault.kind == FaultKind::BusOff {
                self.events.push(Event::BusOff { sync: k, time: t });
                continue;
            }
            for (i, node) in self.nodes.iter_mut().enumerate() {
                let id = node.node().raw();
                if fault.node.is_some_and(|n| n != id) {
                    continue;
                }
                match fault.kind {
                    FaultKind::Drive { code } => node.set_fault(code),
                    FaultKind::HeartbeatStop => buses[self.bus_of[i]].silence_heartbeat(id),
                    FaultKind::EncoderGlitch { counts } => {
                        self.glitch[i] = counts;
                        node.set_fault(ENCODER_FAULT_CODE);
                    }
                    FaultKind::TorqueLimit { nm } => {
                        if let Some(a) = self.axes.get_mut(i) {
                            a.torque_limit = nm;
                        }
                    }
                    // Handled above, once for the bus.
                    FaultKind::BusOff => {}
                }
                self.events.push(Event::Injected {
                    sync: k,
                    time: t,
                    node: id,
                    kind: fault.kind,
                });
            }
        }
    }

    fn on_sync<B: CanBus>(&mut self, now: Instant, bus: usize, buses: &mut [FaultyBus<B>]) {
        if self.synced[bus] {
            // Its SYNC k+1 before another bus's SYNC k: step k without it.
            self.advance();
        }
        if !self.synced.iter().any(|s| *s) {
            // The first SYNC of step k.
            self.adopt_master_period();
            self.fire_faults(buses);
        }
        // The plant's reading at t_k: the same for every bus until step 5.
        let measured = self.plant.measure();
        // 4. Actual values at t_k, then the TPDOs.
        for (i, node) in self.nodes.iter_mut().enumerate() {
            if self.bus_of[i] != bus {
                continue;
            }
            let a = &self.axes[i];
            let glitch = std::mem::take(&mut self.glitch[i]);
            let position = a
                .units
                .rad_to_counts(a.direction * measured.q[i])
                .wrapping_add(glitch);
            let velocity = a.units.rad_per_s_to_counts_per_s(a.direction * measured.qd[i]);
            let torque = a.units.nm_to_permille(a.direction * self.delivered[i]);
            node.drive().set_actual(position, velocity, torque);
            // The drive's own limits (0x607D, 0x6080), whatever the master.
            if let Some(code) = node.drive().limit_violation() {
                node.set_fault(code);
                self.events.push(Event::DriveLimit {
                    sync: self.syncs,
                    node: node.node().raw(),
                    code,
                });
            }
            let _ = node.poll(now, &mut buses[bus]);
        }
        self.synced[bus] = true;
        if self.synced.iter().all(|s| *s) {
            self.advance();
        }
    }

    /// 5. Outputs and one plant step, from the reading at t_k.
    fn advance(&mut self) {
        let measured = self.plant.measure();
        let command = self.commands(&measured);
        self.step(&command);
        self.syncs += 1;
        self.time += self.period;
        self.synced.fill(false);
    }

    /// Joint torques the drives apply over the next period, with the
    /// torque limit; updates brakes and the limit warnings.
    fn commands(&mut self, measured: &State<N>) -> JointVector<N> {
        let m = self.plant.model.mass_matrix(&measured.q);
        let mut tau = JointVector::<N>::zeros();
        for i in 0..N {
            let a = &self.axes[i];
            let node = &mut self.nodes[i];
            let output = node.drive().output();
            let (kp, kd) = loop_gains(self.bandwidth, &self.plant, i, m[(i, i)]);
            let (q, qd) = (measured.q[i], measured.qd[i]);
            let nm = |p: i16| a.direction * a.units.permille_to_nm(p);
            let rad = |c: i32| a.direction * a.units.counts_to_rad(c);
            let raw = match output {
                Output::Disabled => None,
                Output::Stop => Some(-kd * qd),
                Output::Torque { permille } => Some(nm(permille)),
                Output::Velocity {
                    counts_per_s,
                    torque_offset,
                } => Some(
                    kd * (a.direction * a.units.counts_per_s_to_rad_per_s(counts_per_s) - qd)
                        + nm(torque_offset),
                ),
                Output::Position {
                    counts,
                    torque_offset,
                } => {
                    let target = rad(counts);
                    let v = self.previous_target[i].map_or(0.0, |p| (target - p) / self.period);
                    self.previous_target[i] = Some(target);
                    Some(kp * (target - q) + kd * (v - qd) + nm(torque_offset))
                }
            };
            if !matches!(output, Output::Position { .. }) {
                self.previous_target[i] = None;
            }
            match raw {
                None => {
                    self.brake[i].get_or_insert(q);
                    node.drive().set_internal_limit(false);
                    self.set_limited(i, false);
                }
                Some(t) => {
                    self.brake[i] = None;
                    // 0x6072 is a u16: up to 65.535 × rated, beyond the i16 of ‰ torques.
                    let max = a.units.permille_to_nm(1) * f64::from(node.drive().max_torque_permille());
                    let limit = a.torque_limit.min(max);
                    let clipped = t.clamp(-limit, limit);
                    let on = clipped != t;
                    node.drive().set_internal_limit(on);
                    self.set_limited(i, on);
                    tau[i] = if clipped.is_finite() { clipped } else { 0.0 };
                }
            }
        }
        tau
    }

    fn set_limited(&mut self, i: usize, on: bool) {
        if self.limited[i] == on {
            return;
        }
        self.limited[i] = on;
        let node = &mut self.nodes[i];
        node.set_warning(on.then_some(TORQUE_LIMIT_CODE));
        self.events.push(Event::TorqueLimited {
            sync: self.syncs,
            node: node.node().raw(),
            on,
        });
    }

    fn step(&mut self, command: &JointVector<N>) {
        if self.failed {
            return;
        }
        if self.brake.iter().all(Option::is_some) {
            // Every joint held: nothing moves.
            self.delivered = JointVector::zeros();
            return;
        }
        // Closed brakes hold their joints with whatever torque that takes.
        let command = self.brake_torques(command).unwrap_or(*command);
        self.delivered = self.plant.delivered(&command);
        if let Err(error) = self.plant.step(&command, self.period) {
            self.failed = true;
            for node in &mut self.nodes {
                node.set_fault(PLANT_FAILURE_CODE);
            }
            self.events.push(Event::PlantFailed {
                sync: self.syncs,
                error,
            });
            return;
        }
        if self.brake.iter().any(Option::is_some) {
            // Braked joints stay where their brake closed, at rest (undoes
            // the drift of the brake torques held over the period).
            let mut state = *self.plant.state();
            for (i, b) in self.brake.iter().enumerate() {
                if let Some(q) = b {
                    state.q[i] = *q;
                    state.qd[i] = 0.0;
                    self.delivered[i] = 0.0;
                }
            }
            self.plant.reset(state);
        }
    }

    /// `command` with the torque of every closed brake in place of its
    /// joint's: what keeps the braked joints B at rest (q̈_B = 0) while the
    /// free joints F take their commands, so the free joints move as if the
    /// braked ones were fixed to the frame. Without it a braked joint falls
    /// freely within the period (undone after it) and its reaction through
    /// M_FB pushes the free joints: the upper arm held in CSP with the
    /// forearm braked sat 39 counts (60 % of its gravity sag G / kp) off.
    ///
    /// From M q̈ + n = τ with q̈_B = 0 (n: velocity and gravity terms and
    /// friction at the current state, M with the rotors' G² J_m):
    /// M_FF q̈_F = τ_F − n_F, then τ_B = n_B + M_BF q̈_F, held over the
    /// period. `None` when nothing is braked or the system is
    /// singular.
    fn brake_torques(&self, command: &JointVector<N>) -> Option<JointVector<N>> {
        if self.brake.iter().all(Option::is_none) {
            return None;
        }
        let plant = &self.plant;
        let State { q, qd } = *plant.state();
        let tau = plant.delivered(command);
        let mut m = plant.model.mass_matrix(&q);
        let mut rhs = -plant
            .model
            .inverse_dynamics_terms(&q, &qd, &JointVector::zeros(), Terms::ALL);
        for i in 0..N {
            let f = &plant.config.friction[i];
            // The plant's friction (plant.rs, `Plant::acceleration`).
            rhs[i] -= f.torque(qd[i], tau[i]);
            if let Some(d) = &plant.config.drives {
                let (g, motor) = (d[i].motor.gear_ratio, &d[i].motor);
                m[(i, i)] += g * g * motor.inertia;
                rhs[i] -= g * g * motor.viscous * qd[i]
                    + g.abs() * motor.gear_friction * (qd[i] / f.smoothing.max(1e-9)).tanh();
            }
        }
        // M_FF q̈_F = τ_F − n_F, by Cholesky on M with the braked rows and
        // columns replaced by the identity (right side 0 there).
        let mut reduced = m;
        let mut free_rhs = rhs;
        for (i, b) in self.brake.iter().enumerate() {
            if b.is_some() {
                reduced.fill_row(i, 0.0);
                reduced.fill_column(i, 0.0);
                reduced[(i, i)] = 1.0;
                free_rhs[i] = 0.0;
            } else {
                free_rhs[i] += tau[i];
            }
        }
        let qdd = nalgebra::Cholesky::new(reduced)?.solve(&free_rhs);
        // τ_B = n_B + M_BF q̈_F.
        let x = m * qdd - rhs;
        let mut out = *command;
        for (i, b) in self.brake.iter().enumerate() {
            if b.is_some() {
                // The brake is mechanical: undo the motor's torque-constant scale.
                let scale = plant
                    .config
                    .drives
                    .as_ref()
                    .map_or(1.0, |d| d[i].torque_constant_scale);
                out[i] = x[i] / scale;
            }
        }
        out.iter().all(|v| v.is_finite()).then_some(out)
    }
}

/// Gains (kp, kd) of axis `i`'s own position and velocity loops: critically
/// The drives' own loop bandwidth for a SYNC period (s): a quarter of the
/// sampling rate, at most 30 Hz.
fn loop_bandwidth(period: f64) -> f64 {
    (0.25 / period).min(2.0 * core::f64::consts::PI * 30.0)
}

/// damped at `bandwidth` (rad/s) for the inertia the joint sees, its
/// diagonal mass-matrix entry `m_ii` plus the reflected rotor inertia G² J_m
/// when the plant has motors: kp = J ω², kd = 2 J ω.
fn loop_gains<const N: usize, D>(bandwidth: f64, plant: &Plant<N, D>, i: usize, m_ii: f64) -> (f64, f64) {
    let inertia = m_ii
        + plant.config.drives.as_ref().map_or(0.0, |d| {
            let g = d[i].motor.gear_ratio;
            g * g * d[i].motor.inertia
        });
    (inertia * bandwidth * bandwidth, 2.0 * inertia * bandwidth)
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::arm;
    use crate::faults::FrameFaults;
    use rtarm_canopen::bus::{MemoryBus, Slot};
    use rtarm_canopen::ds402::SW_INTERNAL_LIMIT;
    use rtarm_canopen::wire::cob_id::NodeId;
    use rtarm_canopen::wire::sdo::{Mux, SdoRequest};
    use rtarm_core::model::ArmModel;

    const PERIOD: f64 = 0.005;

    fn bank(faults: Vec<Fault>) -> DriveBank<3, ArmModel<3>> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/arms/palletizer.toml");
        let file = rtarm_config::load_arm(path.as_ref()).unwrap();
        let nodes: Vec<NodeId> = (1..=3).map(|n| NodeId::new(n).unwrap()).collect();
        let opts = arm::DriveOptions {
            counts_per_rev: 131_072.0,
            rated_torque: None,
        };
        let setup = arm::setup(&file, &nodes, opts).unwrap();
        let rtarm_config::AnyArm::Serial3(model) = file.model else {
            panic!("palletizer has 3 axes");
        };
        let plant = Plant::new(model, arm::plant_config::<3>(&setup).unwrap());
        let config = BankConfig {
            period: PERIOD,
            faults,
            q0: vec![0.0, 0.4, -0.2],
        };
        DriveBank::new(plant, setup.axes, config).unwrap()
    }

    struct Wire<'a> {
        bus: FaultyBus<MemoryBus<'a>>,
    }

    impl Wire<'_> {
        /// Offer `frame` to the bank and return what it sent.
        fn offer<const N: usize, D: Dynamics<N>>(
            &mut self,
            bank: &mut DriveBank<N, D>,
            frame: CanFrame,
        ) -> Vec<CanFrame> {
            bank.receive(Instant::ZERO, &frame, &mut self.bus);
            let mut out = Vec::new();
            while let Some((f, _)) = self.bus.inner().take_sent() {
                out.push(f);
            }
            out
        }

        fn sdo<const N: usize, D: Dynamics<N>>(
            &mut self,
            bank: &mut DriveBank<N, D>,
            n: u8,
            index: u16,
            sub: u8,
            v: Value,
        ) {
            let req = SdoRequest::Download {
                mux: Mux::new(index, sub),
                value: v,
            };
            let out = self.offer(bank, req.to_frame(NodeId::new(n).unwrap()));
            assert!(
                out.iter()
                    .any(|f| f.id() == 0x580 + u16::from(n) && f.data()[0] == 0x60),
                "{out:?}"
            );
        }
    }

    use rtarm_canopen::sdo::Value;

    fn sync() -> CanFrame {
        CanFrame::new(0x080, &[]).unwrap()
    }

    /// Node n: TPDO1 = statusword + position, operational, CST.
    fn configure(w: &mut Wire<'_>, bank: &mut DriveBank<3, ArmModel<3>>) {
        for n in 1..=3u8 {
            let id = u32::from(n);
            w.sdo(bank, n, 0x1800, 1, Value::u32(0x8000_0180 + id));
            w.sdo(bank, n, 0x1A00, 1, Value::u32(0x6041_0010));
            w.sdo(bank, n, 0x1A00, 2, Value::u32(0x6064_0020));
            w.sdo(bank, n, 0x1A00, 0, Value::u8(2));
            w.sdo(bank, n, 0x1800, 1, Value::u32(0x180 + id));
            w.sdo(bank, n, 0x6060, 0, Value::i8(10));
        }
        w.offer(bank, CanFrame::new(0x000, &[0x01, 0x00]).unwrap());
    }

    fn positions(out: &[CanFrame]) -> [i32; 3] {
        core::array::from_fn(|i| {
            let f = out
                .iter()
                .find(|f| f.id() == 0x181 + i as u16)
                .expect("TPDO of every node");
            i32::from_le_bytes(f.data()[2..6].try_into().unwrap())
        })
    }

    #[test]
    fn brakes_hold_until_enabled_then_the_plant_steps_once_per_sync() {
        let (mut tx, mut rx) = (vec![Slot::default(); 256], vec![Slot::default(); 1]);
        let mut w = Wire {
            bus: FaultyBus::new(MemoryBus::new(&mut tx, &mut rx), FrameFaults::NONE),
        };
        let mut bank = bank(Vec::new());
        let boot = w.offer(&mut bank, CanFrame::new(0x123, &[]).unwrap());
        assert_eq!(boot.len(), 3, "boot-ups: {boot:?}");
        configure(&mut w, &mut bank);
        let units = bank.axes[1].units;
        let held = positions(&w.offer(&mut bank, sync()));
        for _ in 0..20 {
            assert_eq!(
                positions(&w.offer(&mut bank, sync())),
                held,
                "braked: gravity does nothing"
            );
        }
        assert_eq!(held[1], units.rad_to_counts(0.4));
        assert_eq!(bank.plant().state().qd, JointVector::<3>::zeros());
        // Enable node 2 only (upper arm): it falls under gravity, the others hold.
        for cw in [0x06, 0x07, 0x0F] {
            w.sdo(&mut bank, 2, 0x6040, 0, Value::u16(cw));
        }
        let t0 = bank.time();
        let mut last = held;
        for k in 1..=10 {
            let p = positions(&w.offer(&mut bank, sync()));
            assert_eq!((p[0], p[2]), (held[0], held[2]), "SYNC {k}: braked joints stay");
            last = p;
        }
        assert!(
            (last[1] - held[1]).abs() > 20,
            "the free joint fell: {held:?} → {last:?}"
        );
        assert!(
            (bank.time() - t0 - 10.0 * PERIOD).abs() < 1e-12,
            "one period per SYNC"
        );
        assert_eq!(bank.syncs(), 31);
        // Other frames (SDO) between SYNCs do not advance the plant.
        let q = bank.plant().state().q;
        w.sdo(&mut bank, 1, 0x6071, 0, Value::i16(10));
        assert_eq!(bank.plant().state().q, q);
        assert_eq!(
            bank.nodes()[1].objects.drive.state(),
            rtarm_canopen::ds402::State::OperationEnabled
        );
    }

    #[test]
    fn torque_limit_fault_clips_and_warns() {
        let (mut tx, mut rx) = (vec![Slot::default(); 256], vec![Slot::default(); 1]);
        let mut w = Wire {
            bus: FaultyBus::new(MemoryBus::new(&mut tx, &mut rx), FrameFaults::NONE),
        };
        let limit = Fault::parse_torque_limit("0.01:1.5@1").unwrap();
        let mut bank = bank(vec![limit]);
        w.offer(&mut bank, CanFrame::new(0x123, &[]).unwrap());
        configure(&mut w, &mut bank);
        for cw in [0x06, 0x07, 0x0F] {
            w.sdo(&mut bank, 1, 0x6040, 0, Value::u16(cw));
        }
        w.sdo(&mut bank, 1, 0x6071, 0, Value::i16(400)); // 4 N·m at the waist
        let mut emcy = Vec::new();
        for _ in 0..4 {
            emcy.extend(w.offer(&mut bank, sync()).into_iter().filter(|f| f.id() == 0x081));
        }
        // Fired at SYNC 2 (t = 0.010 s): clipped from then on.
        let events = bank.take_events();
        assert!(
            matches!(events[0], Event::Injected { sync: 2, node: 1, .. }),
            "{events:?}"
        );
        assert!(
            matches!(
                events[1],
                Event::TorqueLimited {
                    sync: 2,
                    node: 1,
                    on: true
                }
            ),
            "{events:?}"
        );
        assert_eq!(emcy.len(), 1);
        assert_eq!(emcy[0].data()[..3], [0x11, 0x83, 0x01]);
        assert_eq!(bank.delivered[0], 1.5);
        let sw = bank.nodes[0].drive().statusword();
        assert_eq!(sw & 0x0880, 0x0880, "internal limit and warning bits");
    }

    /// A booted bank, configured as [`configure`] does, handed to `f`.
    fn with_bank(faults: Vec<Fault>, f: impl FnOnce(&mut Wire<'_>, &mut DriveBank<3, ArmModel<3>>)) {
        let (mut tx, mut rx) = (vec![Slot::default(); 256], vec![Slot::default(); 1]);
        let mut w = Wire {
            bus: FaultyBus::new(MemoryBus::new(&mut tx, &mut rx), FrameFaults::NONE),
        };
        let mut bank = bank(faults);
        w.offer(&mut bank, CanFrame::new(0x123, &[]).unwrap());
        configure(&mut w, &mut bank);
        f(&mut w, &mut bank);
    }

    /// Mode `mode` on node `n`, then shutdown, switch on, enable operation.
    fn enable(w: &mut Wire<'_>, bank: &mut DriveBank<3, ArmModel<3>>, n: u8, mode: i8) {
        w.sdo(bank, n, 0x6060, 0, Value::i8(mode));
        for cw in [0x06, 0x07, 0x0F] {
            w.sdo(bank, n, 0x6040, 0, Value::u16(cw));
        }
    }

    /// One SYNC: statusword and position of node `n`'s TPDO1, and every
    /// frame sent.
    fn step(w: &mut Wire<'_>, bank: &mut DriveBank<3, ArmModel<3>>, n: u8) -> (u16, i32, Vec<CanFrame>) {
        let out = w.offer(bank, sync());
        let f = out
            .iter()
            .find(|f| f.id() == 0x180 + u16::from(n))
            .expect("TPDO1 of the node");
        let sw = u16::from_le_bytes(f.data()[0..2].try_into().unwrap());
        let p = i32::from_le_bytes(f.data()[2..6].try_into().unwrap());
        (sw, p, out)
    }

    /// What bounds axis `i`'s loop errors: friction and gains at the
    /// current state.
    struct Loop {
        /// Friction at the edge of rest, |τ_f| ≤ this (N·m): static level
        /// plus the gearbox's G τ_fric.
        coulomb: f64,
        /// Viscous coefficient, joint plus motor G² b (N·m·s/rad).
        viscous: f64,
        kp: f64,
        kd: f64,
        /// rad per count.
        rad: f64,
    }

    fn axis_loop(bank: &DriveBank<3, ArmModel<3>>, i: usize) -> Loop {
        let plant = bank.plant();
        let f = plant.config.friction[i];
        let (mut coulomb, mut viscous) = (f.coulomb.max(f.stiction), f.viscous);
        if let Some(d) = &plant.config.drives {
            let g = d[i].motor.gear_ratio;
            coulomb += g.abs() * d[i].motor.gear_friction;
            viscous += g * g * d[i].motor.viscous;
        }
        let m = plant.model.mass_matrix(&plant.state().q);
        let (kp, kd) = loop_gains(bank.bandwidth, plant, i, m[(i, i)]);
        Loop {
            coulomb,
            viscous,
            kp,
            kd,
            rad: bank.axes[i].units.counts_to_rad(1),
        }
    }

    /// CSP on the waist (vertical axis, no gravity), for both motor
    /// directions: a 0.3 rad step by SDO to 0x607A ends within friction /
    /// kp of the target, stays there and comes to rest; the plant's joint
    /// moved by `direction` × the step.
    #[test]
    fn csp_reaches_the_target_position_and_stays() {
        for direction in [1.0, -1.0] {
            with_bank(Vec::new(), |w, bank| {
                bank.axes[0].direction = direction;
                let lp = axis_loop(bank, 0);
                let (_, p0, _) = step(w, bank, 1);
                let q0 = bank.plant().state().q[0];
                w.sdo(bank, 1, 0x607A, 0, Value::i32(p0));
                enable(w, bank, 1, 8);
                let step_counts = bank.axes[0].units.rad_to_counts(0.3);
                let target = p0 + step_counts;
                w.sdo(bank, 1, 0x607A, 0, Value::i32(target));
                let trace: Vec<i32> = (0..400).map(|_| step(w, bank, 1).1).collect();
                // kp e = friction at rest; ±1 count of quantisation.
                let tol = (lp.coulomb / lp.kp / lp.rad).ceil() as i32 + 1;
                let settled = trace
                    .iter()
                    .rposition(|p| (p - target).abs() > tol)
                    .map_or(0, |k| k + 1);
                println!(
                    "direction {direction}: tolerance {tol} counts, settled after {settled} SYNCs, \
                     final error {} counts, peak {} counts past the target",
                    trace[399] - target,
                    trace.iter().map(|p| p - target).max().unwrap()
                );
                for (k, p) in trace.iter().enumerate().skip(200) {
                    assert!(
                        (p - target).abs() <= tol,
                        "SYNC {k}: {p} vs target {target} ± {tol}"
                    );
                }
                assert!(
                    (trace[399] - trace[349]).abs() <= 1,
                    "at rest: {} → {}",
                    trace[349],
                    trace[399]
                );
                let state = bank.plant().state();
                assert!(state.qd[0].abs() < 1e-3, "q̇ = {}", state.qd[0]);
                let moved = state.q[0] - q0;
                assert!(
                    (moved - direction * 0.3).abs() < f64::from(tol + 1) * lp.rad,
                    "the joint moved {moved} rad"
                );
            });
        }
    }

    /// CSP on the waist with 0x6072 lowered so that kp × the step is far
    /// beyond the torque limit: the command is clipped (statusword bit 11,
    /// EMCY 0x8311) while the joint moves, and it still ends at the target
    /// with the bit cleared: a limit above friction only slows the move.
    #[test]
    fn csp_step_beyond_the_torque_limit_is_clipped_and_still_arrives() {
        with_bank(Vec::new(), |w, bank| {
            let lp = axis_loop(bank, 0);
            let units = bank.axes[0].units;
            w.sdo(bank, 1, 0x6072, 0, Value::u16(1000));
            let limit = units.permille_to_nm(1000);
            let (_, p0, _) = step(w, bank, 1);
            w.sdo(bank, 1, 0x607A, 0, Value::i32(p0));
            enable(w, bank, 1, 8);
            let target = p0 + units.rad_to_counts(1.0);
            assert!(lp.kp * 1.0 > 10.0 * limit, "the step must saturate: kp {}", lp.kp);
            assert!(limit > 2.0 * lp.coulomb, "the limit must beat friction");
            w.sdo(bank, 1, 0x607A, 0, Value::i32(target));
            let tol = (lp.coulomb / lp.kp / lp.rad).ceil() as i32 + 1;
            let (mut limited, mut emcy, mut arrived) = (0, 0, None);
            let mut last = (0, 0);
            for k in 0..3000 {
                let (sw, p, out) = step(w, bank, 1);
                if sw & SW_INTERNAL_LIMIT != 0 {
                    limited += 1;
                }
                emcy += out
                    .iter()
                    .filter(|f| f.id() == 0x081 && f.data()[..2] == [0x11, 0x83])
                    .count();
                if arrived.is_none() && (p - target).abs() <= tol {
                    arrived = Some(k);
                }
                assert!(bank.delivered[0].abs() <= limit + 1e-9);
                last = (sw, p);
            }
            let arrived = arrived.expect("reaches the target");
            println!(
                "limit {limit} N·m: {limited} SYNCs clipped, arrived after {arrived} SYNCs, \
                 final error {} counts (tolerance {tol})",
                last.1 - target
            );
            assert!(limited > 10, "clipped while moving: {limited} SYNCs");
            assert!(emcy >= 1, "EMCY 0x8311");
            assert!(
                (last.1 - target).abs() <= tol,
                "ends at the target: {} vs {target}",
                last.1
            );
            assert_eq!(last.0 & SW_INTERNAL_LIMIT, 0, "no longer limited at rest");
            assert!(bank.plant().state().qd[0].abs() < 1e-3);
        });
    }

    /// CSP tracking a 0.5 rad/s ramp (a new 0x607A every SYNC): with the
    /// target-difference velocity feedforward the following error is the
    /// friction's, (F_c + b v) / kp, not kd v / kp.
    #[test]
    fn csp_tracks_a_ramp_with_velocity_feedforward() {
        for direction in [1.0, -1.0] {
            with_bank(Vec::new(), |w, bank| {
                bank.axes[0].direction = direction;
                let lp = axis_loop(bank, 0);
                let (_, p0, _) = step(w, bank, 1);
                w.sdo(bank, 1, 0x607A, 0, Value::i32(p0));
                enable(w, bank, 1, 8);
                let v = 0.5;
                let friction = (lp.coulomb + lp.viscous * v) / lp.kp / lp.rad;
                let tol = friction.ceil() as i32 + 2;
                let lag = lp.kd * v / lp.kp / lp.rad;
                assert!(
                    lag > 5.0 * f64::from(tol),
                    "without feedforward the lag is {lag} counts"
                );
                let mut worst = 0;
                for k in 1..=300 {
                    let target = p0 + (f64::from(k) * v * PERIOD / lp.rad).round() as i32;
                    w.sdo(bank, 1, 0x607A, 0, Value::i32(target));
                    let (_, p, _) = step(w, bank, 1);
                    if k > 100 {
                        worst = worst.max((target - p).abs());
                    }
                }
                println!("direction {direction}: ramp following error ≤ {worst} counts (tolerance {tol})");
                assert!(worst <= tol, "following error {worst} counts > {tol}");
                let qd = bank.plant().state().qd[0];
                assert!((qd - direction * v).abs() < 0.05, "q̇ = {qd}");
            });
        }
    }

    /// CSV on the waist, both directions: the slope of the TPDO position
    /// settles at the target velocity less the friction's share,
    /// kd (v − q̇) = F_c + b q̇; a target of 0 then stops the joint.
    #[test]
    fn csv_follows_the_target_velocity_and_stops_at_zero() {
        for direction in [1.0, -1.0] {
            with_bank(Vec::new(), |w, bank| {
                bank.axes[0].direction = direction;
                let lp = axis_loop(bank, 0);
                let units = bank.axes[0].units;
                let v = 0.5;
                w.sdo(bank, 1, 0x60FF, 0, Value::i32(units.rad_per_s_to_counts_per_s(v)));
                enable(w, bank, 1, 9);
                let trace: Vec<i32> = (0..300).map(|_| step(w, bank, 1).1).collect();
                let window = 199.0 * PERIOD;
                let slope = f64::from(trace[299] - trace[100]) * lp.rad / window;
                // Friction share, plus two counts of quantisation over the window.
                let slack = (lp.coulomb + lp.viscous * v) / lp.kd;
                let quantum = 2.0 * lp.rad / window;
                println!(
                    "direction {direction}: slope {slope:.5} rad/s for {v}, friction share ≤ {slack:.5}"
                );
                assert!(
                    slope <= v + quantum && slope >= v - slack - quantum,
                    "slope {slope} rad/s for a target of {v} (friction share ≤ {slack})"
                );
                let qd = bank.plant().state().qd[0];
                assert!(
                    (qd - direction * slope).abs() < 0.01,
                    "the joint turns as the counts say: q̇ = {qd}"
                );
                w.sdo(bank, 1, 0x60FF, 0, Value::i32(0));
                let stop: Vec<i32> = (0..100).map(|_| step(w, bank, 1).1).collect();
                assert!(
                    (stop[99] - stop[49]).abs() <= 1,
                    "stopped: {} → {}",
                    stop[49],
                    stop[99]
                );
                assert!(bank.plant().state().qd[0].abs() < 1e-3);
            });
        }
    }

    /// CSP holding the upper arm (gravity acts) at its initial angle:
    /// without a torque offset it sags by G / kp, in gravity's direction;
    /// with 0x60B2 = G(q) (gravity feedforward) the error is friction's
    /// share only.
    #[test]
    fn torque_offset_in_csp_removes_the_gravity_sag() {
        for direction in [1.0, -1.0] {
            let hold = |offset: bool| {
                let mut result = (0, 0.0, 0.0, 0.0);
                with_bank(Vec::new(), |w, bank| {
                    bank.axes[1].direction = direction;
                    let lp = axis_loop(bank, 1);
                    let units = bank.axes[1].units;
                    let (_, target, _) = step(w, bank, 2);
                    let g = bank.plant().model.gravity(&bank.plant().state().q)[1];
                    w.sdo(bank, 2, 0x607A, 0, Value::i32(target));
                    if offset {
                        let ff = units.nm_to_permille(direction * g);
                        w.sdo(bank, 2, 0x60B2, 0, Value::i16(ff));
                    }
                    enable(w, bank, 2, 8);
                    let trace: Vec<i32> = (0..400).map(|_| step(w, bank, 2).1).collect();
                    assert!((trace[399] - trace[299]).abs() <= 1, "at rest");
                    result = (
                        trace[399] - target,
                        g,
                        lp.coulomb / lp.kp / lp.rad,
                        lp.kp * lp.rad,
                    );
                });
                result
            };
            let (sag, g, friction, kp_counts) = hold(false);
            let (error, _, _, _) = hold(true);
            let expected = g / kp_counts;
            println!(
                "direction {direction}: G = {g:.3} N·m, sag {sag} counts (G/kp = {expected:.1}), \
                 with the offset {error} counts (friction share ≤ {friction:.2})"
            );
            assert!(
                g.abs() / kp_counts > 10.0 * (friction + 1.0),
                "gravity must dominate"
            );
            // kp (target − q) = G ± F_c: the joint sits below the target.
            let sag_rad_direction = -g.signum() * direction;
            assert_eq!(f64::from(sag).signum(), sag_rad_direction, "sags with gravity");
            assert!(
                (f64::from(sag.abs()) - expected.abs()).abs() <= friction + 2.0,
                "sag {sag} counts vs G/kp = {expected}"
            );
            assert!(
                f64::from(error.abs()) <= friction + 2.0,
                "with gravity feedforward: {error} counts"
            );
        }
    }

    /// 0x6072 is a u16: a max torque above 32 767 ‰ is a (large) limit,
    /// not a wrapped negative one (which made the clamp panic).
    #[test]
    fn max_torque_beyond_the_i16_range_is_a_limit() {
        with_bank(Vec::new(), |w, bank| {
            w.sdo(bank, 1, 0x6072, 0, Value::u16(40_000));
            enable(w, bank, 1, 10);
            w.sdo(bank, 1, 0x6071, 0, Value::i16(100));
            let (sw, _, _) = step(w, bank, 1);
            let units = bank.axes[0].units;
            assert!((bank.delivered[0] - units.permille_to_nm(100)).abs() < 1e-9);
            assert_eq!(sw & SW_INTERNAL_LIMIT, 0);
        });
    }

    /// The plant steps by the master's 0x1006 once every node has it (the
    /// simulator's own period is only the default); nodes that disagree
    /// change nothing and say so; 0x1006 outside 100 µs to 1 s is refused.
    #[test]
    fn the_plant_steps_by_the_masters_cycle_period() {
        let (mut tx, mut rx) = ([Slot::default(); 64], [Slot::default(); 64]);
        let mut w = Wire {
            bus: FaultyBus::new(MemoryBus::new(&mut tx, &mut rx), FrameFaults::NONE),
        };
        let mut b = bank(Vec::new());
        w.offer(&mut b, sync());
        assert_eq!((b.period(), b.time()), (PERIOD, PERIOD));
        for n in 1..=3u8 {
            w.sdo(&mut b, n, 0x1006, 0, Value::u32(if n == 3 { 2000 } else { 1000 }));
        }
        w.offer(&mut b, sync());
        assert_eq!(b.period(), PERIOD, "nodes disagree");
        w.sdo(&mut b, 3, 0x1006, 0, Value::u32(1000));
        w.offer(&mut b, sync());
        assert_eq!(b.period(), 0.001);
        assert!((b.time() - (2.0 * PERIOD + 0.001)).abs() < 1e-12, "{}", b.time());
        let events: Vec<String> = b.take_events().iter().map(ToString::to_string).collect();
        assert!(events[0].contains("cycle periods 0x1006 differ"), "{events:?}");
        assert!(
            events[1].contains("0x1006 = 1000 µs: the plant steps 1 ms per SYNC (was 5 ms)"),
            "{events:?}"
        );
        let req = SdoRequest::Download {
            mux: Mux::new(0x1006, 0),
            value: Value::u32(50),
        };
        let out = w.offer(&mut b, req.to_frame(NodeId::new(1).unwrap()));
        assert!(out.iter().any(|f| f.data()[0] == 0x80), "50 µs refused: {out:?}");
    }

    #[test]
    fn on_two_buses_the_plant_steps_once_both_had_their_sync() {
        let (mut tx0, mut rx0) = (vec![Slot::default(); 64], vec![Slot::default(); 1]);
        let (mut tx1, mut rx1) = (vec![Slot::default(); 64], vec![Slot::default(); 1]);
        let mut buses = [
            FaultyBus::new(MemoryBus::new(&mut tx0, &mut rx0), FrameFaults::NONE),
            FaultyBus::new(MemoryBus::new(&mut tx1, &mut rx1), FrameFaults::NONE),
        ];
        assert!(matches!(
            bank(vec![]).on_buses(vec![0, 2, 2]),
            Err(DrivesError::EmptyBus)
        ));
        let mut bank = bank(vec![]).on_buses(vec![0, 1, 1]).unwrap();
        assert_eq!(bank.buses(), 2);
        let sent = |b: usize, buses: &mut [FaultyBus<MemoryBus<'_>>]| {
            let mut ids = Vec::new();
            while let Some((f, _)) = buses[b].inner().take_sent() {
                ids.push(f.id());
            }
            ids.sort();
            ids
        };
        // Each node boots up on its own bus.
        bank.poll_all(Instant::ZERO, &mut buses);
        assert_eq!(sent(0, &mut buses), [0x701]);
        assert_eq!(sent(1, &mut buses), [0x702, 0x703]);
        // A frame on bus 0 reaches node 1 only: an NMT reset of every node.
        let reset = CanFrame::new(0x000, &[0x81, 0]).unwrap();
        bank.receive_on(Instant::ZERO, 0, &reset, &mut buses);
        assert_eq!(sent(0, &mut buses), [0x701]);
        assert_eq!(sent(1, &mut buses), Vec::<u16>::new());
        bank.receive_on(Instant::ZERO, 0, &sync(), &mut buses);
        assert_eq!(bank.syncs(), 0, "bus 1 has not had its SYNC yet");
        bank.receive_on(Instant::ZERO, 1, &sync(), &mut buses);
        assert_eq!(bank.syncs(), 1);
        // Bus 1 silent: bus 0's SYNC 2 ends step 1 without it.
        bank.receive_on(Instant::ZERO, 0, &sync(), &mut buses);
        assert_eq!(bank.syncs(), 1);
        bank.receive_on(Instant::ZERO, 0, &sync(), &mut buses);
        assert_eq!(bank.syncs(), 2);
        assert!((bank.time() - 2.0 * PERIOD).abs() < 1e-12, "{}", bank.time());
    }
}
