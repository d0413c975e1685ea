//! EMCY layer: the drive-side producer (a small queue with inhibit time,
//! object 0x1015), a master-side listener, and the master's classification
//! of an EMCY as a fault or a warning ([`classify_emcy`]).

use crate::bus::{BusError, CanBus};
use crate::ds402::{SW_FAULT, SW_WARNING};
use crate::frame::CanFrame;
use crate::stats::IgnoredFrames;
use crate::time::{Duration, Instant};
use crate::wire;
use crate::wire::cob_id::NodeId;
use crate::wire::emcy::EmcyRepr;

/// What an EMCY means to the master: stop, or count and go on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EmcyClass {
    /// Stop every axis.
    Fault,
    /// Count and report; keep running.
    Warning,
}

/// Classify an EMCY with a non-zero `code` (CiA 301 §7.2.7): a drive sends
/// one both when it faults and when a warning condition starts, and the
/// code alone does not tell them apart (0x8311 "excess torque" is a fault
/// on some drives and a warning on others), nor does the error register
/// (bit 0, generic error, is set for both). CiA 402 makes the statusword
/// the authority, so `statusword_after` is the first statusword the drive
/// sent after the EMCY, and `reset_after` says whether an error-reset EMCY
/// (0x0000) from the same drive followed it:
///
/// 1. statusword bit 3 (fault, or fault reaction active) → [`EmcyClass::Fault`];
/// 2. statusword bit 7 (warning) → [`EmcyClass::Warning`];
/// 3. an error reset followed → warning (the condition came and went);
/// 4. error register 0 → warning (no error condition active, 1001h);
/// 5. otherwise → fault (an unexplained error condition).
///
/// # Real-time
/// Pure, constant time.
pub const fn classify_emcy(
    code: u16,
    error_register: u8,
    statusword_after: u16,
    reset_after: bool,
) -> EmcyClass {
    let _ = code;
    if statusword_after & SW_FAULT != 0 {
        EmcyClass::Fault
    } else if statusword_after & SW_WARNING != 0 || reset_after || error_register == 0 {
        EmcyClass::Warning
    } else {
        EmcyClass::Fault
    }
}

/// Emergencies a [`Producer`] can queue.
pub const QUEUE_LEN: usize = 4;

/// An emergency received from a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Emergency {
    /// Producer.
    pub node: NodeId,
    /// Contents.
    pub repr: EmcyRepr,
}

/// EMCY producer with a fixed queue.
#[derive(Debug)]
pub struct Producer {
    node: NodeId,
    inhibit: Duration,
    last_sent: Option<Instant>,
    queue: [EmcyRepr; QUEUE_LEN],
    head: usize,
    len: usize,
    dropped: u32,
}

impl Producer {
    /// A producer for `node` sending at most one EMCY per `inhibit`.
    pub const fn new(node: NodeId, inhibit: Duration) -> Producer {
        Producer {
            node,
            inhibit,
            last_sent: None,
            queue: [EmcyRepr {
                error_code: 0,
                error_register: 0,
                vendor: [0; 5],
            }; QUEUE_LEN],
            head: 0,
            len: 0,
            dropped: 0,
        }
    }

    /// Queue an emergency. When the queue is full the newest report is
    /// dropped and counted (see [`dropped`](Self::dropped)); returns whether it
    /// was queued.
    pub fn report(&mut self, repr: EmcyRepr) -> bool {
        if self.len >= QUEUE_LEN {
            self.dropped = self.dropped.wrapping_add(1);
            return false;
        }
        if let Some(slot) = self.queue.get_mut((self.head + self.len) % QUEUE_LEN) {
            *slot = repr;
            self.len += 1;
        }
        true
    }

    /// Reports dropped because the queue was full.
    pub const fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Emergencies waiting.
    pub const fn pending(&self) -> usize {
        self.len
    }

    /// Send the oldest queued emergency if the inhibit time has passed.
    ///
    /// # Real-time
    /// No allocation, no panic, at most one `try_send`.
    pub fn poll<B: CanBus + ?Sized>(&mut self, now: Instant, bus: &mut B) -> Result<bool, BusError> {
        if self.len == 0 || self.last_sent.is_some_and(|t| now < t + self.inhibit) {
            return Ok(false);
        }
        let Some(repr) = self.queue.get(self.head).copied() else {
            return Ok(false);
        };
        bus.try_send(&repr.to_frame(self.node))?;
        self.head = (self.head + 1) % QUEUE_LEN;
        self.len -= 1;
        self.last_sent = Some(now);
        Ok(true)
    }

    /// When the next queued emergency may be sent.
    pub fn poll_at(&self) -> Option<Instant> {
        if self.len == 0 {
            return None;
        }
        Some(self.last_sent.map_or(Instant::ZERO, |t| t + self.inhibit))
    }
}

