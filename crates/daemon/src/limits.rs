//! New drive limits while the arm runs (issue 10: a reload that changes
//! `[limits] torque`, `velocity` or `position`, `[heartbeat]` or
//! `[drives] quick_stop_option`): each drive's max torque 0x6072, software
//! position limit 0x607D and max motor speed 0x6080, and with a new
//! heartbeat or quick stop option how it watches rtarmd (0x605A, 0x6007,
//! 0x1017, 0x1016), written over SDO from the RT loop after the cycle's
//! RPDOs (where the bus budget has its rest), one transfer on the buses at
//! a time, axis by axis, and each read back: a value is in place when the
//! drive says it holds it. rtarmd's own checks and the law's saturation
//! take the new limits at the swap; the drives follow within a few cycles
//! (eight or sixteen transfers per axis, each answered within a cycle or
//! two). A transfer that fails after its retries, or a value read back
//! other than the one written, leaves that drive on values rtarmd no
//! longer goes by: the controller stops the arm for it.
//!
//! While new heartbeat times are written, rtarmd beats at the shorter of
//! the old and new periods and waits the longer of the old and new
//! timeouts for each drive, so neither side misses the other whichever
//! times a drive holds; the new ones once every drive holds them
//! ([`crate::Controller`]).
//!
//! # Real-time
//! [`LimitWriter::poll`] and [`LimitWriter::receive`] allocate nothing,
//! take no lock and never panic; at most one frame sent per call.

use crate::layout::{self, DriveLimits, Supervision};
use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::CanBus;
use rtarm_canopen::sdo::{Client, Completion, Mux, SdoError, Value};
use rtarm_canopen::time::{Duration, Instant};
use rtarm_canopen::wire::cob_id::NodeId;

/// What one drive is written: its max torque (‰ of its rated torque), its
/// own position and speed limits, and how it watches rtarmd when that
/// changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriveWrites {
    /// 0x6072.
    pub max_torque_permille: u16,
    /// 0x607D sub 1 and 2, 0x6080.
    pub limits: DriveLimits,
    /// 0x605A, 0x6007, 0x1017, 0x1016 (the drive's times, wall clock);
    /// `None`: unchanged, not written (a write restarts the drive's
    /// heartbeat producer and consumer).
    pub watch: Option<Supervision>,
}

impl DriveWrites {
    /// Write `k`: 0x6072, then [`layout::limit_write`]'s three, then
    /// [`layout::supervision_write`]'s four if any.
    fn write(&self, k: usize) -> Option<(Mux, Value)> {
        match k {
            0 => Some((
                Mux::new(rtarm_canopen::ds402::index::MAX_TORQUE, 0),
                Value::u16(self.max_torque_permille),
            )),
            1..=3 => layout::limit_write(k - 1, &self.limits),
            k => self.watch.and_then(|w| layout::supervision_write(k - 4, &w)),
        }
    }
}

/// Why a drive does not hold a limit written to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitFailure {
    /// The write or the read back failed (after its retries).
    Sdo(SdoError),
    /// The drive holds this instead of what was written.
    ReadBack(Value),
}

impl core::fmt::Display for LimitFailure {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LimitFailure::Sdo(e) => write!(f, "{e}"),
            LimitFailure::ReadBack(v) => write!(f, "read back {v:?}, not the value written"),
        }
    }
}

/// Where a [`LimitWriter`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Transfers remain.
    Writing,
    /// Every drive holds its new limits (read back).
    Done,
    /// `axis`'s drive keeps (part of) its old limits.
    Failed {
        /// The axis (0-based).
        axis: usize,
        /// The object.
        mux: Mux,
        /// Why.
        why: LimitFailure,
    },
}

/// Writes [`DriveWrites`] to every axis: see the module docs.
#[derive(Debug)]
pub struct LimitWriter<const N: usize> {
    clients: [Client; N],
    buses: [usize; N],
    writes: [DriveWrites; N],
    /// The next transfer: axis, write, whether it is the read back, tries
    /// so far; whether it is on the bus.
    axis: usize,
    k: usize,
    verify: bool,
    tries: u32,
    running: bool,
    retries: u32,
    done: Option<Progress>,
}

