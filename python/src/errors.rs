//! The library's errors as Python exceptions, and the small conversions
//! every module uses.

use occmap::Error;
use pyo3::exceptions::{
    PyFileNotFoundError, PyKeyboardInterrupt, PyMemoryError, PyOSError, PyRuntimeError,
    PyValueError,
};
use pyo3::prelude::*;

/// The library's errors as Python exceptions.
pub fn py_err(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::Config { .. } | Error::Input { .. } | Error::Invalid { .. } => {
            PyValueError::new_err(msg)
        }
        Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(msg)
        }
        Error::Io { .. } | Error::Write { .. } => PyOSError::new_err(msg),
        Error::OutOfMemory(_) => PyMemoryError::new_err(msg),
        Error::Cancelled(_) => PyKeyboardInterrupt::new_err(msg),
        Error::GpuLimit(_) | Error::NoGpu(_) | Error::Gpu(_) | Error::Internal(_) => {
            PyRuntimeError::new_err(msg)
        }
    }
}

/// A keyword's string value parsed by the library's one parser of named
/// choices (the command line's names); a bad one raises ValueError naming
/// the keyword and the accepted values.
pub fn parse<T: occmap::text::Choice>(field: &str, v: &str) -> PyResult<T> {
    occmap::text::parse_choice(field, v).map_err(PyValueError::new_err)
}

/// JSON from the library as Python objects (dicts, lists, numbers).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

/// The Python type name of an object, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_default()
}

/// A short repr of an object, for messages.
pub fn short_repr(obj: &Bound<'_, PyAny>) -> String {
    let r = obj.repr().map(|r| r.to_string()).unwrap_or_default();
    if r.chars().count() > 40 {
        format!("{}...", r.chars().take(40).collect::<String>())
    } else {
        r
    }
}

/// A positive integer keyword (a stride, a count): ValueError naming it
/// for zero or negative values, TypeError for other types.
pub fn positive(field: &str, v: &Bound<'_, PyAny>) -> PyResult<u32> {
    let n: i64 = v.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "{field} must be a positive integer, got {} {}",
            type_name(v),
            short_repr(v)
        ))
    })?;
    u32::try_from(n).ok().filter(|&n| n > 0).ok_or_else(|| {
        PyValueError::new_err(format!("{field} must be a positive integer, got {n}"))
    })
}
