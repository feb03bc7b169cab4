//! `Mapper`: builds a map from NumPy measurements.
//!
//! The engine sits behind one lock. Every call takes it with the GIL
//! released, so calls from several threads run one after another (a
//! snapshot from a viewer thread waits for the insert that runs). A long
//! insert (`LONG` readings or more) runs on a worker thread while the
//! caller checks for signals every `POLL`: Ctrl-C raises KeyboardInterrupt
//! at once, and the worker stops soon after (between parts of a cloud's
//! rays, through the mapper's cancel flag while it prepares the rays and
//! between batches, and within the CPU engine's walks of a scan) and leaves
//! the mapper as it was before the call: the mapper undoes a cancelled
//! insert itself when none of its batches ran, else it is put back from a
//! snapshot taken first. So an interrupted insert leaves no trace. Shorter
//! inserts end before a signal is looked at, as any Python call does.

use crate::arrays::{big, points3, small, three, tuple, values1};
use crate::config::{config_or_default, PyMapConfig};
use crate::errors::{json_to_py, parse, positive, py_err};
use crate::map::PyMap;
use crate::pose::PyPose;
use glam::DVec3;
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use occmap::input::Up;
use occmap::io::depth::DepthOptions;
use occmap::sensor::Intrinsics;
use occmap::sensor::Measurement;
use occmap::sensor::{LaserScan, PointCloud, Pose2};
use occmap::MapperStats;
use occmap::{Backend, Dims, MapConfig};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

/// Readings from which an insert runs on a worker and can be interrupted
/// (the per-ray batch size: such a scan starts its own batch anyway).
const LONG: usize = occmap::engine::fixed::MAX_RAYS_PER_RAY_BATCH;

/// How often a waiting caller looks for signals.
const POLL: Duration = Duration::from_millis(40);

/// What the lock guards.
#[derive(Default)]
struct State {
    /// Started at construction when the dims are known, else at the first insert.
    mapper: Option<occmap::Mapper>,
    /// Counts of a mapper this one was restored from (a pickle, an
    /// interrupted insert): the stats are these plus the engine's own.
    base: MapperStats,
    /// Why the mapper is unusable (a failed restore), if it is.
    broken: Option<String>,
}

impl State {
    fn stats(&self) -> MapperStats {
        let s = self.mapper.as_ref().map(|m| m.stats().clone());
        let s = s.unwrap_or_default();
        let b = &self.base;
        MapperStats {
            scans: b.scans + s.scans,
            rays: b.rays + s.rays,
            dropped: b.dropped + s.dropped,
            cell_updates: b.cell_updates + s.cell_updates,
            batches: b.batches + s.batches,
        }
    }
}

/// Builds a map from measurements given as NumPy arrays.
///
/// `Mapper(config=None, backend="auto", up="z")`: backend "cpu", "gpu" (any
/// adapter, lavapipe included) or "auto" (a hardware GPU if there is one,
/// else the CPU); `up` the axis of the inputs' world frame that points up
/// ("y" for SUN3D/3DMatch frames), turned to the map's +z as `map_files`
/// does. Poses are world-from-sensor (`Pose`). Safe to share between
/// threads: calls run one at a time. Pickles as its map so far.
#[pyclass(name = "Mapper", module = "occmap", frozen)]
pub struct PyMapper {
    config: PyMapConfig,
    backend: Backend,
    up: Up,
    state: Arc<Mutex<State>>,
}

fn lock(state: &Mutex<State>) -> MutexGuard<'_, State> {
    // A poisoned lock means a panic inside a past call; each call either
    // finished or failed with an error, so the mapper is whole.
    state.lock().unwrap_or_else(|e| e.into_inner())
}

