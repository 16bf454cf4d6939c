//! The suite file as written, and its validation into a [`Suite`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::score::{Limit, MetricPath};
use super::{Axis, BenchError, Group, Level, Suite};
use crate::sweep::{Assignments, Base};
use drift_io::scenario::ScenarioError;

/// A suite file as written (see `suites/README.md`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFile {
    name: Option<String>,
    #[serde(default)]
    description: String,
    seeds: Option<usize>,
    #[serde(default)]
    limits: Vec<LimitFile>,
    #[serde(default)]
    group: Vec<GroupFile>,
    /// Another suite this one reduces: its groups, with `seeds` and the values in `keep`.
    reduces: Option<PathBuf>,
    /// Per group, per axis name, the labels of the values a reduced suite keeps.
    keep: Option<BTreeMap<String, BTreeMap<String, Vec<String>>>>,
}

/// A `[[group]]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GroupFile {
    name: String,
    #[serde(default)]
    description: String,
    scenario: toml::Value,
    seeds: Option<usize>,
    #[serde(default)]
    set: toml::Table,
    #[serde(default)]
    axes: Vec<AxisFile>,
    #[serde(default)]
    limits: Vec<LimitFile>,
}

/// An axis as written: `key` + `values`, `keys` + `values` (tuples) or `variants`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    name: Option<String>,
    key: Option<String>,
    keys: Option<Vec<String>>,
    values: Option<Vec<toml::Value>>,
    labels: Option<Vec<String>>,
    variants: Option<Vec<VariantFile>>,
}

/// A named variant as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VariantFile {
    label: String,
    set: toml::Table,
}

/// A limit as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LimitFile {
    metric: String,
    name: Option<String>,
    min: Option<f64>,
    max: Option<f64>,
    unit: Option<String>,
}

/// Loads and validates the suite at `path`: its groups' base scenarios are loaded (relative
/// to the suite's folder), its keys, axes and limits checked. The cases themselves are
/// validated by [`super::prepare`].
pub(super) fn load(path: &Path, only: &[String]) -> Result<Suite, BenchError> {
    load_at(path, only, true)
}

