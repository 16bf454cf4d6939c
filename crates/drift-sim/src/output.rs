//! Writing a run's outputs: all of them or none.

use std::path::Path;

use std::collections::BTreeMap;

use crate::csv_trace::{self, write_csv};
use crate::error::{Error, Result};
use crate::metrics::{self, Metrics};
use crate::plot;
use crate::runner::Run;
use drift_control::reference::Reference;
use drift_io::record::{McapRecorder, RecorderOptions};
use drift_io::scenario::Scenario;

/// Writes a run's outputs into `dir`: `trace.csv` (one row per control step) and its columns'
/// units in `trace.schema.json`, `metrics.json` (with a `units` map),
/// `log.mcap` (Foxglove-ready, see [`drift_io::record`]), the paper's four panels as SVG
/// (`beta.svg`, `kappa.svg`, `trajectory.svg`, `radius_error.svg`, and `panels.svg` with all four)
/// and the commanded and applied steering and wheel speed (`actuators.svg`).
///
/// Everything is written into a sibling temporary folder first, which then replaces `dir`, so
/// that a failure leaves no half-written output behind.
///
/// Returns the number of messages written to `log.mcap` per topic.
///
/// # Errors
/// [`Error::Io`] and friends, naming the file.
pub fn write_all(
    scenario: &Scenario,
    run: &Run,
    metrics: &Metrics,
    dir: &Path,
) -> Result<BTreeMap<String, u64>> {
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
    let counts = match write_into(scenario, run, metrics, &staging) {
        Ok(counts) => counts,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(io(dir))?;
    }
    std::fs::rename(&staging, dir).map_err(io(dir))?;
    Ok(counts)
}

fn write_into(
    scenario: &Scenario,
    run: &Run,
    metrics: &Metrics,
    dir: &Path,
) -> Result<BTreeMap<String, u64>> {
    write_csv(&run.rows, &dir.join("trace.csv"))?;
    csv_trace::write_schema(&dir.join(csv_trace::SCHEMA_FILE))?;
    let counts = write_log(scenario, run, &dir.join("log.mcap"))?;
    let path = match scenario.reference() {
        Reference::Path(task) => Some(task.path()),
        Reference::Circle(_) => None,
    };
    plot::write_panels(&run.rows, path, dir, &scenario.name)?;
    let path = dir.join("metrics.json");
    let json =
        serde_json::to_string_pretty(&metrics::document(metrics)).map_err(|e| Error::Io {
            path: path.clone(),
            source: e.into(),
        })?;
    std::fs::write(&path, json + "\n").map_err(|source| Error::Io { path, source })?;
    Ok(counts)
}

/// The MCAP log: every control step, the scenario as metadata, the car drawn to its size.
fn write_log(scenario: &Scenario, run: &Run, path: &Path) -> Result<BTreeMap<String, u64>> {
    let mut options = RecorderOptions::for_vehicle(scenario.vehicle().params());
    if let Reference::Path(task) = scenario.reference() {
        options.path = task.path().points().collect();
        options.path_closed = task.path().closed();
    }
    let mut log = McapRecorder::with_options(path, options)?;
    let mut info = BTreeMap::new();
    info.insert("name".to_owned(), scenario.name.clone());
    info.insert("description".to_owned(), scenario.description.clone());
    info.insert("seed".to_owned(), scenario.seed.to_string());
    info.insert("duration_s".to_owned(), scenario.duration().to_string());
    log.write_metadata("scenario", info)?;
    for (row, telemetry) in run.rows.iter().zip(&run.telemetry) {
        log.write_step(row, telemetry)?;
    }
    Ok(log.finish()?)
}
