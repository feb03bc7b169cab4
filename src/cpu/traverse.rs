//! CPU twin of `shaders/traverse.wgsl`.
//!
//! # The walk
//! [`walk`] is an Amanatides-Woo DDA on fixed-point endpoints that moves one
//! face at a time (a supercover that breaks corner ties x, then y, then z).
//! Instead of comparing crossing times `t_a = db_a / ad_a` it compares
//! `db_a * ad_b` with `db_b * ad_a` and keeps the three differences
//! incrementally, so it only adds, subtracts and compares integers and gives
//! the same cells on every machine.
//!
//! # Why the GPU's i32 never overflows
//! Endpoints are at most `MAX_COORD_CELLS * 256 = 2^30` in magnitude and a ray
//! spans at most `MAX_RAY_CELLS` (8000) cells, so `|d_a| < 2^21`. While two
//! axes both still have crossings left, both next crossing times lie within
//! one cell step (`unit / ad`) after the last crossing, so
//! `|e_ab| = ad_a * ad_b * |t_a - t_b| <= unit * max(ad_a, ad_b) < 2^29`, and
//! after one increment `< 2^30`. Once an axis has no crossings left its error
//! terms are no longer read (the GPU's may wrap harmlessly; the CPU uses i64).
//!
//! The same walk with `shift = FRAC_BITS + brick log2` visits exactly the
//! bricks of the cells the cell-level walk visits: both cross the same planes
//! at the same times in the same tie order (tested in tests/traversal.rs).

use crate::fixed::FRAC_BITS;
use crate::ray::FixedRay;
use crate::stage::{
    BrickEntry, Params, EMPTY, MODEL_GAUSSIAN, POLICY_PER_RAY, POLICY_PER_SCAN, TABLE_SHIFT,
    WEIGHT_ONE,
};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering};

/// Visits every cell of the segment `o -> e` (fixed-point), in order.
/// `shift[a]` is log2 of a cell's edge in fixed units on axis a.
/// `visit(cell, is_last)`; the last cell is the end point's cell.
#[inline]
pub fn walk(o: [i32; 3], e: [i32; 3], shift: [u32; 3], mut visit: impl FnMut([i32; 3], bool)) {
    let mut c = [0i64; 3];
    let mut n = [0i64; 3];
    let mut step = [0i64; 3];
    let mut ad = [0i64; 3];
    let mut db = [0i64; 3];
    let mut unit = [0i64; 3];
    for a in 0..3 {
        let (oa, ea) = (o[a] as i64, e[a] as i64);
        c[a] = oa >> shift[a];
        unit[a] = 1 << shift[a];
        let d = ea - oa;
        step[a] = d.signum();
        ad[a] = d.abs();
        n[a] = ((ea >> shift[a]) - c[a]).abs();
        db[a] = match d.signum() {
            1 => ((c[a] + 1) << shift[a]) - oa,
            -1 => oa - (c[a] << shift[a]),
            _ => 0,
        };
    }
    let mut exy = db[0] * ad[1] - db[1] * ad[0];
    let mut exz = db[0] * ad[2] - db[2] * ad[0];
    let mut eyz = db[1] * ad[2] - db[2] * ad[1];
    loop {
        let last = n == [0, 0, 0];
        visit([c[0] as i32, c[1] as i32, c[2] as i32], last);
        if last {
            return;
        }
        if n[0] > 0 && (n[1] == 0 || exy <= 0) && (n[2] == 0 || exz <= 0) {
            c[0] += step[0];
            n[0] -= 1;
            exy += unit[0] * ad[1];
            exz += unit[0] * ad[2];
        } else if n[1] > 0 && (n[2] == 0 || eyz <= 0) {
            c[1] += step[1];
            n[1] -= 1;
            exy -= unit[1] * ad[0];
            eyz += unit[1] * ad[2];
        } else {
            c[2] += step[2];
            n[2] -= 1;
            exz -= unit[2] * ad[0];
            eyz -= unit[2] * ad[1];
        }
    }
}

/// The cells of one ray, in order (for tests and tools).
pub fn ray_cells(ray: &FixedRay) -> Vec<[i32; 3]> {
    let mut cells = Vec::new();
    walk(ray.origin, ray.end, [FRAC_BITS; 3], |c, _| cells.push(c));
    cells
}

