//! A scored suite as a table, a list of failures and files: `cases.csv` (one row per case and
//! limit: the worst value over the seeds), `runs.csv` (one row per run and limit),
//! `summary.json` (everything, each run's full metrics included) and `overview.svg` (every
//! case's worst value of every limit, green within it, red past it, grey without a value).
//!
//! Values are in each metric's own unit (radius errors as fractions) in the files, and in the
//! limit's display unit (`%`) in the table and the figure.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::score::{Limit, Score, Status};
use super::{CaseReport, GroupReport, Report};
use crate::plot::Area;
use crate::sweep;
use crate::{Error, Result};

/// The files [`write_all`] writes, in order.
pub const FILES: [&str; 4] = ["cases.csv", "runs.csv", "summary.json", "overview.svg"];

/// Counts of a report: runs and cases, all and passed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counts {
    /// Runs (case × seed) [-].
    pub runs: usize,
    /// Runs that passed every limit [-].
    pub passed_runs: usize,
    /// Cases [-].
    pub cases: usize,
    /// Cases whose every seed passed [-].
    pub passed_cases: usize,
}

impl Report {
    /// Its counts.
    #[must_use]
    pub fn counts(&self) -> Counts {
        let mut c = Counts {
            runs: 0,
            passed_runs: 0,
            cases: 0,
            passed_cases: 0,
        };
        for (_, case) in self.cases() {
            c.cases += 1;
            c.passed_cases += usize::from(case.passed());
            c.runs += case.runs.len();
            c.passed_runs += case.passed_runs();
        }
        c
    }
}

/// Percent of `part` in `whole`, 0 for an empty whole.
fn percent(part: usize, whole: usize) -> f64 {
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    let p = if whole == 0 {
        0.0
    } else {
        100.0 * part as f64 / whole as f64
    };
    p
}

/// Pads `text` to `width` characters (not bytes).
fn pad(text: &str, width: usize) -> String {
    let n = text.chars().count();
    format!("{text}{}", " ".repeat(width.saturating_sub(n)))
}

/// A worst score for the table: the value, marked `✗` when it fails.
fn cell(limit: &Limit, score: Option<&Score>) -> String {
    score.map_or_else(
        || "–".to_owned(),
        |s| {
            let text = limit.value_text(s);
            if s.passed() {
                text
            } else {
                format!("{text} ✗")
            }
        },
    )
}

