//! EMCY layer: the drive-side producer (a small queue with inhibit time,
//! object 0x1015) and a master-side listener.

use crate::bus::{BusError, CanBus};
use crate::frame::CanFrame;
use crate::stats::IgnoredFrames;
use crate::time::{Duration, Instant};
use crate::wire;
use crate::wire::cob_id::NodeId;
use crate::wire::emcy::EmcyRepr;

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
}
