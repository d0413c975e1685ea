//! Expedited SDO client: one transfer at a time, with a timeout.

use crate::bus::{BusError, CanBus};
use crate::frame::CanFrame;
use crate::stats::IgnoredFrames;
use crate::time::{Duration, Instant};
use crate::wire;
use crate::wire::cob_id::NodeId;
use crate::wire::sdo::{AbortCode, Mux, SdoRequest, SdoResponse, Value};
use core::fmt;

/// Why an SDO transfer failed or could not start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SdoError {
    /// The server aborted with this code.
    Abort(AbortCode),
    /// No response before the deadline; the client sent abort 0x0504_0000.
    Timeout,
    /// The server answered with a response that does not fit the request
    /// (e.g. a segmented upload); the client sent abort 0x0504_0001.
    Protocol,
    /// A transfer is already running (or its abort is not yet sent).
    Busy,
}

impl fmt::Display for SdoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SdoError::Abort(code) => write!(f, "server aborted: {code}"),
            SdoError::Timeout => f.write_str("SDO timeout"),
            SdoError::Protocol => f.write_str("unexpected SDO response"),
            SdoError::Busy => f.write_str("SDO client busy"),
        }
    }
}

impl core::error::Error for SdoError {}

/// A finished transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Completion {
    /// The download (write) was acknowledged.
    Downloaded,
    /// The upload (read) returned this value.
    Uploaded(Value),
}

#[derive(Debug, Clone, Copy)]
enum State {
    Idle,
    Waiting { request: SdoRequest, deadline: Instant },
    Done(Result<Completion, SdoError>),
}

/// Expedited SDO client for one server node.
///
/// Start a transfer with [`upload`](Self::upload) or
/// [`download`](Self::download), feed frames from the bus to
/// [`receive`](Self::receive), call [`poll`](Self::poll) to transmit and to
/// run the timeout, and collect the outcome with
/// [`take_result`](Self::take_result).
#[derive(Debug)]
pub struct Client {
    node: NodeId,
    timeout: Duration,
    state: State,
    outbox: Option<CanFrame>,
    ignored: IgnoredFrames,
}

impl Client {
    /// A client for server `node`, failing transfers after `timeout`.
    pub const fn new(node: NodeId, timeout: Duration) -> Client {
        Client {
            node,
            timeout,
            state: State::Idle,
            outbox: None,
            ignored: IgnoredFrames {
                wrong_length: 0,
                unknown_id: 0,
                malformed: 0,
            },
        }
    }

    /// The server node.
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Frames from the server that were ignored.
    pub const fn ignored(&self) -> &IgnoredFrames {
        &self.ignored
    }

    /// True while a transfer runs or a frame waits to be sent.
    pub fn is_busy(&self) -> bool {
        matches!(self.state, State::Waiting { .. }) || self.outbox.is_some()
    }

    fn start(&mut self, now: Instant, request: SdoRequest) -> Result<(), SdoError> {
        if self.is_busy() {
            return Err(SdoError::Busy);
        }
        self.outbox = Some(request.to_frame(self.node));
        self.state = State::Waiting {
            request,
            deadline: now + self.timeout,
        };
        Ok(())
    }

    /// Start reading `mux`. An unclaimed previous result is dropped.
    pub fn upload(&mut self, now: Instant, mux: Mux) -> Result<(), SdoError> {
        self.start(now, SdoRequest::Upload { mux })
    }

    /// Start writing `value` to `mux`. An unclaimed previous result is dropped.
    pub fn download(&mut self, now: Instant, mux: Mux, value: Value) -> Result<(), SdoError> {
        self.start(now, SdoRequest::Download { mux, value })
    }

    /// The outcome of the last transfer, once; `None` while running or idle.
    pub fn take_result(&mut self) -> Option<Result<Completion, SdoError>> {
        match self.state {
            State::Done(result) => {
                self.state = State::Idle;
                Some(result)
            }
            _ => None,
        }
    }

    fn fail(&mut self, mux: Mux, code: AbortCode, error: SdoError) {
        self.outbox = Some(SdoRequest::Abort { mux, code }.to_frame(self.node));
        self.state = State::Done(Err(error));
    }

    /// Offer a received frame. Returns `true` if it came from this client's
    /// server (0x580 + node), whether or not it was usable; unusable frames
    /// are counted in [`ignored`](Self::ignored).
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn receive(&mut self, frame: &CanFrame) -> bool {
        let response = match SdoResponse::from_frame(frame, self.node) {
            Ok(r) => r,
            Err(wire::Error::WrongId) => return false,
            Err(e) => {
                self.ignored.count(e);
                return true;
            }
        };
        let State::Waiting { request, .. } = self.state else {
            // A response to nothing (late, after a timeout, or a stranger).
            self.ignored.count(wire::Error::Malformed);
            return true;
        };
        let mux = request.mux();
        if response.mux() != mux {
            // Stale answer to an earlier request: leave it to the timeout.
            self.ignored.count(wire::Error::Malformed);
            return true;
        }
        match (request, response) {
            (_, SdoResponse::Abort { code, .. }) => self.state = State::Done(Err(SdoError::Abort(code))),
            (SdoRequest::Upload { .. }, SdoResponse::Upload { value, .. }) => {
                self.state = State::Done(Ok(Completion::Uploaded(value)))
            }
            (SdoRequest::Download { .. }, SdoResponse::DownloadAck { .. }) => {
                self.state = State::Done(Ok(Completion::Downloaded))
            }
            _ => {
                self.ignored.count(wire::Error::Malformed);
                self.fail(mux, AbortCode::INVALID_COMMAND, SdoError::Protocol);
            }
        }
        true
    }

    /// Run the timeout and transmit the pending request or abort.
    ///
    /// On a bus error the frame stays queued and is retried on the next
    /// call; the timeout keeps running meanwhile.
    ///
    /// # Real-time
    /// No allocation, no panic, at most one `try_send`.
    pub fn poll<B: CanBus + ?Sized>(&mut self, now: Instant, bus: &mut B) -> Result<(), BusError> {
        if let State::Waiting { request, deadline } = self.state
            && now >= deadline
        {
            self.fail(request.mux(), AbortCode::TIMEOUT, SdoError::Timeout);
        }
        if let Some(frame) = self.outbox {
            bus.try_send(&frame)?;
            self.outbox = None;
        }
        Ok(())
    }

    /// When [`poll`](Self::poll) next has work: `Some(Instant::ZERO)` if a
    /// frame waits to be sent, the deadline while waiting, `None` when idle.
    pub fn poll_at(&self) -> Option<Instant> {
        if self.outbox.is_some() {
            return Some(Instant::ZERO);
        }
        match self.state {
            State::Waiting { deadline, .. } => Some(deadline),
            _ => None,
        }
    }
}
