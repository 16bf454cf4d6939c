//! Sweeps: many variations of one scenario, run in parallel and summarised.
//!
//! A variation assigns values to dotted keys of the scenario's TOML document (`initial.vx`,
//! `task.radius`, `controller.overrides.curvature.pid.kp`, `seed`, `ground.changes.0.at`…):
//! the parsed document is edited *before* validation, so any key of the schema can be varied
//! and a misspelt key fails exactly as it would in the file. Variants come from
//!
//! - a grid: the Cartesian product of `key = v1, v2, …` axes ([`GridAxis`]),
//! - random draws: N seeded uniform draws of `key = lo..hi` ranges ([`RandomRange`]),
//! - noise seeds: the scenario with N consecutive noise seeds from its own,
//!
//! and the three combine as a product (grid × draws × seeds). [`Base::variants`] validates the
//! variants up front, so that a bad key fails before anything runs; [`run_all`] runs the validated
//! variants on a rayon pool; results are kept in variant order, so the same sweep gives the
//! same [`Summary`] whatever the thread count. [`summarise`] reduces each run's
//! [`Metrics`] to one CSV row and computes success rates and percentiles.
//!
//! ```
//! use drift_sim::sweep::{self, GridAxis, SweepSpec};
//! let spec = SweepSpec {
//!     grid: vec![GridAxis::parse("initial.vx=1,2")?, GridAxis::parse("seed=1,2,3")?],
//!     ..SweepSpec::default()
//! };
//! let document = toml::Value::Table(toml::from_str("seed = 3\n[initial]\nvx = 1.0\n")?);
//! let variants = sweep::plan(&spec, &document)?;
//! assert_eq!(variants.len(), 6);
//! assert_eq!(variants[1].assignments[1].1, toml::Value::Integer(2));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::{Rng as _, SeedableRng as _};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::metrics::{self, Metrics};
use crate::runner;
use drift_io::scenario::{Scenario, ScenarioError, ScenarioFile};

/// Default largest radius error from the last from-time for a successful variant [-] (1 %).
pub const DEFAULT_SUCCESS_RADIUS_ERROR: f64 = 0.01;

/// What can go wrong in a sweep.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A malformed `--grid`, `--vary` or other sweep argument.
    #[error("{0}")]
    Argument(String),
    /// The base scenario, or a variant of it, does not load.
    #[error("{context}{source}")]
    Scenario {
        /// Which variant, if not the base file.
        context: String,
        /// The loader's error: file, line, key and value.
        source: ScenarioError,
    },
    /// Running a variant failed.
    #[error("variant {index}: {source}")]
    Run {
        /// The variant.
        index: usize,
        /// The runner's error.
        source: crate::Error,
    },
    /// Building the thread pool failed.
    #[error("building the thread pool: {0}")]
    Pool(String),
    /// Writing the summary failed.
    #[error(transparent)]
    Output(#[from] crate::Error),
}

impl SweepError {
    /// Whether the error is the user's input (bad arguments or scenario), not a failure.
    #[must_use]
    pub fn is_invalid_input(&self) -> bool {
        matches!(self, Self::Argument(_) | Self::Scenario { .. })
    }
}

/// A result of this module.
pub type Result<T, E = SweepError> = std::result::Result<T, E>;

/// One grid axis: a key and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct GridAxis {
    /// Dotted key into the scenario document.
    pub key: String,
    /// The values, in order.
    pub values: Vec<toml::Value>,
}

impl GridAxis {
    /// Parses `key=v1,v2,…`; each value is a TOML scalar (`1`, `0.5`, `true`, `"ice"`), and a
    /// bare word that is not one is taken as a string (`direction=clockwise`).
    ///
    /// # Errors
    /// [`SweepError::Argument`] without `=`, with an empty key or without values.
    pub fn parse(arg: &str) -> Result<Self> {
        let (key, values) = split_key(arg, "--grid", "key=v1,v2,...")?;
        let values: Vec<toml::Value> = values
            .split(',')
            .map(str::trim)
            .filter(|v| !v.is_empty())
            .map(parse_value)
            .collect();
        if values.is_empty() {
            return Err(SweepError::Argument(format!(
                "--grid {arg}: no values after `=`"
            )));
        }
        Ok(Self { key, values })
    }
}

/// One randomly drawn key: uniform on [lo, hi].
#[derive(Debug, Clone, PartialEq)]
pub struct RandomRange {
    /// Dotted key into the scenario document.
    pub key: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound (≥ `lo`).
    pub hi: f64,
    /// Whether both bounds were written as integers: the draws are then integers where the
    /// key holds an integer (see [`plan`]).
    pub integer: bool,
}

