//! The paper's four panels of a run, as SVG: (a) sideslip β against β_ref, (b) estimated and
//! target curvature, (c) the trajectory with the reference circle and heading arrows, (d) the
//! radius error in percent; and the actuation: the commanded and applied steering and wheel
//! speed.
//!
//! [`write_panels`] writes `beta.svg`, `kappa.svg`, `trajectory.svg`, `radius_error.svg`,
//! `panels.svg` (all four, 2 × 2) and `actuators.svg` (steering above wheel speed). Plotters' SVG backend writes text as `<text>` elements and
//! estimates its size without fonts, so no font files or system libraries are needed (the
//! crate enables only plotters' `svg_backend` and `line_series` features).
//!
//! Series are decimated to at most [`MAX_POINTS`] points by keeping each bucket's minimum and
//! maximum (so peaks survive); NaN samples break a line instead of being drawn. Axis ranges
//! ignore NaN; the curvature panel's range uses the 1st–99th percentile of κ̂ (and all of
//! κ_ref), so that the first noisy fits do not flatten the plot, and lines are clipped to it.
//! The trajectory panel has equal scales on x and y.

use std::fmt::Display;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::{Error, Result};
use drift_io::trace::TraceRow;

/// Most points drawn per series.
pub const MAX_POINTS: usize = 3000;

/// Half-width of the sideslip band drawn around β_ref \[rad\] (the default settling band).
pub const BETA_BAND: f64 = 0.05;

/// File names written by [`write_panels`], in the order returned.
pub const FILES: [&str; 6] = [
    "beta.svg",
    "kappa.svg",
    "trajectory.svg",
    "radius_error.svg",
    "panels.svg",
    "actuators.svg",
];

const MEASURED: RGBColor = RGBColor(31, 119, 180);
const REFERENCE: RGBColor = RGBColor(214, 39, 40);
const START: RGBColor = RGBColor(44, 160, 44);
const HEADING: RGBColor = RGBColor(255, 127, 14);
const REFERENCE_LIGHT: RGBColor = RGBColor(236, 156, 157);
const CENTER: RGBColor = RGBColor(148, 103, 189);

const FONT: &str = "sans-serif";
const MARGIN: u32 = 14;
const X_LABEL_AREA: u32 = 48;
const Y_LABEL_AREA: u32 = 72;

pub(crate) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// The trajectory legend's font size \[px\].
const LEGEND_FONT: u32 = 15;
/// What plotters' series-label box adds to its widest text: the 30 px swatch and a 10 px
/// margin on either side \[px\].
const LEGEND_BOX: u32 = 30 + 2 * 10;
/// Space between the data and the legend's strip \[px\].
const LEGEND_GAP: u32 = 12;

type Segments = Vec<Vec<(f64, f64)>>;
type DrawResult<T> = std::result::Result<T, String>;

fn msg<E: Display>(e: E) -> String {
    e.to_string()
}

/// Writes the four panels, the combined 2 × 2 figure and the actuation figure into `dir`
/// (which must exist), with `title` as the figure title. Returns the files written
/// ([`FILES`], in order). On a path task (`reference`), the trajectory panel draws the path
/// and panel (d) (`radius_error.svg`) the lateral error |e| in metres.
///
/// # Errors
/// [`Error::Plot`] if drawing fails and [`Error::Io`] if a file cannot be written; both name
/// the file.
pub fn write_panels(
    rows: &[TraceRow],
    reference: Option<&drift_control::reference::Path>,
    dir: &Path,
    title: &str,
) -> Result<Vec<PathBuf>> {
    let mut data = Data::new(rows);
    if let Some(path) = reference {
        data.follow(rows, path);
    }
    let mut written = Vec::with_capacity(FILES.len());
    let panels: [(&str, Panel, (u32, u32)); 4] = [
        (FILES[0], Panel::Beta, (960, 560)),
        (FILES[1], Panel::Kappa, (960, 560)),
        (FILES[2], Panel::Trajectory, (820, 820)),
        (FILES[3], Panel::RadiusError, (960, 560)),
    ];
    for (name, panel, size) in panels {
        let path = dir.join(name);
        let svg = render(size, &path, |root| {
            panel.draw(root, &data, &format!("{title}: {}", panel.caption(&data)))
        })?;
        write_file(&path, &svg)?;
        written.push(path);
    }
    let path = dir.join(FILES[4]);
    let svg = render((1800, 1400), &path, |root| {
        let body = root.titled(title, (FONT, 28)).map_err(msg)?;
        let areas = body.split_evenly((2, 2));
        for (area, panel) in areas.iter().zip(Panel::ALL) {
            panel.draw(area, &data, panel.caption(&data))?;
        }
        Ok(())
    })?;
    write_file(&path, &svg)?;
    written.push(path);
    let path = dir.join(FILES[5]);
    let svg = render((1400, 1000), &path, |root| {
        let body = root.titled(title, (FONT, 28)).map_err(msg)?;
        let areas = body.split_evenly((2, 1));
        for (area, panel) in areas.iter().zip(Panel::ACTUATION) {
            panel.draw(area, &data, panel.caption(&data))?;
        }
        Ok(())
    })?;
    write_file(&path, &svg)?;
    written.push(path);
    Ok(written)
}

/// Draws into an SVG string of `size` pixels.
pub(crate) fn render(
    size: (u32, u32),
    path: &Path,
    draw: impl FnOnce(&Area<'_>) -> DrawResult<()>,
) -> Result<String> {
    let mut svg = String::with_capacity(256 * 1024);
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        let result = root
            .fill(&WHITE)
            .map_err(msg)
            .and_then(|()| draw(&root))
            .and_then(|()| root.present().map_err(msg));
        result.map_err(|message| Error::Plot {
            path: path.to_path_buf(),
            message,
        })?;
    }
    Ok(svg)
}

