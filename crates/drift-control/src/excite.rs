//! The excitation manoeuvre: a scripted open-loop drive that takes the tire across its slip
//! range, for identifying the car from its own log (`drift identify`).
//!
//! The script holds pseudo-random levels of steering and of the wheels' surface speed, each
//! for its own hold time (the wheel's hold is the steering's times the golden ratio, so the
//! two never fall into step): steering steps within ±`steering`, every other steering hold with
//! a sine of two to four cycles on top (a sweep of the yaw dynamics), and wheel surface speeds
//! between `grip_speed` (rolling) and `drift_speed` (both axles sliding), the level scaled by
//! |δ|/`steering` (fast wheels only while turning: straight, they would race off the floor), so
//! that the log holds steps into and out of drift in both directions. Above `max_speed` the
//! wheels fall back to `grip_speed`. The levels come from a hash of the seed and
//! the hold's index: the same seed gives the same script, bit for bit.
//!
//! A geofence keeps the car on the declared floor: when the estimated position comes within
//! `margin` of the floor's edge, the script yields to a return law (the wheels at
//! `grip_speed`, steering toward the floor's centre, δ = clamp(bearing − course, ±`steering`),
//! course the direction of travel) until the car is back within half the floor's smaller
//! half-extent of its centre. Without an estimate (before the first pose) the command is rest:
//! straight wheels, stopped.
//!
//! ```
//! use drift_control::excite::{ExciteParams, Excitation, Floor};
//! use drift_model::VehicleState;
//!
//! let params = ExciteParams {
//!     floor: Floor { x_min: -3.0, x_max: 3.0, y_min: -3.0, y_max: 3.0 },
//!     margin: 0.5,
//!     steering: 0.35,
//!     grip_speed: 1.0,
//!     drift_speed: 4.0,
//!     hold: 1.5,
//!     max_speed: 2.0,
//! };
//! let mut script = Excitation::new(params, 0.05, 7)?; // rear wheel radius \[m\], seed
//! let at_rest = VehicleState::default();
//! let command = script.command(2.0, Some(&at_rest));
//! assert!(command.steering.abs() <= 0.35);
//! assert!((1.0 / 0.05..=4.0 / 0.05).contains(&command.wheel_speed));
//! # Ok::<(), drift_control::Error>(())
//! ```

use std::f64::consts::PI;

use drift_model::{Actuation, VehicleState, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive};
use crate::estimate::state::StateEstimator;

/// The golden ratio φ: the wheel's hold over the steering's [-].
const GOLDEN_RATIO: f64 = 1.618_033_988_749_895;

/// Below this fraction of `grip_speed` the course is taken from the heading instead of the
/// velocity [-].
const COURSE_SPEED_FRACTION: f64 = 0.1;

/// A rectangle of floor in the world frame \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Floor {
    /// Smallest x \[m\].
    pub x_min: f64,
    /// Largest x \[m\].
    pub x_max: f64,
    /// Smallest y \[m\].
    pub y_min: f64,
    /// Largest y \[m\].
    pub y_max: f64,
}

impl Floor {
    fn center(&self) -> (f64, f64) {
        (
            0.5 * (self.x_min + self.x_max),
            0.5 * (self.y_min + self.y_max),
        )
    }

    /// Half the smaller side \[m\].
    fn half_extent(&self) -> f64 {
        0.5 * (self.x_max - self.x_min).min(self.y_max - self.y_min)
    }
}

/// The `[excite]` table: the manoeuvre's floor and levels. Every key is required: the levels
/// belong to the car (its speeds, its steering range), so there are no defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExciteParams {
    /// The declared floor area \[m\].
    pub floor: Floor,
    /// Distance from the floor's edge at which the geofence's return law takes over \[m\],
    /// > 0 and below half the floor's smaller side.
    pub margin: f64,
    /// Steering amplitude: levels within ±`steering` \[rad\], > 0.
    pub steering: f64,
    /// The wheels' surface speed ω r of the rolling levels and of the return law [m/s], > 0.
    pub grip_speed: f64,
    /// The wheels' surface speed ω r of the fastest sliding level [m/s], > `grip_speed`.
    pub drift_speed: f64,
    /// How long the script holds a steering level \[s\], > 0.
    pub hold: f64,
    /// Speed above which the wheels fall back to `grip_speed` [m/s], > `grip_speed`: a speed
    /// guard that keeps the car on the floor.
    pub max_speed: f64,
}

