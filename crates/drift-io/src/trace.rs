//! The record of one simulated run: one row per control step.

use drift_control::Telemetry;
use drift_control::estimate::kalman::KalmanFilter;
use drift_control::reference::Guidance;
use drift_model::{Actuation, VehicleState};
use serde::{Deserialize, Serialize};

/// One control step of a run: the true simulated state, what the controller did and what the
/// task asked for. Columns of `trace.csv`, in this order.
///
/// The fields use the code's words; the published column names of `trace.csv`, the MCAP
/// `/trace` topic and the Python trace (`psi`, `delta`, `omega` for the yaw, steering and
/// wheel speed) are the serde names, listed with their units in [`TraceRow::COLUMNS`].
///
/// `delta` and `omega` are the controller's command; `applied_steering` and
/// `applied_wheel_speed` what the actuators made of it: the input the vehicle model holds over
/// the physics step that starts at the row's time (the mean over the step of the actuators'
/// output, see [`drift_model::Actuators`]; with ideal actuators the command itself). They are
/// NaN where nothing models the actuators (the car's log), and when read from a trace written
/// before they existed.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TraceRow {
    /// Time \[s\].
    pub t: f64,
    /// True position x \[m\] (world frame).
    pub x: f64,
    /// True position y \[m\].
    pub y: f64,
    /// True heading (yaw) ψ \[rad\], unwrapped. Column `psi`.
    #[serde(rename = "psi")]
    pub yaw: f64,
    /// True world-frame velocity ẋ [m/s].
    pub vx: f64,
    /// True world-frame velocity ẏ [m/s].
    pub vy: f64,
    /// True yaw rate [rad/s].
    pub yaw_rate: f64,
    /// True sideslip β \[rad\].
    pub beta: f64,
    /// Commanded steering δ \[rad\]. Column `delta`.
    #[serde(rename = "delta")]
    pub steering: f64,
    /// Commanded wheel speed ω [rad/s]. Column `omega`.
    #[serde(rename = "omega")]
    pub wheel_speed: f64,
    /// The curvature estimator's κ̂ [1/m]; NaN while it has no estimate.
    pub kappa_est: f64,
    /// The outer loop's target curvature κ_ref [1/m].
    pub kappa_ref: f64,
    /// The task circle's centre at t, x \[m\]; NaN on a path.
    pub center_x: f64,
    /// The task circle's centre at t, y \[m\]; NaN on a path.
    pub center_y: f64,
    /// The task circle's expected radius at t \[m\]; NaN on a path.
    pub radius_ref: f64,
    /// The sideslip reference β_ref \[rad\].
    pub beta_ref: f64,
    /// Centre of the curvature estimator's fitted circle, x \[m\]; NaN while it has none.
    pub fit_center_x: f64,
    /// Centre of the curvature estimator's fitted circle, y \[m\]; NaN while it has none.
    pub fit_center_y: f64,
    /// The friction estimator's μ̂ [-].
    pub mu_est: f64,
    /// Applied steering δ \[rad\]: the actuators' mean output over the row's control period (NaN
    /// where unknown).
    #[serde(default = "unknown")]
    pub applied_steering: f64,
    /// Applied wheel speed ω [rad/s]: the actuators' mean output over the row's control period
    /// (NaN where unknown).
    #[serde(default = "unknown")]
    pub applied_wheel_speed: f64,
    /// On a path, the lateral error e \[m\] (> 0 left of it); NaN on a circle.
    #[serde(default = "unknown")]
    pub lateral_error: f64,
    /// On a path, the arc length travelled along it \[m\], laps included; NaN on a circle.
    #[serde(default = "unknown")]
    pub path_progress: f64,
    /// Capture time of the newest motion-capture pose the row's state estimate fused \[s\]
    /// ([`KalmanFilter::newest_pose_time`]);
    /// NaN without a filter (ideal sensors, the truth) or before its first pose. The row's
    /// time minus it is the span the filter predicted across: the mocap's latency plus up to
    /// one frame interval, more where frames were lost.
    #[serde(default = "unknown")]
    pub pose_time: f64,
    /// Motion-capture poses the row's state estimate has fused since its filter started
    /// \[count\]; NaN without a filter. Over a log, its increase against the span of
    /// `pose_time` tells the frames lost before the filter.
    #[serde(default = "unknown")]
    pub poses: f64,
}

/// The value of a column a row does not know: NaN.
fn unknown() -> f64 {
    f64::NAN
}

