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

/// What the RT loop needs of a clock: the time in control time, the wall
/// clock's time per unit of it, and an absolute sleep.
pub trait Clock {
    /// Control time now.
    ///
    /// # Real-time
    /// No allocation.
    fn now(&self) -> Instant;

    /// Wall-clock time per unit of control time (1: real time).
    fn scale(&self) -> f64 {
        1.0
    }

    /// Sleep until `at` (control time, absolute).
    ///
    /// # Real-time
    /// No allocation.
    fn sleep_until(&self, at: Instant) -> Result<(), Errno>;
}

impl Clock for MonotonicClock {
    fn now(&self) -> Instant {
        MonotonicClock::now(self)
    }
    fn scale(&self) -> f64 {
        MonotonicClock::scale(self)
    }
    fn sleep_until(&self, at: Instant) -> Result<(), Errno> {
        MonotonicClock::sleep_until(self, at)
    }
}

/// [`MonotonicClock`] read as it is, with relative sleeps
/// (`std::thread::sleep`): for the stop after the loop failed, in case the
/// absolute sleep is what failed.
#[derive(Debug, Clone, Copy)]
pub struct RelativeSleep<'a>(pub &'a MonotonicClock);

impl Clock for RelativeSleep<'_> {
    fn now(&self) -> Instant {
        self.0.now()
    }
    fn scale(&self) -> f64 {
        self.0.scale()
    }
    fn sleep_until(&self, at: Instant) -> Result<(), Errno> {
        let now = self.0.now();
        if at > now {
            let wall_us = (at - now).total_micros() as f64 * self.0.scale();
            std::thread::sleep(std::time::Duration::from_micros(wall_us as u64));
        }
        Ok(())
    }
}

/// CLOCK_MONOTONIC with the epoch at [`MonotonicClock::new`], read in
/// control time: wall-clock time divided by the time scale (1 unless
/// [`MonotonicClock::scaled`]).
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    epoch_ns: i128,
    /// Wall-clock ns per ns of control time (≥ 1).
    scale: f64,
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
        MonotonicClock {
            epoch_ns: read_ns(),
            scale: 1.0,
        }
    }

    /// The same clock slowed down `scale` times (≥ 1, for a machine too
    /// slow for real time): a period of control time lasts `scale` periods
    /// of wall clock.
    pub fn scaled(self, scale: f64) -> MonotonicClock {
        MonotonicClock {
            scale: scale.max(1.0),
            ..self
        }
    }

    /// Wall-clock time per unit of control time.
    pub const fn scale(&self) -> f64 {
        self.scale
    }

    /// Control time since the epoch.
    ///
    /// # Real-time
    /// One `clock_gettime` (vDSO, no syscall on x86-64); no allocation.
    pub fn now(&self) -> Instant {
        let wall_ns = (read_ns() - self.epoch_ns).max(0) as f64;
        let us = wall_ns / self.scale / 1000.0;
        Instant::from_micros(us as u64)
    }

    /// Sleep until `at` (absolute), retrying when a signal interrupts.
    ///
    /// # Real-time
    /// One `clock_nanosleep` (more after EINTR); no allocation.
    pub fn sleep_until(&self, at: Instant) -> Result<(), Errno> {
        let wall_ns = (at.total_micros() as f64 * 1000.0 * self.scale) as i128;
        let ns = self.epoch_ns + wall_ns;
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
