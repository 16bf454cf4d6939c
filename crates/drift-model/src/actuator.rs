//! The actuators between a command and the model's input: the steering servo and the
//! wheel-speed loop, each a dead time, then a first-order lag whose rate is limited, within a
//! range.
//!
//! # Dynamics
//!
//! For one input u (δ \[rad\] or ω \[rad/s\]) commanded as c(t), the applied value y(t) obeys
//!
//! ```text
//! u(t) = clamp(c(t − T_d), min, max)             dead time T_d [s], range [min, max]
//! ẏ(t) = clamp((u(t) − y(t)) / τ, −R, R)         lag τ [s] (0: none), rate limit R [unit/s]
//! ```
//!
//! so a large error moves y at the rate limit until it is within R·τ of u, then decays as
//! e^{−t/τ}. With τ = 0 the actuator is a pure rate limiter.
//!
//! # Discretisation: exact over each physics step
//!
//! The command is sampled once per physics step h and held over it (the runner holds the
//! controller's command over whole physics steps). Over each step the solution above is
//! evaluated in closed form, not integrated numerically: a ramp at ±R for as long as the error
//! exceeds R·τ, then the exponential. [`Actuators::step`] returns the *mean* of y over the
//! step, (1/h)∫y dt, which is what the vehicle model then holds over its RK4 step, so that the
//! input's integral over every step is exact.
//!
//! The dead time is exact for any T_d ≥ 0, whole multiple of h or not. A ring buffer holds the
//! commands of the last n + 2 steps, where T_d = (n + f)·h with n whole and f ∈ [0, 1). Over a
//! step, the delayed command c(t − T_d) is the command of n + 1 steps ago for the first f·h
//! and that of n steps ago for the rest; the step is solved in those two pieces. (T_d/h within
//! 10⁻⁹ of a whole number counts as whole, so that 0.03/0.01 is 3 steps, not 2 and a
//! fraction of almost 1.)
//!
//! At the start the actuator rests at its initial value, and the commands before t = 0 are
//! taken to be that value (the buffer is filled with it).
//!
//! [`Actuators::step`] does not allocate: the buffer is allocated once, in
//! [`Actuators::new`]. The arithmetic is a fixed sequence of IEEE operations, so the same
//! commands give the same bits.
//!
//! ```
//! use drift_model::{Actuation, ActuatorModel, ActuatorParams, Actuators};
//!
//! // The rc10 servo: 30 ms dead time, then a lag of 50 ms limited to 3.2 rad/s.
//! let model = ActuatorModel::Realistic(ActuatorParams::rc10());
//! let mut actuators = Actuators::new(&model, 0.01, Actuation::default())?;
//! let command = Actuation { steering: 0.3, wheel_speed: 0.0 };
//! let applied: Vec<f64> = (0..50).map(|_| actuators.step(&command).steering).collect();
//! assert_eq!(applied[..3], [0.0; 3]);              // the dead time: 3 steps of 10 ms
//! assert!((applied[3] - 0.016).abs() < 1e-12);      // then the rate limit: 3.2 rad/s · 5 ms
//! assert!((applied[49] - 0.3).abs() < 1e-3);        // and the lag settles
//! # Ok::<(), drift_model::Error>(())
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive};
use crate::state::Actuation;

/// The longest dead time an actuator accepts \[s\] (its buffer holds one command per physics
/// step).
pub const MAX_DEAD_TIME: f64 = 10.0;

/// Whole steps: T_d/h within this relative distance of a whole number counts as whole \[-\].
const WHOLE_TOLERANCE: f64 = 1e-9;

/// The steering servo: front steering angle δ \[rad\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringParams {
    /// Dead time from command to the servo's response T_d \[s\], in [0, 10].
    pub dead_time: f64,
    /// Time constant of the servo's first-order lag τ \[s\], ≥ 0 (0: no lag).
    pub time_constant: f64,
    /// Largest steering rate at the road wheels R [rad/s], > 0.
    pub rate_limit: f64,
    /// Steering range: the applied δ stays within ±`range` \[rad\], > 0.
    pub range: f64,
}

