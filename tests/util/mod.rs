//! Shared helpers: each scenario of `scenarios/` is run at most once per test binary.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use drift::io::scenario;
use drift::sim::metrics::{self, ErrorStats, Metrics};
use drift::sim::runner::{self, Run};

/// A finished scenario run.
pub struct Outcome {
    pub run: Run,
    pub metrics: Metrics,
}

/// The repository's `scenarios/` folder.
pub fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

/// `scenarios/<name>.toml` with its `[actuators]` table's kind set to `kind` ("ideal" or
/// "realistic"); the file must have the table.
pub fn with_actuators(name: &str, kind: &str) -> scenario::Scenario {
    let path = scenarios_dir().join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap();
    let table = "[actuators]\nkind = \"";
    let start = text.find(table).map(|i| i + table.len());
    let start = start.unwrap_or_else(|| panic!("{name}.toml has no [actuators] kind"));
    let end = start + text[start..].find('"').unwrap();
    let text = format!("{}{kind}{}", &text[..start], &text[end..]);
    parse(&text, &path)
}

/// The scenario of TOML `text`, as if read from `path`.
pub fn parse(text: &str, path: &Path) -> scenario::Scenario {
    scenario::ScenarioFile::parse(text, path)
        .and_then(|f| f.validate(text, path))
        .unwrap()
}

/// Every scenario name, sorted.
pub fn scenario_names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(scenarios_dir())
        .unwrap()
        .filter_map(|e| {
            let path = e.unwrap().path();
            (path.extension()? == "toml")
                .then(|| path.file_stem().unwrap().to_string_lossy().into_owned())
        })
        .collect();
    names.sort();
    names
}

/// Loads and runs `scenarios/<name>.toml`, once per test binary.
pub fn outcome(name: &str) -> Arc<Outcome> {
    /// One slot per scenario, filled by the first test that asks for it.
    type Slot = Arc<OnceLock<Arc<Outcome>>>;
    static CACHE: OnceLock<Mutex<BTreeMap<String, Slot>>> = OnceLock::new();
    let slot = CACHE
        .get_or_init(Default::default)
        .lock()
        .unwrap()
        .entry(name.to_owned())
        .or_default()
        .clone();
    slot.get_or_init(|| {
        let scenario = scenario::load(&scenarios_dir().join(format!("{name}.toml"))).unwrap();
        let run = runner::run(&scenario).unwrap();
        let metrics = metrics::compute(&run.rows, scenario.metrics(), &run.events);
        Arc::new(Outcome { run, metrics })
    })
    .clone()
}

/// The radius-error statistics from `t` on (`t` must be one of the scenario's from-times).
pub fn from(m: &Metrics, t: f64) -> ErrorStats {
    m.radius_error_from
        .iter()
        .find(|w| (w.from - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no radius-error window from {t} s"))
        .stats
}
