//! Writing a run's outputs: all of them or none.

use std::path::Path;

use crate::csv_trace::write_csv;
use crate::error::{Error, Result};
use crate::metrics::Metrics;
use crate::runner::Run;
use crate::scenario::Scenario;

/// Writes `trace.csv` and `metrics.json` for `run` into `dir`.
///
/// Everything is written into a sibling temporary folder first, which then replaces `dir`, so
/// that a failure leaves no half-written output behind.
///
/// # Errors
/// [`Error::Io`] and friends, naming the file.
pub fn write_all(scenario: &Scenario, run: &Run, metrics: &Metrics, dir: &Path) -> Result<()> {
    let name = dir
        .file_name()
        .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    let parent = dir
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| Error::Io { path, source }
    };
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let staging = parent.join(format!(".{name}.partial"));
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    std::fs::create_dir_all(&staging).map_err(io(&staging))?;
    let result = write_into(scenario, run, metrics, &staging);
    if let Err(e) = result {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(io(dir))?;
    }
    std::fs::rename(&staging, dir).map_err(io(dir))
}

fn write_into(_scenario: &Scenario, run: &Run, metrics: &Metrics, dir: &Path) -> Result<()> {
    write_csv(&run.rows, &dir.join("trace.csv"))?;
    let path = dir.join("metrics.json");
    let json = serde_json::to_string_pretty(metrics).map_err(|e| Error::Io {
        path: path.clone(),
        source: e.into(),
    })?;
    std::fs::write(&path, json + "\n").map_err(|source| Error::Io { path, source })
}
