//! Counters of frames a receiver saw but did not act on.

use crate::wire;

/// Frames ignored by a receiver, by reason. Counters wrap at `u32::MAX`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct IgnoredFrames {
    /// Frames with this receiver's COB-ID but the wrong number of bytes.
    pub wrong_length: u32,
    /// Frames with an identifier nobody in this receiver handles.
    pub unknown_id: u32,
    /// Frames of the right length with contents that break the protocol
    /// (bad counter, unknown command, response to no request, ...).
    pub malformed: u32,
}

impl IgnoredFrames {
    /// Count one frame rejected with `err`.
    pub fn count(&mut self, err: wire::Error) {
        match err {
            wire::Error::WrongLength => self.wrong_length = self.wrong_length.wrapping_add(1),
            wire::Error::WrongId => self.unknown_id = self.unknown_id.wrapping_add(1),
            wire::Error::Malformed => self.malformed = self.malformed.wrapping_add(1),
        }
    }

    /// Sum of all counters (wrapping).
    pub fn total(&self) -> u32 {
        self.wrong_length
            .wrapping_add(self.unknown_id)
            .wrapping_add(self.malformed)
    }
}
