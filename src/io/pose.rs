//! Pose files: a 4x4 camera-to-world (sensor-to-map) matrix as text, four
//! rows of four numbers (the 3DMatch / SUN3D `*.pose.txt` layout).

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

// pose_from_matrix lives in `crate::geometry`; its public path is here, beside
// the pose files it reads (Pose3's is `sensor::Pose3`).
pub use crate::geometry::pose_from_matrix;
use crate::geometry::Pose3;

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
