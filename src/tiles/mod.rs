//! Spatial tiles: a map cut into cubes (squares in 2D) of a whole number of
//! bricks per side, mapped a group at a time in bounded memory, kept on disk
//! as a tile store (see [`Manifest`]) and joined back into one map.
//!
//! Why a tile is exact: every update is local to its cell. A cell's value
//! depends only on the rays that visit it, in scan order, and (per-ray) on
//! where batches end. So a group of tiles is mapped by the normal mapper on
//! the scans whose reach can touch the group (the others are passed: they
//! keep their place in their batch, [`crate::Mapper::set_passing`]), and
//! only the group's bricks are kept. The engine walks whole rays as it
//! always does; nothing is clipped, so nothing can differ.

mod open;
pub mod plan;
mod ray;
mod run;
mod spill;
pub(crate) mod store;

pub use ray::{cast_ray_in_store, StoreRay};
pub use run::{map_to_store, StoreRun, TileRunOptions};
pub use store::{
    grid_of, is_store, load_store, load_store_at, merge_store, read_manifest, read_tile,
    store_files, store_summary, Manifest, TileEntry, MANIFEST,
};

use crate::config::{Dims, MapConfig};
use crate::engine::key::{BrickKey, BrickShape, CellKey};
use crate::error::Error;
use crate::map::Map;

/// A tile's key: its brick keys divided by the tile's edge in bricks.
pub type TileKey = [i32; 3];

/// An axis-aligned box of cells, both corners included.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct CellBox {
    /// Lowest cell on each axis.
    pub lo: CellKey,
    /// Highest cell on each axis (included).
    pub hi: CellKey,
}

impl CellBox {
    /// True when the boxes share a cell.
    pub fn intersects(&self, o: &CellBox) -> bool {
        (0..3).all(|a| self.lo[a] <= o.hi[a] && o.lo[a] <= self.hi[a])
    }

    /// The smallest box holding both.
    pub fn union(&self, o: &CellBox) -> CellBox {
        CellBox {
            lo: [0, 1, 2].map(|a| self.lo[a].min(o.lo[a])),
            hi: [0, 1, 2].map(|a| self.hi[a].max(o.hi[a])),
        }
    }

    /// Cells in the box (at least 1 per axis).
    pub fn cells(&self) -> u128 {
        (0..3)
            .map(|a| (self.hi[a] as i64 - self.lo[a] as i64 + 1).max(0) as u128)
            .product()
    }
}

/// How a map of one configuration is cut into tiles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileGrid {
    /// The map's brick shape.
    pub shape: BrickShape,
    /// Bricks per tile edge (x, y, and z in 3D).
    pub bricks: i32,
    /// A 2D map's tiles are one brick thick (z is always 0).
    pub dims: Dims,
}

impl TileGrid {
    /// The grid of `bricks` bricks per tile edge for maps of `config`.
    pub fn new(config: &MapConfig, bricks: i32) -> Self {
        TileGrid {
            shape: config.brick_shape(),
            bricks: bricks.max(1),
            dims: config.dims,
        }
    }

    /// The number of bricks per edge nearest to `metres` (at least 1),
    /// and the tile edge that gives in metres.
    pub fn bricks_for(config: &MapConfig, metres: f64) -> (i32, f64) {
        let brick_m = config.resolution * config.brick_shape().edge(0) as f64;
        let n = (metres / brick_m).round().clamp(1.0, (1 << 20) as f64) as i32;
        (n, n as f64 * brick_m)
    }

    /// The tile holding brick `b`.
    pub fn tile_of_brick(&self, b: BrickKey) -> TileKey {
        let n = self.bricks;
        let z = if self.dims == Dims::Two {
            0
        } else {
            b[2].div_euclid(n)
        };
        [b[0].div_euclid(n), b[1].div_euclid(n), z]
    }

    /// The cells of tile `t`.
    pub fn cell_box(&self, t: TileKey) -> CellBox {
        let axis = |a: usize| {
            if a == 2 && self.dims == Dims::Two {
                return (0, 0);
            }
            let edge = self.bricks as i64 * self.shape.edge(a) as i64;
            let lo = (t[a] as i64 * edge).clamp(i32::MIN as i64, i32::MAX as i64);
            let hi = ((t[a] as i64 + 1) * edge - 1).clamp(i32::MIN as i64, i32::MAX as i64);
            (lo as i32, hi as i32)
        };
        let (x, y, z) = (axis(0), axis(1), axis(2));
        CellBox {
            lo: [x.0, y.0, z.0],
            hi: [x.1, y.1, z.1],
        }
    }

    /// The tiles a box of cells overlaps (None when there are more than `cap`).
    pub fn tiles_of(&self, b: &CellBox, cap: usize) -> Option<Vec<TileKey>> {
        let lo = self.tile_of_brick(self.shape.brick_of(b.lo));
        let hi = self.tile_of_brick(self.shape.brick_of(b.hi));
        let n: u128 = (0..3).map(|a| (hi[a] - lo[a] + 1).max(0) as u128).product();
        if n > cap as u128 {
            return None;
        }
        let mut out = Vec::with_capacity(n as usize);
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    out.push([x, y, z]);
                }
            }
        }
        Some(out)
    }

    /// Bricks in one tile.
    pub fn bricks_per_tile(&self) -> u64 {
        let n = self.bricks as u64;
        if self.dims == Dims::Two {
            n * n
        } else {
            n * n * n
        }
    }

    /// Bytes one tile takes in memory when every brick of it is mapped.
    pub fn tile_bytes(&self, config: &MapConfig) -> u64 {
        self.bricks_per_tile() * brick_bytes(config)
    }

    /// The min and max corner of tile `t` in metres.
    pub fn bounds(&self, t: TileKey, resolution: f64) -> ([f64; 3], [f64; 3]) {
        let b = self.cell_box(t);
        (
            b.lo.map(|v| v as f64 * resolution),
            b.hi.map(|v| (v as f64 + 1.0) * resolution),
        )
    }
}

