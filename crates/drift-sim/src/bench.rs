//! Benchmark suites: groups of scenario variations, each run over noise seeds and scored
//! against declared limits.
//!
//! A suite is a TOML file (format in `suites/README.md`; the project's are
//! `suites/robustness.toml` and its reduced twin `suites/ci.toml`). Each `[[group]]` has a base
//! scenario (a file, or an inline table), fixed assignments (`set`), axes whose Cartesian
//! product gives its *cases* (an axis is one dotted key with its values, several keys that
//! change together, or named variants that set several keys), a number of noise seeds, and
//! limits on metrics of `metrics.json` ([`score`]). Keys are edited into the scenario's TOML
//! document before validation, with [`sweep`]'s machinery, so any key of the
//! scenario schema, present or future, can be set or varied, and a misspelt one fails as it
//! would in the scenario file.
//!
//! [`load`] parses the suite, [`prepare`] plans and validates every run (case × seed),
//! [`run`] runs them in parallel ([`sweep::run_all`]: results in run order, so the
//! [`Report`] is the same bits whatever the thread count) and scores each: a run passes when
//! every limit does, a case when every seed does. [`report`] prints the table and writes
//! `cases.csv`, `runs.csv`, `summary.json` and `overview.svg`.
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = tempfile::tempdir()?;
//! let suite = dir.path().join("tiny.toml");
//! std::fs::write(&suite, r#"
//! seeds = 2
//! [[group]]
//! name = "tiny"
//! scenario = { duration = 2.0, vehicle = { preset = "fullsize" }, initial = { x = -1.0, y = -11.0, vx = 1.0 },
//!              ground = { tire = { kind = "snow" } }, task = { radius = 10.0, center = { kind = "fixed", x = 0.0, y = 0.0 } } }
//! axes = [{ key = "task.radius", values = [9.0, 10.0] }]
//! limits = [{ metric = "sideslip_abs_max", max = 2.0, unit = "rad" }]
//! "#)?;
//! let suite = drift_sim::bench::load(&suite, &[])?;
//! let pool = drift_sim::sweep::pool(Some(1))?;
//! let plan = drift_sim::bench::prepare(&suite, &pool)?;
//! assert_eq!(plan.scenarios().len(), 4); // 2 cases × 2 seeds
//! let report = drift_sim::bench::run(&suite, &plan, &pool, &|| {})?;
//! assert_eq!(report.groups[0].cases.len(), 2);
//! assert!(report.passed());
//! # Ok(()) }
//! ```

pub mod report;
pub mod score;
mod suite;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::sweep::{self, Assignments, Base, SweepError, Variant};
use drift_io::scenario::{Scenario, ScenarioError};
use score::{Limit, Score};

/// What can go wrong with a suite.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The suite file does not parse or validate: file, line, key and value.
    #[error("{0}")]
    Suite(ScenarioError),
    /// A group's base scenario or one of its cases does not load.
    #[error("{}: group `{group}`: {source}", suite.display())]
    Group {
        /// The suite file.
        suite: PathBuf,
        /// The group.
        group: String,
        /// The loader's error, with the case's assignments.
        source: Box<SweepError>,
    },
    /// `--group` names no group of the suite.
    #[error("no group `{name}` in {path}; its groups: {groups}")]
    UnknownGroup {
        /// The name asked for.
        name: String,
        /// The suite.
        path: PathBuf,
        /// The suite's groups, comma-separated.
        groups: String,
    },
    /// A run's text handed to [`run_metrics`] does not load: its label, line, key and value.
    #[error("{0}")]
    RunText(ScenarioError),
    /// Running the cases failed.
    #[error(transparent)]
    Run(SweepError),
    /// Writing the outputs failed.
    #[error(transparent)]
    Output(#[from] crate::Error),
    /// Metrics handed to [`score_metrics`] do not fit the plan: a count other than its runs', or a run's
    /// that is not a metrics object.
    #[error("the suite's {runs} runs got {message}")]
    Metrics {
        /// The plan's runs.
        runs: usize,
        /// What was handed over instead.
        message: String,
    },
}

