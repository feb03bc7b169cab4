//! The mapper's cell walk ([`Walk`]) with one more move: jumping straight
//! to the first cell past the current brick, without visiting the cells in
//! between. Batched ray casts use it to cross bricks where no cell can end
//! the ray.
//!
//! The walk's steps are the face crossings of the three axes merged by
//! crossing time, ties to x, then y, then z (what [`Walk::step`]'s error
//! terms decide). The walk leaves a brick at the first crossing that takes
//! some axis past the brick's face; the crossings of the other axes before
//! that one are counted from the same error terms, exactly, in integers.
//! So a jump lands on the very cell (and state) the steps would reach.

use crate::engine::key::{BrickShape, CellKey};
use crate::engine::stages::common::Walk;

/// [`Walk`]'s state, with its steps and a brick jump.
pub(crate) struct BrickWalk {
    c: [i64; 3],
    step: [i64; 3],
    /// Face crossings left per axis.
    n: [i64; 3],
    /// Error terms xy, xz, yz (see [`Walk::parts`]).
    e: [i64; 3],
    /// What a step along x, y, z adds to them: `[ux*ady, ux*adz, uy*adx,
    /// uy*adz, uz*adx, uz*ady]`.
    inc: [i64; 6],
}

impl BrickWalk {
    /// The walk `walk` (just started) would take.
    pub(crate) fn new(walk: &Walk) -> BrickWalk {
        let (n, e, inc) = walk.parts();
        BrickWalk {
            c: walk.c,
            step: walk.direction().map(i64::from),
            n,
            e,
            inc,
        }
    }

    #[inline]
    pub(crate) fn cell(&self) -> CellKey {
        [self.c[0] as i32, self.c[1] as i32, self.c[2] as i32]
    }

    /// The current cell is the end point's cell.
    #[inline]
    pub(crate) fn done(&self) -> bool {
        self.n == [0, 0, 0]
    }

    /// [`Walk::step`]: crosses the next face.
    #[inline]
    pub(crate) fn step(&mut self) {
        let (n, e) = (self.n, self.e);
        let a = if n[0] > 0 && (n[1] == 0 || e[0] <= 0) && (n[2] == 0 || e[1] <= 0) {
            0
        } else if n[1] > 0 && (n[2] == 0 || e[2] <= 0) {
            1
        } else {
            2
        };
        let mut count = [0; 3];
        count[a] = 1;
        self.advance(count);
    }

    /// Takes `count[a]` steps along each axis a (in whatever order the walk
    /// takes them: the error terms are sums).
    #[inline]
    fn advance(&mut self, k: [i64; 3]) {
        let inc = self.inc;
        for (a, k) in k.into_iter().enumerate() {
            self.c[a] += self.step[a] * k;
            self.n[a] -= k;
        }
        self.e[0] += k[0] * inc[0] - k[1] * inc[2];
        self.e[1] += k[0] * inc[1] - k[2] * inc[4];
        self.e[2] += k[1] * inc[3] - k[2] * inc[5];
    }

    /// `E_ab`, `D_a * ad_b - D_b * ad_a` (D: the distance to an axis's next
    /// face, ad: the segment's extent on it), for any two axes.
    #[inline]
    fn error(&self, a: usize, b: usize) -> i128 {
        let e = match (a.min(b), a.max(b)) {
            (0, 1) => self.e[0],
            (0, 2) => self.e[1],
            _ => self.e[2],
        } as i128;
        if a < b {
            e
        } else {
            -e
        }
    }

    /// `u * ad_b` for `a != b`: what a step along `a` adds to `E_ab`.
    #[inline]
    fn unit_ad(&self, a: usize, b: usize) -> i128 {
        let i = match (a, b) {
            (0, 1) => 0,
            (0, 2) => 1,
            (1, 0) => 2,
            (1, 2) => 3,
            (2, 0) => 4,
            _ => 5,
        };
        self.inc[i] as i128
    }

    /// Moves to the first cell of the walk outside the current cell's
    /// brick; false (and nothing moved) when the walk ends inside it.
    pub(crate) fn leave_brick(&mut self, shape: BrickShape) -> bool {
        // Steps along each axis that take it out of the brick.
        let mut out = [i64::MAX; 3];
        for (a, o) in out.iter_mut().enumerate() {
            let mask = (1i64 << shape.log2[a]) - 1;
            let at = self.c[a] & mask;
            let r = match self.step[a] {
                1 => mask + 1 - at,
                -1 => at + 1,
                _ => continue,
            };
            if r <= self.n[a] {
                *o = r;
            }
        }
        // The first of those crossings: the smallest time, ties to the lower
        // axis. Time of axis a's r-th crossing, against b's s-th: compare
        // E_ab + (r - 1) u ad_b - (s - 1) u ad_a with 0.
        let mut first: Option<usize> = None;
        for a in 0..3 {
            if out[a] == i64::MAX {
                continue;
            }
            first = match first {
                None => Some(a),
                Some(f) => {
                    let t = self.error(a, f) + (out[a] - 1) as i128 * self.unit_ad(a, f)
                        - (out[f] - 1) as i128 * self.unit_ad(f, a);
                    // a > f here: a is first only when strictly earlier.
                    Some(if t < 0 { a } else { f })
                }
            };
        }
        let Some(x) = first else {
            return false;
        };
        // Crossings of each other axis b before it: its j-th (j = 0..)
        // crossing precedes when E_bx + j u ad_x - (r - 1) u ad_b < 0, or
        // == 0 and b < x.
        let mut count = [0i64; 3];
        for (b, count) in count.iter_mut().enumerate() {
            if b == x {
                *count = out[x];
                continue;
            }
            if self.n[b] == 0 {
                continue;
            }
            let k = (out[x] - 1) as i128 * self.unit_ad(x, b) - self.error(b, x);
            let per = self.unit_ad(b, x);
            // per > 0: x has steps, so a non-zero extent.
            // i64 division where it fits: i128's is several times slower.
            let div = |k: i128| match (i64::try_from(k), i64::try_from(per)) {
                (Ok(k), Ok(per)) => (k / per) as i128,
                _ => k / per,
            };
            let j = if b < x {
                if k < 0 {
                    0
                } else {
                    div(k) + 1
                }
            } else if k <= 0 {
                0
            } else {
                div(k + per - 1)
            };
            *count = j.min(self.n[b] as i128) as i64;
        }
        self.advance(count);
        true
    }
}
