//! The crate's error type.

/// Everything that can go wrong in `drift-control`: invalid configuration, found once at
/// construction. The per-step methods are infallible.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A configuration value is non-finite or outside its range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The field's key as spelled in configuration files, its dotted path from the table
        /// that was validated (`kp` from a [`PidParams`](crate::control::pid::PidParams),
        /// `curvature.pid.kp` from a [`ControllerConfig`](crate::ControllerConfig)).
        name: String,
        /// The offending value.
        value: f64,
        /// What the value must satisfy.
        reason: &'static str,
    },
    /// An error from the vehicle model (for example while building the feedforward table).
    #[error(transparent)]
    Model(#[from] drift_model::Error),
}

impl Error {
    /// The same error seen from the table that holds the validated one under `key`: its key
    /// path gains the prefix `key.`.
    #[must_use]
    pub fn within(self, key: &str) -> Self {
        match self {
            Self::InvalidParameter {
                name,
                value,
                reason,
            } => Self::InvalidParameter {
                name: format!("{key}.{name}"),
                value,
                reason,
            },
            other @ Self::Model(_) => other,
        }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name: name.into(),
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name: name.into(),
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name: name.into(),
            value,
            reason: "must be finite",
        })
    }
}