/// The table: per group one row per case, with the seeds that passed and the worst value of
/// each limit over them (`✗` past the limit; `none` for a metric without value, `missing` for
/// one the metrics lack).
#[must_use]
pub fn format_table(report: &Report) -> String {
    let mut out = String::new();
    let c = report.counts();
    let _ = writeln!(
        out,
        "{}: {} cases, {} runs; passed {}/{} runs ({:.1} %), {}/{} cases on every seed",
        report.suite,
        c.cases,
        c.runs,
        c.passed_runs,
        c.runs,
        percent(c.passed_runs, c.runs),
        c.passed_cases,
        c.cases
    );
    for g in &report.groups {
        let duration = g
            .duration
            .map_or_else(String::new, |d| format!(", {d} s simulated"));
        let _ = writeln!(
            out,
            "\n{} ({} cases × {} seeds{duration}){}",
            g.name,
            g.cases.len(),
            g.seeds,
            if g.description.is_empty() {
                String::new()
            } else {
                format!(": {}", g.description)
            }
        );
        let mut header: Vec<String> = g.axes.clone();
        header.push("passed".into());
        header.extend(
            g.limits
                .iter()
                .map(|l| format!("{} {}", l.name, l.bound_text())),
        );
        let rows: Vec<Vec<String>> = g
            .cases
            .iter()
            .map(|case| {
                let mut row = case.labels.clone();
                row.push(format!("{}/{}", case.passed_runs(), case.runs.len()));
                row.extend(
                    g.limits
                        .iter()
                        .enumerate()
                        .map(|(i, l)| cell(l, case.worst.get(i))),
                );
                row
            })
            .collect();
        let widths: Vec<usize> = (0..header.len())
            .map(|i| {
                rows.iter()
                    .filter_map(|r| r.get(i))
                    .chain(header.get(i))
                    .map(|t| t.chars().count())
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        for row in std::iter::once(&header).chain(&rows) {
            let cells: Vec<String> = row.iter().zip(&widths).map(|(t, &w)| pad(t, w)).collect();
            let _ = writeln!(out, "  {}", cells.join("  ").trim_end());
        }
    }
    out
}

/// The failed cases, one line each: the seeds that failed and, per failing limit, the worst
/// value against the bound and how many seeds failed it (a missing metric says why). Empty when
/// everything passed.
#[must_use]
pub fn format_failures(report: &Report) -> String {
    let mut out = String::new();
    let c = report.counts();
    if c.passed_cases == c.cases {
        return out;
    }
    let _ = writeln!(
        out,
        "FAILED: {} of {} cases ({} of {} runs):",
        c.cases - c.passed_cases,
        c.cases,
        c.runs - c.passed_runs,
        c.runs
    );
    for (g, case) in report.cases().filter(|(_, c)| !c.passed()) {
        let failed_seeds: Vec<String> = case
            .runs
            .iter()
            .filter(|r| !r.passed())
            .map(|r| r.seed.to_string())
            .collect();
        let reasons: Vec<String> = g
            .limits
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let failing: Vec<&Score> = case
                    .runs
                    .iter()
                    .filter_map(|r| r.scores.get(i))
                    .filter(|s| !s.passed())
                    .collect();
                let worst = case.worst.get(i)?;
                if failing.is_empty() {
                    return None;
                }
                let worst_text = match worst.status {
                    Status::Fail | Status::Pass => {
                        format!("{} vs {}", l.value_text(worst), l.bound_text())
                    }
                    Status::NoValue => format!("none (needs {})", l.bound_text()),
                    Status::Missing => {
                        format!("missing: {} (needs {})", worst.note, l.bound_text())
                    }
                };
                Some(format!(
                    "{} {worst_text} on {}/{} seeds",
                    l.name,
                    failing.len(),
                    case.runs.len()
                ))
            })
            .collect();
        let label = if case.labels.is_empty() {
            String::new()
        } else {
            format!(" [{}]", case.label())
        };
        let _ = writeln!(
            out,
            "  {}{label} seeds {}: {}",
            g.name,
            failed_seeds.join(" "),
            reasons.join("; ")
        );
    }
    out
}

/// A number as the CSV writes it (shortest round trip), empty for `None`.
fn number(v: Option<f64>) -> String {
    sweep::cell(v)
}

fn status(s: Status) -> String {
    match s {
        Status::Pass => "pass",
        Status::Fail => "fail",
        Status::NoValue => "none",
        Status::Missing => "missing",
    }
    .into()
}

/// Writes [`FILES`] into `dir` (created if needed); returns their paths.
///
/// # Errors
/// [`Error::Io`], [`Error::Csv`] or [`Error::Plot`] naming the file.
pub fn write_all(report: &Report, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_owned(),
        source,
    })?;
    let header = |cols: &[&str]| cols.iter().map(|&c| c.to_owned()).collect::<Vec<_>>();
    let mut cases = Vec::new();
    let mut runs = Vec::new();
    for (g, case) in report.cases() {
        for (i, limit) in g.limits.iter().enumerate() {
            let Some(worst) = case.worst.get(i) else {
                continue;
            };
            let front = [
                g.name.clone(),
                case.index.to_string(),
                case.label(),
                limit.name.clone(),
                limit.metric.as_str().to_owned(),
            ];
            let mut row = front.to_vec();
            row.extend([
                number(limit.min),
                number(limit.max),
                number(worst.value),
                status(worst.status),
                case.passed_runs().to_string(),
                case.runs.len().to_string(),
            ]);
            cases.push(row);
            for run in &case.runs {
                let Some(score) = run.scores.get(i) else {
                    continue;
                };
                let mut row = front.to_vec();
                row.extend([
                    run.seed.to_string(),
                    number(score.value),
                    status(score.status),
                ]);
                runs.push(row);
            }
        }
    }
    let paths: Vec<PathBuf> = FILES.iter().map(|f| dir.join(f)).collect();
    let [cases_csv, runs_csv, json, svg] = paths.as_slice() else {
        return Ok(paths);
    };
    let front = ["group", "case", "label", "limit", "metric"];
    sweep::write_rows(
        &header(
            &[
                &front[..],
                &["min", "max", "worst", "status", "passed_runs", "runs"],
            ]
            .concat(),
        ),
        &cases,
        cases_csv,
    )?;
    sweep::write_rows(
        &header(&[&front[..], &["seed", "value", "status"]].concat()),
        &runs,
        runs_csv,
    )?;
    let text = serde_json::to_string_pretty(report).map_err(|e| Error::Io {
        path: json.clone(),
        source: e.into(),
    })?;
    crate::plot::write_file(json, &(text + "\n"))?;
    write_overview(report, svg)?;
    Ok(paths)
}

