//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in `drift-sim`.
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
    /// Writing the MCAP log failed.
    #[error(transparent)]
    Log(#[from] drift_io::Error),
    /// Drawing a plot failed.
    #[error("{path}: drawing plot: {message}")]
    Plot {
        /// The plot file.
        path: PathBuf,
        /// What the plotting backend said.
        message: String,
    },
    /// Writing CSV failed.
    #[error("{path}: writing CSV: {source}")]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// The cause.
        source: csv::Error,
    },
    /// A configuration value is invalid.
    #[error(transparent)]
    Control(#[from] drift_control::Error),
    /// A model parameter is invalid.
    #[error(transparent)]
    Model(#[from] drift_model::Error),
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