pub(crate) fn write_file(path: &Path, content: &str) -> Result<()> {
    std::fs::write(path, content).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// One of the paper's four panels, or of the two of the actuation.
#[derive(Debug, Clone, Copy)]
enum Panel {
    Beta,
    Kappa,
    Trajectory,
    RadiusError,
    Steering,
    WheelSpeed,
}

impl Panel {
    const ALL: [Self; 4] = [Self::Beta, Self::Kappa, Self::Trajectory, Self::RadiusError];
    const ACTUATION: [Self; 2] = [Self::Steering, Self::WheelSpeed];

    fn caption(self, data: &Data) -> &'static str {
        match self {
            Self::Beta => "(a) sideslip β",
            Self::Kappa => "(b) path curvature κ",
            Self::Trajectory => "(c) trajectory",
            Self::RadiusError if data.on_path => "(d) lateral error |e|",
            Self::RadiusError => "(d) radius error |d − R|/R",
            Self::Steering => "steering δ, commanded and applied",
            Self::WheelSpeed => "wheel speed ω, commanded and applied",
        }
    }

    fn draw(self, area: &Area<'_>, data: &Data, caption: &str) -> DrawResult<()> {
        let body = area.titled(caption, (FONT, 22)).map_err(msg)?;
        match self {
            Self::Beta => {
                let lines = [
                    Series::new(&data.beta, MEASURED, "β", false),
                    Series::new(&data.beta_ref, REFERENCE, "β_ref", true),
                ];
                let band = Band {
                    center: &data.beta_ref,
                    half_width: BETA_BAND,
                };
                time_panel(
                    &body,
                    data.t_range,
                    data.beta_range,
                    "β [rad]",
                    &lines,
                    Some(band),
                )
            }
            Self::Kappa => {
                let lines = [
                    Series::new(&data.kappa_est, MEASURED, "κ_est (fit)", false),
                    Series::new(&data.kappa_ref, REFERENCE, "κ_ref", true),
                ];
                time_panel(
                    &body,
                    data.t_range,
                    data.kappa_range,
                    "κ [1/m]",
                    &lines,
                    None,
                )
            }
            Self::RadiusError => {
                let (label, axis) = if data.on_path {
                    ("|e|", "lateral error [m]")
                } else {
                    ("|d − R|/R", "radius error [%]")
                };
                let lines = [Series::new(&data.radius_error, MEASURED, label, false)];
                time_panel(&body, data.t_range, data.radius_range, axis, &lines, None)
            }
            Self::Trajectory => trajectory_panel(&body, data).map(|_| ()),
            Self::Steering => {
                let lines = [
                    Series::new(&data.steering, REFERENCE_LIGHT, "δ commanded", false),
                    Series::new(&data.applied_steering, MEASURED, "δ applied", false),
                ];
                time_panel(
                    &body,
                    data.t_range,
                    data.steering_range,
                    "δ [rad]",
                    &lines,
                    None,
                )
            }
            Self::WheelSpeed => {
                let lines = [
                    Series::new(&data.wheel_speed, REFERENCE_LIGHT, "ω commanded", false),
                    Series::new(&data.applied_wheel_speed, MEASURED, "ω applied", false),
                ];
                time_panel(
                    &body,
                    data.t_range,
                    data.wheel_speed_range,
                    "ω [rad/s]",
                    &lines,
                    None,
                )
            }
        }
    }
}

/// A line to draw: its segments, colour, legend label, whether it is dashed, and its width
/// \[px\].
struct Series<'a> {
    segments: &'a Segments,
    color: RGBColor,
    label: &'a str,
    dashed: bool,
    width: u32,
}

impl<'a> Series<'a> {
    fn new(segments: &'a Segments, color: RGBColor, label: &'a str, dashed: bool) -> Self {
        Self {
            segments,
            color,
            label,
            dashed,
            width: 2,
        }
    }

    fn width(self, width: u32) -> Self {
        Self { width, ..self }
    }
}

/// A shaded band of ± `half_width` about a line.
struct Band<'a> {
    center: &'a Segments,
    half_width: f64,
}

/// Everything the panels draw, prepared once.
struct Data {
    t_range: (f64, f64),
    beta: Segments,
    beta_ref: Segments,
    beta_range: (f64, f64),
    kappa_est: Segments,
    kappa_ref: Segments,
    kappa_range: (f64, f64),
    /// Panel (d): the radius error \[%\], or on a path the lateral error \[m\].
    radius_error: Segments,
    radius_range: (f64, f64),
    /// Whether the task is a path (panel (d) then shows the lateral error).
    on_path: bool,
    /// The task's path \[m\], when it is one.
    reference_path: Segments,
    path: Segments,
    /// Centre path, for a moving centre.
    center_path: Segments,
    /// Reference circle at the start: centre and radius \[m\].
    circle_start: Option<(f64, f64, f64)>,
    /// Reference circle at the end, if it differs from the start.
    circle_end: Option<(f64, f64, f64)>,
    /// Heading samples: position \[m\] and ψ \[rad\], and the interval between them \[s\].
    headings: Vec<(f64, f64, f64)>,
    heading_interval: f64,
    start: Option<(f64, f64)>,
    end: Option<(f64, f64)>,
    /// Commanded and applied steering \[rad\], and the range of both.
    steering: Segments,
    applied_steering: Segments,
    steering_range: (f64, f64),
    /// Commanded and applied wheel speed [rad/s], and the range of both.
    wheel_speed: Segments,
    applied_wheel_speed: Segments,
    wheel_speed_range: (f64, f64),
}

impl Data {
    /// Panel (d) on the lateral error of `rows` and the trajectory on `path`.
    fn follow(&mut self, rows: &[TraceRow], path: &drift_control::reference::Path) {
        self.on_path = true;
        self.radius_error = series(rows, |r| r.t, |r| r.lateral_error.abs());
        self.radius_range = match finite_range(rows.iter().map(|r| r.lateral_error.abs())) {
            Some((_, hi)) if hi > 0.0 => (0.0, hi * 1.05),
            _ => (0.0, 1.0),
        };
        let mut points: Vec<(f64, f64)> = path.points().map(|p| (p[0], p[1])).collect();
        if path.closed()
            && let Some(&first) = points.first()
        {
            points.push(first);
        }
        self.reference_path = vec![points];
    }

