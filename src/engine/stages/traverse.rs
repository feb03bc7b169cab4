//! CPU twin of `shaders/traverse.wgsl`: walks every ray's cells and marks
//! what the batch saw in them, for the cells of the current group of batch
//! bricks. Functions are named and shaped as in the shader.

use super::common::{lookup, packed_shift, packed_word, Walk};
use crate::engine::contract::FixedRay;
use crate::engine::contract::{
    key_words, Params, COUNTER_MISSING, EMPTY, FAN_SHIFT, MODEL_GAUSSIAN, POLICY_PER_RAY,
    POLICY_PER_SCAN, TABLE_SHIFT, WEIGHT_ONE, WEIGHT_SHIFT,
};
use crate::engine::fixed::FRAC_BITS;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// The stage's buffers, in binding order after the params and rays.
pub struct TraverseBuffers<'a> {
    pub table: &'a [AtomicU32],
    pub slot_local: &'a [AtomicU32],
    pub marks: &'a [AtomicU32],
    pub counters: &'a [AtomicU32],
    pub gauss: &'a [i32],
}

/// What a cell at step k of a ray is.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Hit,
    Free,
    /// Past the measured cell of a Gaussian hit ray.
    Tail,
}

#[inline]
pub fn kind_at(ray: &FixedRay, k: u32) -> Kind {
    if ray.is_hit() && k == ray.hit_step {
        Kind::Hit
    } else if ray.is_hit() && k > ray.hit_step {
        Kind::Tail
    } else {
        Kind::Free
    }
}

/// The Gaussian at `steps` traversal steps from the measured cell.
#[inline]
fn gauss_at(params: &Params, gauss: &[i32], steps: u32, step_len: u32) -> i32 {
    let i = (steps * step_len) >> TABLE_SHIFT;
    if i < params.table_len {
        gauss[i as usize]
    } else {
        0
    }
}

/// The per-ray increment of a cell (inverse sensor model, weighted).
#[inline]
pub fn increment(params: &Params, gauss: &[i32], ray: &FixedRay, k: u32, kind: Kind) -> i32 {
    let mut base = if kind == Kind::Hit {
        params.l_hit
    } else {
        params.l_miss
    };
    if params.model == MODEL_GAUSSIAN && ray.is_hit() {
        match kind {
            Kind::Free => {
                let g = gauss_at(params, gauss, ray.hit_step - k, ray.step_len);
                base = params.l_miss + (((params.l_hit - params.l_miss) * g) >> WEIGHT_SHIFT);
            }
            Kind::Tail => {
                let g = gauss_at(params, gauss, k - ray.hit_step, ray.step_len);
                base = (params.l_hit * g) >> WEIGHT_SHIFT;
            }
            Kind::Hit => {}
        }
    }
    let density = if ray.fan != 0 {
        (WEIGHT_ONE as i32).min(((((k * ray.step_len) >> FRAC_BITS) * ray.fan) >> FAN_SHIFT) as i32)
    } else {
        WEIGHT_ONE as i32
    };
    (((base * ray.weight as i32) >> WEIGHT_SHIFT) * density) >> WEIGHT_SHIFT
}

/// Records the evidence of cell `c` of the group in its marks.
#[inline]
fn mark(params: &Params, marks: &[AtomicU32], c: u32, ray: &FixedRay, kind: Kind, inc: i32) {
    let w = (params.mark_words * c) as usize;
    let hit_word = if kind == Kind::Hit { 0 } else { 1 };
    if params.policy == POLICY_PER_SCAN {
        let (word, bit) = if params.mark_bits != 0 {
            let free = if kind == Kind::Hit {
                0
            } else {
                params.mark_bits
            };
            let shift = packed_shift(params.mark_bits, c) + free;
            (
                packed_word(params.mark_bits, c) as usize,
                1u32 << (ray.scan + shift),
            )
        } else {
            (w + hit_word, 1u32 << ray.scan)
        };
        let m = &marks[word];
        // Rays of one scan share the cells near the sensor: a plain load
        // skips most read-modify-writes. Same result, fewer atomics.
        if m.load(Relaxed) & bit == 0 {
            m.fetch_or(bit, Relaxed);
        }
    } else {
        if kind != Kind::Tail {
            marks[w + hit_word].fetch_add(1, Relaxed);
        }
        marks[w + 2].fetch_add(inc as u32, Relaxed);
    }
}

/// The stage over every ray of the batch.
pub fn traverse(params: &Params, rays: &[FixedRay], b: &TraverseBuffers) {
    rays[..params.n_rays as usize]
        .par_iter()
        .with_min_len(64)
        .for_each(|ray| traverse_ray(params, ray, b));
}

/// The group index of brick `bk` (EMPTY outside the group), or EMPTY and a
/// missing brick counted when it is not in the table.
#[inline]
fn group_index_of(params: &Params, b: &TraverseBuffers, bk: [i32; 3]) -> u32 {
    let slot = lookup(b.table, params.table_mask, key_words(bk));
    if slot == EMPTY {
        b.counters[COUNTER_MISSING].fetch_add(1, Relaxed);
        return EMPTY;
    }
    // Wrapping: a brick before the group lands past its end.
    let g = b.slot_local[slot as usize]
        .load(Relaxed)
        .wrapping_sub(params.group_first);
    if g < params.group_bricks {
        g
    } else {
        EMPTY
    }
}

/// `main`: one ray, its bricks in the outer loop and their cells inside.
fn traverse_ray(params: &Params, ray: &FixedRay, b: &TraverseBuffers) {
    let shape = params.shape();
    let cells_log2 = params.cells_log2();
    let mut w = Walk::start(ray.origin, ray.end, [FRAC_BITS; 3]);
    // One face a step: the last cell is at step `steps` (as the shader ends).
    let steps = w.steps_left();
    let mut k = 0u32;
    loop {
        let bk = shape.brick_of(w.cell());
        let group_index = group_index_of(params, b, bk);
        loop {
            let last = k as u64 == steps;
            let kind = kind_at(ray, k);
            // A miss ray does not update its end cell.
            let mut skip = last && !ray.is_hit();
            let mut inc = 0;
            if !skip && params.policy == POLICY_PER_RAY {
                inc = increment(params, b.gauss, ray, k, kind);
                // A zero increment carries no evidence: the cell stays as it is.
                skip = inc == 0;
            }
            if !skip && group_index != EMPTY {
                let cell = shape.index_in_brick(w.cell()) as u32;
                mark(
                    params,
                    b.marks,
                    (group_index << cells_log2) | cell,
                    ray,
                    kind,
                    inc,
                );
            }
            if last {
                return;
            }
            k += 1;
            w.step();
            if shape.brick_of(w.cell()) != bk {
                break;
            }
        }
    }
}
