//! The per-scan walk over a dense box of bits, many rays at once: one ray
//! per lane of a vector, every lane's step computed together, then their
//! cells set.
//!
//! A lane takes the steps of [`Walk`] (the stages' face-by-face rule) with
//! no branches: each step picks its axis from the signs of the error terms
//! and moves the cell's bit index by what a step along that axis adds, or,
//! out of the brick, by the next brick's offset in the box. Picks, error
//! terms and index are selects and adds over all lanes, so no step waits
//! on a guessed branch; the branchy one-ray walk (`Bits::walk`) loses a
//! third of its steps to branches that follow the ray's slope. A lane whose
//! ray ends takes its task's next ray.
//!
//! A lane counts no crossings: it runs exactly its ray's steps, and an axis
//! whose crossings are used up crosses next only after t = 1, after every
//! crossing left. The one exception is an axis moving down whose end point
//! lies on a cell face: its next face is the end point itself (t = 1), and
//! it would win the tie with a later axis (in the order x, y, z) whose last
//! crossing is there too, which happens when that axis moves up to an end
//! on a face. Such rays, and rays of one cell, are walked one at a time with
//! counts ([`Bits::walk_exact`]). (A floor hit, z moving down onto a face, is
//! not one of them: no axis comes after z.)
//!
//! Lanes are `i32`. An error term `e_ab` is `ad_a * ad_b * (t_a - t_b)`
//! over the two axes' next crossing times, and those are never more than
//! one cell step (`unit / ad` of one axis) apart: both come after the last
//! crossing taken, and each within its own step of it, or, for an axis
//! whose crossings are used up, at or past t = 1 and still within its step
//! of its last crossing, while the other's next is at most t = 1. So
//! `|e_ab| <= unit * max(ad_a, ad_b) < 2^29` (`stages::common`), also for the
//! terms of a used-up axis, which the lanes keep reading. An axis the ray
//! does not move along has a constant term.

use super::bits::Bits;
#[cfg(test)]
use super::starts::STATIC;
use super::starts::{DenseBox, Feed, LaneStart};
use crate::engine::contract::FixedRay;
#[cfg(test)]
use crate::engine::fixed::FRAC_BITS;
#[cfg(test)]
use crate::engine::stages::common::Walk;
use crate::error::{Error, Result};

/// Steps the lanes take before their cells are set.
const CHUNK: usize = 32;
/// `Lanes::ray` of a lane with no ray.
const IDLE: u32 = u32::MAX;

/// A walk of rays `which` of a scan's rays into dense [`Bits`], for one
/// brick shape and lane width.
pub type LaneWalk = fn(&mut Bits, &[FixedRay], &[u32]);

/// The lane walk for bricks of `log2` cells, with the widest lanes this CPU
/// has.
pub fn lane_walk_for(log2: [u32; 3]) -> Result<LaneWalk> {
    match log2 {
        [3, 3, 3] => Ok(widest::<3, 3, 3>()),
        [5, 5, 0] => Ok(widest::<5, 5, 0>()),
        l => Err(Error::Internal(format!(
            "the CPU engine has no lane walk for bricks of 2^{l:?} cells"
        ))),
    }
}

fn widest<const LX: u32, const LY: u32, const LZ: u32>() -> LaneWalk {
    #[cfg(target_arch = "x86_64")]
    {
        if super::has_avx512() {
            return |bits, rays, which| {
                // SAFETY: the CPU has the features (checked above).
                unsafe { x86::walk_avx512::<LX, LY, LZ>(bits, rays, which) }
            };
        }
        if super::has_avx2() {
            return |bits, rays, which| {
                // SAFETY: the CPU has the features (checked above).
                unsafe { x86::walk_avx2::<LX, LY, LZ>(bits, rays, which) }
            };
        }
    }
    |bits, rays, which| walk_lanes::<LX, LY, LZ, 4, false>(bits, rays, which)
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,bmi2")]
    pub unsafe fn walk_avx512<const LX: u32, const LY: u32, const LZ: u32>(
        bits: &mut Bits,
        rays: &[FixedRay],
        which: &[u32],
    ) {
        walk_lanes::<LX, LY, LZ, 16, true>(bits, rays, which)
    }

    #[target_feature(enable = "avx2,bmi2")]
    pub unsafe fn walk_avx2<const LX: u32, const LY: u32, const LZ: u32>(
        bits: &mut Bits,
        rays: &[FixedRay],
        which: &[u32],
    ) {
        walk_lanes::<LX, LY, LZ, 8, false>(bits, rays, which)
    }
}

