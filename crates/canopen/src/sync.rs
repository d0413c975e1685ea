//! SYNC layer: the producer the master's cycle runs on, and a consumer that
//! counts SYNCs on the drive side.

use crate::bus::{BusError, CanBus};
use crate::frame::CanFrame;
use crate::stats::IgnoredFrames;
use crate::time::{Duration, Instant};
use crate::wire;
use crate::wire::sync::{MAX_COUNTER, SyncRepr};

/// Periodic SYNC producer, optionally with the synchronous counter.
#[derive(Debug)]
pub struct Producer {
    period: Duration,
    overflow: Option<u8>,
    counter: u8,
    next: Option<Instant>,
    sent: u64,
}

impl Producer {
    /// SYNC every `period`; `counter_overflow` is object 0x1019: `None` (or
    /// 0/1) sends counter-less SYNCs, `Some(2..=240)` counts 1..=overflow.
    /// Values above 240 are clamped to 240.
    pub fn new(period: Duration, counter_overflow: Option<u8>) -> Producer {
        Producer {
            period,
            overflow: counter_overflow.filter(|&c| c >= 2).map(|c| c.min(MAX_COUNTER)),
            counter: 0,
            next: None,
            sent: 0,
        }
    }

    /// SYNCs sent so far.
    pub const fn sent(&self) -> u64 {
        self.sent
    }

    fn next_repr(&self) -> SyncRepr {
        SyncRepr {
            counter: self
                .overflow
                .map(|o| if self.counter >= o { 1 } else { self.counter + 1 }),
        }
    }

    /// Send one SYNC now, regardless of the period (for loops that pace
    /// themselves with an absolute sleep). Returns the counter sent.
    ///
    /// # Real-time
    /// No allocation, no panic, one `try_send`.
    pub fn send_now<B: CanBus + ?Sized>(&mut self, bus: &mut B) -> Result<Option<u8>, BusError> {
        let repr = self.next_repr();
        bus.try_send(&repr.to_frame())?;
        if let Some(c) = repr.counter {
            self.counter = c;
        }
        self.sent = self.sent.wrapping_add(1);
        Ok(repr.counter)
    }

    /// Send a SYNC if one is due. The first call sends at once; later ones
    /// every `period`. A late call sends one SYNC and re-bases the schedule
    /// on `now` (missed SYNCs are not sent in a burst). Returns whether one
    /// was sent.
    ///
    /// # Real-time
    /// No allocation, no panic, at most one `try_send`.
    pub fn poll<B: CanBus + ?Sized>(&mut self, now: Instant, bus: &mut B) -> Result<bool, BusError> {
        let due = self.next.is_none_or(|t| now >= t);
        if !due {
            return Ok(false);
        }
        self.send_now(bus)?;
        let mut next = self.next.unwrap_or(now) + self.period;
        if next <= now {
            next = now + self.period;
        }
        self.next = Some(next);
        Ok(true)
    }

    /// When the next SYNC is due (`Instant::ZERO` before the first).
    pub fn poll_at(&self) -> Option<Instant> {
        Some(self.next.unwrap_or(Instant::ZERO))
    }
}

/// Drive-side SYNC receiver.
#[derive(Debug, Default)]
pub struct Consumer {
    received: u64,
    last_counter: Option<u8>,
    ignored: IgnoredFrames,
}

impl Consumer {
    /// A consumer that has seen nothing.
    pub const fn new() -> Consumer {
        Consumer {
            received: 0,
            last_counter: None,
            ignored: IgnoredFrames {
                wrong_length: 0,
                unknown_id: 0,
                malformed: 0,
            },
        }
    }

    /// Offer a frame; returns the SYNC if it is a valid one. Bad SYNCs
    /// (length > 1, counter 0 or > 240) are counted and ignored.
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn receive(&mut self, frame: &CanFrame) -> Option<SyncRepr> {
        match SyncRepr::from_frame(frame) {
            Ok(repr) => {
                self.received = self.received.wrapping_add(1);
                self.last_counter = repr.counter;
                Some(repr)
            }
            Err(wire::Error::WrongId) => None,
            Err(e) => {
                self.ignored.count(e);
                None
            }
        }
    }

    /// Valid SYNCs received.
    pub const fn received(&self) -> u64 {
        self.received
    }

    /// Counter of the last SYNC (None if it had none).
    pub const fn last_counter(&self) -> Option<u8> {
        self.last_counter
    }

    /// SYNC frames ignored.
    pub const fn ignored(&self) -> &IgnoredFrames {
        &self.ignored
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::bus::{MemoryBus, Slot};

    #[test]
    fn periodic_with_counter_wraps_at_overflow() {
        let (mut tx, mut rx) = ([Slot::default(); 16], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut p = Producer::new(Duration::from_millis(1), Some(3));
        let mut consumer = Consumer::new();
        let mut counters = [0u8; 5];
        let mut n = 0;
        for t in (0..=5000).step_by(250) {
            if p.poll(Instant::from_micros(t), &mut bus).unwrap() {
                let (frame, _) = bus.take_sent().unwrap();
                counters[n] = consumer.receive(&frame).and_then(|r| r.counter).unwrap();
                n += 1;
                if n == counters.len() {
                    break;
                }
            }
        }
        assert_eq!(counters, [1, 2, 3, 1, 2]);
        assert_eq!(p.sent(), 5);
        assert_eq!(p.poll_at(), Some(Instant::from_micros(5000)));
    }

    #[test]
    fn counterless_and_late_poll() {
        let (mut tx, mut rx) = ([Slot::default(); 4], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut p = Producer::new(Duration::from_millis(1), None);
        assert!(p.poll(Instant::from_micros(100), &mut bus).unwrap());
        assert_eq!(bus.take_sent().unwrap().0, CanFrame::new(0x080, &[]).unwrap());
        assert!(!p.poll(Instant::from_micros(1099), &mut bus).unwrap());
        // 3.5 periods late: one SYNC, next one a period after now.
        assert!(p.poll(Instant::from_micros(4600), &mut bus).unwrap());
        assert_eq!(p.poll_at(), Some(Instant::from_micros(5600)));
        let mut c = Consumer::new();
        assert!(c.receive(&CanFrame::new(0x080, &[0, 0]).unwrap()).is_none());
        assert!(c.receive(&CanFrame::new(0x080, &[0]).unwrap()).is_none());
        assert_eq!((c.ignored().wrong_length, c.ignored().malformed), (1, 1));
    }
}
