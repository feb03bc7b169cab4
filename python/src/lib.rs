//! Python bindings of occmap: thin wrappers over the library. Every map is
//! built by `occmap::Mapper` (or `occmap::job::map_files`, what `occmap map`
//! runs), every file read and written by `occmap::io`, so a map made here is
//! bit-equal to the CLI's of the same inputs.
//!
//! Errors: bad values raise `ValueError` (naming the field), wrong types
//! and dtypes `TypeError`, files that cannot be read `OSError`, host memory
//! `MemoryError`, GPU failures `RuntimeError`. Mapping releases the GIL.

mod arrays;

use arrays::{big, points3, small, three, tuple, values1};
use glam::{DQuat, DVec3};
use numpy::ndarray::{Array1, Array2, ArrayD, IxDyn};
use numpy::{IntoPyArray, PyReadonlyArray2, PyUntypedArrayMethods};
use occmap::input::InputOptions;
use occmap::io::depth::{DepthOptions, Intrinsics};
use occmap::job::{self, MapFile};
use occmap::measurement::Measurement;
use occmap::sensor::{LaserScan, PointCloud, Pose2};
use occmap::{Backend, CellState, Dims, Error, MapConfig, Policy, SensorModel};
use pyo3::exceptions::{
    PyFileNotFoundError, PyMemoryError, PyOSError, PyRuntimeError, PyTypeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Mutex;

/// The library's errors as Python exceptions.
fn py_err(e: Error) -> PyErr {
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
        Error::GpuLimit(_) | Error::NoGpu(_) | Error::Gpu(_) | Error::Internal(_) => {
            PyRuntimeError::new_err(msg)
        }
    }
}

/// A keyword's string value parsed by the library's one parser of named
/// choices (the command line's names); a bad one raises ValueError naming
/// the keyword and the accepted values.
fn parse<T: occmap::choice::Choice>(field: &str, v: &str) -> PyResult<T> {
    occmap::choice::parse_choice(field, v).map_err(PyValueError::new_err)
}

/// JSON from the library as Python objects (dicts, lists, numbers).
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

/// Map configuration: the fields, defaults and checks of `occmap map`'s flags.
///
/// `dims` is "2d", "3d" or None: a Mapper then takes it from its first
/// insert (laser scans 2D, clouds and depth 3D) and `map_files` from its
/// inputs, as `occmap map` does.
#[pyclass(name = "MapConfig", module = "occmap", frozen, from_py_object)]
#[derive(Clone)]
struct PyMapConfig {
    config: MapConfig,
    dims: Option<Dims>,
}

