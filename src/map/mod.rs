//! The brick map: a hash from brick keys to fixed blocks of cells.
//!
//! Cells of brick `slot` live at `cells[slot * cells_per_brick ..]`, in the
//! same layout the GPU pool uses, so a map downloaded from the GPU is the same
//! bytes as one the CPU built (up to slot order, which the comparison and the
//! file format do not depend on).

mod brick_walk;
pub mod compare;
pub mod compare_json;
pub mod estimate;
pub mod query;
pub mod ray_cells;

use crate::config::MapConfig;
use crate::engine::fixed::{self, UNKNOWN};
use crate::engine::key::{BrickKey, BrickShape, CellKey};
use rustc_hash::FxHashMap as HashMap;

/// Brick key -> slot, and the key of each slot.
#[derive(Clone, Debug, Default)]
pub(crate) struct BrickIndex {
    slots: HashMap<BrickKey, u32>,
    keys: Vec<BrickKey>,
}

impl BrickIndex {
    pub(crate) fn get(&self, key: &BrickKey) -> Option<u32> {
        self.slots.get(key).copied()
    }

    /// The slot of `key`, allocating the next one if the brick is new.
    pub(crate) fn get_or_insert(&mut self, key: BrickKey) -> (u32, bool) {
        let next = self.keys.len() as u32;
        match self.slots.entry(key) {
            std::collections::hash_map::Entry::Occupied(e) => (*e.get(), false),
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(next);
                self.keys.push(key);
                (next, true)
            }
        }
    }

    /// The index of bricks given in slot order (slot i holds `keys[i]`).
    pub(crate) fn from_keys(keys: Vec<BrickKey>) -> Self {
        let slots = keys
            .iter()
            .enumerate()
            .map(|(i, &k)| (k, i as u32))
            .collect();
        BrickIndex { slots, keys }
    }

    pub(crate) fn len(&self) -> usize {
        self.keys.len()
    }

    pub(crate) fn keys(&self) -> &[BrickKey] {
        &self.keys
    }
}

/// A map's cell layers, slot-major.
#[derive(Clone, Debug, Default)]
pub struct MapLayers {
    /// Log-odds (fixed point) of every cell, slot-major.
    pub cells: Vec<i32>,
    /// Hit counts, same layout (empty without counts).
    pub hits: Vec<u32>,
    /// Miss counts, same layout (empty without counts).
    pub misses: Vec<u32>,
}

/// Mutable views of a map's layers (slot-major).
pub(crate) struct LayersMut<'a> {
    pub cells: &'a mut [i32],
    pub hits: &'a mut [u32],
    pub misses: &'a mut [u32],
}

/// What a cell is, read with the map's occupancy threshold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellState {
    /// No measurement reached the cell.
    Unknown,
    /// At or below the occupancy threshold.
    Free,
    /// Above the occupancy threshold.
    Occupied,
}

/// An occupancy map: bricks of cells, each cell a log-odds value (fixed point,
/// [`crate::engine::fixed`]) or unknown, with optional hit/miss counts. Read it in world coordinates
/// with [`Map::query_point`], [`Map::cast_ray`], [`Map::occupied_cells`], [`Map::cells_in_box`]
/// and [`Map::bounds`].
#[derive(Clone, Debug)]
pub struct Map {
    /// How the map was built (resolution, dims, sensor model, thresholds).
    pub config: MapConfig,
    /// The shape of its bricks.
    pub shape: BrickShape,
    index: BrickIndex,
    cells: Vec<i32>,
    /// Hit and miss counts per cell, same layout as `cells`; empty unless
    /// `config.counts`.
    hits: Vec<u32>,
    misses: Vec<u32>,
}

/// A map's occupancy threshold in fixed point ([`Map::states`]): what a
/// log-odds value means.
#[derive(Clone, Copy, Debug)]
pub struct States {
    l_occupied: i32,
}

impl States {
    /// The state that log-odds `v` means.
    #[inline]
    pub fn of(&self, v: i32) -> CellState {
        if v == UNKNOWN {
            CellState::Unknown
        } else if v > self.l_occupied {
            CellState::Occupied
        } else {
            CellState::Free
        }
    }
}

/// Counts and extent of a map, as `occmap info` reports them.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MapSummary {
    /// Cell edge (metres).
    pub resolution: f64,
    /// 2D or 3D.
    pub dims: crate::config::Dims,
    /// Bricks allocated.
    pub bricks: usize,
    /// Cells in one brick.
    pub cells_per_brick: usize,
    /// Cells a measurement reached.
    pub known_cells: u64,
    /// Known cells above the occupancy threshold.
    pub occupied_cells: u64,
    /// Known cells at or below it.
    pub free_cells: u64,
    /// Cell storage plus the brick index (bytes).
    pub memory_bytes: u64,
    /// `memory_bytes` per known cell (0 for an empty map).
    pub bytes_per_known_cell: f64,
    /// Min and max corner (metres) of the known cells; None for an empty map.
    pub bounds_min: Option<[f64; 3]>,
    /// Max corner (metres) of the known cells; None for an empty map.
    pub bounds_max: Option<[f64; 3]>,
}

