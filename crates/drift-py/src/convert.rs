//! Conversions between Python objects and the Rust types: states, arrays, configuration trees.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A single state [x, y, ψ, ẋ, ẏ, ψ̇] from a length-6 float64 array or any sequence of 6 numbers.
///
/// # Errors
/// `ValueError` for a wrong length or dimension, `TypeError` for non-numbers.
pub fn state_of(obj: &Bound<'_, PyAny>) -> PyResult<[f64; 6]> {
    if let Ok(array) = obj.cast::<PyArray1<f64>>() {
        let view = array.readonly();
        let view = view.as_array();
        if view.len() != 6 {
            return Err(wrong_state_length(view.len()));
        }
        let mut state = [0.0; 6];
        for (s, v) in state.iter_mut().zip(view.iter()) {
            *s = *v;
        }
        return Ok(state);
    }
    if let Ok(array) = obj.cast::<numpy::PyUntypedArray>()
        && array.ndim() != 1
    {
        return Err(PyValueError::new_err(format!(
            "state must be 1-D with 6 elements (x, y, yaw, vx, vy, yaw_rate), got shape {:?}",
            array.shape()
        )));
    }
    let values: Vec<f64> = obj.extract()?;
    <[f64; 6]>::try_from(values.as_slice()).map_err(|_| wrong_state_length(values.len()))
}

fn wrong_state_length(n: usize) -> PyErr {
    PyValueError::new_err(format!(
        "state must have 6 elements (x, y, yaw, vx, vy, yaw_rate), got {n}"
    ))
}

/// A 2-D float64 array of `columns` columns: the object itself when it already is one (no
/// copy), else `numpy.asarray(obj, dtype=float64)`.
///
/// # Errors
/// `ValueError` naming `name` for a wrong shape; NumPy's errors for unconvertible input.
pub fn matrix_of<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    columns: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let array = match obj.cast::<PyArray2<f64>>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let np = obj.py().import("numpy")?;
            let converted = np.call_method1("asarray", (obj, np.getattr("float64")?))?;
            let untyped = converted.cast::<numpy::PyUntypedArray>()?;
            if untyped.ndim() != 2 {
                return Err(PyValueError::new_err(format!(
                    "{name} must have shape (N, {columns}), got shape {:?}",
                    untyped.shape()
                )));
            }
            converted.cast_into::<PyArray2<f64>>()?
        }
    };
    let shape = array.shape();
    if shape[1] != columns {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (N, {columns}), got shape {shape:?}"
        )));
    }
    Ok(array)
}
