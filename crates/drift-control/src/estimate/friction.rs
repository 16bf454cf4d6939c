//! The friction estimator: one μ for both axles over a sliding window (paper §III-A).
//!
//! The paper finds the μ that best explains the recent motion under the constant-μ tire model:
//! μ̂ = argmin_μ Σ_i ℓ2(f(X_i, U_i; μ), X_{i+1}). We discretise f by the midpoint rule: the
//! velocity increment of sample i is predicted as dt_i · a(X̄_i, U_i; μ), with X̄_i the midpoint of
//! X_i and X_{i+1}. The position increments do not depend on μ under this rule and drop out of
//! the minimisation. Of the velocity increments we fit the translational ones only:
//!
//! ```text
//! μ̂ = argmin_μ Σ_i ‖Δv_i − dt_i a_i(μ)‖²,    Δv_i = (ẋ, ẏ)_{i+1} − (ẋ, ẏ)_i   [m/s]
//! ```
//!
//! The yaw-rate increment is left out. Its constant-μ response, μ·m g l_f l_r (b_f − q_r)/(L I_z),
//! is a difference of the two axles' lateral friction directions, which in a drift nearly cancel:
//! it depends on the state far more than on μ, and it is where the constant-μ model and a real
//! tire differ most (the two axles' friction differs by a few per cent). On the 1/10 car, whose
//! yaw inertia is small, it outweighed the translation. On the Kalman estimate of its R 1 m
//! drift (closed loop on a fixed μ, realistic sensors; the sideslip loop swings the steering by
//! 0.11 rad RMS at about 2.5 Hz, faster than the filter's yaw acceleration follows) the yaw
//! component alone fitted μ 0.04 (0.127 on the true state), the translation 0.1385 (0.1364 on
//! the true state), for a drift whose constant-μ equilibrium has μ 0.1363; the three together
//! gave 0.118 ± 0.012. On the full-size car the yaw component carries about 1 % of the loss and
//! leaving it out moves μ̂ by 3e-4. The translation measures the friction force itself, μ m g in
//! the direction the model gives it, which is what the feedforward table's constant μ stands
//! for. What bias remains is the state estimate's: a Kalman filter's velocities run fast on a
//! tight circle (by 0.15 % on the full-size car's 10 m circle, 0.9–2.0 % on the rc10's 2–0.8 m,
//! 1.4 % on the rc5's 2.5 m), and μ̂ with them.
//!
//! Each a_i(μ) is exactly μ (c0 + c1 μ)/(L + k μ) ([`ConstantMuResponse`]): nearly affine, since
//! μ enters the denominator only through load transfer. The coefficients are computed once,
//! when a sample arrives; an estimate then runs Gauss–Newton on the scalar μ, warm-started at
//! the previous estimate and projected onto [μ_min, μ_max]. Its fixed point is the exact
//! stationary point of the loss, reached to 1e-12 in two to four iterations, each O(window).
//!
//! Only samples in which both axles slide enter the fit (combined slip ≥ `min_slip`): the
//! constant μ stands for the friction of tires sliding as they do in the drift. In the drifts of
//! the preset cars both axles slide at a combined slip of 0.91–0.96 (the full-size car on snow
//! and ice, the rc10 on its floor at R 0.8–2 m, the rc5 on asphalt), because the wheels' surface
//! runs 2.6–3.2 times faster than the car; in the grip phase of a start they run at 0.1–0.7, on
//! the flanks of the magic formula, where the friction is up to twice the drift's (0.19–0.38
//! against 0.136 on the rc10's floor). Fitted, those samples sent μ̂ to 0.2–0.3 during the small
//! car's start and, on a 0.8 m circle, held it at 0.32 in a grip turn the controller never left;
//! on the rc5 they sent it to 0.35–0.49 for a drift of 0.284.
//!
//! With too few sliding samples, or no excitation (pure rolling, standstill: the loss barely
//! depends on μ), the estimator keeps its previous value and says so.

use drift_model::{Actuation, ConstantMuResponse, Vehicle, VehicleState};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, non_negative, positive};

