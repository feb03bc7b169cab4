//! The twin executor: runs the CPU twins in `cpu/` over host buffers laid
//! out as the GPU's, so the stages themselves can be run and checked on a
//! CPU. Its pool is one page (host memory has no binding limit); the marks
//! of a batch are kept under [`MARK_BUDGET_WORDS`] by running groups.

use super::{
    bricks_in, check_missing, keys_of_slots, mark_bytes, rebuild_table, run_stages, BrickCounts,
    Capacity, Engine, Stages,
};
use crate::engine::contract::{
    key_words, BatchInput, FixedRay, Params, RawScan, RayCounts, COUNTERS, COUNTER_BATCH_BRICKS,
    COUNTER_MISSING, COUNTER_OVERFLOW, COUNTER_SLOTS, EMPTY,
};
use crate::engine::fixed::UNKNOWN;
use crate::engine::key::BrickKey;
use crate::engine::stages::bricks::{bricks, BrickBuffers};
use crate::engine::stages::rays::generate;
use crate::engine::stages::traverse::{traverse, TraverseBuffers};
use crate::engine::stages::update::{update, Layers};
use crate::error::{Error, Result};
use crate::map::MapLayers;
use rayon::prelude::*;
use std::borrow::Cow;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// Most mark words one group holds by default (256 MiB).
pub const MARK_BUDGET_WORDS: usize = 1 << 26;

fn atomics(n: usize, v: u32) -> Vec<AtomicU32> {
    (0..n).map(|_| AtomicU32::new(v)).collect()
}

fn grow_atomics(v: &mut Vec<AtomicU32>, n: usize, fill: u32) -> Result<()> {
    if n > v.len() {
        v.try_reserve_exact(n - v.len())
            .map_err(|_| out_of_memory("slot arrays", n * 4))?;
        v.resize_with(n, || AtomicU32::new(fill));
    }
    Ok(())
}

fn out_of_memory(what: &str, bytes: usize) -> Error {
    Error::OutOfMemory(format!(
        "the {what} need {bytes} bytes of host memory, which could not be allocated"
    ))
}

pub struct TwinEngine {
    capacity: Capacity,
    table: Vec<AtomicU32>,
    counters: Vec<AtomicU32>,
    slot_keys: Vec<AtomicU32>,
    stamps: Vec<AtomicU32>,
    slot_local: Vec<AtomicU32>,
    batch_slots: Vec<AtomicU32>,
    marks: Vec<AtomicU32>,
    layers: MapLayers,
    /// The last batch number stamped (0: none; stamps start at 0).
    batch: u32,
    mark_budget: usize,
}

impl Default for TwinEngine {
    fn default() -> Self {
        let c = Capacity::INITIAL;
        TwinEngine {
            capacity: c,
            table: atomics(c.table_entries() * 4, EMPTY),
            counters: atomics(COUNTERS, 0),
            slot_keys: atomics(c.slots as usize * 4, 0),
            stamps: atomics(c.slots as usize, 0),
            slot_local: atomics(c.slots as usize, 0),
            batch_slots: atomics(c.slots as usize, 0),
            marks: Vec::new(),
            layers: MapLayers::default(),
            batch: 0,
            mark_budget: MARK_BUDGET_WORDS,
        }
    }
}

impl TwinEngine {
    /// An engine whose groups hold at most `words` mark words (tests force
    /// many groups with a small budget; the map does not change).
    pub fn with_mark_budget(words: usize) -> Self {
        TwinEngine {
            mark_budget: words,
            ..Default::default()
        }
    }

    fn slots_in_use(&self) -> u32 {
        self.counters[COUNTER_SLOTS]
            .load(Relaxed)
            .min(self.capacity.slots)
    }

    /// The brick of each slot in use.
    fn slot_brick_keys(&self) -> Vec<BrickKey> {
        let n = self.slots_in_use() as usize;
        let words: Vec<u32> = self.slot_keys[..n * 4]
            .iter()
            .map(|a| a.load(Relaxed))
            .collect();
        keys_of_slots(&words, n)
    }