/// Per axis, for one octant of directions: what a step adds to the bit
/// index inside a brick and out of one, and the local coordinate's bits
/// from which a step leaves the brick.
#[derive(Clone, Copy)]
struct Octant {
    inner: [i32; 3],
    cross: [i32; 3],
    edge: [i32; 3],
}

/// The [`Octant`] of each octant (x, y, z up: bits 0-2; an axis the ray
/// does not move along counts as up, and is never stepped), over one dense
/// box: the same for every ray of a task. None where a step out of a brick
/// would not fit a lane.
pub struct Octants([Option<Octant>; 8]);

impl Octants {
    pub fn of(bits: &Bits, log2: [u32; 3]) -> Octants {
        let stride = bits.dense_stride();
        let mask = masks(log2);
        let shifts = [0, log2[0], log2[0] + log2[1]];
        let cpb = 1i64 << (shifts[2] + log2[2]);
        Octants(std::array::from_fn(|o| {
            let mut s = Octant {
                inner: [0; 3],
                cross: [0; 3],
                edge: [0; 3],
            };
            for a in 0..3 {
                let d = if (o >> a) & 1 == 1 { 1 } else { -1 };
                s.inner[a] = d << shifts[a];
                s.cross[a] =
                    i32::try_from(d as i64 * (stride[a] as i64 * cpb - mask[a] as i64)).ok()?;
                s.edge[a] = if d > 0 { mask[a] } else { 0 };
            }
            Some(s)
        }))
    }

    /// Bit `o` set where octant `o` has a lane walk.
    pub fn walkable(&self) -> u32 {
        (0..8).fold(0, |m, o| m | (self.0[o].is_some() as u32) << o)
    }
}

/// The walks in flight, one per lane, field by field (axes x, y, z).
struct Lanes<const L: usize> {
    /// Error terms xy, xz, yz (`Walk`'s).
    e: [[i32; L]; 3],
    /// What a step along x adds to e_xy and e_xz, along y takes from e_xy
    /// and adds to e_yz, along z takes from e_xz and e_yz.
    inc: [[i32; L]; 6],
    /// The bit of the lane's cell in the box.
    idx: [i32; L],
    /// Per axis: what a step adds to the bit index inside a brick, and
    /// what it adds out of one.
    inner: [[i32; L]; 3],
    cross: [[i32; L]; 3],
    /// Per axis: the local coordinate's bits from which a step leaves the
    /// brick.
    edge: [[i32; L]; 3],
    /// The word of the lane's last cells, and their bits in it, not yet
    /// set (see `steps`).
    word: [u32; L],
    pending: [u64; L],
    /// Steps left; u32::MAX for a lane with no ray.
    left: [u32; L],
    ray: [u32; L],
}

impl<const L: usize> Lanes<L> {
    fn new() -> Self {
        Lanes {
            e: [[0; L]; 3],
            inc: [[0; L]; 6],
            idx: [0; L],
            inner: [[0; L]; 3],
            cross: [[0; L]; 3],
            edge: [[0; L]; 3],
            word: [0; L],
            pending: [0; L],
            left: [0; L],
            ray: [IDLE; L],
        }
    }

