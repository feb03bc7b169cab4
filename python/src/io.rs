//! Files, arrays and pictures of maps: load, save, compare, `map_files`,
//! `to_numpy`/`from_numpy`, `render_png` and pickling's `.occ` bytes.

use crate::arrays::{big, three, tuple};
use crate::config::{config_or_default, PyMapConfig};
use crate::errors::{json_to_py, parse, positive, py_err};
use crate::map::{Grid, PyMap};
use numpy::ndarray::{Array2, ArrayD, Dimension, IxDyn};
use numpy::{IntoPyArray, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use occmap::input::InputOptions;
use occmap::io::depth::DepthOptions;
use occmap::job::{self, MapFile};
use occmap::render::{Axis, Slice};
use occmap::{Backend, Dims};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

/// A slice argument: a height in metres, or "axis=metres" ("z=1.2").
fn slice_arg(v: &Bound<'_, PyAny>) -> PyResult<Slice> {
    if let Ok(at) = v.extract::<f64>() {
        return Ok(Slice { axis: Axis::Z, at });
    }
    v.extract::<String>()
        .map_err(|_| {
            PyTypeError::new_err("slice must be a height in metres or \"axis=metres\" (\"z=1.2\")")
        })?
        .parse::<Slice>()
        .map_err(|e| PyValueError::new_err(format!("invalid slice: {e}")))
}

/// Reads a map in any format occmap reads (.occ, OctoMap .bt), told by content.
#[pyfunction]
pub fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyMap> {
    let file = py.detach(|| MapFile::read(&path)).map_err(py_err)?;
    Ok(PyMap::of_file(file))
}

/// The inverse of `Map.__reduce__` (pickling's constructor).
#[pyfunction]
pub fn _map_from_occ(py: Python<'_>, occ: Vec<u8>) -> PyResult<PyMap> {
    py.detach(|| occmap::io::occ::decode_occ(&occ, Path::new("<pickle>")))
        .map(PyMap::of)
        .map_err(py_err)
}

/// Compares two maps cell by cell in both directions: the dict `occmap
/// compare --json` prints (by class: confusion, agree, known_in_either,
/// agreement, exact, examples); with `exact=True` that of `occmap compare
/// --exact --json`, which adds the bit-for-bit counts as `exact_cells`.
/// Maps of different resolutions raise ValueError.
#[pyfunction]
#[pyo3(signature = (a, b, exact=false))]
pub fn compare<'py>(
    py: Python<'py>,
    a: &PyMap,
    b: &PyMap,
    exact: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let v = py
        .detach(|| occmap::text::compare_json(a.map(), b.map(), exact))
        .map_err(py_err)?;
    json_to_py(py, &v)
}

/// `Map.save`.
pub fn save(
    py: Python<'_>,
    map: &occmap::Map,
    path: PathBuf,
    slice: Option<&Bound<'_, PyAny>>,
    log_odds: bool,
) -> PyResult<Vec<PathBuf>> {
    let slice_z = match slice.map(slice_arg).transpose()? {
        None => None,
        Some(Slice { axis: Axis::Z, at }) => Some(at),
        Some(_) => {
            return Err(PyValueError::new_err(
                "invalid slice: files hold horizontal layers; give a height (\"z=1.2\" or 1.2)",
            ))
        }
    };
    check_save(map, &path, slice_z, log_odds)?;
    let opts = job::SaveOptions {
        slice_z,
        log_odds,
        free: false,
    };
    let saved = py
        .detach(|| job::save_map(map, &path, &opts))
        .map_err(py_err)?;
    Ok(saved.files)
}

/// What `job::save_map` refuses, said with this method's keywords (the
/// library speaks of the command line's flags).
fn check_save(
    map: &occmap::Map,
    path: &std::path::Path,
    slice_z: Option<f64>,
    log_odds: bool,
) -> PyResult<()> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let at = path.display();
    let map_server = matches!(ext.as_str(), "pgm" | "yaml");
    if slice_z.is_some() && !(map_server || ext == "npy") {
        return Err(PyValueError::new_err(format!(
            "{at}: slice applies to .pgm, .yaml and .npy files, not to a .{ext} file"
        )));
    }
    if log_odds && ext != "npy" {
        return Err(PyValueError::new_err(format!(
            "{at}: log_odds applies to .npy files, not to a .{ext} file"
        )));
    }
    if !map_server {
        return Ok(());
    }
    if map.config.dims == Dims::Three && slice_z.is_none() {
        return Err(PyValueError::new_err(format!(
            "{at}: a 3D map exports to map_server one layer at a time: give slice (a height in metres, or \"z=1.2\")"
        )));
    }
    let layer = occmap::render::layer_of(map, slice_z).map_err(py_err)?;
    if !map.known_cells().any(|(c, _)| c[2] == layer) {
        let z = slice_z.map_or(String::new(), |z| format!(" (slice {z} m)"));
        return Err(PyValueError::new_err(format!(
            "{at}: the map has no known cells in layer z={layer}{z}: give slice at a height the map has cells"
        )));
    }
    Ok(())
}