#[pymethods]
impl PyMapConfig {
    #[new]
    #[pyo3(signature = (resolution=None, max_range=None, policy=None, model=None, p_hit=None,
        p_miss=None, clamp_min=None, clamp_max=None, counts=None, *, min_range=None,
        batch_scans=None, sigma=None, ignore_no_return=None, dims=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        resolution: Option<Bound<'_, PyAny>>,
        max_range: Option<Bound<'_, PyAny>>,
        policy: Option<Bound<'_, PyAny>>,
        model: Option<Bound<'_, PyAny>>,
        p_hit: Option<Bound<'_, PyAny>>,
        p_miss: Option<Bound<'_, PyAny>>,
        clamp_min: Option<Bound<'_, PyAny>>,
        clamp_max: Option<Bound<'_, PyAny>>,
        counts: Option<Bound<'_, PyAny>>,
        min_range: Option<Bound<'_, PyAny>>,
        batch_scans: Option<Bound<'_, PyAny>>,
        sigma: Option<Bound<'_, PyAny>>,
        ignore_no_return: Option<Bound<'_, PyAny>>,
        dims: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let resolution: Option<f64> = arg("resolution", resolution, "a number")?;
        let max_range: Option<f64> = arg("max_range", max_range, "a number")?;
        let policy: Option<String> = arg("policy", policy, "a string")?;
        let model: Option<String> = arg("model", model, "a string")?;
        let p_hit: Option<f64> = arg("p_hit", p_hit, "a number")?;
        let p_miss: Option<f64> = arg("p_miss", p_miss, "a number")?;
        let clamp_min: Option<f64> = arg("clamp_min", clamp_min, "a number")?;
        let clamp_max: Option<f64> = arg("clamp_max", clamp_max, "a number")?;
        let counts: bool = arg("counts", counts, "True or False")?.unwrap_or(false);
        let min_range: Option<f64> = arg("min_range", min_range, "a number")?;
        let batch_scans: Option<u32> = arg("batch_scans", batch_scans, "a positive integer")?;
        let sigma: Option<f64> = arg("sigma", sigma, "a number")?;
        let ignore_no_return: bool =
            arg("ignore_no_return", ignore_no_return, "True or False")?.unwrap_or(false);
        let dims: Option<String> = arg("dims", dims, "a string")?;
        let (policy, model, dims) = (policy.as_deref(), model.as_deref(), dims.as_deref());
        let d = MapConfig::default();
        let dims = match dims {
            None => None,
            Some("2d") => Some(Dims::Two),
            Some("3d") => Some(Dims::Three),
            Some(s) => {
                return Err(PyValueError::new_err(format!(
                    "invalid dims: `{s}` (expected \"2d\", \"3d\" or None)"
                )))
            }
        };
        let config = MapConfig {
            resolution: resolution.unwrap_or(d.resolution),
            dims: dims.unwrap_or(Dims::Two),
            p_hit: p_hit.unwrap_or(d.p_hit),
            p_miss: p_miss.unwrap_or(d.p_miss),
            clamp_min: clamp_min.unwrap_or(d.clamp_min),
            clamp_max: clamp_max.unwrap_or(d.clamp_max),
            min_range: min_range.unwrap_or(d.min_range),
            max_range: max_range.unwrap_or(d.max_range),
            policy: policy.map_or(Ok(d.policy), |s| parse::<Policy>("policy", s))?,
            batch_scans: batch_scans.unwrap_or(d.batch_scans),
            model: model.map_or(Ok(d.model), |s| parse::<SensorModel>("model", s))?,
            sigma: sigma.unwrap_or(d.sigma),
            counts,
            ignore_no_return,
            ..d
        };
        config.validate().map_err(py_err)?;
        Ok(PyMapConfig { config, dims })
    }

    #[getter]
    fn resolution(&self) -> f64 {
        self.config.resolution
    }
    #[getter]
    fn max_range(&self) -> f64 {
        self.config.max_range
    }
    #[getter]
    fn min_range(&self) -> f64 {
        self.config.min_range
    }
    #[getter]
    fn policy(&self) -> &'static str {
        self.config.policy.name()
    }
    #[getter]
    fn model(&self) -> &'static str {
        self.config.model.name()
    }
    #[getter]
    fn p_hit(&self) -> f64 {
        self.config.p_hit
    }
    #[getter]
    fn p_miss(&self) -> f64 {
        self.config.p_miss
    }
    #[getter]
    fn clamp_min(&self) -> f64 {
        self.config.clamp_min
    }
    #[getter]
    fn clamp_max(&self) -> f64 {
        self.config.clamp_max
    }
    #[getter]
    fn counts(&self) -> bool {
        self.config.counts
    }
    #[getter]
    fn batch_scans(&self) -> u32 {
        self.config.batch_scans
    }
    #[getter]
    fn sigma(&self) -> f64 {
        self.config.sigma
    }
    #[getter]
    fn ignore_no_return(&self) -> bool {
        self.config.ignore_no_return
    }
    #[getter]
    fn dims(&self) -> Option<&'static str> {
        self.dims.map(dims_name)
    }

    fn __repr__(&self) -> String {
        let c = &self.config;
        format!(
            "MapConfig(resolution={:?}, max_range={:?}, policy={:?}, model={:?}, p_hit={:?}, p_miss={:?}, \
             clamp_min={:?}, clamp_max={:?}, counts={}, min_range={:?}, batch_scans={}, sigma={:?}, \
             ignore_no_return={}, dims={})",
            c.resolution,
            c.max_range,
            c.policy.name(),
            c.model.name(),
            c.p_hit,
            c.p_miss,
            c.clamp_min,
            c.clamp_max,
            py_bool(c.counts),
            c.min_range,
            c.batch_scans,
            c.sigma,
            py_bool(c.ignore_no_return),
            self.dims.map_or("None".to_string(), |d| format!("{:?}", dims_name(d)))
        )
    }
}

