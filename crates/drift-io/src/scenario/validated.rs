//! The validated [`Scenario`]: its values behind read accessors, its edits re-validated.

use drift_control::excite::ExciteParams;
use drift_control::reference::Reference;
use drift_control::{ControllerConfig, DriftController};
use drift_model::{Actuation, ActuatorModel, Vehicle, VehicleState};

use super::{Ground, MetricsParams, Sensors};

/// A validated scenario: what the runner accepts.
///
/// Its values depend on each other, so they are private behind read accessors: the controller
/// is checked against the vehicle and the task (its feedforward table is built on them) and its
/// period is a whole multiple of the physics step ([`steps_per_control`](Self::steps_per_control));
/// the ground's tires are checked against the vehicle; the actuators rest at the initial
/// speed; the filter's variances come from the sensors; a path's scoring
/// ([`MetricsParams::path`]) is the task's; the duration and the initial state have their own
/// ranges. What a caller may change goes through a `with_…` method that re-validates and
/// returns an [`InvalidValue`] naming the key: [`with_duration`](Self::with_duration),
/// [`with_initial`](Self::with_initial), [`with_controller`](Self::with_controller). Any
/// other change is a change of the scenario file: edit its document and validate it again
/// (as a sweep's `--vary` does).
///
/// `name`, `description` and `seed` stay public: every value is valid and nothing else
/// depends on them (the seed only starts the noise and the excitation's generators).
///
/// ```
/// # use std::path::Path;
/// # use drift_io::scenario::ScenarioFile;
/// let text = "duration = 10.0\n[vehicle]\npreset = \"fullsize\"\n[ground]\n\
///             tire = { kind = \"snow\" }\n[task]\nradius = 10.0\n\
///             center = { kind = \"fixed\", x = 0.0, y = 0.0 }\n";
/// let path = Path::new("example.toml");
/// let scenario = ScenarioFile::parse(text, path)?.validate(text, path)?;
/// assert_eq!(scenario.steps_per_control(), 1);
/// let longer = scenario.with_duration(60.0)?;
/// assert_eq!(longer.duration(), 60.0);
/// let err = longer.with_duration(-1.0).unwrap_err();
/// assert_eq!(err.key, "duration");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// A field that others depend on cannot be assigned:
///
/// ```compile_fail
/// # use std::path::Path;
/// # use drift_io::scenario::ScenarioFile;
/// # let text = "duration = 10.0\n[vehicle]\npreset = \"fullsize\"\n[ground]\n\
/// #             tire = { kind = \"snow\" }\n[task]\nradius = 10.0\n\
/// #             center = { kind = \"fixed\", x = 0.0, y = 0.0 }\n";
/// # let path = Path::new("example.toml");
/// let mut scenario = ScenarioFile::parse(text, path)?.validate(text, path)?;
/// scenario.physics_step = 0.003; // the controller's period would no longer be a multiple
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Name of the run.
    pub name: String,
    /// What the scenario shows.
    pub description: String,
    /// Seed of the measurement noise.
    pub seed: u64,
    pub(super) duration: f64,
    pub(super) physics_step: f64,
    pub(super) physics_substeps: u32,
    pub(super) vehicle: Vehicle,
    pub(super) initial: VehicleState,
    pub(super) ground: Ground,
    pub(super) reference: Reference,
    pub(super) controller: ControllerConfig,
    pub(super) sensors: Sensors,
    pub(super) actuators: ActuatorModel,
    pub(super) metrics: MetricsParams,
    pub(super) steps_per_control: u32,
    pub(super) excite: Option<ExciteParams>,
}

/// A value that a validated [`Scenario`] cannot take: the key path it belongs to and why (the
/// loader's message, without the file and line).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct InvalidValue {
    /// The full key path (`duration`, `initial.vx`, `controller.curvature.pid.kp`).
    pub key: String,
    /// What is wrong, naming the key and value.
    pub message: String,
}

impl InvalidValue {
    /// "`{key}` = {value}: {reason}".
    pub(super) fn new(key: String, value: f64, reason: &str) -> Self {
        let message = format!("`{key}` = {value}: {reason}");
        Self { key, message }
    }

    /// A model error about the table at `table`.
    pub(super) fn model(table: &str, e: drift_model::Error) -> Self {
        match e {
            drift_model::Error::InvalidParameter {
                name,
                value,
                reason,
            } => Self::new(format!("{table}.{name}"), value, reason),
            other => Self {
                key: table.to_owned(),
                message: format!("`{table}`: {other}"),
            },
        }
    }

    /// A controller error about the table at `table`.
    pub(super) fn control(table: &str, e: drift_control::Error) -> Self {
        match e {
            drift_control::Error::InvalidParameter {
                name,
                value,
                reason,
            } => Self::new(format!("{table}.{name}"), value, reason),
            drift_control::Error::Model(m) => Self::model(table, m),
        }
    }
}