impl RandomRange {
    /// Parses `key=lo..hi`. Integer bounds (`seed=0..1000`) give integer draws for integer keys.
    ///
    /// # Errors
    /// [`SweepError::Argument`] for a malformed range or `lo > hi`.
    pub fn parse(arg: &str) -> Result<Self> {
        let (key, range) = split_key(arg, "--vary", "key=lo..hi")?;
        let bad = |why: &str| SweepError::Argument(format!("--vary {arg}: {why}"));
        let (lo, hi) = range
            .split_once("..")
            .ok_or_else(|| bad("expected `key=lo..hi`"))?;
        let (lo, hi) = (lo.trim(), hi.trim());
        let integer = lo.parse::<i64>().is_ok() && hi.parse::<i64>().is_ok();
        let number = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("`{s}` is not a finite number")))
        };
        let (lo, hi) = (number(lo)?, number(hi)?);
        if lo > hi {
            return Err(bad("lo must be <= hi"));
        }
        Ok(Self {
            key,
            lo,
            hi,
            integer,
        })
    }

    fn draw(&self, integer: bool, rng: &mut Pcg64Mcg) -> toml::Value {
        if integer {
            #[expect(clippy::cast_possible_truncation, reason = "parsed from i64 literals")]
            let (lo, hi) = (self.lo as i64, self.hi as i64);
            toml::Value::Integer(rng.random_range(lo..=hi))
        } else if self.lo == self.hi {
            toml::Value::Float(self.lo)
        } else {
            toml::Value::Float(rng.random_range(self.lo..=self.hi))
        }
    }
}

fn split_key(arg: &str, flag: &str, form: &str) -> Result<(String, String)> {
    let (key, rest) = arg
        .split_once('=')
        .ok_or_else(|| SweepError::Argument(format!("{flag} {arg}: expected `{form}`")))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(SweepError::Argument(format!(
            "{flag} {arg}: `{key}` is not a dotted key"
        )));
    }
    Ok((key.to_owned(), rest.to_owned()))
}

/// A TOML scalar, or the text as a string.
fn parse_value(text: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_owned()))
}

/// Which variants a sweep runs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SweepSpec {
    /// Grid axes; their Cartesian product (the first axis varies slowest).
    pub grid: Vec<GridAxis>,
    /// Number of random draws (0: none).
    pub random: usize,
    /// The ranges of the random draws; needed when `random` > 0.
    pub vary: Vec<RandomRange>,
    /// Seed of the random draws' generator.
    pub draw_seed: u64,
    /// Run every variant with this many noise seeds, from the scenario's seed on.
    pub seeds: Option<usize>,
}

/// One variant: its index and the values it assigns, in key order.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Position in the sweep, from 0.
    pub index: usize,
    /// (dotted key, value) pairs, applied in order.
    pub assignments: Assignments,
}

impl Variant {
    /// `key = value, …` for messages.
    #[must_use]
    pub fn describe(&self) -> String {
        let parts: Vec<String> = self
            .assignments
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        parts.join(", ")
    }
}

/// The variants of `spec`, indexed in order: grid (first axis slowest) × draws × seeds.
///
/// `document` is the scenario's TOML document: its `seed` (default 0) is the first of the
/// noise seeds, and a random range draws integers only where the document holds an integer
/// (or for an absent `seed`) and both bounds are written as integers; elsewhere it draws floats.
///
/// # Errors
/// [`SweepError::Argument`] if `random` > 0 without ranges (or ranges without `random`), or a
/// zero count.
pub fn plan(spec: &SweepSpec, document: &toml::Value) -> Result<Vec<Variant>> {
    let base_seed = base_seed(document)?;
    let integer: Vec<bool> = spec
        .vary
        .iter()
        .map(|r| {
            r.integer
                && match get_key(document, &r.key) {
                    Some(v) => v.is_integer(),
                    None => r.key == "seed",
                }
        })
        .collect();
    if spec.random > 0 && spec.vary.is_empty() {
        return Err(SweepError::Argument(
            "--random needs at least one --vary key=lo..hi".into(),
        ));
    }
    if spec.random == 0 && !spec.vary.is_empty() {
        return Err(SweepError::Argument(
            "--vary needs --random N (the number of draws)".into(),
        ));
    }
    if spec.seeds == Some(0) {
        return Err(SweepError::Argument("--seeds must be >= 1".into()));
    }
    let levels: Vec<Vec<Assignments>> = spec
        .grid
        .iter()
        .map(|axis| {
            axis.values
                .iter()
                .map(|v| vec![(axis.key.clone(), v.clone())])
                .collect()
        })
        .collect();
    let grid = product(&levels);
    let mut rng = Pcg64Mcg::seed_from_u64(spec.draw_seed);
    let draws: Vec<Vec<(String, toml::Value)>> = if spec.random == 0 {
        vec![Vec::new()]
    } else {
        (0..spec.random)
            .map(|_| {
                spec.vary
                    .iter()
                    .zip(&integer)
                    .map(|(r, &int)| (r.key.clone(), r.draw(int, &mut rng)))
                    .collect()
            })
            .collect()
    };
    let seeds: Vec<Option<toml::Value>> = match spec.seeds {
        None => vec![None],
        Some(n) => noise_seeds(base_seed, n).into_iter().map(Some).collect(),
    };
    let mut variants = Vec::with_capacity(grid.len() * draws.len() * seeds.len());
    for g in &grid {
        for d in &draws {
            for s in &seeds {
                let mut assignments = g.clone();
                assignments.extend(d.iter().cloned());
                if let Some(seed) = s {
                    assignments.push(("seed".into(), seed.clone()));
                }
                variants.push(Variant {
                    index: variants.len(),
                    assignments,
                });
            }
        }
    }
    Ok(variants)
}

/// (dotted key, value) pairs, applied in order.
pub type Assignments = Vec<(String, toml::Value)>;