fn values_of(layer: &str) -> PyResult<occmap::io::npy::NpyValues> {
    use occmap::io::npy::NpyValues;
    match layer {
        "probability" => Ok(NpyValues::Probability),
        "logodds" | "log-odds" => Ok(NpyValues::LogOdds),
        _ => Err(PyValueError::new_err(format!(
            "invalid layer: `{layer}` (expected \"probability\" or \"logodds\")"
        ))),
    }
}

/// `Map.to_numpy`: the `.npy` export's grid, its values moved into the
/// NumPy array (one grid in memory, no encoding).
pub fn to_numpy<'py>(
    py: Python<'py>,
    map: &occmap::Map,
    layer: &str,
    slice: Option<f64>,
) -> PyResult<Grid<'py>> {
    let values = values_of(layer)?;
    let r = map.config.resolution;
    let layer = match slice {
        None => None,
        Some(_) if map.config.dims == Dims::Two => {
            return Err(PyValueError::new_err(
                "invalid slice: a 2D map has one layer; slice is for 3D maps",
            ))
        }
        Some(z) => Some(occmap::render::layer_of(map, Some(z)).map_err(py_err)?),
    };
    let dense = py
        .detach(|| occmap::io::npy::dense(map, values, None))
        .map_err(py_err)?;
    let [nx, ny, nz] = dense.n.map(|n| n as usize);
    let o = dense.lo.map(|v| occmap::text::round_to(v as f64 * r, 9));
    let bad = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
    let Some(z) = layer else {
        let shape: Vec<usize> = if map.config.dims == Dims::Two {
            vec![ny, nx]
        } else {
            vec![nz, ny, nx]
        };
        let a = ArrayD::from_shape_vec(IxDyn(&shape), dense.data).map_err(bad)?;
        return Ok((a.into_pyarray(py).into_any(), (o[0], o[1], o[2]), r));
    };
    // One layer of the whole map's box (all NaN where the layer has none).
    let i = z as i64 - dense.lo[2];
    let plane = ny * nx;
    let cells = if (0..nz as i64).contains(&i) {
        dense.data[i as usize * plane..(i as usize + 1) * plane].to_vec()
    } else {
        vec![f32::NAN; plane]
    };
    let a = Array2::from_shape_vec((ny, nx), cells).map_err(bad)?;
    Ok((a.into_pyarray(py).into_any(), (o[0], o[1], z as f64 * r), r))
}