/// The wheel-speed loop (the VESC's speed PID, or a car's wheel-speed controller): wheel
/// speed ω [rad/s]. It has no range of its own: the controller's wheel-speed limits bound the
/// command, and the sources give no top speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelSpeedParams {
    /// Dead time from command to the loop's response T_d \[s\], in [0, 10].
    pub dead_time: f64,
    /// Time constant of the closed speed loop, first order τ \[s\], ≥ 0 (0: no lag).
    pub time_constant: f64,
    /// Largest wheel acceleration |ω̇| [rad/s²], > 0.
    pub acceleration_limit: f64,
}

/// Both actuators of a car.
///
/// The presets are the "Suggested defaults" of `docs/actuators.md` (a sourced survey kept
/// beside the project); each value's source is on the preset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorParams {
    /// The steering servo.
    pub steering: SteeringParams,
    /// The wheel-speed loop.
    pub wheel_speed: WheelSpeedParams,
}

impl ActuatorParams {
    /// The 1/10 car ([`VehicleParams::rc10`](crate::VehicleParams::rc10)): a VESC's servo
    /// output and its speed PID on a brushless motor.
    ///
    /// - Steering dead time 0.03 s (0.02–0.08): the VESC's servo output updates at its next
    ///   20 ms frame (`SERVO_OUT_RATE_HZ 50` in vedderb/bldc `conf_general.h`), plus a
    ///   command smoother and USB; a RoboRacer Autoware README measured 0.08 s.
    /// - Steering lag τ 0.05 s (0.04–0.12): a1k0n/cycloid's measured 4 Hz servo bandwidth
    ///   (τ ≈ 0.04 s); the RoboRacer README's 0.12 s.
    /// - Steering rate 3.2 rad/s at the wheels: F1TENTH's `throttle_interpolator`
    ///   `max_servo_speed` and f1tenth_gym's `sv_max`; a Traxxas 2075 (0.17 s/60°, 6.2 rad/s
    ///   at the horn) through a ~0.47 linkage gives ~2.9 rad/s.
    /// - Steering range ±0.42 rad: f1tenth_gym's `s_max` 0.4189 rad.
    /// - Wheel-speed dead time 0.02 s: the driver sends commands on arrival (f1tenth/vesc
    ///   `vesc_driver.cpp`), the speed PID runs at 1 kHz, a few ms of USB.
    /// - Wheel-speed lag τ 0.05 s (0.03–0.1): an estimate (unmeasured); the PID's tuning
    ///   dominates, the motor spins up almost at once.
    /// - Wheel acceleration 100 rad/s²: the firmware's default set-point ramp
    ///   (`s_pid_ramp_erpms_s` 25000 ERPM/s in `mcconf_default.h`) ÷ 230.7 ERPM per wheel
    ///   rad/s (F1TENTH's `speed_to_erpm_gain` 4614 per m/s, r 0.05 m) = 108 rad/s².
    #[must_use]
    pub fn rc10() -> Self {
        Self {
            steering: SteeringParams {
                dead_time: 0.03,
                time_constant: 0.05,
                rate_limit: 3.2,
                range: 0.42,
            },
            wheel_speed: WheelSpeedParams {
                dead_time: 0.02,
                time_constant: 0.05,
                acceleration_limit: 100.0,
            },
        }
    }

    /// The 1/5-scale car ([`VehicleParams::rc5`](crate::VehicleParams::rc5)): no sourced
    /// figures exist for this class in `docs/actuators.md`, so these are the 1/10 car's
    /// ([`ActuatorParams::rc10`]) with a range of ±0.45 rad (large-scale servos turn the same
    /// angles at similar rates, with more torque): estimates, to be measured. The wheel
    /// acceleration is the same VESC set-point ramp (25000 ERPM/s) through a typical 1/5
    /// drive, a 4-pole motor geared about 13:1 (2 × 13 × 60/2π ≈ 248 ERPM per wheel rad/s):
    /// 100 rad/s². (A power-over drift entry needs the wheels to out-accelerate the car,
    /// r α > μ g × the rear axle's share, 0.085 α > 0.8 · 9.81 · 0.55: α > 51 rad/s².)
    #[must_use]
    pub fn rc5() -> Self {
        let rc10 = Self::rc10();
        Self {
            steering: SteeringParams {
                range: 0.45,
                ..rc10.steering
            },
            wheel_speed: rc10.wheel_speed,
        }
    }

