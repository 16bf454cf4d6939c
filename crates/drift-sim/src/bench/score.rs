//! Limits and scoring: a limit names a metric of `metrics.json` by its path and bounds it.
//!
//! A metric path walks the JSON of [`Metrics`](crate::metrics::Metrics): fields separated by
//! `.`, an array element by its index (`events[0]` or `events.0`) or by the value of one of its
//! fields (`radius_error_from[from=30]`, the window that starts at 30 s). So any metric, also one
//! added later, can be limited without code: `radius_error_from[from=30].max`,
//! `events[0].radius_recovery_time`, `steady.speed.mean`.
//!
//! A run's value of a limit is a number (within or outside the bounds), `null` in the metrics
//! (the metric has no value in this run, e.g. β never settled: a failure) or missing (the path
//! is not in the metrics at all, e.g. a metric this build does not compute: a failure that says
//! which part of the path was not found).

use std::fmt;

use serde::Serialize;

/// One step of a [`MetricPath`].
#[derive(Debug, Clone, PartialEq)]
enum Step {
    /// A field of an object.
    Field(String),
    /// An element of an array, from 0.
    Index(usize),
    /// The first element of an array whose `field` equals `value`.
    Select { field: String, value: f64 },
}

impl fmt::Display for Step {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Field(name) => write!(f, "`{name}`"),
            Self::Index(i) => write!(f, "element {i}"),
            Self::Select { field, value } => write!(f, "the element with {field} = {value}"),
        }
    }
}

/// A path to one number of `metrics.json`, such as `radius_error_from[from=30].max`.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricPath {
    text: String,
    steps: Vec<Step>,
}

impl MetricPath {
    /// Parses `name(.name | [index] | [field=number])*`; a name of digits only is an index.
    ///
    /// # Errors
    /// A message naming the path and what is wrong in it.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("metric `{text}`: {why}");
        let is_name = |c: char| c.is_ascii_alphanumeric() || c == '_';
        let mut steps = Vec::new();
        let mut rest = text.trim();
        if rest.is_empty() {
            return Err(bad("empty path"));
        }
        loop {
            let end = rest.find(|c| !is_name(c)).unwrap_or(rest.len());
            let (name, tail) = rest.split_at(end);
            if name.is_empty() {
                return Err(bad("expected a field name"));
            }
            steps.push(match name.parse::<usize>() {
                Ok(i) => Step::Index(i),
                Err(_) => Step::Field(name.to_owned()),
            });
            rest = tail;
            while let Some(inner) = rest.strip_prefix('[') {
                let close = inner.find(']').ok_or_else(|| bad("`[` without `]`"))?;
                let selector = inner[..close].trim();
                steps.push(match selector.split_once('=') {
                    Some((field, value)) => {
                        let field = field.trim();
                        if field.is_empty() || !field.chars().all(is_name) {
                            return Err(bad(&format!("`[{selector}]`: `{field}` is not a field")));
                        }
                        let value = value.trim().parse::<f64>().ok().filter(|v| v.is_finite());
                        Step::Select {
                            field: field.to_owned(),
                            value: value.ok_or_else(|| {
                                bad(&format!("`[{selector}]`: the value is not a finite number"))
                            })?,
                        }
                    }
                    None => Step::Index(selector.parse().map_err(|_| {
                        bad(&format!(
                            "`[{selector}]` is neither an index nor `field=number`"
                        ))
                    })?),
                });
                rest = &inner[close + 1..];
            }
            if rest.is_empty() {
                break;
            }
            rest = rest
                .strip_prefix('.')
                .ok_or_else(|| bad(&format!("unexpected `{rest}`")))?;
        }
        Ok(Self {
            text: text.trim().to_owned(),
            steps,
        })
    }

    /// The path as written.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The value at the path in `metrics` (the JSON of a run's metrics).
    #[must_use]
    pub fn lookup(&self, metrics: &serde_json::Value) -> Lookup {
        let mut node = metrics;
        for (depth, step) in self.steps.iter().enumerate() {
            if node.is_null() {
                return Lookup::Null;
            }
            let next = match (step, node) {
                (Step::Field(name), serde_json::Value::Object(map)) => map.get(name),
                (Step::Index(i), serde_json::Value::Array(items)) => items.get(*i),
                (Step::Select { field, value }, serde_json::Value::Array(items)) => {
                    items.iter().find(|item| {
                        item.get(field).and_then(serde_json::Value::as_f64) == Some(*value)
                    })
                }
                _ => None,
            };
            match next {
                Some(n) => node = n,
                None => {
                    let within = if depth == 0 {
                        "the metrics".to_owned()
                    } else {
                        let parent: Vec<String> = self.steps[..depth]
                            .iter()
                            .map(ToString::to_string)
                            .collect();
                        parent.join(" of ")
                    };
                    return Lookup::Missing(format!("no {step} in {within}"));
                }
            }
        }
        match node {
            serde_json::Value::Null => Lookup::Null,
            serde_json::Value::Number(n) => n
                .as_f64()
                .map_or_else(|| Lookup::Missing("not a number".into()), Lookup::Number),
            other => Lookup::Missing(format!("not a number but {other}")),
        }
    }
}

