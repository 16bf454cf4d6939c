//! The record of one simulated run: one row per control step.

use drift_control::Telemetry;
use drift_control::reference::Guidance;
use drift_model::{Actuation, VehicleState};
use serde::{Deserialize, Serialize};

/// One control step of a run: the true simulated state, what the controller did and what the
/// task asked for. Columns of `trace.csv`, in this order.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TraceRow {
    /// Time \[s\].
    pub t: f64,
    /// True position x \[m\] (world frame).
    pub x: f64,
    /// True position y \[m\].
    pub y: f64,
    /// True heading ψ \[rad\], unwrapped.
    pub psi: f64,
    /// True world-frame velocity ẋ [m/s].
    pub vx: f64,
    /// True world-frame velocity ẏ [m/s].
    pub vy: f64,
    /// True yaw rate [rad/s].
    pub yaw_rate: f64,
    /// True sideslip β \[rad\].
    pub beta: f64,
    /// Commanded steering δ \[rad\].
    pub delta: f64,
    /// Commanded wheel speed ω [rad/s].
    pub omega: f64,
    /// The curvature estimator's κ̂ [1/m]; NaN while it has no estimate.
    pub kappa_est: f64,
    /// The outer loop's target curvature κ_ref [1/m].
    pub kappa_ref: f64,
    /// The task circle's centre at t, x \[m\].
    pub center_x: f64,
    /// The task circle's centre at t, y \[m\].
    pub center_y: f64,
    /// The task circle's expected radius at t \[m\].
    pub radius_ref: f64,
    /// The sideslip reference β_ref \[rad\].
    pub beta_ref: f64,
    /// Centre of the curvature estimator's fitted circle, x \[m\]; NaN while it has none.
    pub fit_center_x: f64,
    /// Centre of the curvature estimator's fitted circle, y \[m\]; NaN while it has none.
    pub fit_center_y: f64,
    /// The friction estimator's μ̂ [-].
    pub mu_est: f64,
}

impl TraceRow {
    /// The row at `t` \[s\] of `state` under `actuation`, with the estimator signals of
    /// `telemetry` (NaN without it) and what the task's reference asked for at t, `guidance`
    /// (a circle's centre and radius).
    #[must_use]
    pub fn new(
        t: f64,
        state: &VehicleState,
        actuation: &Actuation,
        telemetry: Option<&Telemetry>,
        guidance: &Guidance,
    ) -> Self {
        let Guidance::Circle(circle) = guidance;
        let signal = |f: fn(&Telemetry) -> f64| telemetry.map_or(f64::NAN, f);
        Self {
            t,
            x: state.x,
            y: state.y,
            psi: state.yaw,
            vx: state.vx,
            vy: state.vy,
            yaw_rate: state.yaw_rate,
            beta: state.sideslip(),
            delta: actuation.steering,
            omega: actuation.wheel_speed,
            kappa_est: signal(|t| t.kappa_est),
            kappa_ref: signal(|t| t.kappa_ref),
            center_x: circle.center[0],
            center_y: circle.center[1],
            radius_ref: circle.radius,
            beta_ref: signal(|t| t.beta_ref),
            fit_center_x: signal(|t| t.fit_center_x),
            fit_center_y: signal(|t| t.fit_center_y),
            mu_est: signal(|t| t.mu_est),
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
