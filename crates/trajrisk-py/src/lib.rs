//! The Python module `trajrisk`: the readers, the predictor and the risk engine of the Rust
//! crates, on numpy arrays.
//!
//! Every function checks its arguments (type, shape, finite values) with messages that name
//! the argument, then runs the Rust code with the GIL released ([`compute`]); library errors
//! become `trajrisk.Error` (or `FileNotFoundError`) with the CLI's messages, and a panic, which
//! would be a bug, becomes `trajrisk.Error` too instead of crossing into Python.

use std::cell::RefCell;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

mod arrays;
mod data;
mod geometry;
mod model;
mod replay;
mod risk;
mod screen;

pyo3::create_exception!(
    trajrisk,
    Error,
    pyo3::exceptions::PyException,
    "An error of trajrisk: a bad data file, scene, configuration or model directory. The \
     message is the one the `trajrisk` command prints."
);

/// An error and its causes joined by ": ", as the CLI prints them (`error: A`, `caused by: B`).
pub(crate) fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        out.push_str(": ");
        out.push_str(&s.to_string());
        source = s.source();
    }
    out
}

/// `origin: field: message`, the field left out at the top level and where the parser lost
/// track of it (the CLI's format for scene and configuration errors).
pub(crate) fn located<E: std::fmt::Display>(
    origin: &str,
    e: serde_path_to_error::Error<E>,
) -> String {
    let field = e.path().to_string();
    let inner = e.into_inner();
    if field == "." || field.starts_with('?') {
        format!("{origin}: {inner}")
    } else {
        format!("{origin}: {field}: {inner}")
    }
}

/// Whether a missing file is the root of an error.
pub(crate) fn is_not_found(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut cur = Some(e);
    while let Some(c) = cur {
        if c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::NotFound)
        {
            return true;
        }
        cur = c.source();
    }
    false
}

/// A library error as Python sees it: `FileNotFoundError` when a missing file is its root,
/// `trajrisk.Error` otherwise, with the CLI's message chain.
pub(crate) fn lib_error(e: &(dyn std::error::Error + 'static)) -> PyErr {
    if is_not_found(e) {
        pyo3::exceptions::PyFileNotFoundError::new_err(chain(e))
    } else {
        Error::new_err(chain(e))
    }
}

/// An error with the context the CLI adds to it (`context: error: causes`).
#[derive(Debug)]
pub(crate) struct WithContext<E> {
    context: String,
    error: E,
}

impl<E> WithContext<E> {
    pub(crate) fn new(context: impl Into<String>, error: E) -> Self {
        Self {
            context: context.into(),
            error,
        }
    }
}

impl<E> std::fmt::Display for WithContext<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.context)
    }
}

impl<E: std::error::Error + 'static> std::error::Error for WithContext<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.error)
    }
}

/// `FileNotFoundError` for a missing file, `trajrisk.Error` for any other I/O error.
pub(crate) fn io_or_error(e: &std::io::Error, message: String) -> PyErr {
    if e.kind() == std::io::ErrorKind::NotFound {
        pyo3::exceptions::PyFileNotFoundError::new_err(message)
    } else {
        Error::new_err(message)
    }
}

/// Threads per calling Python thread set by `set_num_threads` (0: rayon's global pool).
static NUM_THREADS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// This Python thread's own pool, built on first use after `set_num_threads(n)`.
    static POOL: RefCell<Option<(usize, Arc<rayon::ThreadPool>)>> = const { RefCell::new(None) };
}

/// The pool the calling thread computes in: its own pool of `set_num_threads` threads, or
/// `None` for rayon's global pool.
fn thread_pool() -> Result<Option<Arc<rayon::ThreadPool>>, String> {
    let n = NUM_THREADS.load(Ordering::Relaxed);
    if n == 0 {
        return Ok(None);
    }
    POOL.with(|cell| {
        let mut cell = cell.borrow_mut();
        if let Some((m, pool)) = cell.as_ref()
            && *m == n
        {
            return Ok(Some(Arc::clone(pool)));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("trajrisk-{i}"))
            .build()
            .map_err(|e| format!("starting {n} worker threads: {e}"))?;
        let pool = Arc::new(pool);
        *cell = Some((n, Arc::clone(&pool)));
        Ok(Some(pool))
    })
}

/// Runs `f` with the GIL released, in the calling thread's pool (see `set_num_threads`); a
/// panic in it is reported as `trajrisk.Error`.
pub(crate) fn compute<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce() -> T + Send,
    T: Send,
{
    py.detach(|| {
        let pool = thread_pool()?;
        catch_unwind(AssertUnwindSafe(|| match pool {
            Some(pool) => pool.install(f),
            None => f(),
        }))
        .map_err(|panic| {
            panic
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_owned())
        })
        .map_err(|m| format!("internal error (a bug in trajrisk, please report it): {m}"))
    })
    .map_err(Error::new_err)
}

/// Sets how many threads each call of trajrisk uses.
///
/// n: None (the default) shares one pool of rayon worker threads between all callers (as
///     many as there are cores, or RAYON_NUM_THREADS); an integer n >= 1 gives each Python
///     thread that calls trajrisk its own pool of n worker threads, so that calls from
///     several Python threads run side by side (n = 1: each call on one core).
#[pyfunction]
#[pyo3(signature = (n))]
fn set_num_threads(n: Option<usize>) -> PyResult<()> {
    match n {
        Some(0) => Err(PyValueError::new_err(
            "n = 0 threads (must be at least 1, or None for the shared pool)",
        )),
        Some(n) => {
            NUM_THREADS.store(n, Ordering::Relaxed);
            Ok(())
        }
        None => {
            NUM_THREADS.store(0, Ordering::Relaxed);
            Ok(())
        }
    }
}

/// The threads per call: what `set_num_threads` set, or the shared pool's size.
#[pyfunction]
fn get_num_threads() -> usize {
    match NUM_THREADS.load(Ordering::Relaxed) {
        0 => rayon::current_num_threads(),
        n => n,
    }
}

/// trajrisk: trajectory prediction (CSP-GAN-LSTM) and predictive collision risk for highway
/// scenes, from numpy.
#[pymodule(name = "_native")]
fn trajrisk_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("Error", m.py().get_type::<Error>())?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::ttc, m)?)?;
    m.add_function(wrap_pyfunction!(risk::assess, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay, m)?)?;
    m.add_class::<risk::Assessment>()?;
    m.add_function(wrap_pyfunction!(data::read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(data::prepare, m)?)?;
    m.add_function(wrap_pyfunction!(data::load_cache, m)?)?;
    m.add_class::<data::Recording>()?;
    m.add_class::<model::Predictor>()?;
    m.add_function(wrap_pyfunction!(screen::screen_to_parquet, m)?)?;
    m.add_function(wrap_pyfunction!(screen::screen_recordings, m)?)?;
    m.add_function(wrap_pyfunction!(screen::screen_columns, m)?)?;
    Ok(())
}
