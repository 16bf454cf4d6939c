//! Scenario files: what to simulate, as TOML, parsed and then validated into a [`Scenario`].
//!
//! The schema, with units, is documented in `scenarios/README.md`. Loading is two steps: the
//! text is parsed into [`ScenarioFile`] (unknown keys are errors), then [`ScenarioFile::validate`]
//! resolves presets, merges controller overrides and checks every value, so that an invalid
//! scenario never reaches the runner. Every error names the file and, where it can be found,
//! the line of the offending key.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use drift_control::excite::ExciteParams;
use drift_control::reference::Reference;
use drift_control::{ControllerConfig, DriftController};
use drift_model::{
    ActuatorModel, ActuatorParams, SteeringParams, TireModel, TireParams, Vehicle, VehicleParams,
    VehicleState, WheelSpeedParams,
};
use serde::{Deserialize, Serialize};

mod keys;
mod task;
mod validated;
use keys::{Keys, line_of};
pub use task::{Task, TaskError, TaskKind};
pub use validated::{InvalidValue, Scenario};
use validated::{check_initial, positive, steps_per_control};

/// A tire–ground pairing: a named preset or explicit coefficients.
///
/// In TOML: `{ kind = "snow" }`, `{ kind = "ice" }`, `{ kind = "rc_floor" }`, `{ kind = "asphalt" }`,
/// `{ kind = "pacejka", b = 5.0, c = 2.0, d = 0.3 }` or `{ kind = "constant", mu = 0.12 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GroundTire {
    /// The authors' snow tire, B 5, C 2, D 0.3.
    Snow,
    /// The authors' ice tire, B 4, C 2, D 0.15.
    Ice,
    /// The rc10 car's floor tire, B 6, C 2, D 0.4.
    RcFloor,
    /// Rubber on dry asphalt (the rc5 car's), B 10, C 1.9, D 0.8.
    Asphalt,
    /// Magic-formula coefficients.
    Pacejka(TireParams),
    /// A constant friction coefficient.
    Constant {
        /// μ [-].
        mu: f64,
    },
}

impl GroundTire {
    /// The tire model.
    #[must_use]
    pub fn model(&self) -> TireModel {
        match *self {
            Self::Snow => TireParams::SNOW.into(),
            Self::Ice => TireParams::ICE.into(),
            Self::RcFloor => TireParams::RC_FLOOR.into(),
            Self::Asphalt => TireParams::ASPHALT.into(),
            Self::Pacejka(p) => p.into(),
            Self::Constant { mu } => TireModel::Constant { mu },
        }
    }
}

/// A change of the ground's tire at a given time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TireChange {
    /// When the change happens \[s\].
    pub at: f64,
    /// The tire from then on.
    pub tire: GroundTire,
}

/// An axis-aligned patch of different ground; the car's centre of gravity decides.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Smallest x \[m\].
    pub x_min: f64,
    /// Largest x \[m\].
    pub x_max: f64,
    /// Smallest y \[m\].
    pub y_min: f64,
    /// Largest y \[m\].
    pub y_max: f64,
    /// The tire inside the patch.
    pub tire: GroundTire,
}

/// The ground: a base tire, changes over time, and patches in the plane (the last matching
/// patch wins over the time-varying base).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ground {
    /// The tire at t = 0 outside every patch.
    pub tire: GroundTire,
    /// Changes of the base tire, in time order.
    #[serde(default)]
    pub changes: Vec<TireChange>,
    /// Patches of other ground.
    #[serde(default)]
    pub regions: Vec<Region>,
}

impl Ground {
    /// The tire under every car at every time, if the ground is one tire (no changes, no
    /// patches): [`tire_at`](Self::tire_at) everywhere.
    #[must_use]
    pub fn uniform(&self) -> Option<TireModel> {
        (self.changes.is_empty() && self.regions.is_empty()).then(|| self.tire.model())
    }

    /// The tire under a car at (`x`, `y`) \[m\] at time `t` \[s\].
    #[must_use]
    pub fn tire_at(&self, t: f64, x: f64, y: f64) -> TireModel {
        let base = self
            .changes
            .iter()
            .take_while(|c| c.at <= t)
            .last()
            .map_or(self.tire, |c| c.tire);
        self.regions
            .iter()
            .rev()
            .find(|r| (r.x_min..=r.x_max).contains(&x) && (r.y_min..=r.y_max).contains(&y))
            .map_or(base, |r| r.tire)
            .model()
    }
}

/// A named vehicle or explicit parameters (exactly one).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleChoice {
    /// `"fullsize"`, `"rc10"` or `"rc5"`.
    pub preset: Option<VehiclePreset>,
    /// Explicit parameters.
    pub params: Option<VehicleParams>,
}

impl VehicleChoice {
    /// The chosen parameters.
    ///
    /// # Errors
    /// A message unless exactly one of `preset` and `params` is given.
    pub fn params(&self) -> Result<VehicleParams, String> {
        match (self.preset, self.params) {
            (Some(preset), None) => Ok(preset.params()),
            (None, Some(p)) => Ok(p),
            _ => Err("`vehicle` needs exactly one of `preset` or `params`".into()),
        }
    }
}

/// The vehicle presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehiclePreset {
    /// [`VehicleParams::fullsize`].
    Fullsize,
    /// [`VehicleParams::rc10`].
    Rc10,
    /// [`VehicleParams::rc5`].
    Rc5,
}

impl VehiclePreset {
    /// The preset named `name` as a scenario writes it (`"fullsize"`, `"rc10"`, `"rc5"`).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "fullsize" => Some(Self::Fullsize),
            "rc10" => Some(Self::Rc10),
            "rc5" => Some(Self::Rc5),
            _ => None,
        }
    }

    /// The preset car's parameters.
    #[must_use]
    pub fn params(self) -> VehicleParams {
        match self {
            Self::Fullsize => VehicleParams::fullsize(),
            Self::Rc10 => VehicleParams::rc10(),
            Self::Rc5 => VehicleParams::rc5(),
        }
    }

    /// The preset car's actuators (their sourced defaults).
    #[must_use]
    pub fn actuators(self) -> ActuatorParams {
        match self {
            Self::Fullsize => ActuatorParams::fullsize(),
            Self::Rc10 => ActuatorParams::rc10(),
            Self::Rc5 => ActuatorParams::rc5(),
        }
    }
}

/// The car's steering range (min, max) \[rad\]: ± the realistic actuators'
/// `actuators.steering.range`, else ± the vehicle preset's; `None` for ideal actuators on
/// explicit `vehicle.params`.
#[must_use]
pub fn steering_range(
    actuators: &ActuatorModel,
    preset: Option<VehiclePreset>,
) -> Option<(f64, f64)> {
    let range = match actuators {
        ActuatorModel::Realistic(params) => Some(params.steering.range),
        ActuatorModel::Ideal => preset.map(|p| p.actuators().steering.range),
    };
    range.map(|r| (-r, r))
}

