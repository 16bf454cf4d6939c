//! The first entry into the drift: how far the steering turns in while the car builds its
//! sideslip.
//!
//! A car that starts below its drift's speed and turns in with grip draws a circle far
//! tighter than the task's: from rest on a 20 m circle (full-size, snow) the sideslip loop's
//! full lock at 1 m/s turns the car on a 3.6 m radius (κ̂ 0.28 against κ_ref 0.04 1/m), and
//! the car spends the next seconds inside the circle (47 % radius error at 8 s) before the
//! outer loop brings it back at its own slow rate. A car whose rear wheels already slide as
//! far as the drift's do (driven at least at the drift's wheel-to-car speed ratio ω_ff/V_ff)
//! does not need that grip turn: the driven axle has lost its lateral hold, and the car
//! rotates into the sideslip under power while the front steers only as far as the circle's
//! own curvature. So until |β̂| first reaches `until` × |β_ref|, while the rear slides so and
//! the car is slow enough to follow the steering's kinematic circle (full lock asks less
//! lateral acceleration, V̂² tan(δ_max)/L, than the drift's sliding rear holds, V_ff Ω; faster,
//! the turn rotates the car instead of tightening its path), the turn-in steering is limited
//! to the kinematic steer of `curvature_ratio` × κ_ref, atan(L · ratio · |κ_ref|). A car whose
//! wheels cannot yet outrun it (a small car on its motor controller's speed ramp) keeps its
//! grip turn, which is then the only way into the drift. The countersteer is never limited.
//! Measured in `docs/tuning.md` (session 14).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, non_negative};

/// Parameters of [`Entry`].
///
/// In TOML (under `[controller.overrides]`): `sideslip = { entry = { curvature_ratio = 1.5,
/// until = 0.5 } }`; omitted keys take the defaults, unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EntryParams {
    /// The turn-in limit's curvature over |κ_ref| [-], ≥ 0; 0 turns the limit off. Default
    /// 1.5.
    pub curvature_ratio: f64,
    /// The fraction of |β_ref| at which the entry is over [-], in (0, 1]. Default 0.5.
    pub until: f64,
}

impl Default for EntryParams {
    fn default() -> Self {
        Self {
            curvature_ratio: 1.5,
            until: 0.5,
        }
    }
}

impl EntryParams {
    /// No limit: the steering turns in as far as the sideslip loop asks (the authors' presets).
    #[must_use]
    pub fn disabled() -> Self {
        Self {
            curvature_ratio: 0.0,
            ..Self::default()
        }
    }

    /// Checks `curvature_ratio` ≥ 0 and `until` in (0, 1].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        non_negative("curvature_ratio", self.curvature_ratio)?;
        if !(self.until > 0.0 && self.until <= 1.0) {
            return Err(Error::InvalidParameter {
                name: "until".into(),
                value: self.until,
                reason: "a fraction of |beta_ref| in (0, 1]",
            });
        }
        Ok(())
    }
}

/// What [`Entry::limit`] reads of the step, in the counter-clockwise frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EntryInputs {
    /// Whether the estimate knows the sideslip (the sideslip loop acts on it).
    pub trusted: bool,
    /// The estimated sideslip β̂ \[rad\].
    pub beta: f64,
    /// The drift's sideslip β_ref \[rad\].
    pub beta_ref: f64,
    /// The target curvature κ_ref [1/m].
    pub kappa_ref: f64,
    /// The car's estimated speed V̂ [m/s].
    pub speed: f64,
    /// The rear wheels' speed the actuators apply now [rad/s].
    pub wheel_speed: f64,
    /// The drift's wheel-to-car speed ratio ω_ff/V_ff [rad/m].
    pub drift_slip: f64,
    /// The wheelbase L \[m\].
    pub wheelbase: f64,
    /// The drift's lateral acceleration V_ff Ω [m/s²]: what its sliding rear holds.
    pub lateral_acceleration: f64,
    /// The kinematic curvature of the steering's full lock toward the turn, tan(δ_max)/L
    /// [1/m].
    pub lock_curvature: f64,
}

