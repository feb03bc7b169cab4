//! CPU twin of `shaders/rays.wgsl`: rays from raw readings (lidar ranges,
//! depth images) at a fixed-point pose, in integers only.
//!
//! # The numbers
//! A reading becomes a length `p` before its factor (`RANGE_SHIFT` units,
//! 2^-16 cell): a lidar's range as uploaded, a depth's `(d * depth_mul) >>
//! depth_shift`. Its ray's length is `r = p * factor >> NORM_SHIFT` (factor
//! = the pixel ray's length per unit depth, 1 for a lidar). The end point is
//! `origin + r * (R u)` with `u` the reading's unit direction and `R` the
//! pose's rotation, both `DIR_SHIFT` (30) fractional bits; the offset is
//! taken from the unrounded origin (2^-16 cell) and rounded once, so an end
//! point is within one unit (1/256 cell) of `ray::prepare`'s.
//!
//! # Why nothing overflows
//! * `d * depth_mul < 2^16 * 2^31 = 2^47`; `p * factor < 2^32 * 2^32 =
//!   2^64` (unsigned); both results saturate to `u32::MAX` when they do not
//!   fit 32 bits, which is far past any max_range (< 2^29 units).
//! * `R u`: each product of two entries `<= 2^30` is `<= 2^60`, their sum
//!   `< 2^62`; rounded back to 30 fractional bits, `|w| <= 2^30 (1 + 2^-28)`.
//! * After the cut to max_range (and the Gaussian tail, which the config
//!   keeps within `MAX_RAY_CELLS` too), `r < 2^29`, so `r * w < 2^60`, and
//!   the offset `r * w >> 38` is below 2^22 in `FRAC_BITS` units.
//!
//! The GPU has no 64-bit integers; `shaders/rays.wgsl` forms the same
//! products from 16-bit halves and gets the same bits as the `i64`/`u64`
//! arithmetic here.
//!
//! # Order
//! Dropped readings leave no gap: the rays are the kept readings' rays in
//! reading order. The GPU gets the same order from a count per workgroup,
//! a prefix over the counts and a prefix inside each workgroup.

use crate::engine::contract::{FixedRay, FLAG_HIT};
use crate::engine::contract::{
    RawScan, RayCounts, RayParams, DIR_SHIFT, NORM_SHIFT, RANGE_SHIFT, RAYS_DEPTH,
    RAYS_IGNORE_NO_RETURN, WEIGHT_ONE,
};
use crate::engine::fixed::FRAC_BITS;
use rayon::prelude::*;

/// `sat_u32` in rays.wgsl: a 64-bit value, or `u32::MAX` if it does not fit.
#[inline]
fn sat_u32(v: u64) -> u32 {
    v.min(u32::MAX as u64) as u32
}

/// `round_shr_u` in rays.wgsl: `v >> s` rounded half up, saturated (`s >= 1`).
#[inline]
fn round_shr_u(v: u64, s: u32) -> u32 {
    sat_u32((v >> s) + ((v >> (s - 1)) & 1))
}

/// `reading_length` in rays.wgsl: the length before the factor and whether
/// it is a no-return, or None for a dropped reading (a raw 0 depth, a lidar
/// reading below range_min).
#[inline]
pub fn reading_length(g: &RayParams, words: &[u32], k: u32) -> Option<(u32, bool)> {
    if g.kind == RAYS_DEPTH {
        let d = (words[(g.word_offset + k / 2) as usize] >> (16 * (k & 1))) & 0xffff;
        if d == 0 {
            return None;
        }
        if d >= g.sensor_max {
            return Some((g.sensor_far, true));
        }
        return Some((
            round_shr_u(d as u64 * g.depth_mul as u64, g.depth_shift),
            false,
        ));
    }
    let v = words[(g.word_offset + k) as usize];
    if v != 0 && v < g.sensor_min {
        return None;
    }
    if v == 0 || v >= g.sensor_max {
        return Some((g.sensor_far, true));
    }
    Some((v, false))
}

/// `classify` in rays.wgsl: the ray's length (`RANGE_SHIFT` units, cut to
/// max_range) and whether it is a hit, or None for a dropped reading. As
/// `ray::prepare`: shorter than min_range is dropped, longer than max_range
/// is cut there and becomes a miss.
#[inline]
pub fn classify(g: &RayParams, words: &[u32], dirs: &[[i32; 4]], k: u32) -> Option<(u32, bool)> {
    let (p, no_return) = reading_length(g, words, k)?;
    if no_return && g.flags & RAYS_IGNORE_NO_RETURN != 0 {
        return None;
    }
    let factor = dirs[k as usize][3] as u32 as u64;
    let r = round_shr_u(p as u64 * factor, NORM_SHIFT);
    if r < g.min_range {
        return None;
    }
    if r > g.max_range {
        return Some((g.max_range, false));
    }
    Some((r, !no_return))
}