    fn set(&mut self, l: usize, s: &LaneStart, o: &Octant, ray: u32) {
        for a in 0..3 {
            self.e[a][l] = s.e[a];
            self.inner[a][l] = o.inner[a];
            self.cross[a][l] = o.cross[a];
            self.edge[a][l] = o.edge[a];
        }
        for (inc, &v) in self.inc.iter_mut().zip(&s.inc) {
            inc[l] = v;
        }
        self.idx[l] = s.idx;
        self.left[l] = s.steps;
        self.ray[l] = ray;
    }

    /// A lane with no ray: its cell is the trash bit and stays there.
    /// (Its pending bits are set before.)
    fn park(&mut self, l: usize, trash: i32) {
        self.word[l] = trash as u32 >> 6;
        self.pending[l] = 0;
        for a in 0..3 {
            self.inner[a][l] = 0;
            self.cross[a][l] = 0;
        }
        self.idx[l] = trash;
        self.left[l] = u32::MAX;
        self.ray[l] = IDLE;
    }
}

/// Walks rays `which` of `rays` into the dense bits, L at a time; `PACK`:
/// with [`Bits::set_free_packed`] (AVX-512, and L a multiple of 16).
#[inline(always)]
fn walk_lanes<const LX: u32, const LY: u32, const LZ: u32, const L: usize, const PACK: bool>(
    bits: &mut Bits,
    rays: &[FixedRay],
    which: &[u32],
) {
    let mask = masks([LX, LY, LZ]);
    let trash = bits.trash_bit();
    let octants = Octants::of(bits, [LX, LY, LZ]);
    let mut lanes = Lanes::<L>::new();
    let mut words = [[0u32; L]; CHUNK];
    let mut bits_of = [[0u64; L]; CHUNK];
    // Room for the packed cells of a chunk (`Bits::set_free_packed`).
    let mut packed = ([[0u32; L]; CHUNK + 1], [[0u64; L]; CHUNK + 1]);
    let dense = DenseBox::of(bits, octants.walkable());
    let mut next = Feed::new(which);
    loop {
        // Lanes whose rays ended: the end cell, then the next ray.
        // One vector compare, then only the ended lanes (a test and branch
        // per lane cost as much as a step of every lane).
        let mut ended = (0..L).fold(0u64, |e, l| e | ((lanes.left[l] == 0) as u64) << l);
        while ended != 0 {
            let l = ended.trailing_zeros() as usize;
            ended &= ended - 1;
            if lanes.ray[l] != IDLE {
                bits.or_free(lanes.word[l], lanes.pending[l]);
                bits.end_ray(&rays[lanes.ray[l] as usize], lanes.idx[l] as usize);
            }
            lanes.park(l, trash);
            while let Some((i, k)) = next.next(&dense, rays) {
                match next.starts.get(k) {
                    Some(s) => {
                        let o = octants.0[s.octant].as_ref().expect("the starts check it");
                        lanes.set(l, &s, o, i);
                        break;
                    }
                    None => bits.walk_exact(&rays[i as usize]),
                }
            }
        }
        let m = lanes.left.iter().copied().min().unwrap_or(u32::MAX);
        if m == u32::MAX {
            return;
        }
        let m = (m as usize).min(CHUNK);
        steps::<L, PACK>(&mut lanes, &mut words[..m], &mut bits_of[..m], mask);
        let room = (packed.0.as_flattened_mut(), packed.1.as_flattened_mut());
        bits.set_free_lanes::<L, PACK>(&words[..m], &bits_of[..m], room);
        for l in 0..L {
            let busy = (lanes.ray[l] != IDLE) as u32;
            lanes.left[l] -= m as u32 & busy.wrapping_neg();
        }
    }
}

/// Per axis, the bits of a cell's local coordinate in its index.
fn masks(log2: [u32; 3]) -> [i32; 3] {
    let shifts = [0, log2[0], log2[0] + log2[1]];
    [0, 1, 2].map(|a| ((1i32 << log2[a]) - 1) << shifts[a])
}

