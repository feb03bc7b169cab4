//! A map's voxels as a point cloud for PCL, Open3D or MeshLab: the centre
//! of every occupied cell (and, if asked, every free one), each with its
//! occupancy probability, as a binary little-endian PLY (`x y z
//! probability`, floats) or a binary PCD v0.7 (the same fields).

use crate::engine::key::cell_center;
use crate::error::{Error, Result};
use crate::map::{CellState, Map};
use std::path::Path;

/// Most voxels written (16 bytes each: 4 GiB).
pub const MAX_VOXELS: u64 = 1 << 28;

/// The file formats a voxel cloud can be written as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VoxelFormat {
    /// PLY vertices (binary little endian), with a probability property.
    Ply,
    /// PCD points (binary), with a probability field.
    Pcd,
}

/// One voxel: its centre (m) and its occupancy probability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Voxel {
    /// Centre of the voxel (metres).
    pub centre: [f32; 3],
    /// Its occupancy probability.
    pub probability: f32,
}

/// The occupied cells' voxels (and the free ones with `free`), in the
/// map's cell order.
pub fn voxels(map: &Map, free: bool) -> Result<Vec<Voxel>> {
    let r = map.config.resolution;
    let mut out = Vec::new();
    for (c, v) in map.known_cells() {
        if map.state_of_value(v) == CellState::Occupied || free {
            if out.len() as u64 == MAX_VOXELS {
                return Err(Error::Invalid {
                    what: "voxel export",
                    reason: format!("the map has more than {MAX_VOXELS} voxels to write"),
                });
            }
            out.push(Voxel {
                centre: cell_center(c, r).map(|x| x as f32),
                probability: crate::engine::fixed::probability(v) as f32,
            });
        }
    }
    Ok(out)
}

fn push_records(out: &mut Vec<u8>, vs: &[Voxel]) {
    out.reserve(vs.len() * 16);
    for v in vs {
        for x in v.centre {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.extend_from_slice(&v.probability.to_le_bytes());
    }
}

/// The file bytes of a voxel cloud.
pub fn encode_voxels(map: &Map, format: VoxelFormat, free: bool) -> Result<(Vec<u8>, usize)> {
    let vs = voxels(map, free)?;
    let what = if free {
        "occupied and free"
    } else {
        "occupied"
    };
    let r = map.config.resolution;
    let n = vs.len();
    let mut out = match format {
        VoxelFormat::Ply => format!(
            "ply\nformat binary_little_endian 1.0\ncomment occmap: centres of the {what} cells, {r} m voxels\n\
             element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n\
             property float probability\nend_header\n"
        ),
        VoxelFormat::Pcd => format!(
            "# .PCD v0.7 - Point Cloud Data file format\n# occmap: centres of the {what} cells, {r} m voxels\n\
             VERSION 0.7\nFIELDS x y z probability\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n\
             WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
        ),
    }
    .into_bytes();
    push_records(&mut out, &vs);
    Ok((out, n))
}

/// Writes the voxel cloud atomically; returns how many voxels it holds.
pub fn write_voxels(map: &Map, path: &Path, format: VoxelFormat, free: bool) -> Result<usize> {
    let (bytes, n) = encode_voxels(map, format, free)?;
    super::write_atomic(path, &bytes)?;
    Ok(n)
}
