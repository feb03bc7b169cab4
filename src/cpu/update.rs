//! CPU twin of `shaders/update.wgsl`.

use crate::fixed::UNKNOWN;
use crate::stage::{Params, POLICY_PER_RAY, POLICY_PER_SCAN};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering};

/// One Bayes step in log-odds: unknown cells start from the prior (0).
#[inline]
pub fn apply(params: &Params, l: i32, increment: i32) -> i32 {
    let base = if l == UNKNOWN { 0 } else { l };
    (base + increment).clamp(params.l_min, params.l_max)
}

/// One cell's new (log-odds, added hits, added misses) from its marks, or
/// None when the batch did not touch it.
#[inline]
pub fn update_cell(params: &Params, marks: &[u32], mut l: i32) -> Option<(i32, u32, u32)> {
    let (hit_mark, free_mark) = (marks[0], marks[1]);
    let touched = hit_mark | free_mark != 0 || (params.policy == POLICY_PER_RAY && marks[2] != 0);
    if !touched {
        return None;
    }
    if params.policy == POLICY_PER_SCAN {
        // Scans in order; within a scan a hit wins over a free pass.
        for s in 0..params.n_scans {
            let bit = 1u32 << s;
            if hit_mark & bit != 0 {
                l = apply(params, l, params.l_hit);
            } else if free_mark & bit != 0 {
                l = apply(params, l, params.l_miss);
            }
        }
        Some((
            l,
            hit_mark.count_ones(),
            (free_mark & !hit_mark).count_ones(),
        ))
    } else {
        Some((apply(params, l, marks[2] as i32), hit_mark, free_mark))
    }
}

/// The map's cell storage the update stage writes: slot-major log-odds and,
/// when the map keeps them, hit and miss counts.
pub struct Layers<'a> {
    pub cells: &'a mut [i32],
    pub hits: &'a mut [u32],
    pub misses: &'a mut [u32],
}

/// The stage: updates every touched cell of the batch's bricks. `slots[i]` is
/// batch brick i's slot in the pool.
pub fn update(params: &Params, marks: &[AtomicU32], slots: &[u32], layers: Layers) {
    let cpb = 1usize << params.cells_log2();
    let words = params.mark_words as usize;
    let counts = params.counts == 1;
    // Hand each batch brick its own slices of the pool, so bricks update in parallel.
    let mut cells: Vec<Option<&mut [i32]>> = layers.cells.chunks_mut(cpb).map(Some).collect();
    let mut hits: Vec<Option<&mut [u32]>> = layers.hits.chunks_mut(cpb).map(Some).collect();
    let mut misses: Vec<Option<&mut [u32]>> = layers.misses.chunks_mut(cpb).map(Some).collect();
    let mut work: Vec<_> = slots
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            let s = s as usize;
            let c = cells[s].take().expect("slots are distinct");
            let h = hits.get_mut(s).and_then(Option::take);
            let m = misses.get_mut(s).and_then(Option::take);
            (i, c, h, m)
        })
        .collect();
    work.par_iter_mut().for_each(|(i, cells, hits, misses)| {
        let base = *i * cpb * words;
        let mut m = [0u32; 3];
        for c in 0..cpb {
            for (w, v) in m.iter_mut().enumerate().take(words) {
                *v = marks[base + c * words + w].load(Ordering::Relaxed);
            }
            if let Some((l, dh, dm)) = update_cell(params, &m, cells[c]) {
                cells[c] = l;
                if counts {
                    if let (Some(h), Some(ms)) = (hits.as_deref_mut(), misses.as_deref_mut()) {
                        h[c] += dh;
                        ms[c] += dm;
                    }
                }
            }
        }
    });
}
