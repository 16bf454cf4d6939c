//! The crate's error type (the recorder's; scenario files have
//! [`ScenarioError`](crate::scenario::ScenarioError)).

use std::path::PathBuf;

/// What can go wrong writing or reading a log.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Writing or reading the MCAP log failed.
    #[error("{path}: MCAP: {source}")]
    Mcap {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: mcap::McapError,
    },
    /// A log's messages are not what a drift log holds.
    #[error("{path}: {message}")]
    Schema {
        /// The log file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