/// A keyword argument of the expected type, or a TypeError naming it.
fn arg<'py, T: for<'a> FromPyObject<'a, 'py>>(
    field: &str,
    v: Option<Bound<'py, PyAny>>,
    expected: &str,
) -> PyResult<Option<T>> {
    match v {
        None => Ok(None),
        Some(v) if v.is_none() => Ok(None),
        Some(v) => v.extract::<T>().map(Some).map_err(|_| {
            let ty = v
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default();
            PyTypeError::new_err(format!("{field} must be {expected}, got {ty}"))
        }),
    }
}

fn py_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

fn dims_name(d: Dims) -> &'static str {
    match d {
        Dims::Two => "2d",
        Dims::Three => "3d",
    }
}

fn config_or_default(config: Option<PyMapConfig>) -> PyMapConfig {
    config.unwrap_or_else(|| PyMapConfig {
        config: MapConfig::default(),
        dims: None,
    })
}

/// Builds a map from measurements given as NumPy arrays.
///
/// `Mapper(config=None, backend="auto")`: backend "cpu", "gpu" (any adapter,
/// lavapipe included) or "auto" (a hardware GPU if there is one, else the CPU).
#[pyclass(name = "Mapper", module = "occmap")]
struct PyMapper {
    config: PyMapConfig,
    backend: Backend,
    /// Started at construction when the dims are known, else at the first
    /// insert. A Mutex only to make the class `Sync` as PyO3 asks: methods
    /// that change it take `&mut self` (PyO3 checks the borrow) and use
    /// `get_mut`; the getters lock.
    mapper: Mutex<Option<occmap::Mapper>>,
}

impl PyMapper {
    fn slot(&mut self) -> &mut Option<occmap::Mapper> {
        // A poisoned lock means a panic inside a past call; the mapper is
        // still whole (each call either finished or failed with an error).
        self.mapper.get_mut().unwrap_or_else(|e| e.into_inner())
    }

    fn with<T>(&self, f: impl FnOnce(Option<&occmap::Mapper>) -> T) -> T {
        let guard = self.mapper.lock().unwrap_or_else(|e| e.into_inner());
        f(guard.as_ref())
    }

    /// Maps one measurement (the GIL released), starting the engine on the
    /// first with the configured dims, or the measurement's.
    fn insert(&mut self, py: Python<'_>, m: impl FnOnce() -> Measurement + Send) -> PyResult<()> {
        let (config, backend) = (self.config.clone(), self.backend);
        let slot = self.slot();
        py.detach(move || {
            let m = m();
            if slot.is_none() {
                let dims = config.dims.unwrap_or(m.dims());
                let c = MapConfig {
                    dims,
                    ..config.config.clone()
                };
                *slot = Some(occmap::Mapper::new(c, backend)?);
            }
            let mapper = slot.as_mut().expect("started above");
            let scan = m.to_scan(mapper.config())?;
            mapper.insert_scan(&scan)
        })
        .map_err(py_err)
    }
}

#[pymethods]
impl PyMapper {
    #[new]
    #[pyo3(signature = (config=None, backend="auto"))]
    fn new(py: Python<'_>, config: Option<PyMapConfig>, backend: &str) -> PyResult<Self> {
        let config = config_or_default(config);
        let backend: Backend = parse("backend", backend)?;
        // With the dims known the engine starts now, so a missing GPU is
        // reported here; otherwise at the first insert.
        let mapper = match config.dims {
            Some(dims) => {
                let c = MapConfig {
                    dims,
                    ..config.config.clone()
                };
                Some(
                    py.detach(|| occmap::Mapper::new(c, backend))
                        .map_err(py_err)?,
                )
            }
            None => None,
        };
        Ok(PyMapper {
            config,
            backend,
            mapper: Mutex::new(mapper),
        })
    }

