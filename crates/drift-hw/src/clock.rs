//! The onboard computer's monotonic clock: the one place below the binaries that reads time.
//!
//! Everything else in the crate takes time as an argument (seconds since the clock's start), so
//! that the failsafes and the loop logic are tested with an injected clock.

use std::time::{Duration, Instant};

/// Seconds since a fixed start, from the OS's monotonic clock.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    start: Instant,
}

impl MonotonicClock {
    /// A clock whose zero is now.
    #[must_use]
    #[expect(
        clippy::disallowed_methods,
        reason = "the hardware edge's single clock site (CODE_STYLE.md)"
    )]
    pub fn start() -> Self {
        Self {
            start: Instant::now(),
        }
    }

    /// Time since the clock's start \[s\].
    #[must_use]
    pub fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// The instant `t` \[s\] after the clock's start (negative or non-finite `t` gives the start).
    #[must_use]
    pub fn instant(&self, t: f64) -> Instant {
        self.start + Duration::try_from_secs_f64(t).unwrap_or(Duration::ZERO)
    }
}

/// Seconds since the Unix epoch, from the wall clock (for naming files only; 0 if the clock is
/// before 1970).
#[must_use]
#[expect(
    clippy::disallowed_methods,
    reason = "the hardware edge's single clock site (CODE_STYLE.md)"
)]
pub fn unix_seconds() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}