impl BenchError {
    /// Whether the error is the user's input (the suite, its scenarios or arguments).
    #[must_use]
    pub fn is_invalid_input(&self) -> bool {
        match self {
            Self::Suite(_) | Self::UnknownGroup { .. } | Self::RunText(_) => true,
            Self::Group { source, .. } => source.is_invalid_input(),
            Self::Run(_) | Self::Output(_) | Self::Metrics { .. } => false,
        }
    }
}

/// A validated suite.
#[derive(Debug, Clone)]
pub struct Suite {
    /// The suite file.
    pub path: PathBuf,
    /// Its name (default: the file's stem); the default output folder is
    /// `runs/<name>-bench/`.
    pub name: String,
    /// What it measures.
    pub description: String,
    /// Its groups, in file order (those asked for, see [`load`]).
    pub groups: Vec<Group>,
    /// The names of the file's groups that were not asked for, and not loaded.
    pub other_groups: Vec<String>,
}

/// A group of cases on one base scenario.
#[derive(Debug, Clone)]
pub struct Group {
    /// Its name, unique in the suite.
    pub name: String,
    /// What it measures.
    pub description: String,
    /// The base scenario's path as written in the suite, or `inline`.
    pub scenario: String,
    /// Whether the base scenario is an inline table (its errors then carry no line).
    pub inline: bool,
    /// The base scenario.
    pub base: Base,
    /// Noise seeds per case, from the scenario's `seed` on.
    pub seeds: usize,
    /// Assignments made in every case, before the axes'.
    pub set: Assignments,
    /// The axes; their Cartesian product (the first slowest) gives the cases.
    pub axes: Vec<Axis>,
    /// The limits every run is scored against: the group's, then the suite's.
    pub limits: Vec<Limit>,
}

/// One axis of a group.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Its name, a column of the table.
    pub name: String,
    /// Its values.
    pub levels: Vec<Level>,
}

/// One value of an axis: what it sets, and its label.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// The label in tables.
    pub label: String,
    /// The (dotted key, value) pairs it assigns.
    pub assignments: Assignments,
}

/// Loads and validates the suite file at `path`, only the groups named in `only` (every group
/// when it is empty, in the file's order); the groups' scenario paths are relative to its
/// folder. A group left out is not loaded, so its scenario may be broken.
///
/// # Errors
/// [`BenchError::Suite`] naming the file, line, key and value; [`BenchError::Group`] when a
/// group's scenario does not load; [`BenchError::UnknownGroup`] for a name in `only` that is
/// not a group of the suite.
pub fn load(path: &Path, only: &[String]) -> Result<Suite, BenchError> {
    suite::load(path, only)
}

/// A case: one combination of a group's axis values.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The group's index in the suite.
    pub group: usize,
    /// The case's index in its group, from 0.
    pub index: usize,
    /// One label per axis.
    pub labels: Vec<String>,
    /// What the case assigns: the group's `set`, then its axis values.
    pub assignments: Assignments,
    /// The runs of the case, one per seed: indices into [`Plan::scenarios`].
    pub runs: std::ops::Range<usize>,
}

/// Every run of a suite, validated.
///
/// The fields are private: each case's runs index into the scenarios, and each run's variant
/// is the one its scenario was validated from.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The cases, group by group.
    cases: Vec<Case>,
    /// The scenario of every run (case by case, seed by seed).
    scenarios: Vec<Scenario>,
    /// Every run's group (an index into the suite's) and variant of the group's base.
    variants: Vec<(usize, Variant)>,
}

impl Plan {
    /// The cases, group by group.
    #[must_use]
    pub fn cases(&self) -> &[Case] {
        &self.cases
    }

    /// The scenario of every run (case by case, seed by seed).
    #[must_use]
    pub fn scenarios(&self) -> &[Scenario] {
        &self.scenarios
    }

    /// The TOML text of run `run` of `suite` (the suite this plan was prepared from): its
    /// group's base scenario with the case's and the seed's assignments, a scenario of its
    /// own, for running elsewhere (another process, a cluster's worker) with the same result:
    /// [`score_metrics`] of [`run_metrics`] of each run's text is the [`run`] of the plan.
    ///
    /// # Errors
    /// [`BenchError::Group`] if the run is not one of the plan's or its text cannot be written.
    pub fn run_text(&self, suite: &Suite, run: usize) -> Result<String, BenchError> {
        let (group, variant) = self.variants.get(run).ok_or_else(|| BenchError::Metrics {
            runs: self.variants.len(),
            message: format!("a request for run {run}"),
        })?;
        let group = suite
            .groups
            .get(*group)
            .ok_or_else(|| BenchError::Metrics {
                runs: self.variants.len(),
                message: format!("a suite without the group of run {run}"),
            })?;
        group
            .base
            .variant_text(variant)
            .map_err(|source| BenchError::Group {
                suite: suite.path.clone(),
                group: group.name.clone(),
                source: Box::new(source),
            })
    }
}