/// Friction-estimator configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrictionParams {
    /// Samples in the sliding window (one per control step). Default 50 (0.5 s at 100 Hz), as
    /// the reference recovers a friction drop within 0.5 s. With the realistic sensors (1 mm
    /// mocap) the fits of a held drift then spread by 1.3 % of μ̂ on the full-size car, 1.2 % on
    /// the rc10 and 0.6 % on the rc5: the velocity increments' noise is about the same on every
    /// car, and so is the signal, μ g.
    pub window: usize,
    /// Lower bound of μ̂ [-]. Default 0.01.
    pub mu_min: f64,
    /// Upper bound of μ̂ [-]. Default 1.5.
    pub mu_max: f64,
    /// μ̂ before the first excited window [-]. Default 0.12 (the reference car's snow drift).
    pub initial_mu: f64,
    /// Smallest RMS sensitivity |∂a/∂μ| of the window's translational accelerations for an
    /// estimate to be trusted [m/s²]. At a drift it is about g; at pure rolling it is 0.
    /// Default 1.0.
    pub min_sensitivity: f64,
    /// Smallest combined slip s = |(s_x, s_y)| of each axle for a sample to enter the fit [-]
    /// (the module docs say why). An estimate needs at least half the window sliding. Default
    /// 0.7: below the drifts' 0.91–0.96, above the start's grip phase.
    pub min_slip: f64,
    /// Largest standard deviation of the state estimate's translational acceleration, over g,
    /// for its transitions to enter the window [-] ([`FrictionEstimator::is_settled`]). σ_a/g
    /// is the μ that one sample can resolve: a Kalman filter starts at σ_a ≈ 22 m/s² with its
    /// velocity at 0, and its first tenth of a second of increments says nothing about μ (on
    /// the small car they sent a window of its start to μ̂ 0.087, for a drift of 0.136).
    /// Default 0.05 (the default filter settles at 0.009 within 0.3 s).
    pub max_acceleration_std: f64,
}

impl Default for FrictionParams {
    fn default() -> Self {
        Self {
            window: 50,
            mu_min: 0.01,
            mu_max: 1.5,
            initial_mu: 0.12,
            min_sensitivity: 1.0,
            min_slip: 0.7,
            max_acceleration_std: 0.05,
        }
    }
}

impl FrictionParams {
    /// Checks the window and bounds.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if !(2..=100_000).contains(&self.window) {
            #[expect(clippy::cast_precision_loss, reason = "only reported in the error")]
            return Err(Error::InvalidParameter {
                name: "window".into(),
                value: self.window as f64,
                reason: "must be between 2 and 100000 samples",
            });
        }
        positive("mu_min", self.mu_min)?;
        positive("mu_max", self.mu_max)?;
        if self.mu_max <= self.mu_min {
            return Err(Error::InvalidParameter {
                name: "mu_max".into(),
                value: self.mu_max,
                reason: "must be greater than mu_min",
            });
        }
        if !(self.mu_min..=self.mu_max).contains(&self.initial_mu) {
            return Err(Error::InvalidParameter {
                name: "initial_mu".into(),
                value: self.initial_mu,
                reason: "must lie in [mu_min, mu_max]",
            });
        }
        positive("min_sensitivity", self.min_sensitivity)?;
        non_negative("min_slip", self.min_slip)?;
        positive("max_acceleration_std", self.max_acceleration_std)?;
        Ok(())
    }
}

/// One estimate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FrictionEstimate {
    /// Estimated friction coefficient μ̂ [-].
    pub mu: f64,
    /// Whether the window was full, at least half of it sliding and excited enough for μ̂ to
    /// be fitted to it (otherwise μ̂ is the previous value).
    pub excited: bool,
    /// Samples of the window in which both axles slid, the ones the fit uses \[count\].
    pub sliding: usize,
    /// RMS sensitivity |∂a/∂μ| over the sliding samples [m/s²].
    pub sensitivity: f64,
    /// RMS norm of the fit's residual velocity increment per sliding sample [m/s].
    pub residual: f64,
}

/// What one sample contributes: its observed increment and the model's response.
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    /// Whether both axles slid at a combined slip of at least `min_slip`.
    sliding: bool,
    /// Increment of the world-frame velocity (ẋ, ẏ) [m/s].
    increment: [f64; 2],
    dt: f64,
    response: ConstantMuResponse,
}

/// The sliding-window friction estimator.
#[derive(Debug, Clone)]
pub struct FrictionEstimator {
    params: FrictionParams,
    vehicle: Vehicle,
    /// Ring buffer of `params.window` samples, allocated once.
    samples: Vec<Sample>,
    /// Index of the next write.
    head: usize,
    len: usize,
    mu: f64,
}

/// Gauss–Newton iterations allowed per estimate.
const MAX_ITERATIONS: usize = 8;