/// One column of the trace: its published name, what it holds with its unit, and its value.
#[derive(Debug, Clone, Copy)]
pub struct Column {
    /// The name in `trace.csv`, the MCAP `/trace` messages and the Python trace.
    pub name: &'static str,
    /// What the column holds, with its unit (NaN is JSON's null in the MCAP log).
    pub description: &'static str,
    /// The column's value in a row.
    pub value: fn(&TraceRow) -> f64,
}

impl Column {
    /// The column's unit, the bracketed part of its description (`rad/s`; `-` for a pure
    /// number).
    #[must_use]
    pub fn unit(&self) -> &'static str {
        self.description
            .split_once('[')
            .and_then(|(_, rest)| rest.split_once(']'))
            .map_or("", |(unit, _)| unit)
    }
}

impl TraceRow {
    /// Every column, in the order of `trace.csv`: the one place where the published names meet
    /// the fields (a test checks them against the serde names).
    pub const COLUMNS: [Column; 25] = [
        column("t", "time [s]", |r| r.t),
        column("x", "position x [m], world", |r| r.x),
        column("y", "position y [m], world", |r| r.y),
        column("psi", "heading ψ [rad], unwrapped", |r| r.yaw),
        column("vx", "velocity ẋ [m/s], world", |r| r.vx),
        column("vy", "velocity ẏ [m/s], world", |r| r.vy),
        column("yaw_rate", "yaw rate [rad/s]", |r| r.yaw_rate),
        column("beta", "sideslip β [rad]", |r| r.beta),
        column("delta", "commanded steering δ [rad]", |r| r.steering),
        column("omega", "commanded wheel speed ω [rad/s]", |r| {
            r.wheel_speed
        }),
        column(
            "kappa_est",
            "estimated curvature κ̂ [1/m]; null while none",
            |r| r.kappa_est,
        ),
        column("kappa_ref", "target curvature κ_ref [1/m]", |r| {
            r.kappa_ref
        }),
        column("center_x", "task centre x [m]", |r| r.center_x),
        column("center_y", "task centre y [m]", |r| r.center_y),
        column("radius_ref", "expected radius R [m]", |r| r.radius_ref),
        column("beta_ref", "sideslip reference β_ref [rad]", |r| {
            r.beta_ref
        }),
        column(
            "fit_center_x",
            "fitted circle centre x [m]; null while none",
            |r| r.fit_center_x,
        ),
        column(
            "fit_center_y",
            "fitted circle centre y [m]; null while none",
            |r| r.fit_center_y,
        ),
        column("mu_est", "estimated friction μ̂ [-]", |r| r.mu_est),
        column(
            "applied_steering",
            "applied steering δ [rad], the actuators' output; null where unknown",
            |r| r.applied_steering,
        ),
        column(
            "applied_wheel_speed",
            "applied wheel speed ω [rad/s], the actuators' output; null where unknown",
            |r| r.applied_wheel_speed,
        ),
        column(
            "lateral_error",
            "lateral error e from the path [m], > 0 left of it; null on a circle",
            |r| r.lateral_error,
        ),
        column(
            "path_progress",
            "arc length travelled along the path [m], laps included; null on a circle",
            |r| r.path_progress,
        ),
        column(
            "pose_time",
            "capture time of the newest motion-capture pose the state estimate fused [s]; null \
             without a filter",
            |r| r.pose_time,
        ),
        column(
            "poses",
            "motion-capture poses the state estimate has fused since its filter started \
             [count]; null without a filter",
            |r| r.poses,
        ),
    ];