    /// The full-size rear-drive car ([`VehicleParams::fullsize`](crate::VehicleParams::fullsize))
    /// with electric power steering and an electric drive.
    ///
    /// - Steering dead time 0.12 s (0.05–0.25): openpilot's Toyota torque-EPS dead time
    ///   (commaai/opendbc `toyota/interface.py`); Autoware's `input_delay` 0.24 s and Tesla's
    ///   0.25 s are the pessimistic bound.
    /// - Steering lag τ 0.1 s (0.04–0.27): between a steering robot's 4–6 Hz bandwidth and
    ///   Autoware's conservative `vehicle_model_steer_tau` 0.27 s.
    /// - Steering rate 1.0 rad/s at the road wheels (production EPS: 0.45): ~900°/s at the
    ///   steering wheel at 15:1, near Dataspeed's 1000°/s command cap.
    /// - Steering range ±0.55 rad (drift-modified cars ±0.9): Apollo's MKZ, 8.2 rad at the
    ///   steering wheel over a ratio of 16, is 0.51 rad; drift cars add lock.
    /// - Wheel-speed dead time 0.05 s (an electric drive; a combustion engine ~0.1 s):
    ///   openpilot's Toyota hybrid `longitudinalActuatorDelay` 0.05 s.
    /// - Wheel-speed lag τ 0.15 s (0.1–0.3): a first-order wheel-speed loop as in Goh, Goel and
    ///   Gerdes (ASME JDSMC 2020); the value is an estimate.
    /// - Wheel acceleration 80 rad/s² (40–250): drive torque minus the tyre's reaction over an
    ///   estimated reflected inertia of ~22 kg·m² (an estimate).
    #[must_use]
    pub fn fullsize() -> Self {
        Self {
            steering: SteeringParams {
                dead_time: 0.12,
                time_constant: 0.1,
                rate_limit: 1.0,
                range: 0.55,
            },
            wheel_speed: WheelSpeedParams {
                dead_time: 0.05,
                time_constant: 0.15,
                acceleration_limit: 80.0,
            },
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field as `steering.<key>` or
    /// `wheel_speed.<key>`.
    pub fn validate(&self) -> Result<()> {
        let s = &self.steering;
        let w = &self.wheel_speed;
        dead_time("steering.dead_time", s.dead_time)?;
        time_constant("steering.time_constant", s.time_constant)?;
        positive("steering.rate_limit", s.rate_limit)?;
        positive("steering.range", s.range)?;
        dead_time("wheel_speed.dead_time", w.dead_time)?;
        time_constant("wheel_speed.time_constant", w.time_constant)?;
        positive("wheel_speed.acceleration_limit", w.acceleration_limit)?;
        Ok(())
    }
}

fn dead_time(name: &'static str, value: f64) -> Result<()> {
    if (0.0..=MAX_DEAD_TIME).contains(&value) {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be in [0, 10] s",
        })
    }
}

fn time_constant(name: &'static str, value: f64) -> Result<()> {
    crate::error::non_negative(name, value).map(|_| ())
}

/// Which actuators stand between the command and the model.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ActuatorModel {
    /// The command is applied at once, as it is.
    #[default]
    Ideal,
    /// Dead time, rate-limited lag and range ([`ActuatorParams`]).
    Realistic(ActuatorParams),
}

/// The actuators' state: what turns each physics step's command into the applied input.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuators {
    /// `None` for [`ActuatorModel::Ideal`].
    channels: Option<[Channel; 2]>,
}