/// `config`, of the controller preset `preset` with `overrides` merged in, steering within the
/// car's `range` (min, max) \[rad\]: the `default` preset's rule (its own ±π/8 only where
/// the car's range is unknown), unless the overrides set `sideslip.steering_min` or
/// `sideslip.steering_max`. The `reference` and `paper` presets keep the authors' ±π/8.
/// Front ends that build a controller (the Python package too) apply it the same way.
#[must_use]
pub fn within_steering_range(
    preset: ControllerPreset,
    overrides: &toml::Table,
    mut config: ControllerConfig,
    range: Option<(f64, f64)>,
) -> ControllerConfig {
    let overridden = overrides
        .get("sideslip")
        .and_then(toml::Value::as_table)
        .is_some_and(|s| s.contains_key("steering_min") || s.contains_key("steering_max"));
    if let (ControllerPreset::Default, false, Some((min, max))) = (preset, overridden, range) {
        config.sideslip.steering_min = min;
        config.sideslip.steering_max = max;
    }
    config
}

/// The controller presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerPreset {
    /// [`ControllerConfig::default`]: our tuned controller.
    #[default]
    Default,
    /// [`ControllerConfig::reference`]: the authors' notebook configuration.
    Reference,
    /// [`ControllerConfig::paper`]: the paper's architecture.
    Paper,
}

/// A controller preset and overrides of any of its keys.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerChoice {
    /// The preset. Default `"default"`.
    #[serde(default)]
    pub preset: ControllerPreset,
    /// Keys of [`ControllerConfig`] to replace, as nested tables (merged key by key).
    #[serde(default)]
    pub overrides: toml::Table,
}

impl ControllerChoice {
    /// The preset with the overrides merged in.
    ///
    /// # Errors
    /// The full key path (`controller.overrides.curvature.pid.kp`) and a message naming it:
    /// an override that does not fit the configuration's schema, or that sets the task
    /// (`outer.radius`, `outer.direction`: they belong in `[task]`).
    pub fn config(&self) -> Result<ControllerConfig, (String, String)> {
        if let Some(key) = task_key(&self.overrides) {
            return Err((
                format!("controller.overrides.outer.{key}"),
                format!(
                    "`controller.overrides.outer.{key}` cannot apply: the {key} is the task's, \
                     not the controller's; set it in `[task]` (`task.{key}`)"
                ),
            ));
        }
        let preset = match self.preset {
            ControllerPreset::Default => ControllerConfig::default(),
            ControllerPreset::Reference => ControllerConfig::reference(),
            ControllerPreset::Paper => ControllerConfig::paper(),
        };
        if self.overrides.is_empty() {
            return Ok(preset);
        }
        let whole = |message: String| ("controller.overrides".to_owned(), message);
        let mut value = toml::Value::try_from(&preset).map_err(|e| whole(e.to_string()))?;
        merge(&mut value, &toml::Value::Table(self.overrides.clone()));
        keys::from_value(&value).map_err(|(key, message)| match key {
            Some(key) => {
                let key = format!("controller.overrides.{key}");
                let message = format!("`{key}`: {message}");
                (key, message)
            }
            None => whole(format!("in `controller.overrides`: {message}")),
        })
    }

    /// [`config`](Self::config) of the file at `path` whose contents are `text`: the error
    /// has the line of the offending override.
    ///
    /// # Errors
    /// A [`ScenarioError`] with the message of [`config`](Self::config).
    pub fn config_in(&self, text: &str, path: &Path) -> Result<ControllerConfig, ScenarioError> {
        self.config()
            .map_err(|(key, message)| ScenarioError::at_key(path, text, &key, message))
    }
}

/// The `[vehicle]`, `[task]` and `[controller]` tables that a scenario and the car's
/// configuration share, validated: the vehicle, the task as the controller's reference, and
/// the controller built on them. Private behind read accessors, since the controller is built
/// on the other two.
#[derive(Debug)]
pub struct SharedTables {
    /// The vehicle.
    vehicle: Vehicle,
    /// The task.
    reference: Reference,
    /// The controller, built (its feedforward table included) on the vehicle and the task.
    controller: DriftController,
}

impl SharedTables {
    /// The vehicle.
    #[must_use]
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The task.
    #[must_use]
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The controller, built (its feedforward table included) on the vehicle and the task.
    #[must_use]
    pub fn controller(&self) -> &DriftController {
        &self.controller
    }

    /// The controller, which holds the vehicle and the task it was built on.
    #[must_use]
    pub fn into_controller(self) -> DriftController {
        self.controller
    }

    /// Validates the shared tables of the file at `path` whose contents are `text`, with the
    /// same messages for a scenario and for the car's configuration; the default controller
    /// steers within the car's `steering_range` (min, max) \[rad\]
    /// ([`within_steering_range`]) and models the car's `actuators` (to predict over their
    /// delay) unless its overrides set `actuators` themselves.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the full key path (`vehicle.params.mass`, `task.radius`,
    /// `controller.overrides.curvature.pid.kp`), its value and line.
    pub fn validate(
        vehicle: &VehicleChoice,
        task: &Task,
        controller: &ControllerChoice,
        steering_range: Option<(f64, f64)>,
        actuators: &ActuatorModel,
        text: &str,
        path: &Path,
    ) -> Result<Self, ScenarioError> {
        let fail = |key: &str, message: String| ScenarioError::at_key(path, text, key, message);
        let at = |e: InvalidValue| ScenarioError::at_value(path, text, e);
        let params = vehicle.params().map_err(|m| fail("vehicle", m))?;
        let vehicle =
            Vehicle::new(params).map_err(|e| at(InvalidValue::model("vehicle.params", e)))?;
        let reference = task.reference().map_err(|e| match e {
            TaskError::Invalid(e) => at(InvalidValue::control("task", e)),
            TaskError::Key(key, message) => {
                ScenarioError::at_key(path, text, &format!("task.{key}"), message)
            }
        })?;
        let mut config = within_steering_range(
            controller.preset,
            &controller.overrides,
            controller.config_in(text, path)?,
            steering_range,
        );
        if !controller.overrides.contains_key("actuators") {
            config.actuators = *actuators;
        }
        let controller = DriftController::new(config, vehicle, reference.clone())
            .map_err(|e| at(InvalidValue::control("controller.overrides", e)))?;
        Ok(Self {
            vehicle,
            reference,
            controller,
        })
    }
}

/// Validates the `[excite]` table of the file at `path` whose contents are `text`, with the
/// same messages for a scenario and for the car's configuration: its own checks
/// ([`ExciteParams::validate`]), then its steering levels ±`steering` within the car's
/// `steering_range` (min, max) \[rad\] when that is known, so that the script commands only
/// what the servo reaches.
///
/// # Errors
/// A [`ScenarioError`] naming the key (`excite.margin`, `excite.steering`), its value and line.
pub fn validate_excite(
    excite: &ExciteParams,
    steering_range: Option<(f64, f64)>,
    text: &str,
    path: &Path,
) -> Result<(), ScenarioError> {
    let at = |e: InvalidValue| ScenarioError::at_value(path, text, e);
    excite
        .validate()
        .map_err(|e| at(InvalidValue::control("excite", e)))?;
    if let Some((min, max)) = steering_range
        && (-excite.steering < min || excite.steering > max)
    {
        return Err(ScenarioError::at_key(
            path,
            text,
            "excite.steering",
            format!(
                "`excite.steering` = {}: beyond the car's steering range [{min:.3}, {max:.3}] rad",
                excite.steering
            ),
        ));
    }
    Ok(())
}