/// Maps one measurement into the state, starting the engine on the first
/// with the configured dims, or the measurement's. With `undo`, the mapper
/// is first snapshot and, if `undo` is set when the insert ends, put back.
fn insert_into(
    st: &mut State,
    config: &PyMapConfig,
    backend: Backend,
    m: Measurement,
    undo: Option<&Arc<AtomicBool>>,
) -> occmap::Result<()> {
    if let Some(why) = &st.broken {
        return Err(occmap::Error::Internal(why.clone()));
    }
    if st.mapper.is_none() {
        let c = MapConfig {
            dims: config.dims.unwrap_or(m.dims()),
            ..config.config.clone()
        };
        st.mapper = Some(occmap::Mapper::new(c, backend)?);
    }
    let stats = st.stats();
    let mapper = st.mapper.as_mut().expect("started above");
    let Some(undo) = undo else {
        return mapper.insert_scan(&m.to_scan(mapper.config())?);
    };
    // Interrupted while it waited for the lock, or while the rays were
    // made: nothing to do or undo.
    let stop = || undo.load(Ordering::SeqCst);
    let scan = match &m {
        Measurement::Cloud(c) => match cloud_scan(c, mapper.config(), &stop)? {
            Some(scan) => scan,
            None => return Ok(()),
        },
        _ => m.to_scan(mapper.config())?,
    };
    if stop() {
        return Ok(());
    }
    let before = (mapper.snapshot()?, stats);
    let own = mapper.stats().clone();
    mapper.set_cancel(Some(undo.clone()));
    let result = mapper.insert_scan(&scan);
    mapper.set_cancel(None);
    // The mapper undoes an insert it stopped before any of its batches ran
    // (every per-scan insert); one that ran whole (the signal came as it
    // ended) or in part is put back from the snapshot.
    let undone = matches!(result, Err(occmap::Error::Cancelled(_))) && mapper.stats() == &own;
    if !undone && (undo.load(Ordering::SeqCst) || result.is_err()) {
        let (map, stats) = before;
        match occmap::Mapper::from_map(map, backend) {
            Ok(m) => (st.mapper, st.base) = (Some(m), stats),
            Err(e) => st.broken = Some(format!("the mapper was lost undoing an insert: {e}")),
        }
    }
    result
}

/// `Measurement::Cloud(c).to_scan(config)`, made a part at a time so that
/// it ends (None) soon after `stop` says so.
fn cloud_scan(
    c: &PointCloud,
    config: &MapConfig,
    stop: &(dyn Fn() -> bool + Sync),
) -> occmap::Result<Option<occmap::Scan>> {
    use rayon::prelude::*;
    const PART: usize = 1 << 18;
    let frame = c.rays()?;
    let mut rays = Vec::with_capacity(c.points.len());
    for first in (0..c.points.len()).step_by(PART) {
        if stop() {
            return Ok(None);
        }
        let part = first..(first + PART).min(c.points.len());
        let made: Vec<_> = part
            .into_par_iter()
            .with_min_len(4096)
            .filter_map(|i| frame.ray(i))
            .collect();
        rays.extend(made);
    }
    let mut scan = occmap::Scan {
        dropped: (c.points.len() - rays.len()) as u64,
        rays,
    };
    if config.ignore_no_return {
        let before = scan.rays.len();
        scan.rays.retain(|r| r.kind == occmap::RayKind::Hit);
        scan.dropped += (before - scan.rays.len()) as u64;
    }
    Ok(Some(scan))
}

fn lock_rx<T>(rx: &Mutex<T>) -> MutexGuard<'_, T> {
    rx.lock().unwrap_or_else(|e| e.into_inner())
}

impl PyMapper {
    /// Maps one measurement (made by `m`, the GIL released).
    fn insert(
        &self,
        py: Python<'_>,
        readings: usize,
        m: impl FnOnce() -> Measurement + Send + 'static,
    ) -> PyResult<()> {
        let (config, backend) = (self.config.clone(), self.backend);
        if readings < LONG {
            return py
                .detach(|| insert_into(&mut lock(&self.state), &config, backend, m(), None))
                .map_err(py_err);
        }
        let (state, undo) = (self.state.clone(), Arc::new(AtomicBool::new(false)));
        let (tx, rx) = std::sync::mpsc::channel();
        // A Receiver is not Sync; the lock lets the GIL-free wait borrow it.
        let rx = Mutex::new(rx);
        let flag = undo.clone();
        std::thread::Builder::new()
            .name("occmap-insert".into())
            .spawn(move || {
                let r = insert_into(&mut lock(&state), &config, backend, m(), Some(&flag));
                let _ = tx.send(r);
            })
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start a thread: {e}")))?;
        loop {
            match py.detach(|| lock_rx(&rx).recv_timeout(POLL)) {
                Ok(r) => return r.map_err(py_err),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        // The worker puts the mapper back when its insert ends.
                        undo.store(true, Ordering::SeqCst);
                        return Err(e);
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(PyRuntimeError::new_err("internal: the insert thread died"))
                }
            }
        }
    }

    /// A cloud in the map frame made from sensor-frame points and a pose
    /// (turned by `up`).
    fn cloud(&self, points: Vec<DVec3>, sensor_origin: DVec3, pose: &PyPose) -> Measurement {
        let turn = self.up.to_z();
        Measurement::Cloud(PointCloud {
            points,
            sensor_origin,
            translation: turn * pose.translation,
            rotation: (turn * pose.rotation).normalize(),
        })
    }

    /// A warning when a 3D measurement goes into a 2D map, whose cells
    /// take x and y only.
    fn warn_if_flat(&self, py: Python<'_>, what: &str) -> PyResult<()> {
        let dims = self.with(py, |st| st.mapper.as_ref().map(|m| m.config().dims));
        if dims.or(self.config.dims) == Some(Dims::Two) {
            let msg = format!(
                "a {what} into a 2D map: its z is dropped (make the Mapper with MapConfig(dims=\"3d\") for a 3D map)"
            );
            py.import("warnings")?.call_method1("warn", (msg,))?;
        }
        Ok(())
    }

    fn with<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut State) -> T + Send) -> T {
        py.detach(|| f(&mut lock(&self.state)))
    }
}

