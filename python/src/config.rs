//! `MapConfig`: the fields, defaults and checks of `occmap map`'s flags,
//! with value equality and pickling (all fields, through JSON).

use crate::errors::{parse, positive, py_err, short_repr, type_name};
use occmap::{Dims, MapConfig, Policy, SensorModel};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// Map configuration: the fields, defaults and checks of `occmap map`'s flags.
///
/// resolution: cell edge (m, 0.05); max_range: rays are cut there (m, 30);
/// policy: "per-scan" or "per-ray"; model: "constant", "gaussian" or
/// "sonar"; p_hit, p_miss: probabilities of a hit and a miss (0.7, 0.4);
/// clamp_min, clamp_max: the probability clamps (0.1192, 0.971); counts:
/// keep hit/miss counts (False); min_range: shorter rays are dropped (m, 0);
/// batch_scans: scans per GPU batch (32); sigma: the Gaussian model's
/// standard deviation (m, 0.05); ignore_no_return: drop no-return readings
/// (False); dims: "2d", "3d" or None: a Mapper then takes it from its first
/// insert (laser scans 2D, clouds and depth 3D) and `map_files` from its
/// inputs, as `occmap map` does. Equal configs compare equal; configs
/// pickle and copy.
#[pyclass(name = "MapConfig", module = "occmap", frozen, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct PyMapConfig {
    pub config: MapConfig,
    pub dims: Option<Dims>,
}

#[pymethods]
impl PyMapConfig {
    #[new]
    #[pyo3(
        text_signature = "(resolution=0.05, max_range=30.0, policy='per-scan', model='constant', p_hit=0.7, p_miss=0.4, clamp_min=0.1192, clamp_max=0.971, counts=False, *, min_range=0.0, batch_scans=32, sigma=0.05, ignore_no_return=False, dims=None)"
    )]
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
        let batch_scans: Option<u32> = match batch_scans {
            Some(v) if !v.is_none() => Some(positive("batch_scans", &v)?),
            _ => None,
        };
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

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyMapConfig>().is_ok_and(|o| *o.get() == *self)
    }

    /// Pickles as JSON of every field (the ones the constructor does not
    /// take too, such as a loaded map's occupied threshold).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let me = slf.get();
        let json = serde_json::json!({
            "config": me.config,
            "dims": me.dims.map(dims_name),
        });
        let f = slf
            .py()
            .import("occmap._occmap")?
            .getattr("_config_from_json")?;
        Ok((f, (json.to_string(),)))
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
            PyTypeError::new_err(format!(
                "{field} must be {expected}, got {} {}",
                type_name(&v),
                short_repr(&v)
            ))
        }),
    }
}

pub fn py_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

pub fn dims_name(d: Dims) -> &'static str {
    match d {
        Dims::Two => "2d",
        Dims::Three => "3d",
    }
}

pub fn config_or_default(config: Option<PyMapConfig>) -> PyMapConfig {
    config.unwrap_or_else(|| PyMapConfig {
        config: MapConfig::default(),
        dims: None,
    })
}

/// The inverse of `MapConfig.__reduce__` (pickling's constructor).
#[pyfunction]
pub fn _config_from_json(json: &str) -> PyResult<PyMapConfig> {
    let bad = |e: String| PyValueError::new_err(format!("not a pickled MapConfig: {e}"));
    let v: serde_json::Value = serde_json::from_str(json).map_err(|e| bad(e.to_string()))?;
    let config: MapConfig =
        serde_json::from_value(v["config"].clone()).map_err(|e| bad(e.to_string()))?;
    config.validate().map_err(py_err)?;
    let dims = match v["dims"].as_str() {
        None => None,
        Some("2d") => Some(Dims::Two),
        Some("3d") => Some(Dims::Three),
        Some(s) => return Err(bad(format!("dims {s}"))),
    };
    Ok(PyMapConfig { config, dims })
}