/// The key of the task's (`radius` or `direction`) that `overrides`, a table of
/// [`ControllerConfig`] keys, sets under `outer`, if any. The task lives in one place, the
/// `[task]` table (the controller's reference), so such an override cannot apply; front ends
/// reject it with this key (the Python package too).
#[must_use]
pub fn task_key(overrides: &toml::Table) -> Option<&'static str> {
    let outer = overrides.get("outer")?.as_table()?;
    ["radius", "direction"]
        .into_iter()
        .find(|key| outer.contains_key(*key))
}

/// The `[actuators]` table: what stands between the controller's command and the vehicle
/// model. Without the table, `kind = "ideal"`.
///
/// `kind = "realistic"` takes its values from the vehicle preset ([`ActuatorParams::rc10`],
/// [`ActuatorParams::fullsize`], each value with its source) and replaces any of them given in
/// `[actuators.steering]` or `[actuators.wheel_speed]`. Explicit `vehicle.params` have no
/// actuator defaults: then every key of both tables must be given. Ideal actuators take no
/// parameters (either table is an error).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorChoice {
    /// Which model. Default `"ideal"`.
    #[serde(default)]
    pub kind: ActuatorKind,
    /// Values replacing the preset's steering servo.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steering: Option<SteeringOverrides>,
    /// Values replacing the preset's wheel-speed loop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_speed: Option<WheelSpeedOverrides>,
}

/// The kinds of actuators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorKind {
    /// The command is applied at once ([`ActuatorModel::Ideal`]).
    #[default]
    Ideal,
    /// Dead time, rate-limited lag and range ([`ActuatorModel::Realistic`]).
    Realistic,
}

/// `[actuators.steering]`: any of [`SteeringParams`]' keys.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SteeringOverrides {
    /// Dead time \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dead_time: Option<f64>,
    /// First-order lag τ \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_constant: Option<f64>,
    /// Steering rate limit [rad/s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_limit: Option<f64>,
    /// Steering range ± \[rad\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range: Option<f64>,
}

/// `[actuators.wheel_speed]`: any of [`WheelSpeedParams`]' keys.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WheelSpeedOverrides {
    /// Dead time \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dead_time: Option<f64>,
    /// First-order lag τ of the speed loop \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_constant: Option<f64>,
    /// Wheel acceleration limit [rad/s²].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub acceleration_limit: Option<f64>,
}

impl ActuatorChoice {
    /// The actuator model for the vehicle `preset` (`None`: explicit `vehicle.params`).
    ///
    /// # Errors
    /// The key (as `actuators.steering.dead_time`) and a message: a key missing without a
    /// preset, or a value out of range.
    pub fn model(
        &self,
        preset: Option<VehiclePreset>,
    ) -> Result<ActuatorModel, (&'static str, String)> {
        if self.kind == ActuatorKind::Ideal {
            let given = [
                ("actuators.steering", self.steering.is_some()),
                ("actuators.wheel_speed", self.wheel_speed.is_some()),
            ];
            return match given.into_iter().find(|(_, given)| *given) {
                Some((key, _)) => Err((
                    key,
                    format!(
                        "`{key}` does not apply to ideal actuators: set `actuators.kind = \
                         \"realistic\"`, or remove it"
                    ),
                )),
                None => Ok(ActuatorModel::Ideal),
            };
        }
        let steering = self.steering.unwrap_or_default();
        let wheel_speed = self.wheel_speed.unwrap_or_default();
        let defaults = preset.map(VehiclePreset::actuators);
        let pick = |key: &'static str, given: Option<f64>, default: Option<f64>| {
            given.or(default).ok_or_else(|| {
                (
                    key,
                    format!(
                        "`{key}` is missing: `kind = \"realistic\"` with `vehicle.params` (no \
                         preset, so no actuator defaults) needs every key of \
                         `[actuators.steering]` and `[actuators.wheel_speed]`"
                    ),
                )
            })
        };
        let s = defaults.map(|d| d.steering);
        let w = defaults.map(|d| d.wheel_speed);
        let params = ActuatorParams {
            steering: SteeringParams {
                dead_time: pick(
                    "actuators.steering.dead_time",
                    steering.dead_time,
                    s.map(|s| s.dead_time),
                )?,
                time_constant: pick(
                    "actuators.steering.time_constant",
                    steering.time_constant,
                    s.map(|s| s.time_constant),
                )?,
                rate_limit: pick(
                    "actuators.steering.rate_limit",
                    steering.rate_limit,
                    s.map(|s| s.rate_limit),
                )?,
                range: pick(
                    "actuators.steering.range",
                    steering.range,
                    s.map(|s| s.range),
                )?,
            },
            wheel_speed: WheelSpeedParams {
                dead_time: pick(
                    "actuators.wheel_speed.dead_time",
                    wheel_speed.dead_time,
                    w.map(|w| w.dead_time),
                )?,
                time_constant: pick(
                    "actuators.wheel_speed.time_constant",
                    wheel_speed.time_constant,
                    w.map(|w| w.time_constant),
                )?,
                acceleration_limit: pick(
                    "actuators.wheel_speed.acceleration_limit",
                    wheel_speed.acceleration_limit,
                    w.map(|w| w.acceleration_limit),
                )?,
            },
        };
        params.validate().map_err(|e| match e {
            drift_model::Error::InvalidParameter {
                name,
                value,
                reason,
            } => {
                let key = ACTUATOR_KEYS
                    .iter()
                    .copied()
                    .find(|k| k.strip_prefix("actuators.") == Some(name))
                    .unwrap_or("actuators");
                (key, format!("`{key}` = {value}: {reason}"))
            }
            other => ("actuators", other.to_string()),
        })?;
        Ok(ActuatorModel::Realistic(params))
    }
}

/// Every key of a realistic `[actuators]` table, in full.
const ACTUATOR_KEYS: [&str; 7] = [
    "actuators.steering.dead_time",
    "actuators.steering.time_constant",
    "actuators.steering.rate_limit",
    "actuators.steering.range",
    "actuators.wheel_speed.dead_time",
    "actuators.wheel_speed.time_constant",
    "actuators.wheel_speed.acceleration_limit",
];

/// The smallest standard deviation a filter is told its sensor has, in the sensor's unit (m,
/// rad, rad/s): a noiseless simulated sensor still needs a positive variance.
const MIN_SENSOR_DEVIATION: f64 = 1e-6;

/// The motion-capture system.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mocap {
    /// Frame rate \[Hz\]. Default 120.
    pub rate: f64,
    /// Delay from capture to arrival \[s\]. Default 0.01.
    pub latency: f64,
    /// Standard deviation of x and y \[m\]. Default 0.001. The controller's Kalman filter is
    /// told it (`pose_position_variance`) unless `controller.overrides.kalman` sets that.
    pub position_noise: f64,
    /// Standard deviation of yaw \[rad\]. Default 0.2° = 0.00349. The filter is told it
    /// (`pose_yaw_variance`) unless the overrides set that.
    pub yaw_noise: f64,
    /// Fraction of the frames lost on the way, each independently, in [0, 1) [-]. Default 0.
    /// A lost frame reaches nobody: the filter gets no pose update for it and predicts on.
    /// The losses are drawn from their own stream of the scenario's seed, so they leave the
    /// noise of the frames that arrive as it was.
    pub drop_fraction: f64,
}

