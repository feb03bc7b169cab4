//! `Pose`: where a sensor is, as world-from-sensor (a point p in the
//! sensor frame is at `R p + t` in the map). One type for every insert: a
//! 4x4 matrix, `(xyz, quat_xyzw)` or a 2D `(x, y, theta)`.

use crate::arrays::small;
use glam::{DQuat, DVec3};
use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// A sensor pose, world-from-sensor: `Pose(m)` with m a 4x4 matrix,
/// `Pose((x, y, z), (qx, qy, qz, qw))`, or `Pose((x, y, theta))` in 2D
/// (theta in radians about +z). Every insert takes a Pose, or anything
/// `Pose(...)` takes, as its `pose`.
#[pyclass(name = "Pose", module = "occmap", frozen, from_py_object)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PyPose {
    pub translation: DVec3,
    pub rotation: DQuat,
    /// The (x, y, theta) a 2D pose was made from, kept as given so a laser
    /// scan's rays are those the CLI makes from the same numbers.
    pub planar: Option<[f64; 3]>,
    /// The matrix a pose was made from, kept as given (pickling, `matrix`).
    pub matrix: Option<[f64; 16]>,
}

impl PyPose {
    fn from_matrix(m: &[f64]) -> PyResult<Self> {
        let p = occmap::io::pose::pose_from_matrix(m)
            .map_err(|(_, e)| PyValueError::new_err(format!("pose: {e}")))?;
        Ok(PyPose {
            translation: p.translation,
            rotation: p.rotation,
            planar: None,
            matrix: Some(std::array::from_fn(|i| m[i])),
        })
    }

    fn from_xyz_quat(xyz: &Bound<'_, PyAny>, q: &Bound<'_, PyAny>) -> PyResult<Self> {
        let t = small(xyz, "pose translation", &[3])?;
        let q = small(q, "pose quaternion (x, y, z, w)", &[4])?;
        let quat = DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
        let norm = quat.length();
        if !(t.iter().all(|v| v.is_finite()) && (norm - 1.0).abs() < 1e-3) {
            return Err(PyValueError::new_err(format!(
                "pose: the translation must be finite and the quaternion (x, y, z, w) of length 1, got length {norm}"
            )));
        }
        Ok(PyPose {
            translation: DVec3::new(t[0], t[1], t[2]),
            rotation: quat.normalize(),
            planar: None,
            matrix: None,
        })
    }