const IDENTITY: PyPose = PyPose {
    translation: DVec3::ZERO,
    rotation: glam::DQuat::IDENTITY,
    planar: None,
    matrix: None,
};

#[pymethods]
impl PyMapper {
    #[new]
    #[pyo3(signature = (config=None, backend="auto", up="z"))]
    fn new(py: Python<'_>, config: Option<PyMapConfig>, backend: &str, up: &str) -> PyResult<Self> {
        let config = config_or_default(config);
        let backend: Backend = parse("backend", backend)?;
        let up: Up = parse("up", up)?;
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
            up,
            state: Arc::new(Mutex::new(State {
                mapper,
                ..Default::default()
            })),
        })
    }

    /// Inserts a point cloud, all hits seen from one sensor origin: `points`
    /// (N, 3) float32 or float64. Without `pose` they are in the map frame
    /// and `origin` (3,) is the sensor's position; with `pose` (a `Pose`,
    /// world-from-sensor) they are in the sensor frame and `origin` (default
    /// (0, 0, 0)) is the sensor origin in that frame. Non-finite points are
    /// dropped.
    #[pyo3(signature = (points, origin=None, *, pose=None))]
    fn insert_pointcloud(
        &self,
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        origin: Option<&Bound<'_, PyAny>>,
        pose: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let pose = pose.map(PyPose::of).transpose()?;
        let origin = match (origin, &pose) {
            (Some(o), _) => {
                let o = three(o, "origin")?;
                if !o.iter().all(|v| v.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "origin must be finite, got ({}, {}, {})",
                        o[0], o[1], o[2]
                    )));
                }
                DVec3::from_array(o)
            }
            (None, Some(_)) => DVec3::ZERO,
            (None, None) => {
                return Err(PyValueError::new_err(
                    "give origin (points in the map frame, seen from there) or pose (points in the sensor frame)",
                ))
            }
        };
        let arr = big(points, "points", &["float32", "float64"], 2)?;
        if arr.shape()[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "points must have shape (N, 3), got {}",
                tuple(arr.shape())
            )));
        }
        self.warn_if_flat(py, "3D point cloud")?;
        let cloud = self.cloud(points3(&arr)?, origin, &pose.unwrap_or(IDENTITY));
        self.insert(py, arr.shape()[0], || cloud)
    }

    /// Inserts a planar laser scan: beam i at `theta + angle_min + i *
    /// angle_increment` from `pose` (x, y, theta), or a `Pose` turned only
    /// about +z. Readings at or past `range_max` saw nothing (they clear
    /// free space); NaN, negative and below-`range_min` readings are dropped.
    #[pyo3(signature = (ranges, angle_min, angle_increment, pose, range_min=0.0, range_max=None))]
    #[allow(clippy::too_many_arguments)]
    fn insert_laser_scan(
        &self,
        py: Python<'_>,
        ranges: &Bound<'_, PyAny>,
        angle_min: f64,
        angle_increment: f64,
        pose: &Bound<'_, PyAny>,
        range_min: f64,
        range_max: Option<f64>,
    ) -> PyResult<()> {
        let [x, y, theta] = PyPose::of(pose)?.planar()?;
        let arr = big(ranges, "ranges", &["float32", "float64"], 1)?;
        let ranges = values1(&arr)?;
        let n = ranges.len();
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
        self.insert(py, n, || Measurement::Laser(scan))
    }

    /// Inserts a depth image: `depth` (H, W) uint16 in units of
    /// `depth_scale` metres (0 = no reading) or float32/float64 metres (NaN
    /// or <= 0 = no reading); `K` the 3x3 camera matrix; `pose` the camera
    /// (world-from-camera: a 4x4 matrix or any `Pose`). Back-projection as
    /// for depth image directories.
    #[pyo3(signature = (depth, K, pose, depth_scale=0.001, depth_trunc=None, depth_stride=None))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn insert_depth(
        &self,
        py: Python<'_>,
        depth: &Bound<'_, PyAny>,
        K: &Bound<'_, PyAny>,
        pose: &Bound<'_, PyAny>,
        depth_scale: f64,
        depth_trunc: Option<f64>,
        depth_stride: Option<&Bound<'_, PyAny>>,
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
        let pose = PyPose::of(pose)?;
        let bad = |name: &str, v: f64| {
            PyValueError::new_err(format!("{name} must be finite and > 0, got {v}"))
        };
        if !(depth_scale.is_finite() && depth_scale > 0.0) {
            return Err(bad("depth_scale", depth_scale));
        }
        if let Some(t) = depth_trunc.filter(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(bad("depth_trunc", t));
        }
        let opts = DepthOptions {
            scale: depth_scale,
            trunc: depth_trunc,
            stride: depth_stride.map_or(Ok(1), |s| positive("depth_stride", s))?,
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
        self.warn_if_flat(py, "depth image")?;
        let n = points.len();
        let cloud = self.cloud(points, DVec3::ZERO, &pose);
        self.insert(py, n, || cloud)
    }

    /// The map so far (a snapshot: the mapper stays usable). From another
    /// thread it waits for the insert that runs.
    fn map(&self, py: Python<'_>) -> PyResult<PyMap> {
        let empty = MapConfig {
            dims: self.config.dims.unwrap_or(Dims::Two),
            ..self.config.config.clone()
        };
        let map = self
            .with(py, |st| match (&st.broken, st.mapper.as_mut()) {
                (Some(why), _) => Err(occmap::Error::Internal(why.clone())),
                (None, Some(m)) => m.snapshot(),
                (None, None) => Ok(occmap::Map::new(empty)),
            })
            .map_err(py_err)?;
        Ok(PyMap::of(map))
    }

    /// Counts so far: scans, rays, dropped, cell_updates, batches.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let stats = self.with(py, |st| st.stats());
        json_to_py(py, &serde_json::to_value(stats).unwrap_or_default())
    }

    /// The engine the mapper runs on ("cpu (N threads)", the GPU's name), or
    /// None before the first insert.
    #[getter]
    fn backend(&self, py: Python<'_>) -> Option<String> {
        self.with(py, |st| st.mapper.as_ref().map(|m| m.backend_name()))
    }

    /// Pickles (and copies) as its configuration and its map so far: the
    /// copy goes on from there as `Mapper` would.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let py = slf.py();
        let me = slf.get();
        let snapshot = me.with(py, |st| -> occmap::Result<_> {
            let stats = st.stats();
            let map = st.mapper.as_mut().map(|m| m.snapshot()).transpose()?;
            Ok((map.map(|m| occmap::io::occ::encode_occ(&m)), stats))
        });
        let (occ, stats) = snapshot.map_err(py_err)?;
        let f = py.import("occmap._occmap")?.getattr("_mapper_from_state")?;
        let occ = occ.map(|b| pyo3::types::PyBytes::new(py, &b));
        let args = (
            me.config.clone(),
            occmap::text::name_of(&me.backend),
            occmap::text::name_of(&me.up),
            occ,
            (
                stats.scans,
                stats.rays,
                stats.dropped,
                stats.cell_updates,
                stats.batches,
            ),
        );
        Ok((f, args.into_pyobject(py)?.into_any()))
    }

    fn __copy__(slf: &Bound<'_, Self>) -> PyResult<Py<PyAny>> {
        let (f, args) = Self::__reduce__(slf)?;
        Ok(f.call1(args.cast_into::<pyo3::types::PyTuple>()?)?.unbind())
    }

    fn __deepcopy__(slf: &Bound<'_, Self>, _memo: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        Self::__copy__(slf)
    }
}

