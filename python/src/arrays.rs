//! Array arguments: NumPy arrays (or anything `numpy.asarray` takes) read by
//! their values in logical order, whatever their memory layout (C or
//! Fortran order, strides, negative strides) and byte order, so every
//! layout gives exactly what a C-order copy gives.
//!
//! Objects that are not NumPy arrays but export `__dlpack__` (torch, JAX,
//! CuPy tensors) are first viewed as NumPy arrays through
//! `numpy.from_dlpack`: no copy for memory on the CPU, their own dtype kept
//! (a uint16 depth tensor stays uint16).

use glam::DVec3;
use numpy::{
    PyArrayDescrMethods, PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A shape as Python writes it: (3,), (N, 3).
pub fn tuple(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `obj` itself, or, for an object that is not a NumPy array but has
/// `__dlpack__`, the NumPy array that shares its memory
/// (`numpy.from_dlpack`). A tensor NumPy cannot view (one on a GPU, one
/// that needs its gradient) is a TypeError naming the argument.
pub fn numpy_of<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    if obj.cast::<PyUntypedArray>().is_ok() || !obj.hasattr("__dlpack__")? {
        return Ok(obj.clone());
    }
    obj.py()
        .import("numpy")?
        .call_method1("from_dlpack", (obj,))
        .map_err(|e| {
            PyTypeError::new_err(format!(
                "{name}: NumPy cannot read this DLPack array ({e}); give it in CPU memory (for torch: tensor.detach().cpu())"
            ))
        })
}

/// `obj` as a float64 NumPy array (native byte order), or a TypeError
/// naming the argument.
fn float64<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    if obj.is_none() {
        return Err(PyTypeError::new_err(format!(
            "{name} must be an array of numbers, got None"
        )));
    }
    let obj = numpy_of(obj, name)?;
    obj.py()
        .import("numpy")?
        .call_method1("asarray", (&obj, "float64"))
        .map_err(|e| PyTypeError::new_err(format!("{name}: not an array of numbers ({e})")))
}

/// A small argument (a pose, an origin, a matrix) as float64 values of the
/// given shape, in C order.
pub fn small(obj: &Bound<'_, PyAny>, name: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    let arr: PyReadonlyArrayDyn<f64> = float64(obj, name)?.extract()?;
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape {}, got {}",
            tuple(shape),
            tuple(arr.shape())
        )));
    }
    // `iter` walks the logical order, whatever the strides.
    Ok(arr.as_array().iter().copied().collect())
}

/// Any array of numbers as float64 values (a view: index it, it keeps the
/// layout's strides).
pub fn floats<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    float64(obj, name)?.extract()
}

/// A (3,) argument.
pub fn three(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; 3]> {
    let v = small(obj, name, &[3])?;
    Ok([v[0], v[1], v[2]])
}

/// A large array argument: a NumPy array whose dtype is one of `dtypes`
/// (other objects go through `numpy.asarray(obj, float64)`), in native byte
/// order (a byte-swapped array is converted). Readers of it use
/// [`numpy::PyReadonlyArray::as_array`] (logical order) or a slice only
/// when it is C-contiguous.
pub fn big<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    dtypes: &[&str],
    ndim: usize,
) -> PyResult<Bound<'py, PyUntypedArray>> {
    let obj = numpy_of(obj, name)?;
    let arr = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => float64(&obj, name)?.cast_into::<PyUntypedArray>()?,
    };
    let dtype = arr.dtype();
    let kind = dtype.typeobj().name()?.to_string();
    if !dtypes.contains(&kind.as_str()) {
        return Err(PyTypeError::new_err(format!(
            "{name} must be a {} array, got {kind} ({})",
            dtypes.join(" or "),
            dtype.str()?
        )));
    }
    if arr.ndim() != ndim {
        return Err(PyValueError::new_err(format!(
            "{name} must have {ndim} dimension(s), got shape {}",
            tuple(arr.shape())
        )));
    }
    if dtype.is_native_byteorder() == Some(false) {
        // Big-endian data on a little-endian machine (or the reverse): the
        // same values in native order.
        let native = dtype.call_method1("newbyteorder", ("=",))?;
        return Ok(arr.call_method1("astype", (native,))?.cast_into()?);
    }
    Ok(arr)
}

/// Rows of an (N, 3) float32 or float64 array as points.
pub fn points3(arr: &Bound<'_, PyUntypedArray>) -> PyResult<Vec<DVec3>> {
    if let Ok(a) = arr.extract::<PyReadonlyArray2<f64>>() {
        if arr.is_c_contiguous() {
            // The fast path, only for C order: a Fortran-ordered array is
            // contiguous too, but its buffer holds the columns one by one.
            if let Ok(s) = a.as_slice() {
                return Ok(s
                    .chunks_exact(3)
                    .map(|p| DVec3::new(p[0], p[1], p[2]))
                    .collect());
            }
        }
        let v = a.as_array();
        return Ok(v
            .rows()
            .into_iter()
            .map(|p| DVec3::new(p[0], p[1], p[2]))
            .collect());
    }
    let a = arr.extract::<PyReadonlyArray2<f32>>()?;
    let v = a.as_array();
    Ok(v.rows()
        .into_iter()
        .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .collect())
}

/// A 1D float32 or float64 array as float64 values.
pub fn values1(arr: &Bound<'_, PyUntypedArray>) -> PyResult<Vec<f64>> {
    if let Ok(a) = arr.extract::<numpy::PyReadonlyArray1<f64>>() {
        return Ok(a.as_array().to_vec());
    }
    let a = arr.extract::<numpy::PyReadonlyArray1<f32>>()?;
    Ok(a.as_array().iter().map(|&r| r as f64).collect())
}
