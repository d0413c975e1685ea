//! The RT loop's clock and sleep: CLOCK_MONOTONIC read as an
//! [`Instant`] from an epoch taken at start, and an absolute
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` so that periods do not
//! drift with the time spent in the cycle. Plus `mlockall`, so that no page
//! fault hits the cycle. All through `nix`'s safe wrappers.
//!
//! This is the only module that reads a clock; the state machines take
//! `now` from here.

use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};
use rtarm_canopen::time::Instant;

pub use nix::errno::Errno;

/// CLOCK_MONOTONIC with the epoch at [`MonotonicClock::new`].
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    epoch_ns: i128,
}

fn read_ns() -> i128 {
    // CLOCK_MONOTONIC cannot fail on Linux; 0 if it ever did.
    clock_gettime(ClockId::CLOCK_MONOTONIC)
        .map(|t| i128::from(t.tv_sec()) * 1_000_000_000 + i128::from(t.tv_nsec()))
        .unwrap_or(0)
}

impl Default for MonotonicClock {
    fn default() -> Self {
        MonotonicClock::new()
    }
}

impl MonotonicClock {
    /// A clock reading 0 now.
    pub fn new() -> MonotonicClock {
        MonotonicClock { epoch_ns: read_ns() }
    }

    /// Time since the epoch.
    ///
    /// # Real-time
    /// One `clock_gettime` (vDSO, no syscall on x86-64); no allocation.
    pub fn now(&self) -> Instant {
        let us = (read_ns() - self.epoch_ns).max(0) / 1000;
        Instant::from_micros(u64::try_from(us).unwrap_or(u64::MAX))
    }

    /// Sleep until `at` (absolute), retrying when a signal interrupts.
    ///
    /// # Real-time
    /// One `clock_nanosleep` (more after EINTR); no allocation.
    pub fn sleep_until(&self, at: Instant) -> Result<(), Errno> {
        let ns = self.epoch_ns + i128::from(at.total_micros()) * 1000;
        let ts = nix::sys::time::TimeSpec::new(
            i64::try_from(ns / 1_000_000_000).unwrap_or(i64::MAX),
            i64::try_from(ns % 1_000_000_000).unwrap_or(0),
        );
        loop {
            match clock_nanosleep(ClockId::CLOCK_MONOTONIC, ClockNanosleepFlags::TIMER_ABSTIME, &ts) {
                Ok(_) => return Ok(()),
                Err(Errno::EINTR) => continue,
                Err(e) => return Err(e),
            }
        }
    }
}

/// Lock all current and future pages in RAM (`mlockall(MCL_CURRENT |
/// MCL_FUTURE)`). Needs CAP_IPC_LOCK or a large enough `RLIMIT_MEMLOCK`
/// (`LimitMEMLOCK=infinity` in the unit).
pub fn lock_memory() -> Result<(), Errno> {
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE)
}

#[cfg(test)]
mod test {
    use super::*;
    use rtarm_canopen::time::Duration;

    #[test]
    fn absolute_sleep_reaches_its_time() {
        let clock = MonotonicClock::new();
        let t0 = clock.now();
        let at = t0 + Duration::from_millis(3);
        clock.sleep_until(at).unwrap();
        assert!(clock.now() >= at);
        // A time in the past returns at once.
        clock.sleep_until(t0).unwrap();
    }
}
