//! `Controller`: the hierarchical drift controller of `drift_control`.

use drift_control::reference::Reference;
use drift_control::{
    ControllerConfig, DriftController, Observation, Output, PoseObservation, StateEstimator,
    YawRateObservation,
};
use drift_model::VehicleState;
use pyo3::IntoPyObjectExt;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use drift_io::scenario::{
    ControllerPreset, Task, TaskError, VehiclePreset, merge, task_key, within_steering_range,
};

use crate::convert::state_of;
use crate::errors;
use crate::model::params_of;

/// The drift controller: the state estimator (a Kalman filter on the observations, the curvature
/// and friction estimators; `drift_control::StateEstimator`) and the sideslip and curvature
/// loops and the outer loop on its estimate, following its task (`drift_control::DriftController`).
#[pyclass(module = "drift_rc._native")]
pub struct Controller {
    estimator: StateEstimator,
    inner: DriftController,
    last: Option<Output>,
}

#[pymethods]
impl Controller {
    /// A controller from the preset `preset` ("default", "reference", "paper") with `config`
    /// merged over it key by key (a dict or TOML text of `ControllerConfig` keys; a table whose
    /// `kind` changes is replaced whole), for `vehicle` (a `VehicleParams`, "fullsize", "rc10"
    /// or a dict), following `task` (a dict or TOML text of a scenario's `[task]` table: radius
    /// [m], direction, centre, center_velocity_known; default R 10 m counter-clockwise about a
    /// centre fixed at the origin). The default preset steers within the car's
    /// `steering_range` (min, max) [rad] unless `config` sets `sideslip.steering_min` or
    /// `steering_max`, as a scenario's controller does: default the preset car's actuator range
    /// when `vehicle` is a preset name (or None), else the preset's ±π/8. Building the
    /// feedforward table takes a few milliseconds, without the GIL.
    #[new]
    #[pyo3(signature = (config = None, *, preset = "default", vehicle = None, task = None,
                        steering_range = None))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        preset: &str,
        vehicle: Option<&Bound<'_, PyAny>>,
        task: Option<&Bound<'_, PyAny>>,
        steering_range: Option<(f64, f64)>,
    ) -> PyResult<Self> {
        let (preset, overrides, config) = config_of(py, config, preset)?;
        // An unknown preset name is `params_of`'s error below.
        let car = match vehicle.map(|v| v.extract::<String>()) {
            None => Some(VehiclePreset::Fullsize),
            Some(Ok(name)) => VehiclePreset::from_name(&name),
            Some(Err(_)) => None,
        };
        let range = steering_range.or_else(|| {
            car.map(|c| {
                let r = c.actuators().steering.range;
                (-r, r)
            })
        });
        let config = within_steering_range(preset, &overrides, config, range);
        let reference = match task {
            Some(task) => task_of(py, task)?,
            None => Reference::default(),
        };
        let params = match vehicle {
            Some(v) => params_of(py, v)?,
            None => drift_model::VehicleParams::fullsize(),
        };
        let vehicle = drift_model::Vehicle::new(params).map_err(|e| errors::model(py, &e))?;
        let (estimator, inner) = py
            .detach(|| {
                let controller = DriftController::new(config, vehicle, reference)?;
                Ok((
                    StateEstimator::new(controller.estimator(), vehicle)?,
                    controller,
                ))
            })
            .map_err(|e| errors::control(py, &e))?;
        Ok(Self {
            estimator,
            inner,
            last: None,
        })
    }

    /// The configuration in use, as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, self.inner.config())?)
    }

    /// Control period T [s].
    #[getter]
    fn period(&self) -> f64 {
        self.inner.config().period
    }

    /// A motion-capture pose observed at `t` [s]: x, y [m], yaw [rad].
    fn observe_pose(&mut self, t: f64, x: f64, y: f64, yaw: f64) {
        self.estimator
            .observe(&Observation::Pose(PoseObservation { t, x, y, yaw }));
    }

    /// An IMU yaw rate [rad/s] observed at `t` [s].
    fn observe_yaw_rate(&mut self, t: f64, yaw_rate: f64) {
        self.estimator
            .observe(&Observation::YawRate(YawRateObservation { t, yaw_rate }));
    }

    /// One control step at `t` [s] (the task's time too) on the Kalman estimate: `(steering
    /// [rad], wheel_speed [rad/s])`, plus the telemetry dict as a third element when
    /// `telemetry=True`.
    #[pyo3(signature = (t, *, telemetry = false))]
    fn step(&mut self, py: Python<'_>, t: f64, telemetry: bool) -> PyResult<Py<PyAny>> {
        let output = self.inner.step_through(&mut self.estimator, t, None);
        self.finish(py, output, telemetry)
    }

    /// One control step at `t` [s] on a given state [x, y, yaw, vx, vy, yaw_rate] (for
    /// example the true state in simulation); returns like `step`.
    #[pyo3(signature = (t, state, *, telemetry = false))]
    fn step_with_state(
        &mut self,
        py: Python<'_>,
        t: f64,
        state: &Bound<'_, PyAny>,
        telemetry: bool,
    ) -> PyResult<Py<PyAny>> {
        let state = VehicleState::from_array(state_of(state)?);
        let output = self
            .inner
            .step_through(&mut self.estimator, t, Some(&state));
        self.finish(py, output, telemetry)
    }

    /// The telemetry of the last step as a dict (None before the first step).
    #[getter]
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.last
            .map(|o| pythonize::pythonize(py, &o.telemetry))
            .transpose()
            .map_err(Into::into)
    }
}

