//! `Controller`: the hierarchical drift controller of `drift_control`.

use drift_control::{
    ControllerConfig, DriftController, Estimate, Observation, Output, PoseObservation,
    StateEstimator, Target, YawRateObservation,
};
use drift_model::VehicleState;
use pyo3::IntoPyObjectExt;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use drift_io::scenario::merge;

use crate::convert::state_of;
use crate::errors;
use crate::model::params_of;

/// The drift controller: the state estimator (a Kalman filter on the observations, the curvature
/// and friction estimators; `drift_control::StateEstimator`) and the sideslip and curvature
/// loops and the outer loop on its estimate (`drift_control::DriftController`).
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
    /// or a dict). Building the feedforward table takes a few milliseconds, without the GIL.
    #[new]
    #[pyo3(signature = (config = None, *, preset = "default", vehicle = None))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        preset: &str,
        vehicle: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let config = config_of(py, config, preset)?;
        let params = match vehicle {
            Some(v) => params_of(py, v)?,
            None => drift_model::VehicleParams::fullsize(),
        };
        let vehicle = drift_model::Vehicle::new(params).map_err(|e| errors::model(py, &e))?;
        let (estimator, inner) = py
            .detach(|| {
                let estimator = StateEstimator::new(config.estimator(), vehicle)?;
                Ok((estimator, DriftController::new(config, vehicle)?))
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

    /// One control step at `t` [s] on the Kalman estimate: `(steering [rad], wheel_speed
    /// [rad/s])`, plus the telemetry dict as a third element when `telemetry=True`.
    #[pyo3(signature = (t, *, center = [0.0, 0.0], center_velocity = None, telemetry = false))]
    fn step(
        &mut self,
        py: Python<'_>,
        t: f64,
        center: [f64; 2],
        center_velocity: Option<[f64; 2]>,
        telemetry: bool,
    ) -> PyResult<Py<PyAny>> {
        let estimate = self.estimator.estimate(t);
        let target = Target {
            center,
            center_velocity,
        };
        self.finish(py, t, estimate.as_ref(), &target, telemetry)
    }

    /// One control step at `t` [s] on a given state [x, y, yaw, vx, vy, yaw_rate] (for
    /// example the true state in simulation); returns like `step`.
    #[pyo3(signature = (t, state, *, center = [0.0, 0.0], center_velocity = None, telemetry = false))]
    fn step_with_state(
        &mut self,
        py: Python<'_>,
        t: f64,
        state: &Bound<'_, PyAny>,
        center: [f64; 2],
        center_velocity: Option<[f64; 2]>,
        telemetry: bool,
    ) -> PyResult<Py<PyAny>> {
        let state = VehicleState::from_array(state_of(state)?);
        let estimate = self.estimator.estimate_with_state(t, &state);
        let target = Target {
            center,
            center_velocity,
        };
        self.finish(py, t, Some(&estimate), &target, telemetry)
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
    /// The controller's step at `t` [s] on `estimate` (stopped without one), its command handed
    /// back to the estimator; returns like `step`.
    fn finish(
        &mut self,
        py: Python<'_>,
        t: f64,
        estimate: Option<&Estimate>,
        target: &Target,
        telemetry: bool,
    ) -> PyResult<Py<PyAny>> {
        let output = estimate.map_or_else(|| Output::stopped(t), |e| self.inner.step(e, target));
        self.estimator.apply(&output.command);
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

/// The preset named `preset` with `config` (None, a dict or TOML text) merged over it.
fn config_of(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    preset: &str,
) -> PyResult<ControllerConfig> {
    let base = match preset {
        "default" => ControllerConfig::default(),
        "reference" => ControllerConfig::reference(),
        "paper" => ControllerConfig::paper(),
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
        return Ok(base);
    };
    let invalid = |what: String| errors::parameter(py, &format!("config: {what}"), None, None);
    let update: toml::Value = if let Ok(text) = config.cast::<PyString>() {
        toml::Value::Table(
            text.to_str()?
                .parse::<toml::Table>()
                .map_err(|e| invalid(e.message().trim().to_owned()))?,
        )
    } else if config.cast::<PyDict>().is_ok() {
        pythonize::depythonize(config).map_err(|e| invalid(e.to_string()))?
    } else {
        return Err(PyTypeError::new_err(
            "config must be None, a dict or a TOML string",
        ));
    };
    let mut value = toml::Value::try_from(&base).map_err(|e| invalid(e.to_string()))?;
    merge(&mut value, &update);
    value
        .try_into::<ControllerConfig>()
        .map_err(|e| invalid(e.message().trim().to_owned()))
}
