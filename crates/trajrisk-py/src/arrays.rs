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

/// A real numpy element type this module accepts, with its numpy dtype name.
pub trait Real: numpy::Element + Copy + std::fmt::Display {
    /// The numpy dtype name (`float64`, `float32`).
    const DTYPE: &'static str;
    /// Whether the value is neither NaN nor infinite.
    fn finite(self) -> bool;
}

impl Real for f64 {
    const DTYPE: &'static str = "float64";
    fn finite(self) -> bool {
        self.is_finite()
    }
}

impl Real for f32 {
    const DTYPE: &'static str = "float32";
    fn finite(self) -> bool {
        self.is_finite()
    }
}

/// A real-valued argument as `T`, with every value finite.
fn real_array<T: Real>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Owned<T>> {
    let array = contiguous(obj, name, T::DTYPE)?;
    let array = array.cast::<PyArrayDyn<T>>().map_err(|_| {
        PyTypeError::new_err(format!("{name}: could not be converted to {}", T::DTYPE))
    })?;
    let shape = array.shape().to_vec();
    let ro = array
        .try_readonly()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    let data = ro
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?
        .to_vec();
    if let Some(k) = data.iter().position(|v| !v.finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: {} at index {} (values must be finite)",
            data[k],
            shape_str(&unravel(k, &shape))
        )));
    }
    Ok(Owned { shape, data })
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