impl Serialize for MetricPath {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.text)
    }
}

/// What a [`MetricPath`] finds in a run's metrics.
#[derive(Debug, Clone, PartialEq)]
pub enum Lookup {
    /// A number (in the metric's unit).
    Number(f64),
    /// `null`: the metric has no value in this run.
    Null,
    /// The path is not in the metrics; why.
    Missing(String),
}

/// A bound on one metric.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Limit {
    /// Short name for tables (default: the metric path).
    pub name: String,
    /// The metric.
    pub metric: MetricPath,
    /// Smallest passing value (the metric's unit), if bounded below.
    pub min: Option<f64>,
    /// Largest passing value (the metric's unit), if bounded above.
    pub max: Option<f64>,
    /// Unit for display only: `"%"` shows a fraction [-] in percent; any other text is
    /// appended to the value as it is.
    pub unit: Option<String>,
}

/// The outcome of one limit in one run, or its worst over several runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Within the bounds.
    Pass,
    /// Outside the bounds.
    Fail,
    /// The metric is `null` in the run (e.g. β never settled).
    NoValue,
    /// The metric is not in the run's metrics at all.
    Missing,
}

/// A limit's value and status in a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Score {
    /// The value (the metric's unit), when it is a number.
    pub value: Option<f64>,
    /// Whether it passes.
    pub status: Status,
    /// Why a metric is missing; empty otherwise.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub note: String,
}

impl Score {
    /// Whether the limit passed.
    #[must_use]
    pub fn passed(&self) -> bool {
        self.status == Status::Pass
    }
}

impl Limit {
    /// Scores the run whose metrics JSON is `metrics`.
    #[must_use]
    pub fn score(&self, metrics: &serde_json::Value) -> Score {
        let (value, status, note) = match self.metric.lookup(metrics) {
            Lookup::Number(v) => {
                let ok = self.min.is_none_or(|lo| v >= lo) && self.max.is_none_or(|hi| v <= hi);
                (
                    Some(v),
                    if ok { Status::Pass } else { Status::Fail },
                    String::new(),
                )
            }
            Lookup::Null => (None, Status::NoValue, String::new()),
            Lookup::Missing(why) => (None, Status::Missing, why),
        };
        Score {
            value,
            status,
            note,
        }
    }

    /// The worst of `scores` (one limit over several runs): a missing metric before a null one
    /// before a number; among numbers the one farthest past (or nearest to) the bound: the
    /// largest for an upper bound, else the smallest. `None` for no scores.
    #[must_use]
    pub fn worst(&self, scores: &[Score]) -> Option<Score> {
        let upper = self.max.is_some();
        scores
            .iter()
            .max_by(|a, b| {
                let status = match (a.status, b.status) {
                    (Status::Pass | Status::Fail, Status::Pass | Status::Fail) => {
                        std::cmp::Ordering::Equal
                    }
                    (x, y) => x.cmp(&y),
                };
                status.then_with(|| match (a.value, b.value) {
                    (Some(x), Some(y)) if upper => x.total_cmp(&y),
                    (Some(x), Some(y)) => y.total_cmp(&x),
                    _ => std::cmp::Ordering::Equal,
                })
            })
            .cloned()
    }

