//! The level-of-detail pyramid of a 3D map's occupied cells (and, built
//! when the page first shows free space, one of its free cells).
//!
//! Level 0 holds the cells themselves; a cell of level k + 1 is a 2 x 2 x 2
//! block of level k (key >> 1 on each axis, which rounds negative keys down
//! as the cells do), there if any of its children is, with the highest
//! probability among them. Each level is sorted by key (x, y, z), so
//! the cells of a box are found by a binary search on x and a scan of that
//! range, without reading the whole level.

use occmap::engine::fixed;
use occmap::Map;
use rustc_hash::FxHashMap as HashMap;

/// Levels are added until one has at most this many cells.
const TOP_CELLS: usize = 1_000;

/// No coarser level than this (a cell of 2^20 cells on each edge).
const MAX_LEVEL: usize = 20;

/// One level: cell keys at this level and each cell's probability (0..=255).
#[derive(Debug, Default)]
pub struct Level {
    pub keys: Vec<[i32; 3]>,
    pub probs: Vec<u8>,
}

#[derive(Debug, Default)]
pub struct Pyramid {
    pub levels: Vec<Level>,
}

/// Probability 0..1 as one byte (the colour by probability needs no more).
fn prob_byte(p: f64) -> u8 {
    (p * 255.0).round().clamp(0.0, 255.0) as u8
}

impl Pyramid {
    /// The pyramid of the occupied cells.
    pub fn build(map: &Map) -> Pyramid {
        Pyramid::from_cells(map.occupied_cells())
    }

    /// The pyramid of the free cells.
    pub fn build_free(map: &Map) -> Pyramid {
        Pyramid::from_cells(map.free_cells())
    }

    /// The pyramid of these cells (keys and log-odds).
    pub fn from_cells(cells: impl IntoIterator<Item = ([i32; 3], i32)>) -> Pyramid {
        let mut cells: Vec<([i32; 3], u8)> = cells
            .into_iter()
            .map(|(k, v)| (k, prob_byte(fixed::probability(v))))
            .collect();
        cells.sort_unstable_by_key(|c| c.0);
        let mut levels = vec![Level::from_sorted(cells)];
        while levels.len() <= MAX_LEVEL {
            let last = levels.last().expect("level 0 exists");
            if last.keys.len() <= TOP_CELLS {
                break;
            }
            let next = last.coarser();
            if next.keys.len() == last.keys.len() {
                break;
            }
            levels.push(next);
        }
        Pyramid { levels }
    }

    /// The finest level of at most `budget` cells (the coarsest when none is).
    pub fn finest_within(&self, budget: usize) -> usize {
        let n = self.levels.len();
        (0..n)
            .find(|&l| self.levels[l].keys.len() <= budget)
            .unwrap_or(n.saturating_sub(1))
    }

    /// Cells of `level` whose keys lie in `lo..=hi` (keys of that level), as
    /// indices into the level; None once more than `limit` are found.
    pub fn in_box(
        &self,
        level: usize,
        lo: [i32; 3],
        hi: [i32; 3],
        limit: usize,
    ) -> Option<Vec<u32>> {
        let l = &self.levels[level];
        let start = l.keys.partition_point(|k| k[0] < lo[0]);
        let end = l.keys.partition_point(|k| k[0] <= hi[0]);
        let mut out = Vec::new();
        for i in start..end.max(start) {
            let k = l.keys[i];
            if (1..3).all(|a| lo[a] <= k[a] && k[a] <= hi[a]) {
                if out.len() == limit {
                    return None;
                }
                out.push(i as u32);
            }
        }
        Some(out)
    }

    /// The finest level below `coarsest` whose cells in the world box
    /// `min..=max` (metres) number at most `budget`, with those cells.
    pub fn finest_in_box(
        &self,
        resolution: f64,
        min: [f64; 3],
        max: [f64; 3],
        coarsest: usize,
        budget: usize,
    ) -> Option<(usize, Vec<u32>)> {
        (0..coarsest.min(self.levels.len())).find_map(|level| {
            let edge = resolution * (1u64 << level) as f64;
            let key = |p: [f64; 3]| {
                p.map(|v| (v / edge).floor().clamp(i32::MIN as f64, i32::MAX as f64) as i32)
            };
            self.in_box(level, key(min), key(max), budget)
                .map(|cells| (level, cells))
        })
    }
}

impl Level {
    fn from_sorted(cells: Vec<([i32; 3], u8)>) -> Level {
        let (keys, probs) = cells.into_iter().unzip();
        Level { keys, probs }
    }

    fn coarser(&self) -> Level {
        let mut merged: HashMap<[i32; 3], u8> = HashMap::default();
        merged.reserve(self.keys.len() / 4);
        for (k, &p) in self.keys.iter().zip(&self.probs) {
            let e = merged.entry(k.map(|v| v >> 1)).or_insert(0);
            *e = (*e).max(p);
        }
        let mut cells: Vec<_> = merged.into_iter().collect();
        cells.sort_unstable_by_key(|c| c.0);
        Level::from_sorted(cells)
    }

    /// The binary form the page reads (all little endian): magic `OCCV`,
    /// level u32, count u32, 0 u32, then count x 3 i32 keys, then count u8
    /// probabilities, padded with zeros to a multiple of 4 bytes.
    pub fn encode(&self, level: usize, which: Option<&[u32]>) -> Vec<u8> {
        let n = which.map_or(self.keys.len(), <[u32]>::len);
        let mut out = Vec::with_capacity(16 + 13 * n + 3);
        out.extend_from_slice(b"OCCV");
        for v in [level as u32, n as u32, 0] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        let each = |f: &mut dyn FnMut(usize)| match which {
            Some(ix) => ix.iter().for_each(|&i| f(i as usize)),
            None => (0..n).for_each(f),
        };
        each(&mut |i| {
            for v in self.keys[i] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        });
        each(&mut |i| out.push(self.probs[i]));
        out.resize(out.len().div_ceil(4) * 4, 0);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(keys: &[[i32; 3]]) -> Level {
        let mut cells: Vec<_> = keys.iter().map(|&k| (k, 200u8)).collect();
        cells.sort_unstable_by_key(|c| c.0);
        Level::from_sorted(cells)
    }

    #[test]
    fn a_coarse_cell_is_occupied_when_any_child_is_and_negative_keys_round_down() {
        let l = level(&[[0, 0, 0], [1, 1, 1], [-1, 0, 0], [2, 0, 0], [-2, -1, 5]]);
        let c = l.coarser();
        assert_eq!(c.keys, vec![[-1, -1, 2], [-1, 0, 0], [0, 0, 0], [1, 0, 0]]);
    }

    #[test]
    fn a_box_finds_its_cells_and_stops_past_the_limit() {
        let p = Pyramid {
            levels: vec![level(&[[0, 0, 0], [1, 5, 0], [1, 1, 1], [3, 1, 1]])],
        };
        assert_eq!(p.in_box(0, [0, 0, 0], [1, 1, 1], 10), Some(vec![0, 1]));
        assert_eq!(p.in_box(0, [0, 0, 0], [3, 9, 9], 3), None);
    }
}
