//! Drive bring-up before the cycle starts, as a state machine that takes
//! time as input: NMT enter pre-operational, the PDO layout of
//! [`crate::layout`] by SDO (one expedited client per axis, all axes in
//! parallel), the arm's [`CyclicMode`] (checked against the drive's
//! supported modes 0x6502 first), the rated torques read back, how each drive
//! watches rtarmd ([`layout::Supervision`]: heartbeats both ways, the
//! reaction to rtarmd's silence), then NMT start.
//! Enabling (CiA 402 shutdown → switch on → enable operation) follows in the
//! cycle itself ([`crate::controller`]), over the PDOs.
//!
//! Drive it with [`Bringup::poll`] until it returns
//! [`BringupStatus::Configured`] or [`BringupStatus::Failed`]; it never reads
//! a clock or sleeps, so tests run it on a fake clock.

use crate::layout::{self, CyclicMode, DriveLimits, Step, Supervision};
use core::fmt;
use rtarm_canopen::bus::{BusError, CanBus};
use rtarm_canopen::nmt;
use rtarm_canopen::sdo::{Client, Completion, Mux, SdoError};
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::wire::cob_id::NodeId;
use rtarm_canopen::wire::nmt::NmtCommand;

/// Most frames one [`Bringup::poll`] reads per bus.
const MAX_FRAMES_PER_POLL: usize = 64;

/// What went wrong in bring-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BringupErrorKind {
    /// An SDO transfer failed (after `tries` attempts when it timed out).
    Sdo {
        /// The object.
        mux: Mux,
        /// Why.
        error: SdoError,
        /// Attempts made.
        tries: u32,
    },
    /// The drive does not support the arm's mode (0x6502).
    ModeNotSupported {
        /// The mode asked for.
        mode: CyclicMode,
        /// Supported drive modes as read.
        modes: u32,
    },
    /// Rated torque 0x6076 is zero.
    NoRatedTorque,
    /// The whole bring-up took longer than its timeout.
    Timeout,
    /// The bus failed.
    Bus(BusError),
}

/// A bring-up failure, with the axis it concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BringupError {
    /// Axis index (joint order).
    pub axis: usize,
    /// Its node id.
    pub node: u8,
    /// What failed.
    pub kind: BringupErrorKind,
}

