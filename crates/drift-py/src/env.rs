//! `EnvBatch`: N episodes of `drift_sim::env`, stepped in one call without the GIL, and the
//! scenarios the registered Gymnasium environments use.

use drift_sim::env::{ActionMode, Car, Env, EnvParams, OBSERVATION_SIZE, Observation, Transition};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::matrix_of;
use crate::errors;
use crate::parallel::{pool, share};
use crate::sim::Source;

/// Cars per worker task of `EnvBatch.step` (a few hundred ns of work per car; waking the pool
/// costs a few microseconds).
const CARS_PER_TASK: usize = 64;

/// The scenarios of the registered environments: (name, TOML text of `scenarios/`). They are read
/// through `crates/drift-py/scenarios`, a link to the repository's `scenarios/` inside the
/// package, so that the source distribution carries them.
const BUILTIN: [(&str, &str); 4] = [
    (
        "fixed_circle",
        include_str!("../scenarios/fixed_circle_ideal.toml"),
    ),
    (
        "moving_center",
        include_str!("../scenarios/moving_center_ideal.toml"),
    ),
    (
        "loss_of_grip",
        include_str!("../scenarios/varying_interaction_ideal.toml"),
    ),
    (
        "figure_eight",
        include_str!("../scenarios/figure_eight.toml"),
    ),
];

/// The TOML text of a scenario shipped with the package: "fixed_circle"
/// (`scenarios/fixed_circle_ideal.toml`), "moving_center" (`moving_center_ideal.toml`),
/// "loss_of_grip" (`varying_interaction_ideal.toml`, snow to ice at 200 s) or "figure_eight"
/// (`figure_eight.toml`, 2 × R 10 m on snow).
#[pyfunction]
pub fn builtin_scenario(py: Python<'_>, name: &str) -> PyResult<&'static str> {
    BUILTIN
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| {
            errors::parameter(
                py,
                &format!(
                    "unknown scenario `{name}`: expected \"fixed_circle\", \"moving_center\", \
                     \"loss_of_grip\" or \"figure_eight\""
                ),
                Some("name"),
                None,
            )
        })
}

/// N episodes of a scenario's task (a circle or a path) (the rules are `drift_sim::env`'s, documented in
/// `drift_rc/env.py`): `reset` and `step` write into arrays the caller owns.
#[pyclass(module = "drift_rc._native")]
pub struct EnvBatch {
    env: Env,
    cars: Vec<Car>,
    autoreset: Autoreset,
}

/// When a car whose episode ended starts its next one (Gymnasium's autoreset modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Autoreset {
    /// Never: the caller resets.
    Off,
    /// In the car's next step, whose action is ignored (reward 0, no flags).
    NextStep,
    /// In the same step: its last observation goes to `final_obs`, the new episode's first
    /// into `obs`.
    SameStep,
}

/// The rows of one task of `step`; the final observations only in the same-step mode.
type Rows<'a> = (
    &'a mut [Car],
    &'a [[f64; 2]],
    &'a mut [Observation],
    &'a mut [f64],
    &'a mut [bool],
    &'a mut [bool],
    Option<&'a mut [Observation]>,
);