impl Default for Mocap {
    fn default() -> Self {
        Self {
            rate: 120.0,
            latency: 0.01,
            position_noise: 0.001,
            yaw_noise: 0.2 * PI / 180.0,
            drop_fraction: 0.0,
        }
    }
}

/// The IMU's yaw-rate gyro.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Imu {
    /// Sample rate \[Hz\]. Default 200.
    pub rate: f64,
    /// Delay from sample to arrival \[s\]. Default 0.
    pub latency: f64,
    /// Standard deviation of the yaw rate [rad/s]. Default 0.01. The filter is told it
    /// (`yaw_rate_variance`) unless the overrides set that.
    pub noise: f64,
    /// Constant bias of the yaw rate [rad/s]. Default 0.
    pub bias: f64,
}

impl Default for Imu {
    fn default() -> Self {
        Self {
            rate: 200.0,
            latency: 0.0,
            noise: 0.01,
            bias: 0.0,
        }
    }
}

/// What the controller observes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Sensors {
    /// The true state at each control step.
    Ideal,
    /// Motion capture and an IMU through the Kalman filter.
    Realistic {
        /// The motion-capture system.
        #[serde(default)]
        mocap: Mocap,
        /// The IMU.
        #[serde(default)]
        imu: Imu,
    },
}

impl Default for Sensors {
    fn default() -> Self {
        Self::Realistic {
            mocap: Mocap::default(),
            imu: Imu::default(),
        }
    }
}

/// A scenario file as written. See `scenarios/README.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name of the run; default: the file's stem.
    pub name: Option<String>,
    /// What the scenario shows.
    #[serde(default)]
    pub description: String,
    /// Seed of the measurement noise.
    #[serde(default)]
    pub seed: u64,
    /// Simulated time \[s\].
    pub duration: f64,
    /// Physics step \[s\]. Default 0.01.
    #[serde(default = "default_step")]
    pub physics_step: f64,
    /// RK4 substeps per physics step. Default 1.
    #[serde(default = "default_substeps")]
    pub physics_substeps: u32,
    /// The vehicle.
    pub vehicle: VehicleChoice,
    /// The state at t = 0.
    #[serde(default)]
    pub initial: VehicleState,
    /// The ground.
    pub ground: Ground,
    /// The task.
    pub task: Task,
    /// The controller.
    #[serde(default)]
    pub controller: ControllerChoice,
    /// The sensors.
    #[serde(default)]
    pub sensors: Sensors,
    /// The actuators; default ideal.
    #[serde(default)]
    pub actuators: ActuatorChoice,
    /// The metrics.
    #[serde(default)]
    pub metrics: MetricsParams,
    /// The excitation manoeuvre: when given, the run drives this open-loop script (through
    /// the same sensors, estimator and actuators) instead of the controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub excite: Option<ExciteParams>,
}

/// What the simulator's metrics measure, and over which windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsParams {
    /// Half-width of the sideslip band for the settling time \[rad\]. Default 0.05.
    pub settle_band: f64,
    /// Start times of the "from T on" windows for the radius and centre errors \[s\].
    /// Default `\[15, 20, 30\]`.
    pub from_times: Vec<f64>,
    /// Start of the steady-state window for the mean speed and commands \[s\]. `None` (the
    /// default) takes the second half of the run.
    pub steady_from: Option<f64>,
    /// Start of the window of the steering and wheel-speed smoothness (rate RMS, total
    /// variation per second) \[s\]. Default 30.
    pub smoothness_from: f64,
    /// On a path task, the path and the lateral error of a spin-out: set from `[task]` when
    /// the scenario is validated, not a key of `[metrics]`.
    #[serde(skip)]
    pub path: Option<PathScoring>,
}

/// What a path task's metrics need: the path (its laps and its passages) and the lateral
/// error past which a run is a spin-out.
#[derive(Debug, Clone, PartialEq)]
pub struct PathScoring {
    /// The path.
    pub path: drift_control::reference::Path,
    /// The lateral error of a spin-out \[m\]; `None`: only the sideslip counts.
    pub lateral_limit: Option<f64>,
}

impl Default for MetricsParams {
    fn default() -> Self {
        Self {
            settle_band: 0.05,
            from_times: vec![15.0, 20.0, 30.0],
            steady_from: None,
            smoothness_from: 30.0,
            path: None,
        }
    }
}

fn default_step() -> f64 {
    0.01
}

fn default_substeps() -> u32 {
    1
}

/// A scenario (or another TOML file of the project, such as the car's configuration) that
/// failed to load: where and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct ScenarioError {
    /// The file.
    pub path: PathBuf,
    /// The line of the offending key, when known (1-based).
    pub line: Option<usize>,
    /// What is wrong, naming the key and value.
    pub message: String,
}

impl ScenarioError {
    /// An error about `key`, a full dotted key path (`sensors.imu.rate`,
    /// `ground.changes.0.at`), of the file at `path` whose contents are `text`: the line is
    /// where `text` writes the key, in any of TOML's forms of a table; for a key it does not
    /// write, that of the innermost table around it that it does.
    #[must_use]
    pub fn at_key(path: &Path, text: &str, key: &str, message: String) -> Self {
        Self {
            path: path.to_owned(),
            line: Keys::new(text).line(key),
            message,
        }
    }

    /// An [`InvalidValue`] of the file at `path` whose contents are `text`, at the line of
    /// its key (as [`at_key`](Self::at_key)).
    #[must_use]
    fn at_value(path: &Path, text: &str, e: InvalidValue) -> Self {
        Self::at_key(path, text, &e.key, e.message)
    }

    /// A TOML syntax or schema error of the file at `path` whose contents are `text`; a
    /// schema error (an unknown key, a value of the wrong type) names the key's full path.
    #[must_use]
    pub fn from_toml(path: &Path, text: &str, error: &toml::de::Error) -> Self {
        let message = error.message().trim();
        let key = error
            .span()
            .and_then(|span| Keys::new(text).path_at(span.start));
        Self {
            path: path.to_owned(),
            line: error.span().map(|s| line_of(text, s.start)),
            message: match key {
                Some(key) if !message.contains(&format!("`{key}`")) => {
                    format!("`{key}`: {message}")
                }
                _ => message.to_owned(),
            },
        }
    }
}

