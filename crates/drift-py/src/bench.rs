//! `SuitePlan` and `SuiteReport`: the robustness benchmark of `drift bench` from Python, its
//! runs as scenario texts that any executor (a Ray cluster, a process pool) can run with
//! `run_suite_case`.

use std::path::PathBuf;

use drift_sim::bench::{self, BenchError, Plan, Report, Suite};
use drift_sim::sweep::SweepError;
use pyo3::prelude::*;

use crate::errors;

/// A suite file, loaded and planned: every run (case × seed) validated.
#[pyclass(module = "drift_rc._native", frozen)]
pub struct SuitePlan {
    suite: Suite,
    plan: Plan,
}

#[pymethods]
impl SuitePlan {
    /// Loads the suite at `path` (only the groups named in `groups`, default all) and
    /// validates every run, as `drift bench` does.
    #[new]
    #[pyo3(signature = (path, groups = None))]
    fn new(py: Python<'_>, path: PathBuf, groups: Option<Vec<String>>) -> PyResult<Self> {
        let only = groups.unwrap_or_default();
        py.detach(|| {
            let suite = bench::load(&path, &only)?;
            let pool = drift_sim::sweep::pool(None).map_err(BenchError::Run)?;
            let plan = bench::prepare(&suite, &pool)?;
            Ok(Self { suite, plan })
        })
        .map_err(|e| bench_error(py, &e))
    }

    /// The suite's name.
    #[getter]
    fn name(&self) -> &str {
        &self.suite.name
    }

    /// The number of runs (cases × seeds).
    fn __len__(&self) -> usize {
        self.plan.scenarios().len()
    }

    /// Every run's scenario as TOML text, in run order: self-contained, for
    /// `run_suite_case` wherever it runs.
    fn run_texts(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        (0..self.plan.scenarios().len())
            .map(|i| self.plan.run_text(&self.suite, i))
            .collect::<Result<_, _>>()
            .map_err(|e| bench_error(py, &e))
    }

    /// Every run's label: `suite/group/case/seed`, for messages.
    fn run_labels(&self) -> Vec<String> {
        let mut labels = vec![String::new(); self.plan.scenarios().len()];
        for case in self.plan.cases() {
            let group = self
                .suite
                .groups
                .get(case.group)
                .map_or("?", |g| g.name.as_str());
            for run in case.runs.clone() {
                if let (Some(label), Some(s)) =
                    (labels.get_mut(run), self.plan.scenarios().get(run))
                {
                    *label = format!(
                        "{}/{group}/case {}/seed {}",
                        self.suite.name, case.index, s.seed
                    );
                }
            }
        }
        labels
    }

    /// Runs every run in this process on every core (as `drift bench`) and scores them.
    fn run(&self, py: Python<'_>) -> PyResult<SuiteReport> {
        py.detach(|| {
            let pool = drift_sim::sweep::pool(None).map_err(BenchError::Run)?;
            bench::run(&self.suite, &self.plan, &pool, &|| {})
        })
        .map(|report| SuiteReport { report })
        .map_err(|e| bench_error(py, &e))
    }

    /// Scores `metrics`, the JSON texts `run_suite_case` returned for each of `run_texts`, in
    /// run order.
    fn score(&self, py: Python<'_>, metrics: Vec<String>) -> PyResult<SuiteReport> {
        let report = metrics
            .iter()
            .enumerate()
            .map(|(i, m)| {
                serde_json::from_str(m).map_err(|e| BenchError::Metrics {
                    runs: self.plan.scenarios().len(),
                    message: format!("run {i}'s metrics not JSON ({e})"),
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .and_then(|values| bench::score_metrics(&self.suite, &self.plan, values))
            .map_err(|e| bench_error(py, &e))?;
        Ok(SuiteReport { report })
    }
}

/// The scored suite.
#[pyclass(module = "drift_rc._native", frozen)]
pub struct SuiteReport {
    report: Report,
}

#[pymethods]
impl SuiteReport {
    /// Whether every case passed on every seed.
    #[getter]
    fn passed(&self) -> bool {
        self.report.passed()
    }

    /// The table `drift bench` prints.
    fn table(&self) -> String {
        bench::report::format_table(&self.report)
    }

    /// The failed cases, one line each (empty when everything passed).
    fn failures(&self) -> String {
        bench::report::format_failures(&self.report)
    }

    /// `summary.json`'s content: every group, case and run with its metrics and scores.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.report)
            .map_err(|e| errors::DriftError::new_err(format!("the report as JSON: {e}")))
    }

    /// Writes `cases.csv`, `runs.csv`, `summary.json` and `overview.svg` into `out` (created if
    /// needed), as `drift bench --out` does; returns their paths.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<Vec<PathBuf>> {
        py.detach(|| bench::report::write_all(&self.report, &out))
            .map_err(|e| errors::sim(py, &e))
    }
}

/// The metrics (`metrics.json`'s object, as JSON text) of one run of a suite, from its
/// scenario text (`SuitePlan.run_texts`); `label` names it in errors. Runs without the GIL.
#[pyfunction]
#[pyo3(signature = (text, label = "<run>"))]
pub fn run_suite_case(py: Python<'_>, text: &str, label: &str) -> PyResult<String> {
    py.detach(|| bench::run_metrics(text, label))
        .map(|metrics| metrics.to_string())
        .map_err(|e| bench_error(py, &e))
}

/// `ScenarioError` for the suite's or a run's file, line and key; `ParameterError` for a group
/// that is not the suite's; `DriftError` for the rest.
fn bench_error(py: Python<'_>, e: &BenchError) -> PyErr {
    let source = match e {
        BenchError::Suite(source) | BenchError::RunText(source) => Some(source),
        BenchError::Group { source, .. } => match source.as_ref() {
            SweepError::Scenario { source, .. } => Some(source),
            _ => None,
        },
        _ => None,
    };
    match (e, source) {
        (_, Some(source)) => errors::scenario_with(py, &e.to_string(), source),
        (BenchError::UnknownGroup { .. }, None) => {
            errors::parameter(py, &e.to_string(), Some("groups"), None)
        }
        _ => errors::DriftError::new_err(e.to_string()),
    }
}