    /// Inserts a point cloud: `points` (N, 3) float32 or float64 in the map
    /// frame, all hits seen from `origin` (3,). Non-finite points are dropped.
    fn insert_pointcloud(
        &mut self,
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        origin: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let origin = DVec3::from_array(three(origin, "origin")?);
        let arr = big(points, "points", &["float32", "float64"], 2)?;
        if arr.shape()[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "points must have shape (N, 3), got {}",
                tuple(arr.shape())
            )));
        }
        let cloud = |points: Vec<DVec3>| {
            Measurement::Cloud(PointCloud {
                points,
                sensor_origin: origin,
                translation: DVec3::ZERO,
                rotation: DQuat::IDENTITY,
            })
        };
        let points = points3(&arr)?;
        self.insert(py, || cloud(points))
    }

    /// Inserts a planar laser scan: beam i at `theta + angle_min + i *
    /// angle_increment` from `pose` (x, y, theta). Readings at or past
    /// `range_max` saw nothing (they clear free space); NaN, negative and
    /// below-`range_min` readings are dropped.
    #[pyo3(signature = (ranges, angle_min, angle_increment, pose, range_min=0.0, range_max=None))]
    #[allow(clippy::too_many_arguments)]
    fn insert_laser_scan(
        &mut self,
        py: Python<'_>,
        ranges: &Bound<'_, PyAny>,
        angle_min: f64,
        angle_increment: f64,
        pose: &Bound<'_, PyAny>,
        range_min: f64,
        range_max: Option<f64>,
    ) -> PyResult<()> {
        let [x, y, theta] = three(pose, "pose")?;
        let arr = big(ranges, "ranges", &["float32", "float64"], 1)?;
        let ranges = values1(&arr)?;
        let scan = LaserScan {
            pose: Pose2::new(x, y, theta),
            angle_min,
            angle_increment,
            ranges,
            range_min,
            // No no-return value: every finite reading is a hit (cut at max_range).
            range_max: range_max.unwrap_or(f64::MAX),
            timestamp: 0.0,
        };
        self.insert(py, || Measurement::Laser(scan))
    }

    /// Inserts a depth image: `depth` (H, W) uint16 in units of
    /// `depth_scale` metres (0 = no reading) or float32/float64 metres (NaN
    /// or <= 0 = no reading); `K` the 3x3 camera matrix; `pose` the 4x4
    /// camera-to-map matrix. Back-projection as for depth image directories.
    #[pyo3(signature = (depth, K, pose, depth_scale=0.001, depth_trunc=None, depth_stride=1))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn insert_depth(
        &mut self,
        py: Python<'_>,
        depth: &Bound<'_, PyAny>,
        K: &Bound<'_, PyAny>,
        pose: &Bound<'_, PyAny>,
        depth_scale: f64,
        depth_trunc: Option<f64>,
        depth_stride: u32,
    ) -> PyResult<()> {
        let k = small(K, "K", &[3, 3])?;
        let k = Intrinsics {
            fx: k[0],
            fy: k[4],
            cx: k[2],
            cy: k[5],
        };
        k.validate()
            .map_err(|e| PyValueError::new_err(format!("K: {e}")))?;
        let m = small(pose, "pose", &[4, 4])?;
        let pose = occmap::io::pose::pose_from_matrix(&m)
            .map_err(|(_, e)| PyValueError::new_err(format!("pose: {e}")))?;
        let opts = DepthOptions {
            scale: depth_scale,
            trunc: depth_trunc,
            stride: depth_stride,
        };
        opts.check().map_err(py_err)?;
        let arr = big(depth, "depth", &["uint16", "float32", "float64"], 2)?;
        let (h, w) = (arr.shape()[0], arr.shape()[1]);
        if h > u32::MAX as usize || w > u32::MAX as usize {
            return Err(PyValueError::new_err("depth image is too large"));
        }
        let (h, w) = (h as u32, w as u32);
        let points = if let Ok(a) = arr.extract::<PyReadonlyArray2<u16>>() {
            let v = a.as_array();
            occmap::io::depth::depth_points(w, h, &k, &opts, |u, r| {
                let d = v[[r as usize, u as usize]];
                (d != 0).then_some(d as f64 * opts.scale)
            })
        } else if let Ok(a) = arr.extract::<PyReadonlyArray2<f32>>() {
            let v = a.as_array();
            occmap::io::depth::depth_points(w, h, &k, &opts, |u, r| {
                let z = v[[r as usize, u as usize]] as f64;
                (z.is_finite() && z > 0.0).then_some(z)
            })
        } else {
            let a = arr.extract::<PyReadonlyArray2<f64>>()?;
            let v = a.as_array();
            occmap::io::depth::depth_points(w, h, &k, &opts, |u, r| {
                let z = v[[r as usize, u as usize]];
                (z.is_finite() && z > 0.0).then_some(z)
            })
        };
        let cloud = PointCloud {
            points,
            sensor_origin: DVec3::ZERO,
            translation: pose.translation,
            rotation: pose.rotation,
        };
        self.insert(py, || Measurement::Cloud(cloud))
    }

    /// The map so far (a snapshot: the mapper stays usable).
    fn map(&mut self, py: Python<'_>) -> PyResult<PyMap> {
        let empty = MapConfig {
            dims: self.config.dims.unwrap_or(Dims::Two),
            ..self.config.config.clone()
        };
        let map = match self.slot() {
            Some(m) => py.detach(|| m.snapshot()).map_err(py_err)?,
            None => occmap::Map::new(empty),
        };
        Ok(PyMap::of(map))
    }

    /// Counts so far: scans, rays, dropped, cell_updates, batches.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let stats = self.with(|m| m.map(|m| m.stats().clone()).unwrap_or_default());
        json_to_py(py, &serde_json::to_value(stats).unwrap_or_default())
    }

    /// The engine the mapper runs on ("cpu (N threads)", the GPU's name), or
    /// None before the first insert.
    #[getter]
    fn backend(&self) -> Option<String> {
        self.with(|m| m.map(|m| m.backend_name()))
    }
}