    fn new(rows: &[TraceRow]) -> Self {
        let t_range = padded(finite_range(rows.iter().map(|r| r.t)), 0.0, (0.0, 1.0));
        let beta = series(rows, |r| r.t, |r| r.beta);
        let beta_ref = series(rows, |r| r.t, |r| r.beta_ref);
        let beta_range = padded(
            union(
                finite_range(rows.iter().map(|r| r.beta)),
                finite_range(
                    rows.iter()
                        .flat_map(|r| [r.beta_ref - BETA_BAND, r.beta_ref + BETA_BAND]),
                ),
            ),
            0.05,
            (-1.0, 1.0),
        );
        let kappa_range = padded(
            union(
                percentile_range(rows.iter().map(|r| r.kappa_est), 0.01, 0.99),
                finite_range(rows.iter().map(|r| r.kappa_ref)),
            ),
            0.08,
            (-0.1, 0.1),
        );
        let kappa_est = clip_y(series(rows, |r| r.t, |r| r.kappa_est), kappa_range);
        let kappa_ref = clip_y(series(rows, |r| r.t, |r| r.kappa_ref), kappa_range);
        let radius_error = series(rows, |r| r.t, |r| 100.0 * r.radius_error());
        let radius_range = match finite_range(rows.iter().map(|r| 100.0 * r.radius_error())) {
            Some((_, hi)) if hi > 0.0 => (0.0, hi * 1.05),
            _ => (0.0, 1.0),
        };

        let stride = rows.len().div_ceil(MAX_POINTS).max(1);
        let path = strided(rows, stride, |r| (r.x, r.y));
        let moving = rows.first().is_some_and(|f| {
            rows.iter()
                .any(|r| r.center_x != f.center_x || r.center_y != f.center_y)
        });
        let center_path = if moving {
            strided(rows, stride, |r| (r.center_x, r.center_y))
        } else {
            Vec::new()
        };
        let circle = |r: &TraceRow| {
            (r.center_x.is_finite() && r.center_y.is_finite() && r.radius_ref.is_finite())
                .then_some((r.center_x, r.center_y, r.radius_ref))
        };
        let circle_start = rows.iter().find_map(circle);
        let circle_end = rows
            .iter()
            .rev()
            .find_map(circle)
            .filter(|c| Some(*c) != circle_start);

        let duration = t_range.1 - t_range.0;
        let heading_interval = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0]
            .into_iter()
            .find(|&i| duration / i <= 30.0)
            .unwrap_or(1000.0);
        let mut headings = Vec::new();
        let mut next = rows.first().map_or(0.0, |r| r.t);
        for r in rows {
            if r.t >= next {
                if r.x.is_finite() && r.y.is_finite() && r.yaw.is_finite() {
                    headings.push((r.x, r.y, r.yaw));
                }
                next = (r.t / heading_interval).floor() * heading_interval + heading_interval;
            }
        }
        let finite_xy = |r: &&TraceRow| r.x.is_finite() && r.y.is_finite();
        let both = |a: fn(&TraceRow) -> f64, b: fn(&TraceRow) -> f64| {
            union(
                finite_range(rows.iter().map(a)),
                finite_range(rows.iter().map(b)),
            )
        };
        let steering_range = padded(
            both(|r| r.steering, |r| r.applied_steering),
            0.05,
            (-0.1, 0.1),
        );
        let wheel_speed_range = padded(
            both(|r| r.wheel_speed, |r| r.applied_wheel_speed),
            0.05,
            (0.0, 1.0),
        );
        Self {
            t_range,
            beta,
            beta_ref,
            beta_range,
            kappa_est,
            kappa_ref,
            kappa_range,
            radius_error,
            radius_range,
            on_path: false,
            reference_path: Vec::new(),
            path,
            center_path,
            circle_start,
            circle_end,
            headings,
            heading_interval,
            start: rows.iter().find(finite_xy).map(|r| (r.x, r.y)),
            end: rows.iter().rev().find(finite_xy).map(|r| (r.x, r.y)),
            steering: series(rows, |r| r.t, |r| r.steering),
            applied_steering: series(rows, |r| r.t, |r| r.applied_steering),
            steering_range,
            wheel_speed: series(rows, |r| r.t, |r| r.wheel_speed),
            applied_wheel_speed: series(rows, |r| r.t, |r| r.applied_wheel_speed),
            wheel_speed_range,
        }
    }
}

/// A time-series panel.
fn time_panel(
    area: &Area<'_>,
    t_range: (f64, f64),
    y_range: (f64, f64),
    y_desc: &str,
    lines: &[Series<'_>],
    band: Option<Band<'_>>,
) -> DrawResult<()> {
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(t_range.0..t_range.1, y_range.0..y_range.1)
        .map_err(msg)?;
    draw_mesh(&mut chart, "time [s]", y_desc, t_range, y_range)?;

    let mut labelled = false;
    if let Some(band) = band {
        let fill = REFERENCE.mix(0.13).filled();
        let mut first = true;
        for seg in band.center {
            if seg.len() < 2 {
                continue;
            }
            let mut polygon: Vec<(f64, f64)> =
                seg.iter().map(|&(t, y)| (t, y + band.half_width)).collect();
            polygon.extend(seg.iter().rev().map(|&(t, y)| (t, y - band.half_width)));
            let drawn = chart
                .draw_series(std::iter::once(Polygon::new(polygon, fill)))
                .map_err(msg)?;
            if first {
                drawn
                    .label(format!("β_ref ± {} rad", band.half_width))
                    .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 22, y + 6)], fill));
                first = false;
                labelled = true;
            }
        }
    }
    for line in lines {
        labelled |= draw_line(&mut chart, line)?;
    }
    if labelled {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 15)?;
    }
    Ok(())
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws the grid, the tick labels (with as many decimals as the range needs) and the axis
/// descriptions.
fn draw_mesh(
    chart: &mut Chart<'_, '_>,
    x_desc: &str,
    y_desc: &str,
    x_range: (f64, f64),
    y_range: (f64, f64),
) -> DrawResult<()> {
    let (dx, dy) = (decimals(x_range), decimals(y_range));
    let fx = move |v: &f64| tick_label(*v, dx);
    let fy = move |v: &f64| tick_label(*v, dy);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 16))
        .light_line_style(BLACK.mix(0.04))
        .bold_line_style(BLACK.mix(0.12))
        .draw()
        .map_err(msg)
}

