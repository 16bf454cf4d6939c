//! What can stop the onboard program, typed: the binary prints these (they name the port,
//! file or address and the cause), the library never formats them away.

use std::net::SocketAddr;
use std::path::PathBuf;

/// A failure of [`run`](super::run::run): setup before the loop starts (the car never
/// commanded), the serial line during the run (after the stop and the log's finish), or the
/// log.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The SIGINT/SIGTERM handlers cannot be installed.
    #[error("installing the signal handlers: {0}")]
    Signals(#[source] std::io::Error),
    /// The serial port cannot be opened.
    #[error("opening the VESC at {port}: {source}")]
    OpenVesc {
        /// The port.
        port: String,
        /// The cause.
        source: crate::Error,
    },
    /// The VESC did not answer the firmware handshake.
    #[error("asking the VESC at {port} for its firmware: {source}")]
    Firmware {
        /// The port.
        port: String,
        /// The cause.
        source: crate::Error,
    },
    /// The log folder cannot be created.
    #[error("creating {}: {source}", path.display())]
    LogDir {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The log cannot be created.
    #[error("creating the log {}: {source}", path.display())]
    CreateLog {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: LogError,
    },
    /// The motion-capture receiver cannot start.
    #[error("starting the motion-capture receiver: {0}")]
    Mocap(#[source] crate::Error),
    /// The operator's heartbeat socket cannot be bound.
    #[error("listening for the operator on {addr}: {source}")]
    Operator {
        /// The `[operator] listen` address.
        addr: SocketAddr,
        /// The cause.
        source: crate::Error,
    },
    /// The configuration was rejected by the loop's components.
    #[error(transparent)]
    Config(crate::Error),
    /// The loop watchdog's thread cannot start.
    #[error("starting the loop watchdog: {0}")]
    Watchdog(#[source] std::io::Error),
    /// The log could not be finished.
    #[error("finishing the log {}: {source}", path.display())]
    FinishLog {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: LogError,
    },
    /// The serial line failed during the run. Nothing can be sent on a dead line, so what
    /// stops the car is the VESC's own command timeout.
    #[error(
        "the VESC link at {port} failed: {source}; no stop command can reach the VESC, so its own \
         timeout stops the car (VESC Tool, App Settings > General: timeout_msec, with \
         timeout_brake_current > 0 to brake); the log {} is finished",
        log.display()
    )]
    Serial {
        /// The port.
        port: String,
        /// The finished log.
        log: PathBuf,
        /// The cause.
        source: crate::Error,
    },
}

/// A failure of the log thread ([`LogThread`](super::log::LogThread)).
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The recorder failed (naming the file).
    #[error(transparent)]
    Record(#[from] drift_io::Error),
    /// The thread cannot start.
    #[error("starting the log thread: {0}")]
    Thread(#[source] std::io::Error),
    /// The thread panicked.
    #[error("the log thread panicked")]
    Panicked,
    /// [`finish`](super::log::LogThread::finish) ran twice.
    #[error("the log was already finished")]
    Finished,
}
