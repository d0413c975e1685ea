//! NMT layer: master commands and the slave (drive-side) NMT state machine
//! with its boot-up message.
//!
//! Slave states (CiA 301 fig. 48): Initialising → (boot-up message sent) →
//! Pre-operational ⇄ Operational ⇄ Stopped; reset node / reset communication
//! return to Initialising from anywhere. The heartbeat of the node reports
//! [`Slave::heartbeat_state`] (see [`crate::heartbeat::Producer`]).

use crate::bus::{BusError, CanBus};
use crate::frame::CanFrame;
use crate::stats::IgnoredFrames;
use crate::wire;
use crate::wire::cob_id::NodeId;
use crate::wire::heartbeat::{HeartbeatRepr, NmtState};
use crate::wire::nmt::{NmtCommand, NmtRepr};

pub use crate::wire::nmt::NmtCommand as Command;

/// Send one NMT command to `node` (`None` = all nodes).
///
/// # Real-time
/// No allocation, no panic, one `try_send`.
pub fn send_command<B: CanBus + ?Sized>(
    bus: &mut B,
    command: NmtCommand,
    node: Option<NodeId>,
) -> Result<(), BusError> {
    let repr = NmtRepr {
        command,
        node: node.map_or(0, NodeId::raw),
    };
    bus.try_send(&repr.to_frame())
}

/// NMT state of a slave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlaveState {
    /// After power-on or reset, until the boot-up message is sent.
    Initialising,
    /// SDO allowed, PDO not.
    PreOperational,
    /// SDO and PDO allowed.
    Operational,
    /// Only NMT and heartbeat.
    Stopped,
}

/// A reset the application must carry out (re-initialise its objects).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reset {
    /// Reset node: application and communication objects.
    Node,
    /// Reset communication: communication objects (0x1000..0x1FFF) only.
    Communication,
}

/// Drive-side NMT state machine.
#[derive(Debug)]
pub struct Slave {
    node: NodeId,
    state: SlaveState,
    reset: Option<Reset>,
    ignored: IgnoredFrames,
}

impl Slave {
    /// A slave in Initialising; the first [`poll`](Self::poll) sends the
    /// boot-up message and enters pre-operational.
    pub const fn new(node: NodeId) -> Slave {
        Slave {
            node,
            state: SlaveState::Initialising,
            reset: None,
            ignored: IgnoredFrames {
                wrong_length: 0,
                unknown_id: 0,
                malformed: 0,
            },
        }
    }

    /// Current state.
    pub const fn state(&self) -> SlaveState {
        self.state
    }

    /// The state byte a heartbeat reports now.
    pub const fn heartbeat_state(&self) -> NmtState {
        match self.state {
            SlaveState::Initialising => NmtState::BootUp,
            SlaveState::PreOperational => NmtState::PreOperational,
            SlaveState::Operational => NmtState::Operational,
            SlaveState::Stopped => NmtState::Stopped,
        }
    }

    /// PDOs may be sent and received only when operational.
    pub const fn pdo_allowed(&self) -> bool {
        matches!(self.state, SlaveState::Operational)
    }

    /// SDOs are served in pre-operational and operational.
    pub const fn sdo_allowed(&self) -> bool {
        matches!(self.state, SlaveState::PreOperational | SlaveState::Operational)
    }

    /// NMT frames that were ignored.
    pub const fn ignored(&self) -> &IgnoredFrames {
        &self.ignored
    }

    /// The reset requested by the last reset command, once.
    pub fn take_reset(&mut self) -> Option<Reset> {
        self.reset.take()
    }

    /// Offer a received frame; returns `true` for NMT frames (id 0x000).
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn receive(&mut self, frame: &CanFrame) -> bool {
        let repr = match NmtRepr::from_frame(frame) {
            Ok(r) => r,
            Err(wire::Error::WrongId) => return false,
            Err(e) => {
                self.ignored.count(e);
                return true;
            }
        };
        if !repr.addresses(self.node.raw()) {
            return true;
        }
        self.state = match (repr.command, self.state) {
            (NmtCommand::Unknown(_), s) => {
                self.ignored.count(wire::Error::Malformed);
                s
            }
            // Not booted yet: only resets apply.
            (NmtCommand::ResetNode, _) => {
                self.reset = Some(Reset::Node);
                SlaveState::Initialising
            }
            (NmtCommand::ResetCommunication, _) => {
                self.reset = Some(Reset::Communication);
                SlaveState::Initialising
            }
            (_, SlaveState::Initialising) => SlaveState::Initialising,
            (NmtCommand::Start, _) => SlaveState::Operational,
            (NmtCommand::Stop, _) => SlaveState::Stopped,
            (NmtCommand::EnterPreOperational, _) => SlaveState::PreOperational,
        };
        true
    }