/// A point as a Python tuple.
type Xyz = (f64, f64, f64);
/// `to_numpy`'s (array, origin, resolution).
type Grid<'py> = (Bound<'py, PyAny>, Xyz, f64);

/// An occupancy map: queries in world coordinates, arrays, files, pictures.
#[pyclass(name = "Map", module = "occmap", frozen)]
struct PyMap {
    file: MapFile,
}

impl PyMap {
    fn of(map: occmap::Map) -> Self {
        PyMap {
            file: MapFile { map, bt: None },
        }
    }
    fn map(&self) -> &occmap::Map {
        &self.file.map
    }
}

/// A (3,) point, or (N, 3) points ((N, 2) for a 2D map), as rows.
fn points_arg(
    py: Python<'_>,
    map: &occmap::Map,
    obj: &Bound<'_, PyAny>,
) -> PyResult<(Vec<[f64; 3]>, bool)> {
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| PyTypeError::new_err(format!("points: not an array of numbers ({e})")))?;
    let arr: numpy::PyReadonlyArrayDyn<f64> = arr.extract()?;
    let shape = arr.shape().to_vec();
    let cols_ok = |c: usize| c == 3 || (c == 2 && map.config.dims == Dims::Two);
    let v = arr.as_array();
    match shape.as_slice() {
        [c] if cols_ok(*c) => Ok((
            vec![std::array::from_fn(|a| if a < *c { v[[a]] } else { 0.0 })],
            true,
        )),
        [_, c] if cols_ok(*c) => {
            let rows = (0..shape[0])
                .map(|i| std::array::from_fn(|a| if a < *c { v[[i, a]] } else { 0.0 }))
                .collect();
            Ok((rows, false))
        }
        _ => Err(PyValueError::new_err(format!(
            "points must have shape (3,) or (N, 3){}, got {}",
            if map.config.dims == Dims::Two {
                " (or (N, 2) for a 2D map)"
            } else {
                ""
            },
            tuple(&shape)
        ))),
    }
}

