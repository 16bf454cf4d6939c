//! A log made ready for the fit: its states and model inputs, and the windows of it that the
//! prediction error is taken over.

use drift_io::trace::TraceRow;
use drift_model::{Actuation, ActuatorModel, Actuators, VehicleParams, VehicleState};

use crate::error::{Error, Result};

/// An interval longer than this many times the log's median period is a gap [-]: rows are
/// missing there. A window spans it if it is at most [`Prepared`]'s `max_gap` long.
const GAP_FACTOR: f64 = 1.5;

/// A row's state was predicted across a lost frame when its pose is older than the log's usual
/// age (its [`USUAL_AGE_QUANTILE`] quantile: about the mocap's latency) by more than this many
/// frame intervals [-]. A row's pose is normally up to one interval older than the usual age.
const STALE_FRAMES: f64 = 1.25;

/// A per-pose increment below this many times their median spans no lost frame [-] (one
/// lost frame makes it at least 4/3 of the interval where up to three poses were fused).
const ONE_FRAME: f64 = 1.25;

/// The quantile of the rows' pose ages taken as the usual age [-].
const USUAL_AGE_QUANTILE: f64 = 0.1;

/// A window is driving when its mean speed is at least this fraction of √(g·L), the car's
/// own speed scale (0.17 m/s for the rc10 car, 0.53 m/s for the full-size one) [-].
const MIN_FROUDE: f64 = 0.1;

/// One log's rows as the fit needs them.
#[derive(Debug, Clone)]
pub(crate) struct Prepared {
    /// The log's name.
    pub name: String,
    /// Times \[s\].
    pub t: Vec<f64>,
    /// The logged (estimated) states.
    pub states: Vec<VehicleState>,
    /// The model's input from each row to the next: the logged applied actuation, or the
    /// commands through the actuator model.
    pub inputs: Vec<Actuation>,
    /// Whether `inputs` were replayed through the actuator model (the log had no applied
    /// actuation).
    pub replayed: bool,
    /// The windows: first row and number of steps.
    pub windows: Vec<(usize, usize)>,
    /// The log's median interval between rows \[s\].
    pub period: f64,
    /// Rows missing in its gaps: Σ (round(interval / period) − 1) over the gaps [-].
    pub missing_rows: usize,
    /// Gaps longer than `max_gap`, which cut the windows [-].
    pub long_gaps: usize,
    /// Whether each row's state was predicted across a lost motion-capture frame (its
    /// residual is left out of the fit: it measures the filter, not the car).
    pub predicted: Vec<bool>,
    /// The motion-capture frames behind the log's estimates, if it has their times.
    pub frames: Option<FrameCoverage>,
}

/// The motion-capture frames behind a log's state estimates, from its `pose_time` and `poses`
/// columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameCoverage {
    /// Frames the log's span should hold at the frames' interval [-].
    pub expected: usize,
    /// Frames lost: expected, less those that reached the filter [-].
    pub lost: usize,
    /// Rows whose state the filter predicted across a lost frame [-].
    pub predicted_rows: usize,
}

/// The sums of the time increments \[s\] and of the poses fused [-] of `increments`.
fn sum(increments: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    increments.fold((0.0, 0.0), |(t, n), (dt, dn)| (t + dt, n + dn))
}

/// The frame coverage of `rows` and which rows were predicted across a lost frame; `None`
/// (and no row predicted) for a log without pose times and counts.
///
/// The frames' interval is the newest pose's time increment per pose fused, over the rows
/// that fused new poses with an increment per pose below [`ONE_FRAME`] times the median
/// (robust to losses of fewer than half the frames, and to capture times on a coarser clock:
/// `drift-sitl` captures on its 1 ms physics steps, 8 or 9 ms apart at 120 Hz, whose median
/// alone would count 4 % of the frames lost); the frames expected are the span of the pose
/// times over it. A row is predicted when its pose is older than the rows' usual age by more
/// than [`STALE_FRAMES`] intervals.
fn frame_coverage(rows: &[TraceRow]) -> (Option<FrameCoverage>, Vec<bool>) {
    let known: Vec<&TraceRow> = (rows.iter())
        .filter(|r| r.pose_time.is_finite() && r.poses.is_finite())
        .collect();
    // Time increments of the newest pose and the poses fused, over consecutive rows (a count
    // that falls, a filter restarted, starts afresh).
    let increments: Vec<(f64, f64)> = (known.windows(2))
        .map(|w| (w[1].pose_time - w[0].pose_time, w[1].poses - w[0].poses))
        .filter(|&(dt, dn)| dn >= 1.0 && dt > 0.0)
        .collect();
    if increments.is_empty() {
        return (None, vec![false; rows.len()]);
    }
    let (span, fused) = sum(increments.iter().copied());
    let mut per_pose: Vec<f64> = increments.iter().map(|(dt, dn)| dt / dn).collect();
    per_pose.sort_by(f64::total_cmp);
    let one_frame = ONE_FRAME * per_pose[per_pose.len() / 2];
    let (within, poses) = sum(increments
        .iter()
        .copied()
        .filter(|(dt, dn)| dt / dn < one_frame));
    let interval = within / poses;
    let mut ages: Vec<f64> = known.iter().map(|r| r.t - r.pose_time).collect();
    ages.sort_by(f64::total_cmp);
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss,
        reason = "a quantile's index into the rows"
    )]
    let usual = ages[(USUAL_AGE_QUANTILE * (ages.len() - 1) as f64) as usize];
    let stale = usual + STALE_FRAMES * interval;
    let predicted: Vec<bool> = rows.iter().map(|r| r.t - r.pose_time > stale).collect();
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "frame counts are positive; the casts saturate"
    )]
    let (expected, fused) = ((span / interval).round() as usize, fused.round() as usize);
    let coverage = FrameCoverage {
        expected,
        lost: expected.saturating_sub(fused),
        predicted_rows: predicted.iter().filter(|p| **p).count(),
    };
    (Some(coverage), predicted)
}

