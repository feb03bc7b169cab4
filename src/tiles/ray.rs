//! A ray query on a tile store that reads only the tiles the ray crosses.
//!
//! A ray's walk (see [`Map::cast_ray`]) runs to where it leaves the box of
//! the map's bricks, and its cells follow from that length. The box of the
//! whole store comes from the manifest (each tile's known cells: a tile
//! keeps only bricks with a known cell), so the walk is the merged map's;
//! the tiles within a cell of its segment hold every cell it reaches.

use super::store::{grid_of, read_manifest, read_tile, TileEntry};
use super::TileGrid;
use crate::config::Dims;
use crate::error::Result;
use crate::geometry::ray_in_box;
use crate::map::query::{BrickBox, RayHit};
use crate::map::Map;
use glam::DVec3;
use std::path::Path;

/// What [`cast_ray_in_store`] found, and how many tiles it read.
#[derive(Clone, Debug, PartialEq)]
pub struct StoreRay {
    /// The merged map's [`Map::cast_ray`] answer.
    pub hit: Option<RayHit>,
    /// Tiles read from the store.
    pub tiles_read: usize,
}

/// [`Map::cast_ray`] on the store in `dir` as one map, reading only the
/// tiles the ray's walk can reach.
pub fn cast_ray_in_store(
    dir: &Path,
    origin: [f64; 3],
    direction: [f64; 3],
    max_range: Option<f64>,
) -> Result<StoreRay> {
    let (m, config) = read_manifest(dir)?;
    let grid = grid_of(&m, &config);
    let mut part = Map::new(config.clone());
    let bricks = store_bricks(&part, &m.tiles);
    let Some((o, d, length)) = part.ray_segment(bricks, origin, direction, max_range)? else {
        // Checked as the merged map would (a bad origin or direction).
        return Ok(StoreRay {
            hit: None,
            tiles_read: 0,
        });
    };
    let mut tiles_read = 0;
    let cpb = part.shape.cells_per_brick();
    for e in &m.tiles {
        if e.file.is_empty() || !crosses(&grid, &config, e, o, d, length) {
            continue;
        }
        let tile = read_tile(dir, e, &config, &grid)?;
        tiles_read += 1;
        for (slot, (k, _)) in tile.bricks().enumerate() {
            super::copy_brick(&mut part, &tile, k, slot, cpb);
        }
    }
    let hit = part.cast_ray_part(bricks, origin, direction, max_range)?;
    Ok(StoreRay { hit, tiles_read })
}

/// The box of the store's bricks, from its tiles' known cells.
fn store_bricks(probe: &Map, tiles: &[TileEntry]) -> Option<BrickBox> {
    let half = probe.config.resolution / 2.0;
    let brick = |p: [f64; 3], toward: f64| {
        let c = probe.cell_at_point(p.map(|v| v + toward)).ok()?;
        Some(probe.shape.brick_of(c).map(|v| v as i64))
    };
    let mut out: Option<BrickBox> = None;
    for e in tiles.iter().filter(|e| !e.file.is_empty()) {
        let (Some(lo), Some(hi)) = (e.known_min, e.known_max) else {
            continue;
        };
        let (Some(lo), Some(hi)) = (brick(lo, half), brick(hi, -half)) else {
            continue;
        };
        out = Some(match out {
            None => (lo, hi),
            Some((a, b)) => (
                [0, 1, 2].map(|i| a[i].min(lo[i])),
                [0, 1, 2].map(|i| b[i].max(hi[i])),
            ),
        });
    }
    out
}

/// Whether the segment `o + t d`, `0 <= t <= length`, passes within one
/// cell of tile `e` (z ignored in 2D).
fn crosses(
    grid: &TileGrid,
    config: &crate::MapConfig,
    e: &TileEntry,
    o: DVec3,
    d: DVec3,
    length: f64,
) -> bool {
    let r = config.resolution;
    let b = grid.cell_box(e.key);
    let lo = DVec3::from_array(b.lo.map(|c| (c as f64 - 1.0) * r));
    let hi = DVec3::from_array(b.hi.map(|c| (c as f64 + 2.0) * r));
    ray_in_box(o, d, (lo, hi), config.dims == Dims::Two, length).is_some()
}