impl Actuators {
    /// The actuators of `model` for physics steps of `dt` \[s\], resting at `initial` (and
    /// taking every command before t = 0 to be `initial`; its steering is clamped to the range).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`]: `dt` not finite and > 0, an invalid parameter
    /// ([`ActuatorParams::validate`]), or a non-finite initial value (`initial.steering`,
    /// `initial.wheel_speed`).
    pub fn new(model: &ActuatorModel, dt: f64, initial: Actuation) -> Result<Self> {
        positive("dt", dt)?;
        let ActuatorModel::Realistic(p) = model else {
            return Ok(Self { channels: None });
        };
        p.validate()?;
        for (name, value) in [
            ("initial.steering", initial.steering),
            ("initial.wheel_speed", initial.wheel_speed),
        ] {
            if !value.is_finite() {
                return Err(Error::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite",
                });
            }
        }
        let s = &p.steering;
        let w = &p.wheel_speed;
        let steering = Channel::new(
            dt,
            s.dead_time,
            s.time_constant,
            s.rate_limit,
            (-s.range, s.range),
            initial.steering,
        );
        let wheel_speed = Channel::new(
            dt,
            w.dead_time,
            w.time_constant,
            w.acceleration_limit,
            (f64::NEG_INFINITY, f64::INFINITY),
            initial.wheel_speed,
        );
        Ok(Self {
            channels: Some([steering, wheel_speed]),
        })
    }

    /// Becomes a copy of `other` without allocating, when both were built from the same model
    /// and step (as a prediction's scratch copy of the actuators it predicts); otherwise a clone.
    pub fn copy_from(&mut self, other: &Self) {
        match (&mut self.channels, &other.channels) {
            (Some(mine), Some(theirs))
                if mine
                    .iter()
                    .zip(theirs.iter())
                    .all(|(a, b)| a.history.len() == b.history.len()) =>
            {
                for (a, b) in mine.iter_mut().zip(theirs.iter()) {
                    a.history.copy_from_slice(&b.history);
                    a.head = b.head;
                    a.whole = b.whole;
                    a.first = b.first;
                    a.dt = b.dt;
                    a.time_constant = b.time_constant;
                    a.rate_limit = b.rate_limit;
                    a.range = b.range;
                    a.value = b.value;
                }
            }
            _ => *self = other.clone(),
        }
    }

    /// Advances one physics step under `command` (held over the step) and returns the mean
    /// applied input over it: the command itself for [`ActuatorModel::Ideal`].
    #[inline]
    pub fn step(&mut self, command: &Actuation) -> Actuation {
        match &mut self.channels {
            None => *command,
            Some([steering, wheel_speed]) => Actuation {
                steering: steering.step(command.steering),
                wheel_speed: wheel_speed.step(command.wheel_speed),
            },
        }
    }
}

/// One input's dead time, rate-limited lag and range (units of the input u).
#[derive(Debug, Clone, PartialEq)]
struct Channel {
    /// Commands of the last `history.len()` = n + 2 steps, a ring; the newest at `head`.
    history: Box<[f64]>,
    head: usize,
    /// Whole steps n of the dead time.
    whole: usize,
    /// The part of a step f·h beyond the whole steps \[s\], in [0, h).
    first: f64,
    /// The physics step h \[s\].
    dt: f64,
    /// τ \[s\].
    time_constant: f64,
    /// R [unit/s].
    rate_limit: f64,
    /// The range [min, max] (unit).
    range: (f64, f64),
    /// y at the start of the next step (unit).
    value: f64,
}

