//! The one place where the hardware's units meet SI (C5): ERPM ↔ wheel speed, servo position ↔
//! steering angle, degrees ↔ radians, millimetres ↔ metres.
//!
//! Wheel speed ω \[rad/s\] is the controller's (shared by both axles of the 4WD car), steering δ
//! \[rad\] is positive to the left; both come from and go to the VESC through [`CarConfig`].

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive, unit_interval};
use crate::vesc::ImuData;

/// Millimetres per metre.
pub const MM_PER_M: f64 = 1000.0;

/// Converts millimetres to metres.
#[must_use]
pub fn mm_to_m(length_mm: f64) -> f64 {
    length_mm / MM_PER_M
}

/// Converts degrees (or deg/s) to radians (or rad/s).
#[must_use]
pub fn deg_to_rad(angle_deg: f64) -> f64 {
    angle_deg.to_radians()
}

/// The car config's drive-train and steering section: how the controller's wheel speed and
/// steering angle map to the VESC's ERPM and servo position.
///
/// ```text
/// ERPM  = ± ω · 60/(2π) · gear_ratio · pole_pairs          (− if invert_motor)
/// servo = clamp(steering_gain · δ + steering_offset, servo_min, servo_max)
/// ```
/// The defaults are a 1/10 car with a 4-pole (2 pole pairs) motor, a 12.08:1 reduction and
/// 0.05 m wheels (F1TENTH's 4614 ERPM per m/s), and F1TENTH's servo calibration
/// (`f1tenth_stack/config/vesc.yaml`). Calibrate both on the car.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CarConfig {
    /// Motor pole pairs (half the magnet poles) \[count\], an integer ≥ 1. Default 2.
    pub pole_pairs: u32,
    /// Motor revolutions per wheel revolution \[1\], > 0. Default 12.08.
    pub gear_ratio: f64,
    /// The motor turns backwards for a positive command (the VESC's own direction setting
    /// left as is). Default false.
    pub invert_motor: bool,
    /// Largest |ERPM| ever commanded \[ERPM\], > 0 and ≤ 2³¹ − 1. Default 23 250 (F1TENTH's
    /// speed limit, ≈ 5 m/s).
    pub max_erpm: f64,
    /// Servo position per steering angle \[1/rad\], non-zero (negative when a left turn needs a
    /// lower servo position). Default −1.2135.
    pub steering_gain: f64,
    /// Servo position at zero steering \[1\], within `[servo_min, servo_max]`. Default 0.5304.
    pub steering_offset: f64,
    /// Lowest servo position ever commanded \[1\], in `[0, 1)`. Default 0.15.
    pub servo_min: f64,
    /// Highest servo position ever commanded \[1\], in `(servo_min, 1]`. Default 0.85.
    pub servo_max: f64,
    /// The VESC's IMU z axis points down (board mounted upside down): the yaw rate is its
    /// negated z rate. Default false.
    pub invert_imu_yaw_rate: bool,
}

impl Default for CarConfig {
    fn default() -> Self {
        Self {
            pole_pairs: 2,
            gear_ratio: 12.08,
            invert_motor: false,
            max_erpm: 23_250.0,
            steering_gain: -1.2135,
            steering_offset: 0.5304,
            servo_min: 0.15,
            servo_max: 0.85,
            invert_imu_yaw_rate: false,
        }
    }
}

