//! The crate's error type.

/// Everything that can go wrong in `drift-model`.
///
/// All of it happens at construction or at a one-off request (a solve, a table generation):
/// the per-step functions ([`Vehicle::derivative`](crate::Vehicle::derivative),
/// [`Rk4::step`](crate::Rk4::step)) are infallible once their inputs were validated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A parameter is non-finite or outside its physical range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The field's name, as spelled in configuration files (for example `cg_height`).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must satisfy.
        reason: &'static str,
    },
    /// A feedforward-table grid point where the solver found no drift equilibrium.
    #[error(
        "no drift equilibrium at grip {grip} and curvature {curvature} 1/m (sideslip {sideslip} rad)"
    )]
    NoEquilibrium {
        /// The grip value of the point (μ or the magic formula's D).
        grip: f64,
        /// The curvature of the point [1/m].
        curvature: f64,
        /// The sideslip angle the table was generated for \[rad\].
        sideslip: f64,
    },
    /// A serialised feedforward table whose axes or values are inconsistent.
    #[error("invalid equilibrium table: {0}")]
    InvalidTable(String),
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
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
            name,
            value,
            reason: "must be finite and >= 0",
        })
    }
}