/// Decimals for tick labels about a tenth of the range apart.
fn decimals((lo, hi): (f64, f64)) -> usize {
    let step = (hi - lo).abs() / 10.0;
    if !(step.is_finite() && step > 0.0) {
        return 2;
    }
    // ceil(−log10(step)) is a small integer here.
    let d = (-step.log10()).ceil();
    if d <= 0.0 { 0 } else { (d as usize).min(9) }
}

/// `v` with `decimals` decimals, without a minus sign on zero.
fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_owned(),
        _ => s,
    }
}

/// Draws a series' segments, the first with a legend entry. Returns whether it got one.
fn draw_line<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, line: &Series<'_>) -> DrawResult<bool> {
    let style = ShapeStyle::from(line.color).stroke_width(line.width);
    let mut labelled = false;
    for seg in line.segments.iter().filter(|s| s.len() >= 2) {
        let points = seg.iter().copied();
        let drawn = if line.dashed {
            chart
                .draw_series(DashedLineSeries::new(points, 9, 6, style))
                .map_err(msg)?
        } else {
            chart
                .draw_series(LineSeries::new(points, style))
                .map_err(msg)?
        };
        if !labelled && !line.label.is_empty() {
            let dashed = line.dashed;
            drawn.label(line.label).legend(move |(x, y)| {
                let (a, b) = if dashed { (9, 13) } else { (11, 11) };
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (a, 0)], style)
                    + PathElement::new(vec![(b, 0), (22, 0)], style)
            });
            labelled = true;
        }
    }
    Ok(labelled)
}

/// The trajectory panel with equal x and y scales, its legend in a strip to the right of the
/// data (so that it covers none of the car's path). Returns the pixels that one length spans
/// on x and on y (equal up to rounding).
fn trajectory_panel(area: &Area<'_>, data: &Data) -> DrawResult<(f64, f64)> {
    let circle_points = |(cx, cy, r): (f64, f64, f64)| -> Vec<(f64, f64)> {
        (0..=256)
            .map(|i| {
                let a = std::f64::consts::TAU * f64::from(i) / 256.0;
                (cx + r * a.cos(), cy + r * a.sin())
            })
            .collect()
    };
    let circles: Vec<Vec<(f64, f64)>> = [data.circle_start, data.circle_end]
        .into_iter()
        .flatten()
        .map(circle_points)
        .collect();
    let all = || {
        data.path
            .iter()
            .chain(&data.center_path)
            .chain(&circles)
            .chain(&data.reference_path)
            .flatten()
            .copied()
    };
    let x = finite_range(all().map(|p| p.0));
    let y = finite_range(all().map(|p| p.1));
    let (mut x0, mut x1) = padded(x, 0.05, (-1.0, 1.0));
    let (mut y0, mut y1) = padded(y, 0.05, (-1.0, 1.0));

    let heading_label = format!("heading ψ, every {} s", data.heading_interval);
    let labels = [
        "car",
        "reference circle (start)",
        "reference circle (end)",
        "centre path",
        "reference path",
        &heading_label,
        "centre (start)",
        "start",
        "end",
    ];
    let font = TextStyle::from((FONT, LEGEND_FONT).into_font());
    let text_width = labels
        .iter()
        .map(|l| area.estimate_text_size(l, &font).map_or(0, |(w, _)| w))
        .max()
        .unwrap_or(0);
    let legend_width = f64::from(text_width + LEGEND_BOX + LEGEND_GAP);

    // Widen the narrower range so that a metre is as many pixels on x as on y.
    let (w, h) = plotting_size(area)?;
    // The data keeps the width left of the legend's strip (at least half the panel).
    let data_width = (w - legend_width).max(0.5 * w);
    let scale = ((x1 - x0) / data_width).max((y1 - y0) / h); // metres per pixel
    let (xc, yc) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    x0 = xc - 0.5 * scale * data_width;
    x1 = x0 + scale * w;
    (y0, y1) = (yc - 0.5 * scale * h, yc + 0.5 * scale * h);

    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(msg)?;
    draw_mesh(&mut chart, "x [m]", "y [m]", (x0, x1), (y0, y1))?;

    let long = data.t_range.1 - data.t_range.0 > 300.0;
    let start_circle: Segments = circles.first().cloned().into_iter().collect();
    let end_circle: Segments = circles.get(1).cloned().into_iter().collect();
    let lines = [
        // Many laps drawn 2 px wide become a solid disc.
        Series::new(&data.path, MEASURED, "car", false).width(if long { 1 } else { 2 }),
        Series::new(&start_circle, REFERENCE, "reference circle (start)", true),
        Series::new(&end_circle, REFERENCE_LIGHT, "reference circle (end)", true),
        Series::new(&data.center_path, CENTER, "centre path", false),
        Series::new(&data.reference_path, REFERENCE, "reference path", true),
    ];
    for line in &lines {
        draw_line(&mut chart, line)?;
    }

    // Heading arrows, 4 % of the plot wide.
    let len = 0.04 * (x1 - x0).max(y1 - y0);
    let style = ShapeStyle::from(HEADING).stroke_width(2);
    let arrows = data.headings.iter().flat_map(|&(x, y, psi)| {
        let tip = (x + len * psi.cos(), y + len * psi.sin());
        let barb = |da: f64| {
            let a = psi + da;
            (tip.0 + 0.35 * len * a.cos(), tip.1 + 0.35 * len * a.sin())
        };
        let head = 150f64.to_radians();
        [
            PathElement::new(vec![(x, y), tip], style),
            PathElement::new(vec![barb(head), tip, barb(-head)], style),
        ]
    });
    if !data.headings.is_empty() {
        chart
            .draw_series(arrows)
            .map_err(msg)?
            .label(format!("heading ψ, every {} s", data.heading_interval))
            .legend(move |(x, y)| {
                PathElement::new(
                    vec![
                        (x, y),
                        (x + 22, y),
                        (x + 16, y - 4),
                        (x + 22, y),
                        (x + 16, y + 4),
                    ],
                    style,
                )
            });
    }

    if let Some((cx, cy, _)) = data.circle_start {
        chart
            .draw_series(std::iter::once(Cross::new(
                (cx, cy),
                6,
                ShapeStyle::from(REFERENCE).stroke_width(2),
            )))
            .map_err(msg)?
            .label("centre (start)")
            .legend(|(x, y)| {
                Cross::new((x + 11, y), 5, ShapeStyle::from(REFERENCE).stroke_width(2))
            });
    }
    if let Some(p) = data.start {
        chart
            .draw_series(std::iter::once(Circle::new(p, 6, START.filled())))
            .map_err(msg)?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 11, y), 5, START.filled()));
    }
    if let Some(p) = data.end {
        chart
            .draw_series(std::iter::once(Circle::new(p, 6, BLACK.filled())))
            .map_err(msg)?
            .label("end")
            .legend(|(x, y)| Circle::new((x + 11, y), 5, BLACK.filled()));
    }
    #[expect(
        clippy::cast_possible_truncation,
        reason = "a pixel offset within the panel"
    )]
    let legend_x = (data_width + f64::from(LEGEND_GAP)).round() as i32;
    draw_legend(
        &mut chart,
        SeriesLabelPosition::Coordinate(legend_x, 0),
        LEGEND_FONT,
    )?;
    // The pixels that the same length spans on x and on y, as the chart maps them.
    let len = 0.4 * (x1 - x0).min(y1 - y0);
    let o = chart.backend_coord(&(xc, yc));
    let ox = chart.backend_coord(&(xc + len, yc));
    let oy = chart.backend_coord(&(xc, yc + len));
    Ok((f64::from(ox.0 - o.0), f64::from(o.1 - oy.1)))
}

