//! `identify`: `drift_identify`'s fit on a trace of NumPy arrays.

use drift_identify::{Identification, IdentifyParams, Log, NAMES, Prior};
use drift_io::trace::TraceRow;
use drift_model::{ActuatorModel, ActuatorParams, TireModel};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde::Deserialize as _;
use serde::de::value::{Error as ValueError, MapDeserializer};

use crate::errors;
use crate::model::{Tire, VehicleParams, params_of, tire_of};

/// The trace's rows from its columns: a dict of 1-D float arrays keyed by `trace_columns()`
/// names, all of one length; absent columns take their defaults (NaN) or, if required, raise.
fn rows_of(py: Python<'_>, trace: &Bound<'_, PyDict>) -> PyResult<Vec<TraceRow>> {
    let mut columns: Vec<(&'static str, PyReadonlyArray1<'_, f64>)> = Vec::new();
    for column in &TraceRow::COLUMNS {
        if let Some(values) = trace.get_item(column.name)? {
            columns.push((column.name, values.extract()?));
        }
    }
    let n = columns.first().map_or(0, |(_, c)| c.len().unwrap_or(0));
    if let Some((name, c)) = columns.iter().find(|(_, c)| c.len().unwrap_or(0) != n) {
        return Err(PyValueError::new_err(format!(
            "trace column `{name}` has {} values, `{}` has {n}",
            c.len().unwrap_or(0),
            columns[0].0
        )));
    }
    let slices = columns
        .iter()
        .map(|(name, c)| c.as_slice().map(|s| (*name, s)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| PyValueError::new_err(format!("trace columns must be contiguous: {e}")))?;
    (0..n)
        .map(|i| {
            let fields = slices.iter().map(|(name, s)| (*name, s[i]));
            TraceRow::deserialize(MapDeserializer::<_, ValueError>::new(fields))
                .map_err(|e| errors::parameter(py, &format!("trace: {e}"), Some("trace"), None))
        })
        .collect()
}

/// The actuators named `name` (a preset's, or "ideal").
fn actuators_of(py: Python<'_>, name: &str) -> PyResult<ActuatorModel> {
    Ok(match name {
        "ideal" => ActuatorModel::Ideal,
        "fullsize" => ActuatorModel::Realistic(ActuatorParams::fullsize()),
        "rc10" => ActuatorModel::Realistic(ActuatorParams::rc10()),
        "rc5" => ActuatorModel::Realistic(ActuatorParams::rc5()),
        other => {
            return Err(errors::parameter(
                py,
                &format!(
                    "unknown actuators `{other}`: expected \"ideal\", \"fullsize\", \"rc10\" \
                     or \"rc5\""
                ),
                Some("actuators"),
                None,
            ));
        }
    })
}

/// Fits the tire's B, C, D and the yaw inertia I_z [kg·m²] to `trace` (a dict of float64
/// arrays keyed by `trace_columns()` names, as `simulate(...)["trace"]`), with the mass and
/// geometry of `vehicle` held and its I_z and `tire` (a Pacejka tire) as the prior: the fit
/// of `drift identify`. `actuators` turn the commands into the model's input where the trace
/// has no applied input (`applied_steering`, `applied_wheel_speed`; a car's log). `window`
/// [s] is the prediction window, `max_gap` [s] the longest gap between rows a window spans;
/// `placements` is how many placements of the windows are fitted (the first from
/// `window_offset` rows on, the others shifted by 1/n, 2/n, … of a window), as
/// `drift identify --placements --window-offset`.
///
/// Returns a dict: `vehicle` (`VehicleParams` with the identified I_z), `tire` (`Tire`),
/// `estimates` (per name `b`, `c`, `d`, `yaw_inertia`: `value`, `prior`, `log_sd`,
/// `fisher_log_sd`, `interval`, `excited`, `sd_ratio`, `at_bound`, `placement_spread` (the
/// largest less the smallest ln value over the placements) and `placement_dependent` (that
/// spread wider than the interval's half-width)), `placements` (per placement, the reported
/// one first: `shift` [-], `values` (per name, or None), `windows` (or None) and `error` (why
/// it could not be fitted, or None)), `position_rms` [m],
/// `yaw_rms` [rad], `iterations`, `objective` (lower is a better fit of the same windows), `rows`, `missing_rows`, `long_gaps`, the motion-capture
/// frames `frames_expected`, `frames_lost` and `rows_predicted` (rows predicted across a lost
/// frame, left out of the residuals; all three None without a `pose_time` column) and
/// `windows` (float64 arrays `start` [s], `position_rms` [m], `yaw_rms` [rad]). The fit holds
/// no GIL.
#[pyfunction]
#[pyo3(signature = (trace, *, vehicle = None, tire = None, actuators = "ideal", window = 1.0,
                    max_gap = 0.1, placements = 2, window_offset = 0))]