/// `words.len()` steps of every lane. A lane's cells before its steps
/// gather in its pending bits while they share a word; `words[s]` and
/// `bits[s]` get, at step `s`, the word and pending bits it leaves (bits 0
/// where it stays in its word). Without `PACK` (zero bits would cost an
/// `or` each) a lane leaves each cell's bit at once.
#[inline(always)]
fn steps<const L: usize, const PACK: bool>(
    lanes: &mut Lanes<L>,
    words: &mut [[u32; L]],
    bits: &mut [[u64; L]],
    mask: [i32; 3],
) {
    // Locals, so that they stay in vector registers through the loop.
    let [mut exy, mut exz, mut eyz] = lanes.e;
    let mut idx = lanes.idx;
    let (mut word, mut pending) = (lanes.word, lanes.pending);
    let [xy_x, xz_x, xy_y, yz_y, xz_z, yz_z] = lanes.inc;
    let (inner, cross, edge) = (lanes.inner, lanes.cross, lanes.edge);
    for (w, b) in words.iter_mut().zip(bits.iter_mut()) {
        for l in 0..L {
            let (now, bit) = (idx[l] as u32 >> 6, 1 << (idx[l] & 63));
            if PACK {
                let leaves = -((now != word[l]) as i64) as u64;
                w[l] = word[l];
                b[l] = pending[l] & leaves;
                pending[l] = (pending[l] & !leaves) | bit;
                word[l] = now;
            } else {
                (w[l], b[l]) = (now, bit);
            }
        }
        for l in 0..L {
            let x = (exy[l] <= 0) & (exz[l] <= 0);
            let y = !x & (eyz[l] <= 0);
            let z = !x & !y;
            let [mx, my, mz] = [x, y, z].map(|b| -(b as i32));
            exy[l] += (mx & xy_x[l]) - (my & xy_y[l]);
            exz[l] += (mx & xz_x[l]) - (mz & xz_z[l]);
            eyz[l] += (my & yz_y[l]) - (mz & yz_z[l]);
            let i = idx[l];
            // Selects by value (a select of the array element would be a
            // gather).
            let d = |a: usize, m: i32| {
                let out = -((i & mask[a] == edge[a][l]) as i32);
                m & ((out & cross[a][l]) | (!out & inner[a][l]))
            };
            idx[l] = i + (d(0, mx) | d(1, my) | d(2, mz));
        }
    }
    lanes.e = [exy, exz, eyz];
    lanes.idx = idx;
    (lanes.word, lanes.pending) = (word, pending);
}

