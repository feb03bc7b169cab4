//! Batched ray casts: many rays through one map, in parallel with the GIL
//! released, answered as arrays.

use crate::map::{rows_arg, PyMap};
use numpy::ndarray::{Array1, Array2};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `Map.cast_ray` of (N, 3) origins (or one (3,) origin for every ray) and
/// (N, 3) directions: hit, cell, center, distance, probability and cells
/// (walked) arrays. A bad row (non-finite, zero direction, out of the map's
/// reach) is no hit, no cells walked.
pub fn cast_rays<'py>(
    py: Python<'py>,
    me: &PyMap,
    origin: &Bound<'py, PyAny>,
    direction: &Bound<'py, PyAny>,
    max_range: Option<f64>,
    ignore_unknown: bool,
) -> PyResult<Bound<'py, PyDict>> {
    if let Some(r) = max_range {
        if !(r.is_finite() && r > 0.0) {
            return Err(PyValueError::new_err(format!(
                "invalid max_range: {r} must be finite and > 0"
            )));
        }
    }
    let three = || "(3,) or (N, 3)".to_string();
    let (origins, one_origin) = rows_arg(origin, "origin", |c| c == 3, three)?;
    let (dirs, _) = rows_arg(direction, "direction", |c| c == 3, three)?;
    let n = dirs.len();
    if !one_origin && origins.len() != n {
        return Err(PyValueError::new_err(format!(
            "origin and direction must have as many rows, got {} and {n}",
            origins.len()
        )));
    }
    let rays: Vec<([f64; 3], [f64; 3])> = (0..n)
        .map(|i| (origins[if one_origin { 0 } else { i }], dirs[i]))
        .collect();
    let (hit, cell, center, distance, probability, walked) = py.detach(|| {
        let results = me
            .map()
            .cast_rays_in(me.ray_cells(), &rays, max_range, !ignore_unknown);
        let mut hit = Vec::with_capacity(n);
        let mut cell = Vec::with_capacity(3 * n);
        let mut center = Vec::with_capacity(3 * n);
        let (mut distance, mut probability) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut walked = Vec::with_capacity(n);
        for r in results {
            walked.push(r.as_ref().map_or(0, |c| c.cells));
            match r.map(|c| c.hit) {
                Ok(Some(h)) => {
                    hit.push(!h.probability.is_nan());
                    cell.extend(h.cell);
                    center.extend(h.center);
                    distance.push(h.distance);
                    probability.push(h.probability);
                }
                _ => {
                    hit.push(false);
                    cell.extend([0; 3]);
                    center.extend([f64::NAN; 3]);
                    distance.push(f64::NAN);
                    probability.push(f64::NAN);
                }
            }
        }
        (hit, cell, center, distance, probability, walked)
    });
    let bad = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
    let d = PyDict::new(py);
    d.set_item("hit", Array1::from(hit).into_pyarray(py))?;
    d.set_item(
        "cell",
        Array2::from_shape_vec((n, 3), cell)
            .map_err(bad)?
            .into_pyarray(py),
    )?;
    // `centre` as the CLI and `compare` spell it, `center` the older key:
    // one array under both names.
    let centre = Array2::from_shape_vec((n, 3), center)
        .map_err(bad)?
        .into_pyarray(py);
    d.set_item("centre", &centre)?;
    d.set_item("center", centre)?;
    d.set_item("distance", Array1::from(distance).into_pyarray(py))?;
    d.set_item("probability", Array1::from(probability).into_pyarray(py))?;
    d.set_item("cells", Array1::from(walked).into_pyarray(py))?;
    Ok(d)
}
