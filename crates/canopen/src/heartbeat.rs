//! Heartbeat layer (NMT error control): the producer a drive runs (object
//! 0x1017) and the consumer the master runs per drive (object 0x1016).

use crate::bus::{BusError, CanBus};
use crate::frame::CanFrame;
use crate::stats::IgnoredFrames;
use crate::time::{Duration, Instant};
use crate::wire;
use crate::wire::cob_id::NodeId;
use crate::wire::heartbeat::{HeartbeatRepr, NmtState};

/// Heartbeat producer.
#[derive(Debug)]
pub struct Producer {
    node: NodeId,
    period: Option<Duration>,
    next: Option<Instant>,
}

impl Producer {
    /// Send a heartbeat every `period` (`None` or zero: disabled, as 0x1017 = 0).
    pub fn new(node: NodeId, period: Option<Duration>) -> Producer {
        Producer {
            node,
            period: period.filter(|p| *p > Duration::ZERO),
            next: None,
        }
    }

    /// Change the period (an SDO write to 0x1017); restarts the schedule.
    pub fn set_period(&mut self, period: Option<Duration>) {
        self.period = period.filter(|p| *p > Duration::ZERO);
        self.next = None;
    }

    /// The current period.
    pub const fn period(&self) -> Option<Duration> {
        self.period
    }

    /// Make the first heartbeat due at `now` (a master that wants to be
    /// watched at once), then every period.
    pub fn start(&mut self, now: Instant) {
        self.next = self.period.map(|_| now);
    }

    /// Whether a heartbeat is due at `now`: one period after the first
    /// call, then every period (re-based on `now` if a call is late). A
    /// `true` schedules the next one, so send it (on every bus the
    /// producer speaks on).
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn due(&mut self, now: Instant) -> bool {
        let Some(period) = self.period else {
            return false;
        };
        let next = *self.next.get_or_insert(now + period);
        if now < next {
            return false;
        }
        let mut following = next + period;
        if following <= now {
            following = now + period;
        }
        self.next = Some(following);
        true
    }

    /// The heartbeat frame of this producer carrying `state`.
    pub fn frame(&self, state: NmtState) -> CanFrame {
        HeartbeatRepr { state }.to_frame(self.node)
    }

    /// Send a heartbeat carrying `state` when one is [`due`](Self::due).
    /// On a bus error the heartbeat is retried on the next call.
    ///
    /// # Real-time
    /// No allocation, no panic, at most one `try_send`.
    pub fn poll<B: CanBus + ?Sized>(
        &mut self,
        now: Instant,
        state: NmtState,
        bus: &mut B,
    ) -> Result<bool, BusError> {
        let before = self.next;
        if !self.due(now) {
            return Ok(false);
        }
        if let Err(e) = bus.try_send(&self.frame(state)) {
            self.next = before.or(Some(now));
            return Err(e);
        }
        Ok(true)
    }

    /// When the next heartbeat is due (`None` when disabled or not started).
    pub fn poll_at(&self) -> Option<Instant> {
        self.period.and(self.next)
    }
}

/// Something a [`Consumer`] noticed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeartbeatEvent {
    /// The node sent its boot-up message (it was reset).
    BootUp,
    /// The reported NMT state changed.
    StateChanged {
        /// Previous state (`None` for the first heartbeat).
        from: Option<NmtState>,
        /// New state.
        to: NmtState,
    },
    /// No heartbeat within the consumer time since the last one.
    Timeout,
}

/// Heartbeat consumer for one producer node.
///
/// Monitoring starts at the first heartbeat (CiA 301) or at
/// [`arm`](Self::arm), whichever comes first.
#[derive(Debug, Clone, Copy)]
pub struct Consumer {
    node: NodeId,
    timeout: Duration,
    last: Option<Instant>,
    state: Option<NmtState>,
    timed_out: bool,
    ignored: IgnoredFrames,
}

impl Consumer {
    /// Watch `node`, reporting a timeout after `timeout` without heartbeat.
    pub const fn new(node: NodeId, timeout: Duration) -> Consumer {
        Consumer {
            node,
            timeout,
            last: None,
            state: None,
            timed_out: false,
            ignored: IgnoredFrames {
                wrong_length: 0,
                unknown_id: 0,
                malformed: 0,
            },
        }
    }

    /// Expect a heartbeat within the consumer time from `now` on, even if
    /// none was seen yet.
    pub fn arm(&mut self, now: Instant) {
        self.last = Some(now);
        self.timed_out = false;
    }

    /// Change the consumer time (an SDO write of this entry of 0x1016,
    /// the watched node the same): measured from the last heartbeat still.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }

    /// The consumer time.
    pub const fn timeout(&self) -> Duration {
        self.timeout
    }

    /// The node watched.
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Last reported state.
    pub const fn state(&self) -> Option<NmtState> {
        self.state
    }

    /// True when monitoring and not timed out.
    pub const fn is_alive(&self) -> bool {
        self.last.is_some() && !self.timed_out
    }