    /// Grows the slot arrays and rebuilds the table for `to`.
    fn grow(&mut self, to: Capacity) -> Result<()> {
        let n = self.slots_in_use();
        let s = to.slots as usize;
        for (v, words) in [
            (&mut self.slot_keys, 4),
            (&mut self.stamps, 1),
            (&mut self.slot_local, 1),
            (&mut self.batch_slots, 1),
        ] {
            grow_atomics(v, s * words, 0)?;
        }
        let keys: Vec<u32> = self.slot_keys[..n as usize * 4]
            .iter()
            .map(|a| a.load(Relaxed))
            .collect();
        self.table = rebuild_table(&keys, n as usize, to)
            .into_iter()
            .map(AtomicU32::new)
            .collect();
        self.counters[COUNTER_SLOTS].store(n, Relaxed);
        self.capacity = to;
        Ok(())
    }

    /// Makes room in the pool for `slots` slots of unknown cells.
    fn reserve_pool(&mut self, slots: usize, cpb: usize, counts: bool) -> Result<()> {
        let n = slots * cpb;
        let l = &mut self.layers;
        if n > l.cells.len() {
            let more = n - l.cells.len();
            let bytes = n * 4 * if counts { 3 } else { 1 };
            l.cells
                .try_reserve(more)
                .map_err(|_| out_of_memory("map's cells", bytes))?;
            l.cells.resize(n, UNKNOWN);
            if counts {
                l.hits
                    .try_reserve(more)
                    .map_err(|_| out_of_memory("map's cells", bytes))?;
                l.misses
                    .try_reserve(more)
                    .map_err(|_| out_of_memory("map's cells", bytes))?;
                l.hits.resize(n, 0);
                l.misses.resize(n, 0);
            }
        }
        Ok(())
    }
}

/// One batch on a [`TwinEngine`]: its rays (those made by `rays` added
/// after the batch's own).
struct TwinBatch<'a> {
    e: &'a mut TwinEngine,
    rays: Cow<'a, [FixedRay]>,
    raw: &'a [RawScan],
    gauss: &'a [i32],
    /// What `rays` made of `raw`.
    counts: RayCounts,
}

impl TwinBatch<'_> {
    fn with_rays(&self, params: &Params) -> Params {
        Params {
            n_rays: self.rays.len() as u32,
            ..*params
        }
    }
}

impl Stages for TwinBatch<'_> {
    fn rays(&mut self) -> Result<u64> {
        let readings: u64 = self.raw.iter().map(|s| s.params.n_readings as u64).sum();
        let most = self.rays.len() as u64 + readings;
        if !self.raw.is_empty() {
            self.counts = generate(self.raw, self.rays.to_mut());
        }
        Ok(most)
    }

    fn ray_counts(&self) -> RayCounts {
        self.counts
    }

    fn host_rays(&self) -> (&[FixedRay], &[RawScan]) {
        (&self.rays, &[])
    }

    fn capacity(&self) -> Capacity {
        self.e.capacity
    }

    fn slots(&self) -> u32 {
        self.e.slots_in_use()
    }

    fn grow(&mut self, to: Capacity) -> Result<()> {
        self.e.grow(to)
    }

    fn next_batch(&mut self) -> u32 {
        self.e.batch += 1;
        self.e.batch
    }

    fn bricks(&mut self, params: &Params) -> Result<BrickCounts> {
        let e = &*self.e;
        e.counters[COUNTER_BATCH_BRICKS].store(0, Relaxed);
        e.counters[COUNTER_OVERFLOW].store(0, Relaxed);
        let b = BrickBuffers {
            table: &e.table,
            counters: &e.counters,
            slot_keys: &e.slot_keys,
            stamps: &e.stamps,
            slot_local: &e.slot_local,
            batch_slots: &e.batch_slots,
        };
        bricks(&self.with_rays(params), &self.rays, &b);
        Ok(BrickCounts {
            batch_bricks: e.counters[COUNTER_BATCH_BRICKS].load(Relaxed),
            overflow: e.counters[COUNTER_OVERFLOW].load(Relaxed),
        })
    }

    fn reserve_pool(&mut self, params: &Params) -> Result<u32> {
        let cpb = 1usize << params.cells_log2();
        let slots = self.e.slots_in_use() as usize;
        self.e.reserve_pool(slots, cpb, params.counts == 1)?;
        Ok(bricks_in(params, self.e.mark_budget as u64 * 4))
    }

    fn clear_marks(&mut self, params: &Params) -> Result<()> {
        let marks = &mut self.e.marks;
        let len = (mark_bytes(params, params.group_bricks as u64) / 4) as usize;
        if marks.len() < len {
            marks
                .try_reserve(len - marks.len())
                .map_err(|_| out_of_memory("marks", len * 4))?;
            marks.resize_with(len, || AtomicU32::new(0));
        }
        marks[..len]
            .par_iter()
            .with_min_len(1 << 16)
            .for_each(|m| m.store(0, Relaxed));
        Ok(())
    }

    fn traverse(&mut self, params: &Params) -> Result<()> {
        let e = &*self.e;
        let b = TraverseBuffers {
            table: &e.table,
            slot_local: &e.slot_local,
            marks: &e.marks,
            counters: &e.counters,
            gauss: self.gauss,
        };
        traverse(&self.with_rays(params), &self.rays, &b);
        Ok(())
    }

    fn update(&mut self, params: &Params) -> Result<()> {
        // Host memory has no binding limit: the pool is one page.
        let params = Params {
            page_first: 0,
            page_slots: self.e.slots_in_use(),
            ..self.with_rays(params)
        };
        let e = &mut *self.e;
        let layers = Layers {
            cells: &mut e.layers.cells,
            hits: &mut e.layers.hits,
            misses: &mut e.layers.misses,
        };
        update(&params, &e.marks, &e.batch_slots, layers);
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        check_missing(self.e.counters[COUNTER_MISSING].load(Relaxed))
    }
}