/// `f` against `x` over `rows`, split at non-finite samples and decimated to about
/// [`MAX_POINTS`] points by keeping the minimum and maximum of each bucket, in time order.
fn series(
    rows: &[TraceRow],
    x: impl Fn(&TraceRow) -> f64,
    f: impl Fn(&TraceRow) -> f64,
) -> Segments {
    let bucket = rows.len().div_ceil(MAX_POINTS / 2).max(1);
    let mut segments = Vec::new();
    let mut start = 0;
    while start < rows.len() {
        // The next run of finite samples.
        let Some(offset) = rows.get(start..).and_then(|rest| {
            rest.iter()
                .position(|r| f(r).is_finite() && x(r).is_finite())
        }) else {
            break;
        };
        let lo = start + offset;
        let len = rows
            .get(lo..)
            .and_then(|rest| {
                rest.iter()
                    .position(|r| !(f(r).is_finite() && x(r).is_finite()))
            })
            .unwrap_or(rows.len() - lo);
        let run = rows.get(lo..lo + len).unwrap_or(&[]);
        let mut seg = Vec::with_capacity(2 * len.div_ceil(bucket));
        for chunk in run.chunks(bucket) {
            let (mut imin, mut imax) = (0, 0);
            let (mut vmin, mut vmax) = (f64::INFINITY, f64::NEG_INFINITY);
            for (i, r) in chunk.iter().enumerate() {
                let v = f(r);
                if v < vmin {
                    (imin, vmin) = (i, v);
                }
                if v > vmax {
                    (imax, vmax) = (i, v);
                }
            }
            let (a, b) = (imin.min(imax), imin.max(imax));
            for i in [a, b] {
                if let Some(r) = chunk.get(i) {
                    seg.push((x(r), f(r)));
                }
                if a == b {
                    break;
                }
            }
        }
        segments.push(seg);
        start = lo + len;
    }
    segments
}

/// Every `stride`-th point of `f` over `rows` (and the last), split at non-finite points.
fn strided(rows: &[TraceRow], stride: usize, f: impl Fn(&TraceRow) -> (f64, f64)) -> Segments {
    let mut segments = Vec::new();
    let mut seg = Vec::new();
    let last = rows.len().saturating_sub(1);
    for (i, r) in rows.iter().enumerate() {
        let p = f(r);
        if !(p.0.is_finite() && p.1.is_finite()) {
            if !seg.is_empty() {
                segments.push(std::mem::take(&mut seg));
            }
            continue;
        }
        if i % stride == 0 || i == last {
            seg.push(p);
        }
    }
    if !seg.is_empty() {
        segments.push(seg);
    }
    segments
}

/// Clips polylines to `lo ≤ y ≤ hi`, splitting them where they leave the band.
fn clip_y(segments: Segments, (lo, hi): (f64, f64)) -> Segments {
    let mut out = Vec::with_capacity(segments.len());
    for seg in segments {
        let mut cur: Vec<(f64, f64)> = Vec::new();
        if let [p] = seg.as_slice() {
            if (lo..=hi).contains(&p.1) {
                out.push(vec![*p]);
            }
            continue;
        }
        for pair in seg.windows(2) {
            let [p, q] = [pair[0], pair[1]];
            let clipped = clip_segment(p, q, lo, hi);
            match clipped {
                Some((a, b)) => {
                    if cur.last() != Some(&a) {
                        if !cur.is_empty() {
                            out.push(std::mem::take(&mut cur));
                        }
                        cur.push(a);
                    }
                    cur.push(b);
                }
                None => {
                    if !cur.is_empty() {
                        out.push(std::mem::take(&mut cur));
                    }
                }
            }
        }
        if !cur.is_empty() {
            out.push(cur);
        }
    }
    out
}

