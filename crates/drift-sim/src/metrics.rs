//! Benchmark metrics of one run (spec §7): β settling time, radius error, curvature tracking
//! error, steady-state speed and commands, fitted-centre error, the response to events such
//! as a friction change, and how smooth the commanded and applied steering and wheel speed are
//! ([`Smoothness`]).
//!
//! [`compute`] makes one pass over the trace for the per-row quantities plus one backward pass
//! for settling, so it is O(n) in the rows (times O(log k) for k window boundaries) and allocates
//! only a few small vectors. Non-finite samples (NaN while an estimator has no estimate, a zero
//! reference radius) are skipped; a statistic with no sample is `None`, never NaN.
//!
//! Windows are half-open in time: "from T" means every row with `t ≥ T`. The rows are expected
//! in increasing time, as the runner writes them.
//!
//! ```
//! use drift_sim::metrics::{self, MetricsParams};
//! use drift_io::trace::TraceRow;
//!
//! // A car exactly on a 10 m circle about the origin, with β on its reference.
//! let rows: Vec<TraceRow> = (0..1000)
//!     .map(|i| {
//!         let t = f64::from(i) * 0.01;
//!         TraceRow { t, x: 10.0 * t.cos(), y: 10.0 * t.sin(), radius_ref: 10.0, ..TraceRow::default() }
//!     })
//!     .collect();
//! let m = metrics::compute(&rows, &MetricsParams::default(), &[]);
//! assert_eq!(m.beta_settling_time, Some(0.0));
//! assert!(m.radius_error.max.is_some_and(|e| e < 1e-12));
//! ```

use std::fmt::Write as _;

mod path;
pub use path::{PATH_EVENT_LATE_DELAY, PathEventMetrics, PathMetrics, SPIN_SIDESLIP};

use drift_model::wrap_angle;
use serde::{Deserialize, Serialize};

pub use drift_io::scenario::MetricsParams;
use drift_io::trace::TraceRow;

/// How long after an event the "late" radius error window starts \[s\].
pub const EVENT_LATE_DELAY: f64 = 15.0;

/// The band of the radius error an event's recovery time waits for [-] (2.5 %).
pub const EVENT_RECOVERY_BAND: f64 = 0.025;

/// Degrees per radian, the printed table's unit of sideslip errors.
const DEGREES_PER_RADIAN: f64 = 180.0 / std::f64::consts::PI;

/// The smallest movement of the task centre that counts as a moving centre \[m\].
const CENTER_MOVE_TOLERANCE: f64 = 1e-9;

/// Root mean square and maximum of an error over a window.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Number of finite samples in the window \[-\].
    pub samples: usize,
    /// Root mean square of the error (unit of the error); `None` without samples.
    pub rms: Option<f64>,
    /// Largest error (unit of the error); `None` without samples.
    pub max: Option<f64>,
    /// Time of the first largest error \[s\]; `None` without samples.
    pub max_at: Option<f64>,
}

/// [`ErrorStats`] over the window `t ≥ from`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowStats {
    /// Start of the window \[s\].
    pub from: f64,
    /// The statistics over the window.
    #[serde(flatten)]
    pub stats: ErrorStats,
}

/// Mean and (population) standard deviation of a quantity over a window.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MeanStd {
    /// Number of finite samples \[-\].
    pub samples: usize,
    /// Mean (unit of the quantity); `None` without samples.
    pub mean: Option<f64>,
    /// Standard deviation (unit of the quantity); `None` without samples.
    pub std: Option<f64>,
}

/// Steady-state averages over `t ≥ from`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SteadyState {
    /// Start of the steady window \[s\]; `None` for an empty trace.
    pub from: Option<f64>,
    /// Speed V = |(ẋ, ẏ)| \[m/s\].
    pub speed: MeanStd,
    /// Commanded wheel speed ω \[rad/s\].
    pub wheel_speed: MeanStd,
    /// Commanded steering δ \[rad\].
    pub steering: MeanStd,
}

/// How much an input moves over a window, from the differences of consecutive rows (both
/// in the window and finite). Units: the input's per second (steering [rad/s], wheel speed
/// [rad/s²]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Variation {
    /// Intervals between consecutive finite samples \[-\].
    pub intervals: usize,
    /// Root mean square of the rate Δu/Δt, weighted by Δt: √(Σ(Δu/Δt)²Δt / ΣΔt) (unit/s);
    /// `None` without intervals.
    pub rate_rms: Option<f64>,
    /// Total variation per second Σ|Δu| / ΣΔt (unit/s); `None` without intervals.
    pub variation_per_second: Option<f64>,
}

/// [`Variation`] of an input as commanded (`delta`, `omega`) and as applied by the actuators
/// (`applied_steering`, `applied_wheel_speed`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct InputVariation {
    /// The controller's command.
    pub commanded: Variation,
    /// What the actuators applied (no intervals where unknown).
    pub applied: Variation,
}

/// How smooth the steering and the wheel speed are over `t ≥ from`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Smoothness {
    /// Start of the window \[s\] ([`MetricsParams::smoothness_from`]).
    pub from: f64,
    /// Steering δ: rates in [rad/s].
    pub steering: InputVariation,
    /// Wheel speed ω: rates in [rad/s²].
    pub wheel_speed: InputVariation,
}

/// The response to one event (for example a friction change), over the window from the event
/// to the next event (or the end of the run).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EventMetrics {
    /// Time of the event \[s\].
    pub t: f64,
    /// End of the window: the next event \[s\]; `None` when the window runs to the end.
    pub until: Option<f64>,
    /// Radius error |d − R|/R \[-\] from the event on.
    pub radius_error: ErrorStats,
    /// Radius error |d − R|/R \[-\] from [`EVENT_LATE_DELAY`] after the event on.
    pub radius_error_late: ErrorStats,
    /// Time after the event from which |β − β_ref| stays within the band until the end of the
    /// window \[s\]; `None` if it never does.
    pub beta_settling_time: Option<f64>,
    /// Time after the event from which the radius error stays within
    /// [`EVENT_RECOVERY_BAND`] until the end of the window \[s\]; `None` if it never does.
    pub radius_recovery_time: Option<f64>,
    /// On a path task, its lateral and sideslip errors after the event; `None` on a circle.
    pub path: Option<PathEventMetrics>,
}