impl ScenarioFile {
    /// Parses scenario text; `path` is only used in errors.
    ///
    /// # Errors
    /// A [`ScenarioError`] with the line and column of the syntax or type error.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        toml::from_str(text).map_err(|e| ScenarioError::from_toml(path, text, &e))
    }

    /// Deserialises an edited scenario document (a sweep's variant of the file at `path`
    /// whose contents are `text`).
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key's full path, with its line in `text` (or that of
    /// its innermost table there).
    pub fn from_document(
        document: &toml::Value,
        text: &str,
        path: &Path,
    ) -> Result<Self, ScenarioError> {
        keys::from_value(document).map_err(|(key, message)| match key {
            Some(key) => ScenarioError::at_key(path, text, &key, format!("`{key}`: {message}")),
            None => ScenarioError {
                path: path.to_owned(),
                line: None,
                message,
            },
        })
    }

    /// Resolves presets and checks every value.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key and its value; the line where `text` (the file's
    /// contents) shows the key.
    pub fn validate(self, text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let fail = |key: &str, message: String| ScenarioError::at_key(path, text, key, message);
        let at = |e: InvalidValue| ScenarioError::at_value(path, text, e);
        let invalid = |key: &str, value: f64, reason: &str| {
            at(InvalidValue::new(key.to_owned(), value, reason))
        };
        let positive = |key: &str, value: f64| positive(key, value).map_err(at);
        positive("duration", self.duration)?;
        positive("physics_step", self.physics_step)?;
        if self.physics_substeps == 0 {
            return Err(fail(
                "physics_substeps",
                "`physics_substeps` = 0: must be >= 1".into(),
            ));
        }
        let actuators = self
            .actuators
            .model(self.vehicle.preset)
            .map_err(|(key, message)| fail(key, message))?;
        let shared = SharedTables::validate(
            &self.vehicle,
            &self.task,
            &self.controller,
            steering_range(&actuators, self.vehicle.preset),
            &actuators,
            text,
            path,
        )?;
        let vehicle = shared.vehicle;
        check_initial(&self.initial).map_err(at)?;
        let tires = std::iter::once(("ground.tire".to_owned(), self.ground.tire))
            .chain(
                (self.ground.changes.iter().enumerate())
                    .map(|(i, c)| (format!("ground.changes.{i}.tire"), c.tire)),
            )
            .chain(
                (self.ground.regions.iter().enumerate())
                    .map(|(i, r)| (format!("ground.regions.{i}.tire"), r.tire)),
            );
        for (key, tire) in tires {
            vehicle
                .check_tire(&tire.model())
                .map_err(|e| fail(&key, format!("`{key}`: {e}")))?;
        }
        for (i, change) in self.ground.changes.iter().enumerate() {
            if !change.at.is_finite() {
                let key = format!("ground.changes.{i}.at");
                return Err(invalid(&key, change.at, "must be finite"));
            }
        }
        if let Some(i) = (self.ground.changes.windows(2)).position(|w| w[0].at > w[1].at) {
            let key = format!("ground.changes.{}.at", i + 1);
            return Err(fail(
                &key,
                format!("`{key}`: `ground.changes` must be in time order"),
            ));
        }
        for (i, r) in self.ground.regions.iter().enumerate() {
            let ok = [r.x_min, r.x_max, r.y_min, r.y_max]
                .iter()
                .all(|v| v.is_finite())
                && r.x_min < r.x_max
                && r.y_min < r.y_max;
            if !ok {
                let key = format!("ground.regions.{i}");
                return Err(fail(
                    &key,
                    format!(
                        "`{key}` (x {} to {}, y {} to {}): bounds must be finite with min < max",
                        r.x_min, r.x_max, r.y_min, r.y_max
                    ),
                ));
            }
        }
        let reference = shared.reference;
        let scoring_reference = reference.clone();
        let controller = shared.controller.config().clone();
        let steps_per_control = steps_per_control(
            controller.period,
            self.physics_step,
            "controller.overrides.period",
        )
        .map_err(at)?;
        if let Sensors::Realistic { mocap, imu } = self.sensors {
            positive("sensors.mocap.rate", mocap.rate)?;
            positive("sensors.imu.rate", imu.rate)?;
            for (key, value) in [
                ("sensors.mocap.latency", mocap.latency),
                ("sensors.mocap.position_noise", mocap.position_noise),
                ("sensors.mocap.yaw_noise", mocap.yaw_noise),
                ("sensors.imu.latency", imu.latency),
                ("sensors.imu.noise", imu.noise),
            ] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(invalid(key, value, "must be finite and >= 0"));
                }
            }
            if !imu.bias.is_finite() {
                return Err(invalid("sensors.imu.bias", imu.bias, "must be finite"));
            }
            if !(0.0..1.0).contains(&mocap.drop_fraction) {
                return Err(invalid(
                    "sensors.mocap.drop_fraction",
                    mocap.drop_fraction,
                    "must be in [0, 1)",
                ));
            }
        }
        if !self.metrics.smoothness_from.is_finite() {
            return Err(invalid(
                "metrics.smoothness_from",
                self.metrics.smoothness_from,
                "must be finite",
            ));
        }
        if let Some(i) = self.metrics.from_times.iter().position(|t| !t.is_finite()) {
            let key = format!("metrics.from_times.{i}");
            return Err(invalid(&key, self.metrics.from_times[i], "must be finite"));
        }
        if let Some(excite) = &self.excite {
            validate_excite(
                excite,
                steering_range(&actuators, self.vehicle.preset),
                text,
                path,
            )?;
        }
        let name = self.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map_or_else(|| "scenario".into(), |s| s.to_string_lossy().into_owned())
        });
        let mut controller = controller;
        // The controller's filter is told the sensors' noise, each variance unless the
        // overrides set it.
        if let Sensors::Realistic { mocap, imu } = self.sensors {
            let kalman_overrides = self
                .controller
                .overrides
                .get("kalman")
                .and_then(toml::Value::as_table);
            let overridden = |key: &str| kalman_overrides.is_some_and(|t| t.contains_key(key));
            let k = &mut controller.kalman;
            for (key, variance, deviation) in [
                (
                    "pose_position_variance",
                    &mut k.pose_position_variance,
                    mocap.position_noise,
                ),
                (
                    "pose_yaw_variance",
                    &mut k.pose_yaw_variance,
                    mocap.yaw_noise,
                ),
                ("yaw_rate_variance", &mut k.yaw_rate_variance, imu.noise),
            ] {
                if !overridden(key) {
                    *variance = deviation.max(MIN_SENSOR_DEVIATION).powi(2);
                }
            }
        }
        Ok(Scenario {
            name,
            description: self.description,
            seed: self.seed,
            duration: self.duration,
            physics_step: self.physics_step,
            physics_substeps: self.physics_substeps,
            vehicle,
            initial: self.initial,
            ground: self.ground,
            reference,
            controller,
            sensors: self.sensors,
            actuators,
            metrics: MetricsParams {
                path: match &scoring_reference {
                    Reference::Path(task) => Some(PathScoring {
                        path: task.path().clone(),
                        lateral_limit: self.task.lateral_limit,
                    }),
                    Reference::Circle(_) => None,
                },
                ..self.metrics
            },
            steps_per_control,
            excite: self.excite,
        })
    }
}

/// Loads and validates a scenario file.
///
/// # Errors
/// A [`ScenarioError`] naming the file, line, key and value.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        path: path.to_owned(),
        line: None,
        message: e.to_string(),
    })?;
    ScenarioFile::parse(&text, path)?.validate(&text, path)
}

