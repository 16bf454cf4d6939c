//! `VehicleParams`, `Tire`, `Vehicle` and `drift_equilibria`: wrappers of `drift_model`.

use drift_io::scenario::VehiclePreset;
use drift_model::{Actuation, Rk4, TireModel, TireParams, VehicleState};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::{matrix_of, state_of};
use crate::errors;
use crate::parallel::{pool, share};

/// Physical parameters of the bicycle model, SI units (a frozen value).
#[pyclass(module = "drift_rc._native", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    pub inner: drift_model::VehicleParams,
}

#[pymethods]
impl VehicleParams {
    /// Parameters from every field (keyword-only); validated.
    #[new]
    #[pyo3(signature = (*, mass, yaw_inertia, lf, lr, wheel_radius_front, wheel_radius_rear,
                        cg_height, gravity, slip_speed_floor = 0.1))]
    #[expect(clippy::too_many_arguments, reason = "one keyword per field")]
    fn new(
        py: Python<'_>,
        mass: f64,
        yaw_inertia: f64,
        lf: f64,
        lr: f64,
        wheel_radius_front: f64,
        wheel_radius_rear: f64,
        cg_height: f64,
        gravity: f64,
        slip_speed_floor: f64,
    ) -> PyResult<Self> {
        Self::checked(
            py,
            drift_model::VehicleParams {
                mass,
                yaw_inertia,
                lf,
                lr,
                wheel_radius_front,
                wheel_radius_rear,
                cg_height,
                gravity,
                slip_speed_floor,
            },
        )
    }

    /// The authors' full-size simulation car (m 2220 kg, l_f 1.446 m, l_r 1.408 m, r 0.33 m).
    #[staticmethod]
    fn fullsize() -> Self {
        Self {
            inner: drift_model::VehicleParams::fullsize(),
        }
    }

    /// A 1/10 four-wheel-drive car like the paper's platform (m 3.74 kg, r 0.05 m).
    #[staticmethod]
    fn rc10() -> Self {
        Self {
            inner: drift_model::VehicleParams::rc10(),
        }
    }

    /// A 1/5-scale rear-biased car (m 9.5 kg, r 0.085 m) whose larger drifts are open-loop
    /// unstable on asphalt.
    #[staticmethod]
    fn rc5() -> Self {
        Self {
            inner: drift_model::VehicleParams::rc5(),
        }
    }

    /// Parameters from a dict with every field (`slip_speed_floor` optional); unknown keys
    /// are errors.
    #[staticmethod]
    fn from_dict(py: Python<'_>, params: &Bound<'_, PyDict>) -> PyResult<Self> {
        let inner = pythonize::depythonize(params.as_any())
            .map_err(|e| errors::parameter(py, &format!("vehicle params: {e}"), None, None))?;
        Self::checked(py, inner)
    }

    /// Every field as a dict (the inverse of `from_dict`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner)?)
    }

    /// Mass m [kg].
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass
    }
    /// Yaw moment of inertia I_z [kg m²].
    #[getter]
    fn yaw_inertia(&self) -> f64 {
        self.inner.yaw_inertia
    }
    /// Centre of gravity to front axle l_f [m].
    #[getter]
    fn lf(&self) -> f64 {
        self.inner.lf
    }
    /// Centre of gravity to rear axle l_r [m].
    #[getter]
    fn lr(&self) -> f64 {
        self.inner.lr
    }
    /// Front wheel radius [m].
    #[getter]
    fn wheel_radius_front(&self) -> f64 {
        self.inner.wheel_radius_front
    }
    /// Rear wheel radius [m].
    #[getter]
    fn wheel_radius_rear(&self) -> f64 {
        self.inner.wheel_radius_rear
    }
    /// Height of the centre of gravity h [m].
    #[getter]
    fn cg_height(&self) -> f64 {
        self.inner.cg_height
    }
    /// Gravitational acceleration g [m/s²].
    #[getter]
    fn gravity(&self) -> f64 {
        self.inner.gravity
    }
    /// Low-speed floor of the wheel surface speed in the slip denominators [m/s].
    #[getter]
    fn slip_speed_floor(&self) -> f64 {
        self.inner.slip_speed_floor
    }
    /// Wheelbase l_f + l_r [m].
    #[getter]
    fn wheelbase(&self) -> f64 {
        self.inner.wheelbase()
    }

    fn __repr__(&self) -> String {
        let p = &self.inner;
        format!(
            "VehicleParams(mass={}, yaw_inertia={}, lf={}, lr={}, wheel_radius_front={}, \
             wheel_radius_rear={}, cg_height={}, gravity={}, slip_speed_floor={})",
            p.mass,
            p.yaw_inertia,
            p.lf,
            p.lr,
            p.wheel_radius_front,
            p.wheel_radius_rear,
            p.cg_height,
            p.gravity,
            p.slip_speed_floor
        )
    }
}