/// The metrics of one run; serialised as `metrics.json`.
///
/// Radius errors are fractions (0.01 = 1 %); [`print_table`] shows them in percent.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// Number of rows \[-\].
    pub rows: usize,
    /// Time of the first row \[s\]; `None` for an empty trace.
    pub t_start: Option<f64>,
    /// Time of the last row \[s\]; `None` for an empty trace.
    pub t_end: Option<f64>,
    /// The settling band used \[rad\].
    pub settle_band: f64,
    /// First time after which |wrap(β − β_ref)| stays within the band until the end \[s\];
    /// `None` if it never does (or the last row is outside the band).
    pub beta_settling_time: Option<f64>,
    /// Largest |β| over the run \[rad\] (β of a car at rest is 0); `None` without finite
    /// samples. Past π/2 the car moves backwards relative to its nose.
    pub sideslip_abs_max: Option<f64>,
    /// Radius error e = |d − R|/R \[-\] over the whole run.
    pub radius_error: ErrorStats,
    /// Radius error \[-\] from each of [`MetricsParams::from_times`] on.
    pub radius_error_from: Vec<WindowStats>,
    /// Radius error \[-\] over the second half of the run (from (t_start + t_end)/2 on).
    pub radius_error_second_half: Option<WindowStats>,
    /// Curvature tracking error |κ̂ − κ_ref| \[1/m\] over the rows where both are finite.
    pub curvature_error: ErrorStats,
    /// Steady-state averages.
    pub steady: SteadyState,
    /// Whether the task centre moves during the run.
    pub center_moves: bool,
    /// Distance between the fitted and the true centre \[m\] from each of
    /// [`MetricsParams::from_times`] on; `None` for a fixed centre.
    pub center_error_from: Option<Vec<WindowStats>>,
    /// The response to each event, in increasing time.
    pub events: Vec<EventMetrics>,
    /// Smoothness of the commanded and applied steering and wheel speed.
    pub smoothness: Smoothness,
    /// On a path task, its lateral and sideslip errors, laps and spin-out; `None` on a circle.
    pub path: Option<PathMetrics>,
}

/// The unit of each key of `metrics.json`, by top-level key, the keys inside it included:
/// written into the file as its `units` map. Radius errors are fractions of the task's radius
/// R (0.01 = 1 %, as [`print_table`] shows them).
pub const UNITS: [(&str, &str); 16] = [
    ("rows", "count"),
    ("t_start", "s"),
    ("t_end", "s"),
    ("settle_band", "rad"),
    ("beta_settling_time", "s"),
    ("sideslip_abs_max", "rad"),
    (
        "radius_error",
        "rms, max: |d - R|/R, a fraction of R [-] (0.01 = 1 %); max_at [s]; samples [count]",
    ),
    (
        "radius_error_from",
        "from [s]; rms, max: a fraction of R [-] (0.01 = 1 %); max_at [s]; samples [count]",
    ),
    (
        "radius_error_second_half",
        "from [s]; rms, max: a fraction of R [-] (0.01 = 1 %); max_at [s]; samples [count]",
    ),
    (
        "curvature_error",
        "rms, max: |kappa_est - kappa_ref| [1/m]; max_at [s]; samples [count]",
    ),
    (
        "steady",
        "from [s]; speed [m/s], wheel_speed [rad/s], steering [rad]: mean, std; samples [count]",
    ),
    ("center_moves", "true or false"),
    (
        "center_error_from",
        "from [s]; rms, max: fitted to true centre [m]; max_at [s]; samples [count]",
    ),
    (
        "events",
        "t, until [s]; radius_error, radius_error_late: as radius_error; beta_settling_time, \
         radius_recovery_time: after t [s]; path: lateral_error, lateral_error_late |e| [m], \
         sideslip_error_late |beta - beta_ref| [rad] (as path's)",
    ),
    (
        "smoothness",
        "from [s]; steering rate_rms, variation_per_second [rad/s]; wheel_speed rate_rms, \
         variation_per_second [rad/s^2]; intervals [count]",
    ),
    (
        "path",
        "lap_length [m]; laps [count]; lateral_error, passage_lateral_error: |e| [m]; \
         sideslip_error, passage_sideslip_error: |beta - beta_ref| [rad] (rms, max; max_at [s]; \
         samples [count]); lap_times, spin_out [s]",
    ),
];

/// The document of `metrics.json`: the metrics' keys and their [`UNITS`] as `units`.
#[must_use]
pub fn document(metrics: &Metrics) -> serde_json::Value {
    let mut doc = serde_json::to_value(metrics).unwrap_or_default();
    if let Some(map) = doc.as_object_mut() {
        let units = UNITS
            .iter()
            .map(|(key, unit)| ((*key).to_owned(), serde_json::Value::from(*unit)))
            .collect();
        map.insert("units".to_owned(), serde_json::Value::Object(units));
    }
    doc
}

/// Accumulates RMS and max of a non-negative error.
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    n: usize,
    sum_sq: f64,
    max: f64,
    max_at: f64,
}

impl Acc {
    fn push(&mut self, t: f64, v: f64) {
        if !v.is_finite() {
            return;
        }
        self.n += 1;
        self.sum_sq += v * v;
        if self.n == 1 || v > self.max {
            self.max = v;
            self.max_at = t;
        }
    }

    /// Merges `later`, whose samples all come after `self`'s.
    fn merge(&mut self, later: &Acc) {
        if later.n == 0 {
            return;
        }
        if self.n == 0 || later.max > self.max {
            self.max = later.max;
            self.max_at = later.max_at;
        }
        self.n += later.n;
        self.sum_sq += later.sum_sq;
    }

    fn stats(&self) -> ErrorStats {
        if self.n == 0 {
            return ErrorStats::default();
        }
        let n = self.n as f64;
        ErrorStats {
            samples: self.n,
            rms: Some((self.sum_sq / n).sqrt()),
            max: Some(self.max),
            max_at: Some(self.max_at),
        }
    }
}

/// Accumulators for the time buckets between sorted boundaries, so that any window between two
/// boundaries (or from a boundary to the end) is a merge of buckets.
///
/// Bucket `j` holds the samples with `bounds\[j − 1\] ≤ t < bounds\[j\]`.
#[derive(Debug)]
struct Buckets {
    bounds: Vec<f64>,
    accs: Vec<Acc>,
}