/// `end_point` in rays.wgsl: `origin + r * w`, `w` the map-frame
/// direction, plus what rounding the origin left out (`rot[a][3]`), rounded
/// once: `|rest * 2^30| <= 2^37`, so the sum stays below 2^61.
#[inline]
fn end_point(g: &RayParams, w: [i64; 3], r: u32) -> [i32; 3] {
    let s = DIR_SHIFT + RANGE_SHIFT - FRAC_BITS;
    let half = 1i64 << (s - 1);
    [0, 1, 2].map(|a| {
        let rest = (g.rot[a][3] as i64) << DIR_SHIFT;
        g.origin[a] + ((r as i64 * w[a] + rest + half) >> s) as i32
    })
}

/// `cell_count` in rays.wgsl (`FixedRay::cell_count`).
#[inline]
fn cell_count(o: [i32; 3], e: [i32; 3]) -> u32 {
    (0..3)
        .map(|a| ((e[a] >> FRAC_BITS) - (o[a] >> FRAC_BITS)).unsigned_abs())
        .sum::<u32>()
        + 1
}

/// `make_ray` in rays.wgsl: the ray of reading `k` whose length is `r`.
#[inline]
pub fn make_ray(g: &RayParams, dirs: &[[i32; 4]], k: u32, r: u32, hit: bool) -> FixedRay {
    let u = dirs[k as usize];
    let half = 1i64 << (DIR_SHIFT - 1);
    let w = [0, 1, 2].map(|row| {
        let m = g.rot[row];
        (m[0] as i64 * u[0] as i64 + m[1] as i64 * u[1] as i64 + m[2] as i64 * u[2] as i64 + half)
            >> DIR_SHIFT
    });
    let end = end_point(g, w, r);
    let steps = cell_count(g.origin, end) - 1;
    let step_len = if steps > 0 {
        let unit = steps << (RANGE_SHIFT - FRAC_BITS);
        ((r + unit / 2) / unit).clamp(1, 512)
    } else {
        1 << FRAC_BITS
    };
    let tail = hit && g.tail != 0 && r > 0;
    FixedRay {
        origin: g.origin,
        flags: if hit { FLAG_HIT } else { 0 },
        end: if tail {
            end_point(g, w, r + g.tail)
        } else {
            end
        },
        scan: g.scan,
        hit_step: steps,
        step_len,
        weight: WEIGHT_ONE,
        fan: 0,
    }
}

/// The rays of one part, kept readings in reading order, and the cell
/// updates they make (each ray's cells, the end cell of a miss excluded).
pub fn rays(g: &RayParams, words: &[u32], dirs: &[[i32; 4]]) -> (Vec<FixedRay>, u64) {
    let mut rays = Vec::new();
    let cells = rays_into(g, words, dirs, &mut rays);
    (rays, cells)
}

/// [`rays`], appended to `out` (one copy fewer than collecting first: a
/// batch's rays are tens of megabytes).
fn rays_into(g: &RayParams, words: &[u32], dirs: &[[i32; 4]], out: &mut Vec<FixedRay>) -> u64 {
    let start = out.len();
    out.par_extend(
        (g.first..g.first + g.n_readings)
            .into_par_iter()
            .with_min_len(1024)
            .filter_map(|k| {
                classify(g, words, dirs, k).map(|(r, hit)| make_ray(g, dirs, k, r, hit))
            }),
    );
    out[start..]
        .iter()
        .map(|r| r.cell_count() - (!r.is_hit()) as u64)
        .sum()
}

/// The rays of a batch's raw scans, appended to `out` in scan order.
pub fn generate(raw: &[RawScan], out: &mut Vec<FixedRay>) -> RayCounts {
    let mut counts = RayCounts::default();
    for s in raw {
        let g = RayParams {
            word_offset: 0,
            ..s.params
        };
        let before = out.len();
        counts.cell_updates += rays_into(&g, &s.words, &s.sensor.dirs, out);
        counts.rays += (out.len() - before) as u64;
        counts.readings += g.n_readings as u64;
    }
    counts
}
