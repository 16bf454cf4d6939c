//! The car's MCAP log on its own thread: the simulator's schemas and topics (one schema for car
//! and simulation), written without ever blocking the control loop (reliability.md §3.2).
//!
//! - Steps go through a bounded queue; when it is full the step is dropped and counted, and the
//!   count is in every later step's telemetry (`log_dropped`).
//! - Safety transitions ride with the step of their tick and are never dropped: when that step
//!   cannot be queued, they wait for the next one that can. Each is written (before its step,
//!   so log times stay in order) and flushed at once.
//! - The log is flushed (the chunk closed, the bytes handed to the OS) at least every
//!   `flush_period` seconds of log time, so a killed process loses at most that much.
//! - [`LogThread::finish`] writes the summary and footer and returns the counts, or the error:
//!   the caller turns it into a non-zero exit.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;

use drift_io::record::{McapRecorder, RecorderOptions};
use drift_io::trace::TraceRow;
use serde::Serialize;

use super::core::CarTelemetry;
use super::error::LogError;
use super::failsafe::Transition;

/// One control step's record.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    /// The trace row.
    pub row: TraceRow,
    /// The car's telemetry.
    pub telemetry: CarTelemetry,
}

/// A safety transition at a time, as written on `/events`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Event {
    /// When \[s\].
    pub t: f64,
    /// The transition.
    #[serde(flatten)]
    pub transition: Transition,
}

/// What the log thread returns: messages per topic, and steps it never saw.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LogSummary {
    /// Messages written per topic.
    pub counts: BTreeMap<String, u64>,
    /// Steps dropped because the queue was full.
    pub dropped: u64,
    /// Flushes done.
    pub flushes: u64,
}

/// What the thread wrote: messages per topic, and flushes.
type Written = (BTreeMap<String, u64>, u64);

/// A step and the transitions waiting to be written before it (no step: the last events at
/// the end).
#[derive(Debug)]
struct Record {
    events: Vec<Event>,
    step: Option<Step>,
}

/// The log's writer thread and the queue to it.
#[derive(Debug)]
pub struct LogThread {
    queue: Option<SyncSender<Record>>,
    /// Transitions whose step could not be queued.
    pending: Vec<Event>,
    dropped: u64,
    path: PathBuf,
    thread: Option<JoinHandle<drift_io::Result<Written>>>,
}

/// The writer's state on its thread.
struct Writer {
    recorder: McapRecorder,
    flush_period: f64,
    last_flush: f64,
    flushes: u64,
}

impl Writer {
    fn step(&mut self, step: &Step) -> drift_io::Result<()> {
        self.recorder.write_step(&step.row, &step.telemetry)?;
        if step.row.t - self.last_flush >= self.flush_period {
            self.flush(step.row.t)?;
        }
        Ok(())
    }

    fn event(&mut self, event: &Event) -> drift_io::Result<()> {
        self.recorder.write_event(event.t, event)?;
        self.flush(event.t)
    }

    fn flush(&mut self, t: f64) -> drift_io::Result<()> {
        self.recorder.flush()?;
        self.last_flush = t;
        self.flushes += 1;
        Ok(())
    }
}

impl LogThread {
    /// Creates the log at `path` (written as `<path>.partial` until finished, and kept if the
    /// process dies), records `metadata` as the `run` metadata record, and starts the thread.
    ///
    /// # Errors
    /// The recorder's error if the file cannot be created, or an I/O error if the thread
    /// cannot start.
    pub fn spawn(
        path: &Path,
        options: RecorderOptions,
        flush_period: f64,
        queue: usize,
        metadata: BTreeMap<String, String>,
    ) -> Result<Self, LogError> {
        let mut recorder = McapRecorder::with_options(
            path,
            RecorderOptions {
                delete_unfinished: false,
                ..options
            },
        )?;
        recorder.write_metadata("run", metadata)?;
        recorder.flush()?;
        let (tx, rx) = mpsc::sync_channel(queue);
        let writer = Writer {
            recorder,
            flush_period,
            last_flush: 0.0,
            flushes: 0,
        };
        let thread = std::thread::Builder::new()
            .name("log".into())
            .spawn(move || write(writer, &rx))
            .map_err(LogError::Thread)?;
        Ok(Self {
            queue: Some(tx),
            pending: Vec::new(),
            dropped: 0,
            path: path.to_owned(),
            thread: Some(thread),
        })
    }

    /// The log's final path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Steps dropped so far \[count\].
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Queues a step and `event` (this tick's transition, if any) without waiting. A full
    /// queue drops the step (counted) and keeps the event for the next step.
    pub fn step(&mut self, step: Step, event: Option<Event>) {
        self.pending.extend(event);
        let Some(tx) = &self.queue else { return };
        let record = Record {
            events: std::mem::take(&mut self.pending),
            step: Some(step),
        };
        match tx.try_send(record) {
            Ok(()) => {}
            Err(TrySendError::Full(r) | TrySendError::Disconnected(r)) => {
                self.pending = r.events;
                self.dropped += 1;
            }
        }
    }

    /// Waits for the thread to write everything queued (and any transition still pending),
    /// and finishes the file.
    ///
    /// # Errors
    /// The first write or finish error of the thread, naming the file.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        if let Some(tx) = self.queue.take()
            && !self.pending.is_empty()
        {
            // Waiting here is fine: the loop has ended.
            let events = std::mem::take(&mut self.pending);
            let _ = tx.send(Record { events, step: None });
        }
        let thread = self.thread.take().ok_or(LogError::Finished)?;
        let (counts, flushes) = thread.join().map_err(|_| LogError::Panicked)??;
        Ok(LogSummary {
            counts,
            dropped: self.dropped,
            flushes,
        })
    }
}

/// The thread's loop: until the queue is closed and empty.
fn write(mut writer: Writer, queue: &Receiver<Record>) -> drift_io::Result<Written> {
    for record in queue {
        for event in &record.events {
            writer.event(event)?;
        }
        if let Some(step) = &record.step {
            writer.step(step)?;
        }
    }
    let flushes = writer.flushes;
    let counts = writer.recorder.finish()?;
    Ok((counts, flushes))
}