    fn from_2d(v: &[f64]) -> PyResult<Self> {
        if !v.iter().all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "pose: (x, y, theta) must be finite, got ({}, {}, {})",
                v[0], v[1], v[2]
            )));
        }
        Ok(PyPose {
            translation: DVec3::new(v[0], v[1], 0.0),
            rotation: DQuat::from_rotation_z(v[2]),
            planar: Some([v[0], v[1], v[2]]),
            matrix: None,
        })
    }

    /// A pose argument: a Pose, or anything `Pose(...)` takes.
    pub fn of(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(p) = obj.cast::<PyPose>() {
            return Ok(*p.get());
        }
        if obj.is_none() {
            return Err(PyTypeError::new_err(
                "pose must be a Pose, a 4x4 matrix, (xyz, quat_xyzw) or (x, y, theta), got None",
            ));
        }
        // (xyz, quat): a pair whose second item has four numbers.
        if let Ok((xyz, q)) = obj.extract::<(Bound<'_, PyAny>, Bound<'_, PyAny>)>() {
            let q = crate::arrays::numpy_of(&q, "pose quaternion (x, y, z, w)")?;
            if q.len().ok() == Some(4) {
                return Self::from_xyz_quat(&xyz, &q);
            }
        }
        let obj = &crate::arrays::numpy_of(obj, "pose")?;
        let shape: Vec<usize> = obj
            .py()
            .import("numpy")?
            .call_method1("shape", (obj,))
            .and_then(|s| s.extract())
            .map_err(|_| {
                PyTypeError::new_err(
                    "pose must be a Pose, a 4x4 matrix, (xyz, quat_xyzw) or (x, y, theta)",
                )
            })?;
        match shape.as_slice() {
            [4, 4] => Self::from_matrix(&small(obj, "pose", &[4, 4])?),
            [3] => Self::from_2d(&small(obj, "pose", &[3])?),
            _ => Err(PyValueError::new_err(format!(
                "pose must be a 4x4 matrix, (xyz, quat_xyzw) or (x, y, theta), got shape {}",
                crate::arrays::tuple(&shape)
            ))),
        }
    }

    /// The 2D pose (x, y, theta) of a pose turned only about +z.
    pub fn planar(&self) -> PyResult<[f64; 3]> {
        if let Some(p) = self.planar {
            return Ok(p);
        }
        let (axis, angle) = self.rotation.to_axis_angle();
        let flat = angle.abs() < 1e-12 || (axis.x.abs() < 1e-9 && axis.y.abs() < 1e-9);
        if !flat || self.translation.z.abs() > 1e-9 {
            return Err(PyValueError::new_err(
                "pose: a laser scan's pose is planar (a turn about +z at z = 0); give (x, y, theta)",
            ));
        }
        let theta = if axis.z < 0.0 { -angle } else { angle };
        Ok([self.translation.x, self.translation.y, theta])
    }

    fn matrix16(&self) -> [f64; 16] {
        if let Some(m) = self.matrix {
            return m;
        }
        let r = glam::DMat3::from_quat(self.rotation);
        let t = self.translation;
        let (c0, c1, c2) = (r.x_axis, r.y_axis, r.z_axis);
        [
            c0.x, c1.x, c2.x, t.x, c0.y, c1.y, c2.y, t.y, c0.z, c1.z, c2.z, t.z, 0.0, 0.0, 0.0, 1.0,
        ]
    }
}

#[pymethods]
impl PyPose {
    #[new]
    #[pyo3(signature = (pose, quat_xyzw=None))]
    fn new(pose: &Bound<'_, PyAny>, quat_xyzw: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        match quat_xyzw {
            Some(q) => Self::from_xyz_quat(pose, q),
            None => Self::of(pose),
        }
    }

    /// The 4x4 world-from-sensor matrix.
    #[getter]
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = Array2::from_shape_vec((4, 4), self.matrix16().to_vec())
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(m.into_pyarray(py).into_any())
    }

    /// The sensor's position in the map (metres).
    #[getter]
    fn translation(&self) -> (f64, f64, f64) {
        self.translation.into()
    }

    /// The rotation as a unit quaternion (x, y, z, w).
    #[getter]
    fn quat_xyzw(&self) -> (f64, f64, f64, f64) {
        let q = self.rotation;
        (q.x, q.y, q.z, q.w)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyPose>().is_ok_and(|o| *o.get() == *self)
    }

    fn __repr__(&self) -> String {
        match self.planar {
            Some([x, y, t]) => format!("Pose(({x:?}, {y:?}, {t:?}))"),
            None => {
                let (t, q) = (self.translation, self.rotation);
                format!(
                    "Pose(({:?}, {:?}, {:?}), ({:?}, {:?}, {:?}, {:?}))",
                    t.x, t.y, t.z, q.x, q.y, q.z, q.w
                )
            }
        }
    }

    /// Pickles as the numbers it was made from.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let py = slf.py();
        let me = slf.get();
        let cls = py.get_type::<PyPose>().into_any();
        let args = if let Some(p) = me.planar {
            (p.to_vec(),).into_pyobject(py)?.into_any()
        } else if me.matrix.is_some() {
            (PyPose::matrix(me, py)?,).into_pyobject(py)?.into_any()
        } else {
            let t: Vec<f64> = me.translation.to_array().to_vec();
            let q = me.rotation;
            (t, vec![q.x, q.y, q.z, q.w]).into_pyobject(py)?.into_any()
        };
        Ok((cls, args))
    }
}
