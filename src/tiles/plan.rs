//! Planning a tiled run: each scan's reach (the cells its rays can touch),
//! the tiles they touch, and the tiles cut into groups that fit in memory.

use super::{CellBox, TileGrid, TileKey};
use crate::config::{Dims, MapConfig, SensorModel};
use crate::measurement::Measurement;
use std::collections::BTreeSet;

/// Cells of slack around a reach: the engine's rays are fixed point
/// (end points within 1/256 cell of the f64 rays), so one cell would do;
/// two is sure.
const SLACK_CELLS: f64 = 2.0;

/// The cells the rays of `m` can touch in a map of `config`: the box of
/// its rays' origins and ends, and no farther from an origin than max
/// range (plus the Gaussian tail), with slack. None: unknown (a reading
/// that does not make rays); such a scan is mapped with every group, so the
/// mapper sees it (and reports or skips it) as the untiled run does.
pub fn reach_of(m: &Measurement, config: &MapConfig) -> Option<CellBox> {
    let scan = m.to_scan(config).ok()?;
    let r = config.resolution;
    let tail = if config.model == SensorModel::Gaussian {
        3.0 * config.sigma
    } else {
        0.0
    };
    let far = config.max_range + tail + SLACK_CELLS * r;
    let near = tail + SLACK_CELLS * r;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let (mut olo, mut ohi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    // A fan ray (sonar) touches cells beside its line: within range of its
    // origin, but not within the box of its ends.
    let fans = scan.rays.iter().any(|r| r.fan != 0.0);
    let near = if fans { f64::INFINITY } else { near };
    for ray in &scan.rays {
        let (o, e) = (ray.origin.to_array(), ray.end.to_array());
        for a in 0..3 {
            lo[a] = lo[a].min(o[a]).min(e[a]);
            hi[a] = hi[a].max(o[a]).max(e[a]);
            olo[a] = olo[a].min(o[a]);
            ohi[a] = ohi[a].max(o[a]);
        }
    }
    if scan.rays.is_empty() {
        // No rays: nothing reaches the map, but the scan still counts in
        // its batch; any group can take it.
        return Some(CellBox {
            lo: [0; 3],
            hi: [0; 3],
        });
    }
    if !(lo.iter().chain(&hi).all(|v| v.is_finite())) {
        return None;
    }
    let cell = |v: f64| (v / r).floor().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
    let mut b = CellBox {
        lo: [0, 1, 2].map(|a| cell((lo[a] - near).max(olo[a] - far))),
        hi: [0, 1, 2].map(|a| cell((hi[a] + near).min(ohi[a] + far))),
    };
    if config.dims == Dims::Two {
        b.lo[2] = i32::MIN;
        b.hi[2] = i32::MAX;
    }
    Some(b)
}

/// More tiles than this touched by one scan is refused (a tile size far
/// too small for the map).
pub const MAX_TILES_PER_SCAN: usize = 1 << 20;

/// The tiles any of the reaches touch, in key order.
pub fn tiles_touched(
    grid: &TileGrid,
    reaches: &[Option<CellBox>],
) -> std::result::Result<BTreeSet<TileKey>, usize> {
    let mut tiles = BTreeSet::new();
    for (i, r) in reaches.iter().enumerate() {
        let Some(r) = r else { continue };
        let mut b = *r;
        if grid.dims == Dims::Two {
            (b.lo[2], b.hi[2]) = (0, 0);
        }
        let ts = grid.tiles_of(&b, MAX_TILES_PER_SCAN).ok_or(i)?;
        tiles.extend(ts);
    }
    Ok(tiles)
}

/// The box of cells a group of tiles covers.
pub fn group_box(grid: &TileGrid, tiles: &[TileKey]) -> CellBox {
    let mut b = grid.cell_box(tiles[0]);
    for &t in &tiles[1..] {
        b = b.union(&grid.cell_box(t));
    }
    b
}

/// Cuts `tiles` (key order) in two halves across the longest side of
/// their box of keys, so that each half is a compact block.
pub fn halves(tiles: &[TileKey]) -> (Vec<TileKey>, Vec<TileKey>) {
    let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
    for t in tiles {
        for a in 0..3 {
            lo[a] = lo[a].min(t[a]);
            hi[a] = hi[a].max(t[a]);
        }
    }
    let axis = (0..3).max_by_key(|&a| (hi[a] - lo[a], 2 - a)).unwrap_or(0);
    let mut sorted = tiles.to_vec();
    sorted.sort_by_key(|t| (t[axis], t[2], t[1], t[0]));
    let mid = sorted.len() / 2;
    // Cut between two different coordinates where one is near the middle.
    let cut = (1..sorted.len())
        .filter(|&i| sorted[i][axis] != sorted[i - 1][axis])
        .min_by_key(|&i| i.abs_diff(mid))
        .unwrap_or(mid.max(1));
    let second = sorted.split_off(cut);
    let order = |v: &mut Vec<TileKey>| v.sort_by_key(|t| (t[2], t[1], t[0]));
    let mut first = sorted;
    let mut second = second;
    order(&mut first);
    order(&mut second);
    (first, second)
}

/// `tiles` cut into groups of at most `per_group` tiles each (halving
/// blocks until they fit), in key order of their first tile.
pub fn groups(tiles: Vec<TileKey>, per_group: usize) -> Vec<Vec<TileKey>> {
    let per_group = per_group.max(1);
    let mut todo = vec![tiles];
    let mut out = Vec::new();
    while let Some(g) = todo.pop() {
        if g.is_empty() {
            continue;
        }
        if g.len() <= per_group {
            out.push(g);
        } else {
            let (a, b) = halves(&g);
            todo.push(b);
            todo.push(a);
        }
    }
    out.sort_by_key(|g| {
        let t = g[0];
        (t[2], t[1], t[0])
    });
    out
}

/// A per-scan lidar turn with the readings that cannot reach `b` dropped
/// (set to a range below the lidar's minimum, which both ray paths drop):
/// under per-scan a cell's value depends only on the rays that visit it, so
/// the group's cells come out the same, and its engine walks only its own
/// rays. None: keep the turn whole (every reading may reach `b`, the turn
/// is bad, or its minimum range is too short to drop readings below it).
pub fn readings_reaching(
    scan: &crate::sensor::LidarScan,
    config: &MapConfig,
    b: &CellBox,
) -> Option<crate::sensor::LidarScan> {
    use rayon::prelude::*;
    let l = &scan.lidar;
    let res = config.resolution;
    if l.range_min() < res || scan.check().is_err() {
        return None;
    }
    let tail = if config.model == SensorModel::Gaussian {
        3.0 * config.sigma
    } else {
        0.0
    };
    let near = tail + SLACK_CELLS * res;
    let q = scan.pose.rotation.normalize();
    let o = scan.pose.translation;
    let flat = config.dims == Dims::Two;
    // The group's box grown by `near`: a cell the engine's walk visits in
    // the group is crossed by its fixed-point segment, within 1/256 cell of
    // this f64 segment, so a segment (extended by the tail) that misses the
    // grown box visits no cell of the group.
    let grown = (
        glam::DVec3::from_array(b.lo.map(|c| c as f64 * res - near)),
        glam::DVec3::from_array(b.hi.map(|c| (c as f64 + 1.0) * res + near)),
    );
    let reaches = |i: usize, r: f64| {
        let no_return = !(r.is_finite() && r > 0.0);
        let len = if no_return || r >= l.range_max() {
            l.range_max()
        } else {
            r
        };
        let d = q * l.direction(i);
        crate::geometry::ray_in_box(o, d, grown, flat, len.min(config.max_range) + tail).is_some()
    };
    let drop = l.range_min() * 0.5;
    let ranges: Vec<f64> = scan
        .ranges
        .par_iter()
        .enumerate()
        .with_min_len(4096)
        .map(|(i, &r)| if reaches(i, r) { r } else { drop })
        .collect();
    if ranges.iter().all(|&r| r != drop) {
        return None;
    }
    Some(crate::sensor::LidarScan {
        lidar: l.clone(),
        ranges,
        pose: scan.pose,
    })
}