impl FrictionEstimator {
    /// An estimator for `vehicle`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] from [`FrictionParams::validate`].
    pub fn new(params: FrictionParams, vehicle: Vehicle) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            samples: vec![Sample::default(); params.window],
            params,
            vehicle,
            head: 0,
            len: 0,
            mu: params.initial_mu,
        })
    }

    /// Adds the transition from `previous` to `current` under `input`, `dt` \[s\] apart; its
    /// slips are those of the midpoint state. Transitions with a non-finite value or dt ≤ 0 are
    /// ignored.
    pub fn push(
        &mut self,
        previous: &VehicleState,
        input: &Actuation,
        current: &VehicleState,
        dt: f64,
    ) {
        let (a, b) = (previous.to_array(), current.to_array());
        let finite = a.iter().chain(&b).all(|v| v.is_finite())
            && input.steering.is_finite()
            && input.wheel_speed.is_finite();
        if !(finite && dt.is_finite() && dt > 0.0) {
            return;
        }
        let midpoint = VehicleState::from_array(std::array::from_fn(|i| 0.5 * (a[i] + b[i])));
        let response = self.vehicle.constant_mu_response(&midpoint, input);
        self.samples[self.head] = Sample {
            sliding: response.slip[0].min(response.slip[1]) >= self.params.min_slip,
            increment: [b[3] - a[3], b[4] - a[4]],
            dt,
            response,
        };
        self.head = (self.head + 1) % self.samples.len();
        self.len = (self.len + 1).min(self.samples.len());
    }

    /// Whether transitions of a state estimate whose translational acceleration has the
    /// standard deviation `acceleration_std` [m/s²] may enter the window: σ_a ≤
    /// `max_acceleration_std` · g. The caller that has the estimate's covariance asks, and
    /// skips the transitions of an unsettled filter.
    #[must_use]
    pub fn is_settled(&self, acceleration_std: f64) -> bool {
        acceleration_std <= self.params.max_acceleration_std * self.vehicle.params().gravity
    }

    /// Fits μ̂ to the sliding samples of the current window (allocation-free).
    pub fn estimate(&mut self) -> FrictionEstimate {
        let window = &self.samples[..self.len];
        let sliding = window.iter().filter(|s| s.sliding).count();
        let sensitivity = rms_sensitivity(window, self.mu);
        if self.len < self.samples.len()
            || 2 * sliding < self.len
            || sensitivity < self.params.min_sensitivity
        {
            return FrictionEstimate {
                mu: self.mu,
                excited: false,
                sliding,
                sensitivity,
                residual: rms_residual(window, self.mu),
            };
        }
        let (lo, hi) = (self.params.mu_min, self.params.mu_max);
        let mut mu = self.mu;
        for _ in 0..MAX_ITERATIONS {
            let (mut num, mut den) = (0.0, 0.0);
            for s in window.iter().filter(|s| s.sliding) {
                let a = s.response.acceleration(mu);
                let j = s.response.sensitivity(mu);
                for c in 0..2 {
                    let r = s.increment[c] - s.dt * a[c];
                    num += r * s.dt * j[c];
                    den += (s.dt * j[c]).powi(2);
                }
            }
            let next = (mu + num / den).clamp(lo, hi);
            let converged = (next - mu).abs() <= 1e-12 * mu;
            mu = next;
            if converged {
                break;
            }
        }
        self.mu = mu;
        FrictionEstimate {
            mu,
            excited: true,
            sliding,
            sensitivity: rms_sensitivity(window, mu),
            residual: rms_residual(window, mu),
        }
    }

    /// The current μ̂ [-].
    #[must_use]
    pub fn mu(&self) -> f64 {
        self.mu
    }

    /// Empties the window and returns μ̂ to its initial value.
    pub fn reset(&mut self) {
        self.head = 0;
        self.len = 0;
        self.mu = self.params.initial_mu;
    }
}

/// RMS over the window's sliding samples of |∂(ẍ, ÿ)/∂μ| at `mu` [m/s²]; 0 without any.
fn rms_sensitivity(window: &[Sample], mu: f64) -> f64 {
    rms(window, |s| {
        let j = s.response.sensitivity(mu);
        j[0] * j[0] + j[1] * j[1]
    })
}

/// RMS norm over the window's sliding samples of the residual velocity increment at `mu`
/// [m/s]; 0 without any.
fn rms_residual(window: &[Sample], mu: f64) -> f64 {
    rms(window, |s| {
        let a = s.response.acceleration(mu);
        (0..2).map(|c| (s.increment[c] - s.dt * a[c]).powi(2)).sum()
    })
}