impl CarConfig {
    /// Checks every field's range.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        if self.pole_pairs == 0 {
            return Err(Error::InvalidParameter {
                name: "pole_pairs",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        positive("gear_ratio", self.gear_ratio)?;
        positive("max_erpm", self.max_erpm)?;
        if self.max_erpm > f64::from(i32::MAX) {
            return Err(Error::InvalidParameter {
                name: "max_erpm",
                value: self.max_erpm,
                reason: "must fit the wire's i32",
            });
        }
        if !self.steering_gain.is_finite() || self.steering_gain == 0.0 {
            return Err(Error::InvalidParameter {
                name: "steering_gain",
                value: self.steering_gain,
                reason: "must be finite and non-zero",
            });
        }
        unit_interval("servo_min", self.servo_min)?;
        unit_interval("servo_max", self.servo_max)?;
        if self.servo_max <= self.servo_min {
            return Err(Error::InvalidParameter {
                name: "servo_max",
                value: self.servo_max,
                reason: "must be > servo_min",
            });
        }
        if !(self.servo_min..=self.servo_max).contains(&self.steering_offset) {
            return Err(Error::InvalidParameter {
                name: "steering_offset",
                value: self.steering_offset,
                reason: "must be within [servo_min, servo_max]",
            });
        }
        Ok(())
    }

    /// ERPM per wheel speed [ERPM per rad/s], signed by `invert_motor`.
    #[must_use]
    pub fn erpm_per_wheel_speed(&self) -> f64 {
        let sign = if self.invert_motor { -1.0 } else { 1.0 };
        sign * 60.0 / (2.0 * PI) * self.gear_ratio * f64::from(self.pole_pairs)
    }

    /// The electrical speed for wheel speed `wheel_speed` \[rad/s\], unclamped \[ERPM\].
    #[must_use]
    pub fn wheel_speed_to_erpm(&self, wheel_speed: f64) -> f64 {
        wheel_speed * self.erpm_per_wheel_speed()
    }

    /// The wheel speed \[rad/s\] of a measured electrical speed `speed_erpm` \[ERPM\].
    #[must_use]
    pub fn erpm_to_wheel_speed(&self, speed_erpm: f64) -> f64 {
        speed_erpm / self.erpm_per_wheel_speed()
    }

    /// The SET_RPM argument for wheel speed `wheel_speed` \[rad/s\]: rounded, clamped to
    /// ±`max_erpm` \[ERPM\]. A non-finite speed gives 0 (a duty-0 brake on the VESC).
    #[must_use]
    pub fn erpm_command(&self, wheel_speed: f64) -> i32 {
        let erpm = self.wheel_speed_to_erpm(wheel_speed);
        if erpm.is_nan() {
            return 0;
        }
        let clamped = erpm.round().clamp(-self.max_erpm, self.max_erpm);
        // |clamped| ≤ max_erpm ≤ i32::MAX (validated), so the cast is exact.
        #[expect(clippy::cast_possible_truncation, reason = "clamped to the i32 range")]
        let erpm = clamped as i32;
        erpm
    }

    /// The servo position for steering angle `steering` \[rad\], clamped to
    /// `[servo_min, servo_max]` \[1\]. A non-finite angle gives the centre (`steering_offset`).
    #[must_use]
    pub fn steering_to_servo(&self, steering: f64) -> f64 {
        let servo = self.steering_gain * steering + self.steering_offset;
        if servo.is_nan() {
            self.steering_offset
        } else {
            servo.clamp(self.servo_min, self.servo_max)
        }
    }

    /// The steering angle \[rad\] of servo position `servo` \[1\].
    #[must_use]
    pub fn servo_to_steering(&self, servo: f64) -> f64 {
        (servo - self.steering_offset) / self.steering_gain
    }

    /// The steering angles reachable within the servo limits, `(min, max)` \[rad\].
    #[must_use]
    pub fn steering_range(&self) -> (f64, f64) {
        let a = self.servo_to_steering(self.servo_min);
        let b = self.servo_to_steering(self.servo_max);
        (a.min(b), a.max(b))
    }

    /// The car's yaw rate \[rad/s\] from a VESC IMU reply, if it carries the z rate.
    #[must_use]
    pub fn yaw_rate(&self, imu: &ImuData) -> Option<f64> {
        let sign = if self.invert_imu_yaw_rate { -1.0 } else { 1.0 };
        imu.yaw_rate().map(|r| sign * r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_match_f1tenth() {
        let c = CarConfig::default();
        c.validate().unwrap();
        // 1 m/s on 0.05 m wheels is 20 rad/s: F1TENTH's 4614 ERPM within 0.1 %.
        let erpm = c.wheel_speed_to_erpm(20.0);
        assert!((erpm / 4614.0 - 1.0).abs() < 1e-3, "{erpm}");
        let (lo, hi) = c.steering_range();
        assert!(
            (hi - 0.3134).abs() < 1e-3 && (lo + 0.2634).abs() < 1e-3,
            "{lo} {hi}"
        );
    }

    #[test]
    fn validation_names_the_field() {
        let bad = |f: fn(&mut CarConfig)| {
            let mut c = CarConfig::default();
            f(&mut c);
            match c.validate() {
                Err(Error::InvalidParameter { name, .. }) => name,
                other => panic!("{other:?}"),
            }
        };
        assert_eq!(bad(|c| c.pole_pairs = 0), "pole_pairs");
        assert_eq!(bad(|c| c.gear_ratio = f64::NAN), "gear_ratio");
        assert_eq!(bad(|c| c.max_erpm = 1e10), "max_erpm");
        assert_eq!(bad(|c| c.steering_gain = 0.0), "steering_gain");
        assert_eq!(bad(|c| c.servo_min = -0.1), "servo_min");
        assert_eq!(bad(|c| c.servo_max = 0.1), "servo_max");
        assert_eq!(bad(|c| c.steering_offset = 0.9), "steering_offset");
    }

    #[test]
    fn commands_are_clamped_and_safe() {
        let c = CarConfig::default();
        assert_eq!(c.erpm_command(1e9), 23_250);
        assert_eq!(c.erpm_command(-1e9), -23_250);
        assert_eq!(c.erpm_command(f64::NAN), 0);
        assert!((c.steering_to_servo(1.0) - 0.15).abs() < 1e-15);
        assert!((c.steering_to_servo(-1.0) - 0.85).abs() < 1e-15);
        assert!((c.steering_to_servo(f64::NAN) - 0.5304).abs() < 1e-15);
        let inverted = CarConfig {
            invert_motor: true,
            ..c
        };
        assert_eq!(inverted.erpm_command(10.0), -c.erpm_command(10.0));
    }

    #[test]
    fn toml_section_round_trip_and_unknown_keys() {
        let c: CarConfig = toml::from_str("pole_pairs = 4\ngear_ratio = 10.5\n").unwrap();
        assert_eq!(c.pole_pairs, 4);
        assert!((c.servo_max - 0.85).abs() < 1e-15);
        let back: CarConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        assert!(toml::from_str::<CarConfig>("gear = 3.0\n").is_err());
    }
}
