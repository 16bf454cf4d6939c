//! The estimate the controller consumes: the vehicle state, its covariance, the curvature fit
//! and the friction estimate, from one component.
//!
//! [`StateEstimator`] holds the asynchronous Kalman filter, the curvature estimator and the
//! friction estimator. Per control step (period T):
//!
//! 1. sensor observations enter with their capture times, in any order
//!    ([`StateEstimator::observe`]);
//! 2. the state X̂ = [x, y, ψ, ẋ, ẏ, ψ̇] comes from the filter predicted to t
//!    ([`StateEstimator::estimate`]) or from elsewhere, for example the simulator's true state
//!    ([`StateEstimator::estimate_with_state`]); either way the same estimators follow;
//! 3. the curvature window takes (x, y, ẋ, ẏ, ψ̇) and is refitted every `fit_every` steps;
//! 4. the friction window takes the transition (X̂_prev, U_prev) → X̂, with U_prev the command
//!    applied since the previous estimate ([`StateEstimator::apply`]), once the filter's
//!    acceleration has settled ([`FrictionEstimator::is_settled`]), and is refitted every
//!    `friction_every` steps, half a period after the circle so that the two never share a step;
//! 5. the [`Estimate`] carries the state, the filter's covariance and the latest fits.
//!
//! Nothing allocates after [`StateEstimator::new`]. Units are SI; the world frame is x/y/z-up
//! with ψ counter-clockwise from +x.

use drift_model::{Actuation, Vehicle, VehicleState};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive};
use crate::estimate::curvature::{
    CurvatureEstimate, CurvatureEstimator, CurvatureParams, CurvatureSample,
};
use crate::estimate::friction::{FrictionEstimate, FrictionEstimator, FrictionParams};
use crate::estimate::kalman::{
    ACCELERATION_X, ACCELERATION_Y, KalmanFilter, KalmanParams, Observation, Outcome,
    StateCovariance, VELOCITY_X, VELOCITY_Y, YAW,
};

/// Where the grip μ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GripSource {
    /// The friction estimator's μ̂.
    Estimated(FrictionParams),
    /// A fixed μ [-] (the friction estimator does not run).
    Fixed {
        /// Friction coefficient [-].
        mu: f64,
    },
}

impl GripSource {
    /// The grip before the first fit [-]: the estimator's `initial_mu`, or the fixed μ.
    #[must_use]
    pub fn initial_mu(&self) -> f64 {
        match *self {
            Self::Estimated(p) => p.initial_mu,
            Self::Fixed { mu } => mu,
        }
    }
}

/// The estimator's configuration (see [`crate::DriftController::estimator`], which takes it
/// from the controller's configuration, its curvature window resolved for the task's drift).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorParams {
    /// Time between estimates, the control period T \[s\] (the Δt of the friction window's
    /// transitions), > 0.
    pub period: f64,
    /// The Kalman filter.
    pub kalman: KalmanParams,
    /// The curvature estimator.
    pub curvature: CurvatureParams,
    /// The grip: estimated (the friction estimator runs) or fixed.
    pub grip: GripSource,
    /// The circle is refitted every this many estimates \[count\], ≥ 1.
    pub fit_every: u32,
    /// μ̂ is refitted every this many estimates \[count\], ≥ 1.
    pub friction_every: u32,
}

impl EstimatorParams {
    /// Checks the period, the counts and every estimator's parameters.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        positive("period", self.period)?;
        for (name, value) in [
            ("fit_every", self.fit_every),
            ("friction_every", self.friction_every),
        ] {
            if value == 0 {
                return Err(Error::InvalidParameter {
                    name: name.into(),
                    value: 0.0,
                    reason: "must be >= 1",
                });
            }
        }
        self.kalman.validate().map_err(|e| e.within("kalman"))?;
        self.curvature
            .validate()
            .map_err(|e| e.within("curvature"))?;
        match self.grip {
            GripSource::Estimated(p) => p.validate().map_err(|e| e.within("grip")),
            GripSource::Fixed { mu } => positive("grip.mu", mu).map(|_| ()),
        }
    }
}