#[expect(clippy::too_many_arguments, reason = "one keyword per setting")]
pub fn identify<'py>(
    py: Python<'py>,
    trace: &Bound<'py, PyDict>,
    vehicle: Option<&Bound<'py, PyAny>>,
    tire: Option<&Bound<'py, PyAny>>,
    actuators: &str,
    window: f64,
    max_gap: f64,
    placements: usize,
    window_offset: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let vehicle = match vehicle {
        Some(v) => params_of(py, v)?,
        None => drift_model::VehicleParams::rc10(),
    };
    let tire = match tire.map(|t| tire_of(py, t)).transpose()? {
        None => drift_model::TireParams::RC_FLOOR,
        Some(TireModel::Pacejka(p)) => p,
        Some(TireModel::Constant { .. }) => {
            return Err(errors::parameter(
                py,
                "the prior tire must be a Pacejka tire (B, C, D are what is fitted)",
                Some("tire"),
                None,
            ));
        }
    };
    let prior = Prior {
        vehicle,
        tire,
        actuators: actuators_of(py, actuators)?,
    };
    let params = IdentifyParams {
        window,
        max_gap,
        placements,
        window_offset,
        ..IdentifyParams::default()
    };
    let rows = rows_of(py, trace)?;
    let fit = py
        .detach(|| {
            let logs = [Log {
                name: "trace",
                rows: &rows,
            }];
            drift_identify::identify(&logs, &prior, &params)
        })
        .map_err(|e| errors::identify(py, &e))?;
    result(py, &fit)
}

/// The fit as the dict `identify` returns.
fn result<'py>(py: Python<'py>, fit: &Identification) -> PyResult<Bound<'py, PyDict>> {
    let estimates = PyDict::new(py);
    for e in &fit.estimates {
        let d = PyDict::new(py);
        d.set_item("value", e.value)?;
        d.set_item("prior", e.prior)?;
        d.set_item("log_sd", e.log_sd)?;
        d.set_item("fisher_log_sd", e.fisher_log_sd)?;
        d.set_item("interval", e.interval)?;
        d.set_item("excited", e.excited)?;
        d.set_item("sd_ratio", e.sd_ratio)?;
        d.set_item("at_bound", e.at_bound)?;
        d.set_item("placement_spread", e.placement_spread)?;
        d.set_item("placement_dependent", e.placement_dependent())?;
        estimates.set_item(e.name, d)?;
    }
    let placements = PyList::empty(py);
    for placement in &fit.placements {
        let d = PyDict::new(py);
        d.set_item("shift", placement.shift)?;
        match &placement.fit {
            Ok((values, windows)) => {
                let named = PyDict::new(py);
                for (name, value) in NAMES.iter().zip(values) {
                    named.set_item(*name, value)?;
                }
                d.set_item("values", named)?;
                d.set_item("windows", windows)?;
                d.set_item("error", py.None())?;
            }
            Err(error) => {
                d.set_item("values", py.None())?;
                d.set_item("windows", py.None())?;
                d.set_item("error", error.to_string())?;
            }
        }
        placements.append(d)?;
    }
    let windows = PyDict::new(py);
    let column = |f: fn(&drift_identify::WindowResidual) -> f64| {
        PyArray1::from_iter(py, fit.windows.iter().map(f))
    };
    windows.set_item("start", column(|w| w.start))?;
    windows.set_item("position_rms", column(|w| w.position_rms))?;
    windows.set_item("yaw_rms", column(|w| w.yaw_rms))?;
    let out = PyDict::new(py);
    out.set_item(
        "vehicle",
        Bound::new(py, VehicleParams { inner: fit.vehicle })?,
    )?;
    out.set_item(
        "tire",
        Bound::new(
            py,
            Tire {
                inner: fit.tire.into(),
            },
        )?,
    )?;
    out.set_item("estimates", estimates)?;
    out.set_item("placements", placements)?;
    out.set_item("position_rms", fit.position_rms)?;
    out.set_item("yaw_rms", fit.yaw_rms)?;
    out.set_item("iterations", fit.iterations)?;
    out.set_item("objective", fit.objective)?;
    out.set_item("rows", fit.rows)?;
    out.set_item("missing_rows", fit.missing_rows)?;
    out.set_item("long_gaps", fit.long_gaps)?;
    let frames = fit.frames.map(|f| (f.expected, f.lost, f.predicted_rows));
    out.set_item("frames_expected", frames.map(|f| f.0))?;
    out.set_item("frames_lost", frames.map(|f| f.1))?;
    out.set_item("rows_predicted", frames.map(|f| f.2))?;
    out.set_item("windows", windows)?;
    Ok(out)
}