/// The Cartesian product of `axes`, each a list of levels (such as the assignments one value
/// of the axis makes), each combination the concatenation of one level per axis, in order: the
/// first axis varies slowest. No axes give one empty combination.
#[must_use]
pub fn product<T: Clone>(axes: &[Vec<Vec<T>>]) -> Vec<Vec<T>> {
    let mut combinations: Vec<Vec<T>> = vec![Vec::new()];
    for levels in axes {
        combinations = combinations
            .iter()
            .flat_map(|prefix| {
                levels.iter().map(move |level| {
                    let mut a = prefix.clone();
                    a.extend(level.iter().cloned());
                    a
                })
            })
            .collect();
    }
    combinations
}

/// The scenario document's noise seed (`seed`, default 0).
///
/// # Errors
/// [`SweepError::Argument`] if `seed` is not a non-negative integer.
pub fn base_seed(document: &toml::Value) -> Result<u64> {
    match get_key(document, "seed") {
        Some(v) => v
            .as_integer()
            .and_then(|s| u64::try_from(s).ok())
            .ok_or_else(|| {
                SweepError::Argument(format!("the scenario's `seed` = {v} is not a u64"))
            }),
        None => Ok(0),
    }
}

/// `n` consecutive noise seeds from `first` on, as the values of the `seed` key.
#[must_use]
pub fn noise_seeds(first: u64, n: usize) -> Vec<toml::Value> {
    (0..n as u64)
        .map(|i| toml::Value::Integer(i64::try_from(first.wrapping_add(i)).unwrap_or(i64::MAX)))
        .collect()
}

/// The varied keys, in order of first appearance.
#[must_use]
pub fn varied_keys(variants: &[Variant]) -> Vec<String> {
    let mut keys: Vec<String> = Vec::new();
    for (k, _) in variants.iter().flat_map(|v| &v.assignments) {
        if !keys.contains(k) {
            keys.push(k.clone());
        }
    }
    keys
}

/// Sets the dotted `key` of `doc` to `value`, creating missing tables. A numeric part indexes
/// an array (`ground.changes.0.at`).
///
/// # Errors
/// [`SweepError::Argument`] when a part of the path is a value, not a table, or an index is out
/// of range.
pub fn set_key(doc: &mut toml::Value, key: &str, value: toml::Value) -> Result<()> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = doc;
    for (depth, part) in parts.iter().enumerate() {
        let here = parts[..=depth].join(".");
        let last = depth + 1 == parts.len();
        node = match node {
            toml::Value::Table(table) => {
                if last {
                    table.insert((*part).to_owned(), value);
                    return Ok(());
                }
                table
                    .entry((*part).to_owned())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(items) => {
                let len = items.len();
                let slot = part
                    .parse::<usize>()
                    .ok()
                    .and_then(|i| items.get_mut(i))
                    .ok_or_else(|| {
                        SweepError::Argument(format!(
                            "key `{key}`: `{here}` is not an index of the {len}-element array"
                        ))
                    })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            other => {
                let parent = parts[..depth].join(".");
                return Err(SweepError::Argument(format!(
                    "key `{key}`: `{parent}` is the value {other}, not a table"
                )));
            }
        };
    }
    Ok(())
}

/// The scenario a sweep varies: its file, parsed document and validated form.
///
/// The fields are private: the scenario is the document's, validated, and the variants are
/// the document's with their assignments; neither can be changed without the other.
#[derive(Debug, Clone)]
pub struct Base {
    /// The file.
    path: PathBuf,
    /// The file's text, for the line numbers of errors.
    text: String,
    /// The parsed document, before any variation (but with the duration override).
    document: toml::Value,
    /// The scenario as written (with the duration override).
    scenario: Scenario,
}

impl Base {
    /// The file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The parsed document, before any variation (but with the duration override).
    #[must_use]
    pub fn document(&self) -> &toml::Value {
        &self.document
    }

    /// The scenario as written (with the duration override).
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Loads and validates the scenario at `path`, with `duration` \[s\] (if given) replacing
    /// its own.
    ///
    /// # Errors
    /// [`SweepError::Scenario`] with the loader's message (file, line, key, value).
    pub fn load(path: &Path, duration: Option<f64>) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| SweepError::Scenario {
            context: String::new(),
            source: ScenarioError {
                path: path.to_owned(),
                line: None,
                message: e.to_string(),
            },
        })?;
        Self::parse(text, path, duration)
    }

    /// Parses and validates scenario `text`, as [`load`](Self::load) does the file's; `path`
    /// names it in errors.
    ///
    /// # Errors
    /// [`SweepError::Scenario`] with the loader's message (file, line, key, value).
    pub fn parse(text: String, path: &Path, duration: Option<f64>) -> Result<Self> {
        let base_error = |source| SweepError::Scenario {
            context: String::new(),
            source,
        };
        // The file as written first, so that its own errors carry their lines.
        let file = ScenarioFile::parse(&text, path).map_err(base_error)?;
        let table: toml::Table = toml::from_str(&text).map_err(|e| {
            base_error(ScenarioError {
                path: path.to_owned(),
                line: None,
                message: e.message().trim().to_owned(),
            })
        })?;
        let mut document = toml::Value::Table(table);
        let scenario = match duration {
            None => file.validate(&text, path).map_err(base_error)?,
            Some(d) => {
                set_key(&mut document, "duration", toml::Value::Float(d))?;
                from_document(document.clone(), &text, path, "")?
            }
        };
        Ok(Self {
            path: path.to_owned(),
            text,
            document,
            scenario,
        })
    }

    /// Applies each variant to the document and validates the result, in order.
    ///
    /// # Errors
    /// [`SweepError::Scenario`] with the loader's message, prefixed by the variant, if one does
    /// not load; [`SweepError::Argument`] for a key that cannot be set.
    ///
    /// Validation builds each variant's controller (and its feedforward table), so it runs in
    /// parallel on the current rayon pool; the first failing variant in order is reported.
    pub fn variants(&self, variants: &[Variant]) -> Result<Vec<Scenario>> {
        let results: Vec<Result<Scenario>> = variants
            .par_iter()
            .map(|v| {
                let doc = self.variant_document(v)?;
                let context = format!("variant {} ({}): ", v.index, v.describe());
                from_document(doc, &self.text, &self.path, &context)
            })
            .collect();
        results.into_iter().collect()
    }

    /// The TOML text of `variant`: the document with its assignments, a scenario of its own
    /// that loads (as a file or as text, anywhere) into the scenario
    /// [`variants`](Self::variants) validates.
    ///
    /// # Errors
    /// [`SweepError::Argument`] for a key that cannot be set or a value TOML cannot write.
    pub fn variant_text(&self, variant: &Variant) -> Result<String> {
        let doc = self.variant_document(variant)?;
        toml::to_string(&doc)
            .map_err(|e| SweepError::Argument(format!("variant {}: {e}", variant.index)))
    }

    /// The document with `variant`'s assignments.
    fn variant_document(&self, variant: &Variant) -> Result<toml::Value> {
        let mut doc = self.document.clone();
        for (key, x) in &variant.assignments {
            set_key(&mut doc, key, x.clone()).map_err(|e| match e {
                SweepError::Argument(m) => {
                    SweepError::Argument(format!("variant {}: {m}", variant.index))
                }
                other => other,
            })?;
        }
        Ok(doc)
    }
}