impl Channel {
    /// Parameters validated by the caller.
    fn new(
        dt: f64,
        dead_time: f64,
        time_constant: f64,
        rate_limit: f64,
        range: (f64, f64),
        initial: f64,
    ) -> Self {
        let steps = dead_time / dt;
        let nearest = steps.round();
        let (whole, fraction) = if (steps - nearest).abs() <= WHOLE_TOLERANCE * steps.max(1.0) {
            (nearest, 0.0)
        } else {
            (steps.floor(), steps - steps.floor())
        };
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a whole number in [0, MAX_DEAD_TIME / dt]"
        )]
        let whole = whole as usize;
        let value = initial.clamp(range.0, range.1);
        Self {
            history: vec![value; whole + 2].into_boxed_slice(),
            head: 0,
            whole,
            first: fraction * dt,
            dt,
            time_constant,
            rate_limit,
            range,
            value,
        }
    }

    /// Takes the command of this step and returns the mean of y over the step.
    fn step(&mut self, command: f64) -> f64 {
        let len = self.history.len();
        self.head = (self.head + 1) % len;
        if let Some(slot) = self.history.get_mut(self.head) {
            *slot = command.clamp(self.range.0, self.range.1);
        }
        let ago = |steps: usize| (self.head + len - steps) % len;
        let older = self.history.get(ago(self.whole + 1)).copied();
        let newer = self.history.get(ago(self.whole)).copied();
        let (older, newer) = (older.unwrap_or(self.value), newer.unwrap_or(self.value));
        let mut integral = 0.0;
        if self.first > 0.0 {
            integral += self.advance(older, self.first);
        }
        integral += self.advance(newer, self.dt - self.first);
        integral / self.dt
    }

    /// Advances y by `h` \[s\] towards `u`, exactly; returns ∫y dt over the interval.
    fn advance(&mut self, u: f64, h: f64) -> f64 {
        let y = self.value;
        let error = u - y;
        // Errors beyond R·τ move y at the rate limit; the lag's own rate is below R inside.
        let band = self.rate_limit * self.time_constant;
        if error.abs() <= band {
            return self.lag(u, h);
        }
        let direction = error.signum();
        let ramp = (error.abs() - band) / self.rate_limit;
        if ramp >= h {
            self.value = y + direction * self.rate_limit * h;
            return h * y + 0.5 * direction * self.rate_limit * h * h;
        }
        let ramped = ramp * y + 0.5 * direction * self.rate_limit * ramp * ramp;
        self.value = u - direction * band;
        ramped + self.lag(u, h - ramp)
    }

    /// The lag alone over `h` \[s\]: y → u + (y − u)·e^{−h/τ}; returns ∫y dt.
    fn lag(&mut self, u: f64, h: f64) -> f64 {
        let error = u - self.value;
        // 1 − e^{−h/τ}; 1 for τ = 0 (−h/0 is −∞).
        let gain = -(-h / self.time_constant).exp_m1();
        self.value += error * gain;
        h * u - self.time_constant * error * gain
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 0.01;

    /// A realistic model with the same channel on steering (range ±10) and wheel speed.
    fn model(dead_time: f64, time_constant: f64, rate_limit: f64) -> ActuatorModel {
        ActuatorModel::Realistic(ActuatorParams {
            steering: SteeringParams {
                dead_time,
                time_constant,
                rate_limit,
                range: 10.0,
            },
            wheel_speed: WheelSpeedParams {
                dead_time,
                time_constant,
                acceleration_limit: rate_limit,
            },
        })
    }

    /// The mean applied steering over each of `steps` steps under a unit step command.
    fn step_response(model: &ActuatorModel, steps: usize) -> Vec<f64> {
        let mut a = Actuators::new(model, H, Actuation::default()).unwrap();
        let command = Actuation {
            steering: 1.0,
            wheel_speed: 1.0,
        };
        (0..steps)
            .map(|_| {
                let applied = a.step(&command);
                assert_eq!(applied.steering.to_bits(), applied.wheel_speed.to_bits());
                applied.steering
            })
            .collect()
    }

    /// The mean over step k of a response whose integral from 0 is `integral`.
    fn mean(k: usize, integral: impl Fn(f64) -> f64) -> f64 {
        let (t0, t1) = (k as f64 * H, (k + 1) as f64 * H);
        (integral(t1) - integral(t0)) / H
    }

    #[test]
    fn ideal_applies_the_command_as_it_is() {
        let mut a = Actuators::new(&ActuatorModel::Ideal, H, Actuation::default()).unwrap();
        let command = Actuation {
            steering: 0.123_456_789,
            wheel_speed: -3.0e-300,
        };
        assert_eq!(a.step(&command), command);
    }

    #[test]
    fn the_lag_follows_its_step_response() {
        // y(t) = 1 − e^{−t/τ}: the mean over step k is 1 − (τ/h)(e^{−kh/τ} − e^{−(k+1)h/τ}).
        let tau = 0.05;
        let got = step_response(&model(0.0, tau, 1e6), 60);
        for (k, g) in got.iter().enumerate() {
            let (t0, t1) = (k as f64 * H, (k + 1) as f64 * H);
            let want = 1.0 - tau / H * ((-t0 / tau).exp() - (-t1 / tau).exp());
            assert!((g - want).abs() < 1e-12, "step {k}: {g} vs {want}");
        }
    }

    #[test]
    fn a_rate_limit_ramps_then_the_lag_takes_over() {
        // y = R t until the error 1 − y is R τ, at t1 = (1 − R τ)/R; then the lag,
        // y = 1 − R τ e^{−(t − t1)/τ}. ∫y from 0: R t²/2, then
        // R t1²/2 + (t − t1) − R τ² (1 − e^{−(t − t1)/τ}). t1 = 0.45 s falls on a step
        // boundary, 0.4045 s (R 2.2) inside a step, and τ = 0 is a pure rate limiter.
        for (rate, tau) in [(2.0, 0.05), (2.2, 0.05), (3.0, 0.0)] {
            let band = rate * tau;
            let t1 = (1.0 - band) / rate;
            let integral = |t: f64| {
                if t <= t1 {
                    0.5 * rate * t * t
                } else {
                    let lag = if tau > 0.0 {
                        band * tau * -(-(t - t1) / tau).exp_m1()
                    } else {
                        0.0
                    };
                    0.5 * rate * t1 * t1 + (t - t1) - lag
                }
            };
            let got = step_response(&model(0.0, tau, rate), 100);
            for (k, g) in got.iter().enumerate() {
                let want = mean(k, integral);
                assert!(
                    (g - want).abs() < 1e-12,
                    "R {rate} τ {tau} step {k}: {g} vs {want}"
                );
            }
        }
    }

    #[test]
    fn a_dead_time_of_whole_steps_is_exact() {
        // 0.03 / 0.01 is 2.9999999999999996 in floating point: still three steps.
        let got = step_response(&model(0.03, 0.0, 1e12), 6);
        assert_eq!(got[..3], [0.0; 3]);
        for g in &got[3..] {
            assert!((g - 1.0).abs() < 1e-9, "{got:?}");
        }
        let got = step_response(&model(0.0, 0.0, 1e12), 1);
        assert!((got[0] - 1.0).abs() < 1e-9, "{got:?}");
    }

    #[test]
    fn a_dead_time_between_steps_is_exact() {
        // T_d = 2.5 steps: the command arrives halfway through step 2.
        let got = step_response(&model(0.025, 0.0, 1e12), 4);
        assert_eq!(got[..2], [0.0, 0.0]);
        assert!((got[2] - 0.5).abs() < 1e-9, "{got:?}");
        assert!((got[3] - 1.0).abs() < 1e-15, "{got:?}");
        // With a lag: y = 1 − e^{−(t − T_d)/τ} from T_d on, whose integral from 0 is
        // (t − T_d) − τ (1 − e^{−(t − T_d)/τ}).
        let (dead, tau) = (0.0237, 0.04);
        let integral = |t: f64| {
            let s = (t - dead).max(0.0);
            s - tau * -(-s / tau).exp_m1()
        };
        let got = step_response(&model(dead, tau, 1e9), 40);
        for (k, g) in got.iter().enumerate() {
            let want = mean(k, integral);
            assert!((g - want).abs() < 1e-12, "step {k}: {g} vs {want}");
        }
    }

    #[test]
    fn the_range_clamps_the_command() {
        let mut p = ActuatorParams::rc10();
        p.steering.dead_time = 0.0;
        let mut a = Actuators::new(&ActuatorModel::Realistic(p), H, Actuation::default()).unwrap();
        let command = Actuation {
            steering: -1.0,
            wheel_speed: 50.0,
        };
        let last = (0..300).map(|_| a.step(&command)).last().unwrap();
        assert!((last.steering + 0.42).abs() < 1e-12, "{last:?}");
        assert!((last.wheel_speed - 50.0).abs() < 1e-9, "{last:?}");
    }

    #[test]
    fn the_same_commands_give_the_same_bits() {
        let run = || {
            let m = ActuatorModel::Realistic(ActuatorParams::fullsize());
            let mut a = Actuators::new(&m, H, Actuation::default()).unwrap();
            (0..500)
                .map(|k| {
                    let t = k as f64 * H;
                    let c = Actuation {
                        steering: (3.0 * t).sin(),
                        wheel_speed: 30.0 * (t * 0.7).cos(),
                    };
                    let u = a.step(&c);
                    [u.steering.to_bits(), u.wheel_speed.to_bits()]
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn the_presets_are_valid_and_bad_values_are_named() {
        ActuatorParams::rc10().validate().unwrap();
        ActuatorParams::fullsize().validate().unwrap();
        let mut p = ActuatorParams::rc10();
        p.wheel_speed.dead_time = 11.0;
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "invalid parameter `wheel_speed.dead_time` = 11: must be in [0, 10] s"
        );
        let mut p = ActuatorParams::fullsize();
        p.steering.rate_limit = f64::NAN;
        assert!(matches!(
            Actuators::new(&ActuatorModel::Realistic(p), H, Actuation::default()),
            Err(Error::InvalidParameter {
                name: "steering.rate_limit",
                ..
            })
        ));
        p.steering.rate_limit = 1.0;
        p.steering.time_constant = -0.1;
        assert!(p.validate().is_err());
        let m = ActuatorModel::Realistic(ActuatorParams::rc10());
        assert!(Actuators::new(&m, 0.0, Actuation::default()).is_err());
        let nan = Actuation {
            steering: f64::NAN,
            wheel_speed: 0.0,
        };
        assert!(Actuators::new(&m, H, nan).is_err());
    }
}
