//! PCD point clouds (PCL's format), `DATA ascii`, `binary` and
//! `binary_compressed` (LZF).
//!
//! The header names the fields; occmap reads `x y z` (float, 4 or 8 bytes)
//! and skips the rest. `VIEWPOINT tx ty tz qw qx qy qz` is the sensor pose;
//! a `NAME.pose.txt` 4x4 matrix beside the file overrides it (whether the
//! pose moves the points or only places the sensor is the input's
//! `CloudFrame`). Every disagreement between header and data (point count,
//! row length, data size, sizes that overflow) is an error naming the line
//! or byte; bytes after binary data are padding, as PCL writes it.

mod data;
mod header;
mod lzf;

use super::pose::with_pose_beside;
use crate::error::{Error, Result};
use crate::sensor::PointCloud;
use data::{ascii_points, binary_points, compressed_points, Data};
use glam::DVec3;
use header::{layout, parse_header};
use std::path::Path;

/// Largest data a PCD may declare (bytes of point records) unless the
/// caller sets another limit: checked before anything is allocated.
pub const DEFAULT_MAX_DATA_BYTES: u64 = 4 << 30;

/// Room for a PCD header (and PCL's padding) beyond the data limit.
const MAX_HEADER_BYTES: u64 = 1 << 20;

/// A cloud as read, with what is worth telling a user who asks (`--verbose`).
#[derive(Clone, Debug)]
pub struct PcdCloud {
    /// The points and their sensor pose.
    pub cloud: PointCloud,
    /// What reading found but did not need (padding after the data, ...).
    pub notes: Vec<String>,
}

/// Reads a PCD file; a `NAME.pose.txt` beside it replaces its VIEWPOINT.
pub fn load_pcd(path: &Path, max_data_bytes: u64) -> Result<PcdCloud> {
    // A file larger than any cloud the limit allows (and its header) is
    // refused before it is read into memory.
    let len = std::fs::metadata(path).map_or(0, |m| if m.is_file() { m.len() } else { 0 });
    if len > max_data_bytes.saturating_add(MAX_HEADER_BYTES) {
        return Err(Error::input(
            path,
            0,
            "",
            format!(
                "the file holds {len} bytes, more than a cloud of {max_data_bytes} bytes \
                 (--max-cloud-bytes) and its header"
            ),
        ));
    }
    let bytes = super::read_bytes(path)?;
    let mut d = decode_pcd_with(path, &bytes, max_data_bytes)?;
    d.cloud = with_pose_beside(path, d.cloud)?;
    Ok(d)
}

/// Decodes PCD bytes with the default data limit.
pub fn decode_pcd(path: &Path, bytes: &[u8]) -> Result<PointCloud> {
    decode_pcd_with(path, bytes, DEFAULT_MAX_DATA_BYTES).map(|d| d.cloud)
}

/// Decodes PCD bytes. The header's sizes are checked (overflow, against the
/// file's length and against `max_data_bytes`) before any buffer for the
/// points is allocated. Bytes after binary data are padding (PCL's
/// `writeBinary` sizes its file to whole pages) and are reported in the notes.
pub fn decode_pcd_with(path: &Path, bytes: &[u8], max_data_bytes: u64) -> Result<PcdCloud> {
    // A text header an editor saved with a byte order mark.
    let bytes = bytes.strip_prefix(super::BOM).unwrap_or(bytes);
    let h = parse_header(path, bytes)?;
    let layout = layout(path, &h)?;
    let (n, record) = (h.points, layout.record);
    let data_bytes = (n as u128) * (record as u128);
    if data_bytes > max_data_bytes as u128 {
        return Err(Error::input(
            path,
            h.at_line("POINTS"),
            "POINTS",
            format!(
                "header declares {n} points of {record} bytes ({data_bytes} bytes), over the limit of {max_data_bytes} bytes"
            ),
        ));
    }
    let data = Data {
        bytes,
        pos: h.data_start,
        len: data_bytes as usize,
    };
    let mut notes = Vec::new();
    let points = match h.data_kind.as_str() {
        "ascii" => ascii_points(path, &data, &h, &layout)?,
        "binary" => binary_points(path, &data, &h, &layout, &mut notes)?,
        "binary_compressed" => compressed_points(path, &data, &h, &layout, &mut notes)?,
        other => {
            return Err(Error::input(
                path,
                h.lines,
                "DATA",
                format!("DATA `{other}` is not supported (ascii, binary or binary_compressed)"),
            ))
        }
    };
    Ok(PcdCloud {
        cloud: PointCloud {
            points,
            sensor_origin: DVec3::ZERO,
            translation: h.pose.translation,
            rotation: h.pose.rotation,
        },
        notes,
    })
}