const ROW: i32 = 20;
const LABEL_WIDTH: i32 = 330;
const PASSED_WIDTH: i32 = 70;
const LIMIT_WIDTH: i32 = 190;
const MARGIN: i32 = 12;
const FONT: &str = "sans-serif";
const PASS: RGBColor = RGBColor(198, 233, 198);
const FAIL: RGBColor = RGBColor(244, 188, 188);
const NONE: RGBColor = RGBColor(221, 221, 221);
const HEADER: RGBColor = RGBColor(240, 240, 245);

/// The overview: per group a header, the limits as columns and one row per case; each cell
/// the worst value over the seeds, coloured by its status.
fn write_overview(report: &Report, path: &Path) -> Result<()> {
    let lines: i32 = report
        .groups
        .iter()
        .map(|g| 3 + i32::try_from(g.cases.len()).unwrap_or(i32::MAX / 2))
        .sum();
    let columns = report
        .groups
        .iter()
        .map(|g| g.limits.len())
        .max()
        .unwrap_or(0);
    let columns = i32::try_from(columns).unwrap_or(0);
    let width = 2 * MARGIN + LABEL_WIDTH + PASSED_WIDTH + columns * LIMIT_WIDTH;
    let height = 2 * MARGIN + 2 * ROW + lines * ROW;
    let size = (
        u32::try_from(width).unwrap_or(800),
        u32::try_from(height).unwrap_or(600),
    );
    let svg = crate::plot::render(size, path, |root| {
        let c = report.counts();
        let title = format!(
            "{}: {}/{} cases passed on every seed, {}/{} runs",
            report.suite, c.passed_cases, c.cases, c.passed_runs, c.runs
        );
        text(root, &title, (MARGIN, MARGIN), 18)?;
        let mut y = MARGIN + 2 * ROW;
        for g in &report.groups {
            draw_group(root, g, &mut y)?;
        }
        Ok(())
    })?;
    crate::plot::write_file(path, &svg)
}

fn text(area: &Area<'_>, s: &str, at: (i32, i32), size: u32) -> std::result::Result<(), String> {
    area.draw(&Text::new(s.to_owned(), at, (FONT, size).into_font()))
        .map_err(|e| e.to_string())
}

/// A box `w` wide at (`x`, `y`) [px], one row per line of text.
fn cell_box(
    area: &Area<'_>,
    (x, y): (i32, i32),
    w: i32,
    fill: RGBColor,
    lines: &[&str],
) -> std::result::Result<(), String> {
    let rows = i32::try_from(lines.len()).unwrap_or(1).max(1);
    area.draw(&Rectangle::new(
        [(x, y), (x + w - 2, y + rows * ROW - 2)],
        fill.filled(),
    ))
    .map_err(|e| e.to_string())?;
    let mut y = y;
    for line in lines {
        text(area, line, (x + 4, y + 3), 12)?;
        y += ROW;
    }
    Ok(())
}