impl ExciteParams {
    /// Checks every value.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the key (`floor.x_max`, `margin`, …).
    pub fn validate(&self) -> Result<()> {
        let f = &self.floor;
        for (name, value) in [
            ("floor.x_min", f.x_min),
            ("floor.x_max", f.x_max),
            ("floor.y_min", f.y_min),
            ("floor.y_max", f.y_max),
        ] {
            if !value.is_finite() {
                return Err(invalid(name, value, "must be finite"));
            }
        }
        if f.x_max <= f.x_min {
            return Err(invalid("floor.x_max", f.x_max, "must be > floor.x_min"));
        }
        if f.y_max <= f.y_min {
            return Err(invalid("floor.y_max", f.y_max, "must be > floor.y_min"));
        }
        positive("margin", self.margin)?;
        if self.margin >= f.half_extent() {
            return Err(invalid(
                "margin",
                self.margin,
                "must be below half the floor's smaller side",
            ));
        }
        positive("steering", self.steering)?;
        positive("grip_speed", self.grip_speed)?;
        positive("drift_speed", self.drift_speed)?;
        if self.drift_speed <= self.grip_speed {
            return Err(invalid(
                "drift_speed",
                self.drift_speed,
                "must be > grip_speed",
            ));
        }
        positive("hold", self.hold)?;
        if !(self.max_speed.is_finite() && self.max_speed > self.grip_speed) {
            return Err(invalid("max_speed", self.max_speed, "must be > grip_speed"));
        }
        Ok(())
    }
}

fn invalid(name: &str, value: f64, reason: &'static str) -> Error {
    Error::InvalidParameter {
        name: name.to_owned(),
        value,
        reason,
    }
}

/// The script and its geofence's state.
#[derive(Debug, Clone)]
pub struct Excitation {
    params: ExciteParams,
    /// Rear wheel radius r \[m\]: surface speeds to wheel speeds.
    wheel_radius: f64,
    seed: u64,
    /// Whether the return law has the car.
    returning: bool,
}

impl Excitation {
    /// The script of `params` for a car of rear wheel radius `wheel_radius` \[m\], its levels
    /// drawn from `seed`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if `params` does not validate or the radius is not > 0.
    pub fn new(params: ExciteParams, wheel_radius: f64, seed: u64) -> Result<Self> {
        params.validate()?;
        positive("wheel_radius", wheel_radius)?;
        Ok(Self {
            params,
            wheel_radius,
            seed,
            returning: false,
        })
    }

    /// Whether the geofence's return law set the last command.
    #[must_use]
    pub fn returning(&self) -> bool {
        self.returning
    }

    /// One step at script time `t` \[s\] through `estimator` at its time `at` \[s\]: the command on
    /// its estimate (on `truth` when given, the simulator's ideal sensors), handed back to it
    /// as the input until the next step, and the state it was computed on (`None` before the
    /// first pose). The step of the simulator and the car.
    pub fn step_through(
        &mut self,
        estimator: &mut StateEstimator,
        t: f64,
        at: f64,
        truth: Option<&VehicleState>,
    ) -> (Actuation, Option<VehicleState>) {
        let estimated = match truth {
            Some(state) => Some(estimator.estimate_with_state(at, state).state),
            None => estimator.estimate(at).map(|e| e.state),
        };
        let command = self.command(t, estimated.as_ref());
        estimator.apply(&command);
        (command, estimated)
    }

    /// The command at time `t` \[s\] on the estimated state (`None` before the first pose: rest).
    pub fn command(&mut self, t: f64, estimate: Option<&VehicleState>) -> Actuation {
        let Some(state) = estimate else {
            return Actuation::default();
        };
        let p = &self.params;
        let floor = &p.floor;
        let (cx, cy) = floor.center();
        let outside = state.x < floor.x_min + p.margin
            || state.x > floor.x_max - p.margin
            || state.y < floor.y_min + p.margin
            || state.y > floor.y_max - p.margin;
        if outside {
            self.returning = true;
        } else if self.returning && (state.x - cx).hypot(state.y - cy) < 0.5 * floor.half_extent() {
            self.returning = false;
        }
        if self.returning {
            let course = if state.speed() > COURSE_SPEED_FRACTION * p.grip_speed {
                state.vy.atan2(state.vx)
            } else {
                state.yaw
            };
            let bearing = (cy - state.y).atan2(cx - state.x);
            return Actuation {
                steering: wrap_angle(bearing - course).clamp(-p.steering, p.steering),
                wheel_speed: p.grip_speed / self.wheel_radius,
            };
        }
        let steering_hold = (t / p.hold).floor();
        let phase = t / p.hold - steering_hold;
        let k = hold_index(steering_hold);
        let mut steering = p.steering * (2.0 * unit(self.seed, 2 * k) - 1.0);
        if k % 2 == 1 {
            let cycles = 2.0 + (3.0 * unit(self.seed, 2 * k + 1)).floor();
            steering += 0.5 * p.steering * (2.0 * PI * cycles * phase).sin();
        }
        let steering = steering.clamp(-p.steering, p.steering);
        let wheel_hold = hold_index((t / (p.hold * GOLDEN_RATIO)).floor());
        let level = unit(self.seed ^ WHEEL_STREAM, wheel_hold) * steering.abs() / p.steering;
        let surface = if state.speed() > p.max_speed {
            p.grip_speed
        } else {
            p.grip_speed + (p.drift_speed - p.grip_speed) * level
        };
        Actuation {
            steering,
            wheel_speed: surface / self.wheel_radius,
        }
    }
}