/// Master-side EMCY receiver for all nodes.
#[derive(Debug, Default)]
pub struct Listener {
    ignored: IgnoredFrames,
}

impl Listener {
    /// A listener that has seen nothing.
    pub const fn new() -> Listener {
        Listener {
            ignored: IgnoredFrames {
                wrong_length: 0,
                unknown_id: 0,
                malformed: 0,
            },
        }
    }

    /// Offer a frame; returns the emergency for ids 0x081..=0x0FF with 8
    /// bytes. EMCY ids with another length are counted and ignored.
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn receive(&mut self, frame: &CanFrame) -> Option<Emergency> {
        match EmcyRepr::from_frame(frame) {
            Ok((node, repr)) => Some(Emergency { node, repr }),
            Err(wire::Error::WrongId) => None,
            Err(e) => {
                self.ignored.count(e);
                None
            }
        }
    }

    /// EMCY frames ignored.
    pub const fn ignored(&self) -> &IgnoredFrames {
        &self.ignored
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::bus::{MemoryBus, Slot};
    use crate::ds402::State;

    fn emcy(code: u16) -> EmcyRepr {
        EmcyRepr {
            error_code: code,
            error_register: 0x01,
            vendor: [0; 5],
        }
    }

    #[test]
    fn inhibit_time_queue_and_listener() {
        let node = NodeId::new(1).unwrap();
        let (mut tx, mut rx) = ([Slot::default(); 8], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut p = Producer::new(node, Duration::from_millis(10));
        for code in [0x2310, 0x3210, 0x4310, 0x5530] {
            assert!(p.report(emcy(code)));
        }
        assert!(!p.report(emcy(0x6000)));
        assert_eq!(p.dropped(), 1);
        assert!(p.poll(Instant::from_millis(0), &mut bus).unwrap());
        assert!(!p.poll(Instant::from_millis(9), &mut bus).unwrap());
        assert_eq!(p.poll_at(), Some(Instant::from_millis(10)));
        assert!(p.poll(Instant::from_millis(10), &mut bus).unwrap());
        let mut l = Listener::new();
        let first = bus.take_sent().map(|s| s.0).unwrap();
        assert_eq!(first.data(), &[0x10, 0x23, 0x01, 0, 0, 0, 0, 0]);
        assert_eq!(
            l.receive(&first),
            Some(Emergency {
                node,
                repr: emcy(0x2310)
            })
        );
        assert_eq!(
            l.receive(&bus.take_sent().unwrap().0).map(|e| e.repr.error_code),
            Some(0x3210)
        );
        assert_eq!(l.receive(&CanFrame::new(0x081, &[1, 2]).unwrap()), None);
        assert_eq!(l.receive(&CanFrame::new(0x080, &[]).unwrap()), None);
        assert_eq!(l.ignored().wrong_length, 1);
        assert_eq!(p.pending(), 2);
    }

    /// Operation enabled (0x27) plus bits.
    const OP_ENABLED: u16 = 0x0027;

    #[test]
    fn an_emcy_followed_by_a_fault_statusword_is_a_fault() {
        // Fault reaction active (0x0F) and fault (0x08), whatever the code.
        for sw in [0x000F, 0x0008, 0x0008 | SW_WARNING] {
            for code in [0x2310, 0x8311, 0x7305] {
                assert_eq!(
                    classify_emcy(code, 0x01, sw, false),
                    EmcyClass::Fault,
                    "{sw:#06x} {code:#06x}"
                );
                // Even a reset afterwards does not make a fault a warning.
                assert_eq!(classify_emcy(code, 0x01, sw, true), EmcyClass::Fault);
            }
        }
    }

    #[test]
    fn the_torque_limit_warning_keeps_running() {
        // rtarm-sim's torque limit: still operation enabled, bits 7 and 11,
        // error register generic.
        let sw = OP_ENABLED | SW_WARNING | (1 << 11);
        assert_eq!(State::from_statusword(sw), State::OperationEnabled);
        assert_eq!(classify_emcy(0x8311, 0x01, sw, false), EmcyClass::Warning);
    }

    #[test]
    fn an_unexplained_error_condition_is_a_fault() {
        // Still enabled, no warning bit, error register says an error is
        // active, no reset: stop.
        assert_eq!(classify_emcy(0x8311, 0x01, OP_ENABLED, false), EmcyClass::Fault);
        assert_eq!(classify_emcy(0x3210, 0x05, OP_ENABLED, false), EmcyClass::Fault);
    }

    #[test]
    fn a_condition_that_cleared_or_reports_no_error_is_a_warning() {
        assert_eq!(classify_emcy(0x8120, 0x01, OP_ENABLED, true), EmcyClass::Warning);
        assert_eq!(classify_emcy(0x8120, 0x00, OP_ENABLED, false), EmcyClass::Warning);
    }
}
