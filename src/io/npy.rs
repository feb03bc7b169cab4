//! NumPy `.npy` (format version 1.0): a dense little-endian float32 array of
//! the map's bounding box, NaN where a cell is unknown. A 2D map is
//! `(ny, nx)`, a 3D map `(nz, ny, nx)`, indexed `[z][y][x]` from the min
//! corner (row 0 is the smallest y, unlike a picture). The values are
//! occupancy probabilities, or log-odds in nats with [`NpyValues::LogOdds`].
//! One layer of a 3D map (`--slice z=H`) is a 2D array like a 2D map's.
//! A JSON file beside it (`F.npy.json`) gives the origin (world coordinates
//! of the min corner of cell `[0][0][0]`), resolution and axes.

use crate::config::Dims;
use crate::engine::fixed;
use crate::error::{Error, Result};
use crate::map::Map;
use std::path::{Path, PathBuf};

/// Largest array written (cells).
pub const MAX_CELLS: u64 = 1 << 28;

/// What the array's values are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NpyValues {
    /// Occupancy probability, NaN where unknown.
    Probability,
    /// Log-odds, NaN where unknown.
    LogOdds,
}

/// The metadata file written beside an `.npy` (`NAME.npy.json`).
pub fn sidecar_path(npy: &Path) -> PathBuf {
    let mut s = npy.as_os_str().to_owned();
    s.push(".json");
    PathBuf::from(s)
}

/// The dense array of the known cells' box (of one layer with `layer`):
/// what the `.npy` holds, before encoding.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    /// Values indexed `[z][y][x]`, NaN where unknown.
    pub data: Vec<f32>,
    /// Cells along x, y, z.
    pub n: [u64; 3],
    /// The cell at `[0][0][0]` (the box's min corner).
    pub lo: [i64; 3],
}

/// The dense array of the known cells' box; with `layer`, of that layer's
/// known cells only. Fails past [`MAX_CELLS`], or on a layer with no known cell.
pub fn dense(map: &Map, values: NpyValues, layer: Option<i32>) -> Result<Dense> {
    let in_layer = |c: &[i32; 3]| layer.is_none_or(|z| c[2] == z);
    let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
    for (c, _) in map.known_cells().filter(|(c, _)| in_layer(c)) {
        for a in 0..3 {
            lo[a] = lo[a].min(c[a] as i64);
            hi[a] = hi[a].max(c[a] as i64);
        }
    }
    if lo[0] > hi[0] {
        if let Some(z) = layer {
            return Err(Error::Invalid {
                what: "npy export",
                reason: format!(
                    "the map has no known cells in layer {z} (z from {} to {} m)",
                    z as f64 * map.config.resolution,
                    (z + 1) as f64 * map.config.resolution
                ),
            });
        }
        (lo, hi) = ([0; 3], [-1; 3]);
    }
    let n: [u64; 3] = std::array::from_fn(|a| (hi[a] - lo[a] + 1) as u64);
    let total = n[0] as u128 * n[1] as u128 * n[2] as u128;
    if total > MAX_CELLS as u128 {
        return Err(Error::Invalid {
            what: "npy export",
            reason: format!(
                "the array would be {} x {} x {} = {total} cells, over {MAX_CELLS}",
                n[2], n[1], n[0]
            ),
        });
    }
    let mut data = crate::limits::try_filled(total as usize, f32::NAN, ".npy grid's values")?;
    for (c, v) in map.known_cells().filter(|(c, _)| in_layer(c)) {
        let i = (((c[2] as i64 - lo[2]) as u64 * n[1] + (c[1] as i64 - lo[1]) as u64) * n[0]
            + (c[0] as i64 - lo[0]) as u64) as usize;
        data[i] = match values {
            NpyValues::Probability => fixed::probability(v) as f32,
            NpyValues::LogOdds => fixed::to_nats(v) as f32,
        };
    }
    Ok(Dense { data, n, lo })
}

/// The `.npy` bytes and the sidecar JSON. With `layer`, only that
/// horizontal layer of cells, as a 2D `(ny, nx)` array.
pub fn encode_npy(
    map: &Map,
    values: NpyValues,
    layer: Option<i32>,
) -> Result<(Vec<u8>, serde_json::Value)> {
    let Dense { data, n, lo } = dense(map, values, layer)?;
    let flat = map.config.dims == Dims::Two || layer.is_some();
    let shape = if flat {
        format!("({}, {})", n[1], n[0])
    } else {
        format!("({}, {}, {})", n[2], n[1], n[0])
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in &data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let r = map.config.resolution;
    let meta = serde_json::json!({
        "resolution": r,
        "origin": lo.map(|v| crate::numbers::round_to(v as f64 * r, 9)),
        "axes": if flat { "yx" } else { "zyx" },
        "values": match values { NpyValues::Probability => "probability", NpyValues::LogOdds => "log-odds (nats)" },
        "unknown": "NaN",
        "occupied_threshold": map.config.occupied_threshold,
    });
    Ok((out, meta))
}

/// Writes `F.npy` and `F.npy.json` (of one layer with `layer`), atomically.
pub fn write_npy(map: &Map, path: &Path, values: NpyValues, layer: Option<i32>) -> Result<()> {
    let (bytes, meta) = encode_npy(map, values, layer)?;
    super::write_atomic(path, &bytes)?;
    let text = serde_json::to_string_pretty(&meta).unwrap_or_default();
    super::write_atomic(&sidecar_path(path), text.as_bytes())
}