    /// The column called `name`, if there is one.
    #[must_use]
    pub fn column(name: &str) -> Option<&'static Column> {
        Self::COLUMNS.iter().find(|c| c.name == name)
    }

    /// The row at `t` \[s\] of `state` under the command `actuation` and what the actuators
    /// applied of it, `applied` (NaN without it), with the estimator signals of `telemetry`
    /// (NaN without it) and what the task's reference asked for at t, `guidance` (a circle's
    /// centre and radius).
    #[must_use]
    pub fn new(
        t: f64,
        state: &VehicleState,
        actuation: &Actuation,
        applied: Option<&Actuation>,
        telemetry: Option<&Telemetry>,
        guidance: &Guidance,
    ) -> Self {
        let (center, radius, lateral_error, path_progress) = match guidance {
            Guidance::Circle(circle) => (circle.center, circle.radius, f64::NAN, f64::NAN),
            Guidance::Path(path) => (
                [f64::NAN; 2],
                f64::NAN,
                path.projection.lateral_error,
                path.projection.progress,
            ),
        };
        let signal = |f: fn(&Telemetry) -> f64| telemetry.map_or(f64::NAN, f);
        Self {
            t,
            x: state.x,
            y: state.y,
            yaw: state.yaw,
            vx: state.vx,
            vy: state.vy,
            yaw_rate: state.yaw_rate,
            beta: state.sideslip(),
            steering: actuation.steering,
            wheel_speed: actuation.wheel_speed,
            kappa_est: signal(|t| t.kappa_est),
            kappa_ref: signal(|t| t.kappa_ref),
            center_x: center[0],
            center_y: center[1],
            radius_ref: radius,
            beta_ref: signal(|t| t.beta_ref),
            fit_center_x: signal(|t| t.fit_center_x),
            fit_center_y: signal(|t| t.fit_center_y),
            mu_est: signal(|t| t.mu_est),
            applied_steering: applied.map_or(f64::NAN, |a| a.steering),
            applied_wheel_speed: applied.map_or(f64::NAN, |a| a.wheel_speed),
            lateral_error,
            path_progress,
            pose_time: f64::NAN,
            poses: f64::NAN,
        }
    }

    /// The row with what `filter` says of the motion capture behind the state: the newest
    /// pose's capture time and the poses fused (NaN before the filter's first pose).
    #[must_use]
    pub fn with_poses_of(self, filter: &KalmanFilter) -> Self {
        let Some(pose_time) = filter.newest_pose_time() else {
            return self;
        };
        #[expect(
            clippy::cast_precision_loss,
            reason = "pose counts stay far below 2^52"
        )]
        let poses = filter.telemetry().poses as f64;
        Self {
            pose_time,
            poses,
            ..self
        }
    }

    /// The row's vehicle state (the truth, or the estimate in an excite run's or the car's
    /// log).
    #[must_use]
    pub fn state(&self) -> VehicleState {
        VehicleState {
            x: self.x,
            y: self.y,
            yaw: self.yaw,
            vx: self.vx,
            vy: self.vy,
            yaw_rate: self.yaw_rate,
        }
    }

    /// Speed V [m/s].
    #[must_use]
    pub fn speed(&self) -> f64 {
        self.vx.hypot(self.vy)
    }

    /// Distance from the task centre d \[m\].
    #[must_use]
    pub fn distance(&self) -> f64 {
        (self.x - self.center_x).hypot(self.y - self.center_y)
    }

    /// Relative radius error |d − R|/R [-].
    #[must_use]
    pub fn radius_error(&self) -> f64 {
        (self.distance() - self.radius_ref).abs() / self.radius_ref
    }
}

const fn column(
    name: &'static str,
    description: &'static str,
    value: fn(&TraceRow) -> f64,
) -> Column {
    Column {
        name,
        description,
        value,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The serde names (trace.csv's header, the MCAP keys) are the columns' names, in order,
    /// and each column reads its own field.
    #[test]
    fn every_column_has_a_unit() {
        for c in &TraceRow::COLUMNS {
            assert!(!c.unit().is_empty(), "{}: {}", c.name, c.description);
        }
        assert_eq!(
            TraceRow::column("yaw_rate").map(Column::unit),
            Some("rad/s")
        );
        assert_eq!(TraceRow::column("mu_est").map(Column::unit), Some("-"));
    }

    #[test]
    fn columns_match_the_serde_names_and_fields() {
        let mut row = TraceRow::default();
        let json = serde_json::to_value(row).unwrap_or_default();
        let keys: Vec<&str> = json
            .as_object()
            .map(|o| o.keys().map(String::as_str).collect())
            .unwrap_or_default();
        let names: Vec<&str> = TraceRow::COLUMNS.iter().map(|c| c.name).collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        assert_eq!(keys, sorted, "serde_json's map is sorted by key");
        for (i, c) in TraceRow::COLUMNS.iter().enumerate() {
            let mut fields = serde_json::to_value(row).unwrap_or_default();
            #[expect(clippy::cast_precision_loss, reason = "21 columns")]
            let marker = 1.0 + i as f64;
            fields[c.name] = marker.into();
            row = serde_json::from_value(fields).unwrap_or_default();
            assert!(
                ((c.value)(&row) - marker).abs() < f64::EPSILON,
                "column {} reads another field",
                c.name
            );
        }
    }
}