impl VehicleParams {
    fn checked(py: Python<'_>, inner: drift_model::VehicleParams) -> PyResult<Self> {
        inner.validate().map_err(|e| errors::model(py, &e))?;
        Ok(Self { inner })
    }
}

/// A vehicle from a `VehicleParams`, a preset name (`"fullsize"`, `"rc10"`) or a dict.
pub fn params_of(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<drift_model::VehicleParams> {
    if let Ok(p) = obj.cast::<VehicleParams>() {
        return Ok(p.get().inner);
    }
    if let Ok(name) = obj.extract::<String>() {
        return match VehiclePreset::from_name(&name) {
            Some(preset) => Ok(preset.params()),
            None => Err(errors::parameter(
                py,
                &format!(
                    "unknown vehicle preset `{name}`: expected \"fullsize\", \"rc10\" or \"rc5\""
                ),
                Some("vehicle"),
                None,
            )),
        };
    }
    if let Ok(dict) = obj.cast::<PyDict>() {
        return Ok(VehicleParams::from_dict(py, dict)?.inner);
    }
    Err(pyo3::exceptions::PyTypeError::new_err(
        "vehicle must be a VehicleParams, \"fullsize\", \"rc10\" or a dict of parameters",
    ))
}

/// A tire–ground friction model (a frozen value): the Pacejka magic formula or constant μ.
#[pyclass(module = "drift_rc._native", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct Tire {
    pub inner: TireModel,
}

#[pymethods]
impl Tire {
    /// The authors' snow tire: Pacejka B 5, C 2, D 0.3.
    #[staticmethod]
    fn snow() -> Self {
        Self {
            inner: TireParams::SNOW.into(),
        }
    }

    /// The authors' ice tire: Pacejka B 4, C 2, D 0.15.
    #[staticmethod]
    fn ice() -> Self {
        Self {
            inner: TireParams::ICE.into(),
        }
    }

    /// A 1/10 drift tire on a smooth indoor floor: Pacejka B 6, C 2, D 0.4.
    #[staticmethod]
    fn rc_floor() -> Self {
        Self {
            inner: TireParams::RC_FLOOR.into(),
        }
    }

    /// Rubber on dry asphalt (the rc5 car's): Pacejka B 10, C 1.9, D 0.8.
    #[staticmethod]
    fn asphalt() -> Self {
        Self {
            inner: TireParams::ASPHALT.into(),
        }
    }

    /// The magic formula μ(s) = D sin(C atan(B s)); validated (finite, positive, C ≤ 2).
    #[staticmethod]
    fn pacejka(py: Python<'_>, b: f64, c: f64, d: f64) -> PyResult<Self> {
        Self::checked(py, TireModel::Pacejka(TireParams { b, c, d }))
    }

    /// Constant (Coulomb) friction μ; validated (finite, positive).
    #[staticmethod]
    fn constant(py: Python<'_>, mu: f64) -> PyResult<Self> {
        Self::checked(py, TireModel::Constant { mu })
    }