/// The inverse of `Mapper.__reduce__` (pickling's constructor).
#[pyfunction]
pub fn _mapper_from_state(
    py: Python<'_>,
    config: PyMapConfig,
    backend: &str,
    up: &str,
    occ: Option<Vec<u8>>,
    stats: (u64, u64, u64, u64, u64),
) -> PyResult<PyMapper> {
    let backend: Backend = parse("backend", backend)?;
    let up: Up = parse("up", up)?;
    let (scans, rays, dropped, cell_updates, batches) = stats;
    let base = MapperStats {
        scans,
        rays,
        dropped,
        cell_updates,
        batches,
    };
    let mapper = match occ {
        None => None,
        Some(bytes) => Some(
            py.detach(|| -> occmap::Result<_> {
                let mut map =
                    occmap::io::occ::decode_occ(&bytes, std::path::Path::new("<pickle>"))?;
                map.config = MapConfig {
                    dims: map.config.dims,
                    ..config.config.clone()
                };
                occmap::Mapper::from_map(map, backend)
            })
            .map_err(py_err)?,
        ),
    };
    // Counts went with the map; the new engine starts from zero.
    let base = if mapper.is_some() {
        base
    } else {
        MapperStats::default()
    };
    Ok(PyMapper {
        config,
        backend,
        up,
        state: Arc::new(Mutex::new(State {
            mapper,
            base,
            broken: None,
        })),
    })
}