/// [`load`], where `may_reduce` tells whether the suite may reduce another (only one level).
fn load_at(path: &Path, only: &[String], may_reduce: bool) -> Result<Suite, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        BenchError::Suite(ScenarioError {
            path: path.to_owned(),
            line: None,
            message: e.to_string(),
        })
    })?;
    let file: SuiteFile = toml::from_str(&text)
        .map_err(|e| BenchError::Suite(ScenarioError::from_toml(path, &text, &e)))?;
    let at = |key: &str, message: String| {
        BenchError::Suite(ScenarioError::at_key(path, &text, key, message))
    };
    if file.seeds == Some(0) {
        return Err(at("seeds", "`seeds` = 0: must be >= 1".into()));
    }
    let dir = path.parent().unwrap_or(Path::new(""));
    if let Some(reduced) = &file.reduces {
        if !(file.group.is_empty() && file.limits.is_empty()) {
            return Err(at(
                "reduces",
                "a suite that `reduces` another has no `group` or `limits` of its own".into(),
            ));
        }
        if !may_reduce {
            return Err(at(
                "reduces",
                "a suite that another one reduces cannot reduce a third".into(),
            ));
        }
        let base = load_at(&dir.join(reduced), only, false)?;
        return reduce(path, &text, file, base);
    }
    if file.keep.is_some() {
        return Err(at(
            "keep",
            "`keep` needs `reduces` (the suite it reduces)".into(),
        ));
    }
    if file.group.is_empty() {
        return Err(at("group", "the suite has no `[[group]]`".into()));
    }
    let suite_limits = limits(&file.limits, "limits", &at)?;
    let names: Vec<String> = file
        .group
        .iter()
        .map(|g| g.name.trim().to_owned())
        .collect();
    if let Some(name) = only.iter().find(|n| !names.contains(n)) {
        return Err(BenchError::UnknownGroup {
            name: name.clone(),
            path: path.to_owned(),
            groups: names.join(", "),
        });
    }
    let mut other_groups = Vec::new();
    let mut groups: Vec<Group> = Vec::with_capacity(file.group.len());
    for (i, g) in file.group.into_iter().enumerate() {
        let name = g.name.trim().to_owned();
        if name.is_empty() || names.get(..i).is_some_and(|before| before.contains(&name)) {
            return Err(at(
                &format!("group.{i}.name"),
                format!("group `name` = \"{name}\": must be non-empty and unique"),
            ));
        }
        if !only.is_empty() && !only.contains(&name) {
            other_groups.push(name);
            continue;
        }
        // Errors inside a group name it; the line is the group's `name`.
        let line = text
            .lines()
            .position(|l| l.trim_start().starts_with("name") && l.contains(&format!("\"{name}\"")))
            .map(|i| i + 1);
        let fail = |message: String| {
            BenchError::Suite(ScenarioError {
                path: path.to_owned(),
                line,
                message: format!("group `{name}`: {message}"),
            })
        };
        let seeds = g.seeds.or(file.seeds).unwrap_or(1);
        if seeds == 0 {
            return Err(fail("`seeds` = 0: must be >= 1".into()));
        }
        let (scenario, inline, base) = match &g.scenario {
            toml::Value::String(file) => {
                let scenario_path = dir.join(file);
                let base =
                    Base::load(&scenario_path, None).map_err(|source| BenchError::Group {
                        suite: path.to_owned(),
                        group: name.clone(),
                        source: Box::new(source),
                    })?;
                (file.clone(), false, base)
            }
            toml::Value::Table(table) => {
                let text = toml::to_string(table).map_err(|e| fail(e.to_string()))?;
                let label = inline_label(path, &name);
                let base = Base::parse(text, &label, None).map_err(|source| BenchError::Group {
                    suite: path.to_owned(),
                    group: name.clone(),
                    source: Box::new(super::without_line(source)),
                })?;
                ("inline".to_owned(), true, base)
            }
            other => {
                return Err(fail(format!(
                    "`scenario` = {other}: must be a path (a string) or an inline scenario table"
                )));
            }
        };
        let set = flatten(&g.set).map_err(|m| fail(format!("`set`: {m}")))?;
        let axes = g
            .axes
            .iter()
            .enumerate()
            .map(|(i, a)| axis(a).map_err(|m| fail(format!("axis {}: {m}", i + 1))))
            .collect::<Result<Vec<_>, _>>()?;
        let mut group_limits = limits(&g.limits, "limits", &|_, m| fail(m))?;
        group_limits.extend(suite_limits.iter().cloned());
        if group_limits.is_empty() {
            return Err(fail(
                "no limits: add `limits` to the group or the suite".into(),
            ));
        }
        groups.push(Group {
            name,
            description: g.description,
            scenario,
            inline,
            base,
            seeds,
            set,
            axes,
            limits: group_limits,
        });
    }
    Ok(Suite {
        name: file.name.unwrap_or_else(|| stem(path)),
        other_groups,
        path: path.to_owned(),
        description: file.description,
        groups,
    })
}

/// The suite `base` reduced by `file`, at `path` with contents `text`: its name and
/// description, its `seeds` for every group, and in each group named in its `keep` only the
/// values of the named axes whose labels it lists.
fn reduce(path: &Path, text: &str, file: SuiteFile, mut base: Suite) -> Result<Suite, BenchError> {
    let at = |key: &str, message: String| {
        BenchError::Suite(ScenarioError::at_key(path, text, key, message))
    };
    for (group_name, axes) in file.keep.unwrap_or_default() {
        if base.other_groups.contains(&group_name) {
            continue;
        }
        let names: Vec<&str> = base.groups.iter().map(|g| g.name.as_str()).collect();
        let all = names.join(", ");
        let group = base
            .groups
            .iter_mut()
            .find(|g| g.name == group_name)
            .ok_or_else(|| {
                at(
                    &format!("keep.{group_name}"),
                    format!(
                        "`keep`: no group `{group_name}` in the reduced suite (its groups: {all})"
                    ),
                )
            })?;
        for (axis_name, labels) in axes {
            let axis_names: Vec<String> = group
                .axes
                .iter()
                .map(|a| format!("\"{}\"", a.name))
                .collect();
            let axis = group
                .axes
                .iter_mut()
                .find(|a| a.name == axis_name)
                .ok_or_else(|| {
                    at(
                        &format!("keep.{group_name}"),
                        format!(
                            "`keep.{group_name}`: no axis \"{axis_name}\" (its axes: {})",
                            axis_names.join(", ")
                        ),
                    )
                })?;
            if let Some(label) = labels
                .iter()
                .find(|l| !axis.levels.iter().any(|v| &v.label == *l))
            {
                let known: Vec<&str> = axis.levels.iter().map(|v| v.label.as_str()).collect();
                return Err(at(
                    &format!("keep.{group_name}"),
                    format!(
                        "`keep.{group_name}`: axis \"{axis_name}\" has no value labelled \"{label}\" \
                         (its labels: {})",
                        known.join(", ")
                    ),
                ));
            }
            if labels.is_empty() {
                return Err(at(
                    &format!("keep.{group_name}"),
                    format!("`keep.{group_name}`: axis \"{axis_name}\" keeps nothing"),
                ));
            }
            axis.levels.retain(|v| labels.contains(&v.label));
        }
    }
    if let Some(n) = file.seeds {
        for g in &mut base.groups {
            g.seeds = n;
        }
    }
    base.name = file.name.unwrap_or_else(|| stem(path));
    base.description = file.description;
    base.path = path.to_owned();
    Ok(base)
}

