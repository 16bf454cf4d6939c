//! Python bindings of the drift workspace: the private extension module `drift_rc._native`.
//!
//! Conversion code only. Every class wraps a Rust type of `drift-model`, `drift-control` or
//! `drift-sim`; states and traces cross the boundary as NumPy `float64` arrays, configurations
//! and results as plain dicts (through serde). The Python package `drift_rc` re-exports the
//! public names; its `_native.pyi` documents the signatures.
//!
//! Errors: `drift_model::Error::InvalidParameter` and `drift_control::Error::InvalidParameter`
//! become `ParameterError` (with `field` and `value` attributes), scenario files that fail to
//! load become `ScenarioError` (with `path` and `line`), everything else from Rust `DriftError`.
//! Wrong array shapes raise `ValueError`, wrong types `TypeError`.

mod bench;
mod columns;
mod control;
mod convert;
mod env;
mod errors;
mod identify;
mod model;
mod parallel;
mod sim;

use pyo3::prelude::*;

/// The extension module; `drift_rc/__init__.py` re-exports its public names.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DriftError", py.get_type::<errors::DriftError>())?;
    m.add("ParameterError", py.get_type::<errors::ParameterError>())?;
    m.add("ScenarioError", py.get_type::<errors::ScenarioError>())?;
    m.add_class::<model::VehicleParams>()?;
    m.add_class::<model::Tire>()?;
    m.add_class::<model::Vehicle>()?;
    m.add_class::<control::Controller>()?;
    m.add_class::<env::EnvBatch>()?;
    m.add_class::<bench::SuitePlan>()?;
    m.add_class::<bench::SuiteReport>()?;
    m.add_function(wrap_pyfunction!(bench::run_suite_case, m)?)?;
    m.add_function(wrap_pyfunction!(env::builtin_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(identify::identify, m)?)?;
    m.add_function(wrap_pyfunction!(model::drift_equilibria, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::trace_columns, m)?)?;
    Ok(())
}
