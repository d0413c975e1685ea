//! Expedited SDO server over an [`ObjectDictionary`].

use super::ObjectDictionary;
use crate::bus::{BusError, CanBus};
use crate::frame::CanFrame;
use crate::stats::IgnoredFrames;
use crate::wire;
use crate::wire::cob_id::NodeId;
use crate::wire::sdo::{AbortCode, SdoRequest, SdoResponse};

/// Expedited SDO server of node `node`: answers requests on 0x600 + node
/// with responses on 0x580 + node.
#[derive(Debug)]
pub struct Server {
    node: NodeId,
    outbox: Option<CanFrame>,
    ignored: IgnoredFrames,
    overwritten: u32,
}

impl Server {
    /// A server for `node`.
    pub const fn new(node: NodeId) -> Server {
        Server {
            node,
            outbox: None,
            ignored: IgnoredFrames {
                wrong_length: 0,
                unknown_id: 0,
                malformed: 0,
            },
            overwritten: 0,
        }
    }

    /// The node this server answers for.
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Frames on the server's COB-ID that were ignored.
    pub const fn ignored(&self) -> &IgnoredFrames {
        &self.ignored
    }

    /// Responses replaced by a newer one before they could be sent (the
    /// client sent a request without waiting for the answer).
    pub const fn overwritten(&self) -> u32 {
        self.overwritten
    }

    /// The response computed for a request; `None` for client aborts.
    fn answer(&mut self, request: SdoRequest, od: &mut impl ObjectDictionary) -> Option<SdoResponse> {
        Some(match request {
            SdoRequest::Download { mux, value } => match od.write(mux.index, mux.sub, value) {
                Ok(()) => SdoResponse::DownloadAck { mux },
                Err(code) => SdoResponse::Abort { mux, code },
            },
            SdoRequest::Upload { mux } => match od.read(mux.index, mux.sub) {
                Ok(value) => SdoResponse::Upload { mux, value },
                Err(code) => SdoResponse::Abort { mux, code },
            },
            SdoRequest::Abort { .. } => return None,
            SdoRequest::Other { mux, .. } => {
                self.ignored.count(wire::Error::Malformed);
                SdoResponse::Abort {
                    mux,
                    code: AbortCode::INVALID_COMMAND,
                }
            }
        })
    }

    /// Offer a received frame. Returns `true` if it was addressed to this
    /// server (0x600 + node). Requests are executed on `od` at once; the
    /// response is sent by the next [`poll`](Self::poll). Frames of the wrong
    /// length are counted and get no answer.
    ///
    /// # Real-time
    /// No allocation, no panic; cost is one `od.read`/`od.write`.
    pub fn receive(&mut self, frame: &CanFrame, od: &mut impl ObjectDictionary) -> bool {
        let request = match SdoRequest::from_frame(frame, self.node) {
            Ok(r) => r,
            Err(wire::Error::WrongId) => return false,
            Err(e) => {
                self.ignored.count(e);
                return true;
            }
        };
        if let Some(response) = self.answer(request, od) {
            if self.outbox.is_some() {
                self.overwritten = self.overwritten.wrapping_add(1);
            }
            self.outbox = Some(response.to_frame(self.node));
        }
        true
    }

    /// Transmit the pending response, if any; on a bus error it stays queued.
    ///
    /// # Real-time
    /// No allocation, no panic, at most one `try_send`.
    pub fn poll<B: CanBus + ?Sized>(&mut self, bus: &mut B) -> Result<(), BusError> {
        if let Some(frame) = self.outbox {
            bus.try_send(&frame)?;
            self.outbox = None;
        }
        Ok(())
    }

    /// True when a response waits to be sent.
    pub fn has_pending(&self) -> bool {
        self.outbox.is_some()
    }
}