fn state_code(s: CellState) -> i8 {
    match s {
        CellState::Unknown => -1,
        CellState::Free => 0,
        CellState::Occupied => 1,
    }
}

#[pymethods]
impl PyMap {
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

    /// Writes the map in the format its extension names: .occ, .bt
    /// (OctoMap), .pgm/.yaml (map_server, the layer at height `slice`),
    /// .npy (probabilities, or log-odds with `log_odds`). Returns the paths written.
    #[pyo3(signature = (path, slice=None, log_odds=false))]
    fn save(
        &self,
        py: Python<'_>,
        path: PathBuf,
        slice: Option<f64>,
        log_odds: bool,
    ) -> PyResult<Vec<PathBuf>> {
        let saved = py
            .detach(|| {
                job::save_map(
                    self.map(),
                    &path,
                    &job::SaveOptions {
                        slice_z: slice,
                        log_odds,
                        free: false,
                    },
                )
            })
            .map_err(py_err)?;
        Ok(saved.files)
    }

    /// `(array, origin, resolution)`: the dense grid of the known cells'
    /// box, exactly as the `.npy` export writes it (float32, NaN = unknown,
    /// 2D `[y][x]`, 3D `[z][y][x]`, origin the min corner of cell [0][0][0]).
    /// `layer`: "probability" or "logodds" (nats). `slice`: a height in
    /// metres; a 3D map then gives that layer as a 2D array.
    #[pyo3(signature = (layer="probability", slice=None))]
    fn to_numpy<'py>(
        &self,
        py: Python<'py>,
        layer: &str,
        slice: Option<f64>,
    ) -> PyResult<Grid<'py>> {
        use occmap::io::npy::{encode_npy, NpyValues};
        let values = match layer {
            "probability" => NpyValues::Probability,
            "logodds" | "log-odds" => NpyValues::LogOdds,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "invalid layer: `{layer}` (expected \"probability\" or \"logodds\")"
                )))
            }
        };
        let map = self.map();
        let r = map.config.resolution;
        let (bytes, meta) = py
            .detach(|| encode_npy(map, values, None))
            .map_err(py_err)?;
        let (shape, data) = npy_parts(&bytes)?;
        let o = &meta["origin"];
        let origin = [0, 1, 2].map(|a| o[a].as_f64().unwrap_or(0.0));
        let Some(z) = slice else {
            let a = ArrayD::from_shape_vec(IxDyn(&shape), data)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            return Ok((a.into_pyarray(py).into_any(), origin.into(), r));
        };
        if map.config.dims == Dims::Two {
            return Err(PyValueError::new_err(
                "invalid slice: a 2D map has one layer; slice is for 3D maps",
            ));
        }
        let layer = occmap::render::layer_of(map, Some(z)).map_err(py_err)?;
        let (nz, ny, nx) = (shape[0], shape[1], shape[2]);
        let first = (origin[2] / r).round() as i64;
        let i = layer as i64 - first;
        let plane = ny * nx;
        let cells = if (0..nz as i64).contains(&i) {
            data[i as usize * plane..(i as usize + 1) * plane].to_vec()
        } else {
            vec![f32::NAN; plane]
        };
        let a = Array2::from_shape_vec((ny, nx), cells)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let origin = (origin[0], origin[1], layer as f64 * r);
        Ok((a.into_pyarray(py).into_any(), origin, r))
    }

    /// States of world points: int8 codes UNKNOWN (-1), FREE (0), OCCUPIED
    /// (1); with `probability=True` occupancy probabilities (NaN = unknown).
    /// `points` (N, 3) (or (N, 2) for a 2D map) gives an array of N; one
    /// point (3,) a number.
    #[pyo3(signature = (points, probability=false))]
    fn occupancy<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        probability: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let map = self.map();
        let (rows, single) = points_arg(py, map, points)?;
        let cells = py
            .detach(|| {
                rows.iter()
                    .map(|p| map.cell_at_point(*p))
                    .collect::<Result<Vec<_>, _>>()
            })
            .map_err(py_err)?;
        if probability {
            let v: Vec<f64> = cells
                .iter()
                .map(|c| map.probability(*c).unwrap_or(f64::NAN))
                .collect();
            if single {
                return Ok(v[0].into_pyobject(py)?.into_any());
            }
            return Ok(Array1::from(v).into_pyarray(py).into_any());
        }
        let v: Vec<i8> = cells.iter().map(|c| state_code(map.state(*c))).collect();
        if single {
            return Ok(v[0].into_pyobject(py)?.into_any());
        }
        Ok(Array1::from(v).into_pyarray(py).into_any())
    }

    /// What the map holds at one point: a dict with state ("unknown",
    /// "free", "occupied"), probability (None if unknown), cell and center,
    /// as `occmap query --point --json` prints.
    fn query<'py>(
        &self,
        py: Python<'py>,
        point: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (rows, single) = points_arg(py, self.map(), point)?;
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
        d.set_item("center", q.center.to_vec())?;
        Ok(d)
    }

    /// The first occupied cell along the ray from `origin` in `direction`
    /// (OctoMap's castRay; the mapper's cell walk): a dict with cell, center,
    /// distance (origin to the cell's centre) and probability, or None when
    /// nothing is hit within `max_range` metres (default: the map's edge).
    #[pyo3(signature = (origin, direction, max_range=None))]
    fn cast_ray<'py>(
        &self,
        py: Python<'py>,
        origin: &Bound<'py, PyAny>,
        direction: &Bound<'py, PyAny>,
        max_range: Option<f64>,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let o = three(origin, "origin")?;
        let dir = three(direction, "direction")?;
        let map = self.map();
        let hit = py
            .detach(|| map.cast_ray(o, dir, max_range))
            .map_err(py_err)?;
        let Some(h) = hit else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("cell", h.cell.to_vec())?;
        d.set_item("center", h.center.to_vec())?;
        d.set_item("distance", h.distance)?;
        d.set_item("probability", h.probability)?;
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
                let mut add = |(c, v): (occmap::key::CellKey, i32)| {
                    if keep(v, l_occ) {
                        centers.extend(map.center_of(c));
                        probs.push(occmap::fixed::probability(v));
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

    /// Writes a picture (as `occmap render`): style "map-server" or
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
        use occmap::render::{Axis, RenderOptions, Slice, Style, View};
        let style: Style = parse("style", style)?;
        let slice = match slice {
            None => None,
            Some(v) => Some(match v.extract::<f64>() {
                Ok(at) => Slice { axis: Axis::Z, at },
                Err(_) => v
                    .extract::<String>()
                    .map_err(|_| {
                        PyTypeError::new_err("slice must be a height in metres or \"axis=metres\"")
                    })?
                    .parse::<Slice>()
                    .map_err(|e| PyValueError::new_err(format!("invalid slice: {e}")))?,
            }),
        };
        let view = match (slice, project, heightmap) {
            (None, None, false) => View::Auto,
            (Some(s), None, false) => View::Slice(s),
            (None, Some(a), false) => View::Project(parse::<Axis>("project", a)?),
            (None, None, true) => View::HeightMap,
            _ => {
                return Err(PyValueError::new_err(
                    "invalid view: give one of slice, project and heightmap",
                ))
            }
        };
        let opts = RenderOptions {
            style,
            view,
            estimate: parse("estimate", estimate)?,
            annotations,
            ..Default::default()
        };
        py.detach(|| occmap::render::render_png(self.map(), &opts, &path))
            .map_err(py_err)
    }

    /// The same dict as `occmap info --json`.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.file.info_json())
    }
}

