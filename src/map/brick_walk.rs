//! The mapper's cell walk ([`crate::engine::stages::common::Walk`]) taken
//! brick by brick where no cell of a brick can end the ray, for batched ray
//! casts through [`RayCells`].
//!
//! The walk's steps are the face crossings of the three axes merged by
//! crossing time, ties to x, then y, then z. A brick's faces are some of
//! its cells' faces, so the bricks the walk enters, in order, are those of
//! the same rule run on brick faces: a DDA whose unit is a brick, with
//! error terms of the same form. Both walks' state is a function of where
//! they are (the error term of axes a, b is `D_a * ad_b - D_b * ad_a`, D the
//! distance from the origin to an axis's next face, ad the segment's
//! extent), so either is set up from the other's place exactly, in
//! integers: a brick's from a cell, and a cell's from the brick the brick
//! walk entered (the other axes' cells from how many of their faces come
//! before that crossing, one division each).

use crate::engine::fixed::FRAC_BITS;
use crate::engine::key::{BrickShape, CellKey};
use crate::engine::stages::common::error_steps;
use crate::map::ray_cells::{Entry, RayCells, Stops};
use crate::map::BrickIndex;

/// A ray's segment in fixed point (a cell is `1 << FRAC_BITS` units, as for
/// `Walk::start(o, e, [FRAC_BITS; 3])`) on a map of bricks of `log2` cells.
pub(crate) struct Segment {
    o: [i64; 3],
    /// The end point's cell.
    end: [i64; 3],
    step: [i64; 3],
    ad: [i64; 3],
    log2: [u32; 3],
    /// What a crossing along x, y, z adds to the error terms (xy, xz, yz):
    /// `[u_x ad_y, u_x ad_z, u_y ad_x, u_y ad_z, u_z ad_x, u_z ad_y]`, u a
    /// cell's or a brick's edge.
    cell_inc: [i64; 6],
    brick_inc: [i64; 6],
}

/// Where a walk is: a cell (or brick), the faces left to cross on each
/// axis, and the error terms xy, xz, yz.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Place {
    at: [i64; 3],
    n: [i64; 3],
    e: [i64; 3],
}

impl Place {
    #[inline(always)]
    fn done(&self) -> bool {
        self.n == [0, 0, 0]
    }

    /// The axis of the next crossing ([`Walk::step_axis`]'s rule).
    ///
    /// [`Walk::step_axis`]: crate::engine::stages::common::Walk::step_axis
    #[inline(always)]
    fn axis(&self) -> usize {
        let (n, e) = (self.n, self.e);
        if n[0] > 0 && (n[1] == 0 || e[0] <= 0) && (n[2] == 0 || e[1] <= 0) {
            0
        } else if n[1] > 0 && (n[2] == 0 || e[2] <= 0) {
            1
        } else {
            2
        }
    }

    #[inline(always)]
    fn cross(&mut self, a: usize, step: &[i64; 3], inc: &[i64; 6]) {
        self.at[a] += step[a];
        self.n[a] -= 1;
        match a {
            0 => {
                self.e[0] += inc[0];
                self.e[1] += inc[1];
            }
            1 => {
                self.e[0] -= inc[2];
                self.e[2] += inc[3];
            }
            _ => {
                self.e[1] -= inc[4];
                self.e[2] -= inc[5];
            }
        }
    }
}

/// The cell that ended a walk, and where its state is in the map.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stop {
    pub cell: CellKey,
    /// Occupied, not unknown.
    pub occupied: bool,
    pub entry: Entry,
    /// The cell's index in its brick.
    pub index: usize,
}

impl Segment {
    /// The walk from `o` to `e` (fixed point) on bricks of `shape`.
    pub(crate) fn new(o: [i32; 3], e: [i32; 3], shape: BrickShape) -> Segment {
        let o = o.map(i64::from);
        let e = e.map(i64::from);
        let step = [0, 1, 2].map(|a| (e[a] - o[a]).signum());
        let ad = [0, 1, 2].map(|a| (e[a] - o[a]).abs());
        let inc = |u: [i64; 3]| error_steps(u, ad);
        Segment {
            o,
            end: e.map(|v| v >> FRAC_BITS),
            step,
            ad,
            log2: shape.log2,
            cell_inc: inc([1 << FRAC_BITS; 3]),
            brick_inc: inc(shape.log2.map(|l| 1 << (FRAC_BITS + l))),
        }
    }

    /// The error terms of next faces at distances `d` from the origin.
    #[inline(always)]
    fn errors(&self, d: [i64; 3]) -> [i64; 3] {
        let ad = self.ad;
        [
            d[0] * ad[1] - d[1] * ad[0],
            d[0] * ad[2] - d[2] * ad[0],
            d[1] * ad[2] - d[2] * ad[1],
        ]
    }

    /// The walk's place at cell `c`, `shift` log2 of its edge in fixed
    /// units per axis (cells: FRAC_BITS; bricks: FRAC_BITS + log2).
    #[inline(always)]
    fn place(&self, c: [i64; 3], shift: [u32; 3], end: [i64; 3]) -> Place {
        let d = [0, 1, 2].map(|a| match self.step[a] {
            1 => ((c[a] + 1) << shift[a]) - self.o[a],
            -1 => self.o[a] - (c[a] << shift[a]),
            _ => 0,
        });
        Place {
            at: c,
            n: [0, 1, 2].map(|a| (end[a] - c[a]).abs()),
            e: self.errors(d),
        }
    }

    #[inline(always)]
    fn cell_place(&self, c: [i64; 3]) -> Place {
        self.place(c, [FRAC_BITS; 3], self.end)
    }