fn draw_group(area: &Area<'_>, g: &GroupReport, y: &mut i32) -> std::result::Result<(), String> {
    let title = format!("{} ({} × {} seeds)", g.name, g.cases.len(), g.seeds);
    text(area, &title, (MARGIN, *y + 2), 14)?;
    *y += ROW;
    let x_limits = MARGIN + LABEL_WIDTH + PASSED_WIDTH;
    let axes = g.axes.join(", ");
    cell_box(area, (MARGIN, *y), LABEL_WIDTH, HEADER, &[&axes, ""])?;
    let passed = (MARGIN + LABEL_WIDTH, *y);
    cell_box(area, passed, PASSED_WIDTH, HEADER, &["passed", "seeds"])?;
    let mut x = x_limits;
    for l in &g.limits {
        let bound = l.bound_text();
        cell_box(area, (x, *y), LIMIT_WIDTH, HEADER, &[&l.name, &bound])?;
        x += LIMIT_WIDTH;
    }
    *y += 2 * ROW;
    for case in &g.cases {
        draw_case(area, g, case, *y)?;
        *y += ROW;
    }
    Ok(())
}

fn draw_case(
    area: &Area<'_>,
    g: &GroupReport,
    case: &CaseReport,
    y: i32,
) -> std::result::Result<(), String> {
    let fill = |passed: bool| if passed { PASS } else { FAIL };
    cell_box(area, (MARGIN, y), LABEL_WIDTH, HEADER, &[&case.label()])?;
    let passed = format!("{}/{}", case.passed_runs(), case.runs.len());
    cell_box(
        area,
        (MARGIN + LABEL_WIDTH, y),
        PASSED_WIDTH,
        fill(case.passed()),
        &[&passed],
    )?;
    let mut x = MARGIN + LABEL_WIDTH + PASSED_WIDTH;
    for (i, l) in g.limits.iter().enumerate() {
        let (colour, value) = match case.worst.get(i) {
            Some(s) => (
                match s.status {
                    Status::Pass => PASS,
                    Status::Fail => FAIL,
                    Status::NoValue | Status::Missing => NONE,
                },
                l.value_text(s),
            ),
            None => (NONE, "–".to_owned()),
        };
        cell_box(area, (x, y), LIMIT_WIDTH, colour, &[&value])?;
        x += LIMIT_WIDTH;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests")]

    use super::*;
    use crate::bench::RunReport;
    use crate::bench::score::{MetricPath, significant};

    fn limit(name: &str, metric: &str, max: f64, unit: &str) -> Limit {
        Limit {
            name: name.into(),
            metric: MetricPath::parse(metric).unwrap(),
            min: None,
            max: Some(max),
            unit: Some(unit.into()),
        }
    }

    /// A report of one group and two cases built by hand, each of two seeds.
    fn report() -> Report {
        let limits = vec![
            limit("settled", "beta_settling_time", 15.0, "s"),
            limit("radius", "radius_error_from[from=30].max", 0.01, "%"),
            limit("not yet", "steady.no_such_metric", 0.2, "rad/s"),
        ];
        let metrics = |settle: Option<f64>, radius: f64| {
            serde_json::json!({
                "beta_settling_time": settle,
                "radius_error_from": [{ "from": 30.0, "max": radius }],
                "steady": {},
            })
        };
        let case = |index: usize, label: &str, runs: Vec<(u64, serde_json::Value)>| {
            let runs: Vec<RunReport> = runs
                .into_iter()
                .map(|(seed, m)| RunReport {
                    seed,
                    scores: limits.iter().map(|l| l.score(&m)).collect(),
                    metrics: m,
                })
                .collect();
            let worst = limits
                .iter()
                .enumerate()
                .filter_map(|(i, l)| {
                    let s: Vec<Score> = runs.iter().map(|r| r.scores[i].clone()).collect();
                    l.worst(&s)
                })
                .collect();
            CaseReport {
                index,
                labels: vec![label.into()],
                assignments: Vec::new(),
                worst,
                runs,
            }
        };
        Report {
            suite: "hand".into(),
            file: PathBuf::from("hand.toml"),
            description: String::new(),
            groups: vec![GroupReport {
                name: "circles".into(),
                description: "by hand".into(),
                scenario: "inline".into(),
                duration: Some(60.0),
                seeds: 2,
                axes: vec!["radius".into()],
                limits: limits.clone(),
                cases: vec![
                    case(
                        0,
                        "5",
                        vec![
                            (1, metrics(Some(7.5), 0.004)),
                            (2, metrics(Some(9.0), 0.003)),
                        ],
                    ),
                    case(
                        1,
                        "20",
                        vec![(1, metrics(None, 0.02)), (2, metrics(Some(12.0), 0.005))],
                    ),
                ],
            }],
        }
    }

    #[test]
    fn the_table_shows_pass_counts_and_worst_values() {
        let r = report();
        let c = r.counts();
        assert_eq!(
            (c.cases, c.runs, c.passed_cases, c.passed_runs),
            (2, 4, 0, 0)
        );
        let table = format_table(&r);
        assert!(
            table.contains("hand: 2 cases, 4 runs; passed 0/4 runs"),
            "{table}"
        );
        assert!(table.contains("settled ≤ 15.0 s"), "{table}");
        let row = table
            .lines()
            .find(|l| l.trim_start().starts_with("20 "))
            .unwrap();
        assert!(row.contains("0/2"), "{row}");
        assert!(
            row.contains("none ✗") && row.contains("2.00 % ✗") && row.contains("missing ✗"),
            "{row}"
        );
        let row = table
            .lines()
            .find(|l| l.trim_start().starts_with("5 "))
            .unwrap();
        assert!(
            row.contains("9.00 s") && row.contains("0.400 %") && !row.contains("9.00 s ✗"),
            "{row}"
        );
        let failures = format_failures(&r);
        assert!(
            failures.starts_with("FAILED: 2 of 2 cases (4 of 4 runs)"),
            "{failures}"
        );
        assert!(failures.contains("circles [20] seeds 1 2"), "{failures}");
        assert!(
            failures.contains("settled none (needs ≤ 15.0 s) on 1/2 seeds"),
            "{failures}"
        );
        assert!(
            failures.contains("radius 2.00 % vs ≤ 1.00 % on 1/2 seeds"),
            "{failures}"
        );
        assert!(
            failures.contains("no `no_such_metric` in `steady`"),
            "{failures}"
        );
    }

    #[test]
    fn files_hold_every_case_and_run() {
        let dir = tempfile::tempdir().unwrap();
        let written = write_all(&report(), dir.path()).unwrap();
        assert_eq!(written.len(), FILES.len());
        let cases = std::fs::read_to_string(dir.path().join("cases.csv")).unwrap();
        assert_eq!(cases.lines().count(), 1 + 2 * 3);
        assert!(
            cases.starts_with(
                "group,case,label,limit,metric,min,max,worst,status,passed_runs,runs\n"
            )
        );
        assert!(
            cases
                .contains("circles,1,20,radius,radius_error_from[from=30].max,,0.01,0.02,fail,0,2"),
            "{cases}"
        );
        let runs = std::fs::read_to_string(dir.path().join("runs.csv")).unwrap();
        assert_eq!(runs.lines().count(), 1 + 2 * 2 * 3);
        assert!(
            runs.contains("circles,1,20,settled,beta_settling_time,1,,none"),
            "{runs}"
        );
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(
            json["groups"][0]["cases"][1]["worst"][0]["status"],
            "no_value"
        );
        assert_eq!(
            json["groups"][0]["limits"][1]["metric"],
            "radius_error_from[from=30].max"
        );
        let svg = std::fs::read_to_string(dir.path().join("overview.svg")).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("0/2") && svg.contains("missing"),
            "{svg}"
        );
    }

    #[test]
    fn a_passing_report_lists_no_failures() {
        let mut r = report();
        r.groups[0].cases.truncate(1);
        r.groups[0].limits.truncate(2);
        for case in &mut r.groups[0].cases {
            case.worst.truncate(2);
            for run in &mut case.runs {
                run.scores.truncate(2);
            }
        }
        assert!(r.passed());
        assert_eq!(format_failures(&r), "");
        assert_eq!(significant(0.5, 3), "0.500");
    }
}