impl Buckets {
    fn new(mut bounds: Vec<f64>) -> Self {
        bounds.retain(|b| b.is_finite());
        bounds.sort_by(f64::total_cmp);
        bounds.dedup();
        let accs = vec![Acc::default(); bounds.len() + 1];
        Self { bounds, accs }
    }

    fn push(&mut self, t: f64, v: f64) {
        let j = self.bounds.partition_point(|&b| b <= t);
        if let Some(acc) = self.accs.get_mut(j) {
            acc.push(t, v);
        }
    }

    /// The samples with `from ≤ t < until` (`until` `None`: to the end); `from` and `until`
    /// must be boundaries.
    fn window(&self, from: f64, until: Option<f64>) -> Acc {
        let first = self.bounds.partition_point(|&b| b < from) + 1;
        let last = until.map_or(self.bounds.len(), |u| {
            self.bounds.partition_point(|&b| b < u)
        });
        let mut acc = Acc::default();
        for bucket in self.accs.get(first..=last).unwrap_or(&[]) {
            acc.merge(bucket);
        }
        acc
    }
}

/// Welford's running mean and variance.
#[derive(Debug, Clone, Copy, Default)]
struct Welford {
    n: usize,
    mean: f64,
    m2: f64,
}

impl Welford {
    fn push(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        self.n += 1;
        let n = self.n as f64;
        let d = v - self.mean;
        self.mean += d / n;
        self.m2 += d * (v - self.mean);
    }

    fn stats(&self) -> MeanStd {
        if self.n == 0 {
            return MeanStd::default();
        }
        let n = self.n as f64;
        MeanStd {
            samples: self.n,
            mean: Some(self.mean),
            std: Some((self.m2 / n).max(0.0).sqrt()),
        }
    }
}

/// Accumulates the [`Variation`] of one input over consecutive samples.
#[derive(Debug, Clone, Copy, Default)]
struct VariationAcc {
    /// The last finite sample: time \[s\] and value.
    last: Option<(f64, f64)>,
    intervals: usize,
    /// ΣΔt \[s\].
    time: f64,
    /// Σ|Δu|.
    total: f64,
    /// Σ Δu²/Δt.
    squares: f64,
}

impl VariationAcc {
    fn push(&mut self, t: f64, v: f64) {
        if !(t.is_finite() && v.is_finite()) {
            self.last = None;
            return;
        }
        if let Some((t0, v0)) = self.last {
            let dt = t - t0;
            if dt > 0.0 {
                let dv = v - v0;
                self.intervals += 1;
                self.time += dt;
                self.total += dv.abs();
                self.squares += dv * dv / dt;
            }
        }
        self.last = Some((t, v));
    }

    fn stats(&self) -> Variation {
        if self.intervals == 0 {
            return Variation::default();
        }
        Variation {
            intervals: self.intervals,
            rate_rms: Some((self.squares / self.time).sqrt()),
            variation_per_second: Some(self.total / self.time),
        }
    }
}

/// Whether the sideslip error of `row` is inside the band (NaN counts as outside).
fn beta_in_band(row: &TraceRow, band: f64) -> bool {
    wrap_angle(row.beta - row.beta_ref).abs() <= band
}

/// First time after which every row of `rows` is inside the band, or `None`.
fn settling_time(rows: &[TraceRow], band: f64) -> Option<f64> {
    stays_from(rows, |r| beta_in_band(r, band))
}

/// First time after which every row of `rows` is `inside`, or `None`.
fn stays_from(rows: &[TraceRow], inside: impl Fn(&TraceRow) -> bool) -> Option<f64> {
    match rows.iter().rposition(|r| !inside(r)) {
        None => rows.first().map(|r| r.t),
        Some(i) => rows.get(i + 1).map(|r| r.t),
    }
}

/// Distance between the fitted and the true centre \[m\] (NaN while there is no fit).
fn center_error(row: &TraceRow) -> f64 {
    (row.fit_center_x - row.center_x).hypot(row.fit_center_y - row.center_y)
}

