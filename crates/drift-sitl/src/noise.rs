//! Whether the car's Kalman filter is told the simulated sensors' noise, as the simulator
//! tells its own (a scenario's `[sensors]` set its filter's variances). A filter told other
//! variances estimates another state than the simulator's does: with the filter's defaults
//! (yaw 1 mrad, gyro 0.04 rad/s) on the default sensors (0.2° and 0.01 rad/s) the car's
//! estimated yaw rate lags by about 70 ms, and the B of a tire identified from its log is off
//! by 14-35 % (the onboard end-to-end test and README, "A car's log").

use drift_hw::onboard::config::OnboardConfig;
use drift_io::scenario::{Scenario, Sensors};

/// Relative difference of two variances below which they agree [-] (a TOML file's printed
/// digits).
const TOLERANCE: f64 = 1e-6;

/// One line for each variance that the car config's filter (`config`) is told unlike the
/// simulator's filter on `scenario`'s sensors, naming the key and both standard deviations;
/// none with ideal sensors.
#[must_use]
pub fn filter_mismatches(scenario: &Scenario, config: &OnboardConfig) -> Vec<String> {
    if matches!(scenario.sensors(), Sensors::Ideal) {
        return Vec::new();
    }
    let (sim, car) = (
        &scenario.controller().kalman,
        &config.controller().estimator().kalman,
    );
    [
        (
            "pose_position_variance",
            "m",
            sim.pose_position_variance,
            car.pose_position_variance,
        ),
        (
            "pose_yaw_variance",
            "rad",
            sim.pose_yaw_variance,
            car.pose_yaw_variance,
        ),
        (
            "yaw_rate_variance",
            "rad/s",
            sim.yaw_rate_variance,
            car.yaw_rate_variance,
        ),
    ]
    .into_iter()
    .filter(|(_, _, sim, car)| (sim - car).abs() > TOLERANCE * sim)
    .map(|(key, unit, sim, car)| {
        format!(
            "the car's filter is told `controller.overrides.kalman.{key}` = {car:e} \
             (σ {:.4} {unit}), the simulated sensors' is {sim:e} (σ {:.4} {unit}): its \
             estimate is not the simulator's",
            car.sqrt(),
            sim.sqrt()
        )
    })
    .collect()
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use super::*;

    fn repo(path: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(path)
    }

    /// The excitation's car config tells its filter the scenario's sensors; without its
    /// `[controller.overrides.kalman]` table the yaw's and the gyro's variances differ.
    #[test]
    fn the_excitation_car_is_told_its_sensors_noise() {
        let scenario = drift_io::scenario::load(&repo("scenarios/rc10_excite.toml")).unwrap();
        let path = repo("config/sitl_excite.toml");
        let config = OnboardConfig::load(&path).unwrap();
        assert_eq!(filter_mismatches(&scenario, &config), Vec::<String>::new());

        let text = std::fs::read_to_string(&path).unwrap();
        let (head, rest) = text.split_once("[controller.overrides.kalman]").unwrap();
        let (_, tail) = rest.split_once("\n\n").unwrap();
        let defaults = OnboardConfig::from_toml_str(&format!("{head}{tail}"), &path).unwrap();
        let lines = filter_mismatches(&scenario, &defaults);
        // The position's default is the mocap's 1 mm; the yaw's and the gyro's are not.
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines[0].contains("pose_yaw_variance") && lines[0].contains("σ 0.0035 rad"));
        assert!(lines[1].contains("yaw_rate_variance") && lines[1].contains("σ 0.0100 rad/s"));
    }
}
