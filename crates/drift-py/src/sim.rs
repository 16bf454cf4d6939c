//! `simulate` and `trace_columns`: the closed-loop runner of `drift_sim`.

use std::path::{Path, PathBuf};

use drift_io::scenario::{InvalidValue, Scenario, ScenarioError, ScenarioFile};
use drift_io::trace::TraceRow;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::columns::{self, Columns};
use crate::errors;

/// The columns of `trace.csv`, in order (the keys of `simulate(...)["trace"]`).
#[pyfunction]
pub fn trace_columns() -> Vec<&'static str> {
    TraceRow::COLUMNS.iter().map(|c| c.name).collect()
}

/// Where a scenario comes from: a path, or TOML text.
pub enum Source {
    File(PathBuf),
    Text(String),
}

impl Source {
    /// A `str` containing a newline or `=` is TOML text; any other `str` or `os.PathLike` is
    /// a path.
    pub fn of(scenario: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(match scenario.extract::<String>() {
            Ok(text) if text.contains('\n') || text.contains('=') => Self::Text(text),
            Ok(path) => Self::File(PathBuf::from(path)),
            Err(_) => Self::File(scenario.extract::<PathBuf>()?),
        })
    }

    /// The validated scenario (a text's errors name the file `<string>`).
    pub fn load(&self) -> Result<Scenario, ScenarioError> {
        match self {
            Self::File(path) => drift_io::scenario::load(path),
            Self::Text(text) => {
                let path = Path::new("<string>");
                ScenarioFile::parse(text, path).and_then(|f| f.validate(text, path))
            }
        }
    }
}

/// What can fail without the GIL.
enum Failure {
    Scenario(ScenarioError),
    /// An override the scenario cannot take (checked before the run, so not in practice).
    Value(InvalidValue),
    Sim(drift_sim::Error),
    Telemetry(columns::Error),
}

/// Runs a scenario (a path, or TOML text) and returns its trace and metrics.
///
/// A `str` containing a newline or `=` is TOML text; any other `str` or `os.PathLike` is a
/// path. `seed` and `duration` [s] override the scenario's. The result is a dict:
/// `name`, `seed`, `duration`, `trace` (a dict of float64 arrays, one per `trace.csv`
/// column), `telemetry` (the controller's telemetry at each control step, one array per
/// field: float64, or bool for flags; nested fields joined with `_`, as `steering_pid_p`),
/// `metrics` (the dict of `metrics.json`) and `events` (tire-change times [s]).
/// The run itself (load, simulate, metrics) holds no GIL.
#[pyfunction]
#[pyo3(signature = (scenario, *, seed = None, duration = None))]
pub fn simulate<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    seed: Option<u64>,
    duration: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let source = Source::of(scenario)?;
    if let Some(d) = duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(errors::parameter(
            py,
            &format!("`duration` = {d}: must be finite and > 0"),
            Some("duration"),
            Some(d),
        ));
    }
    let outcome = py.detach(move || {
        let mut scenario = source.load().map_err(Failure::Scenario)?;
        if let Some(seed) = seed {
            scenario.seed = seed;
        }
        if let Some(duration) = duration {
            scenario = scenario.with_duration(duration).map_err(Failure::Value)?;
        }
        let run = drift_sim::runner::run(&scenario).map_err(Failure::Sim)?;
        let metrics = drift_sim::metrics::compute(&run.rows, scenario.metrics(), &run.events);
        let mut telemetry = Columns::default();
        for step in &run.telemetry {
            telemetry.push(step).map_err(Failure::Telemetry)?;
        }
        Ok((scenario, run, metrics, telemetry))
    });
    let (scenario, run, metrics, telemetry_columns) = outcome.map_err(|f| match f {
        Failure::Scenario(e) => errors::scenario(py, &e),
        Failure::Value(e) => errors::parameter(py, &e.message, Some(&e.key), duration),
        Failure::Sim(e) => errors::sim(py, &e),
        Failure::Telemetry(e) => errors::DriftError::new_err(format!("telemetry: {e}")),
    })?;

    let trace = PyDict::new(py);
    let mut values = Vec::with_capacity(run.rows.len());
    for column in &TraceRow::COLUMNS {
        values.clear();
        values.extend(run.rows.iter().map(column.value));
        trace.set_item(column.name, PyArray1::from_slice(py, &values))?;
    }
    let telemetry = PyDict::new(py);
    for ((name, is_bool), values) in telemetry_columns
        .names
        .iter()
        .zip(&telemetry_columns.is_bool)
        .zip(&telemetry_columns.values)
    {
        if *is_bool {
            let flags: Vec<bool> = values.iter().map(|v| *v != 0.0).collect();
            telemetry.set_item(name, PyArray1::from_vec(py, flags))?;
        } else {
            telemetry.set_item(name, PyArray1::from_slice(py, values))?;
        }
    }
    let result = PyDict::new(py);
    result.set_item("name", &scenario.name)?;
    result.set_item("seed", scenario.seed)?;
    result.set_item("duration", scenario.duration())?;
    result.set_item("trace", trace)?;
    result.set_item("telemetry", telemetry)?;
    result.set_item("metrics", pythonize::pythonize(py, &metrics)?)?;
    result.set_item("events", PyList::new(py, &run.events)?)?;
    Ok(result)
}