/// Computes the metrics of a run.
///
/// `events` are times \[s\] of events such as friction changes; each gets an [`EventMetrics`]
/// over the window up to the next event. Non-finite event times are ignored.
#[must_use]
pub fn compute(rows: &[TraceRow], params: &MetricsParams, events: &[f64]) -> Metrics {
    let band = params.settle_band;
    let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
        return Metrics {
            settle_band: band,
            radius_error_from: params
                .from_times
                .iter()
                .map(|&from| WindowStats {
                    from,
                    stats: ErrorStats::default(),
                })
                .collect(),
            events: sorted_events(events)
                .iter()
                .map(|&t| EventMetrics {
                    t,
                    until: None,
                    radius_error: ErrorStats::default(),
                    radius_error_late: ErrorStats::default(),
                    beta_settling_time: None,
                    radius_recovery_time: None,
                    path: None,
                })
                .collect(),
            smoothness: Smoothness {
                from: params.smoothness_from,
                ..Smoothness::default()
            },
            ..Metrics::default()
        };
    };
    let (t_start, t_end) = (first.t, last.t);
    let t_mid = t_start + 0.5 * (t_end - t_start);
    let steady_from = params.steady_from.unwrap_or(t_mid);
    let events = sorted_events(events);
    let next_event = |i: usize| events.get(i + 1).copied();

    let mut radius_bounds = Vec::with_capacity(params.from_times.len() + 1 + 2 * events.len());
    radius_bounds.extend_from_slice(&params.from_times);
    radius_bounds.push(t_mid);
    for &e in &events {
        radius_bounds.push(e);
        radius_bounds.push(e + EVENT_LATE_DELAY);
    }
    let mut radius = Buckets::new(radius_bounds);
    let mut center = Buckets::new(params.from_times.clone());
    let mut radius_all = Acc::default();
    let mut curvature = Acc::default();
    let (mut speed, mut wheel_speed, mut steering) =
        (Welford::default(), Welford::default(), Welford::default());
    let mut center_moves = false;
    // Commanded and applied steering, commanded and applied wheel speed.
    let mut variation = [VariationAcc::default(); 4];

    for row in rows {
        let e = row.radius_error();
        radius_all.push(row.t, e);
        radius.push(row.t, e);
        curvature.push(row.t, (row.kappa_est - row.kappa_ref).abs());
        center.push(row.t, center_error(row));
        center_moves |= (row.center_x - first.center_x).abs() > CENTER_MOVE_TOLERANCE
            || (row.center_y - first.center_y).abs() > CENTER_MOVE_TOLERANCE;
        if row.t >= steady_from {
            speed.push(row.speed());
            wheel_speed.push(row.wheel_speed);
            steering.push(row.steering);
        }
        if row.t >= params.smoothness_from {
            let inputs = [
                row.steering,
                row.applied_steering,
                row.wheel_speed,
                row.applied_wheel_speed,
            ];
            for (acc, v) in variation.iter_mut().zip(inputs) {
                acc.push(row.t, v);
            }
        }
    }
    let [steering_cmd, steering_applied, wheel_cmd, wheel_applied] = variation.map(|a| a.stats());

    let windows = |buckets: &Buckets| -> Vec<WindowStats> {
        params
            .from_times
            .iter()
            .map(|&from| WindowStats {
                from,
                stats: if from.is_finite() {
                    buckets.window(from, None).stats()
                } else {
                    ErrorStats::default()
                },
            })
            .collect()
    };

    let event_metrics = events
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let until = next_event(i);
            let lo = rows.partition_point(|r| r.t < t);
            let hi = until.map_or(rows.len(), |u| rows.partition_point(|r| r.t < u));
            let late = t + EVENT_LATE_DELAY;
            let window = rows.get(lo..hi);
            EventMetrics {
                t,
                until,
                radius_error: radius.window(t, until).stats(),
                radius_error_late: if until.is_some_and(|u| late >= u) {
                    ErrorStats::default()
                } else {
                    radius.window(late, until).stats()
                },
                beta_settling_time: window.and_then(|w| settling_time(w, band)).map(|s| s - t),
                radius_recovery_time: window
                    .and_then(|w| stays_from(w, |r| r.radius_error() <= EVENT_RECOVERY_BAND))
                    .map(|s| s - t),
                path: params
                    .path
                    .as_ref()
                    .and(window)
                    .map(|w| path::event(w, t, until)),
            }
        })
        .collect();

    Metrics {
        rows: rows.len(),
        t_start: Some(t_start),
        t_end: Some(t_end),
        settle_band: band,
        beta_settling_time: settling_time(rows, band),
        sideslip_abs_max: rows
            .iter()
            .map(|r| r.beta.abs())
            .filter(|b| b.is_finite())
            .reduce(f64::max),
        radius_error: radius_all.stats(),
        radius_error_from: windows(&radius),
        radius_error_second_half: t_mid.is_finite().then(|| WindowStats {
            from: t_mid,
            stats: radius.window(t_mid, None).stats(),
        }),
        curvature_error: curvature.stats(),
        steady: SteadyState {
            from: Some(steady_from),
            speed: speed.stats(),
            wheel_speed: wheel_speed.stats(),
            steering: steering.stats(),
        },
        center_moves,
        center_error_from: center_moves.then(|| windows(&center)),
        events: event_metrics,
        smoothness: Smoothness {
            from: params.smoothness_from,
            steering: InputVariation {
                commanded: steering_cmd,
                applied: steering_applied,
            },
            wheel_speed: InputVariation {
                commanded: wheel_cmd,
                applied: wheel_applied,
            },
        },
        path: params
            .path
            .as_ref()
            .and_then(|scoring| path::compute(rows, scoring)),
    }
}

