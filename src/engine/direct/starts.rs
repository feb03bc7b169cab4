//! The lanes' ray starts (`Bits::lane_start`) for a run of rays at once,
//! field by field: each step of starting a walk is one loop over the run,
//! with no branch, so that the compiler turns it into vector instructions.
//! One ray at a time, starting a lane cost a fifth of walking it at coarse
//! resolutions (a few tens of cells a ray).
//!
//! The arithmetic is `Walk::start`'s and `lane_start`'s, in i32 where it
//! cannot overflow (see `fill`); a ray that `lane_start` turns down, or one
//! whose numbers do not fit, gets `ok` false and is walked with counts
//! (tested against `lane_start`, ray by ray).

use super::bits::Bits;
use crate::engine::contract::FixedRay;
use crate::engine::fixed::FRAC_BITS;

/// The error term against an axis the ray does not move along: that axis
/// always loses (the term never changes, the other axis's steps add 0).
pub const STATIC: i32 = 1 << 30;

/// A lane's walk as it starts (see `lanes`): what depends on the ray.
/// What depends only on its octant of directions is in `lanes::Octants`.
pub struct LaneStart {
    pub e: [i32; 3],
    pub inc: [i32; 6],
    pub idx: i32,
    pub octant: usize,
    pub steps: u32,
}

/// Rays started at once.
pub const RUN: usize = 64;

/// The starts of up to [`RUN`] rays (see [`LaneStart`]); `ok[k]` false for
/// a ray walked with counts.
pub struct Starts {
    pub e: [[i32; RUN]; 3],
    pub inc: [[i32; RUN]; 6],
    pub idx: [i32; RUN],
    pub octant: [u32; RUN],
    pub steps: [u32; RUN],
    pub ok: [bool; RUN],
}

/// What the starts need of a task's dense box: its first brick, its size
/// in bricks, the brick shape, and the octants a lane can walk.
pub struct DenseBox {
    pub min: [i32; 3],
    pub dims: [u32; 3],
    pub log2: [u32; 3],
    /// Bit `o`: octant `o` has a lane walk.
    pub octants: u32,
}

impl DenseBox {
    /// The box of `bits`, whose lanes walk the octants of `walkable`.
    pub fn of(bits: &Bits, walkable: u32) -> DenseBox {
        let (min, dims) = bits.dense_box();
        DenseBox {
            min,
            dims,
            log2: bits.log2(),
            octants: walkable,
        }
    }
}

impl Default for Starts {
    fn default() -> Self {
        Starts {
            e: [[0; RUN]; 3],
            inc: [[0; RUN]; 6],
            idx: [0; RUN],
            octant: [0; RUN],
            steps: [0; RUN],
            ok: [false; RUN],
        }
    }
}

impl Starts {
    /// Starts rays `which` (at most [`RUN`]) of `rays`: entry `k` for ray
    /// `which[k]`.
    #[inline(always)]
    pub fn fill(&mut self, b: &DenseBox, rays: &[FixedRay], which: &[u32]) {
        assert!(which.len() <= RUN);
        let mut o = [[0i32; RUN]; 3];
        let mut e = [[0i32; RUN]; 3];
        for (k, &i) in which.iter().enumerate() {
            let r = &rays[i as usize];
            for a in 0..3 {
                (o[a][k], e[a][k]) = (r.origin[a], r.end[a]);
            }
        }
        let unit = 1i32 << FRAC_BITS;
        let lg = b.log2;
        let shifts = [0, lg[0], lg[0] + lg[1]];
        let strides = [1, b.dims[0], b.dims[0].wrapping_mul(b.dims[1])];
        let mut ok = [true; RUN];
        let mut ad = [[0i32; RUN]; 3];
        let mut db = [[0i32; RUN]; 3];
        let mut steps = [0i32; RUN];
        let mut octant = [0u32; RUN];
        let (mut ghost, mut last_at_end) = ([0u32; RUN], [0u32; RUN]);
        let mut pos = [0u32; RUN];
        let mut local = [0u32; RUN];
        for a in 0..3 {
            for k in 0..RUN {
                let (oa, ea) = (o[a][k], e[a][k]);
                // Within 2^30 (as prepared rays are), `d` and every
                // product below fit i32: `ad < 2^23` is checked (an `inc`
                // must fit) and `db <= unit`, so `db * ad < 2^31`.
                let near = |v: i32| (v as u32).wrapping_add(1 << 30) < 1 << 31;
                ok[k] &= near(oa) & near(ea);
                let c = oa >> FRAC_BITS;
                let d = ea.wrapping_sub(oa);
                ad[a][k] = d.wrapping_abs();
                ok[k] &= ad[a][k] < 1 << 23;
                steps[k] = steps[k].wrapping_add(((ea >> FRAC_BITS) - c).abs());
                let (up, down) = (d > 0, d < 0);
                db[a][k] = if up {
                    ((c + 1) << FRAC_BITS).wrapping_sub(oa)
                } else if down {
                    oa.wrapping_sub(c << FRAC_BITS)
                } else {
                    0
                };
                octant[k] |= ((d >= 0) as u32) << a;
                let on_face = ea & (unit - 1) == 0;
                ghost[k] |= ((down & on_face) as u32) << a;
                last_at_end[k] |= ((up & on_face) as u32) << a;
                // The cell's brick in the box, and its bits in the brick.
                let r = (c >> lg[a]).wrapping_sub(b.min[a]) as u32;
                ok[k] &= r < b.dims[a];
                pos[k] = pos[k].wrapping_add(r.wrapping_mul(strides[a]));
                local[k] |= ((c as u32) & ((1 << lg[a]) - 1)) << shifts[a];
            }
        }
        let cell_bits = lg[0] + lg[1] + lg[2];
        for k in 0..RUN {
            let (g, l) = (ghost[k], last_at_end[k]);
            let tie = (g & 1 != 0 && l & 6 != 0) || (g & 2 != 0 && l & 4 != 0);
            let walkable = (b.octants >> octant[k]) & 1 != 0;
            // In the box, `pos` is below DENSE_CAP: the index fits.
            ok[k] &= steps[k] != 0 && !tie && walkable;
            self.idx[k] = (pos[k].wrapping_shl(cell_bits) | local[k]) as i32;
            self.steps[k] = steps[k] as u32;
            self.octant[k] = octant[k] & 7;
        }
        // `Walk::start`'s error terms, `lane_start`'s `decide`.
        for (t, (x, y)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
            for k in 0..RUN {
                let v = db[x][k]
                    .wrapping_mul(ad[y][k])
                    .wrapping_sub(db[y][k].wrapping_mul(ad[x][k]));
                let (mx, my) = (ad[x][k] != 0, ad[y][k] != 0);
                self.e[t][k] = if !mx {
                    STATIC
                } else if !my {
                    -STATIC
                } else {
                    v
                };
            }
        }
        // `error_steps`: [u ad_y, u ad_z, u ad_x, u ad_z, u ad_x, u ad_y].
        for (j, a) in [1, 2, 0, 2, 0, 1].into_iter().enumerate() {
            for (inc, ad) in self.inc[j].iter_mut().zip(ad[a]) {
                *inc = ad.wrapping_mul(unit);
            }
        }
        self.ok = ok;
        for k in which.len()..RUN {
            self.ok[k] = false;
        }
    }