/// How a log is cut into windows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cut {
    /// A window's length \[s\].
    pub window: f64,
    /// The longest gap a window spans \[s\].
    pub max_gap: f64,
    /// Fewest windows the log must give [-].
    pub min_windows: usize,
    /// Rows skipped from the first row of each run of windows (the first usable row of the
    /// log, and after each gap or unusable row that cuts them) [-]: the same log cut at
    /// another placement.
    pub offset: usize,
    /// A further shift of each run's start, as a fraction of a window [-] (0.5: half a
    /// window's rows more).
    pub shift: f64,
}

/// Makes `rows`, the log `name`, ready: checks the times, takes or replays the inputs, and
/// cuts windows of `cut.window` seconds' worth of rows where the car drives, with no
/// non-finite value and no gap longer than `cut.max_gap` (a shorter one, rows lost on the
/// way, the prediction steps across under the input interpolated between its ends), each run
/// of them starting `cut.offset` rows and `cut.shift` of a window after the first row it
/// could.
pub(crate) fn prepare(
    name: &str,
    rows: &[TraceRow],
    vehicle: &VehicleParams,
    actuators: &ActuatorModel,
    cut: &Cut,
) -> Result<Prepared> {
    let Cut {
        window,
        max_gap,
        min_windows,
        offset,
        shift,
    } = *cut;
    let bad = |row: usize, message: String| Error::BadRows {
        log: name.to_owned(),
        row,
        message,
    };
    if let Some(i) = rows.iter().position(|r| !r.t.is_finite()) {
        return Err(bad(i, format!("time {} is not finite", rows[i].t)));
    }
    if let Some(i) = rows.windows(2).position(|w| w[1].t <= w[0].t) {
        return Err(bad(
            i + 1,
            format!(
                "time {} s does not follow {} s (rows must be in time order)",
                rows[i + 1].t,
                rows[i].t
            ),
        ));
    }
    let too_short = |usable: usize, why: String| Error::TooShort {
        log: name.to_owned(),
        usable,
        needed: min_windows,
        window,
        why,
    };
    if rows.len() < 2 {
        return Err(too_short(0, format!("{} rows", rows.len())));
    }
    let mut intervals: Vec<f64> = rows.windows(2).map(|w| w[1].t - w[0].t).collect();
    let period = {
        intervals.sort_by(f64::total_cmp);
        intervals[intervals.len() / 2]
    };
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "window / period is positive; the cast saturates, the clamp bounds it"
    )]
    let steps = ((window / period).round() as usize).clamp(1, rows.len());
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss,
        reason = "a fraction of a window's rows; the cast saturates"
    )]
    let skip = offset.saturating_add((shift * steps as f64).round() as usize);

    let replayed = !rows
        .iter()
        .all(|r| r.applied_steering.is_finite() && r.applied_wheel_speed.is_finite());
    let inputs: Vec<Actuation> = if replayed {
        let rest = Actuation {
            steering: 0.0,
            wheel_speed: rows[0].vx.hypot(rows[0].vy) / vehicle.wheel_radius_rear,
        };
        let rest = if rest.wheel_speed.is_finite() {
            rest
        } else {
            Actuation::default()
        };
        let mut model = Actuators::new(actuators, period, rest)?;
        rows.iter()
            .map(|r| {
                let command = Actuation {
                    steering: r.steering,
                    wheel_speed: r.wheel_speed,
                };
                if command.steering.is_finite() && command.wheel_speed.is_finite() {
                    model.step(&command)
                } else {
                    Actuation {
                        steering: f64::NAN,
                        wheel_speed: f64::NAN,
                    }
                }
            })
            .collect()
    } else {
        rows.iter()
            .map(|r| Actuation {
                steering: r.applied_steering,
                wheel_speed: r.applied_wheel_speed,
            })
            .collect()
    };
    let states: Vec<VehicleState> = rows.iter().map(TraceRow::state).collect();
    let t: Vec<f64> = rows.iter().map(|r| r.t).collect();

    let min_speed = MIN_FROUDE * (vehicle.gravity * vehicle.wheelbase()).sqrt();
    // A row is usable where the car is driven: its state and input finite, its wheels
    // commanded (the car's neutral command, a brake, logs 0 rad/s), or the last row before
    // they are (the rest a launch starts from, as a simulator's log starts). A car's log
    // stands under the neutral command from its start to the arm and after each stop: there
    // its estimated velocity is the filter's noise (about 1 cm/s), at the tire model's
    // slip-speed floor where that noise alone sets the slip angle, and a brake current is no
    // wheel speed.
    let commanded = |i: usize| rows.get(i).is_some_and(|r| r.wheel_speed != 0.0);
    let driven = |i: usize| commanded(i) || commanded(i + 1);
    let usable_row = |i: usize| {
        states[i].is_finite()
            && inputs[i].steering.is_finite()
            && inputs[i].wheel_speed.is_finite()
            && driven(i)
    };
    let gap = GAP_FACTOR * period;
    let long = gap.max(max_gap);
    let mut missing_rows = 0;
    for w in t.windows(2).filter(|w| w[1] - w[0] > gap) {
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "interval / period is above 1.5; the cast saturates"
        )]
        let lost = ((w[1] - w[0]) / period).round() as usize - 1;
        missing_rows += lost;
    }
    let long_gaps = t.windows(2).filter(|w| w[1] - w[0] > long).count();
    let mut standing = 0usize;
    let mut windows = Vec::new();
    let mut i = 0;
    // Whether the run of windows at `i` has been shifted by `skip` from its first row.
    let mut placed = false;
    while i + steps < rows.len() {
        let end = i + steps;
        if let Some(g) = (i..end).find(|&k| t[k + 1] - t[k] > long) {
            (i, placed) = (g + 1, false);
            continue;
        }
        if let Some(k) = (i..=end).rev().find(|&k| !usable_row(k)) {
            (i, placed) = (k + 1, false);
            continue;
        }
        if !placed {
            (i, placed) = (i + skip, true);
            continue;
        }
        #[expect(clippy::cast_precision_loss, reason = "a window's row count is small")]
        let mean_speed = (i..=end).map(|k| states[k].speed()).sum::<f64>() / (steps + 1) as f64;
        if mean_speed < min_speed {
            standing += 1;
        } else {
            windows.push((i, steps));
        }
        i = end;
    }
    if windows.len() < min_windows {
        let duration = t[t.len() - 1] - t[0];
        let neutral = (0..rows.len()).filter(|&i| !driven(i)).count();
        return Err(too_short(
            windows.len(),
            format!(
                "{duration:.1} s of rows every {period:.4} s, {long_gaps} gaps longer than \
                 {long:.3} s, {missing_rows} rows missing, {neutral} rows under the neutral \
                 command (0 rad/s), {standing} windows slower than {min_speed:.2} m/s"
            ),
        ));
    }
    let (frames, predicted) = frame_coverage(rows);
    Ok(Prepared {
        name: name.to_owned(),
        t,
        states,
        inputs,
        replayed,
        windows,
        period,
        missing_rows,
        long_gaps,
        predicted,
        frames,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows every 10 ms over `frames` frames every `interval` s, captured at `clock` of
    /// their time, each row holding the newest frame older than the 10 ms latency, frames
    /// `lost` never arriving.
    fn rows(
        interval: f64,
        frames: u32,
        clock: impl Fn(f64) -> f64,
        lost: impl Fn(u32) -> bool,
    ) -> Vec<TraceRow> {
        let arrived: Vec<f64> = (0..frames)
            .filter(|&k| !lost(k))
            .map(|k| clock(f64::from(k) * interval))
            .collect();
        let end = f64::from(frames) * interval;
        (0..)
            .map(|i| 0.02 + f64::from(i) * 0.01)
            .take_while(|t| *t < end)
            .map(|t| {
                let seen = arrived.iter().take_while(|p| **p + 0.01 <= t).count();
                #[expect(clippy::cast_precision_loss, reason = "a small count")]
                let poses = seen as f64;
                TraceRow {
                    t,
                    pose_time: arrived[seen - 1],
                    poses,
                    ..TraceRow::default()
                }
            })
            .collect()
    }

    #[test]
    fn lost_frames_are_counted_at_any_frame_rate() {
        for interval in [1.0 / 120.0, 1.0 / 60.0, 1.0 / 240.0] {
            let (all, predicted) = frame_coverage(&rows(interval, 2400, |t| t, |_| false));
            let all = all.expect("pose times");
            assert_eq!((all.lost, all.predicted_rows), (0, 0), "{interval}");
            assert!(predicted.iter().all(|p| !p));
            let (tenth, predicted) = frame_coverage(&rows(interval, 2400, |t| t, |k| k % 10 == 5));
            let tenth = tenth.expect("pose times");
            #[expect(clippy::cast_precision_loss, reason = "frame counts")]
            let lost = tenth.lost as f64 / tenth.expected as f64;
            assert!((lost - 0.1).abs() < 0.005, "{interval}: {tenth:?}");
            assert!(tenth.predicted_rows > 0, "{interval}: {tenth:?}");
            assert_eq!(
                predicted.iter().filter(|p| **p).count(),
                tenth.predicted_rows
            );
        }
    }

    /// 120 Hz frames captured on a 1 ms clock (the next millisecond after each frame's time,
    /// as `drift-sitl` does): 8 or 9 ms apart, none lost, and a tenth lost counted as such.
    #[test]
    fn frames_captured_on_a_millisecond_clock_are_not_lost() {
        let clock = |t: f64| (t * 1e3).ceil() / 1e3;
        let (all, _) = frame_coverage(&rows(1.0 / 120.0, 2400, clock, |_| false));
        let all = all.expect("pose times");
        assert!(all.lost <= 1, "{all:?}");
        let (tenth, _) = frame_coverage(&rows(1.0 / 120.0, 2400, clock, |k| k % 10 == 5));
        let tenth = tenth.expect("pose times");
        #[expect(clippy::cast_precision_loss, reason = "frame counts")]
        let lost = tenth.lost as f64 / tenth.expected as f64;
        assert!((lost - 0.1).abs() < 0.005, "{tenth:?}");
    }

    /// A car's log: the car stands for 0.5 s under the neutral command (0 rad/s; its
    /// estimated velocity the filter's noise of about 1 cm/s), then drives at 1 m/s. The
    /// windows start at its last row at rest.
    #[test]
    fn windows_start_where_the_car_is_driven() {
        let rows: Vec<TraceRow> = (0..2050)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                let (x, vx, vy, wheel_speed) = if i < 50 {
                    (
                        0.0,
                        0.01 * f64::from(i).sin(),
                        0.01 * f64::from(i).cos(),
                        0.0,
                    )
                } else {
                    (t - 0.5, 1.0, 0.0, 20.0)
                };
                TraceRow {
                    t,
                    x,
                    vx,
                    vy,
                    steering: 0.0,
                    wheel_speed,
                    ..TraceRow::default()
                }
            })
            .collect();
        let vehicle = VehicleParams::rc10();
        let cut = |window: f64, offset: usize, shift: f64| Cut {
            window,
            max_gap: 0.1,
            min_windows: 1,
            offset,
            shift,
        };
        let p = prepare(
            "log",
            &rows,
            &vehicle,
            &ActuatorModel::Ideal,
            &cut(1.0, 0, 0.0),
        )
        .unwrap();
        // From the last row at rest before the drive, one window per second of driving.
        assert_eq!(p.windows.first(), Some(&(49, 100)), "{:?}", p.windows);
        assert_eq!(p.windows.len(), 20);
        // Cut 3 rows and half a window later, each window starts 53 rows later.
        let later = prepare(
            "log",
            &rows,
            &vehicle,
            &ActuatorModel::Ideal,
            &cut(1.0, 3, 0.5),
        );
        let later = later.unwrap();
        assert_eq!(later.windows.first(), Some(&(102, 100)));
        assert_eq!(later.windows.len(), 19);
        let standing = prepare(
            "log",
            &rows[..59],
            &vehicle,
            &ActuatorModel::Ideal,
            &cut(0.1, 0, 0.0),
        );
        let e = standing.unwrap_err().to_string();
        assert!(e.contains("49 rows under the neutral command"), "{e}");
    }

    #[test]
    fn a_log_without_pose_times_has_no_coverage() {
        let row = TraceRow {
            pose_time: f64::NAN,
            poses: f64::NAN,
            ..TraceRow::default()
        };
        let rows = vec![row; 10];
        assert_eq!(frame_coverage(&rows), (None, vec![false; 10]));
    }
}