/// What the controller consumes at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Time the estimate refers to \[s\].
    pub t: f64,
    /// The vehicle state X̂ = [x, y, ψ, ẋ, ẏ, ψ̇] \[m, m, rad, m/s, m/s, rad/s\], world frame,
    /// ψ unwrapped.
    pub state: VehicleState,
    /// The Kalman filter's covariance of its nine states, in
    /// [`StateVector`](crate::estimate::kalman::StateVector)'s layout \[products of the
    /// entries' units\]; `None` for a state given from elsewhere.
    pub covariance: Option<StateCovariance>,
    /// The latest circle fit (κ̂ [1/m], centre \[m\]); `None` until the window is full.
    pub curvature: Option<CurvatureEstimate>,
    /// The latest friction estimate (μ̂ [-]); the fixed μ with [`GripSource::Fixed`].
    pub friction: FrictionEstimate,
}

/// The Kalman filter, the curvature estimator and the friction estimator behind one door.
///
/// ```
/// use drift_control::estimate::kalman::{Observation, PoseObservation};
/// use drift_control::estimate::state::StateEstimator;
/// use drift_control::reference::Reference;
/// use drift_control::{ControllerConfig, DriftController};
/// use drift_model::{Actuation, Vehicle, VehicleParams};
///
/// let car = Vehicle::new(VehicleParams::fullsize())?;
/// let controller = DriftController::new(ControllerConfig::default(), car, Reference::default())?;
/// let mut estimator = StateEstimator::new(controller.estimator(), car)?;
/// assert!(estimator.estimate(0.0).is_none(), "no estimate before the first pose");
/// for k in 0..100 {
///     let t = f64::from(k) * 0.01;
///     let pose = PoseObservation { t, x: 2.0 * t, y: 0.0, yaw: 0.0 }; // 2 m/s along +x
///     estimator.observe(&Observation::Pose(pose));
///     let estimate = estimator.estimate(t).expect("after a pose");
///     estimator.apply(&Actuation { steering: 0.0, wheel_speed: 5.0 });
///     assert!(estimate.covariance.is_some());
/// }
/// let last = estimator.estimate(1.0).expect("after a pose");
/// assert!((last.state.vx - 2.0).abs() < 0.05);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct StateEstimator {
    params: EstimatorParams,
    kalman: KalmanFilter,
    curvature: CurvatureEstimator,
    /// `None` with a fixed grip.
    friction: Option<FrictionEstimator>,
    /// Estimates since the start or the last [`restart`](Self::restart) \[count\].
    steps: u64,
    /// The last circle fit.
    fit: Option<CurvatureEstimate>,
    /// The last friction estimate.
    friction_estimate: FrictionEstimate,
    /// The state of the last estimate.
    previous: Option<VehicleState>,
    /// The command applied since the last estimate.
    input: Option<Actuation>,
}

