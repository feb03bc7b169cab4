//! `Map`: an occupancy map and its world-coordinate queries. Files,
//! arrays and pictures are in `io`, batched rays in `rays`.

use crate::arrays::{three, tuple};
use crate::config::{dims_name, PyMapConfig};
use crate::errors::{json_to_py, py_err};
use numpy::ndarray::{Array1, Array2};
use numpy::IntoPyArray;
use occmap::job::MapFile;
use occmap::{CellState, Dims};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::IntoPyObjectExt;
use rayon::prelude::*;
use std::path::PathBuf;

/// A point as a Python tuple.
pub type Xyz = (f64, f64, f64);
/// `to_numpy`'s (array, origin, resolution).
pub type Grid<'py> = (Bound<'py, PyAny>, Xyz, f64);

/// An occupancy map: queries in world coordinates, arrays, files, pictures.
///
/// `Map(config=None)` is an empty map; `Map.from_numpy(...)` one made from
/// a grid; `occmap.load`, `Mapper.map()` and `map_files` give the others.
/// Maps pickle and copy (as `.occ` bytes).
#[pyclass(name = "Map", module = "occmap", frozen)]
pub struct PyMap {
    file: MapFile,
    /// The map's states as bits for batched ray casts, made at the first
    /// (a Map never changes).
    ray_cells: std::sync::OnceLock<occmap::RayCells>,
}

impl PyMap {
    pub fn of(map: occmap::Map) -> Self {
        Self::of_file(MapFile { map, bt: None })
    }
    pub fn of_file(file: MapFile) -> Self {
        PyMap {
            file,
            ray_cells: std::sync::OnceLock::new(),
        }
    }
    pub fn map(&self) -> &occmap::Map {
        &self.file.map
    }
    /// `ray_cells` (made with the GIL released by the caller).
    pub fn ray_cells(&self) -> &occmap::RayCells {
        self.ray_cells.get_or_init(|| self.map().ray_cells())
    }
}

/// A (3,) point, or (N, 3) points ((N, 2) for a 2D map), as rows (read by
/// value, whatever the array's layout).
pub fn points_arg(map: &occmap::Map, obj: &Bound<'_, PyAny>) -> PyResult<(Vec<[f64; 3]>, bool)> {
    let planar = map.config.dims == Dims::Two;
    let cols_ok = |c: usize| c == 3 || (c == 2 && planar);
    rows_arg(obj, "points", cols_ok, || {
        format!(
            "(3,) or (N, 3){}",
            if planar {
                " (or (N, 2) for a 2D map)"
            } else {
                ""
            }
        )
    })
}

/// A (C,) row or (N, C) rows of float64 values, padded with zeros to 3
/// columns; `cols_ok` says which C are taken.
pub fn rows_arg(
    obj: &Bound<'_, PyAny>,
    name: &str,
    cols_ok: impl Fn(usize) -> bool,
    expected: impl Fn() -> String,
) -> PyResult<(Vec<[f64; 3]>, bool)> {
    let f = crate::arrays::floats(obj, name)?;
    let v = f.as_array();
    let shape = v.shape().to_vec();
    match shape.as_slice() {
        [c] if cols_ok(*c) => Ok((
            vec![std::array::from_fn(|a| if a < *c { v[[a]] } else { 0.0 })],
            true,
        )),
        [_, c] if cols_ok(*c) => {
            let v = v
                .into_dimensionality::<numpy::ndarray::Ix2>()
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            let rows = v
                .rows()
                .into_iter()
                .map(|r| std::array::from_fn(|a| if a < *c { r[a] } else { 0.0 }))
                .collect();
            Ok((rows, false))
        }
        _ => Err(PyValueError::new_err(format!(
            "{name} must have shape {}, got {}",
            expected(),
            tuple(&shape)
        ))),
    }
}

pub fn state_code(s: CellState) -> i8 {
    match s {
        CellState::Unknown => -1,
        CellState::Free => 0,
        CellState::Occupied => 1,
    }
}

/// One value for each row (a number for one point).
fn one_or_many<'py, T: numpy::Element + IntoPyObject<'py> + Copy>(
    py: Python<'py>,
    v: Vec<T>,
    single: bool,
) -> PyResult<Bound<'py, PyAny>> {
    if single {
        return v[0].into_bound_py_any(py);
    }
    Ok(Array1::from(v).into_pyarray(py).into_any())
}