/// Plans every case and seed of `suite` and validates each run's scenario (on `pool`: the
/// validation builds each controller).
///
/// # Errors
/// [`BenchError::Group`] with the loader's message and the case's assignments for the first
/// run (in order) that does not load.
pub fn prepare(suite: &Suite, pool: &rayon::ThreadPool) -> Result<Plan, BenchError> {
    let mut cases = Vec::new();
    let mut scenarios = Vec::new();
    let mut runs = Vec::new();
    for (gi, group) in suite.groups.iter().enumerate() {
        let group_error = |source: SweepError| BenchError::Group {
            suite: suite.path.clone(),
            group: group.name.clone(),
            source: Box::new(if group.inline {
                without_line(source)
            } else {
                source
            }),
        };
        let first_seed = sweep::base_seed(group.base.document()).map_err(group_error)?;
        let seeds = sweep::noise_seeds(first_seed, group.seeds);
        let levels: Vec<Vec<Assignments>> = group
            .axes
            .iter()
            .map(|a| a.levels.iter().map(|l| l.assignments.clone()).collect())
            .collect();
        let labels: Vec<Vec<Vec<String>>> = group
            .axes
            .iter()
            .map(|a| a.levels.iter().map(|l| vec![l.label.clone()]).collect())
            .collect();
        let combinations = sweep::product(&levels);
        let label_combinations = sweep::product(&labels);
        let mut variants = Vec::with_capacity(combinations.len() * seeds.len());
        for (index, (combination, labels)) in
            combinations.iter().zip(&label_combinations).enumerate()
        {
            let mut assignments = group.set.clone();
            assignments.extend(combination.iter().cloned());
            let start = scenarios.len() + variants.len();
            for seed in &seeds {
                let mut a = assignments.clone();
                a.push(("seed".into(), seed.clone()));
                variants.push(Variant {
                    index: variants.len(),
                    assignments: a,
                });
            }
            cases.push(Case {
                group: gi,
                index,
                labels: labels.clone(),
                assignments,
                runs: start..scenarios.len() + variants.len(),
            });
        }
        let validated = pool
            .install(|| group.base.variants(&variants))
            .map_err(group_error)?;
        scenarios.extend(validated);
        runs.extend(variants.into_iter().map(|v| (gi, v)));
    }
    Ok(Plan {
        cases,
        scenarios,
        variants: runs,
    })
}

/// The error of an inline scenario without its line, which would count lines of the scenario
/// as the suite re-wrote it, not of the suite file.
pub(crate) fn without_line(error: SweepError) -> SweepError {
    match error {
        SweepError::Scenario { context, source } => SweepError::Scenario {
            context,
            source: ScenarioError {
                line: None,
                ..source
            },
        },
        other => other,
    }
}

/// Runs every run of `plan` on `pool` (`on_done` after each, from the worker threads) and
/// scores them against their group's limits.
///
/// # Errors
/// [`BenchError::Run`] for the first run (in order) that fails to run.
pub fn run(
    suite: &Suite,
    plan: &Plan,
    pool: &rayon::ThreadPool,
    on_done: &(dyn Fn() + Sync),
) -> Result<Report, BenchError> {
    let outcomes = sweep::run_all(&plan.scenarios, pool, on_done).map_err(BenchError::Run)?;
    let metrics = outcomes
        .iter()
        .map(|o| serde_json::to_value(&o.metrics).unwrap_or(serde_json::Value::Null))
        .collect();
    score_metrics(suite, plan, metrics)
}