/// The value at the dotted `key` of `doc`, if there is one.
fn get_key<'a>(doc: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(doc, |node, part| match node {
        toml::Value::Table(t) => t.get(part),
        toml::Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i)),
        _ => None,
    })
}

/// Deserialises and validates an edited scenario document; `text` (the original file) is only
/// used to find the line of a key in errors.
fn from_document(doc: toml::Value, text: &str, path: &Path, context: &str) -> Result<Scenario> {
    let scenario_error = |source| SweepError::Scenario {
        context: context.to_owned(),
        source,
    };
    let file = ScenarioFile::from_document(&doc, text, path).map_err(scenario_error)?;
    file.validate(text, path).map_err(scenario_error)
}

/// One variant's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The variant's index.
    pub index: usize,
    /// The noise seed it ran with.
    pub seed: u64,
    /// Its metrics.
    pub metrics: Metrics,
}

/// A rayon pool of `threads` threads (`None`: one per core).
///
/// # Errors
/// [`SweepError::Pool`] if the pool cannot be built.
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        builder = builder.num_threads(n);
    }
    builder.build().map_err(|e| SweepError::Pool(e.to_string()))
}

/// Runs every scenario on `pool` and computes its metrics; `on_done` is called after each run
/// (from the worker threads). The outcomes are in the order of `scenarios`.
///
/// # Errors
/// [`SweepError::Run`] for the first variant (in order) whose run fails.
pub fn run_all(
    scenarios: &[Scenario],
    pool: &rayon::ThreadPool,
    on_done: &(dyn Fn() + Sync),
) -> Result<Vec<Outcome>> {
    let results: Vec<std::result::Result<Outcome, SweepError>> = pool.install(|| {
        scenarios
            .par_iter()
            .enumerate()
            .map(|(index, s)| {
                let metrics = run_one(s).map_err(|source| SweepError::Run { index, source });
                on_done();
                Ok(Outcome {
                    index,
                    seed: s.seed,
                    metrics: metrics?,
                })
            })
            .collect()
    });
    results.into_iter().collect()
}

/// Runs `scenario` and computes its metrics.
///
/// # Errors
/// The runner's error.
pub fn run_one(scenario: &Scenario) -> std::result::Result<Metrics, crate::Error> {
    let run = runner::run(scenario)?;
    Ok(metrics::compute(&run.rows, scenario.metrics(), &run.events))
}

/// One column of the summary's metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Column {
    /// β settling time \[s\].
    Settling,
    /// Radius error max from a from-time [-].
    FromMax(f64),
    /// Radius error RMS from a from-time [-].
    FromRms(f64),
    /// Radius error RMS over the second half [-].
    SecondHalfRms,
    /// Peak radius error after event k [-].
    EventPeak(usize),
    /// Largest radius error from 15 s after event k [-].
    EventLate(usize),
}

impl Column {
    fn header(self) -> String {
        match self {
            Self::Settling => "beta_settling_time".into(),
            Self::FromMax(t) => format!("radius_error_max_from_{t}"),
            Self::FromRms(t) => format!("radius_error_rms_from_{t}"),
            Self::SecondHalfRms => "radius_error_rms_second_half".into(),
            Self::EventPeak(k) => format!("event{k}_radius_error_peak"),
            Self::EventLate(k) => format!("event{k}_radius_error_late_max"),
        }
    }