#[pymethods]
impl EnvBatch {
    /// `num_envs` cars on `scenario` (a path or TOML text, as `simulate` reads it); the other
    /// arguments are the fields of `drift_sim::env::EnvParams` (None: the scenario's default).
    /// `autoreset` is Gymnasium's mode of resetting a car whose episode ended: False (never),
    /// True or "next_step" (in its next step, whose action is ignored), or "same_step" (in the
    /// step that ended it: `step` then needs `final_obs`). Cars start unseeded (seed 0): call
    /// `reset` first.
    #[new]
    #[pyo3(signature = (scenario, num_envs, *, mode = "direct", max_steps = None,
                        max_distance_ratio = 3.0, spin_out_sideslip = 1.75,
                        spin_out_speed = 1.0, initial_noise = 0.1, steering_limit = None,
                        wheel_speed_limits = None, residual_scale = None, autoreset = None))]
    #[expect(clippy::too_many_arguments, reason = "one keyword per parameter")]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        num_envs: usize,
        mode: &str,
        max_steps: Option<u64>,
        max_distance_ratio: f64,
        spin_out_sideslip: f64,
        spin_out_speed: f64,
        initial_noise: f64,
        steering_limit: Option<f64>,
        wheel_speed_limits: Option<[f64; 2]>,
        residual_scale: Option<[f64; 2]>,
        autoreset: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let autoreset = match autoreset.map(|a| (a, a.extract::<bool>())) {
            None | Some((_, Ok(false))) => Autoreset::Off,
            Some((_, Ok(true))) => Autoreset::NextStep,
            Some((autoreset, Err(_))) => match autoreset.extract::<String>().as_deref() {
                Ok("next_step") => Autoreset::NextStep,
                Ok("same_step") => Autoreset::SameStep,
                _ => {
                    return Err(errors::parameter(
                        py,
                        &format!(
                            "`autoreset` = {autoreset}: expected False, True, \"next_step\" or \
                             \"same_step\""
                        ),
                        Some("autoreset"),
                        None,
                    ));
                }
            },
        };
        let mode = match mode {
            "direct" => ActionMode::Direct,
            "residual" => ActionMode::Residual,
            other => {
                return Err(errors::parameter(
                    py,
                    &format!("unknown mode `{other}`: expected \"direct\" or \"residual\""),
                    Some("mode"),
                    None,
                ));
            }
        };
        if num_envs == 0 {
            return Err(errors::parameter(
                py,
                "`num_envs` = 0: must be >= 1",
                Some("num_envs"),
                Some(0.0),
            ));
        }
        let params = EnvParams {
            mode,
            max_steps,
            max_distance_ratio,
            spin_out_sideslip,
            spin_out_speed,
            initial_noise,
            steering_limit,
            wheel_speed_limits,
            residual_scale,
        };
        let source = Source::of(scenario)?;
        let scenario = py
            .detach(|| source.load())
            .map_err(|e| errors::scenario(py, &e))?;
        let env = py
            .detach(|| Env::new(&scenario, &params))
            .map_err(|e| errors::sim(py, &e))?;
        let cars = (0..num_envs).map(|_| env.car(0)).collect();
        Ok(Self {
            env,
            cars,
            autoreset,
        })
    }

    /// Number of cars N.
    #[getter]
    fn num_envs(&self) -> usize {
        self.cars.len()
    }

    /// Values in one observation.
    #[classattr]
    fn observation_size() -> usize {
        OBSERVATION_SIZE
    }

    /// The smallest commands [steering [rad], wheel speed [rad/s]].
    #[getter]
    fn command_low(&self) -> [f64; 2] {
        self.env.command_low()
    }

    /// The largest commands [steering [rad], wheel speed [rad/s]].
    #[getter]
    fn command_high(&self) -> [f64; 2] {
        self.env.command_high()
    }

    /// What a residual action of 1 adds [rad, rad/s].
    #[getter]
    fn residual_scale(&self) -> [f64; 2] {
        self.env.residual_scale()
    }

    /// The observation space's bounds (low, high), 9 values each (see `drift_rc.env`).
    #[getter]
    fn observation_bounds(&self) -> ([f64; OBSERVATION_SIZE], [f64; OBSERVATION_SIZE]) {
        self.env.observation_bounds()
    }

    /// Steps of an episode before truncation.
    #[getter]
    fn max_steps(&self) -> u64 {
        self.env.max_steps()
    }

    /// Time of one step [s] (the scenario's control period).
    #[getter]
    fn period(&self) -> f64 {
        self.env.period()
    }

    /// Starts an episode of every car, writing the first observations into `obs` (N, 9),
    /// float64, C-contiguous. `seeds` (None, or N ints or Nones) reseeds each car's generator;
    /// a car without a seed continues its stream.
    #[pyo3(signature = (obs, seeds = None))]
    fn reset(
        &mut self,
        obs: &Bound<'_, PyArray2<f64>>,
        seeds: Option<Vec<Option<u64>>>,
    ) -> PyResult<()> {
        let n = self.cars.len();
        let seeds = seeds.unwrap_or_else(|| vec![None; n]);
        if seeds.len() != n {
            return Err(PyValueError::new_err(format!(
                "seeds must have {n} entries (one per car), got {}",
                seeds.len()
            )));
        }
        shape_of(obs.shape(), &[n, OBSERVATION_SIZE], "obs")?;
        let mut obs = obs.try_readwrite().map_err(not_writable("obs"))?;
        let obs = rows_of(obs.as_slice_mut(), "obs", n)?;
        for ((car, seed), o) in self.cars.iter_mut().zip(seeds).zip(obs) {
            self.env.reset(car, seed, o);
        }
        Ok(())
    }

    /// One step of every car under `actions` (N, 2) in [-1, 1], writing into `obs` (N, 9)
    /// float64, `rewards` (N,) float64, `terminated` and `truncated` (N,) bool, all
    /// C-contiguous; in the same-step autoreset mode, the last observation of a car whose
    /// episode ended into its row of `final_obs` (N, 9) (other rows untouched), and the first of
    /// its next episode into `obs`. Runs without the GIL, on every core for N >= 128.
    #[pyo3(signature = (actions, obs, rewards, terminated, truncated, final_obs = None))]
    #[expect(clippy::too_many_arguments, reason = "one array per output")]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyArray2<f64>>,
        rewards: &Bound<'_, PyArray1<f64>>,
        terminated: &Bound<'_, PyArray1<bool>>,
        truncated: &Bound<'_, PyArray1<bool>>,
        final_obs: Option<&Bound<'_, PyArray2<f64>>>,
    ) -> PyResult<()> {
        let same_step = self.autoreset == Autoreset::SameStep;
        if same_step != final_obs.is_some() {
            return Err(PyValueError::new_err(if same_step {
                "the same-step autoreset writes final observations: pass `final_obs` (N, 9)"
            } else {
                "`final_obs` is written only in the same-step autoreset mode"
            }));
        }
        let n = self.cars.len();
        let actions = matrix_of(actions, "actions", 2)?;
        let actions = actions.readonly();
        let actions = actions.as_array();
        let actions = actions.as_standard_layout();
        shape_of(obs.shape(), &[n, OBSERVATION_SIZE], "obs")?;
        for (array, name) in [
            (rewards.shape(), "rewards"),
            (terminated.shape(), "terminated"),
            (truncated.shape(), "truncated"),
        ] {
            shape_of(array, &[n], name)?;
        }
        let mut obs = obs.try_readwrite().map_err(not_writable("obs"))?;
        let mut rewards = rewards.try_readwrite().map_err(not_writable("rewards"))?;
        let mut terminated = terminated
            .try_readwrite()
            .map_err(not_writable("terminated"))?;
        let mut truncated = truncated
            .try_readwrite()
            .map_err(not_writable("truncated"))?;
        if let Some(f) = final_obs {
            shape_of(f.shape(), &[n, OBSERVATION_SIZE], "final_obs")?;
        }
        let mut final_obs = final_obs
            .map(|f| f.try_readwrite().map_err(not_writable("final_obs")))
            .transpose()?;
        let actions = actions
            .as_slice()
            .map(|a| a.as_chunks::<2>().0)
            .filter(|a| a.len() == n)
            .ok_or_else(|| wrong_shape("actions", n, "(N, 2)"))?;
        let obs = rows_of(obs.as_slice_mut(), "obs", n)?;
        let rewards = flat_of(rewards.as_slice_mut(), "rewards", n)?;
        let terminated = flat_of(terminated.as_slice_mut(), "terminated", n)?;
        let truncated = flat_of(truncated.as_slice_mut(), "truncated", n)?;
        let final_obs = final_obs
            .as_mut()
            .map(|f| rows_of(f.as_slice_mut(), "final_obs", n))
            .transpose()?;
        let (env, next_step) = (&self.env, self.autoreset == Autoreset::NextStep);
        let kernel = |(cars, actions, obs, rewards, terminated, truncated, final_obs): Rows<'_>| {
            let mut out = vec![Transition::default(); cars.len()];
            env.step_many(cars, actions, next_step, obs, &mut out);
            for (i, t) in out.iter().enumerate() {
                rewards[i] = t.reward;
                terminated[i] = t.terminated;
                truncated[i] = t.truncated;
            }
            // The same-step autoreset: as `DriftEnv.reset()` after the episode's last step.
            if let Some(final_obs) = final_obs {
                for (i, t) in out.iter().enumerate() {
                    if t.terminated || t.truncated {
                        final_obs[i] = obs[i];
                        env.reset(&mut cars[i], None, &mut obs[i]);
                    }
                }
            }
        };
        let cars = &mut self.cars;
        py.detach(|| {
            let pool = if n < 2 * CARS_PER_TASK {
                None
            } else {
                pool::get()
            };
            let all: Rows<'_> = (
                cars, actions, obs, rewards, terminated, truncated, final_obs,
            );
            match pool {
                Some(pool) => share(&pool, split(all), &kernel),
                None => kernel(all),
            }
        });
        Ok(())
    }

    /// The cars' states (N, 6): [x, y, yaw, vx, vy, yaw_rate] (world frame).
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .cars
            .iter()
            .map(|c| c.state().to_array().to_vec())
            .collect();
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    /// The circle each car is to drift on now (N, 3): centre x, y [m] and radius [m] (on a
    /// path the osculating circle at the car's projection).
    fn circles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .cars
            .iter()
            .map(|c| {
                let ([x, y], r) = self.env.circle(c);
                vec![x, y, r]
            })
            .collect();
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    /// Steps taken in each car's episode.
    fn steps(&self) -> Vec<u64> {
        self.cars.iter().map(Car::steps).collect()
    }
}