impl Map {
    /// An empty map of this configuration.
    pub fn new(config: MapConfig) -> Self {
        let shape = config.brick_shape();
        Map {
            config,
            shape,
            index: BrickIndex::default(),
            cells: Vec::new(),
            hits: Vec::new(),
            misses: Vec::new(),
        }
    }

    /// Builds a map from an index and its slot-major layers (the GPU
    /// download). Count layers are empty unless `config.counts`.
    pub(crate) fn from_parts(config: MapConfig, index: BrickIndex, layers: MapLayers) -> Self {
        let shape = config.brick_shape();
        let n = index.len() * shape.cells_per_brick();
        let counts = if config.counts { n } else { 0 };
        assert!(
            layers.cells.len() == n && layers.hits.len() == counts && layers.misses.len() == counts,
            "layer sizes do not match the brick index"
        );
        Map {
            config,
            shape,
            index,
            cells: layers.cells,
            hits: layers.hits,
            misses: layers.misses,
        }
    }

    /// Hit and miss counts of a cell, when the map keeps them.
    pub fn counts(&self, cell: CellKey) -> Option<(u32, u32)> {
        if !self.config.counts {
            return None;
        }
        let slot = self.index.get(&self.shape.brick_of(cell))? as usize;
        let i = slot * self.shape.cells_per_brick() + self.shape.index_in_brick(cell);
        Some((self.hits[i], self.misses[i]))
    }

    /// The count layers (empty unless `config.counts`).
    pub fn count_layers(&self) -> (&[u32], &[u32]) {
        (&self.hits, &self.misses)
    }

    /// Sets a cell's counts (the map must keep counts).
    pub fn set_counts(&mut self, cell: CellKey, hits: u32, misses: u32) {
        assert!(self.config.counts, "this map keeps no counts");
        let slot = self.ensure_brick(self.shape.brick_of(cell)) as usize;
        let i = slot * self.shape.cells_per_brick() + self.shape.index_in_brick(cell);
        self.hits[i] = hits;
        self.misses[i] = misses;
    }

    /// The map taken apart: its config, the brick of each slot, the layers.
    pub(crate) fn into_parts(self) -> (MapConfig, Vec<BrickKey>, MapLayers) {
        let layers = MapLayers {
            cells: self.cells,
            hits: self.hits,
            misses: self.misses,
        };
        (self.config, self.index.keys, layers)
    }

    pub(crate) fn index(&self) -> &BrickIndex {
        &self.index
    }