/// The metrics of one run of a suite, run elsewhere: `text` is its
/// [`Plan::run_text`], and the result is what [`score_metrics`] takes for it (the run's
/// `metrics.json` object).
///
/// # Errors
/// [`BenchError::RunText`] if `text` is not a valid scenario (`label` names it in place of
/// a file), and [`BenchError::Run`] if it fails to run.
pub fn run_metrics(text: &str, label: &str) -> Result<serde_json::Value, BenchError> {
    let path = Path::new(label);
    let scenario = drift_io::scenario::ScenarioFile::parse(text, path)
        .and_then(|file| file.validate(text, path))
        .map_err(BenchError::RunText)?;
    let metrics = sweep::run_one(&scenario)
        .map_err(|source| BenchError::Run(SweepError::Run { index: 0, source }))?;
    Ok(serde_json::to_value(&metrics).unwrap_or(serde_json::Value::Null))
}

/// Scores `metrics`, one `metrics.json` object per run of `plan` in run order (from [`run`],
/// or from [`run_metrics`] of each [`Plan::run_text`] wherever they ran), against their
/// group's limits.
///
/// # Errors
/// [`BenchError::Metrics`] if there are not as many as the plan's runs, or one is not an
/// object.
pub fn score_metrics(
    suite: &Suite,
    plan: &Plan,
    metrics: Vec<serde_json::Value>,
) -> Result<Report, BenchError> {
    if metrics.len() != plan.scenarios.len() {
        return Err(BenchError::Metrics {
            runs: plan.scenarios.len(),
            message: format!("{} metrics", metrics.len()),
        });
    }
    if let Some(i) = metrics.iter().position(|m| !m.is_object()) {
        return Err(BenchError::Metrics {
            runs: plan.scenarios.len(),
            message: format!("run {i}'s metrics not an object"),
        });
    }
    let mut groups: Vec<GroupReport> = suite
        .groups
        .iter()
        .map(|g| GroupReport {
            name: g.name.clone(),
            description: g.description.clone(),
            scenario: g.scenario.clone(),
            duration: None,
            seeds: g.seeds,
            axes: g.axes.iter().map(|a| a.name.clone()).collect(),
            limits: g.limits.clone(),
            cases: Vec::new(),
        })
        .collect();
    for case in &plan.cases {
        let Some(group) = groups.get_mut(case.group) else {
            continue;
        };
        let runs: Vec<RunReport> = case
            .runs
            .clone()
            .filter_map(|i| Some((plan.scenarios.get(i)?, metrics.get(i)?)))
            .map(|(scenario, metrics)| RunReport {
                seed: scenario.seed,
                scores: group.limits.iter().map(|l| l.score(metrics)).collect(),
                metrics: metrics.clone(),
            })
            .collect();
        let worst = group
            .limits
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let scores: Vec<Score> = runs
                    .iter()
                    .filter_map(|r| r.scores.get(i).cloned())
                    .collect();
                l.worst(&scores)
            })
            .collect();
        if group.duration.is_none() {
            group.duration = plan.scenarios.get(case.runs.start).map(|s| s.duration());
        }
        group.cases.push(CaseReport {
            index: case.index,
            labels: case.labels.clone(),
            assignments: case.assignments.clone(),
            worst,
            runs,
        });
    }
    Ok(Report {
        suite: suite.name.clone(),
        file: suite.path.clone(),
        description: suite.description.clone(),
        groups,
    })
}

/// A scored suite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The suite's name.
    pub suite: String,
    /// The suite file.
    pub file: PathBuf,
    /// What it measures.
    pub description: String,
    /// The groups, in the suite's order.
    pub groups: Vec<GroupReport>,
}

/// A scored group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupReport {
    /// Its name.
    pub name: String,
    /// What it measures.
    pub description: String,
    /// The base scenario as the suite names it.
    pub scenario: String,
    /// Simulated time of its first run \[s\].
    pub duration: Option<f64>,
    /// Noise seeds per case.
    pub seeds: usize,
    /// The axes' names.
    pub axes: Vec<String>,
    /// The limits.
    pub limits: Vec<Limit>,
    /// The cases.
    pub cases: Vec<CaseReport>,
}

/// A scored case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseReport {
    /// Its index in the group.
    pub index: usize,
    /// One label per axis.
    pub labels: Vec<String>,
    /// What it assigns.
    pub assignments: Assignments,
    /// The worst score of each limit over the seeds.
    pub worst: Vec<Score>,
    /// One run per seed.
    pub runs: Vec<RunReport>,
}