/// √(mean of `square` over the window's sliding samples); 0 without any.
fn rms(window: &[Sample], square: impl Fn(&Sample) -> f64) -> f64 {
    let (sum, n) = window
        .iter()
        .filter(|s| s.sliding)
        .fold((0.0, 0_u32), |(sum, n), s| (sum + square(s), n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / f64::from(n)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drift_model::{Rk4, TireModel, TireParams, VehicleParams};
    use std::f64::consts::PI;

    fn car() -> Vehicle {
        Vehicle::new(VehicleParams::fullsize()).unwrap()
    }

    /// Drives the estimator with `steps` RK4 steps of the held equilibrium drift on `tire`.
    fn drift_on(tire: TireParams, steps: usize) -> FrictionEstimate {
        let (states, u) = crate::testing::steady_drift(tire.into(), steps);
        let mut est = FrictionEstimator::new(FrictionParams::default(), car()).unwrap();
        let mut last = FrictionEstimate::default();
        for pair in states.windows(2) {
            est.push(&pair[0], &u, &pair[1], 0.01);
            last = est.estimate();
        }
        last
    }

    #[test]
    fn recovers_the_snow_and_ice_drift_friction() {
        // spec.md §4: μ̂ 0.1216 on snow and 0.0743 on ice from model-generated drift data.
        let snow = drift_on(TireParams::SNOW, 60);
        assert!(snow.excited);
        assert!((snow.mu - 0.1216).abs() < 5e-4, "{snow:?}");
        let ice = drift_on(TireParams::ICE, 60);
        assert!((ice.mu - 0.0743).abs() < 5e-4, "{ice:?}");
    }

    fn rc10() -> Vehicle {
        Vehicle::new(VehicleParams::rc10()).unwrap()
    }

    #[test]
    fn recovers_the_floor_tire_drift_friction_of_the_small_car() {
        // The rc10 car on its floor tire, β −1.2 rad: both axles slide at a combined slip of
        // about 0.95, as the full-size car's do, so the constant-μ model fits the translation.
        let car = rc10();
        let tire = TireModel::from(TireParams::RC_FLOOR);
        for radius in [0.8, 1.0, 1.5, 2.0] {
            let want = crate::testing::matching_mu(&car, tire, radius, -1.2);
            let (states, u) = crate::testing::drift_of(&car, tire, radius, -1.2, 60);
            let mut est = FrictionEstimator::new(FrictionParams::default(), car).unwrap();
            for pair in states.windows(2) {
                est.push(&pair[0], &u, &pair[1], 0.01);
            }
            let e = est.estimate();
            assert!(e.excited, "{e:?}");
            assert!(
                (e.mu / want - 1.0).abs() < 2e-3,
                "R {radius}: {} vs {want}",
                e.mu
            );
        }
    }

    #[test]
    fn samples_of_a_grip_turn_do_not_enter_the_fit() {
        // The small car's drift, then a turn on gripping tires (wheels rolling at the car's
        // speed): their friction, the lateral acceleration over g, is not the drift's.
        let car = rc10();
        let tire = TireModel::from(TireParams::RC_FLOOR);
        let (drift, u) = crate::testing::drift_of(&car, tire, 1.0, -1.2, 60);
        let mut est = FrictionEstimator::new(FrictionParams::default(), car).unwrap();
        for pair in drift.windows(2) {
            est.push(&pair[0], &u, &pair[1], 0.01);
        }
        let held = est.estimate();
        assert!(held.excited && held.sliding == 50, "{held:?}");
        let rk4 = Rk4::new(0.01, 1).unwrap();
        let grip = Actuation {
            steering: 0.3,
            wheel_speed: 1.5 / 0.05,
        };
        let mut state = VehicleState {
            vx: 1.5,
            yaw_rate: 1.0,
            ..VehicleState::default()
        };
        let mut fits = Vec::new();
        for _ in 0..40 {
            let next = car.step(&state, &grip, &tire, &rk4);
            est.push(&state, &grip, &next, 0.01);
            state = next;
            fits.push(est.estimate());
        }
        // 10 grip samples of 50: the fit uses the 40 sliding ones.
        assert!(fits[9].excited && fits[9].sliding == 40, "{:?}", fits[9]);
        assert!((fits[9].mu / held.mu - 1.0).abs() < 2e-3, "{:?}", fits[9]);
        // Every fit uses the sliding samples only; with more than half the window gripping
        // there is none, and μ̂ is held.
        assert!(
            fits[..25]
                .iter()
                .all(|f| (f.mu / held.mu - 1.0).abs() < 2e-3)
        );
        let last = fits[39];
        assert!(!last.excited && last.sliding == 10, "{last:?}");
        assert!((last.mu - fits[24].mu).abs() < 1e-15);
        // The grip turn itself (a lateral acceleration of about 0.2 g) is far from the drift.
        let mut all = FrictionEstimator::new(
            FrictionParams {
                min_slip: 0.0,
                ..FrictionParams::default()
            },
            car,
        )
        .unwrap();
        let mut state = VehicleState {
            vx: 1.5,
            yaw_rate: 1.0,
            ..VehicleState::default()
        };
        for _ in 0..50 {
            let next = car.step(&state, &grip, &tire, &rk4);
            all.push(&state, &grip, &next, 0.01);
            state = next;
        }
        let turn = all.estimate();
        assert!(turn.mu > 1.3 * held.mu, "{turn:?}");
    }

    #[test]
    fn exact_on_constant_mu_data() {
        // Data from the constant-μ model itself: the fit is exact up to the discretisation.
        let car = car();
        let rk4 = Rk4::new(0.01, 1).unwrap();
        let tire = TireModel::Constant { mu: 0.2 };
        let input = Actuation {
            steering: 0.2,
            wheel_speed: 60.0, // both axles sliding (combined slip about 0.85)
        };
        let mut state = VehicleState {
            vx: 3.0,
            vy: -1.0,
            yaw_rate: 0.3,
            ..VehicleState::default()
        };
        let mut est = FrictionEstimator::new(FrictionParams::default(), car).unwrap();
        for _ in 0..50 {
            let next = car.step(&state, &input, &tire, &rk4);
            est.push(&state, &input, &next, rk4.dt);
            state = next;
        }
        let e = est.estimate();
        assert!(e.excited && (e.mu - 0.2).abs() < 1e-4, "{e:?}");
    }

    #[test]
    fn keeps_its_value_without_excitation() {
        // Rolling straight with no slip: the loss does not depend on μ.
        let car = car();
        let mut est = FrictionEstimator::new(FrictionParams::default(), car).unwrap();
        let state = VehicleState {
            vx: 5.0,
            ..VehicleState::default()
        };
        let input = Actuation {
            steering: 0.0,
            wheel_speed: 5.0 / 0.33,
        };
        for _ in 0..60 {
            est.push(&state, &input, &state, 0.01);
        }
        let e = est.estimate();
        assert!(!e.excited && e.mu == 0.12 && e.mu.is_finite(), "{e:?}");
        // At standstill too.
        est.reset();
        for _ in 0..60 {
            est.push(
                &VehicleState::default(),
                &Actuation::default(),
                &VehicleState::default(),
                0.01,
            );
        }
        assert!(!est.estimate().excited);
    }

    #[test]
    fn no_estimate_until_the_window_is_full_and_bad_samples_are_ignored() {
        let mut est = FrictionEstimator::new(FrictionParams::default(), car()).unwrap();
        let s = VehicleState {
            vx: 1.0,
            ..VehicleState::default()
        };
        let input = Actuation {
            steering: 0.3,
            wheel_speed: 20.0,
        };
        for _ in 0..49 {
            est.push(&s, &input, &s, 0.01);
        }
        est.push(&s, &input, &VehicleState { vx: f64::NAN, ..s }, 0.01);
        est.push(&s, &input, &s, 0.0);
        assert!(!est.estimate().excited);
    }

    #[test]
    fn tracks_a_friction_drop_within_half_a_second() {
        let car = car();
        let rk4 = Rk4::new(0.01, 1).unwrap();
        let snow = TireModel::from(TireParams::SNOW);
        let ice = TireModel::from(TireParams::ICE);
        let eq = car.drift_equilibria(10.0, -3.0 * PI / 8.0, &snow).unwrap()[0];
        let mut state = VehicleState {
            x: 10.0,
            vy: eq.speed,
            yaw: PI / 2.0 + 3.0 * PI / 8.0,
            yaw_rate: eq.yaw_rate(),
            ..VehicleState::default()
        };
        let mut est = FrictionEstimator::new(FrictionParams::default(), car).unwrap();
        let mut after = Vec::new();
        for k in 0..200 {
            let tire = if k < 100 { snow } else { ice };
            let next = car.step(&state, &eq.actuation(), &tire, &rk4);
            est.push(&state, &eq.actuation(), &next, rk4.dt);
            after.push(est.estimate().mu);
            state = next;
        }
        // 0.5 s (50 samples) after the drop the window holds only ice.
        assert!(after[99] > 0.12, "{}", after[99]);
        assert!(after[149] < 0.08, "{}", after[149]);
    }

    #[test]
    fn rejects_bad_params() {
        let bad = FrictionParams {
            mu_max: 0.001,
            ..FrictionParams::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(Error::InvalidParameter { name, .. }) if name == "mu_max"
        ));
        let tiny = FrictionParams {
            window: 1,
            ..FrictionParams::default()
        };
        assert!(tiny.validate().is_err());
    }
}