    /// A tire from its dict form: `{"kind": "pacejka", "b": .., "c": .., "d": ..}` or
    /// `{"kind": "constant", "mu": ..}`.
    #[staticmethod]
    fn from_dict(py: Python<'_>, tire: &Bound<'_, PyDict>) -> PyResult<Self> {
        let inner = pythonize::depythonize(tire.as_any())
            .map_err(|e| errors::parameter(py, &format!("tire: {e}"), Some("tire"), None))?;
        Self::checked(py, inner)
    }

    /// The dict form (see `from_dict`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(pythonize::pythonize(py, &self.inner)?)
    }

    /// The largest friction coefficient the model produces [-]: D, or μ.
    #[getter]
    fn peak(&self) -> f64 {
        self.inner.peak()
    }

    /// The friction coefficient magnitude at combined slip `slip` ≥ 0 [-].
    fn coefficient(&self, slip: f64) -> f64 {
        self.inner.coefficient(slip)
    }

    fn __repr__(&self) -> String {
        match self.inner {
            TireModel::Pacejka(p) => format!("Tire.pacejka(b={}, c={}, d={})", p.b, p.c, p.d),
            TireModel::Constant { mu } => format!("Tire.constant(mu={mu})"),
        }
    }
}

impl Tire {
    fn checked(py: Python<'_>, inner: TireModel) -> PyResult<Self> {
        inner.validate().map_err(|e| errors::model(py, &e))?;
        Ok(Self { inner })
    }
}