impl Bits {
    /// The lane walk of ray `r`, or None when it must be walked with
    /// counts (one cell, or a tie at t = 1 that a used-up axis would win:
    /// see the module doc).
    /// The reference the run-at-a-time starts (`starts`) are tested
    /// against.
    #[cfg(test)]
    pub fn lane_start(&self, r: &FixedRay, octants: &Octants) -> Option<LaneStart> {
        let w = Walk::start(r.origin, r.end, [FRAC_BITS; 3]);
        let steps = w.steps_left();
        let dir = w.direction();
        // A ghost crossing at t = 1 (an axis moving down to an end on a
        // face) wins a tie only against a later axis whose last crossing is
        // at t = 1 too (one moving up to an end on a face).
        let on_face = |a: usize| r.end[a] & ((1 << FRAC_BITS) - 1) == 0;
        let (mut ghost, mut last_at_end) = (0, 0);
        for (a, &d) in dir.iter().enumerate() {
            ghost |= ((d < 0 && on_face(a)) as u32) << a;
            last_at_end |= ((d > 0 && on_face(a)) as u32) << a;
        }
        let tie =
            (ghost & 1 != 0 && last_at_end & 6 != 0) || (ghost & 2 != 0 && last_at_end & 4 != 0);
        if steps == 0 || tie {
            return None;
        }
        let octant = (0..3).fold(0, |o, a| o | ((dir[a] >= 0) as usize) << a);
        octants.0[octant]?;
        let moves = dir.map(|d| d != 0);
        let (_, [exy, exz, eyz], de) = w.parts();
        let decide = |a: bool, b: bool, e: i64| match (a, b) {
            (false, _) => Some(STATIC),
            (_, false) => Some(-STATIC),
            _ => i32::try_from(e).ok(),
        };
        let e = [
            decide(moves[0], moves[1], exy)?,
            decide(moves[0], moves[2], exz)?,
            decide(moves[1], moves[2], eyz)?,
        ];
        // Each is one axis's |d| times a cell's fixed units (>= 0).
        if de.iter().any(|&v| v > i32::MAX as i64) {
            return None;
        }
        let (idx, _) = self.dense_index(w.cell())?;
        Some(LaneStart {
            e,
            inc: de.map(|v| v as i32),
            idx: i32::try_from(idx).ok()?,
            octant,
            steps: u32::try_from(steps).ok()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::key::BrickShape;
    use bytemuck::Zeroable;
    use rand::{RngExt, SeedableRng};

    /// Random rays in a box, many with end points or origins on cell faces
    /// (on one, two or three axes), axis-aligned and diagonal ones, and
    /// rays of one cell.
    fn rays(seed: u64, n: usize, three: bool) -> Vec<FixedRay> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let unit = 1 << FRAC_BITS;
        let reach = if three { 40 * unit } else { 400 * unit };
        let point = |rng: &mut rand::rngs::StdRng, snap: u32| {
            let mut p = [0i32; 3];
            for (a, v) in p.iter_mut().enumerate() {
                if a == 2 && !three {
                    *v = 5 * unit + 77;
                    continue;
                }
                *v = rng.random_range(-reach..reach);
                if (snap >> a) & 1 == 1 {
                    *v &= !(unit - 1);
                }
            }
            p
        };
        (0..n)
            .map(|i| {
                let snap = rng.random_range(0..8);
                let o = point(&mut rng, if i % 5 == 0 { snap } else { 0 });
                let snap = rng.random_range(0..8);
                let mut e = point(&mut rng, if i % 3 == 0 { snap } else { 0 });
                match i % 11 {
                    // Axis-aligned.
                    0 => e = [e[0], o[1], o[2]],
                    1 => e = [o[0], e[1], o[2]],
                    // Exact diagonals.
                    2 => {
                        let d = (e[0] - o[0]) / 2;
                        e = [o[0] + d, o[1] - d, if three { o[2] + d } else { o[2] }];
                    }
                    // Short, often one cell.
                    3 => e = o.map(|v| v + rng.random_range(-200..200)),
                    _ => {}
                }
                FixedRay {
                    origin: o,
                    end: e,
                    flags: (i % 4 != 0) as u32,
                    hit_step: 0,
                    ..FixedRay::zeroed()
                }
            })
            .map(|mut r| {
                r.hit_step = (r.cell_count() - 1) as u32;
                r
            })
            .collect()
    }

    fn bricks(bits: &Bits) -> Vec<([i32; 3], Vec<u64>, Vec<u64>)> {
        let mut v: Vec<_> = (0..bits.keys.len())
            .map(|b| {
                let (f, h) = bits.brick(b as u32);
                (bits.keys[b], f.to_vec(), h.to_vec())
            })
            .collect();
        v.sort_by_key(|b| b.0);
        v
    }

    /// Every lane width, compiled plainly and for the vector extensions
    /// this CPU has.
    fn widths<const LX: u32, const LY: u32, const LZ: u32>() -> Vec<(&'static str, LaneWalk)> {
        let mut w: Vec<(&str, LaneWalk)> = vec![
            ("4 lanes", |b, r, w| {
                walk_lanes::<LX, LY, LZ, 4, false>(b, r, w)
            }),
            ("8 lanes", |b, r, w| {
                walk_lanes::<LX, LY, LZ, 8, false>(b, r, w)
            }),
            ("16 lanes", |b, r, w| {
                walk_lanes::<LX, LY, LZ, 16, false>(b, r, w)
            }),
        ];
        #[cfg(target_arch = "x86_64")]
        {
            if super::super::has_avx2() {
                // SAFETY: the CPU has the features (checked).
                w.push(("AVX2", |b, r, w| unsafe {
                    x86::walk_avx2::<LX, LY, LZ>(b, r, w)
                }));
            }
            if super::super::has_avx512() {
                // SAFETY: the CPU has the features (checked).
                w.push(("AVX-512", |b, r, w| unsafe {
                    x86::walk_avx512::<LX, LY, LZ>(b, r, w)
                }));
            }
        }
        w
    }

    /// Rays as long as a ray may be (`MAX_RAY_CELLS`), nearly along x (up or
    /// down, `sign`) so that their box stays dense: the error terms reach
    /// their largest here, with the other axes' crossings used up long
    /// before the end.
    fn long_rays(seed: u64, three: bool, sign: i32) -> Vec<FixedRay> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let unit = 1 << FRAC_BITS;
        let cells = crate::engine::fixed::MAX_RAY_CELLS as i32 - 2;
        (0..200)
            .map(|i| {
                let o = [0, 1, 2].map(|a| {
                    if a == 2 && !three {
                        5 * unit + 77
                    } else {
                        rng.random_range(-3 * unit..3 * unit)
                    }
                });
                let mut e = [
                    o[0] + sign * (cells * unit - rng.random_range(0..unit)),
                    0,
                    o[2],
                ];
                e[1] = o[1] + rng.random_range(-6 * unit..6 * unit);
                if three {
                    e[2] = o[2] + rng.random_range(-6 * unit..6 * unit);
                }
                if i % 7 == 0 {
                    e[0] &= !(unit - 1);
                }
                let mut r = FixedRay {
                    origin: o,
                    end: e,
                    flags: (i % 3 != 0) as u32,
                    ..FixedRay::zeroed()
                };
                r.hit_step = (r.cell_count() - 1) as u32;
                r
            })
            .collect()
    }

    /// Every lane width walks the same bits as the one-ray-at-a-time walk
    /// with counts, for both brick shapes.
    #[test]
    fn lanes_set_the_bits_of_the_exact_walk() {
        for (log2, three) in [([3, 3, 3], true), ([5, 5, 0], false)] {
            check_lanes(log2, &rays(7 + three as u64, 5000, three));
            check_lanes(log2, &long_rays(3, three, 1));
            check_lanes(log2, &long_rays(4, three, -1));
        }
    }

    fn check_lanes(log2: [u32; 3], rays: &[FixedRay]) {
        let shape = BrickShape { log2 };
        let which: Vec<u32> = (0..rays.len() as u32).collect();
        let (lo, hi) = super::super::window::brick_box(&shape, rays);
        let walk = |f: &dyn Fn(&mut Bits)| {
            let mut bits = Bits::default();
            bits.reset(&shape, lo, hi);
            assert!(bits.is_dense(), "the test box is dense");
            f(&mut bits);
            bits.collect();
            bricks(&bits)
        };
        let exact = walk(&|b: &mut Bits| {
            for r in rays {
                b.walk_exact(r)
            }
        });
        assert!(exact.len() > 100, "too few bricks to mean anything");
        let widths = match log2 {
            [3, 3, 3] => widths::<3, 3, 3>(),
            _ => widths::<5, 5, 0>(),
        };
        for (what, w) in widths {
            let lanes = walk(&|b: &mut Bits| w(b, rays, &which));
            assert!(lanes == exact, "{log2:?}, {what}: the bits differ");
        }
        // Most rays take the lanes (the rest: faces, one cell).
        let mut b = Bits::default();
        b.reset(&shape, lo, hi);
        let octants = Octants::of(&b, log2);
        let laned = rays
            .iter()
            .filter(|r| b.lane_start(r, &octants).is_some())
            .count();
        assert!(
            laned * 2 > rays.len(),
            "{laned} of {} rays in lanes",
            rays.len()
        );
    }
}