/// Whether the first entry is over, latched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Entry {
    done: bool,
}

impl Entry {
    /// The largest steering toward the turn this step \[rad\] (counter-clockwise frame), or
    /// `None` when the turn-in is free: the entry is over (|β̂| has reached `until` × |β_ref|
    /// on a trusted estimate, once), the limit is off, the rear does not slide as far as the
    /// drift's, or the car is fast enough that full lock asks more lateral acceleration than
    /// the drift's (V̂² tan(δ_max)/L ≥ V_ff Ω: the car then rotates rather than tightening
    /// its path).
    pub fn limit(&mut self, params: &EntryParams, inputs: &EntryInputs) -> Option<f64> {
        if inputs.trusted && inputs.beta.abs() >= params.until * inputs.beta_ref.abs() {
            self.done = true;
        }
        let sliding = inputs.wheel_speed >= inputs.drift_slip * inputs.speed;
        // Below this speed the full-lock turn asks less lateral acceleration than the drift's
        // sliding rear holds, so the car follows the steering's kinematic circle [m/s].
        let kinematic = (inputs.lateral_acceleration / inputs.lock_curvature).sqrt();
        (!self.done && params.curvature_ratio > 0.0 && sliding && inputs.speed < kinematic)
            .then(|| (inputs.wheelbase * params.curvature_ratio * inputs.kappa_ref.abs()).atan())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs() -> EntryInputs {
        EntryInputs {
            trusted: true,
            beta: 0.0,
            beta_ref: -1.2,
            kappa_ref: 0.05,
            speed: 1.0,
            wheel_speed: 60.0,
            drift_slip: 9.0,
            wheelbase: 2.5,
            lateral_acceleration: 1.2,
            lock_curvature: 0.24,
        }
    }

    #[test]
    fn a_sliding_rear_turns_in_only_as_far_as_the_circle() {
        let mut entry = Entry::default();
        let params = EntryParams::default();
        let cap = entry.limit(&params, &inputs()).expect("limited");
        assert!((cap - (2.5_f64 * 1.5 * 0.05).atan()).abs() < 1e-12, "{cap}");
        // Wheels that do not outrun the car as the drift's do leave the grip turn free.
        let gripping = EntryInputs {
            wheel_speed: 8.0,
            ..inputs()
        };
        assert_eq!(entry.limit(&params, &gripping), None);
        assert_eq!(entry.limit(&EntryParams::disabled(), &inputs()), None);
        // Above √(V_ff Ω / κ_lock) (√5 m/s here) full lock rotates the car: free.
        let fast = EntryInputs {
            speed: 2.3,
            wheel_speed: 60.0,
            ..inputs()
        };
        assert_eq!(entry.limit(&params, &fast), None);
        let slow = EntryInputs { speed: 2.2, ..fast };
        assert!(entry.limit(&params, &slow).is_some());
    }

    #[test]
    fn the_entry_ends_once_at_the_trusted_fraction_of_the_sideslip() {
        let mut entry = Entry::default();
        let params = EntryParams::default();
        // An untrusted sideslip (a car near rest) does not end it.
        let noise = EntryInputs {
            trusted: false,
            beta: 3.0,
            ..inputs()
        };
        assert!(entry.limit(&params, &noise).is_some());
        let half = EntryInputs {
            beta: -0.6,
            ..inputs()
        };
        assert_eq!(entry.limit(&params, &half), None);
        // Latched: a later small sideslip does not bring the limit back.
        assert_eq!(entry.limit(&params, &inputs()), None);
    }

    #[test]
    fn invalid_parameters_are_named() {
        for (params, name) in [
            (
                EntryParams {
                    curvature_ratio: -1.0,
                    ..EntryParams::default()
                },
                "curvature_ratio",
            ),
            (
                EntryParams {
                    until: 0.0,
                    ..EntryParams::default()
                },
                "until",
            ),
            (
                EntryParams {
                    until: f64::NAN,
                    ..EntryParams::default()
                },
                "until",
            ),
        ] {
            match params.validate() {
                Err(Error::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{other:?}"),
            }
        }
        EntryParams::default().validate().expect("default valid");
    }
}