    /// In Initialising, send the boot-up message (0x700 + node, 0x00) and
    /// enter pre-operational; on a bus error, stay and retry next time.
    ///
    /// # Real-time
    /// No allocation, no panic, at most one `try_send`.
    pub fn poll<B: CanBus + ?Sized>(&mut self, bus: &mut B) -> Result<(), BusError> {
        if self.state == SlaveState::Initialising {
            bus.try_send(
                &HeartbeatRepr {
                    state: NmtState::BootUp,
                }
                .to_frame(self.node),
            )?;
            self.state = SlaveState::PreOperational;
        }
        Ok(())
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::bus::{MemoryBus, Slot};

    #[test]
    fn boot_up_then_commands() {
        let node = NodeId::new(3).unwrap();
        let (mut tx, mut rx) = ([Slot::default(); 4], [Slot::default(); 4]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut slave = Slave::new(node);
        // Commands before boot-up are ignored (except resets).
        assert!(
            slave.receive(
                &NmtRepr {
                    command: NmtCommand::Start,
                    node: 3
                }
                .to_frame()
            )
        );
        assert_eq!(slave.state(), SlaveState::Initialising);
        slave.poll(&mut bus).unwrap();
        assert_eq!(
            bus.take_sent().map(|s| s.0),
            Some(CanFrame::new(0x703, &[0x00]).unwrap())
        );
        assert_eq!(slave.state(), SlaveState::PreOperational);
        slave.poll(&mut bus).unwrap();
        assert_eq!(bus.pending_tx(), 0, "boot-up is sent once");

        let cmd = |c, n| NmtRepr { command: c, node: n }.to_frame();
        slave.receive(&cmd(NmtCommand::Start, 0));
        assert_eq!(slave.state(), SlaveState::Operational);
        assert!(slave.pdo_allowed());
        slave.receive(&cmd(NmtCommand::Stop, 4)); // another node
        assert_eq!(slave.state(), SlaveState::Operational);
        slave.receive(&cmd(NmtCommand::Stop, 3));
        assert_eq!(slave.state(), SlaveState::Stopped);
        assert!(!slave.sdo_allowed());
        slave.receive(&cmd(NmtCommand::EnterPreOperational, 3));
        assert_eq!(slave.heartbeat_state(), NmtState::PreOperational);
        slave.receive(&cmd(NmtCommand::Unknown(0x55), 3));
        assert_eq!(slave.ignored().malformed, 1);
        slave.receive(&CanFrame::new(0x000, &[0x01]).unwrap());
        assert_eq!(slave.ignored().wrong_length, 1);
        assert_eq!(slave.state(), SlaveState::PreOperational);
        slave.receive(&cmd(NmtCommand::ResetCommunication, 0));
        assert_eq!(slave.take_reset(), Some(Reset::Communication));
        assert_eq!(slave.take_reset(), None);
        slave.poll(&mut bus).unwrap();
        assert_eq!(bus.take_sent().map(|s| s.0.data()[0]), Some(0x00));
        assert!(!slave.receive(&CanFrame::new(0x080, &[]).unwrap()));
    }

    #[test]
    fn master_command_bytes() {
        let (mut tx, mut rx) = ([Slot::default(); 2], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        send_command(&mut bus, NmtCommand::Start, None).unwrap();
        send_command(&mut bus, NmtCommand::ResetNode, NodeId::new(9).ok()).unwrap();
        assert_eq!(
            bus.take_sent().map(|s| s.0),
            Some(CanFrame::new(0, &[0x01, 0x00]).unwrap())
        );
        assert_eq!(
            bus.take_sent().map(|s| s.0),
            Some(CanFrame::new(0, &[0x81, 0x09]).unwrap())
        );
    }
}