/// A tire from a `Tire` or a preset name (`"snow"`, `"ice"`, `"rc_floor"`).
pub fn tire_of(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<TireModel> {
    if let Ok(t) = obj.cast::<Tire>() {
        return Ok(t.get().inner);
    }
    match obj.extract::<String>()?.as_str() {
        "snow" => Ok(TireParams::SNOW.into()),
        "ice" => Ok(TireParams::ICE.into()),
        "rc_floor" => Ok(TireParams::RC_FLOOR.into()),
        "asphalt" => Ok(TireParams::ASPHALT.into()),
        other => Err(errors::parameter(
            py,
            &format!(
                "unknown tire `{other}`: expected \"snow\", \"ice\", \"rc_floor\", \"asphalt\" \
                 or a Tire"
            ),
            Some("tire"),
            None,
        )),
    }
}

/// The bicycle model of one car (`drift_model::Vehicle`).
#[pyclass(module = "drift_rc._native", frozen)]
#[derive(Debug, Clone)]
pub struct Vehicle {
    inner: drift_model::Vehicle,
}

#[pymethods]
impl Vehicle {
    /// A car from a `VehicleParams`, a preset name or a dict of parameters.
    #[new]
    #[pyo3(signature = (params = None))]
    fn new(py: Python<'_>, params: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let params = match params {
            Some(p) => params_of(py, p)?,
            None => drift_model::VehicleParams::fullsize(),
        };
        let inner = drift_model::Vehicle::new(params).map_err(|e| errors::model(py, &e))?;
        Ok(Self { inner })
    }

    /// The car's parameters.
    #[getter]
    fn params(&self) -> VehicleParams {
        VehicleParams {
            inner: *self.inner.params(),
        }
    }

    /// Checks that `tire` may be used with this car (raises `ParameterError` otherwise).
    fn check_tire(&self, py: Python<'_>, tire: &Bound<'_, PyAny>) -> PyResult<()> {
        self.tire(py, tire).map(|_| ())
    }

    /// The state derivative [ẋ, ẏ, ψ̇, ẍ, ÿ, ψ̈] of one state [x, y, ψ, ẋ, ẏ, ψ̇].
    #[pyo3(signature = (state, steering, wheel_speed, *, tire))]
    fn derivative<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        steering: f64,
        wheel_speed: f64,
        tire: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let tire = self.tire(py, tire)?;
        let state = VehicleState::from_array(state_of(state)?);
        let input = Actuation {
            steering,
            wheel_speed,
        };
        let d = self.inner.derivative(&state, &input, &tire).to_array();
        Ok(PyArray1::from_slice(py, &d))
    }

    /// One RK4 step of `dt` [s] in `substeps` substeps with the inputs held.
    #[pyo3(signature = (state, steering, wheel_speed, *, tire, dt, substeps = 1))]
    #[expect(clippy::too_many_arguments, reason = "mirrors step_batch")]
    fn step<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        steering: f64,
        wheel_speed: f64,
        tire: &Bound<'py, PyAny>,
        dt: f64,
        substeps: u32,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let tire = self.tire(py, tire)?;
        let rk4 = Rk4::new(dt, substeps).map_err(|e| errors::model(py, &e))?;
        let state = VehicleState::from_array(state_of(state)?);
        let input = Actuation {
            steering,
            wheel_speed,
        };
        let next = self.inner.step(&state, &input, &tire, &rk4).to_array();
        Ok(PyArray1::from_slice(py, &next))
    }

    /// Derivatives of N states (N, 6) under N inputs (N, 2) = [steering, wheel_speed]: an
    /// (N, 6) float64 array. Runs without the GIL, on every core for N ≥ 1024, and reads
    /// C-contiguous float64 input in place.
    #[pyo3(signature = (states, inputs, *, tire))]
    fn derivative_batch<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
        inputs: &Bound<'py, PyAny>,
        tire: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let tire = self.tire(py, tire)?;
        let vehicle = &self.inner;
        batch(
            py,
            states,
            inputs,
            DERIVATIVE_ROWS_PER_TASK,
            |(s, u, out)| {
                vehicle.derivative_batch(s, u, &tire, out);
            },
        )
    }

    /// One RK4 step (`dt` [s], `substeps`) of N states (N, 6) under N held inputs (N, 2): an
    /// (N, 6) float64 array, equal bit for bit to `step` row by row. Runs without the GIL, on
    /// every core for N ≥ 256, and reads C-contiguous float64 input in place.
    #[pyo3(signature = (states, inputs, *, tire, dt, substeps = 1))]
    fn step_batch<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
        inputs: &Bound<'py, PyAny>,
        tire: &Bound<'py, PyAny>,
        dt: f64,
        substeps: u32,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let tire = self.tire(py, tire)?;
        let rk4 = Rk4::new(dt, substeps).map_err(|e| errors::model(py, &e))?;
        let vehicle = &self.inner;
        batch(py, states, inputs, STEP_ROWS_PER_TASK, |(s, u, out)| {
            vehicle.step_batch(s, u, &tire, &rk4, out);
        })
    }

    /// Every counter-clockwise drift equilibrium on a circle of `radius` [m] at `sideslip`
    /// [rad], as dicts (radius, sideslip, speed, steering, wheel_speed, eigenvalues, residual,
    /// yaw_rate, stable). Runs without the GIL.
    #[pyo3(signature = (radius, sideslip, *, tire))]
    fn drift_equilibria<'py>(
        &self,
        py: Python<'py>,
        radius: f64,
        sideslip: f64,
        tire: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyList>> {
        let tire = self.tire(py, tire)?;
        let vehicle = &self.inner;
        let found = py
            .detach(|| vehicle.drift_equilibria(radius, sideslip, &tire))
            .map_err(|e| errors::model(py, &e))?;
        let list = PyList::empty(py);
        for eq in &found {
            let dict = pythonize::pythonize(py, eq)?.cast_into::<PyDict>()?;
            dict.set_item("yaw_rate", eq.yaw_rate())?;
            dict.set_item("stable", eq.is_stable())?;
            list.append(dict)?;
        }
        Ok(list)
    }

    fn __repr__(&self) -> String {
        format!(
            "Vehicle({})",
            VehicleParams {
                inner: *self.inner.params()
            }
            .__repr__()
        )
    }
}