    /// The bounds for display: `≤ 1 %`, `≥ 2 m/s`, `in [a, b] rad`.
    #[must_use]
    pub fn bound_text(&self) -> String {
        match (self.min, self.max) {
            (None, Some(hi)) => format!("≤ {}", self.show(hi)),
            (Some(lo), None) => format!("≥ {}", self.show(lo)),
            (Some(lo), Some(hi)) => format!("in [{}, {}]", self.number(lo), self.show(hi)),
            (None, None) => "any".into(),
        }
    }

    /// A score's value for display: the number in the limit's unit, or `none`/`missing`.
    #[must_use]
    pub fn value_text(&self, score: &Score) -> String {
        match (score.status, score.value) {
            (Status::Missing, _) => "missing".into(),
            (_, None) => "none".into(),
            (_, Some(v)) => self.show(v),
        }
    }

    /// `v` with three significant digits, in percent for the unit `%`, without the unit.
    fn number(&self, v: f64) -> String {
        let v = if self.unit.as_deref() == Some("%") {
            100.0 * v
        } else {
            v
        };
        significant(v, 3)
    }

    /// [`number`](Self::number) with the unit.
    fn show(&self, v: f64) -> String {
        match &self.unit {
            Some(unit) => format!("{} {unit}", self.number(v)),
            None => self.number(v),
        }
    }
}

