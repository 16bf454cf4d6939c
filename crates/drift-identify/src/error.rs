//! The crate's error type.

/// Why a set of logs cannot be identified. Each variant names the log it is about.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A log has too little usable driving for any window.
    #[error(
        "{log}: too short: {usable} usable windows of {window} s (need at least {needed}); {why}"
    )]
    TooShort {
        /// The log's name (its file).
        log: String,
        /// Windows found.
        usable: usize,
        /// Windows needed.
        needed: usize,
        /// The window's length \[s\].
        window: f64,
        /// What cut the log short (its duration, its gaps, standing still).
        why: String,
    },
    /// A log's rows are not in time order or hold non-finite times.
    #[error("{log}: row {row}: {message}")]
    BadRows {
        /// The log's name.
        log: String,
        /// The first offending row (0-based).
        row: usize,
        /// What is wrong.
        message: String,
    },
    /// The logs leave every parameter where the prior put it.
    #[error("{logs}: no excitation: the data did not move any parameter from its prior ({detail})")]
    NoExcitation {
        /// The logs' names.
        logs: String,
        /// Each parameter's posterior over prior standard deviation.
        detail: String,
    },
    /// The information at the estimate could not be computed, so neither could its
    /// intervals: a prediction near it is not finite with either step, or a window's
    /// Hessian is singular.
    #[error(
        "{logs}: no intervals: the fit's information at its estimate could not be computed \
         (a prediction near the estimate is not finite, or a window's Hessian is singular)"
    )]
    NoInformation {
        /// The logs' names.
        logs: String,
    },
    /// An invalid setting, vehicle or prior.
    #[error("invalid `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The setting's name.
        name: String,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// The vehicle or the prior tire is invalid.
    #[error(transparent)]
    Model(#[from] drift_model::Error),
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
