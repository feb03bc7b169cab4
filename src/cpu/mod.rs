//! CPU twins of the GPU stages, one file per stage with the stage's name and
//! the same inputs in binding order. `bricks` has no GPU stage yet: the CPU
//! allocates bricks for every backend (GPU-side allocation is planned).

pub mod bricks;
pub mod traverse;
pub mod update;

use crate::fixed::UNKNOWN;
use crate::map::MapLayers;
use crate::mapper::BatchInput;
use std::sync::atomic::AtomicU32;

/// Runs batches with the CPU twins; holds the map's cell pool.
#[derive(Default)]
pub struct CpuEngine {
    pub layers: MapLayers,
    marks: Vec<AtomicU32>,
}

impl CpuEngine {
    pub fn run(&mut self, batch: &BatchInput, total_slots: usize) -> crate::Result<()> {
        let p = &batch.params;
        let cpb = 1usize << p.cells_log2();
        let n = total_slots * cpb;
        self.layers.cells.resize(n, UNKNOWN);
        if p.counts == 1 {
            self.layers.hits.resize(n, 0);
            self.layers.misses.resize(n, 0);
        }
        let words = p.mark_words as usize * p.n_cells as usize;
        self.marks.truncate(0);
        self.marks.resize_with(words, || AtomicU32::new(0));
        let status = [AtomicU32::new(0)];
        traverse::traverse(
            p,
            batch.rays,
            &batch.table.entries,
            &self.marks,
            &status,
            batch.gauss,
        );
        let missing = status[0].load(std::sync::atomic::Ordering::Relaxed);
        if missing != 0 {
            return Err(crate::Error::Invalid {
                what: "batch",
                reason: format!("internal error: {missing} cells had no brick in the table"),
            });
        }
        let layers = update::Layers {
            cells: &mut self.layers.cells,
            hits: &mut self.layers.hits,
            misses: &mut self.layers.misses,
        };
        update::update(p, &self.marks, batch.slots, layers);
        Ok(())
    }
}
