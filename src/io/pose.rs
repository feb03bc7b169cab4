//! Pose files: a 4x4 camera-to-world (sensor-to-map) matrix as text, four
//! rows of four numbers (the 3DMatch / SUN3D `*.pose.txt` layout).

use crate::error::{Error, Result};
use glam::{DMat3, DQuat, DVec3};
use std::path::{Path, PathBuf};

/// A rigid pose: `p_map = rotation * p_sensor + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose3 {
    /// Where the sensor frame's origin is in the map (metres).
    pub translation: DVec3,
    /// How the sensor frame is turned.
    pub rotation: DQuat,
}

/// `dir/stem.pose.txt` for `dir/stem.ext` (also `frame-000000.depth.png` ->
/// `frame-000000.pose.txt`: every extension is stripped).
pub fn pose_file_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = name.split('.').next().unwrap_or("");
    path.with_file_name(format!("{stem}.pose.txt"))
}

/// Reads a 4x4 matrix pose file. The rotation block must be a rotation (to
/// 1e-3), and the last row `0 0 0 1`.
pub fn read_pose_matrix(path: &Path) -> Result<Pose3> {
    let text = super::read_text(path)?;
    let mut m = Vec::with_capacity(16);
    for (i, line) in text.lines().enumerate() {
        for (j, t) in line.split_whitespace().enumerate() {
            let v: f64 = t.parse().map_err(|_| {
                Error::input(
                    path,
                    i + 1,
                    format!("m[{}][{j}]", m.len() / 4),
                    format!("`{t}` is not a number"),
                )
            })?;
            if !v.is_finite() {
                return Err(Error::input(
                    path,
                    i + 1,
                    "",
                    format!("pose value {v} is not finite"),
                ));
            }
            m.push(v);
        }
    }
    if m.len() != 16 {
        return Err(Error::input(
            path,
            0,
            "",
            format!(
                "a pose file holds a 4x4 matrix (16 numbers), this one {}",
                m.len()
            ),
        ));
    }
    pose_from_matrix(&m).map_err(|(line, reason)| Error::input(path, line, "", reason))
}

/// The rigid pose of a row-major 4x4 matrix. The rotation block must be a
/// rotation (to 1e-3), and the last row `0 0 0 1`; otherwise the error gives
/// the offending row (1-based, 0 = the rotation block) and why.
pub fn pose_from_matrix(m: &[f64]) -> std::result::Result<Pose3, (usize, String)> {
    if m.len() != 16 || m.iter().any(|v| !v.is_finite()) {
        return Err((0, "a pose is a 4x4 matrix of finite numbers".to_string()));
    }
    let r = DMat3::from_cols_array(&[m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]]);
    let ortho = (r.transpose() * r - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .all(|e| e.abs() < 1e-3);
    if !ortho || r.determinant() < 0.0 {
        return Err((0, "the 3x3 block is not a rotation matrix".to_string()));
    }
    if (m[12], m[13], m[14], m[15]) != (0.0, 0.0, 0.0, 1.0) {
        return Err((4, "the last row must be `0 0 0 1`".to_string()));
    }
    Ok(Pose3 {
        translation: DVec3::new(m[3], m[7], m[11]),
        rotation: DQuat::from_mat3(&r).normalize(),
    })
}

/// `cloud` with the pose of a `NAME.pose.txt` beside `path`, when there is one.
pub fn with_pose_beside(
    path: &Path,
    mut cloud: crate::sensor::PointCloud,
) -> Result<crate::sensor::PointCloud> {
    let pf = pose_file_beside(path);
    if pf.is_file() {
        let p = read_pose_matrix(&pf)?;
        cloud.translation = p.translation;
        cloud.rotation = p.rotation;
    }
    Ok(cloud)
}