    fn value(self, m: &Metrics) -> Option<f64> {
        let from = |t: f64| m.radius_error_from.iter().find(|w| w.from == t);
        match self {
            Self::Settling => m.beta_settling_time,
            Self::FromMax(t) => from(t).and_then(|w| w.stats.max),
            Self::FromRms(t) => from(t).and_then(|w| w.stats.rms),
            Self::SecondHalfRms => m.radius_error_second_half.and_then(|w| w.stats.rms),
            Self::EventPeak(k) => m.events.get(k).and_then(|e| e.radius_error.max),
            Self::EventLate(k) => m.events.get(k).and_then(|e| e.radius_error_late.max),
        }
    }
}

/// Percentiles of one metric over the variants that have it.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricStats {
    /// Column name in the CSV.
    pub name: String,
    /// Variants with a value [-].
    pub count: usize,
    /// Median (nearest rank).
    pub p50: Option<f64>,
    /// 90th percentile (nearest rank).
    pub p90: Option<f64>,
    /// Largest value.
    pub max: Option<f64>,
}

/// A sweep's summary: one CSV row per variant, success counts and percentiles.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The CSV header.
    pub header: Vec<String>,
    /// One row per variant, in variant order; empty cells for missing values.
    pub rows: Vec<Vec<String>>,
    /// Number of variants.
    pub variants: usize,
    /// Variants whose β settled.
    pub settled: usize,
    /// Variants that succeeded: β settled and the radius error from the last from-time within
    /// the threshold.
    pub succeeded: usize,
    /// The success threshold on the radius error [-].
    pub success_radius_error: f64,
    /// The from-time of the success criterion \[s\]; `None` without from-times.
    pub success_from: Option<f64>,
    /// Percentiles of the key metrics.
    pub stats: Vec<MetricStats>,
}

/// Nearest-rank percentile `p` ∈ (0, 100] of sorted `values`.
fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    #[expect(
        clippy::cast_precision_loss,
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "small counts; the rank is in 1..=len"
    )]
    let rank = ((p / 100.0) * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted.get(rank.min(sorted.len()) - 1).copied()
}

/// A float as the CSV writes it: shortest round-trip form, empty for `None`.
pub(crate) fn cell(v: Option<f64>) -> String {
    v.map_or_else(String::new, |v| format!("{v}"))
}

/// Reduces the outcomes (in variant order) to the summary. A variant succeeds when its β settles
/// and its largest radius error from the last of its from-times is at most
/// `success_radius_error` [-].
#[must_use]
pub fn summarise(variants: &[Variant], outcomes: &[Outcome], success_radius_error: f64) -> Summary {
    let keys: Vec<String> = varied_keys(variants)
        .into_iter()
        .filter(|k| k != "seed")
        .collect();
    let mut from_times: Vec<f64> = Vec::new();
    let mut events = 0;
    for o in outcomes {
        for w in &o.metrics.radius_error_from {
            if !from_times.contains(&w.from) {
                from_times.push(w.from);
            }
        }
        events = events.max(o.metrics.events.len());
    }
    let mut columns = vec![Column::Settling];
    for &t in &from_times {
        columns.push(Column::FromMax(t));
        columns.push(Column::FromRms(t));
    }
    columns.push(Column::SecondHalfRms);
    for k in 0..events {
        columns.push(Column::EventPeak(k));
        columns.push(Column::EventLate(k));
    }
    let mut header = vec!["variant".to_owned()];
    header.extend(keys.iter().cloned());
    header.push("seed".into());
    header.push("success".into());
    header.extend(columns.iter().map(|c| c.header()));

    let last_from = |m: &Metrics| m.radius_error_from.last().and_then(|w| w.stats.max);
    let success = |m: &Metrics| {
        m.beta_settling_time.is_some() && last_from(m).is_some_and(|e| e <= success_radius_error)
    };
    let rows = outcomes
        .iter()
        .map(|o| {
            let variant = variants.iter().find(|v| v.index == o.index);
            let mut row = vec![o.index.to_string()];
            for key in &keys {
                let value = variant
                    .and_then(|v| v.assignments.iter().rev().find(|(k, _)| k == key))
                    .map_or_else(String::new, |(_, v)| match v {
                        toml::Value::String(s) => s.clone(),
                        other => other.to_string(),
                    });
                row.push(value);
            }
            row.push(o.seed.to_string());
            row.push(success(&o.metrics).to_string());
            row.extend(columns.iter().map(|c| cell(c.value(&o.metrics))));
            row
        })
        .collect();

    let mut key_columns = vec![Column::Settling];
    if let Some(&t) = from_times.last() {
        key_columns.push(Column::FromMax(t));
    }
    key_columns.push(Column::SecondHalfRms);
    for k in 0..events {
        key_columns.push(Column::EventPeak(k));
        key_columns.push(Column::EventLate(k));
    }
    let stats = key_columns
        .iter()
        .map(|c| {
            let mut values: Vec<f64> = outcomes
                .iter()
                .filter_map(|o| c.value(&o.metrics))
                .filter(|v| v.is_finite())
                .collect();
            values.sort_by(f64::total_cmp);
            MetricStats {
                name: c.header(),
                count: values.len(),
                p50: percentile(&values, 50.0),
                p90: percentile(&values, 90.0),
                max: values.last().copied(),
            }
        })
        .collect();
    Summary {
        header,
        rows,
        variants: outcomes.len(),
        settled: outcomes
            .iter()
            .filter(|o| o.metrics.beta_settling_time.is_some())
            .count(),
        succeeded: outcomes.iter().filter(|o| success(&o.metrics)).count(),
        success_radius_error,
        success_from: outcomes
            .first()
            .and_then(|o| o.metrics.radius_error_from.last())
            .map(|w| w.from),
        stats,
    }
}