/// Bytes one brick takes in a map (cells, counts and its index entry), as
/// [`Map::memory_bytes`] counts them.
pub fn brick_bytes(config: &MapConfig) -> u64 {
    let cells = config.brick_shape().cells_per_brick() as u64;
    let per_cell = if config.counts { 12 } else { 4 };
    cells * per_cell + 16 + 12
}

/// The bricks of `map` cut into tiles: one map per tile that holds a known
/// cell, in key order.
pub fn split_map(map: &Map, grid: &TileGrid) -> std::collections::BTreeMap<TileKey, Map> {
    let mut out = std::collections::BTreeMap::new();
    let cpb = map.shape.cells_per_brick();
    for (slot, (key, cells)) in map.bricks().enumerate() {
        if cells.iter().all(|&v| v == crate::engine::fixed::UNKNOWN) {
            continue;
        }
        let t = grid.tile_of_brick(key);
        let tile = out.entry(t).or_insert_with(|| Map::new(map.config.clone()));
        copy_brick(tile, map, key, slot, cpb);
    }
    out
}

/// The cells of `map` whose x and y lie in `[lo, hi)` (metres), as a map
/// of its own (z whole).
pub fn crop(map: &Map, lo: [f64; 2], hi: [f64; 2]) -> Map {
    let r = map.config.resolution;
    let (clo, chi) = (
        lo.map(|v| (v / r).floor() as i64),
        hi.map(|v| (v / r).ceil() as i64 - 1),
    );
    let inside = |c: CellKey| (0..2).all(|a| (clo[a]..=chi[a]).contains(&(c[a] as i64)));
    let mut out = Map::new(map.config.clone());
    let cpb = map.shape.cells_per_brick();
    let shape = map.shape;
    for (slot, (key, cells)) in map.bricks().enumerate() {
        let first = shape.cell_at(key, 0);
        let last = shape.cell_at(key, cpb - 1);
        if !(inside(first)
            || inside(last)
            || (0..2).all(|a| (first[a] as i64) <= chi[a] && (last[a] as i64) >= clo[a]))
        {
            continue;
        }
        if inside(first) && inside(last) {
            copy_brick(&mut out, map, key, slot, cpb);
            continue;
        }
        for (i, &v) in cells.iter().enumerate() {
            let c = shape.cell_at(key, i);
            if v != crate::engine::fixed::UNKNOWN && inside(c) {
                out.set(c, v);
                if let Some((h, m)) = map.counts(c) {
                    out.set_counts(c, h, m);
                }
            }
        }
    }
    out
}

/// Copies brick `key` (slot `slot` of `from`) into `to`.
pub(crate) fn copy_brick(to: &mut Map, from: &Map, key: BrickKey, slot: usize, cpb: usize) {
    let s = to.ensure_brick(key) as usize;
    let (hits, misses) = from.count_layers();
    let range = slot * cpb..(slot + 1) * cpb;
    let dst = to.layers_mut();
    dst.cells[s * cpb..(s + 1) * cpb].copy_from_slice(&from.cells()[range.clone()]);
    if from.config.counts {
        dst.hits[s * cpb..(s + 1) * cpb].copy_from_slice(&hits[range.clone()]);
        dst.misses[s * cpb..(s + 1) * cpb].copy_from_slice(&misses[range]);
    }
}

/// Parses a size: bytes, or a number with k/M/G/T (powers of 1000: kB, MB,
/// GB) or KiB/MiB/GiB/TiB (powers of 1024).
pub fn parse_size(s: &str) -> std::result::Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let v: f64 = num
        .parse()
        .map_err(|_| format!("`{s}` is not a size (e.g. 2GiB, 500MB, 1000000)"))?;
    let mult: f64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "m" | "mb" => 1e6,
        "g" | "gb" => 1e9,
        "t" | "tb" => 1e12,
        "kib" => 1024.0,
        "mib" => 1024.0 * 1024.0,
        "gib" => 1024.0 * 1024.0 * 1024.0,
        "tib" => 1024.0f64.powi(4),
        u => {
            return Err(format!(
                "`{s}`: unknown unit `{u}` (use B, kB, MB, GB, TB, KiB, MiB, GiB or TiB)"
            ))
        }
    };
    let bytes = v * mult;
    if !bytes.is_finite() || bytes < 1.0 || bytes > u64::MAX as f64 {
        return Err(format!("`{s}` is not a size of at least one byte"));
    }
    Ok(bytes as u64)
}

/// A size in words: "1.50 GiB".
pub fn size_text(bytes: u64) -> String {
    let b = bytes as f64;
    let k = 1024.0;
    if b >= k * k * k {
        format!("{:.2} GiB", b / (k * k * k))
    } else if b >= k * k {
        format!("{:.1} MiB", b / (k * k))
    } else if b >= k {
        format!("{:.1} KiB", b / k)
    } else {
        format!("{bytes} B")
    }
}

/// The error of a bad tile store or tile file.
pub(crate) fn store_error(path: &std::path::Path, field: &str, reason: impl Into<String>) -> Error {
    Error::input(path, 0, field, reason.into())
}