    /// Entry `k` as `Bits::lane_start` gives it (None: walked with
    /// counts).
    #[inline(always)]
    pub fn get(&self, k: usize) -> Option<LaneStart> {
        self.ok[k].then(|| LaneStart {
            e: [0, 1, 2].map(|t| self.e[t][k]),
            inc: std::array::from_fn(|j| self.inc[j][k]),
            idx: self.idx[k],
            octant: self.octant[k] as usize,
            steps: self.steps[k],
        })
    }
}

/// A task's rays in the order given, each with its start: the starts made
/// [`RUN`] at a time.
pub struct Feed<'a> {
    which: &'a [u32],
    next: usize,
    at: usize,
    len: usize,
    pub starts: Box<Starts>,
}

impl<'a> Feed<'a> {
    pub fn new(which: &'a [u32]) -> Self {
        Feed {
            which,
            next: 0,
            at: 0,
            len: 0,
            starts: Box::default(),
        }
    }

    /// The next ray and its entry in `starts`.
    #[inline(always)]
    pub fn next(&mut self, b: &DenseBox, rays: &[FixedRay]) -> Option<(u32, usize)> {
        if self.at == self.len {
            if self.next == self.which.len() {
                return None;
            }
            let end = (self.next + RUN).min(self.which.len());
            let run = &self.which[self.next..end];
            self.starts.fill(b, rays, run);
            (self.at, self.len) = (0, run.len());
        }
        let k = self.at;
        self.at += 1;
        let i = self.which[self.next];
        self.next += 1;
        Some((i, k))
    }
}

#[cfg(test)]
mod tests {
    use super::super::lanes::Octants;
    use super::*;
    use crate::engine::key::BrickShape;
    use bytemuck::Zeroable;
    use rand::{RngExt, SeedableRng};

    /// Every ray's start is `lane_start`'s, including rays it turns down
    /// (one cell, end points on faces, out of the box, long ones).
    #[test]
    fn starts_are_lane_starts() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let unit = 1 << FRAC_BITS;
        for (log2, three) in [([3, 3, 3], true), ([5, 5, 0], false)] {
            let shape = BrickShape { log2 };
            let rays: Vec<FixedRay> = (0..4000)
                .map(|i| {
                    let mut p = || {
                        let mut v = [0i32; 3].map(|_| rng.random_range(-60 * unit..60 * unit));
                        if !three {
                            v[2] = 3 * unit + 9;
                        }
                        v
                    };
                    let (o, mut e) = (p(), p());
                    match i % 7 {
                        0 => e = e.map(|v| v & !(unit - 1)),
                        1 => e = o,
                        2 => e = [e[0], o[1], o[2]],
                        3 => e = o.map(|v| v + 100),
                        _ => {}
                    }
                    FixedRay {
                        origin: o,
                        end: e,
                        ..FixedRay::zeroed()
                    }
                })
                .collect();
            // A box short of some rays' cells: those are turned down.
            let (lo, hi) = super::super::window::brick_box(&shape, &rays[..3000]);
            let mut bits = Bits::default();
            bits.reset(&shape, lo, hi);
            assert!(bits.is_dense());
            let octants = Octants::of(&bits, log2);
            let dense = DenseBox::of(&bits, octants.walkable());
            let which: Vec<u32> = (0..rays.len() as u32).rev().collect();
            let mut feed = Feed::new(&which);
            let (mut n, mut laned) = (0, 0);
            while let Some((i, k)) = feed.next(&dense, &rays) {
                let want = bits.lane_start(&rays[i as usize], &octants);
                let got = feed.starts.get(k);
                assert_eq!(got.is_some(), want.is_some(), "ray {i}");
                if let (Some(g), Some(w)) = (got, want) {
                    assert!(
                        g.e == w.e
                            && g.inc == w.inc
                            && g.idx == w.idx
                            && g.octant == w.octant
                            && g.steps == w.steps,
                        "ray {i}"
                    );
                    laned += 1;
                }
                n += 1;
            }
            assert_eq!(n, rays.len());
            assert!(laned > rays.len() / 2 && laned < rays.len(), "{laned}");
        }
    }
}