impl StateEstimator {
    /// An estimator for `vehicle` (the friction estimator's model), waiting for its first pose.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if `params` does not [validate](EstimatorParams::validate).
    pub fn new(params: EstimatorParams, vehicle: Vehicle) -> Result<Self> {
        params.validate()?;
        let friction = match params.grip {
            GripSource::Estimated(p) => Some(FrictionEstimator::new(p, vehicle)?),
            GripSource::Fixed { .. } => None,
        };
        Ok(Self {
            kalman: KalmanFilter::new(params.kalman)?,
            curvature: CurvatureEstimator::new(params.curvature)?,
            friction,
            steps: 0,
            fit: None,
            friction_estimate: initial_friction(&params.grip),
            previous: None,
            input: None,
            params,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn params(&self) -> &EstimatorParams {
        &self.params
    }

    /// The Kalman filter, for its estimate alone (no fits) and its telemetry.
    #[must_use]
    pub fn filter(&self) -> &KalmanFilter {
        &self.kalman
    }

    /// Hands an observation to the Kalman filter (see [`KalmanFilter::observe`]).
    pub fn observe(&mut self, observation: &Observation) -> Outcome {
        self.kalman.observe(observation)
    }

    /// The command applied from the last estimate on: the input U of the transition to the
    /// next estimate, for the friction window. Without it the next transition is skipped.
    pub fn apply(&mut self, command: &Actuation) {
        self.input = Some(*command);
    }

    /// The input of the next friction transition, as [`apply`](Self::apply) left it.
    #[cfg(test)]
    pub(crate) fn input(&self) -> Option<Actuation> {
        self.input
    }

    /// The estimate at time `t` \[s\] from the Kalman filter predicted to `t`, with its
    /// covariance, after the curvature and friction estimators have taken it; `None` (and no
    /// estimator runs) before the first pose.
    pub fn estimate(&mut self, t: f64) -> Option<Estimate> {
        if !self.kalman.is_initialised() {
            return None;
        }
        let filtered = self.kalman.estimate_at(t);
        Some(self.follow(t, filtered.vehicle_state(), Some(filtered.covariance)))
    }

    /// The estimate at time `t` \[s\] on a state given from elsewhere (the simulator's true
    /// state, for example), after the curvature and friction estimators have taken it; no
    /// covariance.
    pub fn estimate_with_state(&mut self, t: f64, state: &VehicleState) -> Estimate {
        self.follow(t, *state, None)
    }

    /// Restarts the curvature and friction estimators (empty windows, μ̂ at its initial value,
    /// the fit schedules from step 0); the Kalman filter keeps running.
    pub fn restart(&mut self) {
        self.curvature.reset();
        if let Some(f) = &mut self.friction {
            f.reset();
        }
        self.steps = 0;
        self.fit = None;
        self.friction_estimate = initial_friction(&self.params.grip);
        self.previous = None;
        self.input = None;
    }

    /// Feeds `state` at `t` \[s\] to the curvature and friction estimators.
    fn follow(
        &mut self,
        t: f64,
        state: VehicleState,
        covariance: Option<StateCovariance>,
    ) -> Estimate {
        self.curvature.push(CurvatureSample::from(&state));
        if self.steps.is_multiple_of(u64::from(self.params.fit_every)) {
            self.fit = self.curvature.estimate();
        }
        let transition = self.previous.zip(self.input.take());
        if let (Some(friction), Some((previous, input))) = (self.friction.as_mut(), transition) {
            // The filter's start-up: its velocity jumps from 0 to the car's, and such
            // increments would be fitted as friction.
            let settled = covariance.is_none_or(|p| {
                friction.is_settled(
                    p[(ACCELERATION_X, ACCELERATION_X)]
                        .max(p[(ACCELERATION_Y, ACCELERATION_Y)])
                        .sqrt(),
                )
            });
            if settled {
                friction.push(&previous, &input, &state, self.params.period);
            }
            // Offset by half a period from the curvature fit, so that the two never share a step.
            let period = u64::from(self.params.friction_every);
            if (self.steps + period / 2).is_multiple_of(period) {
                self.friction_estimate = friction.estimate();
            }
        }
        self.previous = Some(state);
        self.steps += 1;
        Estimate {
            t,
            state,
            covariance,
            curvature: self.fit,
            friction: self.friction_estimate,
        }
    }
}

impl Estimate {
    /// The standard deviation of the sideslip β = χ − ψ that the covariance gives \[rad\]:
    /// the course χ's, (n·Σ_v·n)/V² with n the unit normal to the velocity, and the yaw's,
    /// which the filter keeps uncorrelated (its axes are independent). Unbounded at rest;
    /// `None` for a state given from elsewhere (known exactly).
    #[must_use]
    pub fn sideslip_std(&self) -> Option<f64> {
        let p = self.covariance?;
        let s = &self.state;
        let speed = s.speed();
        if speed == 0.0 {
            return Some(f64::INFINITY);
        }
        let (nx, ny) = (-s.vy / speed, s.vx / speed);
        let course = nx * nx * p[(VELOCITY_X, VELOCITY_X)]
            + 2.0 * nx * ny * p[(VELOCITY_X, VELOCITY_Y)]
            + ny * ny * p[(VELOCITY_Y, VELOCITY_Y)];
        Some((course / (speed * speed) + p[(YAW, YAW)]).sqrt())
    }
}

/// The friction estimate before the first fit: μ at `grip`'s initial value, not excited.
fn initial_friction(grip: &GripSource) -> FrictionEstimate {
    FrictionEstimate {
        mu: grip.initial_mu(),
        ..FrictionEstimate::default()
    }
}

#[cfg(test)]
mod tests {
    use drift_model::{TireParams, VehicleParams};

    use super::*;
    use crate::ControllerConfig;
    use crate::estimate::kalman::{PoseObservation, YawRateObservation};

    fn params(config: &ControllerConfig) -> EstimatorParams {
        let car = Vehicle::new(VehicleParams::fullsize()).expect("valid");
        crate::DriftController::new(config.clone(), car, crate::reference::Reference::default())
            .expect("valid")
            .estimator()
    }

    fn estimator(config: &ControllerConfig) -> StateEstimator {
        let car = Vehicle::new(VehicleParams::fullsize()).expect("valid");
        StateEstimator::new(params(config), car).expect("valid")
    }

    /// The full-size car's steady drift on snow (R 10 m, β −3π/8) at 100 Hz, as (state,
    /// actuation) pairs.
    fn drift(seconds: f64) -> Vec<(VehicleState, Actuation)> {
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a few hundred steps"
        )]
        let n = (seconds / 0.01).round() as usize;
        let (states, u) = crate::testing::steady_drift(TireParams::SNOW.into(), n);
        states[..n].iter().map(|&s| (s, u)).collect()
    }

    #[test]
    fn parameters_are_validated() {
        let good = params(&ControllerConfig::default());
        assert!(good.validate().is_ok());
        for bad in [
            EstimatorParams {
                period: 0.0,
                ..good
            },
            EstimatorParams {
                fit_every: 0,
                ..good
            },
            EstimatorParams {
                friction_every: 0,
                ..good
            },
            EstimatorParams {
                grip: GripSource::Fixed { mu: -1.0 },
                ..good
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn the_filter_and_a_given_state_go_through_the_same_estimators() {
        let config = ControllerConfig::default();
        let (mut filtered, mut given) = (estimator(&config), estimator(&config));
        let mut last = None;
        for (k, (s, u)) in drift(3.0).iter().enumerate() {
            #[expect(clippy::cast_precision_loss, reason = "k < 300")]
            let t = k as f64 * 0.01;
            filtered.observe(&Observation::Pose(PoseObservation {
                t,
                x: s.x,
                y: s.y,
                yaw: s.yaw,
            }));
            filtered.observe(&Observation::YawRate(YawRateObservation {
                t,
                yaw_rate: s.yaw_rate,
            }));
            let a = filtered.estimate(t).expect("after a pose");
            let b = given.estimate_with_state(t, s);
            assert!(a.covariance.is_some() && b.covariance.is_none());
            assert_eq!(b.state, *s);
            filtered.apply(u);
            given.apply(u);
            last = Some((a, b));
        }
        let (a, b) = last.expect("ran");
        let (ka, kb) = (a.curvature.expect("a fit"), b.curvature.expect("a fit"));
        assert!((kb.kappa - 0.1).abs() < 1e-3, "κ̂ {}", kb.kappa);
        assert!(
            (ka.kappa - kb.kappa).abs() < 5e-3,
            "{} vs {}",
            ka.kappa,
            kb.kappa
        );
        assert!(a.friction.excited && b.friction.excited);
        assert!(
            (a.friction.mu - b.friction.mu).abs() < 0.02,
            "μ̂ {a:?} vs {b:?}"
        );
    }

    #[test]
    fn without_an_applied_command_the_friction_window_stays_empty() {
        let mut e = estimator(&ControllerConfig::default());
        for (k, (s, _)) in drift(2.0).iter().enumerate() {
            #[expect(clippy::cast_precision_loss, reason = "k < 200")]
            let out = e.estimate_with_state(k as f64 * 0.01, s);
            assert!(!out.friction.excited);
        }
    }

    #[test]
    fn a_restart_empties_the_fits_and_keeps_the_filter() {
        let mut e = estimator(&ControllerConfig::default());
        for (k, (s, u)) in drift(2.0).iter().enumerate() {
            #[expect(clippy::cast_precision_loss, reason = "k < 200")]
            let t = k as f64 * 0.01;
            e.observe(&Observation::Pose(PoseObservation {
                t,
                x: s.x,
                y: s.y,
                yaw: s.yaw,
            }));
            e.estimate(t);
            e.apply(u);
        }
        let before = e.filter().telemetry();
        e.restart();
        let out = e.estimate(2.0).expect("the filter kept its poses");
        assert!(out.curvature.is_none());
        assert!((out.friction.mu - 0.12).abs() < 1e-15 && !out.friction.excited);
        assert_eq!(e.filter().telemetry(), before);
    }

    /// The small car's friction estimates of its R 1 m drift (β −1.2 rad, floor tire), run open
    /// loop for `seconds` with the steering of the equilibrium plus `wobble` \[rad\] at 2 Hz
    /// (the closed loop's sideslip corrections), observed at 100 Hz through the filter: poses
    /// with 1 mm and 0.2° noise, the yaw rate with 0.01 rad/s, from the filter's first pose on.
    /// Returns the constant μ of the drift's equilibrium and the friction estimate of every step.
    fn small_car_filtered(
        seconds: f64,
        wobble: f64,
        grip: FrictionParams,
    ) -> (f64, Vec<FrictionEstimate>) {
        use drift_model::{Rk4, TireModel};
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let car = Vehicle::new(VehicleParams::rc10()).expect("valid");
        let tire = TireModel::from(TireParams::RC_FLOOR);
        let circle = crate::reference::Circle {
            radius: 1.0,
            ..crate::reference::Circle::default()
        };
        let config = ControllerConfig {
            sideslip: crate::SideslipLoop {
                beta_ref: -1.2,
                ..crate::SideslipLoop::default()
            },
            grip: GripSource::Estimated(grip),
            ..ControllerConfig::default()
        };
        let controller = crate::DriftController::new(config, car, circle.into()).expect("valid");
        let mut e = StateEstimator::new(controller.estimator(), car).expect("valid");
        let (start, u) = crate::testing::drift_of(&car, tire, 1.0, -1.2, 0);
        let rk4 = Rk4::new(0.01, 1).expect("valid");
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let mut noise = |sigma: f64| {
            let z: f64 = StandardNormal.sample(&mut rng);
            sigma * z
        };
        let mut state = start[0];
        let mut out = Vec::new();
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a few thousand steps"
        )]
        for k in 0..(seconds / 0.01).round() as usize {
            #[expect(clippy::cast_precision_loss, reason = "a few thousand steps")]
            let t = k as f64 * 0.01;
            e.observe(&Observation::Pose(PoseObservation {
                t,
                x: state.x + noise(0.001),
                y: state.y + noise(0.001),
                yaw: state.yaw + noise(0.0035),
            }));
            e.observe(&Observation::YawRate(YawRateObservation {
                t,
                yaw_rate: state.yaw_rate + noise(0.01),
            }));
            out.push(e.estimate(t).expect("after a pose").friction);
            let input = Actuation {
                steering: u.steering + wobble * (2.0 * std::f64::consts::PI * 2.5 * t).sin(),
                ..u
            };
            e.apply(&input);
            state = car.step(&state, &input, &tire, &rk4);
        }
        (crate::testing::matching_mu(&car, tire, 1.0, -1.2), out)
    }

    #[test]
    fn the_small_cars_filtered_drift_gives_the_friction_of_its_equilibrium() {
        // Held, and with a 0.1 rad steering wobble at 2.5 Hz (the closed loop's sideslip loop
        // swings the steering by 0.11 rad RMS at about that rate): the estimate stays within
        // 3.5 % of the drift's constant μ (+1.5 % and +2.7 %: the filter's velocities on the
        // 1 m circle are 1.6 % fast). With the yaw-rate increments in the fit the wobble pulled
        // μ̂ 6 % low.
        for wobble in [0.0, 0.1] {
            let (want, fits) = small_car_filtered(12.0, wobble, FrictionParams::default());
            let fits = &fits[200..];
            assert!(fits.iter().all(|f| f.excited));
            #[expect(clippy::cast_precision_loss, reason = "a thousand estimates")]
            let n = fits.len() as f64;
            let mean = fits.iter().map(|f| f.mu).sum::<f64>() / n;
            let sd = (fits.iter().map(|f| (f.mu - mean).powi(2)).sum::<f64>() / n).sqrt();
            assert!(
                (mean / want - 1.0).abs() < 0.035,
                "wobble {wobble}: {mean} vs {want}"
            );
            assert!(sd / want < 0.03, "wobble {wobble}: spread {sd}");
        }
    }

    #[test]
    fn the_filters_start_up_stays_out_of_the_friction_window() {
        // The small car's drift from the filter's first pose: the first fit is within 3 % of
        // the drift's μ (+1 %). With the start-up's increments in the window it was 14 % low.
        let first = |grip| {
            let (want, fits) = small_car_filtered(1.0, 0.0, grip);
            let first = fits.iter().find(|f| f.excited).expect("a fit within 1 s");
            first.mu / want - 1.0
        };
        let settled = first(FrictionParams::default());
        let unsettled = first(FrictionParams {
            max_acceleration_std: 1e9,
            ..FrictionParams::default()
        });
        assert!(settled.abs() < 0.03, "{settled}");
        assert!(unsettled < -0.1, "{unsettled}");
    }

    #[test]
    fn the_sideslip_deviation_adds_the_courses_and_the_yaws() {
        let mut covariance = StateCovariance::zeros();
        // 0.03 m/s across a 2 m/s velocity along x, 0.5 m/s along it (which leaves β alone).
        covariance[(VELOCITY_Y, VELOCITY_Y)] = 0.03 * 0.03;
        covariance[(VELOCITY_X, VELOCITY_X)] = 0.5 * 0.5;
        covariance[(YAW, YAW)] = 0.02 * 0.02;
        let moving = VehicleState {
            vx: 2.0,
            ..VehicleState::default()
        };
        let estimate = |state: VehicleState, covariance| Estimate {
            t: 0.0,
            state,
            covariance,
            curvature: None,
            friction: FrictionEstimate::default(),
        };
        let std = estimate(moving, Some(covariance)).sideslip_std().unwrap();
        assert!((std - 0.015_f64.hypot(0.02)).abs() < 1e-12, "{std}");
        let at_rest = estimate(VehicleState::default(), Some(covariance));
        assert_eq!(at_rest.sideslip_std(), Some(f64::INFINITY));
        assert_eq!(estimate(moving, None).sideslip_std(), None);
    }

    #[test]
    fn a_fixed_grip_runs_no_friction_estimator() {
        let config = ControllerConfig {
            grip: GripSource::Fixed { mu: 0.3 },
            ..ControllerConfig::default()
        };
        let mut e = estimator(&config);
        for (k, (s, u)) in drift(1.0).iter().enumerate() {
            #[expect(clippy::cast_precision_loss, reason = "k < 100")]
            let out = e.estimate_with_state(k as f64 * 0.01, s);
            assert!((out.friction.mu - 0.3).abs() < 1e-15);
            e.apply(u);
        }
    }
}