/// `Map.from_numpy`.
pub fn from_numpy(
    py: Python<'_>,
    array: &Bound<'_, PyAny>,
    origin: &Bound<'_, PyAny>,
    resolution: f64,
    layer: &str,
    config: Option<PyMapConfig>,
) -> PyResult<occmap::Map> {
    let values = values_of(layer)?;
    let array = &crate::arrays::numpy_of(array, "array")?;
    let ndim: usize = py
        .import("numpy")?
        .call_method1("ndim", (array,))?
        .extract()?;
    let arr = big(array, "array", &["float32", "float64"], ndim)?;
    let dims = match arr.ndim() {
        2 => Dims::Two,
        3 => Dims::Three,
        _ => {
            return Err(PyValueError::new_err(format!(
                "array must be 2D [y][x] or 3D [z][y][x], got shape {}",
                tuple(arr.shape())
            )))
        }
    };
    let o = three(origin, "origin")?;
    let c = config_or_default(config);
    let config = occmap::MapConfig {
        resolution,
        dims,
        ..c.config
    };
    config.validate().map_err(py_err)?;
    if !o.iter().all(|v| v.is_finite()) {
        return Err(PyValueError::new_err("origin must be finite"));
    }
    let first = o.map(|v| (v / resolution).round() as i64);
    let a: PyReadonlyArrayDyn<f64> = py
        .import("numpy")?
        .call_method1("asarray", (arr, "float64"))?
        .extract()?;
    let v = a.as_array();
    let shape = v.shape().to_vec();
    let limit = occmap::engine::fixed::MAX_COORD_CELLS;
    let (nz, ny, nx) = match dims {
        Dims::Two => (1, shape[0], shape[1]),
        Dims::Three => (shape[0], shape[1], shape[2]),
    };
    let far = |a: usize, n: usize| first[a].abs() + n as i64 >= limit;
    if far(0, nx) || far(1, ny) || (dims == Dims::Three && far(2, nz)) {
        return Err(PyValueError::new_err(format!(
            "the grid reaches past {limit} cells from the map origin"
        )));
    }
    let mut map = occmap::Map::new(config);
    for (idx, &p) in v.indexed_iter() {
        if p.is_nan() {
            continue;
        }
        let (z, y, x) = match dims {
            Dims::Two => (0, idx[0], idx[1]),
            Dims::Three => (idx[0], idx[1], idx[2]),
        };
        let l = match values {
            occmap::io::npy::NpyValues::Probability => {
                if !(p > 0.0 && p < 1.0) {
                    return Err(PyValueError::new_err(format!(
                        "array[{}]: a probability must be between 0 and 1 (exclusive), got {p}",
                        idx.slice()
                            .iter()
                            .map(|i| i.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )));
                }
                occmap::engine::fixed::logit(p)
            }
            occmap::io::npy::NpyValues::LogOdds => p,
        };
        if l.is_nan() || l.abs() >= 1e6 {
            return Err(PyValueError::new_err(format!(
                "array: log-odds must be NaN or finite and under 1e6 nats, got {l}"
            )));
        }
        let zc = if dims == Dims::Two {
            0
        } else {
            first[2] + z as i64
        };
        let cell = [
            (first[0] + x as i64) as i32,
            (first[1] + y as i64) as i32,
            zc as i32,
        ];
        map.set(cell, occmap::engine::fixed::to_fixed(l));
    }
    Ok(map)
}

#[allow(clippy::too_many_arguments)]
pub fn render_png(
    py: Python<'_>,
    map: &occmap::Map,
    path: PathBuf,
    style: &str,
    slice: Option<&Bound<'_, PyAny>>,
    project: Option<&str>,
    heightmap: bool,
    estimate: &str,
    annotations: bool,
) -> PyResult<(u32, u32)> {
    use occmap::render::{RenderOptions, Style, View};
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() != Some("png") {
        return Err(PyValueError::new_err(format!(
            "{}: render_png writes PNG pictures; name the file .png",
            path.display()
        )));
    }
    let style: Style = parse("style", style)?;
    let slice = slice.map(slice_arg).transpose()?;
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
    py.detach(|| occmap::render::render_png(map, &opts, &path))
        .map_err(py_err)
}

/// Exactly what `occmap map PATHS...` does with the same flags: the inputs
/// (CARMEN logs, scan graphs, PCD/PLY files or directories, depth image
/// directories, ROS 2 bags, scenes) mapped in order into one map. For bags,
/// `topic` (a name or a list), `fixed_frame`, `pose_topic` and `strict` are
/// `--topic`, `--fixed-frame`, `--pose-topic` and `--strict`. CARMEN
/// no-returns are dropped unless `clear_no_return` (`--clear-no-return`). Planar inputs make a
/// 2D map, any 3D input a 3D map. Notes go to the `occmap` logger (INFO),
/// readings skipped under `skip_bad` to a warning.
#[pyfunction]
#[pyo3(signature = (paths, config=None, backend="auto", *, format=None, no_return=None,
    pose="laser", skip_bad=false, depth_scale=0.001, depth_trunc=None, depth_stride=None, up="z",
    topic=None, fixed_frame=None, pose_topic=None, strict=false, clear_no_return=false))]
#[allow(clippy::too_many_arguments)]
pub fn map_files(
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
    depth_stride: Option<&Bound<'_, PyAny>>,
    up: &str,
    topic: Option<&Bound<'_, PyAny>>,
    fixed_frame: Option<String>,
    pose_topic: Option<String>,
    strict: bool,
    clear_no_return: bool,
) -> PyResult<PyMap> {
    // ROS 2 bags: `--topic` (one or several), `--fixed-frame`,
    // `--pose-topic`, `--strict`.
    let topics: Vec<String> = match topic {
        None => Vec::new(),
        Some(t) => match t.extract::<String>() {
            Ok(one) => vec![one],
            Err(_) => t.extract().map_err(|_| {
                PyTypeError::new_err("topic must be a topic name or a list of them")
            })?,
        },
    };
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
        clear_no_return,
        pose: parse("pose", pose)?,
        depth: DepthOptions {
            scale: depth_scale,
            trunc: depth_trunc,
            stride: depth_stride.map_or(Ok(1), |s| positive("depth_stride", s))?,
        },
        skip_bad,
        up: parse("up", up)?,
        bag: occmap::io::bag::BagOptions {
            topics,
            fixed_frame,
            pose_topic,
            strict,
        },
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
