//! numpy arguments in, numpy results out: every argument is checked (type, shape, finite
//! values) with a message that names it, before any Rust code sees it.

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A numpy argument copied into Rust memory: row-major values and the shape.
///
/// Copied, not borrowed, so that the computation can run without the GIL while other Python
/// threads do what they like with their arrays.
#[derive(Debug, Clone)]
pub struct Owned<T> {
    pub shape: Vec<usize>,
    pub data: Vec<T>,
}

/// Formats a shape the way numpy prints it: `(3, 4)`.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `obj` as a C-contiguous array of `dtype` (a numpy dtype name), converting lists and other
/// numeric dtypes the way `numpy.asarray` does; a `TypeError` naming `name` otherwise.
fn contiguous<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    dtype: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    if obj.is_none() {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an array of numbers, got None"
        )));
    }
    let array = np
        .call_method1("asarray", (obj,))
        .map_err(|e| PyTypeError::new_err(format!("{name}: not an array: {e}")))?;
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    // b: bool, i/u: integers, f: floats. Anything else (strings, objects, complex numbers,
    // dates) is refused rather than converted.
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
        let dt: String = array.getattr("dtype")?.str()?.extract()?;
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an array of real numbers, got dtype {dt}"
        )));
    }
    np.call_method1("ascontiguousarray", (array, dtype))
}

/// A real element type this module hands to Rust: read from numpy as float64 (so that no value
/// is silently rounded to infinity by a cast), checked, then converted.
pub trait Real: Copy {
    /// The type's name in messages (`float64`, `float32`).
    const NAME: &'static str;
    /// The largest finite magnitude the type holds.
    const MAX: f64;
    /// The value as `Self` (within `MAX`, so finite).
    fn from_f64(v: f64) -> Self;
}

impl Real for f64 {
    const NAME: &'static str = "float64";
    const MAX: f64 = f64::MAX;
    fn from_f64(v: f64) -> Self {
        v
    }
}

impl Real for f32 {
    const NAME: &'static str = "float32";
    const MAX: f64 = f32::MAX as f64;
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

/// A real-valued argument as `T`, with every value finite in `T`.
fn real_array<T: Real>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Owned<T>> {
    let array = contiguous(obj, name, "float64")?;
    let array = array
        .cast::<PyArrayDyn<f64>>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: could not be converted to float64")))?;
    let shape = array.shape().to_vec();
    let ro = array
        .try_readonly()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    let values = ro
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    if let Some(k) = values
        .iter()
        .position(|v| !(v.is_finite() && v.abs() <= T::MAX))
    {
        let (v, at) = (values[k], shape_str(&unravel(k, &shape)));
        let message = if v.is_finite() {
            format!(
                "{name}: {v:e} at index {at} (beyond the {} range of ±{:e})",
                T::NAME,
                T::MAX
            )
        } else {
            format!("{name}: {v} at index {at} (values must be finite)")
        };
        return Err(PyValueError::new_err(message));
    }
    Ok(Owned {
        shape,
        data: values.iter().map(|&v| T::from_f64(v)).collect(),
    })
}

/// A real-valued argument as float64, with every value finite.
pub fn f64_array(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Owned<f64>> {
    real_array(obj, name)
}

/// A real-valued argument as float32 (the model's precision), with every value finite.
pub fn f32_array(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Owned<f32>> {
    real_array(obj, name)
}

/// The multi-index of flat index `k` in a row-major array of `shape`.
pub fn unravel(mut k: usize, shape: &[usize]) -> Vec<usize> {
    let mut index = vec![0; shape.len()];
    for (i, &n) in shape.iter().enumerate().rev() {
        if n > 0 {
            index[i] = k % n;
            k /= n;
        }
    }
    index
}

/// A `ValueError` saying that `name` has the wrong shape.
pub fn shape_error(name: &str, expected: &str, shape: &[usize]) -> PyErr {
    PyValueError::new_err(format!(
        "{name}: expected shape {expected}, got {}",
        shape_str(shape)
    ))
}

/// A positive finite scalar argument.
pub fn positive(value: f64, name: &str, unit: &str) -> PyResult<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(PyValueError::new_err(format!(
            "{name} = {value} {unit} (must be positive and finite)"
        )))
    }
}
