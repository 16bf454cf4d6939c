//! The loop watchdog: a thread that sends the neutral command itself while the control loop's
//! tick is overdue (reliability.md §2.1: 50 ms), through its own copy of the serial descriptor.
//! The loop, when it comes back, sees the gap and latches the stop ([`StopReason::Watchdog`]).
//!
//! [`StopReason::Watchdog`]: super::failsafe::StopReason::Watchdog

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::clock::MonotonicClock;
use crate::serial::VescWriter;
use crate::vesc::Command;

/// The watchdog thread: sends neutral frames while the loop's tick is overdue.
pub struct Watchdog {
    stop: Arc<AtomicBool>,
    fired: Arc<AtomicU64>,
    thread: Option<JoinHandle<()>>,
}

impl Watchdog {
    /// Starts the thread: every `period` \[s\] it reads `last_tick` (the loop's last tick on
    /// `clock`, as `f64` bits) and, while that is more than `limit` \[s\] old, sends
    /// `neutral` through `writer`.
    ///
    /// # Errors
    /// If the thread cannot start.
    pub fn spawn(
        mut writer: VescWriter,
        neutral: [Command; 2],
        last_tick: Arc<AtomicU64>,
        clock: MonotonicClock,
        limit: f64,
        period: f64,
    ) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let fired = Arc::new(AtomicU64::new(0));
        let thread = {
            let (stop, fired) = (Arc::clone(&stop), Arc::clone(&fired));
            std::thread::Builder::new()
                .name("watchdog".into())
                .spawn(move || {
                    let nap = Duration::from_secs_f64(period);
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(nap);
                        let last = f64::from_bits(last_tick.load(Ordering::Relaxed));
                        if clock.now() - last > limit && !stop.load(Ordering::Relaxed) {
                            fired.fetch_add(1, Ordering::Relaxed);
                            let _ = writer.send_all(&neutral);
                        }
                    }
                })?
        };
        Ok(Self {
            stop,
            fired,
            thread: Some(thread),
        })
    }

    /// Stops the thread and returns how many times it sent the neutral command.
    pub fn finish(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        self.fired.load(Ordering::Relaxed)
    }
}
