//! Master side of CiA 402: the enable sequence switch on disabled → ready
//! to switch on → switched on → operation enabled, with fault reset and a
//! timeout.

use super::{State, controlword};
use crate::time::{Duration, Instant};
use core::fmt;

/// Why enabling failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EnableError {
    /// Operation enabled not reached in time; the last state seen.
    Timeout(State),
    /// Still in fault after the allowed number of fault resets.
    Fault,
    /// The drive left operation enabled after reaching it; its new state.
    Dropped(State),
}

impl fmt::Display for EnableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnableError::Timeout(s) => write!(f, "drive not enabled in time (state {s:?})"),
            EnableError::Fault => f.write_str("drive in fault (and no fault reset left to try)"),
            EnableError::Dropped(s) => write!(f, "drive left operation enabled (state {s:?})"),
        }
    }
}

impl core::error::Error for EnableError {}

/// Progress of the enable sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnableStatus {
    /// Still working; send the controlword and call again.
    InProgress,
    /// The drive reports operation enabled.
    Enabled,
    /// Gave up; the controlword is now disable voltage.
    Failed(EnableError),
}

/// Master-side enable sequence for one drive.
///
/// Each cycle, feed the latest statusword to [`update`](Self::update) and
/// send the controlword it returns (in the RPDO or by SDO). It walks the
/// drive up the CiA 402 states; in fault it pulses bit 7 (0x00 then 0x80,
/// so the drive sees a rising edge) up to `max_fault_resets` times.
#[derive(Debug, Clone)]
pub struct Enabler {
    timeout: Duration,
    max_fault_resets: u8,
    resets_used: u8,
    deadline: Option<Instant>,
    controlword: u16,
    status: EnableStatus,
    reached: bool,
}

impl Enabler {
    /// A sequence that fails after `timeout` (counted from the first
    /// update) and tries at most `max_fault_resets` fault resets. With PDO
    /// latency a drive may still report fault for a cycle after a reset;
    /// allow at least 2.
    pub const fn new(timeout: Duration, max_fault_resets: u8) -> Enabler {
        Enabler {
            timeout,
            max_fault_resets,
            resets_used: 0,
            deadline: None,
            controlword: controlword::DISABLE_VOLTAGE,
            status: EnableStatus::InProgress,
            reached: false,
        }
    }

    /// Start over (the timeout restarts at the next update).
    pub fn restart(&mut self) {
        *self = Enabler::new(self.timeout, self.max_fault_resets);
    }

    /// The controlword to send now.
    pub const fn controlword(&self) -> u16 {
        self.controlword
    }

    /// Progress after the last update.
    pub const fn status(&self) -> EnableStatus {
        self.status
    }

    /// Advance with the drive's latest `statusword`; returns the controlword
    /// to send and the progress. After a failure the controlword stays
    /// disable voltage (0x00) until [`restart`](Self::restart).
    ///
    /// # Real-time
    /// No allocation, no panic, constant time.
    pub fn update(&mut self, now: Instant, statusword: u16) -> (u16, EnableStatus) {
        if let EnableStatus::Failed(_) = self.status {
            return (self.controlword, self.status);
        }
        let deadline = *self.deadline.get_or_insert(now + self.timeout);
        let state = State::from_statusword(statusword);
        if self.reached && state != State::OperationEnabled {
            return self.fail(EnableError::Dropped(state));
        }
        let cw = match state {
            State::OperationEnabled => {
                self.reached = true;
                self.controlword = controlword::ENABLE_OPERATION;
                self.status = EnableStatus::Enabled;
                return (self.controlword, self.status);
            }
            State::SwitchedOn => controlword::ENABLE_OPERATION,
            State::ReadyToSwitchOn => controlword::SWITCH_ON,
            State::SwitchOnDisabled => controlword::SHUTDOWN,
            State::Fault if self.controlword & controlword::FAULT_RESET != 0 => {
                // Drop bit 7 so the next reset is a rising edge again.
                controlword::DISABLE_VOLTAGE
            }
            State::Fault if self.resets_used < self.max_fault_resets => {
                self.resets_used += 1;
                controlword::FAULT_RESET
            }
            State::Fault => return self.fail(EnableError::Fault),
            // Leave quick stop through disable voltage (transition 12).
            State::QuickStopActive => controlword::DISABLE_VOLTAGE,
            State::NotReadyToSwitchOn | State::FaultReactionActive | State::Unknown(_) => {
                controlword::DISABLE_VOLTAGE
            }
        };
        if now >= deadline {
            return self.fail(EnableError::Timeout(state));
        }
        self.controlword = cw;
        self.status = EnableStatus::InProgress;
        (cw, self.status)
    }