/// `value` if it is finite and > 0.
///
/// # Errors
/// An [`InvalidValue`] naming `key`.
pub(super) fn positive(key: &str, value: f64) -> Result<f64, InvalidValue> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(InvalidValue::new(
            key.to_owned(),
            value,
            "must be finite and > 0",
        ))
    }
}

/// Checks that every value of the initial state is finite.
///
/// # Errors
/// An [`InvalidValue`] naming `initial.<field>`.
pub(super) fn check_initial(initial: &VehicleState) -> Result<(), InvalidValue> {
    for (name, value) in [
        ("x", initial.x),
        ("y", initial.y),
        ("yaw", initial.yaw),
        ("vx", initial.vx),
        ("vy", initial.vy),
        ("yaw_rate", initial.yaw_rate),
    ] {
        if !value.is_finite() {
            return Err(InvalidValue::new(
                format!("initial.{name}"),
                value,
                "must be finite",
            ));
        }
    }
    Ok(())
}

/// Physics steps of `physics_step` \[s\] per control `period` \[s\], which must be a whole
/// multiple of it; `period_key` names the period in the error.
///
/// # Errors
/// An [`InvalidValue`] naming `period_key`.
pub(super) fn steps_per_control(
    period: f64,
    physics_step: f64,
    period_key: &str,
) -> Result<u32, InvalidValue> {
    let ratio = period / physics_step;
    let steps = ratio.round();
    if !(steps >= 1.0 && (ratio - steps).abs() < 1e-9 * ratio) {
        return Err(InvalidValue {
            key: period_key.to_owned(),
            message: format!(
                "`{period_key}` = {period} must be a whole multiple of `physics_step` = \
                 {physics_step}"
            ),
        });
    }
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "checked >= 1 and a whole number"
    )]
    Ok(steps as u32)
}

impl Scenario {
    /// Simulated time \[s\], finite and > 0.
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Physics step \[s\].
    #[must_use]
    pub fn physics_step(&self) -> f64 {
        self.physics_step
    }

    /// RK4 substeps per physics step \[count\], ≥ 1.
    #[must_use]
    pub fn physics_substeps(&self) -> u32 {
        self.physics_substeps
    }

    /// Physics steps per control step \[count\], ≥ 1: the controller's period over the
    /// physics step.
    #[must_use]
    pub fn steps_per_control(&self) -> u32 {
        self.steps_per_control
    }

    /// The vehicle.
    #[must_use]
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The state at t = 0, every value finite.
    #[must_use]
    pub fn initial(&self) -> &VehicleState {
        &self.initial
    }

    /// The ground (its tires checked against the vehicle).
    #[must_use]
    pub fn ground(&self) -> &Ground {
        &self.ground
    }

    /// The task, as the controller's reference.
    #[must_use]
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The controller's configuration (the task is [`reference`](Self::reference)), with the
    /// actuators and the sensors' variances the file leaves to the scenario.
    #[must_use]
    pub fn controller(&self) -> &ControllerConfig {
        &self.controller
    }

