//! Transport layer: the [`CanBus`] trait every state machine sends through,
//! and [`MemoryBus`], an in-memory bus on caller-provided storage for tests
//! and in-process simulation.
//!
//! A `CanBus` is non-blocking: `try_send` fails with [`BusError::Full`]
//! instead of waiting, `try_recv` returns `Ok(None)` when nothing is queued.

use crate::frame::CanFrame;
use crate::time::Instant;
use core::fmt;

/// Why a bus operation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BusError {
    /// No room to queue the frame now; retry later.
    Full,
    /// The interface is down (or its controller is bus-off and has not
    /// recovered: nothing can be sent).
    Down,
    /// The CAN controller went bus-off (an error frame said so).
    BusOff,
    /// The CAN controller is error-passive (an error frame said so): the
    /// bus has had many errors, frames may be lost.
    ErrorPassive,
    /// An operating-system error (errno), from OS-backed transports.
    Io(i32),
}

impl fmt::Display for BusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BusError::Full => f.write_str("transmit queue full"),
            BusError::Down => f.write_str("CAN interface down"),
            BusError::BusOff => f.write_str("CAN controller bus-off"),
            BusError::ErrorPassive => f.write_str("CAN controller error-passive"),
            BusError::Io(errno) => write!(f, "CAN I/O error (errno {errno})"),
        }
    }
}

impl core::error::Error for BusError {}

/// A non-blocking CAN transport.
pub trait CanBus {
    /// Queue `frame` for transmission without blocking.
    fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError>;

    /// Take one received frame with its receive timestamp, without blocking;
    /// `Ok(None)` when none is waiting.
    fn try_recv(&mut self) -> Result<Option<(CanFrame, Instant)>, BusError>;

    /// The time now on the clock of the receive timestamps, so a caller can
    /// tell a frame received before something it sends from one received
    /// after it (`None`: no such clock; the default).
    ///
    /// # Real-time
    /// No allocation; at most one clock read.
    fn stamp_now(&self) -> Option<Instant> {
        None
    }
}

impl<B: CanBus + ?Sized> CanBus for &mut B {
    fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        (**self).try_send(frame)
    }
    fn try_recv(&mut self) -> Result<Option<(CanFrame, Instant)>, BusError> {
        (**self).try_recv()
    }
    fn stamp_now(&self) -> Option<Instant> {
        (**self).stamp_now()
    }
}

/// One slot of a [`FrameRing`].
pub type Slot = (CanFrame, Instant);

/// A fixed-capacity FIFO of timestamped frames over caller storage.
#[derive(Debug)]
pub struct FrameRing<'a> {
    slots: &'a mut [Slot],
    head: usize,
    len: usize,
    overflows: u32,
}

impl<'a> FrameRing<'a> {
    /// A ring holding up to `slots.len()` frames.
    pub fn new(slots: &'a mut [Slot]) -> FrameRing<'a> {
        FrameRing {
            slots,
            head: 0,
            len: 0,
            overflows: 0,
        }
    }

    /// Append; `Err(Full)` (and the overflow counter bumped) when full.
    pub fn push(&mut self, frame: CanFrame, at: Instant) -> Result<(), BusError> {
        let cap = self.slots.len();
        if self.len >= cap {
            self.overflows = self.overflows.wrapping_add(1);
            return Err(BusError::Full);
        }
        let i = (self.head + self.len) % cap;
        if let Some(slot) = self.slots.get_mut(i) {
            *slot = (frame, at);
            self.len += 1;
            Ok(())
        } else {
            Err(BusError::Full)
        }
    }

    /// Remove the oldest frame.
    pub fn pop(&mut self) -> Option<Slot> {
        if self.len == 0 {
            return None;
        }
        let slot = *self.slots.get(self.head)?;
        self.head = (self.head + 1) % self.slots.len();
        self.len -= 1;
        Some(slot)
    }

    /// Frames queued.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Pushes refused because the ring was full.
    pub fn overflows(&self) -> u32 {
        self.overflows
    }
}

/// One node's end of an in-memory bus: a transmit ring filled by
/// [`CanBus::try_send`] and a receive ring drained by [`CanBus::try_recv`].
/// [`deliver`] moves frames between ends, like the wire would.
#[derive(Debug)]
pub struct MemoryBus<'a> {
    tx: FrameRing<'a>,
    rx: FrameRing<'a>,
    now: Instant,
}

