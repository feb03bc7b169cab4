//! ROS `map_server` maps: a binary PGM (P5) picture and a YAML file beside
//! it giving `resolution`, `origin` (the world pose of the lower-left pixel)
//! and the thresholds that read the greys back as occupied / free / unknown.
//!
//! Cells are written trinary, as `map_saver` does: occupied 0, free 254,
//! unknown 205. With `negate: 0` map_server reads a pixel's occupancy as
//! `p = (255 - value) / 255`: 1.0 for occupied (above `occupied_thresh`
//! 0.65), 0.004 for free (below `free_thresh` 0.196) and 0.196 for unknown
//! (in between). Row 0 of the picture is the largest y. A 3D map is written
//! one horizontal layer at a time (the layer of `slice_z`, default 0).

use crate::error::{Error, Result};
use crate::map::{CellState, Map};
use std::path::{Path, PathBuf};

/// map_server's grey of an occupied cell.
pub const OCCUPIED: u8 = 0;
/// map_server's grey of a free cell.
pub const FREE: u8 = 254;
/// map_server's grey of an unknown cell.
pub const UNKNOWN: u8 = 205;
/// The YAML's `occupied_thresh`.
pub const OCCUPIED_THRESH: f64 = 0.65;
/// The YAML's `free_thresh`.
pub const FREE_THRESH: f64 = 0.196;
/// Largest picture written (pixels) by default: `OCCMAP_MAX_CELLS`.
pub const MAX_PIXELS: u64 = 1 << 30;

/// A map_server map as written (or parsed back).
#[derive(Clone, Debug, PartialEq)]
pub struct MapServerMap {
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// Row-major, row 0 at the top (largest y).
    pub pixels: Vec<u8>,
    /// Edge of a pixel (metres).
    pub resolution: f64,
    /// World pose of the lower-left pixel: x, y, yaw.
    pub origin: [f64; 3],
}

/// The layer-`layer` picture of a map: bounds of its known cells, no margin.
pub fn to_map_server(map: &Map, layer: i32) -> Result<MapServerMap> {
    let cells: Vec<([i32; 3], i32)> = map.known_cells().filter(|(c, _)| c[2] == layer).collect();
    if cells.is_empty() {
        let metres = |z: i32| (z as f64 * map.config.resolution * 1e6).round() / 1e6;
        return Err(Error::Invalid {
            what: "map_server export",
            reason: format!(
                "the map has no known cells in layer {layer} (z {} to {} m; pick one with --slice z=H)",
                crate::error::num(metres(layer)),
                crate::error::num(metres(layer + 1))
            ),
        });
    }
    let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
    for (c, _) in &cells {
        for a in 0..2 {
            lo[a] = lo[a].min(c[a] as i64);
            hi[a] = hi[a].max(c[a] as i64);
        }
    }
    let (w, h) = ((hi[0] - lo[0] + 1) as u64, (hi[1] - lo[1] + 1) as u64);
    // Far-apart cells make w * h overflow u64: checked, not wrapped.
    let limit = crate::limits::Limit::Cells;
    if w.checked_mul(h).is_none_or(|n| n > limit.value()) {
        return Err(Error::Invalid {
            what: "map_server export",
            reason: format!("the picture would be {w} x {h} pixels; {}", limit.hint()),
        });
    }
    // Asked for, not assumed: a raised limit may still be more than memory.
    let mut pixels = crate::limits::try_filled((w * h) as usize, UNKNOWN, "picture's pixels")?;
    let states = map.states();
    for (c, v) in cells {
        let x = (c[0] as i64 - lo[0]) as u64;
        let y = (hi[1] - c[1] as i64) as u64;
        pixels[(y * w + x) as usize] = match states.of(v) {
            CellState::Occupied => OCCUPIED,
            CellState::Free => FREE,
            CellState::Unknown => UNKNOWN,
        };
    }
    let r = map.config.resolution;
    Ok(MapServerMap {
        width: w as u32,
        height: h as u32,
        pixels,
        resolution: r,
        origin: [lo[0] as f64 * r, lo[1] as f64 * r, 0.0],
    })
}

/// The YAML beside `pgm`: same name, `.yaml`.
pub fn yaml_path(pgm: &Path) -> PathBuf {
    pgm.with_extension("yaml")
}

/// Writes `F.pgm` and `F.yaml` (atomically, the picture first).
pub fn write_map_server(map: &Map, pgm: &Path, layer: i32) -> Result<MapServerMap> {
    let m = to_map_server(map, layer)?;
    let head = format!(
        "P5\n# occmap map, resolution {} m\n{} {}\n255\n",
        m.resolution, m.width, m.height
    );
    // Written from the pixels, not from a copy of them.
    super::write_atomic_with(pgm, &mut |w| {
        w.write_all(head.as_bytes())?;
        w.write_all(&m.pixels)
    })?;
    let name = pgm
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let yaml = map_server_yaml(&name, m.resolution, m.origin);
    super::write_atomic(&yaml_path(pgm), yaml.as_bytes())?;
    Ok(m)
}

/// map_server's YAML for `image`: `origin` is the pose of its lower-left corner.
pub fn map_server_yaml(image: &str, resolution: f64, origin: [f64; 3]) -> String {
    format!(
        "image: {image}\nresolution: {resolution}\norigin: [{}, {}, {}]\nnegate: 0\noccupied_thresh: {OCCUPIED_THRESH}\nfree_thresh: {FREE_THRESH}\nmode: trinary\n",
        // Cell corners are multiples of the resolution: no float noise
        // such as -19.900000000000002.
        crate::numbers::round_to(origin[0], 9),
        crate::numbers::round_to(origin[1], 9),
        crate::numbers::round_to(origin[2], 9)
    )
}
