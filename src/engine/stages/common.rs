//! CPU twin of `shaders/common.wgsl`: the cell walk and the brick table
//! lookup every stage shares.
//!
//! # The walk
//! [`Walk`] is an Amanatides-Woo DDA on fixed-point endpoints that moves one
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
//! There the same bound reads `|e_ab| <= unit * max(ad)` with `unit` up to
//! 2^13, so the error terms need i64 for the longest rays. The CPU twin uses
//! i64; the GPU's `bricks` stage walks bricks in i32 where
//! `unit * max(ad) < 2^30` (`walks_bricks` in bricks.wgsl: every ray of
//! fewer than 2^19 fixed units, 2048 cells, on 8-cell bricks), and walks
//! cells, acting on each change of brick, for longer rays.

use crate::engine::contract::FixedRay;
use crate::engine::contract::{brick_hash, EMPTY, ENTRY_WORDS};
use crate::engine::fixed::FRAC_BITS;
use std::sync::atomic::{AtomicU32, Ordering};

/// The walk's state (`struct Walk` in common.wgsl).
pub struct Walk {
    pub c: [i64; 3],
    step: [i64; 3],
    ad: [i64; 3],
    unit: [i64; 3],
    /// Face crossings left on each axis.
    n: [i64; 3],
    exy: i64,
    exz: i64,
    eyz: i64,
}

impl Walk {
    /// `walk_start`: the walk of segment `o -> e` (fixed point); `shift[a]`
    /// is log2 of a cell's edge in fixed units on axis a.
    #[inline]
    pub fn start(o: [i32; 3], e: [i32; 3], shift: [u32; 3]) -> Walk {
        let mut w = Walk {
            c: [0; 3],
            step: [0; 3],
            ad: [0; 3],
            unit: [0; 3],
            n: [0; 3],
            exy: 0,
            exz: 0,
            eyz: 0,
        };
        let mut db = [0i64; 3];
        for a in 0..3 {
            let (oa, ea) = (o[a] as i64, e[a] as i64);
            w.c[a] = oa >> shift[a];
            w.unit[a] = 1 << shift[a];
            let d = ea - oa;
            w.step[a] = d.signum();
            w.ad[a] = d.abs();
            w.n[a] = ((ea >> shift[a]) - w.c[a]).abs();
            // Distance (fixed units) from the origin to the first face.
            db[a] = match d.signum() {
                1 => ((w.c[a] + 1) << shift[a]) - oa,
                -1 => oa - (w.c[a] << shift[a]),
                _ => 0,
            };
        }
        w.exy = db[0] * w.ad[1] - db[1] * w.ad[0];
        w.exz = db[0] * w.ad[2] - db[2] * w.ad[0];
        w.eyz = db[1] * w.ad[2] - db[2] * w.ad[1];
        w
    }

    /// `walk_done`: the current cell is the end point's cell.
    #[inline]
    pub fn done(&self) -> bool {
        self.n == [0, 0, 0]
    }

    #[inline]
    pub fn cell(&self) -> [i32; 3] {
        [self.c[0] as i32, self.c[1] as i32, self.c[2] as i32]
    }

    /// `walk_step`: crosses the next face (corner ties: x, then y, then z).
    #[inline]
    pub fn step(&mut self) {
        self.step_axis();
    }

    /// `walk_step`, returning the axis it stepped along (the CPU mapper in
    /// `engine::cpu` follows the brick and the index in it from that).
    #[inline]
    pub fn step_axis(&mut self) -> usize {
        let n = self.n;
        if n[0] > 0 && (n[1] == 0 || self.exy <= 0) && (n[2] == 0 || self.exz <= 0) {
            self.c[0] += self.step[0];
            self.n[0] -= 1;
            self.exy += self.unit[0] * self.ad[1];
            self.exz += self.unit[0] * self.ad[2];
            0
        } else if n[1] > 0 && (n[2] == 0 || self.eyz <= 0) {
            self.c[1] += self.step[1];
            self.n[1] -= 1;
            self.exy -= self.unit[1] * self.ad[0];
            self.eyz += self.unit[1] * self.ad[2];
            1
        } else {
            self.c[2] += self.step[2];
            self.n[2] -= 1;
            self.exz -= self.unit[2] * self.ad[0];
            self.eyz -= self.unit[2] * self.ad[1];
            2
        }
    }