    /// The sensors.
    #[must_use]
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }

    /// The actuators between the controller's command and the model.
    #[must_use]
    pub fn actuators(&self) -> &ActuatorModel {
        &self.actuators
    }

    /// The metrics (a path task's scoring included).
    #[must_use]
    pub fn metrics(&self) -> &MetricsParams {
        &self.metrics
    }

    /// The excitation manoeuvre that replaces the controller, if any.
    #[must_use]
    pub fn excite(&self) -> Option<&ExciteParams> {
        self.excite.as_ref()
    }

    /// Where the actuators rest at t = 0 (and what they take the commands before t = 0 to
    /// be): steering straight (0 rad) and the wheels rolling with the car, at the initial
    /// forward speed over the rear wheel radius [rad/s].
    #[must_use]
    pub fn resting_actuation(&self) -> Actuation {
        Actuation {
            steering: 0.0,
            wheel_speed: self.initial.body_velocity().forward
                / self.vehicle.params().wheel_radius_rear,
        }
    }

    /// The scenario with `duration` \[s\] simulated.
    ///
    /// # Errors
    /// An [`InvalidValue`] naming `duration` unless it is finite and > 0.
    pub fn with_duration(mut self, duration: f64) -> Result<Self, InvalidValue> {
        self.duration = positive("duration", duration)?;
        Ok(self)
    }

    /// The scenario starting from `initial` (the actuators rest at its speed).
    ///
    /// # Errors
    /// An [`InvalidValue`] naming the first non-finite value (`initial.vx`).
    pub fn with_initial(mut self, initial: VehicleState) -> Result<Self, InvalidValue> {
        check_initial(&initial)?;
        self.initial = initial;
        Ok(self)
    }

    /// The scenario with the controller configured by `controller`, checked as the runner
    /// will build it: on the scenario's vehicle and task (feedforward table included), its
    /// period a whole multiple of the physics step. Taken as it is: the sensors' variances
    /// and the actuators that loading put into [`controller`](Self::controller) are not put
    /// in again (edit that configuration to keep them).
    ///
    /// # Errors
    /// An [`InvalidValue`] naming the configuration's key (`controller.period`,
    /// `controller.curvature.pid.kp`, `controller.outer.law`).
    pub fn with_controller(mut self, controller: ControllerConfig) -> Result<Self, InvalidValue> {
        DriftController::new(controller.clone(), self.vehicle, self.reference.clone())
            .map_err(|e| InvalidValue::control("controller", e))?;
        self.steps_per_control =
            steps_per_control(controller.period, self.physics_step, "controller.period")?;
        self.controller = controller;
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use drift_control::GripSource;
    use drift_control::control::outer::OuterLaw;

    use super::*;
    use crate::scenario::ScenarioFile;

    const CIRCLE: &str = include_str!("../../../../scenarios/fixed_circle.toml");
    const EIGHT: &str = include_str!("../../../../scenarios/figure_eight.toml");

    fn load(text: &str) -> Scenario {
        let path = Path::new("test.toml");
        ScenarioFile::parse(text, path)
            .and_then(|f| f.validate(text, path))
            .unwrap()
    }

    /// The loader's message for the edited file: the edit's error says the same.
    fn loader_message(text: &str) -> String {
        let path = Path::new("test.toml");
        ScenarioFile::parse(text, path)
            .and_then(|f| f.validate(text, path))
            .unwrap_err()
            .message
    }

    #[test]
    fn the_duration_is_checked_as_the_loader_does() {
        let s = load(CIRCLE);
        assert_eq!(s.clone().with_duration(12.5).unwrap().duration(), 12.5);
        for (bad, written) in [
            (0.0, "0.0"),
            (-3.0, "-3.0"),
            (f64::NAN, "nan"),
            (f64::INFINITY, "inf"),
        ] {
            let err = s.clone().with_duration(bad).unwrap_err();
            assert_eq!(err.key, "duration");
            let text = CIRCLE.replacen("duration = 150.0", &format!("duration = {written}"), 1);
            assert_ne!(text, CIRCLE);
            assert_eq!(err.message, loader_message(&text), "{bad}");
        }
    }

    #[test]
    fn the_initial_state_is_checked_and_moves_the_resting_actuators() {
        let s = load(CIRCLE);
        let faster = VehicleState {
            vx: 2.0 * s.initial().vx,
            ..*s.initial()
        };
        let moved = s.clone().with_initial(faster).unwrap();
        assert_eq!(moved.initial(), &faster);
        assert_eq!(
            moved.resting_actuation().wheel_speed,
            2.0 * s.resting_actuation().wheel_speed
        );
        let err = s
            .with_initial(VehicleState {
                vx: f64::NAN,
                ..faster
            })
            .unwrap_err();
        assert_eq!(err.key, "initial.vx");
        assert_eq!(err.message, "`initial.vx` = NaN: must be finite");
    }

    #[test]
    fn a_controller_is_checked_against_the_vehicle_task_and_physics_step() {
        let s = load(CIRCLE);
        let mut fixed = s.controller().clone();
        fixed.grip = GripSource::Fixed { mu: 0.25 };
        let edited = s.clone().with_controller(fixed.clone()).unwrap();
        assert_eq!(edited.controller(), &fixed);
        // A longer period takes more physics steps per control step.
        let mut slower = s.controller().clone();
        slower.period = 2.0 * s.physics_step();
        let edited = s.clone().with_controller(slower).unwrap();
        assert_eq!(edited.steps_per_control(), 2);
        // A period that is no whole multiple of the physics step.
        let mut odd = s.controller().clone();
        odd.period = 1.5 * s.physics_step();
        let err = s.clone().with_controller(odd).unwrap_err();
        assert_eq!(err.key, "controller.period");
        assert!(
            err.message.contains("whole multiple of `physics_step`"),
            "{err}"
        );
        // A gain out of range, named by its key in the configuration.
        let mut bad = s.controller().clone();
        bad.curvature.pid.kp = f64::NAN;
        let err = s.clone().with_controller(bad).unwrap_err();
        assert_eq!(err.key, "controller.curvature.pid.kp", "{err}");
        // A law that does not fit the task: the authors' radius law on a path.
        let eight = load(EIGHT);
        let mut radius_law = eight.controller().clone();
        radius_law.outer.law = OuterLaw::AuthorsRadius { gain: 0.5 };
        let err = eight.with_controller(radius_law).unwrap_err();
        assert_eq!(err.key, "controller.outer.law", "{err}");
        // The circle takes it.
        let mut radius_law = s.controller().clone();
        radius_law.outer.law = OuterLaw::AuthorsRadius { gain: 0.5 };
        s.with_controller(radius_law).unwrap();
    }
}