impl TwinEngine {
    fn run_batch(&mut self, batch: &BatchInput, raw: &[RawScan]) -> Result<RayCounts> {
        let mut b = TwinBatch {
            e: self,
            rays: Cow::Borrowed(batch.rays),
            raw,
            gauss: batch.gauss,
            counts: RayCounts::default(),
        };
        run_stages(&mut b, &batch.params)
    }
}

impl Engine for TwinEngine {
    fn run(&mut self, batch: &BatchInput) -> Result<()> {
        self.run_batch(batch, &[]).map(|_| ())
    }

    fn run_raw(&mut self, batch: &BatchInput, raw: &[RawScan]) -> Result<RayCounts> {
        self.run_batch(batch, raw)
    }

    fn snapshot(&mut self, _counts: bool) -> Result<(Vec<BrickKey>, MapLayers)> {
        Ok((self.slot_brick_keys(), self.layers.clone()))
    }

    fn into_layers(mut self: Box<Self>, _counts: bool) -> Result<(Vec<BrickKey>, MapLayers)> {
        Ok((self.slot_brick_keys(), std::mem::take(&mut self.layers)))
    }

    fn load(&mut self, params: &Params, keys: &[BrickKey], layers: MapLayers) -> Result<()> {
        let n = keys.len();
        // Room for the slots first, then their keys, then the table of them.
        let capacity = self.capacity.for_slots(n as u32);
        self.grow(capacity)?;
        for (s, &k) in keys.iter().enumerate() {
            for (a, w) in key_words(k).into_iter().enumerate() {
                self.slot_keys[s * 4 + a].store(w, Relaxed);
            }
        }
        self.counters[COUNTER_SLOTS].store(n as u32, Relaxed);
        self.grow(capacity)?;
        let cpb = 1usize << params.cells_log2();
        self.reserve_pool(n, cpb, params.counts == 1)?;
        self.layers.cells[..n * cpb].copy_from_slice(&layers.cells);
        if params.counts == 1 {
            self.layers.hits[..n * cpb].copy_from_slice(&layers.hits);
            self.layers.misses[..n * cpb].copy_from_slice(&layers.misses);
        }
        Ok(())
    }

    fn describe(&self) -> String {
        let n = rayon::current_num_threads();
        format!("cpu twins ({n} thread{})", if n == 1 { "" } else { "s" })
    }
}