impl<const N: usize> LimitWriter<N> {
    /// Writes `writes[i]` to node `nodes[i].0` on bus `nodes[i].1`; each
    /// transfer may take `timeout` and is tried `retries` times more.
    pub fn new(
        nodes: [(NodeId, usize); N],
        writes: [DriveWrites; N],
        timeout: Duration,
        retries: u32,
    ) -> Self {
        LimitWriter {
            clients: core::array::from_fn(|i| Client::new(nodes[i].0, timeout)),
            buses: nodes.map(|(_, b)| b),
            writes,
            axis: 0,
            k: 0,
            verify: false,
            tries: 0,
            running: false,
            retries,
            done: None,
        }
    }

    /// Takes over from `old`, replaced before it was done (a reload during
    /// a reload's writes; the same nodes): its SDO clients, so an answer
    /// still due to one of its requests is taken as that request's, and
    /// this writer's first request to that drive waits for it, not as an
    /// answer to this writer's requests.
    pub fn continue_from(&mut self, old: LimitWriter<N>) {
        self.clients = old.clients;
    }

    /// Offers a frame received on bus `bus`: `true` if it is the answer
    /// (or a stray one) of one of this writer's drives.
    pub fn receive(&mut self, bus: usize, frame: &CanFrame) -> bool {
        self.clients
            .iter_mut()
            .zip(&self.buses)
            .any(|(c, b)| *b == bus && c.receive(frame))
    }

    /// Takes the running transfer's outcome, starts the next and sends
    /// what is due (one frame at most).
    pub fn poll<B: CanBus>(&mut self, now: Instant, buses: &mut [B]) -> Progress {
        if let Some(p) = self.done {
            return p;
        }
        let Some(writes) = self.writes.get(self.axis).copied() else {
            return *self.done.insert(Progress::Done);
        };
        let Some((mux, value)) = writes.write(self.k) else {
            (self.axis, self.k, self.tries) = (self.axis + 1, 0, 0);
            return self.poll(now, buses);
        };
        let axis = self.axis;
        let fail = |why| Progress::Failed { axis, mux, why };
        let client = &mut self.clients[axis];
        if self.running {
            let next = match client.take_result() {
                None => None,
                Some(Ok(Completion::Downloaded)) if !self.verify => Some(true),
                Some(Ok(Completion::Uploaded(v))) if self.verify && v == value => Some(false),
                Some(Ok(Completion::Uploaded(v))) if self.verify => {
                    return *self.done.insert(fail(LimitFailure::ReadBack(v)));
                }
                Some(result) => {
                    self.running = false;
                    self.tries += 1;
                    let error = result.err().unwrap_or(SdoError::Protocol);
                    // An abort is the drive's answer: trying again changes nothing.
                    if self.tries > self.retries || matches!(error, SdoError::Abort(_)) {
                        return *self.done.insert(fail(LimitFailure::Sdo(error)));
                    }
                    None
                }
            };
            if let Some(read_back) = next {
                // Written: read it back; read back: the next write.
                self.running = false;
                self.tries = 0;
                self.verify = read_back;
                self.k += usize::from(!read_back);
                return self.poll(now, buses);
            }
        }
        if !self.running {
            let started = if self.verify {
                client.upload(now, mux)
            } else {
                client.download(now, mux, value)
            };
            match started {
                Ok(()) => self.running = true,
                // The abort of a timed-out try is still going out.
                Err(SdoError::Busy) => {}
                Err(error) => return *self.done.insert(fail(LimitFailure::Sdo(error))),
            }
        }
        if let Some(bus) = buses.get_mut(self.buses[self.axis]) {
            // A full queue: the frame stays queued, sent at the next poll.
            let _ = client.poll(now, bus);
        }
        Progress::Writing
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use rtarm_canopen::bus::BusError;
    use rtarm_canopen::sdo::{AbortCode, ObjectDictionary, Server};

    /// Frames sent, kept.
    #[derive(Default)]
    struct Wire(Vec<CanFrame>);

    impl CanBus for Wire {
        fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
            self.0.push(*frame);
            Ok(())
        }
        fn try_recv(&mut self) -> Result<Option<(CanFrame, Instant)>, BusError> {
            Ok(None)
        }
    }

    fn writes(t: u16) -> DriveWrites {
        DriveWrites {
            max_torque_permille: t,
            limits: DriveLimits {
                position_counts: [-1000, 1000],
                speed_counts_per_s: 5000,
            },
            watch: None,
        }
    }