/// The part of segment p–q with `lo ≤ y ≤ hi`, if any.
fn clip_segment(
    p: (f64, f64),
    q: (f64, f64),
    lo: f64,
    hi: f64,
) -> Option<((f64, f64), (f64, f64))> {
    let dy = q.1 - p.1;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    if dy == 0.0 {
        if !(lo..=hi).contains(&p.1) {
            return None;
        }
    } else {
        let (ta, tb) = ((lo - p.1) / dy, (hi - p.1) / dy);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
        if t0 > t1 {
            return None;
        }
    }
    let at = |t: f64| {
        if t == 0.0 {
            p
        } else if t == 1.0 {
            q
        } else {
            (p.0 + t * (q.0 - p.0), (p.1 + t * dy).clamp(lo, hi))
        }
    };
    Some((at(t0), at(t1)))
}

/// Smallest and largest finite value.
/// The width and height of a chart's plotting area in `area`, with this module's margins and
/// label areas \[px\] (building a chart draws nothing).
fn plotting_size(area: &Area<'_>) -> DrawResult<(f64, f64)> {
    let (w, h) = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(msg)?
        .plotting_area()
        .dim_in_pixel();
    Ok((f64::from(w.max(1)), f64::from(h.max(1))))
}

/// One prediction window of an identification, as [`write_predictions`] draws it.
#[derive(Debug, Clone, Copy)]
pub struct PredictionPanel<'a> {
    /// The panel's caption.
    pub caption: &'a str,
    /// The logged positions (x, y) \[m\].
    pub logged: &'a [[f64; 2]],
    /// The model's predicted positions at the same rows \[m\].
    pub predicted: &'a [[f64; 2]],
}

/// Writes the SVG `path`: each of `panels` (2 × 2, at most four drawn) the logged against the
/// predicted trajectory of one window, x and y at one scale, under `title`.
///
/// # Errors
/// [`Error::Plot`] if drawing fails and [`Error::Io`] if the file cannot be written; both
/// name the file.
pub fn write_predictions(path: &Path, title: &str, panels: &[PredictionPanel<'_>]) -> Result<()> {
    let svg = render((1400, 1400), path, |root| {
        let body = root.titled(title, (FONT, 26)).map_err(msg)?;
        for (area, panel) in body.split_evenly((2, 2)).iter().zip(panels) {
            prediction_panel(area, panel)?;
        }
        Ok(())
    })?;
    write_file(path, &svg)
}

/// One window's logged and predicted trajectories, a metre as many pixels on x as on y.
fn prediction_panel(area: &Area<'_>, panel: &PredictionPanel<'_>) -> DrawResult<()> {
    let area = area.titled(panel.caption, (FONT, 18)).map_err(msg)?;
    let points = || panel.logged.iter().chain(panel.predicted);
    let x = padded(finite_range(points().map(|p| p[0])), 0.08, (-1.0, 1.0));
    let y = padded(finite_range(points().map(|p| p[1])), 0.08, (-1.0, 1.0));
    let (w, h) = plotting_size(&area)?;
    let scale = ((x.1 - x.0) / w).max((y.1 - y.0) / h); // metres per pixel
    let (xc, yc) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
    let x = (xc - 0.5 * scale * w, xc + 0.5 * scale * w);
    let y = (yc - 0.5 * scale * h, yc + 0.5 * scale * h);
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(msg)?;
    draw_mesh(&mut chart, "x [m]", "y [m]", x, y)?;
    let line =
        |points: &[[f64; 2]]| -> Segments { vec![points.iter().map(|p| (p[0], p[1])).collect()] };
    let (logged, predicted) = (line(panel.logged), line(panel.predicted));
    draw_line(&mut chart, &Series::new(&logged, MEASURED, "logged", false))?;
    draw_line(
        &mut chart,
        &Series::new(&predicted, REFERENCE, "predicted", true),
    )?;
    if let Some(&[x0, y0]) = panel.logged.first() {
        chart
            .draw_series(std::iter::once(Circle::new((x0, y0), 5, START.filled())))
            .map_err(msg)?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 11, y), 5, START.filled()));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 15)
}

/// Draws the legend of `chart`'s labelled series at `position`, its text `font_size` px.
fn draw_legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
    font_size: u32,
) -> DrawResult<()> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, font_size))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
        .map_err(msg)
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// The `lo_q`–`hi_q` quantiles of the finite values.
fn percentile_range(values: impl Iterator<Item = f64>, lo_q: f64, hi_q: f64) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let last = v.len() - 1;
    let at = |q: f64| {
        // Rounding to an index (q in [0, 1]) is the intent.
        let i = ((q * last as f64).round() as usize).min(last);
        v.get(i).copied()
    };
    at(lo_q).zip(at(hi_q))
}

fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match (a, b) {
        (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
        (a, b) => a.or(b),
    }
}