    /// Heartbeat frames from this node that were ignored.
    pub const fn ignored(&self) -> &IgnoredFrames {
        &self.ignored
    }

    /// Offer a frame received at `now`. Returns an event for a boot-up or a
    /// state change; heartbeats from other nodes return `None` untouched.
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn receive(&mut self, now: Instant, frame: &CanFrame) -> Option<HeartbeatEvent> {
        if frame.id() != 0x700 + u16::from(self.node.raw()) {
            return None;
        }
        let repr = match HeartbeatRepr::from_frame(frame) {
            Ok((_, repr)) => repr,
            Err(e) => {
                self.ignored.count(e);
                return None;
            }
        };
        if let NmtState::Unknown(_) = repr.state {
            self.ignored.count(wire::Error::Malformed);
            return None;
        }
        self.last = Some(now);
        self.timed_out = false;
        let from = self.state;
        self.state = Some(repr.state);
        match repr.state {
            NmtState::BootUp => Some(HeartbeatEvent::BootUp),
            to if from != Some(to) => Some(HeartbeatEvent::StateChanged { from, to }),
            _ => None,
        }
    }

    /// Report [`HeartbeatEvent::Timeout`] once when the consumer time has
    /// passed since the last heartbeat (or since [`arm`](Self::arm)).
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn poll(&mut self, now: Instant) -> Option<HeartbeatEvent> {
        let last = self.last?;
        if !self.timed_out && now > last + self.timeout {
            self.timed_out = true;
            return Some(HeartbeatEvent::Timeout);
        }
        None
    }

    /// When a timeout would be reported.
    pub fn poll_at(&self) -> Option<Instant> {
        match (self.last, self.timed_out) {
            (Some(last), false) => Some(last + self.timeout + Duration::from_micros(1)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::bus::{MemoryBus, Slot};

    #[test]
    fn producer_period_and_consumer_timeout() {
        let node = NodeId::new(7).unwrap();
        let (mut tx, mut rx) = ([Slot::default(); 8], [Slot::default(); 1]);
        let mut bus = MemoryBus::new(&mut tx, &mut rx);
        let mut producer = Producer::new(node, Some(Duration::from_millis(100)));
        let mut consumer = Consumer::new(node, Duration::from_millis(150));
        let mut events = 0;
        for ms in 0..=300u64 {
            let now = Instant::from_millis(ms);
            producer.poll(now, NmtState::Operational, &mut bus).unwrap();
            while let Some((frame, _)) = bus.take_sent() {
                assert_eq!(frame, CanFrame::new(0x707, &[0x05]).unwrap());
                if consumer.receive(now, &frame).is_some() {
                    events += 1;
                }
            }
            assert_eq!(consumer.poll(now), None, "no timeout while beating at {ms} ms");
        }
        assert_eq!(events, 1, "one state change (None -> Operational)");
        // Producer stops at 300 ms: last heartbeat at 300, timeout after 450.
        assert_eq!(consumer.poll(Instant::from_millis(450)), None);
        assert_eq!(
            consumer.poll(Instant::from_micros(450_001)),
            Some(HeartbeatEvent::Timeout)
        );
        assert_eq!(consumer.poll(Instant::from_millis(900)), None, "reported once");
        assert!(!consumer.is_alive());
    }

    #[test]
    fn consumer_events_and_bad_frames() {
        let node = NodeId::new(2).unwrap();
        let mut c = Consumer::new(node, Duration::from_millis(10));
        assert_eq!(c.poll(Instant::from_millis(100)), None, "not armed yet");
        let hb = |b: u8| CanFrame::new(0x702, &[b]).unwrap();
        let t = Instant::from_millis(1);
        assert_eq!(c.receive(t, &hb(0x00)), Some(HeartbeatEvent::BootUp));
        assert_eq!(
            c.receive(t, &hb(0x7F)),
            Some(HeartbeatEvent::StateChanged {
                from: Some(NmtState::BootUp),
                to: NmtState::PreOperational
            })
        );
        assert_eq!(c.receive(t, &hb(0x7F)), None);
        assert_eq!(c.receive(t, &CanFrame::new(0x703, &[0x05]).unwrap()), None);
        assert_eq!(c.receive(t, &CanFrame::new(0x702, &[0x05, 0]).unwrap()), None);
        assert_eq!(c.receive(t, &hb(0x42)), None);
        assert_eq!((c.ignored().wrong_length, c.ignored().malformed), (1, 1));
        assert_eq!(c.state(), Some(NmtState::PreOperational));
    }

    #[test]
    fn a_started_producer_beats_at_once() {
        let node = NodeId::new(127).unwrap();
        let mut p = Producer::new(node, Some(Duration::from_millis(20)));
        p.start(Instant::from_millis(5));
        assert!(p.due(Instant::from_millis(5)), "first heartbeat at start");
        assert!(!p.due(Instant::from_millis(24)));
        assert!(p.due(Instant::from_millis(25)), "then every period");
        let mut off = Producer::new(node, None);
        off.start(Instant::ZERO);
        assert!(!off.due(Instant::ZERO), "disabled stays disabled");
    }
}