impl fmt::Display for BringupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "axis {} (node {}): ", self.axis + 1, self.node)?;
        match self.kind {
            BringupErrorKind::Sdo { mux, error, tries } => {
                let plural = if tries == 1 { "try" } else { "tries" };
                write!(
                    f,
                    "SDO {:#06x}:{}: {error} ({tries} {plural})",
                    mux.index, mux.sub
                )
            }
            BringupErrorKind::ModeNotSupported { mode, modes } => {
                let supported: Vec<&str> = CyclicMode::ALL
                    .into_iter()
                    .filter(|m| m.is_supported_by(modes))
                    .map(CyclicMode::name)
                    .collect();
                write!(
                    f,
                    "drive does not support {} ([drives] mode = {:?}; 0x6502 = {modes:#010x}, bit {} clear; \
                     it supports: {})",
                    mode.long_name(),
                    mode.name(),
                    mode.supported_bit(),
                    if supported.is_empty() {
                        "none of cst, csp, csv".to_string()
                    } else {
                        supported.join(", ")
                    }
                )
            }
            BringupErrorKind::NoRatedTorque => f.write_str("rated torque 0x6076 is 0"),
            BringupErrorKind::Timeout => {
                f.write_str("bring-up timed out (is the drive powered and on the bus?)")
            }
            BringupErrorKind::Bus(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for BringupError {}

/// Progress of [`Bringup::poll`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BringupStatus<const N: usize> {
    /// Still working.
    InProgress,
    /// Every drive is mapped, in the arm's mode and started; rated torques
    /// (mN·m).
    Configured {
        /// 0x6076 per axis.
        rated_torque_mnm: [u32; N],
    },
    /// Gave up.
    Failed(BringupError),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    PreOperational,
    Sdo,
    Start,
    Done,
    Failed(BringupError),
}

#[derive(Debug)]
struct AxisSetup {
    bus: usize,
    client: Client,
    step: usize,
    running: bool,
    rated_mnm: u32,
    /// Joint torque limit (N·m) and |G|, for 0x6072.
    torque_limit: (f64, f64),
    /// 0x607D and 0x6080.
    limits: DriveLimits,
    /// Attempts of the current step so far.
    tries: u32,
}

/// The bring-up of N axes spread over several buses.
#[derive(Debug)]
pub struct Bringup<const N: usize> {
    axes: [AxisSetup; N],
    phase: Phase,
    timeout: Duration,
    deadline: Option<Instant>,
    /// Times a timed-out SDO transfer is tried again.
    retries: u32,
    watch: Supervision,
    mode: CyclicMode,
}

impl<const N: usize> Bringup<N> {
    /// Bring up axis i = node `nodes[i].0` on bus `nodes[i].1`, its drive
    /// limited to the joint torque `torque_limits[i].0` (N·m) behind a gear
    /// of `torque_limits[i].1` and to `limits[i]`; each SDO transfer may take `sdo_timeout`,
    /// the whole bring-up `timeout`; a transfer that times out is tried
    /// again up to `retries` times (a drive still booting, a lost frame).
    /// Every drive is set to watch rtarmd as `watch` says, and runs in
    /// `mode`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        nodes: [(NodeId, usize); N],
        torque_limits: [(f64, f64); N],
        limits: [DriveLimits; N],
        sdo_timeout: Duration,
        retries: u32,
        timeout: Duration,
        watch: Supervision,
        mode: CyclicMode,
    ) -> Bringup<N> {
        Bringup {
            axes: core::array::from_fn(|i| AxisSetup {
                bus: nodes[i].1,
                client: Client::new(nodes[i].0, sdo_timeout),
                step: 0,
                running: false,
                rated_mnm: 0,
                torque_limit: torque_limits[i],
                limits: limits[i],
                tries: 0,
            }),
            phase: Phase::PreOperational,
            timeout,
            deadline: None,
            retries,
            watch,
            mode,
        }
    }

    fn fail(&mut self, axis: usize, kind: BringupErrorKind) -> BringupStatus<N> {
        let node = self.axes.get(axis).map_or(0, |a| a.client.node().raw());
        let e = BringupError { axis, node, kind };
        self.phase = Phase::Failed(e);
        BringupStatus::Failed(e)
    }

    /// Advance: send what is due on `buses` (indexed by the bus numbers
    /// given to [`new`](Self::new)), take the replies.
    ///
    /// # Real-time
    /// No allocation; at most 64 received frames per bus and one SDO frame
    /// per axis per call. Meant for start-up, before the RT loop.
    pub fn poll<B: CanBus>(&mut self, now: Instant, buses: &mut [B]) -> BringupStatus<N> {
        let deadline = *self.deadline.get_or_insert(now + self.timeout);
        match self.phase {
            Phase::Failed(e) => return BringupStatus::Failed(e),
            Phase::Done => return self.configured(),
            _ if now >= deadline => {
                let axis = self
                    .axes
                    .iter()
                    .position(|a| a.step < layout::setup_steps(self.mode))
                    .unwrap_or(0);
                return self.fail(axis, BringupErrorKind::Timeout);
            }
            Phase::PreOperational => {
                for i in 0..N {
                    let (bus, node) = (self.axes[i].bus, self.axes[i].client.node());
                    let Some(b) = buses.get_mut(bus) else {
                        return self.fail(i, BringupErrorKind::Bus(BusError::Down));
                    };
                    if let Err(e) = nmt::send_command(b, NmtCommand::EnterPreOperational, Some(node)) {
                        return self.fail(i, BringupErrorKind::Bus(e));
                    }
                }
                self.phase = Phase::Sdo;
                return BringupStatus::InProgress;
            }
            Phase::Sdo => {}
            Phase::Start => {
                for i in 0..N {
                    let (bus, node) = (self.axes[i].bus, self.axes[i].client.node());
                    let Some(b) = buses.get_mut(bus) else {
                        return self.fail(i, BringupErrorKind::Bus(BusError::Down));
                    };
                    if let Err(e) = nmt::send_command(b, NmtCommand::Start, Some(node)) {
                        return self.fail(i, BringupErrorKind::Bus(e));
                    }
                }
                self.phase = Phase::Done;
                return self.configured();
            }
        }
        // SDO phase: replies first.
        for (b, bus) in buses.iter_mut().enumerate() {
            for _ in 0..MAX_FRAMES_PER_POLL {
                let frame = match bus.try_recv() {
                    Ok(Some((frame, _))) => frame,
                    Ok(None) => break,
                    Err(e) => {
                        let axis = self.axes.iter().position(|a| a.bus == b).unwrap_or(0);
                        return self.fail(axis, BringupErrorKind::Bus(e));
                    }
                };
                // Boot-ups, heartbeats and EMCYs are not ours to handle here.
                for a in self.axes.iter_mut().filter(|a| a.bus == b) {
                    if a.client.receive(&frame) {
                        break;
                    }
                }
            }
        }
        let mut all_done = true;
        for i in 0..N {
            if let Some(kind) = self.advance(i, now) {
                return self.fail(i, kind);
            }
            let a = &mut self.axes[i];
            if let Some(bus) = buses.get_mut(a.bus)
                && let Err(e) = a.client.poll(now, bus)
                && e != BusError::Full
            {
                return self.fail(i, BringupErrorKind::Bus(e));
            }
            all_done &= a.step >= layout::setup_steps(self.mode) && !a.running;
        }
        if all_done {
            self.phase = Phase::Start;
        }
        BringupStatus::InProgress
    }

    /// Take axis `i`'s finished transfer and start its next one.
    fn advance(&mut self, i: usize, now: Instant) -> Option<BringupErrorKind> {
        let (retries, watch, mode) = (self.retries, self.watch, self.mode);
        let a = &mut self.axes[i];
        let node = a.client.node();
        if a.running {
            let result = a.client.take_result()?;
            a.running = false;
            let step = layout::setup_step(a.step, node, mode, &a.limits, &watch)?;
            a.tries += 1;
            let value = match result {
                Err(SdoError::Timeout) if a.tries <= retries => return None,
                Err(error) => {
                    return Some(BringupErrorKind::Sdo {
                        mux: step.mux(),
                        error,
                        tries: a.tries,
                    });
                }
                Ok(Completion::Uploaded(v)) => Some(v),
                Ok(Completion::Downloaded) => None,
            };
            match (step, value.map(|v| v.as_u32())) {
                (Step::CheckModes, Some(Ok(modes))) if !mode.is_supported_by(modes) => {
                    return Some(BringupErrorKind::ModeNotSupported { mode, modes });
                }
                (Step::ReadRatedTorque, Some(Ok(0))) => return Some(BringupErrorKind::NoRatedTorque),
                (Step::ReadRatedTorque, Some(Ok(mnm))) => a.rated_mnm = mnm,
                (Step::CheckModes | Step::ReadRatedTorque | Step::WriteMaxTorque, Some(Err(code))) => {
                    return Some(BringupErrorKind::Sdo {
                        mux: step.mux(),
                        error: SdoError::Abort(code),
                        tries: a.tries,
                    });
                }
                _ => {}
            }
            a.step += 1;
            a.tries = 0;
        }
        let step = layout::setup_step(a.step, node, mode, &a.limits, &watch)?;
        let started = match step {
            Step::Write(mux, value) => a.client.download(now, mux, value),
            Step::WriteMaxTorque => {
                let (limit, gear) = a.torque_limit;
                let permille = layout::max_torque_permille(limit, gear, a.rated_mnm);
                a.client
                    .download(now, step.mux(), rtarm_canopen::sdo::Value::u16(permille))
            }
            Step::CheckModes | Step::ReadRatedTorque => a.client.upload(now, step.mux()),
        };
        match started {
            Ok(()) => {
                a.running = true;
                None
            }
            // The abort of a timed-out try is still going out: next poll.
            Err(SdoError::Busy) => None,
            Err(error) => Some(BringupErrorKind::Sdo {
                mux: step.mux(),
                error,
                tries: a.tries + 1,
            }),
        }
    }

    fn configured(&self) -> BringupStatus<N> {
        let mut rated_torque_mnm = [0; N];
        for (r, a) in rated_torque_mnm.iter_mut().zip(&self.axes) {
            *r = a.rated_mnm;
        }
        BringupStatus::Configured { rated_torque_mnm }
    }
}