/// `range` widened by `frac` of its span on each side; a degenerate range gets a width; no
/// range gives `fallback`.
fn padded(range: Option<(f64, f64)>, frac: f64, fallback: (f64, f64)) -> (f64, f64) {
    match range {
        None => fallback,
        Some((lo, hi)) => {
            let span = hi - lo;
            if span > 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
                (lo - frac * span, hi + frac * span)
            } else {
                let w = (0.1 * lo.abs()).max(1e-3);
                (lo - w, hi + w)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 30 s run spiralling onto a 10 m circle, β settling, κ̂ NaN for the first second and
    /// wild for the next.
    fn run(n: u32, moving: bool) -> Vec<TraceRow> {
        (0..n)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                let decay = (-t / 5.0).exp();
                let r = 10.0 * (1.0 + 0.1 * decay);
                let phi = 0.3 * t;
                let cx = if moving { 0.05 * t } else { 0.0 };
                TraceRow {
                    t,
                    x: cx + r * phi.cos(),
                    y: r * phi.sin(),
                    yaw: phi + 1.2,
                    beta: -1.0 + decay,
                    beta_ref: -1.0,
                    kappa_est: if t < 1.0 {
                        f64::NAN
                    } else if t < 2.0 {
                        50.0 * (t * 40.0).sin()
                    } else {
                        1.0 / r
                    },
                    kappa_ref: 0.1 + 0.02 * decay,
                    center_x: cx,
                    radius_ref: 10.0,
                    steering: 0.1 + 0.01 * (t * 30.0).sin(),
                    applied_steering: 0.1 + 0.005 * (t * 30.0 - 1.0).sin(),
                    wheel_speed: 30.0 - 5.0 * decay,
                    applied_wheel_speed: 30.0 - 6.0 * decay,
                    ..TraceRow::default()
                }
            })
            .collect()
    }

    #[test]
    fn writes_six_svg_files_with_their_series() {
        let dir = tempfile::tempdir().unwrap();
        let files =
            write_panels(&run(3000, false), None, dir.path(), "fixed circle & test").unwrap();
        assert_eq!(files.len(), 6);
        for (path, name) in files.iter().zip(FILES) {
            assert_eq!(path.file_name().unwrap(), name);
            let svg = std::fs::read_to_string(path).unwrap();
            assert!(
                svg.starts_with("<svg"),
                "{name}: {}",
                &svg[..40.min(svg.len())]
            );
            assert!(svg.trim_end().ends_with("</svg>"), "{name}");
            assert!(svg.contains("<polyline"), "{name} has lines");
            assert!(
                svg.contains("fixed circle &amp; test"),
                "{name}: the title is escaped"
            );
        }
        let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap();
        let beta = read("beta.svg");
        for needle in ["β_ref", "β [rad]", "time [s]", "<polygon"] {
            assert!(beta.contains(needle), "beta.svg lacks {needle}");
        }
        assert!(read("kappa.svg").contains("κ_est (fit)"));
        assert!(read("kappa.svg").contains("κ [1/m]"));
        let traj = read("trajectory.svg");
        for needle in [
            "x [m]",
            "y [m]",
            "reference circle (start)",
            "heading ψ, every 1 s",
        ] {
            assert!(traj.contains(needle), "trajectory.svg lacks {needle}");
        }
        assert!(!traj.contains("centre path"), "a fixed centre has no path");
        assert!(read("radius_error.svg").contains("radius error [%]"));
        let panels = read("panels.svg");
        let circle = Data::new(&[]);
        for caption in Panel::ALL.map(|p| p.caption(&circle)) {
            let escaped = caption.replace('&', "&amp;");
            assert!(panels.contains(&escaped), "panels.svg lacks {caption}");
        }
        let actuators = read("actuators.svg");
        for needle in Panel::ACTUATION
            .map(|p| p.caption(&circle))
            .into_iter()
            .chain([
                "δ commanded",
                "δ applied",
                "ω applied",
                "δ [rad]",
                "ω [rad/s]",
            ])
        {
            assert!(actuators.contains(needle), "actuators.svg lacks {needle}");
        }
    }

    #[test]
    fn moving_centre_draws_its_path() {
        let dir = tempfile::tempdir().unwrap();
        write_panels(&run(2000, true), None, dir.path(), "moving").unwrap();
        let traj = std::fs::read_to_string(dir.path().join("trajectory.svg")).unwrap();
        assert!(traj.contains("centre path"));
        assert!(traj.contains("reference circle (end)"));
    }

    #[test]
    fn a_path_task_draws_its_path_and_the_lateral_error() {
        use drift_control::reference::{DEFAULT_SIDESLIP_RAMP, Direction, Path as TaskPath, Pose};
        let path = TaskPath::figure_eight(
            Pose::default(),
            10.0,
            10.0,
            Direction::CounterClockwise,
            DEFAULT_SIDESLIP_RAMP,
        )
        .unwrap();
        let rows: Vec<TraceRow> = run(500, false)
            .into_iter()
            .map(|r| TraceRow {
                lateral_error: 0.3 * r.t.sin(),
                center_x: f64::NAN,
                center_y: f64::NAN,
                radius_ref: f64::NAN,
                ..r
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        write_panels(&rows, Some(&path), dir.path(), "eight").unwrap();
        let traj = std::fs::read_to_string(dir.path().join("trajectory.svg")).unwrap();
        assert!(traj.contains("reference path"));
        assert!(!traj.contains("reference circle"));
        let error = std::fs::read_to_string(dir.path().join("radius_error.svg")).unwrap();
        assert!(error.contains("lateral error [m]") && error.contains("(d) lateral error |e|"));
    }

    #[test]
    fn trajectory_has_equal_scales() {
        for (size, n) in [((820, 820), 3000), ((1200, 500), 500), ((400, 900), 3000)] {
            let data = Data::new(&run(n, false));
            let mut svg = String::new();
            let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            let (sx, sy) = trajectory_panel(&root, &data).unwrap();
            assert!(sx > 50.0, "{size:?}: {sx} px");
            assert!(
                (sx - sy).abs() <= 1.0,
                "{size:?}: {sx} px on x vs {sy} px on y"
            );
        }
    }

    /// The rectangles of an SVG's series-label boxes (their translucent white background):
    /// x, y, width, height \[px\].
    fn legend_boxes(svg: &str) -> Vec<[i32; 4]> {
        let attr = |tag: &str, name: &str| -> Option<i32> {
            let start = tag.find(&format!(" {name}=\""))? + name.len() + 3;
            tag[start..].split('"').next()?.parse().ok()
        };
        svg.split("<rect")
            .skip(1)
            .filter(|t| t.contains("opacity=\"0.85\" fill=\"#FFFFFF\""))
            .filter_map(|t| {
                let t = t.split('>').next()?;
                Some([
                    attr(t, "x")?,
                    attr(t, "y")?,
                    attr(t, "width")?,
                    attr(t, "height")?,
                ])
            })
            .collect()
    }

    /// The points of the car's path: the lines in its colour with more than the two points
    /// of a legend swatch \[px\].
    fn path_points(svg: &str) -> Vec<(i32, i32)> {
        svg.split("<polyline")
            .skip(1)
            .filter(|t| t.contains("stroke=\"#1F77B4\""))
            .filter_map(|t| t.split("points=\"").nth(1)?.split('"').next())
            .map(|points| {
                points
                    .split_whitespace()
                    .filter_map(|p| {
                        let (x, y) = p.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect::<Vec<(i32, i32)>>()
            })
            .filter(|line| line.len() > 2)
            .flatten()
            .collect()
    }

    /// The legend covers none of the car's path, even a path through every corner of the
    /// panel (a square), at the size of `trajectory.svg` and of a panel of `panels.svg`.
    #[test]
    fn the_trajectory_legend_covers_no_data() {
        let square: Vec<TraceRow> = (0..4000)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                let side = (t / 10.0).floor() % 4.0;
                let u = 2.0 * (t % 10.0) / 10.0 - 1.0;
                let (x, y) = match side {
                    0.0 => (u, -1.0),
                    1.0 => (1.0, u),
                    2.0 => (-u, 1.0),
                    _ => (-1.0, -u),
                };
                TraceRow {
                    t,
                    x: 10.0 * x,
                    y: 10.0 * y,
                    radius_ref: 10.0,
                    ..TraceRow::default()
                }
            })
            .collect();
        let data = Data::new(&square);
        for size in [(820, 820), (900, 680), (1200, 500)] {
            let svg = render(size, Path::new("t.svg"), |root| {
                Panel::Trajectory.draw(root, &data, "trajectory")
            })
            .unwrap();
            let boxes = legend_boxes(&svg);
            assert_eq!(boxes.len(), 1, "{size:?}");
            let [x, y, w, h] = boxes[0];
            let points = path_points(&svg);
            assert!(points.len() > 100, "{size:?}: {} points", points.len());
            let covered = points
                .iter()
                .filter(|&&(px, py)| px >= x && px <= x + w && py >= y && py <= y + h)
                .count();
            assert_eq!(
                covered, 0,
                "{size:?}: the legend {:?} covers the path",
                boxes[0]
            );
        }
    }

    #[test]
    fn decimation_bounds_points_and_keeps_peaks() {
        let mut rows = run(15_000, false);
        rows[7_777].beta = 3.0; // a one-sample spike
        rows[100].beta = f64::NAN;
        let segs = series(&rows, |r| r.t, |r| r.beta);
        assert_eq!(segs.len(), 2, "NaN splits the line");
        let points: usize = segs.iter().map(Vec::len).sum();
        assert!(points <= MAX_POINTS + 4, "{points} points");
        assert!(
            segs.iter().flatten().any(|p| p.1 == 3.0),
            "the spike survives"
        );
        assert!(segs.iter().flatten().all(|p| p.1.is_finite()));
        // Time order is kept.
        for seg in &segs {
            assert!(seg.windows(2).all(|w| w[0].0 < w[1].0));
        }
        // Short series are kept whole.
        let short = series(&rows[..500], |r| r.t, |r| r.beta);
        assert_eq!(short.iter().map(Vec::len).sum::<usize>(), 499);
    }

    #[test]
    fn clipping_splits_lines_at_the_range() {
        let seg = vec![(0.0, 0.0), (1.0, 2.0), (2.0, 0.0), (3.0, 0.5), (4.0, -3.0)];
        let out = clip_y(vec![seg], (-1.0, 1.0));
        assert_eq!(out.len(), 2);
        assert_eq!(out[0], vec![(0.0, 0.0), (0.5, 1.0)]);
        assert_eq!(out[1][0], (1.5, 1.0));
        assert_eq!(out[1][1], (2.0, 0.0));
        assert_eq!(out[1][2], (3.0, 0.5));
        let last = out[1][3];
        assert!((last.0 - (3.0 + 1.5 / 3.5)).abs() < 1e-12 && last.1 == -1.0);
        assert!(clip_y(vec![vec![(0.0, 5.0), (1.0, 6.0)]], (-1.0, 1.0)).is_empty());
    }

    #[test]
    fn empty_and_nan_traces_still_plot() {
        let dir = tempfile::tempdir().unwrap();
        let files = write_panels(&[], None, dir.path(), "empty").unwrap();
        assert_eq!(files.len(), 6);
        let nan: Vec<TraceRow> = (0..10)
            .map(|i| TraceRow {
                t: f64::from(i),
                x: f64::NAN,
                beta: f64::NAN,
                kappa_est: f64::NAN,
                radius_ref: f64::NAN,
                ..TraceRow::default()
            })
            .collect();
        write_panels(&nan, None, dir.path(), "nan").unwrap();
        let svg = std::fs::read_to_string(dir.path().join("panels.svg")).unwrap();
        assert!(svg.starts_with("<svg"));
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing");
        let err = write_panels(&run(10, false), None, &missing, "x").unwrap_err();
        assert!(err.to_string().contains("beta.svg"), "{err}");
    }

    #[test]
    fn tick_labels_fit_the_range() {
        assert_eq!(tick_label(140.0, decimals((0.0, 150.0))), "140");
        assert_eq!(tick_label(-0.2, decimals((-1.2, 0.0))), "-0.2");
        assert_eq!(tick_label(-0.00001, decimals((-1.2, 0.0))), "0.0");
        assert_eq!(tick_label(0.085, decimals((0.08, 0.125))), "0.085");
        assert_eq!(decimals((0.0, 0.0)), 2);
    }

    #[test]
    fn ranges_ignore_nan_and_pad() {
        assert_eq!(
            finite_range([1.0, f64::NAN, -2.0].into_iter()),
            Some((-2.0, 1.0))
        );
        assert_eq!(padded(Some((0.0, 10.0)), 0.1, (0.0, 1.0)), (-1.0, 11.0));
        let (lo, hi) = padded(Some((5.0, 5.0)), 0.1, (0.0, 1.0));
        assert!(lo < 5.0 && hi > 5.0);
        assert_eq!(padded(None, 0.1, (0.0, 1.0)), (0.0, 1.0));
        let data: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(
            percentile_range(data.into_iter(), 0.01, 0.99),
            Some((1.0, 99.0))
        );
    }
}
