//! CPU twin of `shaders/update.wgsl`.

use crate::fixed::UNKNOWN;
use crate::stage::{Params, POLICY_PER_SCAN};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering};

/// One Bayes step in log-odds: unknown cells start from the prior (0).
#[inline]
pub fn apply(params: &Params, l: i32, increment: i32) -> i32 {
    let base = if l == UNKNOWN { 0 } else { l };
    (base + increment).clamp(params.l_min, params.l_max)
}

/// The new value of one cell from its marks.
#[inline]
pub fn update_cell(params: &Params, hits: u32, frees: u32, mut l: i32) -> i32 {
    if params.policy == POLICY_PER_SCAN {
        for s in 0..params.n_scans {
            let bit = 1u32 << s;
            if hits & bit != 0 {
                l = apply(params, l, params.l_hit);
            } else if frees & bit != 0 {
                l = apply(params, l, params.l_miss);
            }
        }
        l
    } else {
        let h = hits.min(params.max_count) as i32;
        let m = frees.min(params.max_count) as i32;
        apply(params, l, h * params.l_hit + m * params.l_miss)
    }
}

/// The stage: updates every marked cell of the batch's bricks in `cells`
/// (the map's slot-major pool). `slots[i]` is batch brick i's pool slot.
pub fn update(params: &Params, marks: &[AtomicU32], slots: &[u32], cells: &mut [i32]) {
    let cpb = 1usize << params.cells_log2();
    // Hand each batch brick its own slice of the pool, so bricks update in parallel.
    let mut by_slot: Vec<Option<&mut [i32]>> = cells.chunks_mut(cpb).map(Some).collect();
    let mut work: Vec<(usize, &mut [i32])> = slots
        .iter()
        .enumerate()
        .map(|(i, &s)| (i, by_slot[s as usize].take().expect("slots are distinct")))
        .collect();
    work.par_iter_mut().for_each(|(i, brick)| {
        let m = &marks[2 * *i * cpb..2 * (*i + 1) * cpb];
        for (c, l) in brick.iter_mut().enumerate() {
            let hits = m[2 * c].load(Ordering::Relaxed);
            let frees = m[2 * c + 1].load(Ordering::Relaxed);
            if hits | frees != 0 {
                *l = update_cell(params, hits, frees, *l);
            }
        }
    });
}