#[pymethods]
impl PyMap {
    #[new]
    #[pyo3(signature = (config=None))]
    fn new(config: Option<PyMapConfig>) -> Self {
        let c = crate::config::config_or_default(config);
        let config = occmap::MapConfig {
            dims: c.dims.unwrap_or(Dims::Two),
            ..c.config
        };
        PyMap::of(occmap::Map::new(config))
    }

    /// Cell edge length in metres.
    #[getter]
    fn resolution(&self) -> f64 {
        self.map().config.resolution
    }

    /// "2d" or "3d".
    #[getter]
    fn dims(&self) -> &'static str {
        dims_name(self.map().config.dims)
    }

    /// The map's configuration (what it was built with, as far as the file keeps it).
    #[getter]
    fn config(&self) -> PyMapConfig {
        let c = &self.map().config;
        PyMapConfig {
            config: c.clone(),
            dims: Some(c.dims),
        }
    }

    fn __repr__(&self) -> String {
        let s = self.map().summary();
        format!(
            "<occmap.Map {} at {} m: {} known cells, {} occupied, {} free>",
            dims_name(s.dims),
            s.resolution,
            s.known_cells,
            s.occupied_cells,
            s.free_cells
        )
    }

    /// Pickles as the map's `.occ` bytes.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let py = slf.py();
        let map = slf.get().map();
        let bytes = py.detach(|| occmap::io::occ::encode_occ(map));
        let f = py.import("occmap._occmap")?.getattr("_map_from_occ")?;
        Ok((f, (pyo3::types::PyBytes::new(py, &bytes),)))
    }

    /// A Map never changes: a copy is the map itself.
    fn __copy__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __deepcopy__(slf: Py<Self>, _memo: &Bound<'_, PyAny>) -> Py<Self> {
        slf
    }

    /// Writes the map in the format its extension names: .occ, .bt
    /// (OctoMap), .pgm/.yaml (map_server, the layer at `slice`: a height in
    /// metres or "z=1.2"), .npy (probabilities, or log-odds with
    /// `log_odds`). Returns the paths written.
    #[pyo3(signature = (path, slice=None, log_odds=false))]
    fn save(
        &self,
        py: Python<'_>,
        path: PathBuf,
        slice: Option<&Bound<'_, PyAny>>,
        log_odds: bool,
    ) -> PyResult<Vec<PathBuf>> {
        crate::io::save(py, self.map(), path, slice, log_odds)
    }

    /// `(array, origin, resolution)`: the dense grid of the known cells'
    /// box, exactly as the `.npy` export writes it (float32, NaN = unknown,
    /// 2D `[y][x]`, 3D `[z][y][x]`, origin the min corner of cell [0][0][0]),
    /// made in place (no copy). `layer`: "probability" or "logodds" (nats).
    /// `slice`: a height in metres; a 3D map then gives that layer as a 2D array.
    #[pyo3(signature = (layer="probability", slice=None))]
    fn to_numpy<'py>(
        &self,
        py: Python<'py>,
        layer: &str,
        slice: Option<f64>,
    ) -> PyResult<Grid<'py>> {
        crate::io::to_numpy(py, self.map(), layer, slice)
    }

    /// The inverse of `to_numpy`: a map from a grid (2D `[y][x]` for a 2D
    /// map, 3D `[z][y][x]`), its `origin` (the min corner of cell
    /// [0][0][0], metres) and `resolution`. NaN cells are unknown. With
    /// layer="logodds" (nats) a `to_numpy` grid comes back exactly.
    #[staticmethod]
    #[pyo3(signature = (array, origin, resolution, layer="probability", config=None))]
    fn from_numpy(
        py: Python<'_>,
        array: &Bound<'_, PyAny>,
        origin: &Bound<'_, PyAny>,
        resolution: f64,
        layer: &str,
        config: Option<PyMapConfig>,
    ) -> PyResult<PyMap> {
        crate::io::from_numpy(py, array, origin, resolution, layer, config).map(PyMap::of)
    }

    /// States of world points: int8 codes UNKNOWN (-1), FREE (0), OCCUPIED
    /// (1); with `probability=True` occupancy probabilities (NaN = unknown).
    /// `points` (N, 3) (or (N, 2) for a 2D map) gives an array of N, where a
    /// bad row (NaN, or out of the map's reach) answers unknown; one point
    /// (3,) a number, and a bad one raises ValueError.
    #[pyo3(signature = (points, probability=false))]
    fn occupancy<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        probability: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let map = self.map();
        let (rows, single) = points_arg(map, points)?;
        if single {
            map.cell_at_point(rows[0]).map_err(py_err)?;
        }
        if probability {
            let v: Vec<f64> = py.detach(|| {
                rows.par_iter()
                    .with_min_len(4096)
                    .map(|p| map.cell_at_point(*p).ok().and_then(|c| map.probability(c)))
                    .map(|p| p.unwrap_or(f64::NAN))
                    .collect()
            });
            return one_or_many(py, v, single);
        }
        let v: Vec<i8> = py.detach(|| {
            rows.par_iter()
                .with_min_len(4096)
                .map(|p| {
                    map.cell_at_point(*p)
                        .map_or(-1, |c| state_code(map.state(c)))
                })
                .collect()
        });
        one_or_many(py, v, single)
    }

    /// Log-odds (nats) at world points, NaN where unknown (or a bad row),
    /// as `occupancy` takes points.
    fn log_odds<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let map = self.map();
        let (rows, single) = points_arg(map, points)?;
        if single {
            map.cell_at_point(rows[0]).map_err(py_err)?;
        }
        let v: Vec<f64> = py.detach(|| {
            rows.par_iter()
                .with_min_len(4096)
                .map(|p| {
                    let v = map.cell_at_point(*p).ok().and_then(|c| map.get(c));
                    v.map_or(f64::NAN, occmap::engine::fixed::to_nats)
                })
                .collect()
        });
        one_or_many(py, v, single)
    }

    /// What the map holds at one point: a dict with state ("unknown",
    /// "free", "occupied"), probability (None if unknown), cell and center,
    /// as `occmap query --point --json` prints.
    fn query<'py>(
        &self,
        py: Python<'py>,
        point: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (rows, single) = points_arg(self.map(), point)?;
        if !single {
            return Err(PyValueError::new_err(
                "point must be one point, shape (3,) (or (2,) for a 2D map); occupancy() takes many",
            ));
        }
        let p = rows[0];
        let q = self.map().query_point(p).map_err(py_err)?;
        let d = PyDict::new(py);
        d.set_item("point", p.to_vec())?;
        d.set_item("state", q.state.name())?;
        d.set_item("probability", q.probability)?;
        d.set_item("cell", q.cell.to_vec())?;
        // `centre` as `compare` spells it, `center` the older key (as the CLI).
        d.set_item("centre", q.center.to_vec())?;
        d.set_item("center", q.center.to_vec())?;
        Ok(d)
    }

    /// The first occupied cell along the ray from `origin` in `direction`
    /// (OctoMap's castRay; the mapper's cell walk), or None when nothing is
    /// hit within `max_range` metres (default: the map's edge). One ray
    /// ((3,) each) gives a dict with cell, center, distance (origin to the
    /// cell's centre) and probability. Many rays ((N, 3) origins and
    /// directions, or one origin for all) give a dict of arrays: hit (N,)
    /// bool, cell (N, 3) int32, center (N, 3), distance and probability
    /// (N,), NaN (and cell 0) where nothing is hit or the row is bad, and
    /// cells (N,) uint64, the cells each ray's walk visited (0 for a bad
    /// row); run in parallel. `ignore_unknown=False` ends a ray at the first unknown
    /// cell too (OctoMap's ignoreUnknownCells): not a hit, its cell and
    /// distance given, probability NaN.
    #[pyo3(signature = (origin, direction, max_range=None, ignore_unknown=true))]
    fn cast_ray<'py>(
        &self,
        py: Python<'py>,
        origin: &Bound<'py, PyAny>,
        direction: &Bound<'py, PyAny>,
        max_range: Option<f64>,
        ignore_unknown: bool,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let origin = &crate::arrays::numpy_of(origin, "origin")?;
        let direction = &crate::arrays::numpy_of(direction, "direction")?;
        let batched = |o: &Bound<'py, PyAny>| -> PyResult<bool> {
            Ok(py
                .import("numpy")?
                .call_method1("ndim", (o,))?
                .extract::<usize>()?
                == 2)
        };
        if batched(origin)? || batched(direction)? {
            return crate::rays::cast_rays(py, self, origin, direction, max_range, ignore_unknown)
                .map(Some);
        }
        let o = three(origin, "origin")?;
        let dir = three(direction, "direction")?;
        let map = self.map();
        let hit = py
            .detach(|| {
                let mut r = map.cast_rays(&[(o, dir)], max_range, !ignore_unknown);
                r.pop().map_or(Ok(None), |c| c.map(|c| c.hit))
            })
            .map_err(py_err)?;
        let Some(h) = hit else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("cell", h.cell.to_vec())?;
        d.set_item("centre", h.center.to_vec())?;
        d.set_item("center", h.center.to_vec())?;
        d.set_item("distance", h.distance)?;
        d.set_item("probability", h.probability)?;
        if !ignore_unknown {
            d.set_item("hit", !h.probability.is_nan())?;
        }
        Ok(Some(d))
    }

    /// `(centers, probabilities)` of the cells of one kind: `which` is
    /// "occupied", "free" or "known"; `box` (min, max corners in metres)
    /// keeps the cells inside it. Centers (N, 3) float64, in slot order.
    #[pyo3(signature = (which="occupied", r#box=None))]
    fn cells<'py>(
        &self,
        py: Python<'py>,
        which: &str,
        r#box: Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let map = self.map();
        let l_occ = map.config.fixed().l_occupied;
        let keep: fn(i32, i32) -> bool = match which {
            "occupied" => |v, l| v > l,
            "free" => |v, l| v <= l,
            "known" => |_, _| true,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "invalid which: `{which}` (expected \"occupied\", \"free\" or \"known\")"
                )))
            }
        };
        let corners = match &r#box {
            Some((lo, hi)) => Some((three(lo, "box min")?, three(hi, "box max")?)),
            None => None,
        };
        let (centers, probs) = py
            .detach(|| -> occmap::Result<(Vec<f64>, Vec<f64>)> {
                let (mut centers, mut probs) = (Vec::new(), Vec::new());
                let mut add = |(c, v): (occmap::CellKey, i32)| {
                    if keep(v, l_occ) {
                        centers.extend(map.center_of(c));
                        probs.push(occmap::engine::fixed::probability(v));
                    }
                };
                match corners {
                    Some((lo, hi)) => map.cells_in_box(lo, hi)?.for_each(&mut add),
                    None => map.known_cells().for_each(&mut add),
                }
                Ok((centers, probs))
            })
            .map_err(py_err)?;
        let n = probs.len();
        let centers = Array2::from_shape_vec((n, 3), centers)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok((
            centers.into_pyarray(py).into_any(),
            Array1::from(probs).into_pyarray(py).into_any(),
        ))
    }

    /// `(min, max)` corners (metres) of the known cells, or None when empty.
    fn bounds(&self) -> Option<(Xyz, Xyz)> {
        self.map().bounds().map(|b| (b.min.into(), b.max.into()))
    }

    /// Writes a PNG picture (as `occmap render`): style "map-server" or
    /// "probability"; the view is one of `slice` (a height in metres, or
    /// "x=1.5" / "y=-0.2" / "z=1.2"), `project` ("x", "y" or "z": the most
    /// occupied cell of each column) or `heightmap`; by default layer 0 of
    /// a 2D map, the middle known layer of a 3D map. `estimate`: "logodds",
    /// "ml", "map" or "mean" (the last three need counts). `annotations`:
    /// the band with resolution, caption and scale. Returns (width, height).
    #[pyo3(signature = (path, style="map-server", slice=None, project=None, heightmap=false,
        estimate="logodds", annotations=true))]
    #[allow(clippy::too_many_arguments)]
    fn render_png(
        &self,
        py: Python<'_>,
        path: PathBuf,
        style: &str,
        slice: Option<&Bound<'_, PyAny>>,
        project: Option<&str>,
        heightmap: bool,
        estimate: &str,
        annotations: bool,
    ) -> PyResult<(u32, u32)> {
        crate::io::render_png(
            py,
            self.map(),
            path,
            style,
            slice,
            project,
            heightmap,
            estimate,
            annotations,
        )
    }

    /// The same dict as `occmap info --json`.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.file.info_json())
    }
}
