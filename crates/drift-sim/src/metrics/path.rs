//! Metrics of a path task: the lateral and sideslip errors over the laps after the first (an
//! open path's: over its one pass, from the start to its end) and over the passages alone
//! (where the sideslip passes from one side to the other), lap times and spin-outs.

use drift_io::scenario::PathScoring;
use drift_io::trace::TraceRow;
use drift_model::wrap_angle;
use serde::{Deserialize, Serialize};

use super::{Acc, ErrorStats};

/// |β| past which a run is a spin-out \[rad\].
pub const SPIN_SIDESLIP: f64 = 1.6;

/// How long after an event (a loss of grip) a path's "late" errors start \[s\]: issue 13's
/// "back within the figure-eight targets within 30 s".
pub const PATH_EVENT_LATE_DELAY: f64 = 30.0;

/// A path's response to one event, over the rows from the event to the next event (or the
/// end of the run), laps of the first included.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PathEventMetrics {
    /// |e| \[m\] from the event on.
    pub lateral_error: ErrorStats,
    /// |e| \[m\] from [`PATH_EVENT_LATE_DELAY`] after the event on.
    pub lateral_error_late: ErrorStats,
    /// |β − β_ref| \[rad\] from [`PATH_EVENT_LATE_DELAY`] after the event on.
    pub sideslip_error_late: ErrorStats,
}

/// The response of `rows` (a path task's) to the event at `t` \[s\], up to `until` \[s\]
/// (the next event; `None`: the end of the run). The late window is empty when the next event
/// comes before it starts.
#[must_use]
pub fn event(rows: &[TraceRow], t: f64, until: Option<f64>) -> PathEventMetrics {
    let late = t + PATH_EVENT_LATE_DELAY;
    let (mut lateral, mut lateral_late, mut sideslip_late) =
        (Acc::default(), Acc::default(), Acc::default());
    for r in rows
        .iter()
        .filter(|r| r.t >= t && until.is_none_or(|u| r.t < u))
    {
        lateral.push(r.t, r.lateral_error.abs());
        if r.t >= late {
            lateral_late.push(r.t, r.lateral_error.abs());
            sideslip_late.push(r.t, wrap_angle(r.beta - r.beta_ref).abs());
        }
    }
    PathEventMetrics {
        lateral_error: lateral.stats(),
        lateral_error_late: lateral_late.stats(),
        sideslip_error_late: sideslip_late.stats(),
    }
}

/// The metrics of a path task.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PathMetrics {
    /// Length of a lap (of the path) \[m\].
    pub lap_length: f64,
    /// Laps driven \[count\]: the progress along the path over the lap length.
    pub laps: f64,
    /// Whether the path is closed (scored from its second lap) or open (over its one pass).
    pub closed: bool,
    /// |e| \[m\] from the end of the first lap on (an open path: from its start to its end).
    pub lateral_error: ErrorStats,
    /// |β − β_ref| \[rad\] over the same rows.
    pub sideslip_error: ErrorStats,
    /// |e| \[m\] over the passages of the same rows.
    pub passage_lateral_error: ErrorStats,
    /// |β − β_ref| \[rad\] over the passages of the same rows.
    pub passage_sideslip_error: ErrorStats,
    /// Time of each completed lap \[s\], the first from the start (an open path: the time
    /// to its end).
    pub lap_times: Vec<f64>,
    /// Time of the first spin-out \[s\] (|β| past 1.6 rad, or |e| past the task's
    /// `lateral_limit`); `None` without one.
    pub spin_out: Option<f64>,
}

