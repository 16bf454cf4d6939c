//! The exception hierarchy and the mapping of the Rust errors onto it.

use pyo3::exceptions::PyException;
use pyo3::prelude::*;

pyo3::create_exception!(
    drift_rc,
    DriftError,
    PyException,
    "Base class of every error raised by drift_rc's Rust code."
);
pyo3::create_exception!(
    drift_rc,
    ParameterError,
    DriftError,
    "A parameter is non-finite or out of range; `field` names it and `value` holds it."
);
pyo3::create_exception!(
    drift_rc,
    ScenarioError,
    DriftError,
    "A scenario failed to load; `path` and `line` (or None) say where."
);

/// A `ParameterError` with the message `message` and the attributes `field` and `value`.
pub fn parameter(py: Python<'_>, message: &str, field: Option<&str>, value: Option<f64>) -> PyErr {
    let err = ParameterError::new_err(message.to_owned());
    let instance = err.value(py);
    // Setting attributes on a fresh exception instance cannot fail in practice; if it did the
    // message alone still names the field.
    let _ = instance.setattr("field", field);
    let _ = instance.setattr("value", value);
    err
}

/// Maps a model error: `InvalidParameter` to `ParameterError`, the rest to `DriftError`.
pub fn model(py: Python<'_>, e: &drift_model::Error) -> PyErr {
    match e {
        drift_model::Error::InvalidParameter { name, value, .. } => {
            parameter(py, &e.to_string(), Some(name), Some(*value))
        }
        other => DriftError::new_err(other.to_string()),
    }
}

/// Maps a controller error like [`model`].
pub fn control(py: Python<'_>, e: &drift_control::Error) -> PyErr {
    match e {
        drift_control::Error::InvalidParameter { name, value, .. } => {
            parameter(py, &e.to_string(), Some(name.as_str()), Some(*value))
        }
        drift_control::Error::Model(m) => model(py, m),
    }
}

/// Maps a simulator error.
pub fn sim(py: Python<'_>, e: &drift_sim::Error) -> PyErr {
    match e {
        drift_sim::Error::Control(c) => control(py, c),
        drift_sim::Error::Model(m) => model(py, m),
        other => DriftError::new_err(other.to_string()),
    }
}

/// Maps a scenario-loading error to `ScenarioError` with `path` and `line`.
pub fn scenario(py: Python<'_>, e: &drift_io::scenario::ScenarioError) -> PyErr {
    scenario_with(py, &e.to_string(), e)
}

/// A `ScenarioError` with the message `message` (`e`'s in its context) and `e`'s `path` and
/// `line`.
pub fn scenario_with(
    py: Python<'_>,
    message: &str,
    e: &drift_io::scenario::ScenarioError,
) -> PyErr {
    let err = ScenarioError::new_err(message.to_owned());
    let instance = err.value(py);
    let _ = instance.setattr("path", e.path.to_string_lossy().into_owned());
    let _ = instance.setattr("line", e.line);
    err
}

/// Maps an identification error: a bad setting to `ParameterError`, the rest (a log too
/// short, out of order, without excitation) to `DriftError` with its message.
pub fn identify(py: Python<'_>, e: &drift_identify::Error) -> PyErr {
    match e {
        drift_identify::Error::InvalidParameter { name, value, .. } => {
            parameter(py, &e.to_string(), Some(name), Some(*value))
        }
        drift_identify::Error::Model(m) => model(py, m),
        other => DriftError::new_err(other.to_string()),
    }
}