    /// What a drive was written; `refuse`: it aborts 0x6080; `clamp`: it
    /// keeps at most 500 ‰ in 0x6072 (and says so when read).
    struct Od(Vec<(Mux, Value)>, bool, bool);

    impl ObjectDictionary for Od {
        fn read(&mut self, index: u16, sub: u8) -> Result<Value, AbortCode> {
            let mux = Mux::new(index, sub);
            let last = self.0.iter().rev().find(|(m, _)| *m == mux).map(|(_, v)| *v);
            last.ok_or(AbortCode::NO_OBJECT)
        }
        fn write(&mut self, index: u16, sub: u8, value: Value) -> Result<(), AbortCode> {
            if self.1 && index == rtarm_canopen::ds402::index::MAX_MOTOR_SPEED {
                return Err(AbortCode::VALUE_TOO_HIGH);
            }
            let value = match (self.2, value.as_u16()) {
                (true, Ok(v)) if index == rtarm_canopen::ds402::index::MAX_TORQUE => Value::u16(v.min(500)),
                _ => value,
            };
            self.0.push((Mux::new(index, sub), value));
            Ok(())
        }
    }

    fn nodes() -> [(NodeId, usize); 2] {
        [(NodeId::new(1).unwrap(), 0), (NodeId::new(2).unwrap(), 0)]
    }

    /// Polls `w` every 1 ms against two drives' SDO servers (nodes 1, 2; 2
    /// aborts 0x6080 if `refuse`): the outcome, the polls it took and what
    /// each drive was written.
    fn run(w: &mut LimitWriter<2>, refuse: bool, clamp: bool) -> (Progress, u32, [Vec<(Mux, Value)>; 2]) {
        let mut servers = [1u8, 2].map(|n| Server::new(NodeId::new(n).unwrap()));
        let mut ods = [Od(Vec::new(), false, clamp), Od(Vec::new(), refuse, false)];
        for poll in 1..200 {
            let mut bus = Wire::default();
            let p = w.poll(
                Instant::from_micros(u64::from(poll) * 1000),
                core::slice::from_mut(&mut bus),
            );
            assert!(bus.0.len() <= 1, "one frame at most per poll");
            let mut replies = Wire::default();
            for frame in &bus.0 {
                for (s, od) in servers.iter_mut().zip(&mut ods) {
                    s.receive(frame, od);
                    s.poll(&mut replies).unwrap();
                }
            }
            for frame in &replies.0 {
                assert!(w.receive(0, frame), "{frame:?}");
            }
            if p != Progress::Writing {
                return (p, poll, ods.map(|o| o.0));
            }
        }
        panic!("never done");
    }

    #[test]
    fn every_drive_gets_its_four_limits_one_transfer_at_a_time_each_read_back() {
        let mut w = LimitWriter::new(nodes(), [writes(700), writes(800)], Duration::from_millis(20), 1);
        let (p, polls, written) = run(&mut w, false, false);
        assert_eq!(p, Progress::Done);
        // 8 writes and 8 reads, each sent in one poll and taken at the next.
        assert!(polls <= 16 + 1, "{polls} polls");
        for (od, t) in written.iter().zip([700, 800]) {
            assert_eq!(od.len(), 4, "{od:?}");
            assert_eq!(od[0], (Mux::new(0x6072, 0), Value::u16(t)));
            assert_eq!(od[1], (Mux::new(0x607D, 1), Value::i32(-1000)));
            assert_eq!(od[2], (Mux::new(0x607D, 2), Value::i32(1000)));
            assert_eq!(od[3], (Mux::new(0x6080, 0), Value::u32(5000)));
        }
    }

    #[test]
    fn a_new_heartbeat_is_written_after_the_limits_producer_before_consumer() {
        let watch = Supervision {
            cycle_period_us: 1000,
            master: NodeId::new(127).unwrap(),
            heartbeat_ms: 50,
            timeout_ms: 150,
            abort_connection: 2,
            quick_stop_option: 6,
        };
        let with = |t| DriveWrites {
            watch: Some(watch),
            ..writes(t)
        };
        let mut w = LimitWriter::new(nodes(), [with(700), with(800)], Duration::from_millis(20), 1);
        let (p, polls, written) = run(&mut w, false, false);
        assert_eq!(p, Progress::Done);
        assert!(polls <= 32 + 1, "{polls} polls");
        for od in &written {
            let muxes: Vec<_> = od.iter().map(|(m, _)| (m.index, m.sub)).collect();
            assert_eq!(
                muxes,
                [
                    (0x6072, 0),
                    (0x607D, 1),
                    (0x607D, 2),
                    (0x6080, 0),
                    (0x605A, 0),
                    (0x6007, 0),
                    (0x1017, 0),
                    (0x1016, 1)
                ]
            );
            assert_eq!(od[4].1, Value::i16(6));
            assert_eq!(od[5].1, Value::i16(2));
            assert_eq!(od[6].1, Value::u16(50));
            assert_eq!(od[7].1, Value::u32(127 << 16 | 150));
        }
    }