    /// Face crossings left: the walk ends after this many steps.
    #[inline]
    pub fn steps_left(&self) -> u64 {
        (self.n[0] + self.n[1] + self.n[2]) as u64
    }

    /// The direction of each axis's steps (-1, 0 or 1).
    #[inline]
    pub fn direction(&self) -> [i32; 3] {
        self.step.map(|s| s as i32)
    }

    /// What decides the steps, for a walker that takes the same steps its
    /// own way (the CPU engine's walks): crossings left per axis, the
    /// error terms (xy, xz, yz) and what a step along x, y, z adds to them,
    /// `[unit_x * ad_y, unit_x * ad_z, unit_y * ad_x, unit_y * ad_z,
    /// unit_z * ad_x, unit_z * ad_y]`.
    #[inline]
    pub fn parts(&self) -> ([i64; 3], [i64; 3], [i64; 6]) {
        (
            self.n,
            [self.exy, self.exz, self.eyz],
            error_steps(self.unit, self.ad),
        )
    }
}

/// What one step of `unit` along x, y, z adds to the error terms of a walk
/// whose extents are `ad`: `[u_x * ad_y, u_x * ad_z, u_y * ad_x, u_y * ad_z,
/// u_z * ad_x, u_z * ad_y]` (a cell step, or a brick step of the same walk).
#[inline]
pub fn error_steps(u: [i64; 3], ad: [i64; 3]) -> [i64; 6] {
    [
        u[0] * ad[1],
        u[0] * ad[2],
        u[1] * ad[0],
        u[1] * ad[2],
        u[2] * ad[0],
        u[2] * ad[1],
    ]
}

/// Visits every cell of the segment `o -> e` (fixed point), in order:
/// `visit(cell, is_last)`; the last cell is the end point's cell.
#[inline]
pub fn walk(o: [i32; 3], e: [i32; 3], shift: [u32; 3], mut visit: impl FnMut([i32; 3], bool)) {
    let mut w = Walk::start(o, e, shift);
    loop {
        let last = w.done();
        visit(w.cell(), last);
        if last {
            return;
        }
        w.step();
    }
}

/// The cells of one ray, in order (for tests and tools).
pub fn ray_cells(ray: &FixedRay) -> Vec<[i32; 3]> {
    let mut cells = Vec::new();
    walk(ray.origin, ray.end, [FRAC_BITS; 3], |c, _| cells.push(c));
    cells
}

/// `lookup` in traverse.wgsl: the slot of a brick (its key words), or EMPTY.
/// Linear probing; an empty first word ends a probe sequence.
#[inline]
pub fn lookup(table: &[AtomicU32], mask: u32, w: [u32; 3]) -> u32 {
    let word = |i: usize| table[i].load(Ordering::Relaxed);
    let mut h = brick_hash(w) & mask;
    for _ in 0..=mask {
        let e = h as usize * ENTRY_WORDS;
        let k0 = word(e);
        if k0 == EMPTY {
            return EMPTY;
        }
        if k0 == w[0] && word(e + 1) == w[1] && word(e + 2) == w[2] {
            return word(e + 3);
        }
        h = (h + 1) & mask;
    }
    EMPTY
}

/// Packed per-scan marks (`mark_bits` 4, 8 or 16): the word of group cell
/// `c`, 16 / `mark_bits` cells to a word.
#[inline]
pub fn packed_word(mark_bits: u32, c: u32) -> u32 {
    c >> (4 - mark_bits.trailing_zeros())
}

/// The shift of group cell `c`'s hit bits in its packed word (its free bits
/// follow, `mark_bits` on).
#[inline]
pub fn packed_shift(mark_bits: u32, c: u32) -> u32 {
    let lane = c & ((1 << (4 - mark_bits.trailing_zeros())) - 1);
    lane << (mark_bits.trailing_zeros() + 1)
}