/// Writes the summary as CSV to `path`, creating its folder.
///
/// # Errors
/// [`crate::Error::Io`] or [`crate::Error::Csv`] naming the file.
pub fn write_csv(summary: &Summary, path: &Path) -> Result<(), crate::Error> {
    write_rows(&summary.header, &summary.rows, path)
}

/// Writes a CSV file of `header` and `rows` to `path`, creating its folder.
///
/// # Errors
/// [`crate::Error::Io`] or [`crate::Error::Csv`] naming the file.
pub fn write_rows(
    header: &[String],
    rows: &[Vec<String>],
    path: &Path,
) -> Result<(), crate::Error> {
    if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| crate::Error::Io {
            path: dir.to_owned(),
            source,
        })?;
    }
    let csv_error = |source| crate::Error::Csv {
        path: path.to_owned(),
        source,
    };
    let mut w = csv::Writer::from_path(path).map_err(csv_error)?;
    w.write_record(header).map_err(csv_error)?;
    for row in rows {
        w.write_record(row).map_err(csv_error)?;
    }
    w.flush().map_err(|source| crate::Error::Io {
        path: path.to_owned(),
        source,
    })
}

/// The default summary path: `runs/<name>-sweep/summary.csv`.
#[must_use]
pub fn default_summary_path(name: &str) -> PathBuf {
    Path::new("runs")
        .join(format!("{name}-sweep"))
        .join("summary.csv")
}