impl Vehicle {
    /// The tire of `obj`, checked against this car.
    fn tire(&self, py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<TireModel> {
        let tire = tire_of(py, obj)?;
        self.inner
            .check_tire(&tire)
            .map_err(|e| errors::model(py, &e))?;
        Ok(tire)
    }
}

/// Rows per worker task of `step_batch` (~75 ns of work per row on one core; waking the pool
/// costs a few microseconds).
const STEP_ROWS_PER_TASK: usize = 128;
/// Rows per worker task of `derivative_batch` (~25 ns per row).
const DERIVATIVE_ROWS_PER_TASK: usize = 512;

/// Rows of a batch: states (6 values each), inputs (2) and results (6).
type Rows<'a> = (&'a [[f64; 6]], &'a [[f64; 2]], &'a mut [[f64; 6]]);

/// Applies `kernel` to the rows of `states` (N, 6) and `inputs` (N, 2) without the GIL, into a
/// new (N, 6) array: `kernel(states, inputs, out)` gets matching runs of rows. Batches of
/// `2 * rows_per_task` rows or more are split into tasks of `rows_per_task` rows and shared
/// with the worker pool ([`share`](crate::parallel::share)). C-contiguous float64 input is read in place and the kernel
/// writes straight into the result; other layouts are copied once.
fn batch<'py>(
    py: Python<'py>,
    states: &Bound<'py, PyAny>,
    inputs: &Bound<'py, PyAny>,
    rows_per_task: usize,
    kernel: impl Fn(Rows<'_>) + Send + Sync,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let states = matrix_of(states, "states", 6)?;
    let inputs = matrix_of(inputs, "inputs", 2)?;
    let n = states.shape()[0];
    if inputs.shape()[0] != n {
        return Err(PyValueError::new_err(format!(
            "states and inputs must have the same number of rows, got {n} and {}",
            inputs.shape()[0]
        )));
    }
    let out = PyArray2::<f64>::zeros(py, [n, 6], false);
    {
        let states = states.readonly();
        let inputs = inputs.readonly();
        let mut result = out.readwrite();
        let (states, inputs) = (states.as_array(), inputs.as_array());
        let (states, inputs) = (states.as_standard_layout(), inputs.as_standard_layout());
        let (Some(states), Some(inputs), Ok(result)) =
            (states.as_slice(), inputs.as_slice(), result.as_slice_mut())
        else {
            return Err(errors::DriftError::new_err(
                "internal error: a standard-layout array is not contiguous",
            ));
        };
        let (states, inputs, result) = (
            states.as_chunks::<6>().0,
            inputs.as_chunks::<2>().0,
            result.as_chunks_mut::<6>().0,
        );
        py.detach(|| {
            let pool = if n < 2 * rows_per_task {
                None
            } else {
                pool::get()
            };
            if let Some(pool) = pool {
                let tasks = states
                    .chunks(rows_per_task)
                    .zip(inputs.chunks(rows_per_task))
                    .zip(result.chunks_mut(rows_per_task))
                    .map(|((s, u), o)| (s, u, o))
                    .collect();
                share(&pool, tasks, &kernel);
            } else {
                kernel((states, inputs, result));
            }
        });
    }
    Ok(out)
}

/// Every counter-clockwise drift equilibrium of `vehicle` (default the full-size car) on a
/// circle of `radius` [m] at `sideslip` [rad]; see `Vehicle.drift_equilibria`.
#[pyfunction]
#[pyo3(signature = (radius, sideslip, *, tire, vehicle = None))]
pub fn drift_equilibria<'py>(
    py: Python<'py>,
    radius: f64,
    sideslip: f64,
    tire: &Bound<'py, PyAny>,
    vehicle: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    Vehicle::new(py, vehicle)?.drift_equilibria(py, radius, sideslip, tire)
}