/// CPU twin of the `lookup` function in traverse.wgsl: linear probing,
/// at most `mask + 1` probes.
#[inline]
pub fn lookup(table: &[BrickEntry], mask: u32, key: [i32; 3]) -> u32 {
    let mut h = crate::key::brick_hash(key) & mask;
    for _ in 0..=mask {
        let e = &table[h as usize];
        if e.index == EMPTY {
            return EMPTY;
        }
        if e.key == key {
            return e.index;
        }
        h = (h + 1) & mask;
    }
    EMPTY
}

/// What a cell at step k of a ray is.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Hit,
    Free,
    /// Past the measured cell of a Gaussian hit ray.
    Tail,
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
                base = params.l_miss + (((params.l_hit - params.l_miss) * g) >> 10);
            }
            Kind::Tail => {
                let g = gauss_at(params, gauss, k - ray.hit_step, ray.step_len);
                base = (params.l_hit * g) >> 10;
            }
            Kind::Hit => {}
        }
    }
    let density = if ray.fan != 0 {
        (WEIGHT_ONE as i32).min(((((k * ray.step_len) >> 8) * ray.fan) >> 6) as i32)
    } else {
        WEIGHT_ONE as i32
    };
    (((base * ray.weight as i32) >> 10) * density) >> 10
}

/// The stage: marks every cell of every ray. `status[0]` counts cells whose
/// brick was missing from the table (an internal error; must stay 0).
pub fn traverse(
    params: &Params,
    rays: &[FixedRay],
    table: &[BrickEntry],
    marks: &[AtomicU32],
    status: &[AtomicU32],
    gauss: &[i32],
) {
    let rays = &rays[..params.n_rays as usize];
    rays.par_iter()
        .with_min_len(64)
        .for_each(|ray| traverse_ray(params, ray, table, marks, status, gauss));
}

fn traverse_ray(
    params: &Params,
    ray: &FixedRay,
    table: &[BrickEntry],
    marks: &[AtomicU32],
    status: &[AtomicU32],
    gauss: &[i32],
) {
    let shape = params.shape();
    let cells_log2 = params.cells_log2();
    let bit = 1u32 << ray.scan;
    let is_hit = ray.is_hit();
    let mut brick = [0i32; 3];
    let mut brick_index = EMPTY;
    let mut k = 0u32;
    walk(ray.origin, ray.end, [params.frac_bits; 3], |c, last| {
        let step = k;
        k += 1;
        let kind = if is_hit && step == ray.hit_step {
            Kind::Hit
        } else if is_hit && step > ray.hit_step {
            Kind::Tail
        } else {
            Kind::Free
        };
        // A miss ray does not update its end cell.
        if last && !is_hit {
            return;
        }
        let mut inc = 0;
        if params.policy == POLICY_PER_RAY {
            inc = increment(params, gauss, ray, step, kind);
            // A zero increment carries no evidence: the cell stays as it is.
            if inc == 0 {
                return;
            }
        }
        let b = shape.brick_of(c);
        if brick_index == EMPTY || b != brick {
            brick = b;
            brick_index = lookup(table, params.table_mask, b);
        }
        if brick_index == EMPTY {
            status[0].fetch_add(1, Ordering::Relaxed);
            return;
        }
        let cell = shape.index_in_brick(c) as u32;
        let w = (params.mark_words * ((brick_index << cells_log2) | cell)) as usize;
        let hit_word = if kind == Kind::Hit { 0 } else { 1 };
        if params.policy == POLICY_PER_SCAN {
            let m = &marks[w + hit_word];
            // Rays of one scan share the cells near the sensor: a plain load
            // skips most read-modify-writes. Same result, fewer atomics.
            if m.load(Ordering::Relaxed) & bit == 0 {
                m.fetch_or(bit, Ordering::Relaxed);
            }
        } else {
            if kind != Kind::Tail {
                marks[w + hit_word].fetch_add(1, Ordering::Relaxed);
            }
            marks[w + 2].fetch_add(inc as u32, Ordering::Relaxed);
        }
    });
}
