//! Real-time scheduling of the loop's threads (SCHED_FIFO), through `thread-priority`.

use thread_priority::unix::{
    RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
    thread_native_id,
};
use thread_priority::{ThreadPriority, ThreadPriorityValue};

/// Puts the calling thread on SCHED_FIFO at `priority` (1–99); threads it starts afterwards
/// inherit it. 0 leaves the normal scheduler.
///
/// # Errors
/// A message if the priority is out of range or the OS refuses (no root, `CAP_SYS_NICE` or
/// `rtprio` limit).
pub fn set_fifo(priority: u8) -> Result<(), String> {
    if priority == 0 {
        return Ok(());
    }
    let value = ThreadPriorityValue::try_from(priority).map_err(|e| format!("{e:?}"))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("SCHED_FIFO priority {priority}: {e:?}"))
}

/// [`set_fifo`], printing a warning instead of failing.
pub fn try_set_fifo(priority: u8, who: &str) {
    if let Err(e) = set_fifo(priority) {
        eprintln!("warning: {who} runs on the normal scheduler: {e}");
    }
}