/// `v` with `digits` significant digits (at least the integer part), plain notation.
#[must_use]
pub fn significant(v: f64, digits: i32) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a small decimal count, clamped to 0..=9"
    )]
    let decimals = (digits - 1 - v.abs().log10().floor() as i32).clamp(0, 9) as usize;
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests")]

    use super::*;
    use crate::metrics::{self, Metrics, MetricsParams};

    fn limit(metric: &str, min: Option<f64>, max: Option<f64>) -> Limit {
        Limit {
            name: metric.into(),
            metric: MetricPath::parse(metric).unwrap(),
            min,
            max,
            unit: None,
        }
    }

    #[test]
    fn paths_parse_fields_indices_and_selectors() {
        let p = MetricPath::parse("radius_error_from[from=7.5].max").unwrap();
        assert_eq!(
            p.steps,
            vec![
                Step::Field("radius_error_from".into()),
                Step::Select {
                    field: "from".into(),
                    value: 7.5
                },
                Step::Field("max".into()),
            ]
        );
        let a = MetricPath::parse("events[0].radius_error.max").unwrap();
        let b = MetricPath::parse("events.0.radius_error.max").unwrap();
        assert_eq!(a.steps, b.steps);
        for bad in [
            "",
            "a..b",
            "a.",
            ".a",
            "a[0",
            "a[x]",
            "a[from=x]",
            "a[=1]",
            "a b",
            "a[0]b",
        ] {
            let err = MetricPath::parse(bad).unwrap_err();
            assert!(err.contains("metric `"), "{bad}: {err}");
        }
    }

    /// Metrics of a hand-made run: β settles at 4 s, radius errors known per window.
    fn hand_metrics() -> serde_json::Value {
        let mut m = metrics::compute(&[], &MetricsParams::default(), &[200.0]);
        m.beta_settling_time = Some(4.0);
        m.sideslip_abs_max = Some(1.3);
        m.radius_error_from[2].stats.max = Some(0.012); // from 30 s
        m.events[0].radius_error.max = Some(0.25);
        m.events[0].radius_recovery_time = None;
        serde_json::to_value::<&Metrics>(&m).unwrap()
    }

    #[test]
    fn limits_score_numbers_nulls_and_missing_metrics() {
        let m = hand_metrics();
        let score = |l: &Limit| l.score(&m);
        assert_eq!(
            score(&limit("beta_settling_time", None, Some(15.0))),
            Score {
                value: Some(4.0),
                status: Status::Pass,
                note: String::new()
            }
        );
        assert_eq!(
            score(&limit("beta_settling_time", None, Some(3.0))).status,
            Status::Fail
        );
        assert_eq!(
            score(&limit("beta_settling_time", Some(5.0), None)).status,
            Status::Fail
        );
        assert_eq!(
            score(&limit("beta_settling_time", Some(4.0), Some(4.0))).status,
            Status::Pass
        );
        let r = score(&limit("radius_error_from[from=30].max", None, Some(0.01)));
        assert_eq!((r.value, r.status), (Some(0.012), Status::Fail));
        assert!(score(&limit("events[0].radius_error.max", None, Some(0.3))).passed());
        // Never recovered: null, a failure whatever the bound.
        let r = score(&limit("events[0].radius_recovery_time", None, Some(20.0)));
        assert_eq!((r.value, r.status), (None, Status::NoValue));
        // An empty window's max is null too.
        let r = score(&limit("radius_error_from[from=15].max", None, Some(1.0)));
        assert_eq!(r.status, Status::NoValue);
        // Not computed at all: missing, saying where the path broke off.
        let r = score(&limit("steady.no_such_metric", None, Some(0.2)));
        assert_eq!(r.status, Status::Missing);
        assert!(
            r.note.contains("`no_such_metric`") && r.note.contains("`steady`"),
            "{}",
            r.note
        );
        let r = score(&limit("radius_error_from[from=45].max", None, Some(0.01)));
        assert_eq!(r.status, Status::Missing);
        assert!(r.note.contains("from = 45"), "{}", r.note);
        assert_eq!(
            score(&limit("events[3].t", None, None)).status,
            Status::Missing
        );
        assert_eq!(
            score(&limit("center_moves", None, None)).status,
            Status::Missing
        );
        assert_eq!(
            score(&limit("radius_error", None, None)).status,
            Status::Missing
        );
    }

    #[test]
    fn the_worst_score_is_missing_then_null_then_the_farthest_value() {
        let s = |value: Option<f64>, status| Score {
            value,
            status,
            note: String::new(),
        };
        let upper = limit("x", None, Some(1.0));
        let lower = limit("x", Some(1.0), None);
        let numbers = [
            s(Some(0.5), Status::Pass),
            s(Some(2.0), Status::Fail),
            s(Some(0.1), Status::Pass),
        ];
        assert_eq!(upper.worst(&numbers).unwrap().value, Some(2.0));
        assert_eq!(lower.worst(&numbers).unwrap().value, Some(0.1));
        let mut with_null = numbers.to_vec();
        with_null.push(s(None, Status::NoValue));
        assert_eq!(upper.worst(&with_null).unwrap().status, Status::NoValue);
        with_null.insert(0, s(None, Status::Missing));
        assert_eq!(upper.worst(&with_null).unwrap().status, Status::Missing);
        assert_eq!(upper.worst(&[]), None);
    }

    #[test]
    fn values_show_in_the_limits_unit() {
        let mut l = limit("radius_error_from[from=30].max", None, Some(0.01));
        l.unit = Some("%".into());
        assert_eq!(l.bound_text(), "≤ 1.00 %");
        let score = l.score(&hand_metrics());
        assert_eq!(l.value_text(&score), "1.20 %");
        let mut t = limit("beta_settling_time", Some(1.0), Some(15.0));
        t.unit = Some("s".into());
        assert_eq!(t.bound_text(), "in [1.00, 15.0 s]");
        assert_eq!(significant(123.456, 3), "123");
        assert_eq!(significant(0.004_21, 3), "0.00421");
        assert_eq!(significant(-7.0, 3), "-7.00");
        assert_eq!(significant(0.0, 3), "0");
    }
}