    #[inline(always)]
    fn brick_place(&self, b: [i64; 3]) -> Place {
        let end = [0, 1, 2].map(|a| self.end[a] >> self.log2[a]);
        self.place(b, self.log2.map(|l| FRAC_BITS + l), end)
    }

    #[inline(always)]
    fn brick_of(&self, c: [i64; 3]) -> [i64; 3] {
        [0, 1, 2].map(|a| c[a] >> self.log2[a])
    }

    /// The first cell of the brick the brick walk at `before` enters by
    /// crossing along `x`: on `x` the brick's first cell, on each other
    /// axis b the cell after the faces of b that come before that crossing
    /// (the j-th face back from b's next brick face comes first when
    /// `E_bx - j u ad_x < 0`, or `<= 0` when b < x: ties go to the lower
    /// axis).
    fn entry_cell(&self, before: &Place, x: usize) -> [i64; 3] {
        let b0 = before.at;
        let mut c = [0; 3];
        for (b, c) in c.iter_mut().enumerate() {
            let (lo, edge) = (b0[b] << self.log2[b], 1i64 << self.log2[b]);
            *c = if b == x {
                match self.step[x] {
                    1 => lo + edge,
                    _ => lo - 1,
                }
            } else if self.step[b] == 0 {
                self.o[b] >> FRAC_BITS
            } else {
                let k = match (b.min(x), b.max(x)) {
                    (0, 1) => before.e[0],
                    (0, 2) => before.e[1],
                    _ => before.e[2],
                } * if b < x { 1 } else { -1 };
                let per = self.ad[x] << FRAC_BITS;
                // The first face of b (back from its brick face) crossed.
                let first = if b < x {
                    -(-k).div_euclid(per)
                } else {
                    k.div_euclid(per) + 1
                };
                // Faces of b not crossed yet inside the brick.
                let ahead = first - 1;
                // Two faces are not the walk's crossings though the count
                // says so: the origin's cell's own face behind it (at
                // distance 0 stepping up) and a face the end point lies on
                // (stepping down). The cell stays between the origin's and
                // the end point's.
                let start = self.o[b] >> FRAC_BITS;
                match self.step[b] {
                    1 => (lo + edge - 1 - ahead).clamp(start, self.end[b]),
                    _ => (lo + ahead).clamp(self.end[b], start),
                }
            };
        }
        debug_assert!(
            self.brick_of(c) == [0, 1, 2].map(|a| b0[a] + if a == x { self.step[a] } else { 0 }),
            "entry cell {c:?} outside the brick entered from {b0:?} along {x}"
        );
        c
    }

    /// Crosses bricks from `b` on while they pass (`flags_after(a)`: the
    /// flags of the brick entered along `a`): the place before the crossing
    /// into the first that does not, and its axis; None when the walk ends
    /// first.
    #[inline(always)]
    fn cross_bricks(
        &self,
        mut b: Place,
        stops: Stops,
        mut flags_after: impl FnMut(usize) -> Entry,
    ) -> Option<(Place, usize)> {
        loop {
            if b.done() {
                return None;
            }
            let (before, x) = (b, b.axis());
            b.cross(x, &self.step, &self.brick_inc);
            if !stops.passes(flags_after(x)) {
                return Some((before, x));
            }
        }
    }

    /// The walk's first cell that ends the ray under `stops` (an occupied
    /// one, or an unknown one when unknown cells stop it); None when it
    /// ends without one. Bricks where no cell can end it are crossed whole.
    pub(crate) fn first_stop(
        &self,
        cells: &RayCells,
        index: &BrickIndex,
        stops: Stops,
    ) -> Option<Stop> {
        let mut w = self.cell_place(self.o.map(|v| v >> FRAC_BITS));
        let mut brick = self.brick_of(w.at);
        let mut entry = cells.entry(index, brick);
        loop {
            if stops.passes(entry) {
                let b = self.brick_place(brick);
                let crossed = match cells.grid() {
                    Some(grid) => {
                        let mut at = grid.cursor(brick);
                        self.cross_bricks(b, stops, |a| {
                            at.step(a, self.step[a]);
                            grid.flags(&at)
                        })
                    }
                    None => {
                        let mut key = brick;
                        self.cross_bricks(b, stops, |a| {
                            key[a] += self.step[a];
                            cells.entry(index, key)
                        })
                    }
                };
                let (before, x) = crossed?;
                brick = before.at;
                brick[x] += self.step[x];
                entry = cells.entry(index, brick);
                w = self.cell_place(self.entry_cell(&before, x));
            }
            // Cell by cell while the walk stays in this brick, its place in
            // the brick followed along.
            let mut local = [0, 1, 2].map(|a| w.at[a] - (brick[a] << self.log2[a]));
            let stride = [0, self.log2[0], self.log2[0] + self.log2[1]];
            let mut i = (local[0] | (local[1] << stride[1]) | (local[2] << stride[2])) as usize;
            // No brick, and it does not pass: its first cell, unknown, ends
            // the ray.
            let stop = |c: [i64; 3], i| Stop {
                cell: c.map(|v| v as i32),
                // Unknown cells end rays only when they stop them.
                occupied: !stops.unknown || cells.occupied(entry, i),
                entry,
                index: i,
            };
            let Some(bits) = cells.brick(entry, stops) else {
                return Some(stop(w.at, i));
            };
            loop {
                if bits.stops(i) {
                    return Some(stop(w.at, i));
                }
                if w.done() {
                    return None;
                }
                let a = w.axis();
                w.cross(a, &self.step, &self.cell_inc);
                local[a] += self.step[a];
                if local[a] >> self.log2[a] != 0 {
                    brick[a] += self.step[a];
                    entry = cells.entry(index, brick);
                    break;
                }
                i = (i as i64 + (self.step[a] << stride[a])) as usize;
            }
        }
    }
}