    fn fail(&mut self, error: EnableError) -> (u16, EnableStatus) {
        self.controlword = controlword::DISABLE_VOLTAGE;
        self.status = EnableStatus::Failed(error);
        (self.controlword, self.status)
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::ds402::{Drive, DriveConfig};

    /// Drive and enabler wired directly, one cycle of latency each way.
    #[test]
    fn enables_a_real_drive_from_switch_on_disabled() {
        let mut drive = Drive::new(DriveConfig::default());
        let mut en = Enabler::new(Duration::from_millis(50), 2);
        let mut seen = [State::NotReadyToSwitchOn; 8];
        let mut n = 0;
        for ms in 0..20 {
            let now = Instant::from_millis(ms);
            drive.poll(now);
            let (cw, status) = en.update(now, drive.statusword());
            if seen[n.max(1) - 1] != drive.state() || n == 0 {
                seen[n] = drive.state();
                n += 1;
            }
            if status == EnableStatus::Enabled {
                break;
            }
            drive.set_controlword(cw);
        }
        assert_eq!(en.status(), EnableStatus::Enabled);
        assert_eq!(
            &seen[..n],
            &[
                State::SwitchOnDisabled,
                State::ReadyToSwitchOn,
                State::SwitchedOn,
                State::OperationEnabled
            ]
        );
    }

    #[test]
    fn fault_reset_then_enable() {
        let mut drive = Drive::new(DriveConfig::default());
        drive.poll(Instant::ZERO);
        drive.set_fault(0x7500);
        drive.poll(Instant::ZERO);
        assert_eq!(drive.state(), State::Fault);
        let mut en = Enabler::new(Duration::from_millis(50), 2);
        let mut cws = [0xFFFFu16; 6];
        for (ms, slot) in cws.iter_mut().enumerate() {
            let (cw, _) = en.update(Instant::from_millis(ms as u64), drive.statusword());
            *slot = cw;
            drive.set_controlword(cw);
        }
        assert_eq!(cws, [0x80, 0x06, 0x07, 0x0F, 0x0F, 0x0F]);
        assert_eq!(en.status(), EnableStatus::Enabled);
        // Losing operation enabled afterwards is reported.
        drive.set_controlword(controlword::QUICK_STOP);
        assert_eq!(
            en.update(Instant::from_millis(7), drive.statusword()),
            (
                0x00,
                EnableStatus::Failed(EnableError::Dropped(State::QuickStopActive))
            )
        );
    }

    #[test]
    fn persistent_fault_and_timeout() {
        let fault = State::Fault.statusword_bits();
        let mut en = Enabler::new(Duration::from_millis(50), 2);
        let cws: [u16; 5] = core::array::from_fn(|ms| en.update(Instant::from_millis(ms as u64), fault).0);
        assert_eq!(cws, [0x80, 0x00, 0x80, 0x00, 0x00]);
        assert_eq!(en.status(), EnableStatus::Failed(EnableError::Fault));

        let mut en = Enabler::new(Duration::from_millis(10), 2);
        let sod = State::SwitchOnDisabled.statusword_bits();
        assert_eq!(
            en.update(Instant::from_millis(100), sod),
            (0x06, EnableStatus::InProgress)
        );
        assert_eq!(
            en.update(Instant::from_millis(109), sod).1,
            EnableStatus::InProgress
        );
        assert_eq!(
            en.update(Instant::from_millis(110), sod),
            (
                0x00,
                EnableStatus::Failed(EnableError::Timeout(State::SwitchOnDisabled))
            )
        );
        en.restart();
        assert_eq!(
            en.update(Instant::from_millis(200), sod).1,
            EnableStatus::InProgress
        );
    }
}