/// The shape and float32 values of `.npy` bytes as `encode_npy` writes them.
fn npy_parts(bytes: &[u8]) -> PyResult<(Vec<usize>, Vec<f32>)> {
    let bad = || PyRuntimeError::new_err("internal: unexpected .npy layout");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + hlen]).map_err(|_| bad())?;
    let dims = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or_else(bad)?;
    let shape = dims
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| bad()))
        .collect::<PyResult<Vec<_>>>()?;
    let data = bytes[10 + hlen..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    Ok((shape, data))
}

/// Reads a map in any format occmap reads (.occ, OctoMap .bt), told by content.
#[pyfunction]
fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyMap> {
    let file = py.detach(|| MapFile::read(&path)).map_err(py_err)?;
    Ok(PyMap { file })
}

/// Compares two maps cell by cell in both directions: the dict of
/// `occmap compare --json` (agree, differ, only_a, only_b, agreement, exact).
#[pyfunction]
fn compare<'py>(py: Python<'py>, a: &PyMap, b: &PyMap) -> PyResult<Bound<'py, PyDict>> {
    let d = py.detach(|| occmap::compare(a.map(), b.map()));
    let out = PyDict::new(py);
    out.set_item("agree", d.agree)?;
    out.set_item("differ", d.differ)?;
    out.set_item("only_a", d.only_a)?;
    out.set_item("only_b", d.only_b)?;
    out.set_item("agreement", d.agreement())?;
    out.set_item("exact", d.is_exact())?;
    Ok(out)
}

