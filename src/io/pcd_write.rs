//! Writes point clouds as PCD files (PCL's format, `DATA binary`, float
//! x y z) with the sensor pose as `VIEWPOINT tx ty tz qw qx qy qz`: points in
//! the sensor frame, as [`super::pcd`] reads them back (and PCL, Open3D,
//! CloudCompare read them).

use crate::error::{Error, Result};
use crate::sensor::PointCloud;
use glam::DVec3;
use std::path::{Path, PathBuf};

/// The bytes of one cloud's PCD file. Coordinates are stored as f32, PCD's
/// usual type. A cloud whose sensor origin is not zero is refused
/// (VIEWPOINT is the origin the points were seen from).
pub fn encode_pcd(cloud: &PointCloud) -> Result<Vec<u8>> {
    if cloud.sensor_origin != DVec3::ZERO {
        return Err(Error::Invalid {
            what: "PCD cloud",
            reason: "the sensor origin is off the pose; VIEWPOINT cannot say so".into(),
        });
    }
    let (t, q) = (cloud.translation, cloud.rotation.normalize());
    let n = cloud.points.len();
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\n\
         VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n\
         WIDTH {n}\nHEIGHT 1\nVIEWPOINT {} {} {} {} {} {} {}\nPOINTS {n}\nDATA binary\n",
        t.x, t.y, t.z, q.w, q.x, q.y, q.z
    )
    .into_bytes();
    out.reserve(n * 12);
    for p in &cloud.points {
        for v in p.to_array() {
            out.extend_from_slice(&(v as f32).to_le_bytes());
        }
    }
    Ok(out)
}

/// The file name of scan `i` in a PCD directory: `scan-000042.pcd`, so that
/// name order is scan order.
pub fn scan_file_name(i: usize) -> String {
    format!("scan-{i:06}.pcd")
}

/// Writes `clouds` into `dir` (created if need be), one file per cloud
/// named by [`scan_file_name`]. Returns the paths written.
pub fn write_pcd_dir(dir: &Path, clouds: &[PointCloud]) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    clouds
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let path = dir.join(scan_file_name(i));
            super::write_atomic(&path, &encode_pcd(c)?)?;
            Ok(path)
        })
        .collect()
}