/// The file's stem, the default suite name.
fn stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "suite".into(), |s| s.to_string_lossy().into_owned())
}

/// What an inline scenario is called in errors: the suite file and the group.
fn inline_label(suite: &Path, group: &str) -> PathBuf {
    PathBuf::from(format!(
        "{} (group `{group}`, inline scenario)",
        suite.display()
    ))
}

/// The validated limits of `list`; `key` names the list in errors.
fn limits(
    list: &[LimitFile],
    key: &str,
    fail: &dyn Fn(&str, String) -> BenchError,
) -> Result<Vec<Limit>, BenchError> {
    list.iter()
        .map(|l| {
            let metric = MetricPath::parse(&l.metric).map_err(|m| fail(key, m))?;
            let finite = |v: Option<f64>| v.is_none_or(f64::is_finite);
            let ordered = match (l.min, l.max) {
                (Some(lo), Some(hi)) => lo <= hi,
                (None, None) => false,
                _ => true,
            };
            if !(finite(l.min) && finite(l.max) && ordered) {
                return Err(fail(
                    key,
                    format!(
                        "limit on `{}`: needs `max`, `min` or both, finite, with min <= max \
                         (min = {:?}, max = {:?})",
                        l.metric, l.min, l.max
                    ),
                ));
            }
            Ok(Limit {
                name: l.name.clone().unwrap_or_else(|| metric.as_str().to_owned()),
                metric,
                min: l.min,
                max: l.max,
                unit: l.unit.clone(),
            })
        })
        .collect()
}

/// Checks a dotted key of the scenario document: non-empty parts, and not `seed` (the noise
/// seeds are the group's `seeds`).
fn check_key(key: &str) -> Result<(), String> {
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(format!("`{key}` is not a dotted key"));
    }
    if key == "seed" {
        return Err(
            "`seed` cannot be set or varied: the noise seeds are the `seeds` count, from the \
             scenario's `seed` on"
                .into(),
        );
    }
    Ok(())
}