/// The metrics of `rows` on the path of `scoring`; `None` if no row has a lateral error.
#[must_use]
pub fn compute(rows: &[TraceRow], scoring: &PathScoring) -> Option<PathMetrics> {
    let start = rows
        .iter()
        .find(|r| r.path_progress.is_finite())?
        .path_progress;
    let length = scoring.path.length();
    let limit = scoring.lateral_limit.unwrap_or(f64::INFINITY);
    let (mut lateral, mut sideslip) = (Acc::default(), Acc::default());
    let (mut passage_lateral, mut passage_sideslip) = (Acc::default(), Acc::default());
    let mut lap_times = Vec::new();
    let mut lap_start = rows.first().map_or(0.0, |r| r.t);
    let mut spin_out = None;
    let mut laps = 0.0;
    for r in rows {
        let travelled = r.path_progress - start;
        if !travelled.is_finite() {
            continue;
        }
        laps = travelled / length;
        #[expect(clippy::cast_precision_loss, reason = "lap counts stay far below 2^52")]
        let completed = lap_times.len() as f64;
        if laps >= completed + 1.0 {
            lap_times.push(r.t - lap_start);
            lap_start = r.t;
        }
        let beta_error = wrap_angle(r.beta - r.beta_ref).abs();
        if spin_out.is_none() && (r.beta.abs() > SPIN_SIDESLIP || r.lateral_error.abs() > limit) {
            spin_out = Some(r.t);
        }
        // A closed path is scored from its second lap on (the first holds the entry); an open
        // one over its one pass.
        let scored = if scoring.path.closed() {
            laps >= 1.0
        } else {
            laps < 1.0
        };
        if !scored {
            continue;
        }
        lateral.push(r.t, r.lateral_error.abs());
        sideslip.push(r.t, beta_error);
        if scoring.path.sideslip_scale_at(r.path_progress) < 1.0 {
            passage_lateral.push(r.t, r.lateral_error.abs());
            passage_sideslip.push(r.t, beta_error);
        }
    }
    Some(PathMetrics {
        lap_length: length,
        laps,
        closed: scoring.path.closed(),
        lateral_error: lateral.stats(),
        sideslip_error: sideslip.stats(),
        passage_lateral_error: passage_lateral.stats(),
        passage_sideslip_error: passage_sideslip.stats(),
        lap_times,
        spin_out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use drift_control::reference::{DEFAULT_SIDESLIP_RAMP, Direction, Path, Pose, Segment};
    use std::f64::consts::TAU;

    #[test]
    fn laps_errors_and_the_first_spin_out() {
        let path = Path::figure_eight(
            Pose::default(),
            10.0,
            10.0,
            Direction::CounterClockwise,
            DEFAULT_SIDESLIP_RAMP,
        )
        .unwrap();
        let length = path.length();
        let scoring = PathScoring {
            path,
            lateral_limit: Some(2.0),
        };
        // 2.5 laps at 1 lap per 10 s; 0.5 m off in the first lap, 0.1 m after, β 0.05 rad off
        // its reference; a 3 m excursion at 24 s.
        let rows: Vec<TraceRow> = (0..2500)
            .map(|k| {
                let t = f64::from(k) * 0.01;
                let progress = t / 10.0 * length;
                TraceRow {
                    t,
                    path_progress: progress,
                    lateral_error: if k == 2400 {
                        3.0
                    } else if t < 10.0 {
                        0.5
                    } else {
                        0.1
                    },
                    beta: -1.0,
                    beta_ref: -1.05,
                    ..TraceRow::default()
                }
            })
            .collect();
        let m = compute(&rows, &scoring).unwrap();
        assert!((m.laps - 2.499).abs() < 1e-3, "{}", m.laps);
        assert_eq!(m.lap_times.len(), 2);
        assert!(
            m.lap_times.iter().all(|&t| (t - 10.0).abs() < 0.011),
            "{:?}",
            m.lap_times
        );
        assert_eq!(m.lateral_error.max, Some(3.0));
        assert!((m.sideslip_error.rms.unwrap() - 0.05).abs() < 1e-9);
        assert_eq!(m.spin_out, Some(24.0));
        // The passages, a quarter turn about each of the two crossings in a lap: a quarter of
        // the lap's 4π of turning.
        let share = m.passage_lateral_error.samples as f64 / m.lateral_error.samples as f64;
        assert!(
            (share - DEFAULT_SIDESLIP_RAMP * 2.0 / (2.0 * TAU)).abs() < 0.01,
            "{share}"
        );
        let circle = TraceRow {
            path_progress: f64::NAN,
            ..TraceRow::default()
        };
        assert!(compute(&[circle], &scoring).is_none());
    }

    /// An event's window runs to the next event; its late errors start 30 s after it.
    #[test]
    fn an_events_late_errors_start_thirty_seconds_after_it() {
        // 1 m off until 40 s after the event at 100 s, then 0.1 m; β 0.2 rad off until 120 s.
        let rows: Vec<TraceRow> = (0..20_000)
            .map(|k| {
                let t = f64::from(k) * 0.01;
                TraceRow {
                    t,
                    path_progress: t,
                    lateral_error: if (100.0..140.0).contains(&t) {
                        -1.0
                    } else {
                        0.1
                    },
                    beta: if (100.0..120.0).contains(&t) {
                        -1.2
                    } else {
                        -1.0
                    },
                    beta_ref: -1.0,
                    ..TraceRow::default()
                }
            })
            .collect();
        let e = event(&rows, 100.0, None);
        assert_eq!(e.lateral_error.max, Some(1.0));
        assert_eq!(e.lateral_error.max_at, Some(100.0));
        assert_eq!(e.lateral_error.samples, 10_000);
        // 130–140 s at 1 m, 140–200 s at 0.1 m.
        assert_eq!(e.lateral_error_late.samples, 7000);
        let rms = ((1000.0 * 1.0 + 6000.0 * 0.01) / 7000.0_f64).sqrt();
        assert!((e.lateral_error_late.rms.unwrap() - rms).abs() < 1e-9);
        assert!(e.sideslip_error_late.max.unwrap() < 1e-12);
        // A next event at 125 s leaves the late window empty.
        let cut = event(&rows, 100.0, Some(125.0));
        assert_eq!(cut.lateral_error.samples, 2500);
        assert_eq!(cut.lateral_error_late.samples, 0);
        assert_eq!(cut.lateral_error_late.rms, None);
    }

    #[test]
    fn an_open_path_is_scored_over_its_one_pass() {
        let path = Path::new(
            Pose::default(),
            vec![
                Segment::Straight { length: 10.0 },
                Segment::Arc {
                    radius: 10.0,
                    angle: 1.0,
                },
            ],
            false,
            DEFAULT_SIDESLIP_RAMP,
        )
        .unwrap();
        let length = path.length();
        let scoring = PathScoring {
            path,
            lateral_limit: None,
        };
        // 1.5 passes' worth of progress in 15 s: 0.2 m off along the path, 5 m from its end on.
        let rows: Vec<TraceRow> = (0..1500)
            .map(|k| {
                let t = f64::from(k) * 0.01;
                let progress = t / 10.0 * length;
                TraceRow {
                    t,
                    path_progress: progress,
                    lateral_error: if progress < length { 0.2 } else { 5.0 },
                    ..TraceRow::default()
                }
            })
            .collect();
        let m = compute(&rows, &scoring).unwrap();
        assert_eq!(m.lateral_error.max, Some(0.2));
        assert_eq!(m.lateral_error.samples, 1000);
        assert_eq!(m.lap_times.len(), 1);
        assert!((m.lap_times[0] - 10.0).abs() < 0.011, "{:?}", m.lap_times);
    }
}