/// Replaces `base`'s keys by `update`'s, recursing into tables present in both. A table whose
/// `kind` (an enum's tag) changes is replaced whole: the old variant's keys do not apply.
///
/// The rule of `controller.overrides`, public so that other front ends (the Python package) merge
/// configurations the same way.
pub fn merge(base: &mut toml::Value, update: &toml::Value) {
    match (base, update) {
        (toml::Value::Table(b), toml::Value::Table(u))
            if u.get("kind").is_none_or(|kind| b.get("kind") == Some(kind)) =>
        {
            for (key, value) in u {
                match b.get_mut(key) {
                    Some(existing) if existing.is_table() && value.is_table() => {
                        merge(existing, value)
                    }
                    _ => {
                        b.insert(key.clone(), value.clone());
                    }
                }
            }
        }
        (b, u) => *b = u.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FIXED: &str = r#"
duration = 10.0
[vehicle]
preset = "fullsize"
[initial]
x = -1.0
y = -11.0
vx = 1.0
[ground]
tire = { kind = "snow" }
[task]
radius = 10.0
center = { kind = "fixed", x = 0.0, y = 0.0 }
"#;

    fn load_str(text: &str) -> Result<Scenario, ScenarioError> {
        let path = Path::new("test.toml");
        ScenarioFile::parse(text, path)?.validate(text, path)
    }

    #[test]
    fn a_minimal_file_loads_with_defaults() {
        let s = load_str(FIXED).unwrap();
        assert_eq!(s.name, "test");
        assert_eq!(s.steps_per_control(), 1);
        assert!(matches!(s.sensors(), Sensors::Realistic { .. }));
        assert_eq!(
            s.reference(),
            &Reference::Circle(drift_control::reference::Circle::default())
        );
    }

    #[test]
    fn the_default_controller_steers_within_the_cars_range() {
        let range = |text: &str| {
            let s = load_str(text).unwrap();
            (
                s.controller().sideslip.steering_min,
                s.controller().sideslip.steering_max,
            )
        };
        // Ideal actuators: the preset car's range; realistic ones: theirs.
        assert_eq!(range(FIXED), (-0.55, 0.55));
        let rc10 = FIXED.replace("\"fullsize\"", "\"rc10\"");
        assert_eq!(range(&rc10), (-0.42, 0.42));
        let realistic =
            format!("{FIXED}[actuators]\nkind = \"realistic\"\nsteering = {{ range = 0.3 }}\n");
        assert_eq!(range(&realistic), (-0.3, 0.3));
        // An override of either limit, or another preset, keeps its own.
        let own = format!("{FIXED}[controller.overrides]\nsideslip = {{ steering_max = 0.2 }}\n");
        assert_eq!(range(&own), (-std::f64::consts::FRAC_PI_8, 0.2));
        let reference = format!("{FIXED}[controller]\npreset = \"reference\"\n");
        let pi_8 = std::f64::consts::FRAC_PI_8;
        assert_eq!(range(&reference), (-pi_8, pi_8));
        // No car's range known: explicit parameters with ideal actuators.
        let params = VehicleParams::fullsize();
        let explicit = FIXED.replace(
            "preset = \"fullsize\"",
            &format!(
                "params = {{ mass = {}, yaw_inertia = {}, lf = {}, lr = {}, wheel_radius_front = {}, \
                 wheel_radius_rear = {}, cg_height = {}, gravity = {} }}",
                params.mass,
                params.yaw_inertia,
                params.lf,
                params.lr,
                params.wheel_radius_front,
                params.wheel_radius_rear,
                params.cg_height,
                params.gravity
            ),
        );
        assert_eq!(range(&explicit), (-pi_8, pi_8));
    }

    #[test]
    fn excite_steering_beyond_the_cars_range_is_named_with_its_line() {
        let excite = "[excite]\nfloor = { x_min = -5.0, x_max = 5.0, y_min = -5.0, y_max = 5.0 }\n\
                      margin = 2.0\nsteering = 0.5\ngrip_speed = 1.0\ndrift_speed = 5.0\n\
                      hold = 1.5\nmax_speed = 2.0\n";
        let rc10 = format!("{}{excite}", FIXED.replace("\"fullsize\"", "\"rc10\""));
        let e = load_str(&rc10).unwrap_err();
        assert!(
            e.message.contains("`excite.steering` = 0.5")
                && e.message.contains("[-0.420, 0.420] rad"),
            "{e}"
        );
        assert_eq!(e.line, line_starting(&rc10, "steering = 0.5"));
        // The full-size car reaches 0.55 rad.
        assert!(load_str(&format!("{FIXED}{excite}")).is_ok());
    }

    #[test]
    fn unknown_keys_name_the_line() {
        let text = FIXED.replace("radius = 10.0", "radius = 10.0\nradiuss = 3.0");
        let err = load_str(&text).unwrap_err();
        assert!(err.message.contains("radiuss"), "{err}");
        assert_eq!(err.line, Some(13), "{err}");
    }

    #[test]
    fn bad_values_name_key_value_and_line() {
        let text = FIXED.replace("duration = 10.0", "duration = -3.0");
        let err = load_str(&text).unwrap_err();
        assert_eq!(
            err.to_string(),
            "test.toml:2: `duration` = -3: must be finite and > 0"
        );
        let text = FIXED.replace("preset = \"fullsize\"", "params = { mass = -1.0, yaw_inertia = 1.0, lf = 1.0, lr = 1.0, wheel_radius_front = 0.3, wheel_radius_rear = 0.3, cg_height = 0.5, gravity = 9.8 }");
        let err = load_str(&text).unwrap_err();
        assert!(err.message.contains("`vehicle.params.mass` = -1"), "{err}");
        assert_eq!(err.line, Some(4));
    }

    /// The issue's cases: a non-finite initial state, a value of the wrong type.
    #[test]
    fn errors_name_the_full_key_path_and_its_line() {
        let nan = FIXED.replace("vx = 1.0", "vx = nan");
        assert_eq!(
            load_str(&nan).unwrap_err().to_string(),
            "test.toml:8: `initial.vx` = NaN: must be finite"
        );
        let ten = FIXED.replace("radius = 10.0", "radius = \"ten\"");
        let err = load_str(&ten).unwrap_err();
        assert_eq!(err.line, Some(12), "{err}");
        assert!(
            err.message
                .starts_with("`task.radius`: invalid type: string \"ten\""),
            "{err}"
        );
        let unknown = FIXED.replace("vx = 1.0", "vx = 1.0\nspeed = 2.0");
        let err = load_str(&unknown).unwrap_err();
        assert_eq!(err.line, Some(9), "{err}");
        assert!(
            err.message.starts_with("`initial.speed`: unknown field"),
            "{err}"
        );
        let orbit = FIXED.replace(
            "{ kind = \"fixed\", x = 0.0, y = 0.0 }",
            "{ kind = \"orbit\", x = 0.0, y = 0.0, radius = -2.0, speed = 0.1, start_angle = 0.0 }",
        );
        let err = load_str(&orbit).unwrap_err();
        assert_eq!(err.line, Some(13), "{err}");
        assert!(
            err.message.starts_with("`task.center.radius` = -2"),
            "{err}"
        );
        let type_in_override = format!("{FIXED}[controller.overrides.curvature.pid]\nkd = \"x\"\n");
        let err = load_str(&type_in_override).unwrap_err();
        assert_eq!(err.line, Some(15), "{err}");
        assert!(
            err.message
                .starts_with("`controller.overrides.curvature.pid.kd`: invalid type"),
            "{err}"
        );
    }

    /// Tables that share key names: an error in one points at its own line and names its
    /// full path, whichever of the two comes first and in every form of a table.
    #[test]
    fn tables_sharing_key_names_are_told_apart() {
        let sensors = |mocap: &str, imu: &str| {
            format!("{FIXED}[sensors]\nkind = \"realistic\"\n{mocap}\n{imu}\n")
        };
        let overrides = |body: &str| format!("{FIXED}[controller.overrides]\n{body}\n");
        let cases = [
            (
                sensors("mocap = { rate = 120.0 }", "imu = { rate = -5.0 }"),
                "rate = -5.0",
                "`sensors.imu.rate` = -5",
            ),
            (
                sensors("imu = { rate = 200.0 }", "mocap = { rate = -5.0 }"),
                "rate = -5.0",
                "`sensors.mocap.rate` = -5",
            ),
            (
                format!(
                    "{FIXED}[sensors]\nkind = \"realistic\"\n[sensors.mocap]\nrate = 120.0\n\
                     [sensors.imu]\nrate = -5.0\n"
                ),
                "rate = -5.0",
                "`sensors.imu.rate` = -5",
            ),
            (
                sensors("mocap = { latency = 0.01 }", "imu = { latency = -0.5 }"),
                "latency = -0.5",
                "`sensors.imu.latency` = -0.5",
            ),
            (
                overrides(
                    "sideslip.pid.derivative_filter = 0.1\n\
                     curvature.pid.derivative_filter = -1.0",
                ),
                "curvature.pid.derivative_filter",
                "`controller.overrides.curvature.pid.derivative_filter` = -1",
            ),
            (
                format!(
                    "{FIXED}[controller.overrides.curvature.pid]\nderivative_filter = 0.1\n\
                     [controller.overrides.sideslip.pid]\nderivative_filter = -1.0\n"
                ),
                "derivative_filter = -1.0",
                "`controller.overrides.sideslip.pid.derivative_filter` = -1",
            ),
            (
                overrides("curvature = { pid = { kp = 5.0 } }\nsideslip = { pid = { kp = nan } }"),
                "sideslip = ",
                "`controller.overrides.sideslip.pid.kp` = NaN",
            ),
            (
                format!(
                    "{FIXED}[controller.overrides.grip_drop]\ndrop_ratio = 0.5\n\
                     [controller.overrides.grip]\nmu_max = 0.001\n"
                ),
                "mu_max = 0.001",
                "`controller.overrides.grip.mu_max` = 0.001",
            ),
            (
                format!(
                    "{FIXED}[controller.overrides.grip]\nmu_max = 1.5\n\
                     [controller.overrides.grip_drop]\ndrop_ratio = 2.0\n"
                ),
                "drop_ratio = 2.0",
                "`controller.overrides.grip_drop.drop_ratio` = 2",
            ),
        ];
        for (text, line_text, needle) in cases {
            let err = load_str(&text).unwrap_err();
            let line = text
                .lines()
                .position(|l| l.contains(line_text))
                .map(|i| i + 1);
            assert_eq!(err.line, line, "{needle}: {err}");
            assert!(err.message.starts_with(needle), "{needle}: {err}");
        }
    }

    #[test]
    fn controller_overrides_merge_and_typos_fail() {
        let text = format!(
            "{FIXED}[controller]\npreset = \"reference\"\n[controller.overrides.sideslip]\nbeta_ref = -1.0\n"
        );
        let s = load_str(&text).unwrap();
        assert_eq!(s.controller().sideslip.beta_ref, -1.0);
        assert_eq!(s.controller().curvature.every, 10);
        let switched = format!("{text}[controller.overrides.grip]\nkind = \"fixed\"\nmu = 0.1\n");
        let s = load_str(&switched).unwrap();
        assert_eq!(
            s.controller().grip,
            drift_control::GripSource::Fixed { mu: 0.1 }
        );
        let typo = text.replace("beta_ref = -1.0", "beta_reff = -1.0");
        let err = load_str(&typo).unwrap_err();
        assert!(err.message.contains("beta_reff"), "{err}");
    }

    #[test]
    fn an_override_of_the_task_is_an_error_naming_the_key() {
        for (key, value) in [("radius", "5.0"), ("direction", "\"clockwise\"")] {
            let text =
                format!("{FIXED}[controller]\n[controller.overrides.outer]\n{key} = {value}\n");
            let err = load_str(&text).unwrap_err();
            assert!(
                err.message
                    .contains(&format!("`controller.overrides.outer.{key}`"))
                    && err.message.contains("`[task]`"),
                "{err}"
            );
            // The line of the key, in the `outer` table or as a dotted key.
            assert_eq!(err.line, Some(16), "{err}");
            let dotted = format!("{FIXED}[controller.overrides]\nouter.{key} = {value}\n");
            assert_eq!(load_str(&dotted).unwrap_err().line, Some(15));
        }
        // The law's keys under `outer` still apply.
        let text =
            format!("{FIXED}[controller.overrides.outer]\nlaw = {{ kind = \"authors_radius\" }}\n");
        let s = load_str(&text).unwrap();
        assert_eq!(
            s.controller().outer.law,
            drift_control::control::outer::OuterLaw::AuthorsRadius { gain: 0.5 }
        );
    }

    /// The 1-based line of `text` that starts with `start`.
    fn line_starting(text: &str, start: &str) -> Option<usize> {
        text.lines()
            .position(|l| l.starts_with(start))
            .map(|i| i + 1)
    }

    #[test]
    fn a_drop_fraction_outside_zero_to_one_is_named_with_its_line() {
        let with = |fraction: &str| {
            format!(
                "{FIXED}[sensors]\nkind = \"realistic\"\nmocap = {{ drop_fraction = {fraction} }}\n"
            )
        };
        for (fraction, shown) in [("1.0", "1"), ("-0.1", "-0.1"), ("nan", "NaN")] {
            let text = with(fraction);
            let err = load_str(&text).unwrap_err();
            let line = text
                .lines()
                .position(|l| l.contains("drop_fraction"))
                .unwrap()
                + 1;
            assert_eq!(err.line, Some(line), "{err}");
            assert!(
                err.message.starts_with(&format!(
                    "`sensors.mocap.drop_fraction` = {shown}: must be in [0, 1)"
                )),
                "{err}"
            );
        }
        let s = load_str(&with("0.1")).unwrap();
        let Sensors::Realistic { mocap, .. } = s.sensors() else {
            panic!("realistic expected");
        };
        assert_eq!(mocap.drop_fraction, 0.1);
        // Absent, it is 0.
        let s = load_str(&format!("{FIXED}[sensors]\nkind = \"realistic\"\n")).unwrap();
        let Sensors::Realistic { mocap, .. } = s.sensors() else {
            panic!("realistic expected");
        };
        assert_eq!(mocap.drop_fraction, 0.0);
    }

    #[test]
    fn the_filter_is_told_the_sensors_noise_unless_overridden() {
        let sensors = "[sensors]\nkind = \"realistic\"\nmocap = { position_noise = 0.002, \
                       yaw_noise = 0.01 }\nimu = { noise = 0.03 }\n";
        let k = load_str(&format!("{FIXED}{sensors}"))
            .unwrap()
            .controller
            .kalman;
        assert!((k.pose_position_variance - 4e-6).abs() < 1e-15, "{k:?}");
        assert!((k.pose_yaw_variance - 1e-4).abs() < 1e-15, "{k:?}");
        assert!((k.yaw_rate_variance - 9e-4).abs() < 1e-15, "{k:?}");
        // An override of one variance keeps it and leaves the others to the sensors.
        let text =
            format!("{FIXED}{sensors}[controller.overrides.kalman]\npose_yaw_variance = 0.5\n");
        let k = load_str(&text).unwrap().controller().kalman;
        assert_eq!(k.pose_yaw_variance, 0.5);
        assert!((k.yaw_rate_variance - 9e-4).abs() < 1e-15, "{k:?}");
        // Noiseless sensors still give a positive variance; ideal ones leave the preset's.
        let silent = "[sensors]\nkind = \"realistic\"\nmocap = { position_noise = 0.0 }\n";
        let k = load_str(&format!("{FIXED}{silent}"))
            .unwrap()
            .controller
            .kalman;
        assert!(k.pose_position_variance > 0.0);
        let ideal = load_str(&format!("{FIXED}[sensors]\nkind = \"ideal\"\n")).unwrap();
        assert_eq!(
            ideal.controller().kalman,
            drift_control::estimate::kalman::KalmanParams::default()
        );
    }

    #[test]
    fn actuators_are_ideal_without_the_table() {
        assert_eq!(*load_str(FIXED).unwrap().actuators(), ActuatorModel::Ideal);
        let text = format!("{FIXED}[actuators]\nkind = \"ideal\"\n");
        assert_eq!(*load_str(&text).unwrap().actuators(), ActuatorModel::Ideal);
    }

    #[test]
    fn realistic_actuators_take_the_vehicle_presets_defaults() {
        let text = format!("{FIXED}[actuators]\nkind = \"realistic\"\n");
        assert_eq!(
            *load_str(&text).unwrap().actuators(),
            ActuatorModel::Realistic(ActuatorParams::fullsize())
        );
        let rc = text.replace("preset = \"fullsize\"", "preset = \"rc10\"");
        assert_eq!(
            *load_str(&rc).unwrap().actuators(),
            ActuatorModel::Realistic(ActuatorParams::rc10())
        );
    }

    #[test]
    fn every_actuator_key_can_be_overridden() {
        let text = format!(
            "{FIXED}[actuators]\nkind = \"realistic\"\n[actuators.steering]\nrate_limit = 6.0\n\
             [actuators.wheel_speed]\ndead_time = 0.1\n"
        );
        let mut want = ActuatorParams::fullsize();
        want.steering.rate_limit = 6.0;
        want.wheel_speed.dead_time = 0.1;
        assert_eq!(
            *load_str(&text).unwrap().actuators(),
            ActuatorModel::Realistic(want)
        );
        // Inline and dotted forms are the same tables.
        let inline = format!(
            "{FIXED}[actuators]\nkind = \"realistic\"\nsteering = {{ rate_limit = 6.0 }}\n\
             wheel_speed.dead_time = 0.1\n"
        );
        assert_eq!(
            *load_str(&inline).unwrap().actuators(),
            ActuatorModel::Realistic(want)
        );
    }

    #[test]
    fn bad_actuator_values_name_the_key_value_and_line() {
        let base = format!(
            "{FIXED}[actuators]\nkind = \"realistic\"\n[actuators.steering]\ndead_time = 0.1\n\
             [actuators.wheel_speed]\n"
        );
        let cases = [
            (
                format!("{base}dead_time = -0.1\n"),
                "test.toml:19: `actuators.wheel_speed.dead_time` = -0.1: must be in [0, 10] s",
            ),
            (
                base.replace("dead_time = 0.1", "dead_time = 0.1\nrate_limit = 0.0"),
                "test.toml:18: `actuators.steering.rate_limit` = 0: must be finite and > 0",
            ),
            (
                format!("{base}time_constant = nan\n"),
                "test.toml:19: `actuators.wheel_speed.time_constant` = NaN: must be finite and >= 0",
            ),
            (
                format!(
                    "{FIXED}[actuators]\nkind = \"realistic\"\nsteering = {{ range = -0.5 }}\n"
                ),
                "test.toml:16: `actuators.steering.range` = -0.5: must be finite and > 0",
            ),
        ];
        for (text, want) in cases {
            assert_eq!(load_str(&text).unwrap_err().to_string(), want);
        }
        // Unknown keys and kinds, and parameters of ideal actuators, are schema errors.
        for (text, needle, line) in [
            (format!("{base}acceleration = 3.0\n"), "acceleration", 19),
            (format!("{base}range = 3.0\n"), "range", 19),
            (
                format!("{FIXED}[actuators]\nkind = \"servo\"\n"),
                "servo",
                15,
            ),
        ] {
            let err = load_str(&text).unwrap_err();
            assert!(err.message.contains(needle), "{err}");
            assert_eq!(err.line, Some(line), "{err}");
        }
        let ideal = format!("{FIXED}[actuators]\n[actuators.steering]\nrange = 0.4\n");
        let err = load_str(&ideal).unwrap_err();
        assert_eq!(
            err.to_string(),
            "test.toml:15: `actuators.steering` does not apply to ideal actuators: set \
             `actuators.kind = \"realistic\"`, or remove it"
        );
    }

    #[test]
    fn explicit_vehicle_params_need_every_actuator_key() {
        let params = "params = { mass = 2220.0, yaw_inertia = 1549.034, lf = 1.446, lr = 1.408, \
                      wheel_radius_front = 0.33, wheel_radius_rear = 0.33, cg_height = 0.53, \
                      gravity = 9.8 }";
        let explicit = FIXED.replace("preset = \"fullsize\"", params);
        let all = format!(
            "{explicit}[actuators]\nkind = \"realistic\"\n\
             [actuators.steering]\ndead_time = 0.1\ntime_constant = 0.1\nrate_limit = 1.0\nrange = 0.5\n\
             [actuators.wheel_speed]\ndead_time = 0.05\ntime_constant = 0.15\nacceleration_limit = 80.0\n"
        );
        let ActuatorModel::Realistic(p) = *load_str(&all).unwrap().actuators() else {
            panic!("realistic expected");
        };
        assert_eq!(
            (p.steering.range, p.wheel_speed.acceleration_limit),
            (0.5, 80.0)
        );
        let missing = all.replace("rate_limit = 1.0\n", "");
        let err = load_str(&missing).unwrap_err();
        assert!(
            err.message
                .starts_with("`actuators.steering.rate_limit` is missing")
                && err.message.contains("`vehicle.params`"),
            "{err}"
        );
        assert_eq!(err.line, line_starting(&missing, "[actuators.steering]"));
        let bare = format!("{explicit}[actuators]\nkind = \"realistic\"\n");
        let err = load_str(&bare).unwrap_err();
        assert!(
            err.message
                .starts_with("`actuators.steering.dead_time` is missing"),
            "{err}"
        );
        assert_eq!(err.line, line_starting(&bare, "[actuators]"));
        // Ideal actuators need nothing.
        let ideal = format!("{explicit}[actuators]\nkind = \"ideal\"\n");
        assert_eq!(*load_str(&ideal).unwrap().actuators(), ActuatorModel::Ideal);
    }

    #[test]
    fn a_ground_of_one_tire_is_uniform_and_a_patch_or_a_change_is_not() {
        let mut ground = Ground {
            tire: GroundTire::Snow,
            changes: Vec::new(),
            regions: Vec::new(),
        };
        assert_eq!(ground.uniform(), Some(ground.tire_at(3.0, 40.0, -7.0)));
        ground.changes.push(TireChange {
            at: 1.0,
            tire: GroundTire::Ice,
        });
        assert_eq!(ground.uniform(), None);
        ground.changes.clear();
        ground.regions.push(Region {
            x_min: 0.0,
            x_max: 1.0,
            y_min: 0.0,
            y_max: 1.0,
            tire: GroundTire::Ice,
        });
        assert_eq!(ground.uniform(), None);
    }
}