impl Controller {
    /// Keeps `output` as the last step's and returns it like `step`.
    fn finish(&mut self, py: Python<'_>, output: Output, telemetry: bool) -> PyResult<Py<PyAny>> {
        self.last = Some(output);
        let (steering, wheel_speed) = (output.command.steering, output.command.wheel_speed);
        if telemetry {
            let t = pythonize::pythonize(py, &output.telemetry)?;
            (steering, wheel_speed, t).into_py_any(py)
        } else {
            (steering, wheel_speed).into_py_any(py)
        }
    }
}

/// The preset named `preset`, the table of `config` (None, a dict or TOML text) and the
/// preset with that table merged over it.
fn config_of(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    preset: &str,
) -> PyResult<(ControllerPreset, toml::Table, ControllerConfig)> {
    let (preset, base) = match preset {
        "default" => (ControllerPreset::Default, ControllerConfig::default()),
        "reference" => (ControllerPreset::Reference, ControllerConfig::reference()),
        "paper" => (ControllerPreset::Paper, ControllerConfig::paper()),
        other => {
            return Err(errors::parameter(
                py,
                &format!(
                    "unknown controller preset `{other}`: expected \"default\", \"reference\" or \"paper\""
                ),
                Some("preset"),
                None,
            ));
        }
    };
    let Some(config) = config else {
        return Ok((preset, toml::Table::new(), base));
    };
    let invalid = |what: String| errors::parameter(py, &format!("config: {what}"), None, None);
    let update = table_of(py, config, "config")?;
    if let Some(key) = task_key(&update) {
        return Err(errors::parameter(
            py,
            &format!(
                "config: `outer.{key}` cannot apply: the {key} is the task's, not the \
                 controller's; pass it in `task` (`Controller(task={{\"{key}\": ...}})`)"
            ),
            Some(key),
            None,
        ));
    }
    let mut value = toml::Value::try_from(&base).map_err(|e| invalid(e.to_string()))?;
    merge(&mut value, &toml::Value::Table(update.clone()));
    let config = value
        .try_into::<ControllerConfig>()
        .map_err(|e| invalid(e.message().trim().to_owned()))?;
    Ok((preset, update, config))
}

/// The reference of a dict or TOML text of a scenario's `[task]` table (a circle, a
/// figure-eight or a path).
fn task_of(py: Python<'_>, task: &Bound<'_, PyAny>) -> PyResult<Reference> {
    let invalid = |what: String| errors::parameter(py, &format!("task: {what}"), None, None);
    let table = table_of(py, task, "task")?;
    let task: Task = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| invalid(e.message().trim().to_owned()))?;
    task.reference().map_err(|e| match e {
        TaskError::Invalid(e) => errors::control(py, &e),
        TaskError::Key(_, message) => invalid(message),
    })
}

/// The table of `value` (TOML text or a dict), the argument `name` (which prefixes the
/// messages).
fn table_of(py: Python<'_>, value: &Bound<'_, PyAny>, name: &str) -> PyResult<toml::Table> {
    let invalid = |what: String| errors::parameter(py, &format!("{name}: {what}"), None, None);
    if let Ok(text) = value.cast::<PyString>() {
        text.to_str()?
            .parse::<toml::Table>()
            .map_err(|e| invalid(e.message().trim().to_owned()))
    } else if value.cast::<PyDict>().is_ok() {
        pythonize::depythonize(value).map_err(|e| invalid(e.to_string()))
    } else {
        Err(PyTypeError::new_err(format!(
            "{name} must be None, a dict or a TOML string"
        )))
    }
}