impl<'a> MemoryBus<'a> {
    /// An end with `tx` and `rx` storage.
    pub fn new(tx: &'a mut [Slot], rx: &'a mut [Slot]) -> MemoryBus<'a> {
        MemoryBus {
            tx: FrameRing::new(tx),
            rx: FrameRing::new(rx),
            now: Instant::ZERO,
        }
    }

    /// Set the time stamped on frames sent from now on.
    pub fn set_time(&mut self, now: Instant) {
        self.now = now;
    }

    /// Take the oldest frame this end sent.
    pub fn take_sent(&mut self) -> Option<Slot> {
        self.tx.pop()
    }

    /// Put a frame in this end's receive queue as if it came off the wire.
    pub fn inject(&mut self, frame: CanFrame, at: Instant) -> Result<(), BusError> {
        self.rx.push(frame, at)
    }

    /// Frames waiting to be received.
    pub fn pending_rx(&self) -> usize {
        self.rx.len()
    }

    /// Frames sent and not yet delivered.
    pub fn pending_tx(&self) -> usize {
        self.tx.len()
    }

    /// Frames lost because the receive ring was full.
    pub fn rx_overflows(&self) -> u32 {
        self.rx.overflows()
    }
}

impl CanBus for MemoryBus<'_> {
    fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        self.tx.push(*frame, self.now)
    }

    fn try_recv(&mut self) -> Result<Option<(CanFrame, Instant)>, BusError> {
        Ok(self.rx.pop())
    }

    /// The time of [`MemoryBus::set_time`].
    fn stamp_now(&self) -> Option<Instant> {
        Some(self.now)
    }
}

/// Broadcast every frame sent on one end to the receive queue of every other
/// end, in send order per end, ends taken in slice order. Returns the number
/// of frames moved off transmit queues. A full receive queue drops the frame
/// for that end (counted in its [`MemoryBus::rx_overflows`]), like a CAN
/// controller overrun.
///
/// # Real-time
/// No allocation or panic; O(frames × ends).
pub fn deliver(ends: &mut [&mut MemoryBus<'_>]) -> usize {
    let mut moved = 0;
    for i in 0..ends.len() {
        while let Some((frame, at)) = ends.get_mut(i).and_then(|e| e.take_sent()) {
            moved += 1;
            for (j, end) in ends.iter_mut().enumerate() {
                if j != i {
                    // Overflow is counted by the ring.
                    let _ = end.inject(frame, at);
                }
            }
        }
    }
    moved
}

#[cfg(test)]
mod test {
    use super::*;

    fn f(id: u16) -> CanFrame {
        CanFrame::new(id, &[id as u8]).unwrap()
    }

    #[test]
    fn ring_is_fifo_and_bounded() {
        let mut storage = [Slot::default(); 3];
        let mut ring = FrameRing::new(&mut storage);
        for id in 1..=3 {
            ring.push(f(id), Instant::from_micros(u64::from(id))).unwrap();
        }
        assert_eq!(ring.push(f(4), Instant::ZERO), Err(BusError::Full));
        assert_eq!(ring.overflows(), 1);
        assert_eq!(ring.pop().map(|s| s.0.id()), Some(1));
        ring.push(f(5), Instant::ZERO).unwrap();
        let order: [u16; 3] = core::array::from_fn(|_| ring.pop().map(|s| s.0.id()).unwrap_or(0));
        assert_eq!(order, [2, 3, 5]);
        assert!(ring.pop().is_none());
    }

    #[test]
    fn deliver_broadcasts_to_other_ends_with_timestamp() {
        let (mut t1, mut r1, mut t2, mut r2, mut t3, mut r3) = (
            [Slot::default(); 4],
            [Slot::default(); 4],
            [Slot::default(); 4],
            [Slot::default(); 4],
            [Slot::default(); 4],
            [Slot::default(); 1],
        );
        let mut a = MemoryBus::new(&mut t1, &mut r1);
        let mut b = MemoryBus::new(&mut t2, &mut r2);
        let mut c = MemoryBus::new(&mut t3, &mut r3);
        a.set_time(Instant::from_micros(10));
        a.try_send(&f(0x10)).unwrap();
        a.try_send(&f(0x11)).unwrap();
        b.try_send(&f(0x20)).unwrap();
        assert_eq!(deliver(&mut [&mut a, &mut b, &mut c]), 3);
        assert_eq!(a.try_recv().unwrap().map(|s| s.0.id()), Some(0x20));
        assert_eq!(a.try_recv().unwrap(), None);
        assert_eq!(b.try_recv().unwrap(), Some((f(0x10), Instant::from_micros(10))));
        assert_eq!(b.try_recv().unwrap().map(|s| s.0.id()), Some(0x11));
        // c has one slot: the first frame arrives, the others overflow.
        assert_eq!(c.try_recv().unwrap().map(|s| s.0.id()), Some(0x10));
        assert_eq!(c.rx_overflows(), 2);
    }
}