/// The assignments of a `set` table: tables are walked to their leaves, so that
/// `initial.vx = 0.0` (or `{ initial = { vx = 0.0 } }`) sets one key and keeps the others of
/// `[initial]`; any other value (an array included) is assigned whole.
fn flatten(table: &toml::Table) -> Result<Assignments, String> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut Assignments) -> Result<(), String> {
        for (key, value) in table {
            let full = if prefix.is_empty() {
                key.clone()
            } else {
                format!("{prefix}.{key}")
            };
            match value {
                toml::Value::Table(inner) if !inner.is_empty() => walk(&full, inner, out)?,
                other => {
                    check_key(&full)?;
                    out.push((full, other.clone()));
                }
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk("", table, &mut out)?;
    Ok(out)
}

/// A value as a level's default label: strings bare, tables and arrays as TOML.
fn label_of(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Array(items) => {
            let parts: Vec<String> = items.iter().map(label_of).collect();
            parts.join(", ")
        }
        other => other.to_string(),
    }
}

/// Validates one axis.
fn axis(a: &AxisFile) -> Result<Axis, String> {
    let levels: Vec<Level> = match (&a.key, &a.keys, &a.values, &a.variants) {
        (Some(key), None, Some(values), None) => {
            check_key(key)?;
            values
                .iter()
                .map(|v| Level {
                    label: label_of(v),
                    assignments: vec![(key.clone(), v.clone())],
                })
                .collect()
        }
        (None, Some(keys), Some(values), None) => {
            if keys.is_empty() {
                return Err("`keys` is empty".into());
            }
            for key in keys {
                check_key(key)?;
            }
            values
                .iter()
                .map(|v| match v {
                    toml::Value::Array(items) if items.len() == keys.len() => Ok(Level {
                        label: label_of(v),
                        assignments: keys.iter().cloned().zip(items.iter().cloned()).collect(),
                    }),
                    other => Err(format!(
                        "value {other}: with `keys` = {keys:?} each value is an array of {} \
                         values, one per key",
                        keys.len()
                    )),
                })
                .collect::<Result<_, _>>()?
        }
        (None, None, None, Some(variants)) => {
            if a.labels.is_some() {
                return Err("`labels` go with `values`; a variant has its own `label`".into());
            }
            variants
                .iter()
                .map(|v| {
                    let assignments =
                        flatten(&v.set).map_err(|m| format!("variant `{}`: {m}", v.label))?;
                    if assignments.is_empty() {
                        return Err(format!("variant `{}` sets nothing", v.label));
                    }
                    Ok(Level {
                        label: v.label.clone(),
                        assignments,
                    })
                })
                .collect::<Result<_, _>>()?
        }
        _ => {
            return Err(
                "needs exactly one of `key` with `values`, `keys` with `values`, or `variants`"
                    .into(),
            );
        }
    };
    if levels.is_empty() {
        return Err("no values".into());
    }
    let mut levels = levels;
    if let Some(labels) = &a.labels {
        if labels.len() != levels.len() {
            return Err(format!(
                "{} `labels` for {} values",
                labels.len(),
                levels.len()
            ));
        }
        for (level, label) in levels.iter_mut().zip(labels) {
            level.label.clone_from(label);
        }
    }
    let name = a.name.clone().unwrap_or_else(|| match (&a.key, &a.keys) {
        (Some(key), _) => key.clone(),
        (_, Some(keys)) => keys.join(" + "),
        _ => "variant".into(),
    });
    Ok(Axis { name, levels })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests")]

    use super::*;

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn set_tables_are_walked_to_their_leaves() {
        let t = table(
            "duration = 60.0\ninitial.vx = 0.0\n\"metrics.from_times\" = [30.0]\n\
             ground = { tire = { kind = \"ice\" } }\n",
        );
        let a = flatten(&t).unwrap();
        let keys: Vec<&str> = a.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(
            keys,
            [
                "duration",
                "ground.tire.kind",
                "initial.vx",
                "metrics.from_times"
            ]
        );
        assert!(flatten(&table("seed = 3")).unwrap_err().contains("seeds"));
        assert!(flatten(&table("\"a..b\" = 1")).is_err());
    }

    fn axis_of(text: &str) -> Result<Axis, String> {
        axis(&toml::from_str::<AxisFile>(text).unwrap())
    }

    #[test]
    fn axes_are_single_keys_linked_keys_or_named_variants() {
        let a = axis_of("key = \"task.radius\"\nvalues = [5, 7.5]").unwrap();
        assert_eq!(a.name, "task.radius");
        assert_eq!(a.levels[1].label, "7.5");
        assert_eq!(
            a.levels[1].assignments,
            vec![("task.radius".to_owned(), toml::Value::Float(7.5))]
        );
        let a = axis_of(
            "name = \"R\"\nkeys = [\"task.radius\", \"initial.y\"]\nvalues = [[5.0, -6.0]]\n\
             labels = [\"5 m\"]",
        )
        .unwrap();
        assert_eq!(a.levels[0].label, "5 m");
        assert_eq!(a.levels[0].assignments.len(), 2);
        assert_eq!(a.levels[0].assignments[1].0, "initial.y");
        let a = axis_of(
            "name = \"start\"\nvariants = [{ label = \"rest\", set = { initial = { vx = 0.0 } } }]",
        )
        .unwrap();
        assert_eq!(a.levels[0].label, "rest");
        assert_eq!(a.levels[0].assignments[0].0, "initial.vx");
        for (text, needle) in [
            ("key = \"a\"", "exactly one"),
            ("key = \"a\"\nkeys = [\"b\"]\nvalues = [1]", "exactly one"),
            ("key = \"a\"\nvalues = []", "no values"),
            ("keys = [\"a\", \"b\"]\nvalues = [[1]]", "array of 2"),
            (
                "key = \"a\"\nvalues = [1, 2]\nlabels = [\"x\"]",
                "1 `labels` for 2",
            ),
            ("key = \"seed\"\nvalues = [1]", "noise seeds"),
            ("variants = [{ label = \"x\", set = {} }]", "sets nothing"),
        ] {
            let err = axis_of(text).unwrap_err();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }
}