    #[test]
    fn an_abort_fails_at_once_and_names_the_axis_and_object() {
        let mut w = LimitWriter::new(nodes(), [writes(700), writes(800)], Duration::from_millis(20), 3);
        let (p, _, written) = run(&mut w, true, false);
        assert_eq!(
            p,
            Progress::Failed {
                axis: 1,
                mux: Mux::new(0x6080, 0),
                why: LimitFailure::Sdo(SdoError::Abort(AbortCode::VALUE_TOO_HIGH))
            }
        );
        assert_eq!(written[1].len(), 3, "torque and position written before");
    }

    #[test]
    fn a_drive_that_holds_another_value_than_written_fails_its_read_back() {
        let mut w = LimitWriter::new(nodes(), [writes(700), writes(800)], Duration::from_millis(20), 3);
        let (p, _, _) = run(&mut w, false, true);
        assert_eq!(
            p,
            Progress::Failed {
                axis: 0,
                mux: Mux::new(0x6072, 0),
                why: LimitFailure::ReadBack(Value::u16(500))
            }
        );
    }

    #[test]
    fn a_writer_replaced_mid_transfer_leaves_its_answer_to_its_request() {
        let mut old = LimitWriter::new(nodes(), [writes(700), writes(800)], Duration::from_millis(20), 0);
        let mut server = Server::new(NodeId::new(1).unwrap());
        let mut od = Od(Vec::new(), false, false);
        // Each frame sent reaches the drive; its answers are late.
        let mut late = Wire::default();
        let mut send = |w: &mut LimitWriter<2>, ms: u64| {
            let mut bus = Wire::default();
            assert_eq!(
                w.poll(Instant::from_micros(ms * 1000), core::slice::from_mut(&mut bus)),
                Progress::Writing
            );
            for frame in &bus.0 {
                server.receive(frame, &mut od);
                server.poll(&mut late).unwrap();
            }
        };
        send(&mut old, 1);
        // A reload's writer in its place before the 700's answer is in.
        let mut new = LimitWriter::new(nodes(), [writes(600), writes(900)], Duration::from_millis(20), 0);
        new.continue_from(old);
        send(&mut new, 2);
        for frame in &late.0 {
            assert!(new.receive(0, frame), "{frame:?}");
        }
        let (p, _, written) = run(&mut new, false, false);
        assert_eq!(p, Progress::Done, "no answer taken for another request");
        assert_eq!(
            od.0,
            [(Mux::new(0x6072, 0), Value::u16(700))],
            "the old write alone, before"
        );
        assert_eq!(written[0][0], (Mux::new(0x6072, 0), Value::u16(600)));
        assert_eq!(written[1][0], (Mux::new(0x6072, 0), Value::u16(900)));
    }

    #[test]
    fn a_silent_drive_fails_after_its_retries() {
        let mut w = LimitWriter::new(nodes(), [writes(700), writes(800)], Duration::from_millis(5), 2);
        let mut bus = Wire::default();
        let mut p = Progress::Writing;
        for poll in 1..100u64 {
            p = w.poll(Instant::from_micros(poll * 1000), core::slice::from_mut(&mut bus));
            if p != Progress::Writing {
                break;
            }
        }
        assert_eq!(
            p,
            Progress::Failed {
                axis: 0,
                mux: Mux::new(0x6072, 0),
                why: LimitFailure::Sdo(SdoError::Timeout)
            }
        );
        // Three tries of the request (expedited download of 2 bytes).
        let requests = bus.0.iter().filter(|f| f.data()[0] == 0x2B).count();
        assert_eq!(requests, 3, "{:?}", bus.0);
    }
}