    /// The cell layers, for readers that fill a map brick by brick.
    pub(crate) fn layers_mut(&mut self) -> LayersMut<'_> {
        LayersMut {
            cells: &mut self.cells,
            hits: &mut self.hits,
            misses: &mut self.misses,
        }
    }

    pub(crate) fn cells(&self) -> &[i32] {
        &self.cells
    }

    /// Makes room for `bricks` more bricks, failing (not aborting) when
    /// memory runs out: a reader that expands a small file into many cells
    /// (an octree's large leaves) asks first, so a file that stands for more
    /// cells than memory holds is a clean error, not an abort.
    pub(crate) fn try_reserve_bricks(&mut self, bricks: u64) -> crate::Result<()> {
        fn more<T>(v: &mut Vec<T>, n: u64) -> bool {
            usize::try_from(n).is_ok_and(|n| v.try_reserve_exact(n).is_ok())
        }
        let cells = bricks.saturating_mul(self.shape.cells_per_brick() as u64);
        let counts = if self.config.counts { cells } else { 0 };
        let fits = more(&mut self.cells, cells)
            && more(&mut self.hits, counts)
            && more(&mut self.misses, counts)
            && more(&mut self.index.keys, bricks)
            && usize::try_from(bricks).is_ok_and(|n| self.index.slots.try_reserve(n).is_ok());
        if fits {
            return Ok(());
        }
        let bytes = cells
            .saturating_add(2 * counts)
            .saturating_mul(4)
            .saturating_add(bricks.saturating_mul(32));
        Err(crate::Error::OutOfMemory(format!(
            "the map's {cells} cells need {bytes} bytes of host memory, which could not be allocated"
        )))
    }

    /// Adds a brick of unknown cells if it is not there; returns its slot.
    pub(crate) fn ensure_brick(&mut self, key: BrickKey) -> u32 {
        let (slot, new) = self.index.get_or_insert(key);
        if new {
            let cpb = self.shape.cells_per_brick();
            self.cells.resize(self.cells.len() + cpb, UNKNOWN);
            if self.config.counts {
                self.hits.resize(self.cells.len(), 0);
                self.misses.resize(self.cells.len(), 0);
            }
        }
        slot
    }

    /// Raw fixed-point log-odds of a cell; None when unknown.
    pub fn get(&self, cell: CellKey) -> Option<i32> {
        let slot = self.index.get(&self.shape.brick_of(cell))? as usize;
        let v = self.cells[slot * self.shape.cells_per_brick() + self.shape.index_in_brick(cell)];
        (v != UNKNOWN).then_some(v)
    }

    /// Sets a cell's raw log-odds (UNKNOWN clears it).
    pub fn set(&mut self, cell: CellKey, value: i32) {
        let slot = self.ensure_brick(self.shape.brick_of(cell)) as usize;
        let i = slot * self.shape.cells_per_brick() + self.shape.index_in_brick(cell);
        self.cells[i] = value;
    }

    /// Occupancy probability of a cell; None if unknown.
    pub fn probability(&self, cell: CellKey) -> Option<f64> {
        self.get(cell).map(fixed::probability)
    }

    /// The state a log-odds value means under this map's threshold. The
    /// threshold is worked out from the configured probability at each
    /// call; a loop over cells takes [`Map::states`] once instead.
    pub fn state_of_value(&self, v: i32) -> CellState {
        self.states().of(v)
    }

    /// The map's threshold, worked out once, to classify many values.
    pub fn states(&self) -> States {
        States {
            l_occupied: fixed::to_fixed(fixed::logit(self.config.occupied_threshold)),
        }
    }

    /// The state of a cell.
    pub fn state(&self, cell: CellKey) -> CellState {
        self.state_of_value(self.get(cell).unwrap_or(UNKNOWN))
    }

    /// Every brick with its key and cells, in slot order.
    pub fn bricks(&self) -> impl Iterator<Item = (BrickKey, &[i32])> {
        let cpb = self.shape.cells_per_brick();
        self.index
            .keys()
            .iter()
            .copied()
            .zip(self.cells.chunks_exact(cpb))
    }

    /// Every known cell with its raw log-odds, in slot order.
    pub fn known_cells(&self) -> impl Iterator<Item = (CellKey, i32)> + '_ {
        let shape = self.shape;
        self.bricks().flat_map(move |(key, cells)| {
            cells
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != UNKNOWN)
                .map(move |(i, v)| (shape.cell_at(key, i), *v))
        })
    }

    /// Counts and extent, as `occmap info` reports them.
    pub fn summary(&self) -> MapSummary {
        use rayon::prelude::*;
        let l_occ = self.config.fixed().l_occupied;
        let shape = self.shape;
        let cpb = shape.cells_per_brick();
        // Brick by brick in parallel: counts in a loop over the cells alone
        // (a 10^7-cell map took as long to sum up on one thread as to map on
        // two), then the extent from the bricks on the edge of the known
        // bricks' box, where the outermost cells must lie.
        type Part = (u64, u64, [i32; 3], [i32; 3]);
        let none = || (0u64, 0u64, [i32::MAX; 3], [i32::MIN; 3]);
        let merge = |a: Part, b: Part| {
            (
                a.0 + b.0,
                a.1 + b.1,
                [0, 1, 2].map(|i| a.2[i].min(b.2[i])),
                [0, 1, 2].map(|i| a.3[i].max(b.3[i])),
            )
        };
        let bricks = || {
            self.index
                .keys()
                .par_iter()
                .zip(self.cells.par_chunks_exact(cpb))
        };
        let (known, occ, blo, bhi) = bricks()
            .map(|(&key, cells)| {
                let known = cells.iter().filter(|&&v| v != UNKNOWN).count() as u64;
                // UNKNOWN is i32::MIN, below any threshold.
                let occ = cells.iter().filter(|&&v| v > l_occ).count() as u64;
                let (lo, hi) = if known > 0 {
                    (key, key)
                } else {
                    ([i32::MAX; 3], [i32::MIN; 3])
                };
                (known, occ, lo, hi)
            })
            .reduce(none, merge);
        let (_, _, lo, hi) = bricks()
            .filter(|(key, _)| (0..3).any(|a| key[a] == blo[a] || key[a] == bhi[a]))
            .map(|(&key, cells)| {
                let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
                for (i, _) in cells.iter().enumerate().filter(|(_, &v)| v != UNKNOWN) {
                    let c = shape.cell_at(key, i);
                    for a in 0..3 {
                        lo[a] = lo[a].min(c[a]);
                        hi[a] = hi[a].max(c[a]);
                    }
                }
                (0, 0, lo, hi)
            })
            .reduce(none, merge);
        let r = self.config.resolution;
        let bounds =
            (known > 0).then(|| (lo.map(|v| v as f64 * r), hi.map(|v| (v as f64 + 1.0) * r)));
        MapSummary {
            resolution: r,
            dims: self.config.dims,
            bricks: self.index.len(),
            cells_per_brick: self.shape.cells_per_brick(),
            known_cells: known,
            occupied_cells: occ,
            free_cells: known - occ,
            memory_bytes: self.memory_bytes(),
            bytes_per_known_cell: if known == 0 {
                0.0
            } else {
                self.memory_bytes() as f64 / known as f64
            },
            bounds_min: bounds.map(|b| b.0),
            bounds_max: bounds.map(|b| b.1),
        }
    }

    /// Bytes of cell storage (log-odds and counts) plus the brick index.
    pub fn memory_bytes(&self) -> u64 {
        let cells = ((self.cells.len() + self.hits.len() + self.misses.len()) * 4) as u64;
        // key (12 B) + slot (4 B) in the hash map, plus the key list.
        let index = (self.index.len() * (16 + 12)) as u64;
        cells + index
    }
}