/// Exactly what `occmap map PATHS...` does with the same flags: the inputs
/// (CARMEN logs, scan graphs, PCD/PLY files or directories, depth image
/// directories, scenes) mapped in order into one map. Planar inputs make a
/// 2D map, any 3D input a 3D map. Notes go to the `occmap` logger (INFO),
/// readings skipped under `skip_bad` to a warning.
#[pyfunction]
#[pyo3(signature = (paths, config=None, backend="auto", *, format=None, no_return=None,
    pose="laser", skip_bad=false, depth_scale=0.001, depth_trunc=None, depth_stride=1, up="z"))]
#[allow(clippy::too_many_arguments)]
fn map_files(
    py: Python<'_>,
    paths: &Bound<'_, PyAny>,
    config: Option<PyMapConfig>,
    backend: &str,
    format: Option<&str>,
    no_return: Option<f64>,
    pose: &str,
    skip_bad: bool,
    depth_scale: f64,
    depth_trunc: Option<f64>,
    depth_stride: u32,
    up: &str,
) -> PyResult<PyMap> {
    let paths: Vec<PathBuf> = match paths.extract::<PathBuf>() {
        Ok(p) => vec![p],
        Err(_) => paths
            .extract()
            .map_err(|_| PyTypeError::new_err("paths must be a path or a list of paths"))?,
    };
    let config = config_or_default(config);
    let backend: Backend = parse("backend", backend)?;
    let opts = InputOptions {
        format: format.map(|f| parse("format", f)).transpose()?,
        no_return,
        pose: parse("pose", pose)?,
        depth: DepthOptions {
            scale: depth_scale,
            trunc: depth_trunc,
            stride: depth_stride,
        },
        skip_bad,
        up: parse("up", up)?,
        ..Default::default()
    };
    let run = py
        .detach(|| job::map_files(&paths, &config.config, backend, &opts))
        .map_err(py_err)?;
    let warn = |msg: String| -> PyResult<()> {
        py.import("warnings")?.call_method1("warn", (msg,))?;
        Ok(())
    };
    // Notes (facts such as the no-return value chosen) go to the `occmap`
    // logger at INFO, as the CLI prints them to stderr.
    let log = py
        .import("logging")?
        .call_method1("getLogger", ("occmap",))?;
    for n in run.notes {
        log.call_method1("info", (n,))?;
    }
    if !run.skipped.is_empty() {
        let first: Vec<String> = run.skipped.iter().take(5).map(|e| e.to_string()).collect();
        warn(format!(
            "skipped {} bad reading(s) (skip_bad); the first: {}",
            run.skipped.len(),
            first.join("; ")
        ))?;
    }
    Ok(PyMap::of(run.run.map))
}

#[pymodule]
fn _occmap(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("UNKNOWN", state_code(CellState::Unknown))?;
    m.add("FREE", state_code(CellState::Free))?;
    m.add("OCCUPIED", state_code(CellState::Occupied))?;
    m.add_class::<PyMapConfig>()?;
    m.add_class::<PyMapper>()?;
    m.add_class::<PyMap>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(map_files, m)?)?;
    Ok(())
}
