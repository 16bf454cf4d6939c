//! Unit conversions of the car config: round trips and limits.

use drift_hw::CarConfig;
use proptest::prelude::*;

fn config() -> impl Strategy<Value = CarConfig> {
    (
        1u32..8,
        1.0f64..30.0,
        any::<bool>(),
        1000.0f64..100_000.0,
        prop_oneof![-3.0f64..-0.1, 0.1f64..3.0],
        0.0f64..0.4,
        0.6f64..=1.0,
    )
        .prop_map(
            |(pole_pairs, gear_ratio, invert_motor, max_erpm, gain, min, max)| CarConfig {
                pole_pairs,
                gear_ratio,
                invert_motor,
                max_erpm,
                steering_gain: gain,
                steering_offset: 0.5,
                servo_min: min,
                servo_max: max,
                invert_imu_yaw_rate: false,
            },
        )
}

proptest! {
    #[test]
    fn wheel_speed_round_trips_through_erpm(c in config(), omega in -500.0f64..500.0) {
        c.validate().unwrap();
        let back = c.erpm_to_wheel_speed(c.wheel_speed_to_erpm(omega));
        prop_assert!((back - omega).abs() <= 1e-12 * omega.abs().max(1.0));
        let cmd = c.erpm_command(omega);
        prop_assert!(f64::from(cmd).abs() <= c.max_erpm);
        // Within the limit the command is the rounded conversion.
        let exact = c.wheel_speed_to_erpm(omega);
        if exact.abs() < c.max_erpm - 1.0 {
            prop_assert!((f64::from(cmd) - exact).abs() <= 0.5);
        }
    }

    #[test]
    fn steering_round_trips_within_the_servo_range(c in config(), t in 0.0f64..=1.0) {
        c.validate().unwrap();
        let (lo, hi) = c.steering_range();
        let delta = lo + t * (hi - lo);
        let servo = c.steering_to_servo(delta);
        prop_assert!((c.servo_min..=c.servo_max).contains(&servo));
        prop_assert!((c.servo_to_steering(servo) - delta).abs() < 1e-12);
    }

    #[test]
    fn servo_is_always_within_limits(c in config(), delta in prop::num::f64::ANY) {
        let servo = c.steering_to_servo(delta);
        prop_assert!((c.servo_min..=c.servo_max).contains(&servo));
        prop_assert!(f64::from(c.erpm_command(delta)).abs() <= c.max_erpm);
    }

    #[test]
    fn toml_round_trip(c in config()) {
        let text = toml::to_string(&c).unwrap();
        let back: CarConfig = toml::from_str(&text).unwrap();
        prop_assert_eq!(back, c);
    }
}