/// The finite event times, sorted and without duplicates.
fn sorted_events(events: &[f64]) -> Vec<f64> {
    let mut sorted: Vec<f64> = events.iter().copied().filter(|e| e.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    sorted.dedup();
    sorted
}

/// Formats an optional value with `digits` decimals and a unit, or "–".
fn opt(value: Option<f64>, scale: f64, digits: usize, unit: &str) -> String {
    match value {
        Some(v) if v.is_finite() => format!("{:.*} {unit}", digits, v * scale),
        _ => "–".to_owned(),
    }
}

/// One row of an error table: label, samples, RMS, max, time of max.
fn error_line(
    out: &mut String,
    label: &str,
    s: &ErrorStats,
    scale: f64,
    digits: usize,
    unit: &str,
) {
    // Writing to a String cannot fail.
    let _ = writeln!(
        out,
        "  {label:<24} {:>7} {:>14} {:>14} {:>10}",
        s.samples,
        opt(s.rms, scale, digits, unit),
        opt(s.max, scale, digits, unit),
        opt(s.max_at, 1.0, 2, "s"),
    );
}

/// Renders the metrics as an aligned text table with units, for the command line.
#[must_use]
pub fn print_table(m: &Metrics) -> String {
    let mut out = String::with_capacity(2048);
    let w = &mut out;
    let _ = writeln!(
        w,
        "run: {} rows, t {} to {}",
        m.rows,
        opt(m.t_start, 1.0, 2, "s"),
        opt(m.t_end, 1.0, 2, "s")
    );
    let _ = writeln!(
        w,
        "β settling (|β − β_ref| ≤ {:.3} rad): {}",
        m.settle_band,
        opt(m.beta_settling_time, 1.0, 2, "s")
    );
    let _ = writeln!(w, "largest |β|: {}", opt(m.sideslip_abs_max, 1.0, 3, "rad"));
    let header = |w: &mut String, title: &str| {
        let _ = writeln!(
            w,
            "\n{title:<26} {:>7} {:>14} {:>14} {:>10}",
            "samples", "RMS", "max", "max at"
        );
    };

    if let Some(p) = &m.path {
        let laps = format!("path ({:.2} laps of {:.1} m)", p.laps, p.lap_length);
        header(w, &laps);
        let scored = if p.closed { "laps ≥ 2" } else { "whole path" };
        error_line(
            w,
            &format!("lateral |e|, {scored}"),
            &p.lateral_error,
            1.0,
            3,
            "m",
        );
        error_line(w, "  in passages", &p.passage_lateral_error, 1.0, 3, "m");
        error_line(
            w,
            &format!("|β − β_ref|, {scored}"),
            &p.sideslip_error,
            DEGREES_PER_RADIAN,
            2,
            "°",
        );
        error_line(
            w,
            "  in passages",
            &p.passage_sideslip_error,
            DEGREES_PER_RADIAN,
            2,
            "°",
        );
        let times: Vec<String> = p.lap_times.iter().map(|t| format!("{t:.2}")).collect();
        let _ = writeln!(w, "  {:<24} {} s", "lap times", times.join(", "));
        let _ = writeln!(
            w,
            "  {:<24} {}",
            "spin-out",
            p.spin_out
                .map_or_else(|| "none".to_owned(), |t| format!("at {t:.2} s"))
        );
    } else {
        header(w, "radius error |d − R|/R");
        error_line(w, "whole run", &m.radius_error, 100.0, 2, "%");
        for ws in &m.radius_error_from {
            error_line(w, &format!("from {} s", ws.from), &ws.stats, 100.0, 2, "%");
        }
        if let Some(ws) = &m.radius_error_second_half {
            let label = format!("second half (≥ {:.1} s)", ws.from);
            error_line(w, &label, &ws.stats, 100.0, 2, "%");
        }
    }

    header(w, "curvature error");
    error_line(w, "|κ_est − κ_ref|", &m.curvature_error, 1.0, 5, "1/m");

    if let Some(windows) = &m.center_error_from {
        header(w, "fitted-centre error");
        for ws in windows {
            error_line(w, &format!("from {} s", ws.from), &ws.stats, 1.0, 3, "m");
        }
    }

    let title = format!(
        "steady state ({})",
        m.steady
            .from
            .map_or_else(|| "–".to_owned(), |f| format!("t ≥ {f:.1} s"))
    );
    let _ = writeln!(
        w,
        "\n{title:<26} {:>7} {:>14} {:>14}",
        "samples", "mean", "std"
    );
    for (label, s, unit) in [
        ("speed V", &m.steady.speed, "m/s"),
        ("wheel speed ω", &m.steady.wheel_speed, "rad/s"),
        ("steering δ", &m.steady.steering, "rad"),
    ] {
        let _ = writeln!(
            w,
            "  {label:<24} {:>7} {:>14} {:>14}",
            s.samples,
            opt(s.mean, 1.0, 4, unit),
            opt(s.std, 1.0, 4, unit)
        );
    }

    let s = &m.smoothness;
    let title = format!("smoothness (t ≥ {:.1} s)", s.from);
    let _ = writeln!(
        w,
        "\n{title:<26} {:>7} {:>14} {:>14}",
        "steps", "RMS rate", "variation/s"
    );
    for (label, v, unit) in [
        ("steering δ commanded", &s.steering.commanded, "rad/s"),
        ("steering δ applied", &s.steering.applied, "rad/s"),
        (
            "wheel speed ω commanded",
            &s.wheel_speed.commanded,
            "rad/s²",
        ),
        ("wheel speed ω applied", &s.wheel_speed.applied, "rad/s²"),
    ] {
        let _ = writeln!(
            w,
            "  {label:<24} {:>7} {:>14} {:>14}",
            v.intervals,
            opt(v.rate_rms, 1.0, 4, unit),
            opt(v.variation_per_second, 1.0, 4, unit)
        );
    }

    for ev in &m.events {
        let until = ev
            .until
            .map_or_else(String::new, |u| format!(" until {u} s"));
        header(w, &format!("event at {} s{until}", ev.t));
        if let Some(p) = &ev.path {
            error_line(w, "lateral |e| after", &p.lateral_error, 1.0, 3, "m");
            let late = format!("lateral |e| from +{PATH_EVENT_LATE_DELAY} s");
            error_line(w, &late, &p.lateral_error_late, 1.0, 3, "m");
            let late = format!("|β − β_ref| from +{PATH_EVENT_LATE_DELAY} s");
            error_line(w, &late, &p.sideslip_error_late, DEGREES_PER_RADIAN, 2, "°");
            continue;
        }
        error_line(w, "radius error after", &ev.radius_error, 100.0, 2, "%");
        let label = format!("radius error from +{EVENT_LATE_DELAY} s");
        error_line(w, &label, &ev.radius_error_late, 100.0, 2, "%");
        let _ = writeln!(
            w,
            "  {:<24} {}",
            "β settles after",
            opt(ev.beta_settling_time, 1.0, 2, "s")
        );
        let _ = writeln!(
            w,
            "  {:<24} {}",
            format!("within {} % after", EVENT_RECOVERY_BAND * 100.0),
            opt(ev.radius_recovery_time, 1.0, 2, "s")
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Every key of `metrics.json` has its unit, and every unit its key.
    #[test]
    fn metrics_json_has_a_unit_for_every_key() {
        let metrics = compute(&circle_rows(500), &MetricsParams::default(), &[2.0]);
        let doc = document(&metrics);
        let keys: Vec<&String> = doc.as_object().unwrap().keys().collect();
        let units = doc["units"].as_object().unwrap();
        for key in keys.iter().filter(|k| k.as_str() != "units") {
            assert!(
                units
                    .get(key.as_str())
                    .is_some_and(|u| u.as_str().is_some()),
                "{key}"
            );
        }
        for key in units.keys() {
            assert!(keys.contains(&key), "a unit for no key: {key}");
        }
        assert_eq!(units.len() + 1, keys.len());
    }

    /// Rows at 100 Hz for `n` steps, on a 10 m circle about the origin with β on its reference.
    fn circle_rows(n: u32) -> Vec<TraceRow> {
        (0..n)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                let phi = 0.3 * t;
                TraceRow {
                    t,
                    x: 10.0 * phi.cos(),
                    y: 10.0 * phi.sin(),
                    radius_ref: 10.0,
                    kappa_est: 0.1,
                    kappa_ref: 0.1,
                    beta: -0.5,
                    beta_ref: -0.5,
                    fit_center_x: f64::NAN,
                    fit_center_y: f64::NAN,
                    ..TraceRow::default()
                }
            })
            .collect()
    }

    #[test]
    fn settling_is_the_last_entry_into_the_band() {
        let mut rows = circle_rows(1000); // t 0 .. 9.99 s
        for r in &mut rows {
            r.beta = if r.t < 2.0 {
                -0.5 + 0.3 // outside
            } else if r.t < 3.0 {
                -0.5 + 0.01 // enters the band
            } else if r.t < 4.0 {
                -0.5 - 0.2 // leaves it
            } else {
                -0.5 + 0.04 // re-enters for good
            };
        }
        let m = compute(&rows, &MetricsParams::default(), &[]);
        assert_relative_eq!(m.beta_settling_time.unwrap(), 4.0, epsilon = 1e-9);
    }

    #[test]
    fn settling_wraps_the_sideslip_error() {
        let mut rows = circle_rows(100);
        for r in &mut rows {
            r.beta = 3.1;
            r.beta_ref = -3.1; // 0.083 rad apart across ±π
        }
        let p = MetricsParams {
            settle_band: 0.1,
            ..MetricsParams::default()
        };
        assert_eq!(compute(&rows, &p, &[]).beta_settling_time, Some(0.0));
    }

    #[test]
    fn never_settling_and_leaving_at_the_end_give_none() {
        let mut rows = circle_rows(500);
        if let Some(last) = rows.last_mut() {
            last.beta += 1.0;
        }
        assert_eq!(
            compute(&rows, &MetricsParams::default(), &[]).beta_settling_time,
            None
        );
        for r in &mut rows {
            r.beta = f64::NAN;
        }
        assert_eq!(
            compute(&rows, &MetricsParams::default(), &[]).beta_settling_time,
            None
        );
    }

    #[test]
    fn radius_error_stats_on_a_known_trajectory() {
        // The radius shrinks linearly from 11 m to 10 m over 0..10 s then stays on 10 m, so the
        // error is 0.1·(1 − t/10) for t < 10 s and 0 after; 20 s in all.
        let mut rows = circle_rows(2000);
        for r in &mut rows {
            let d = 10.0 + (1.0 - r.t / 10.0).max(0.0);
            let phi = 0.3 * r.t;
            r.x = d * phi.cos();
            r.y = d * phi.sin();
        }
        let p = MetricsParams {
            from_times: vec![5.0, 15.0],
            ..MetricsParams::default()
        };
        let m = compute(&rows, &p, &[]);
        assert_eq!(m.radius_error.samples, 2000);
        assert_relative_eq!(m.radius_error.max.unwrap(), 0.1, epsilon = 1e-12);
        assert_eq!(m.radius_error.max_at, Some(0.0));
        // RMS over the first 10 s: 0.1/√3 on 1000 of 2000 samples (discrete sum).
        let exact: f64 = (0..1000)
            .map(|i| (0.1 * (1.0 - f64::from(i) * 0.001)).powi(2))
            .sum::<f64>()
            / 2000.0;
        assert_relative_eq!(m.radius_error.rms.unwrap(), exact.sqrt(), epsilon = 1e-9);
        assert_relative_eq!(
            m.radius_error.rms.unwrap(),
            0.1 / 6f64.sqrt(),
            epsilon = 1e-3
        );

        let from5 = m.radius_error_from[0];
        assert_eq!(from5.from, 5.0);
        assert_eq!(from5.stats.samples, 1500);
        assert_relative_eq!(from5.stats.max.unwrap(), 0.05, epsilon = 1e-9);
        assert_relative_eq!(from5.stats.max_at.unwrap(), 5.0, epsilon = 1e-9);
        let from15 = m.radius_error_from[1];
        assert_eq!(from15.stats.samples, 500);
        assert!(from15.stats.max.unwrap() < 1e-12);

        let half = m.radius_error_second_half.unwrap();
        assert_relative_eq!(half.from, 9.995, epsilon = 1e-12);
        assert_eq!(half.stats.samples, 1000);
        assert!(half.stats.max.unwrap() < 1e-12);
        assert!(!m.center_moves);
        assert_eq!(m.center_error_from, None);
    }

    #[test]
    fn windows_agree_with_a_direct_computation() {
        let mut rows = circle_rows(3000);
        for (i, r) in rows.iter_mut().enumerate() {
            let wobble = 0.3 * (i as f64 * 0.37).sin();
            r.x += wobble;
        }
        let events = [12.0, 5.0, f64::NAN];
        let p = MetricsParams {
            from_times: vec![1.0, 7.5, 29.0, 40.0],
            ..MetricsParams::default()
        };
        let m = compute(&rows, &p, &events);
        let direct = |lo: f64, hi: f64| {
            let e: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.t >= lo && r.t < hi)
                .map(|r| (r.t, r.radius_error()))
                .collect();
            let max = e.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
            let rms = (e.iter().map(|p| p.1 * p.1).sum::<f64>() / e.len() as f64).sqrt();
            (e.len(), rms, max)
        };
        for ws in &m.radius_error_from {
            let (n, rms, max) = direct(ws.from, f64::INFINITY);
            assert_eq!(ws.stats.samples, n, "from {}", ws.from);
            if n == 0 {
                assert_eq!(ws.stats.rms, None);
                continue;
            }
            assert_relative_eq!(ws.stats.rms.unwrap(), rms, max_relative = 1e-12);
            assert_eq!(ws.stats.max.unwrap(), max);
        }
        assert_eq!(m.events.len(), 2);
        assert_eq!(m.events[0].t, 5.0);
        assert_eq!(m.events[0].until, Some(12.0));
        let (n, rms, max) = direct(5.0, 12.0);
        assert_eq!(m.events[0].radius_error.samples, n);
        assert_relative_eq!(
            m.events[0].radius_error.rms.unwrap(),
            rms,
            max_relative = 1e-12
        );
        assert_eq!(m.events[0].radius_error.max.unwrap(), max);
        // 5 + 15 s is past the next event: no late window.
        assert_eq!(m.events[0].radius_error_late.samples, 0);
        let (n, _, max) = direct(27.0, f64::INFINITY);
        assert_eq!(m.events[1].until, None);
        assert_eq!(m.events[1].radius_error_late.samples, n);
        assert_eq!(m.events[1].radius_error_late.max.unwrap(), max);
    }

    #[test]
    fn event_resettling_is_relative_to_the_event() {
        let mut rows = circle_rows(4000); // 40 s
        for r in &mut rows {
            if (20.0..26.5).contains(&r.t) {
                r.beta += 0.4;
            }
        }
        let m = compute(&rows, &MetricsParams::default(), &[20.0]);
        assert_eq!(m.beta_settling_time, Some(26.5));
        assert_relative_eq!(m.events[0].beta_settling_time.unwrap(), 6.5, epsilon = 1e-9);
    }

    #[test]
    fn event_recovery_waits_for_the_last_entry_into_the_radius_band() {
        // 40 s on a 10 m circle; after the event at 20 s the radius is 12 m (20 %), then 10.2 m
        // (2 %, inside the 2.5 % band) from 23 s, out again at 10.3 m (3 %) over 25–27 s, and
        // back on the circle from 27 s.
        let mut rows = circle_rows(4000);
        for r in &mut rows {
            let d = match r.t {
                t if t < 20.0 => 10.0,
                t if t < 23.0 => 12.0,
                t if (25.0..27.0).contains(&t) => 10.3,
                _ => 10.2,
            };
            let phi = 0.3 * r.t;
            r.x = d * phi.cos();
            r.y = d * phi.sin();
        }
        let m = compute(&rows, &MetricsParams::default(), &[20.0]);
        assert_relative_eq!(
            m.events[0].radius_recovery_time.unwrap(),
            7.0,
            epsilon = 1e-9
        );
        // Outside the band at the end of the window: never recovered.
        if let Some(last) = rows.last_mut() {
            last.x *= 1.5;
        }
        let m = compute(&rows, &MetricsParams::default(), &[20.0]);
        assert_eq!(m.events[0].radius_recovery_time, None);
        // An event's window ends at the next event.
        let m = compute(&rows, &MetricsParams::default(), &[20.0, 30.0]);
        assert_relative_eq!(
            m.events[0].radius_recovery_time.unwrap(),
            7.0,
            epsilon = 1e-9
        );
    }

    #[test]
    fn the_largest_sideslip_skips_nan_and_counts_both_signs() {
        let mut rows = circle_rows(300);
        for (i, r) in rows.iter_mut().enumerate() {
            r.beta = match i {
                10 => -2.5,
                20 => 2.0,
                30 => f64::NAN,
                _ => -1.0,
            };
        }
        let m = compute(&rows, &MetricsParams::default(), &[]);
        assert_eq!(m.sideslip_abs_max, Some(2.5));
        assert_eq!(
            compute(&[], &MetricsParams::default(), &[]).sideslip_abs_max,
            None
        );
    }

    #[test]
    fn curvature_error_skips_missing_estimates() {
        let mut rows = circle_rows(1000);
        for r in &mut rows {
            if r.t < 3.0 {
                r.kappa_est = f64::NAN;
            } else {
                r.kappa_est = 0.1 + if r.t < 5.0 { 0.02 } else { -0.01 };
            }
        }
        let m = compute(&rows, &MetricsParams::default(), &[]);
        assert_eq!(m.curvature_error.samples, 700);
        assert_relative_eq!(m.curvature_error.max.unwrap(), 0.02, epsilon = 1e-12);
        assert_relative_eq!(m.curvature_error.max_at.unwrap(), 3.0, epsilon = 1e-9);
        let rms = ((200.0 * 0.02f64.powi(2) + 500.0 * 0.01f64.powi(2)) / 700.0).sqrt();
        assert_relative_eq!(m.curvature_error.rms.unwrap(), rms, epsilon = 1e-12);
    }

    #[test]
    fn steady_state_means_over_the_second_half() {
        let mut rows = circle_rows(1001); // t 0 .. 10 s, mid 5 s
        for r in &mut rows {
            let (v, w) = if r.t < 5.0 { (1.0, 3.0) } else { (3.0, 4.0) };
            r.vx = 0.6 * v;
            r.vy = 0.8 * v;
            r.wheel_speed = w;
            r.steering = if (r.t * 100.0).round() as i64 % 2 == 0 {
                0.1
            } else {
                0.2
            };
        }
        let m = compute(&rows, &MetricsParams::default(), &[]);
        assert_eq!(m.steady.from, Some(5.0));
        assert_eq!(m.steady.speed.samples, 501);
        assert_relative_eq!(m.steady.speed.mean.unwrap(), 3.0, epsilon = 1e-12);
        assert!(m.steady.speed.std.unwrap() < 1e-12);
        assert_relative_eq!(m.steady.wheel_speed.mean.unwrap(), 4.0, epsilon = 1e-12);
        // 251 samples of 0.1 and 250 of 0.2.
        let mean = (251.0 * 0.1 + 250.0 * 0.2) / 501.0;
        assert_relative_eq!(m.steady.steering.mean.unwrap(), mean, epsilon = 1e-12);
        let var = (251.0 * (0.1f64 - mean).powi(2) + 250.0 * (0.2f64 - mean).powi(2)) / 501.0;
        assert_relative_eq!(m.steady.steering.std.unwrap(), var.sqrt(), epsilon = 1e-12);

        let p = MetricsParams {
            steady_from: Some(2.0),
            ..MetricsParams::default()
        };
        let m = compute(&rows, &p, &[]);
        assert_eq!(m.steady.speed.samples, 801);
    }

    #[test]
    fn moving_centre_gives_fitted_centre_errors() {
        let mut rows = circle_rows(4000);
        for r in &mut rows {
            r.center_x = 0.1 * r.t;
            r.x += r.center_x;
            if r.t >= 10.0 {
                r.fit_center_x = r.center_x + if r.t < 20.0 { 0.6 } else { 0.3 };
                r.fit_center_y = r.center_y - if r.t < 20.0 { 0.8 } else { 0.4 };
            }
        }
        let m = compute(&rows, &MetricsParams::default(), &[]);
        assert!(m.center_moves);
        assert!(m.radius_error.max.unwrap() < 1e-12);
        let c = m.center_error_from.unwrap();
        assert_eq!(c.len(), 3);
        assert_eq!(c[0].from, 15.0);
        assert_eq!(c[0].stats.samples, 2500);
        assert_eq!(c[2].stats.samples, 1000);
        assert_relative_eq!(c[0].stats.max.unwrap(), 1.0, epsilon = 1e-9);
        assert_relative_eq!(c[2].stats.max.unwrap(), 0.5, epsilon = 1e-9);
        assert_relative_eq!(c[2].stats.rms.unwrap(), 0.5, epsilon = 1e-9);
    }

    #[test]
    fn empty_and_nan_traces_give_none_without_panicking() {
        let m = compute(&[], &MetricsParams::default(), &[10.0]);
        assert_eq!(m.rows, 0);
        assert_eq!(m.beta_settling_time, None);
        assert_eq!(m.radius_error.max, None);
        assert_eq!(m.radius_error_from.len(), 3);
        assert_eq!(m.events.len(), 1);
        let table = print_table(&m);
        assert!(table.contains("radius error"));

        let rows: Vec<TraceRow> = (0..100)
            .map(|i| TraceRow {
                t: f64::from(i) * 0.01,
                x: f64::NAN,
                y: f64::NAN,
                vx: f64::NAN,
                vy: f64::NAN,
                yaw: f64::NAN,
                beta: f64::NAN,
                beta_ref: f64::NAN,
                steering: f64::NAN,
                wheel_speed: f64::NAN,
                kappa_est: f64::NAN,
                kappa_ref: f64::NAN,
                center_x: f64::NAN,
                center_y: f64::NAN,
                radius_ref: f64::NAN,
                fit_center_x: f64::NAN,
                fit_center_y: f64::NAN,
                ..TraceRow::default()
            })
            .collect();
        let m = compute(&rows, &MetricsParams::default(), &[0.5]);
        assert_eq!(m.rows, 100);
        assert_eq!(m.beta_settling_time, None);
        assert_eq!(m.radius_error, ErrorStats::default());
        assert_eq!(m.curvature_error, ErrorStats::default());
        assert_eq!(m.steady.speed.mean, None);
        assert_eq!(m.events[0].radius_error.max, None);
        // serde_json writes None as null and the result parses back.
        let json = serde_json::to_string(&m).unwrap();
        let back: Metrics = serde_json::from_str(&json).unwrap();
        assert_eq!(back.radius_error, m.radius_error);
        assert!(print_table(&m).contains('–'));

        // A zero reference radius gives infinite relative errors: skipped, not NaN.
        let mut rows = circle_rows(10);
        for r in &mut rows {
            r.radius_ref = 0.0;
        }
        assert_eq!(
            compute(&rows, &MetricsParams::default(), &[])
                .radius_error
                .samples,
            0
        );
    }

    #[test]
    fn smoothness_of_known_signals() {
        // From 30 s of a 60 s run at 100 Hz: a steering ramp of 0.1 rad/s, an applied steering
        // of amplitude A = 0.2 rad at 1 rad/s (rate RMS Aω/√2, variation 2Aω/π per second
        // over whole periods, up to the sampling), a wheel speed that jumps by 2 rad/s every
        // second (variation 2 rad/s², rate RMS √(Σ(2/h)²h / T) = √(4/h) = 20 rad/s²), and no
        // applied wheel speed (NaN).
        let rows: Vec<TraceRow> = (0..6000)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                TraceRow {
                    t,
                    steering: 0.1 * t,
                    applied_steering: 0.2 * t.sin(),
                    wheel_speed: if i / 100 % 2 == 0 { 20.0 } else { 22.0 },
                    applied_wheel_speed: f64::NAN,
                    ..TraceRow::default()
                }
            })
            .collect();
        let m = compute(&rows, &MetricsParams::default(), &[]);
        let s = m.smoothness;
        assert_eq!(s.from, 30.0);
        let c = s.steering.commanded;
        assert_eq!(c.intervals, 2999);
        assert_relative_eq!(c.rate_rms.unwrap(), 0.1, epsilon = 1e-9);
        assert_relative_eq!(c.variation_per_second.unwrap(), 0.1, epsilon = 1e-9);
        let a = s.steering.applied;
        assert_relative_eq!(a.rate_rms.unwrap(), 0.2 / 2f64.sqrt(), epsilon = 2e-3);
        assert_relative_eq!(
            a.variation_per_second.unwrap(),
            0.4 / std::f64::consts::PI,
            epsilon = 2e-3
        );
        let w = s.wheel_speed.commanded;
        // 29 jumps (at 31, 32, …, 59 s) over 29.99 s.
        assert_relative_eq!(
            w.variation_per_second.unwrap(),
            58.0 / 29.99,
            epsilon = 1e-9
        );
        assert_relative_eq!(
            w.rate_rms.unwrap(),
            (29.0 * 4.0 / 0.01 / 29.99f64).sqrt(),
            epsilon = 1e-6
        );
        assert_eq!(s.wheel_speed.applied, Variation::default());
        assert!(print_table(&m).contains("rad/s²"));
        // A window after the run has no intervals.
        let late = MetricsParams {
            smoothness_from: 100.0,
            ..MetricsParams::default()
        };
        let s = compute(&rows, &late, &[]).smoothness;
        assert_eq!(
            (s.from, s.steering.commanded),
            (100.0, Variation::default())
        );
    }

    #[test]
    fn metrics_serialise_with_flattened_windows() {
        let m = compute(&circle_rows(2000), &MetricsParams::default(), &[]);
        let v = serde_json::to_value(&m).unwrap();
        assert_eq!(v["radius_error_from"][0]["from"], 15.0);
        assert_eq!(v["radius_error_from"][0]["samples"], 500);
        assert!(v["center_error_from"].is_null());
        let back: Metrics = serde_json::from_value(v).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn table_is_aligned_and_has_units() {
        let mut rows = circle_rows(3000);
        for r in &mut rows {
            r.center_x = 0.01 * r.t;
            r.fit_center_x = r.center_x;
            r.fit_center_y = 0.1;
        }
        let m = compute(&rows, &MetricsParams::default(), &[20.0]);
        let table = print_table(&m);
        for needle in [
            "%",
            "1/m",
            "m/s",
            "rad/s",
            " s",
            "fitted-centre",
            "event at 20 s",
        ] {
            assert!(table.contains(needle), "{needle} missing in\n{table}");
        }
        // Every data row of an error block has its columns at the same character positions.
        let widths: Vec<usize> = table
            .lines()
            .filter(|l| l.starts_with("  from "))
            .map(|l| l.chars().count())
            .collect();
        assert!(widths.len() >= 6);
        assert!(widths.windows(2).all(|w| w[0] == w[1]), "{table}");
    }

    #[test]
    fn params_deserialise_with_defaults_and_reject_typos() {
        let p: MetricsParams = serde_json::from_str(r#"{"settle_band": 0.1}"#).unwrap();
        assert_eq!(p.from_times, vec![15.0, 20.0, 30.0]);
        assert_eq!(p.steady_from, None);
        assert!(serde_json::from_str::<MetricsParams>(r#"{"settle_bnad": 0.1}"#).is_err());
    }
}
