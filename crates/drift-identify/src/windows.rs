//! A log made ready for the fit: its states and model inputs, and the windows of it that the
//! prediction error is taken over.

use drift_io::trace::TraceRow;
use drift_model::{Actuation, ActuatorModel, Actuators, VehicleParams, VehicleState};

use crate::error::{Error, Result};

/// An interval longer than this many times the log's median period is a gap [-]: rows are
/// missing there. A window spans it if it is at most [`Prepared`]'s `max_gap` long.
const GAP_FACTOR: f64 = 1.5;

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
}

/// Makes `rows`, the log `name`, ready: checks the times, takes or replays the inputs, and
/// cuts windows of `window` seconds' worth of rows where the car drives, with no non-finite
/// value and no gap longer than `max_gap` \[s\] (a shorter one, rows lost on the way, the
/// prediction steps across under the input interpolated between its ends).
pub(crate) fn prepare(
    name: &str,
    rows: &[TraceRow],
    vehicle: &VehicleParams,
    actuators: &ActuatorModel,
    window: f64,
    max_gap: f64,
    min_windows: usize,
) -> Result<Prepared> {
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
    let states: Vec<VehicleState> = rows
        .iter()
        .map(|r| VehicleState {
            x: r.x,
            y: r.y,
            yaw: r.yaw,
            vx: r.vx,
            vy: r.vy,
            yaw_rate: r.yaw_rate,
        })
        .collect();
    let t: Vec<f64> = rows.iter().map(|r| r.t).collect();

    let min_speed = MIN_FROUDE * (vehicle.gravity * vehicle.wheelbase()).sqrt();
    let usable_row = |i: usize| {
        states[i].is_finite() && inputs[i].steering.is_finite() && inputs[i].wheel_speed.is_finite()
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
    while i + steps < rows.len() {
        let end = i + steps;
        if let Some(g) = (i..end).find(|&k| t[k + 1] - t[k] > long) {
            i = g + 1;
            continue;
        }
        if let Some(k) = (i..=end).rev().find(|&k| !usable_row(k)) {
            i = k + 1;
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
        return Err(too_short(
            windows.len(),
            format!(
                "{duration:.1} s of rows every {period:.4} s, {long_gaps} gaps longer than \
                 {long:.3} s, {missing_rows} rows missing, {standing} windows slower than \
                 {min_speed:.2} m/s"
            ),
        ));
    }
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
    })
}