/// Salt of the wheel levels' stream, apart from the steering's.
const WHEEL_STREAM: u64 = 0x005e_ed0f_3ee1;

/// A hold's index from its floored time (negative times count as hold 0).
fn hold_index(floored: f64) -> u64 {
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a non-negative whole number of holds, far below 2^53"
    )]
    let k = floored.max(0.0) as u64;
    k
}

/// A uniform number in [0, 1) from `seed` and `index` (SplitMix64 of their mix): portable,
/// the same bits everywhere.
fn unit(seed: u64, index: u64) -> f64 {
    let mut z = seed
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .wrapping_add(index.wrapping_add(1).wrapping_mul(0xbf58_476d_1ce4_e5b9));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    #[expect(
        clippy::cast_precision_loss,
        reason = "the top 53 bits are exact in an f64"
    )]
    let u = (z >> 11) as f64 / (1u64 << 53) as f64;
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ExciteParams {
        ExciteParams {
            floor: Floor {
                x_min: -3.0,
                x_max: 3.0,
                y_min: -2.0,
                y_max: 2.0,
            },
            margin: 0.4,
            steering: 0.3,
            grip_speed: 1.0,
            drift_speed: 4.0,
            hold: 1.0,
            max_speed: 10.0,
        }
    }

    #[test]
    fn levels_cover_the_range_and_repeat_with_the_seed() {
        let mut a = Excitation::new(params(), 0.05, 3).unwrap();
        let mut b = Excitation::new(params(), 0.05, 3).unwrap();
        let mut c = Excitation::new(params(), 0.05, 4).unwrap();
        let centre = VehicleState::default();
        let (mut steer, mut wheel) = (Vec::new(), Vec::new());
        let mut differs = false;
        for i in 0..18_000 {
            let t = f64::from(i) * 0.01;
            let x = a.command(t, Some(&centre));
            let y = b.command(t, Some(&centre));
            assert_eq!(x.steering.to_bits(), y.steering.to_bits());
            assert_eq!(x.wheel_speed.to_bits(), y.wheel_speed.to_bits());
            differs |= c.command(t, Some(&centre)) != x;
            steer.push(x.steering);
            wheel.push(x.wheel_speed * 0.05);
        }
        assert!(differs);
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(min(&steer) < -0.27 && max(&steer) > 0.27);
        assert!(min(&steer) >= -0.3 && max(&steer) <= 0.3);
        assert!(
            min(&wheel) < 1.01 && max(&wheel) > 3.5,
            "{} {}",
            min(&wheel),
            max(&wheel)
        );
        assert!(min(&wheel) >= 1.0 && max(&wheel) <= 4.0);
    }

    #[test]
    fn the_geofence_turns_the_car_back_toward_the_floor() {
        let mut script = Excitation::new(params(), 0.05, 1).unwrap();
        // At the +x edge, driving +x: steer all the way round, at the grip speed.
        let edge = VehicleState {
            x: 2.8,
            vx: 1.0,
            ..Default::default()
        };
        let c = script.command(5.0, Some(&edge));
        assert!(script.returning());
        assert_eq!(c.steering.abs(), 0.3);
        assert!((c.wheel_speed - 20.0).abs() < 1e-12);
        // Still returning between the edge and the inner disc; released near the centre.
        let between = VehicleState {
            x: 1.5,
            vx: -1.0,
            ..Default::default()
        };
        let c = script.command(5.1, Some(&between));
        assert!(script.returning());
        assert!(c.steering.abs() < 1e-12, "heading for the centre: {c:?}");
        script.command(
            5.2,
            Some(&VehicleState {
                x: 0.5,
                vx: -1.0,
                ..Default::default()
            }),
        );
        assert!(!script.returning());
    }

    #[test]
    fn no_estimate_is_rest_and_bad_values_are_named() {
        let mut script = Excitation::new(params(), 0.05, 1).unwrap();
        assert_eq!(script.command(3.0, None), Actuation::default());
        let mut p = params();
        p.drift_speed = 0.5;
        let e = Excitation::new(p, 0.05, 1).unwrap_err();
        assert!(e.to_string().contains("drift_speed"), "{e}");
        let mut p = params();
        p.margin = 2.5;
        assert!(p.validate().unwrap_err().to_string().contains("margin"));
        let mut p = params();
        p.floor.x_max = -4.0;
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("floor.x_max")
        );
    }
}
