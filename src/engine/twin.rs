//! The twin executor: runs the CPU twins in `cpu/` over host buffers laid
//! out as the GPU's, so the stages themselves can be run and checked on a
//! CPU. Its pool is one page (host memory has no binding limit); the marks
//! of a batch are kept under [`MARK_BUDGET_WORDS`] by running groups.

use super::{check_missing, groups, keys_of_slots, rebuild_table, Capacity, Engine};
use crate::engine::contract::{
    key_words, BatchInput, Params, COUNTERS, COUNTER_BATCH_BRICKS, COUNTER_MISSING,
    COUNTER_OVERFLOW, COUNTER_SLOTS, EMPTY,
};
use crate::engine::fixed::UNKNOWN;
use crate::engine::key::BrickKey;
use crate::engine::stages::bricks::{bricks, BrickBuffers};
use crate::engine::stages::traverse::{traverse, TraverseBuffers};
use crate::engine::stages::update::{update, Layers};
use crate::error::{Error, Result};
use crate::map::MapLayers;
use rayon::prelude::*;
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

    /// Runs `bricks` until no insertion overflows; returns the params with
    /// the batch number and table that held.
    fn run_bricks(&mut self, batch: &BatchInput) -> Result<Params> {
        loop {
            self.batch += 1;
            let params = self.capacity.bricks_params(self.batch, &batch.params);
            self.counters[COUNTER_BATCH_BRICKS].store(0, Relaxed);
            self.counters[COUNTER_OVERFLOW].store(0, Relaxed);
            let b = BrickBuffers {
                table: &self.table,
                counters: &self.counters,
                slot_keys: &self.slot_keys,
                stamps: &self.stamps,
                slot_local: &self.slot_local,
                batch_slots: &self.batch_slots,
            };
            bricks(&params, batch.rays, &b);
            if self.counters[COUNTER_OVERFLOW].load(Relaxed) == 0 {
                return Ok(params);
            }
            self.grow(self.capacity.after_overflow())?;
        }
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

impl Engine for TwinEngine {
    fn run(&mut self, batch: &BatchInput) -> Result<()> {
        let grown = self.capacity.for_slots(self.slots_in_use());
        if grown != self.capacity {
            self.grow(grown)?;
        }
        let mut params = self.run_bricks(batch)?;
        let cpb = 1usize << params.cells_log2();
        let slots = self.slots_in_use() as usize;
        self.reserve_pool(slots, cpb, params.counts == 1)?;
        params.page_first = 0;
        params.page_slots = slots as u32;
        let words = params.mark_words as usize;
        let n = self.counters[COUNTER_BATCH_BRICKS].load(Relaxed);
        let max_group = (self.mark_budget / (words * cpb)) as u32;
        for (first, count) in groups(n, max_group) {
            params.group_first = first;
            params.group_bricks = count;
            let len = count as usize * cpb * words;
            if self.marks.len() < len {
                self.marks
                    .try_reserve(len - self.marks.len())
                    .map_err(|_| out_of_memory("marks", len * 4))?;
                self.marks.resize_with(len, || AtomicU32::new(0));
            }
            self.marks[..len]
                .par_iter()
                .with_min_len(1 << 16)
                .for_each(|m| m.store(0, Relaxed));
            let b = TraverseBuffers {
                table: &self.table,
                slot_local: &self.slot_local,
                marks: &self.marks,
                counters: &self.counters,
                gauss: batch.gauss,
            };
            traverse(&params, batch.rays, &b);
            let layers = Layers {
                cells: &mut self.layers.cells,
                hits: &mut self.layers.hits,
                misses: &mut self.layers.misses,
            };
            update(&params, &self.marks, &self.batch_slots, layers);
        }
        check_missing(self.counters[COUNTER_MISSING].load(Relaxed))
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