/// A scored run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// Its noise seed.
    pub seed: u64,
    /// One score per limit.
    pub scores: Vec<Score>,
    /// Its metrics (as in `metrics.json`).
    pub metrics: serde_json::Value,
}

impl RunReport {
    /// Whether every limit passed.
    #[must_use]
    pub fn passed(&self) -> bool {
        self.scores.iter().all(Score::passed)
    }
}

impl CaseReport {
    /// Runs that passed.
    #[must_use]
    pub fn passed_runs(&self) -> usize {
        self.runs.iter().filter(|r| r.passed()).count()
    }

    /// Whether every run passed.
    #[must_use]
    pub fn passed(&self) -> bool {
        self.runs.iter().all(RunReport::passed)
    }

    /// The labels, comma-separated.
    #[must_use]
    pub fn label(&self) -> String {
        self.labels.join(", ")
    }
}

impl Report {
    /// Whether every run of every case passed.
    #[must_use]
    pub fn passed(&self) -> bool {
        self.cases().all(|(_, c)| c.passed())
    }

    /// Every case with its group.
    pub fn cases(&self) -> impl Iterator<Item = (&GroupReport, &CaseReport)> {
        self.groups
            .iter()
            .flat_map(|g| g.cases.iter().map(move |c| (g, c)))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests")]

    use super::*;

    /// A suite of two short groups on inline and file scenarios; `limits` goes into the
    /// second group.
    fn write_suite(dir: &Path, limits: &str) -> PathBuf {
        std::fs::write(
            dir.join("base.toml"),
            "seed = 3\nduration = 2.0\n[vehicle]\npreset = \"fullsize\"\n\
             [initial]\nx = -1.0\ny = -11.0\nvx = 1.0\n[ground]\ntire = { kind = \"snow\" }\n\
             [task]\nradius = 10.0\ncenter = { kind = \"fixed\", x = 0.0, y = 0.0 }\n",
        )
        .unwrap();
        let suite = format!(
            r#"
name = "tiny"
seeds = 2
limits = [{{ metric = "sideslip_abs_max", max = 2.0, name = "spin" }}]

[[group]]
name = "file"
scenario = "base.toml"
set = {{ initial.vx = 2.0 }}
axes = [
  {{ key = "task.radius", values = [9.0, 11.0] }},
  {{ name = "start", variants = [{{ label = "fast", set = {{ initial = {{ vx = 3.0 }} }} }},
                                 {{ label = "slow", set = {{ "initial.vx" = 1.0 }} }}] }},
]

[[group]]
name = "inline"
seeds = 1
limits = [{limits}]
[group.scenario]
duration = 1.5
vehicle = {{ preset = "rc10" }}
initial = {{ x = -0.1, y = -1.1, vx = 0.3 }}
ground = {{ tire = {{ kind = "rc_floor" }} }}
task = {{ radius = 1.0, center = {{ kind = "fixed", x = 0.0, y = 0.0 }} }}
"#
        );
        let path = dir.join("suite.toml");
        std::fs::write(&path, suite).unwrap();
        path
    }

    #[test]
    fn cases_are_the_product_of_the_axes_times_the_seeds() {
        let dir = tempfile::tempdir().unwrap();
        let suite = load(&write_suite(dir.path(), ""), &[]).unwrap();
        assert_eq!(suite.name, "tiny");
        assert_eq!(suite.groups[0].limits[0].name, "spin");
        assert_eq!(suite.groups[1].limits.len(), 1);
        let plan = prepare(&suite, &sweep::pool(Some(1)).unwrap()).unwrap();
        assert_eq!(plan.cases.len(), 5);
        assert_eq!(plan.scenarios.len(), 4 * 2 + 1);
        let c = &plan.cases[1];
        assert_eq!(c.labels, ["9.0", "slow"]);
        assert_eq!(c.runs, 2..4);
        // The group's `set` comes first, the axes' values after it.
        assert_eq!(plan.scenarios[2].initial().vx, 1.0);
        assert_eq!(plan.scenarios[0].initial().vx, 3.0);
        assert_eq!(plan.scenarios[2].reference().nominal_curvature(), 1.0 / 9.0);
        // Seeds from the scenario's own on.
        assert_eq!((plan.scenarios[2].seed, plan.scenarios[3].seed), (3, 4));
        assert_eq!(plan.scenarios[8].seed, 0);
        assert_eq!(plan.scenarios[8].duration(), 1.5);
        assert_eq!(plan.cases[4].labels, Vec::<String>::new());
    }

    #[test]
    fn a_reduced_suite_keeps_the_groups_with_fewer_seeds_and_values() {
        let dir = tempfile::tempdir().unwrap();
        write_suite(dir.path(), "");
        let path = dir.path().join("ci.toml");
        let write = |text: &str| std::fs::write(&path, text).unwrap();
        write(
            "reduces = \"suite.toml\"\nseeds = 1\n[keep]\nfile = { \"task.radius\" = [\"11.0\"] }\n",
        );
        let suite = load(&path, &[]).unwrap();
        assert_eq!(
            (suite.name.as_str(), suite.path.as_path()),
            ("ci", path.as_path())
        );
        assert_eq!(suite.groups.len(), 2);
        assert_eq!(suite.groups[0].seeds, 1);
        assert_eq!(suite.groups[0].axes[0].levels.len(), 1);
        assert_eq!(suite.groups[0].axes[0].levels[0].label, "11.0");
        assert_eq!(suite.groups[0].axes[1].levels.len(), 2);
        // `keep` of a group left out by `only` is not an error.
        let only = load(&path, &["inline".into()]).unwrap();
        assert_eq!((only.groups.len(), only.other_groups.len()), (1, 1));
        assert_eq!(
            suite.groups[0].limits,
            load(&dir.path().join("suite.toml"), &[]).unwrap().groups[0].limits
        );
        for (text, needle) in [
            (
                "reduces = \"suite.toml\"\n[keep]\nnope = {}\n",
                "no group `nope`",
            ),
            (
                "reduces = \"suite.toml\"\n[keep]\nfile = { R = [\"1\"] }\n",
                "no axis \"R\"",
            ),
            (
                "reduces = \"suite.toml\"\n[keep]\nfile = { start = [\"medium\"] }\n",
                "labelled \"medium\"",
            ),
            ("reduces = \"ci.toml\"\n", "cannot reduce a third"),
            ("[keep]\nfile = {}\n", "`keep` needs `reduces`"),
            (
                "reduces = \"suite.toml\"\nlimits = [{ metric = \"rows\", min = 1.0 }]\n",
                "of its own",
            ),
        ] {
            write(text);
            let err = load(&path, &[]).unwrap_err();
            assert!(
                err.is_invalid_input() && err.to_string().contains(needle),
                "{text}: {err}"
            );
            assert!(err.to_string().contains("ci.toml"), "{err}");
        }
    }

    #[test]
    fn a_report_is_the_same_bits_on_one_thread_and_two() {
        let dir = tempfile::tempdir().unwrap();
        let suite = load(
            &write_suite(dir.path(), r#"{ metric = "radius_error.max", max = 1e-9 }"#),
            &[],
        )
        .unwrap();
        let report = |threads| {
            let pool = sweep::pool(Some(threads)).unwrap();
            let plan = prepare(&suite, &pool).unwrap();
            run(&suite, &plan, &pool, &|| {}).unwrap()
        };
        let (one, two) = (report(1), report(2));
        assert_eq!(one, two);
        let out = |r: &Report, name: &str| {
            let d = dir.path().join(name);
            report::write_all(r, &d).unwrap();
            ["cases.csv", "runs.csv", "summary.json", "overview.svg"]
                .map(|f| std::fs::read_to_string(d.join(f)).unwrap())
        };
        assert_eq!(out(&one, "a"), out(&two, "b"));
        // The inline group's impossible bound fails; the other group passes.
        assert!(!one.passed());
        assert!(one.groups[0].cases.iter().all(CaseReport::passed));
        assert!(!one.groups[1].cases[0].passed());
    }

    #[test]
    fn runs_as_text_run_elsewhere_score_the_same_report() {
        let dir = tempfile::tempdir().unwrap();
        let suite = load(&write_suite(dir.path(), ""), &[]).unwrap();
        let pool = sweep::pool(Some(1)).unwrap();
        let plan = prepare(&suite, &pool).unwrap();
        let here = run(&suite, &plan, &pool, &|| {}).unwrap();
        // Each run's text read where no suite or base file is (the base's folder is gone).
        let texts: Vec<String> = (0..plan.scenarios().len())
            .map(|i| plan.run_text(&suite, i).unwrap())
            .collect();
        drop(dir);
        let metrics: Vec<_> = texts
            .iter()
            .map(|t| run_metrics(t, "run").unwrap())
            .collect();
        let elsewhere = score_metrics(&suite, &plan, metrics.clone()).unwrap();
        assert_eq!(here, elsewhere);
        // A run's text is its own scenario: seed and assignments included.
        assert!(texts[3].contains("seed = 4"), "{}", texts[3]);
        let missing = score_metrics(&suite, &plan, metrics[1..].to_vec()).unwrap_err();
        assert!(
            missing.to_string().contains("9 runs got 8 metrics"),
            "{missing}"
        );
        let mut wrong = metrics;
        wrong[2] = serde_json::Value::Null;
        let wrong = score_metrics(&suite, &plan, wrong).unwrap_err();
        assert!(wrong.to_string().contains("run 2's metrics"), "{wrong}");
        let bad = run_metrics("duration = -1.0", "job 7").unwrap_err();
        assert!(
            bad.is_invalid_input() && bad.to_string().contains("job 7"),
            "{bad}"
        );
    }

    #[test]
    fn bad_suites_fail_naming_the_file_line_and_key() {
        let dir = tempfile::tempdir().unwrap();
        let path = write_suite(dir.path(), "");
        let text = std::fs::read_to_string(&path).unwrap();
        let broken = |from: &str, to: &str| {
            assert!(text.contains(from), "{from}");
            std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
            let err = load(&path, &[])
                .and_then(|s| prepare(&s, &sweep::pool(Some(1)).unwrap()).map(|_| s));
            err.unwrap_err()
        };
        // An unknown key of the suite: its line.
        let err = broken("seeds = 2", "seeds = 2\nseedz = 3");
        assert!(err.is_invalid_input());
        let msg = err.to_string();
        assert!(
            msg.contains("suite.toml:4") && msg.contains("seedz"),
            "{msg}"
        );
        // A bad metric path, named with the suite's key.
        let msg = broken("sideslip_abs_max\"", "sideslip_abs_max[\"").to_string();
        assert!(
            msg.contains("suite.toml:") && msg.contains("`sideslip_abs_max[`"),
            "{msg}"
        );
        let msg = broken("max = 2.0", "min = 3.0, max = 2.0").to_string();
        assert!(msg.contains("min <= max"), "{msg}");
        // A misspelt scenario key in an axis: the loader's message, with the case and group.
        let err = broken("task.radius", "task.radiuss");
        assert!(err.is_invalid_input());
        let msg = err.to_string();
        assert!(
            msg.contains("group `file`") && msg.contains("radiuss") && msg.contains("base.toml"),
            "{msg}"
        );
        // A bad value in an inline scenario: the suite file, the group, no line.
        let msg = broken("duration = 1.5", "duration = -1.5").to_string();
        assert!(
            msg.contains("group `inline`")
                && msg.contains("inline scenario")
                && msg.contains("`duration` = -1.5"),
            "{msg}"
        );
        // No line: it would count the lines of the scenario as re-written, not the suite's.
        assert!(msg.contains("inline scenario): `duration`"), "{msg}");
        let msg = broken("scenario = \"base.toml\"", "scenario = \"nope.toml\"").to_string();
        assert!(msg.contains("nope.toml"), "{msg}");
        let msg = broken("name = \"inline\"", "name = \"file\"").to_string();
        assert!(msg.contains("unique"), "{msg}");
        let msg = broken(
            "{ key = \"task.radius\", values = [9.0, 11.0] }",
            "{ key = \"task.radius\" }",
        )
        .to_string();
        assert!(
            msg.contains("group `file`: axis 1") && msg.contains("suite.toml:7"),
            "{msg}"
        );
        // No group of that name; a group left out is not loaded, so it may be broken.
        let path = write_suite(dir.path(), "");
        let err = load(&path, &["nope".into()]).unwrap_err();
        assert!(
            err.is_invalid_input() && err.to_string().contains("file, inline"),
            "{err}"
        );
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, text.replacen("base.toml", "nope.toml", 1)).unwrap();
        let suite = load(&path, &["inline".into()]).unwrap();
        assert_eq!(suite.other_groups, ["file"]);
        assert_eq!(suite.groups.len(), 1);
    }
}