/// The success rates and a table of percentiles, aligned, with units.
#[must_use]
pub fn format_report(summary: &Summary) -> String {
    let mut out = String::new();
    let pct = |k: usize| {
        if summary.variants == 0 {
            0.0
        } else {
            #[expect(clippy::cast_precision_loss, reason = "small counts")]
            let r = 100.0 * k as f64 / summary.variants as f64;
            r
        }
    };
    let n = summary.variants;
    let _ = writeln!(
        out,
        "β settled      {:>5}/{n}  ({:.1} %)",
        summary.settled,
        pct(summary.settled)
    );
    let from = summary
        .success_from
        .map_or_else(|| "the last from-time".to_owned(), |t| format!("{t} s"));
    let _ = writeln!(
        out,
        "succeeded      {:>5}/{n}  ({:.1} %)   β settled and radius error from {from} ≤ {} %",
        summary.succeeded,
        pct(summary.succeeded),
        summary.success_radius_error * 100.0
    );
    let _ = writeln!(out);
    let width = summary
        .stats
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(0)
        .max(6);
    let _ = writeln!(
        out,
        "{:<width$}  {:>5}  {:>10}  {:>10}  {:>10}",
        "metric", "n", "p50", "p90", "max"
    );
    for s in &summary.stats {
        let (scale, unit) = if s.name == "beta_settling_time" {
            (1.0, "s")
        } else {
            (100.0, "%")
        };
        let f = |v: Option<f64>| {
            v.map_or_else(|| "–".to_owned(), |v| format!("{:.3} {unit}", v * scale))
        };
        let _ = writeln!(
            out,
            "{:<width$}  {:>5}  {:>10}  {:>10}  {:>10}",
            s.name,
            s.count,
            f(s.p50),
            f(s.p90),
            f(s.max)
        );
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests")]

    use super::*;
    use crate::metrics::{ErrorStats, WindowStats};

    fn doc(text: &str) -> toml::Value {
        toml::Value::Table(toml::from_str(text).unwrap())
    }

    #[test]
    fn grid_values_parse_as_toml_scalars_or_strings() {
        let axis = GridAxis::parse("task.direction=clockwise, counter_clockwise").unwrap();
        assert_eq!(axis.key, "task.direction");
        assert_eq!(axis.values[0], toml::Value::String("clockwise".into()));
        let axis = GridAxis::parse("initial.vx=1,2.5,true").unwrap();
        assert_eq!(
            axis.values,
            vec![
                toml::Value::Integer(1),
                toml::Value::Float(2.5),
                toml::Value::Boolean(true)
            ]
        );
        assert!(GridAxis::parse("initial.vx").is_err());
        assert!(GridAxis::parse("=1,2").is_err());
        assert!(GridAxis::parse("a..b=1").is_err());
        assert!(GridAxis::parse("a=").is_err());
    }

    #[test]
    fn ranges_parse_and_reject_bad_bounds() {
        let r = RandomRange::parse("initial.vx=0.5..2").unwrap();
        assert_eq!((r.lo, r.hi, r.integer), (0.5, 2.0, false));
        assert!(RandomRange::parse("seed=0..100").unwrap().integer);
        assert!(RandomRange::parse("x=2..1").is_err());
        assert!(RandomRange::parse("x=1,2").is_err());
        assert!(RandomRange::parse("x=a..2").is_err());
    }

    #[test]
    fn the_plan_is_a_product_in_order() {
        let spec = SweepSpec {
            grid: vec![
                GridAxis::parse("a=1,2").unwrap(),
                GridAxis::parse("b=x,y,z").unwrap(),
            ],
            seeds: Some(2),
            ..SweepSpec::default()
        };
        let v = plan(&spec, &doc("seed = 7")).unwrap();
        assert_eq!(v.len(), 12);
        assert!(v.iter().enumerate().all(|(i, v)| v.index == i));
        assert_eq!(v[0].describe(), "a = 1, b = \"x\", seed = 7");
        assert_eq!(v[1].describe(), "a = 1, b = \"x\", seed = 8");
        assert_eq!(v[11].describe(), "a = 2, b = \"z\", seed = 8");
        assert_eq!(varied_keys(&v), vec!["a", "b", "seed"]);
        let none = plan(&SweepSpec::default(), &doc("")).unwrap();
        assert_eq!(none.len(), 1);
        assert!(none[0].assignments.is_empty());
    }

    #[test]
    fn random_draws_are_seeded_and_in_range() {
        let spec = SweepSpec {
            random: 50,
            vary: vec![
                RandomRange::parse("initial.vx=0.5..2").unwrap(),
                RandomRange::parse("seed=10..20").unwrap(),
            ],
            draw_seed: 3,
            ..SweepSpec::default()
        };
        let base = doc("[initial]\nvx = 1.0\n[task]\nradius = 10.0");
        let a = plan(&spec, &base).unwrap();
        assert_eq!(a, plan(&spec, &base).unwrap());
        assert_ne!(
            a,
            plan(
                &SweepSpec {
                    draw_seed: 4,
                    ..spec.clone()
                },
                &base
            )
            .unwrap()
        );
        for v in &a {
            let vx = v.assignments[0].1.as_float().unwrap();
            assert!((0.5..=2.0).contains(&vx));
            let seed = v.assignments[1].1.as_integer().unwrap();
            assert!((10..=20).contains(&seed));
        }
        let missing = SweepSpec {
            vary: Vec::new(),
            ..spec
        };
        assert!(plan(&missing, &base).is_err());
        // Integer bounds on a float key still draw floats.
        let radius = SweepSpec {
            random: 20,
            vary: vec![RandomRange::parse("task.radius=8..12").unwrap()],
            ..SweepSpec::default()
        };
        let draws = plan(&radius, &base).unwrap();
        assert!(draws.iter().all(|v| v.assignments[0].1.is_float()));
        assert!(
            draws
                .iter()
                .any(|v| v.assignments[0].1.as_float().unwrap().fract() != 0.0)
        );
    }

    #[test]
    fn keys_are_set_through_tables_and_arrays() {
        let mut doc: toml::Value = toml::from_str::<toml::Table>(
            "seed = 1\n[initial]\nvx = 1.0\n[ground]\nchanges = [{ at = 3.0 }]\n",
        )
        .map(toml::Value::Table)
        .unwrap();
        set_key(&mut doc, "initial.vx", toml::Value::Float(2.0)).unwrap();
        set_key(
            &mut doc,
            "controller.overrides.curvature.pid.kp",
            toml::Value::Float(0.5),
        )
        .unwrap();
        set_key(&mut doc, "ground.changes.0.at", toml::Value::Float(5.0)).unwrap();
        assert_eq!(doc["initial"]["vx"].as_float(), Some(2.0));
        assert_eq!(
            doc["controller"]["overrides"]["curvature"]["pid"]["kp"].as_float(),
            Some(0.5)
        );
        assert_eq!(doc["ground"]["changes"][0]["at"].as_float(), Some(5.0));
        let err = set_key(&mut doc, "seed.x", toml::Value::Integer(1)).unwrap_err();
        assert!(err.to_string().contains("`seed`"), "{err}");
        assert!(set_key(&mut doc, "ground.changes.3.at", toml::Value::Integer(1)).is_err());
    }

    const SCENARIO: &str = r#"
seed = 4
duration = 10.0
[vehicle]
preset = "fullsize"
[initial]
x = -1.0
y = -11.0
vx = 1.0
[ground]
tire = { kind = "snow" }
[task]
radius = 10.0
center = { kind = "fixed", x = 0.0, y = 0.0 }
"#;

    fn scenario_file() -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        std::fs::write(&path, SCENARIO).unwrap();
        (dir, path)
    }

    #[test]
    fn variants_are_applied_before_validation() {
        let (_dir, path) = scenario_file();
        let spec = SweepSpec {
            grid: vec![
                GridAxis::parse("initial.vx=1,2").unwrap(),
                GridAxis::parse("controller.overrides.sideslip.beta_ref=-1.0").unwrap(),
            ],
            seeds: Some(2),
            ..SweepSpec::default()
        };
        let base = Base::load(&path, Some(3.0)).unwrap();
        let variants = plan(&spec, &base.document).unwrap();
        let scenarios = base.variants(&variants).unwrap();
        assert_eq!(base.scenario.duration(), 3.0);
        assert_eq!(scenarios.len(), 4);
        assert_eq!(scenarios[3].initial().vx, 2.0);
        assert_eq!(scenarios[3].seed, 5);
        assert_eq!(scenarios[0].seed, 4);
        assert_eq!(scenarios[0].controller().sideslip.beta_ref, -1.0);
        assert!(scenarios.iter().all(|s| s.duration() == 3.0));
    }

    #[test]
    fn bad_keys_and_values_fail_like_the_loader() {
        let (_dir, path) = scenario_file();
        let load = |arg: &str| {
            let spec = SweepSpec {
                grid: vec![GridAxis::parse(arg).unwrap()],
                ..SweepSpec::default()
            };
            let base = Base::load(&path, None).unwrap();
            base.variants(&plan(&spec, &base.document).unwrap())
                .unwrap_err()
        };
        let err = load("initial.vxx=1.0");
        assert!(err.is_invalid_input());
        let msg = err.to_string();
        assert!(msg.contains("vxx") && msg.contains("s.toml"), "{msg}");
        let err = load("duration=-1.0");
        let msg = err.to_string();
        assert!(msg.contains("`duration` = -1"), "{msg}");
        assert!(msg.contains("s.toml:3"), "{msg}");
        let err = load("controller.overrides.sideslip.beta_reff=1.0");
        assert!(err.to_string().contains("beta_reff"), "{err}");
        // The task's radius is varied as `task.radius`; as a controller override it is an error.
        let err = load("controller.overrides.outer.radius=5.0");
        assert!(err.is_invalid_input(), "{err}");
        assert!(
            err.to_string()
                .contains("`controller.overrides.outer.radius` cannot apply"),
            "{err}"
        );
        let err = load("seed.x=1");
        assert!(err.is_invalid_input() && err.to_string().contains("variant 0"));
        let missing = Base::load(Path::new("/nonexistent/x.toml"), None).unwrap_err();
        assert!(missing.is_invalid_input());
    }

    fn outcome(index: usize, settle: Option<f64>, last_max: f64) -> Outcome {
        let window = |from, max: f64| WindowStats {
            from,
            stats: ErrorStats {
                samples: 10,
                rms: Some(max / 2.0),
                max: Some(max),
                max_at: Some(from),
            },
        };
        Outcome {
            index,
            seed: index as u64,
            metrics: Metrics {
                beta_settling_time: settle,
                radius_error_from: vec![window(15.0, 0.1), window(30.0, last_max)],
                radius_error_second_half: Some(window(50.0, last_max)),
                ..Metrics::default()
            },
        }
    }

    #[test]
    fn summary_counts_successes_and_percentiles() {
        let spec = SweepSpec {
            grid: vec![GridAxis::parse("initial.vx=1,2,3,4").unwrap()],
            ..SweepSpec::default()
        };
        let variants = plan(&spec, &doc("")).unwrap();
        let outcomes = vec![
            outcome(0, Some(10.0), 0.005),
            outcome(1, Some(20.0), 0.02),
            outcome(2, None, 0.001),
            outcome(3, Some(30.0), 0.01),
        ];
        let s = summarise(&variants, &outcomes, 0.01);
        assert_eq!((s.variants, s.settled, s.succeeded), (4, 3, 2));
        assert_eq!(s.success_from, Some(30.0));
        assert_eq!(
            &s.header[..5],
            &[
                "variant",
                "initial.vx",
                "seed",
                "success",
                "beta_settling_time"
            ]
        );
        assert!(s.header.contains(&"radius_error_max_from_30".to_owned()));
        assert_eq!(s.rows.len(), 4);
        assert_eq!(&s.rows[1][..5], &["1", "2", "1", "false", "20"]);
        assert_eq!(s.rows[2][4], "");
        let settle = &s.stats[0];
        assert_eq!(settle.count, 3);
        assert_eq!(settle.p50, Some(20.0));
        assert_eq!(settle.p90, Some(30.0));
        assert_eq!(settle.max, Some(30.0));
        let last = &s.stats[1];
        assert_eq!(last.name, "radius_error_max_from_30");
        assert_eq!(last.p50, Some(0.005));
        let report = format_report(&s);
        assert!(report.contains("2/4"), "{report}");
        assert!(report.contains("p90") && report.contains(" %"), "{report}");
    }

    #[test]
    fn percentiles_use_the_nearest_rank() {
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), Some(5.0));
        assert_eq!(percentile(&v, 90.0), Some(9.0));
        assert_eq!(percentile(&[3.0], 90.0), Some(3.0));
        assert_eq!(percentile(&[], 50.0), None);
    }

    #[test]
    fn a_short_sweep_is_deterministic_across_thread_counts() {
        let (dir, path) = scenario_file();
        let spec = SweepSpec {
            seeds: Some(3),
            ..SweepSpec::default()
        };
        let base = Base::load(&path, Some(1.0)).unwrap();
        let variants = plan(&spec, &base.document).unwrap();
        let scenarios = base.variants(&variants).unwrap();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let tick = || {
            done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        };
        let one = run_all(&scenarios, &pool(Some(1)).unwrap(), &tick).unwrap();
        let two = run_all(&scenarios, &pool(Some(2)).unwrap(), &tick).unwrap();
        assert_eq!(done.load(std::sync::atomic::Ordering::Relaxed), 6);
        assert_eq!(one, two);
        let a = summarise(&variants, &one, 0.01);
        assert_eq!(a, summarise(&variants, &two, 0.01));
        let file = dir.path().join("out/summary.csv");
        write_csv(&a, &file).unwrap();
        let text = std::fs::read_to_string(&file).unwrap();
        assert_eq!(text.lines().count(), 4);
        assert!(text.starts_with("variant,seed,success,beta_settling_time"));
    }
}