/// `all` in tasks of [`CARS_PER_TASK`] cars.
fn split(all: Rows<'_>) -> Vec<Rows<'_>> {
    let (cars, actions, obs, rewards, terminated, truncated, final_obs) = all;
    let mut finals = final_obs.map(|f| f.chunks_mut(CARS_PER_TASK));
    cars.chunks_mut(CARS_PER_TASK)
        .zip(actions.chunks(CARS_PER_TASK))
        .zip(obs.chunks_mut(CARS_PER_TASK))
        .zip(rewards.chunks_mut(CARS_PER_TASK))
        .zip(terminated.chunks_mut(CARS_PER_TASK))
        .zip(truncated.chunks_mut(CARS_PER_TASK))
        .map(|(((((c, a), o), r), te), tr)| {
            let f = finals.as_mut().and_then(Iterator::next);
            (c, a, o, r, te, tr, f)
        })
        .collect()
}

/// The rows of a contiguous (n, 9) array.
fn rows_of<'a>(
    values: Result<&'a mut [f64], numpy::NotContiguousError>,
    name: &str,
    n: usize,
) -> PyResult<&'a mut [Observation]> {
    values
        .ok()
        .map(|v| v.as_chunks_mut::<OBSERVATION_SIZE>())
        .filter(|(rows, rest)| rows.len() == n && rest.is_empty())
        .map(|(rows, _)| rows)
        .ok_or_else(|| wrong_shape(name, n, "(N, 9)"))
}

/// The values of a contiguous (n,) array.
fn flat_of<'a, T>(
    values: Result<&'a mut [T], numpy::NotContiguousError>,
    name: &str,
    n: usize,
) -> PyResult<&'a mut [T]> {
    values
        .ok()
        .filter(|v| v.len() == n)
        .ok_or_else(|| wrong_shape(name, n, "(N,)"))
}

/// Checks that an array of `name` has the shape `expected`.
fn shape_of(shape: &[usize], expected: &[usize], name: &str) -> PyResult<()> {
    if shape == expected {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{name} must have shape {expected:?}, got shape {shape:?}"
        )))
    }
}

fn wrong_shape(name: &str, n: usize, shape: &str) -> PyErr {
    PyValueError::new_err(format!(
        "{name} must be a C-contiguous array of shape {shape}, N = {n}"
    ))
}

fn not_writable(name: &str) -> impl FnOnce(numpy::BorrowError) -> PyErr + '_ {
    move |e| PyValueError::new_err(format!("{name} must be a writable array: {e}"))
}
