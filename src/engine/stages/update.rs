//! CPU twin of `shaders/update.wgsl`: applies the group's marks to its
//! bricks' cells. The CPU's pool is one page holding every slot.

use super::common::{packed_shift, packed_word};
use crate::engine::contract::{Params, POLICY_PER_RAY, POLICY_PER_SCAN};
use crate::engine::fixed::UNKNOWN;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// One Bayes step in log-odds: unknown cells start from the prior (0).
#[inline]
pub fn apply(params: &Params, l: i32, increment: i32) -> i32 {
    let base = if l == UNKNOWN { 0 } else { l };
    // max/min rather than clamp (the same for l_min <= l_max, which the
    // config checks): no assert, so loops over cells vectorise.
    (base + increment).max(params.l_min).min(params.l_max)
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
        // The scans that saw the cell, in order; within a scan a hit wins
        // over a free pass.
        let mut seen = hit_mark | free_mark;
        while seen != 0 {
            let bit = seen & seen.wrapping_neg();
            seen ^= bit;
            let inc = if hit_mark & bit != 0 {
                params.l_hit
            } else {
                params.l_miss
            };
            l = apply(params, l, inc);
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

/// The marks of group cell `c`: its words, or its hit and free bits when
/// packed (`mark_bits`).
#[inline]
fn marks_of(params: &Params, marks: &[AtomicU32], c: usize) -> [u32; 3] {
    let mut m = [0u32; 3];
    if params.mark_bits != 0 {
        let word = marks[packed_word(params.mark_bits, c as u32) as usize].load(Relaxed);
        let bits = word >> packed_shift(params.mark_bits, c as u32);
        let one = (1 << params.mark_bits) - 1;
        m[0] = bits & one;
        m[1] = (bits >> params.mark_bits) & one;
    } else {
        let words = params.mark_words as usize;
        for (w, v) in m.iter_mut().enumerate().take(words) {
            *v = marks[c * words + w].load(Relaxed);
        }
    }
    m
}

/// The cell storage the stage writes (bindings 3 to 5): slot-major
/// log-odds and, when the map keeps them, hit and miss counts (else empty).
pub struct Layers<'a> {
    pub cells: &'a mut [i32],
    pub hits: &'a mut [u32],
    pub misses: &'a mut [u32],
}

/// Cuts `layer` into the `cpb`-long chunks of `sorted` slots (ascending,
/// distinct), so each brick can be updated on its own thread.
fn chunks_of<'a, T>(mut layer: &'a mut [T], sorted: &[u32], cpb: usize) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(sorted.len());
    if layer.is_empty() {
        return out;
    }
    let mut next = 0usize;
    for &slot in sorted {
        let rest = std::mem::take(&mut layer);
        let (_, tail) = rest.split_at_mut((slot as usize - next) * cpb);
        let (chunk, tail) = tail.split_at_mut(cpb);
        out.push(chunk);
        layer = tail;
        next = slot as usize + 1;
    }
    out
}

/// The stage: updates every touched cell of the group's bricks.
pub fn update(params: &Params, marks: &[AtomicU32], batch_slots: &[AtomicU32], layers: Layers) {
    let cpb = 1usize << params.cells_log2();
    let counts = params.counts == 1;
    let first = params.group_first as usize;
    // (slot, index in the group), by slot: each brick's cells are its own.
    let mut order: Vec<(u32, usize)> = (0..params.group_bricks as usize)
        .map(|g| (batch_slots[first + g].load(Relaxed), g))
        .filter(|&(s, _)| s.wrapping_sub(params.page_first) < params.page_slots)
        .map(|(s, g)| (s - params.page_first, g))
        .collect();
    order.sort_unstable();
    let slots: Vec<u32> = order.iter().map(|&(s, _)| s).collect();
    let cells = chunks_of(layers.cells, &slots, cpb);
    let mut hits = chunks_of(layers.hits, &slots, cpb).into_iter();
    let mut misses = chunks_of(layers.misses, &slots, cpb).into_iter();
    let work: Vec<_> = order
        .iter()
        .zip(cells)
        .map(|(&(_, g), c)| (g, c, hits.next(), misses.next()))
        .collect();
    work.into_par_iter()
        .for_each(|(g, cells, mut hits, mut misses)| {
            for c in 0..cpb {
                let m = marks_of(params, marks, g * cpb + c);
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
