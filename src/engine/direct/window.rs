//! A map from the bricks of a box to numbers (a pool slot, a task's brick),
//! so that a walk finds the brick it enters without hashing: dense over the
//! box when it spans at most a cap of bricks, a hash map for the rest.

use crate::engine::contract::FixedRay;
use crate::engine::contract::EMPTY;
use crate::engine::fixed::FRAC_BITS;
use crate::engine::key::{BrickKey, BrickShape};
use rustc_hash::FxHashMap;

#[derive(Default)]
pub struct Window {
    /// The box's first brick.
    pub min: [i32; 3],
    /// The box's size in bricks; zero when it is too large to be dense.
    pub dims: [u32; 3],
    /// Per brick of the box (x fastest), its number or EMPTY.
    pub slots: Vec<u32>,
    outside: FxHashMap<BrickKey, u32>,
}

impl Window {
    /// An empty map over the bricks `lo..=hi`, dense when they are at most
    /// `cap`.
    pub fn reset(&mut self, lo: [i32; 3], hi: [i32; 3], cap: usize) {
        let dims = [0, 1, 2].map(|a| (hi[a] as i64 - lo[a] as i64 + 1).max(0));
        let volume = dims.iter().product::<i64>();
        self.slots.clear();
        self.outside.clear();
        if volume as u64 > cap as u64 {
            self.dims = [0; 3];
        } else {
            self.min = lo;
            self.dims = dims.map(|d| d as u32);
            self.slots.resize(volume as usize, EMPTY);
        }
    }

    /// Whether the box is held densely.
    pub fn is_dense(&self) -> bool {
        self.dims != [0; 3]
    }

    /// Brick `b`'s place in the dense box, if it lies there.
    #[inline(always)]
    pub fn position(&self, b: BrickKey) -> Option<usize> {
        let r = [0, 1, 2].map(|a| b[a].wrapping_sub(self.min[a]) as u32);
        ((0..3).all(|a| r[a] < self.dims[a])).then(|| {
            let (dx, dy) = (self.dims[0] as usize, self.dims[1] as usize);
            r[0] as usize + dx * (r[1] as usize + dy * r[2] as usize)
        })
    }

    /// Brick `b`'s number in the dense box (EMPTY when unset); None when it
    /// lies outside.
    #[inline(always)]
    pub fn dense(&self, b: BrickKey) -> Option<u32> {
        self.position(b).map(|p| self.slots[p])
    }

    /// Brick `b`'s number, or EMPTY.
    #[inline(always)]
    pub fn get(&self, b: BrickKey) -> u32 {
        match self.position(b) {
            Some(p) => self.slots[p],
            None => self.get_outside(b),
        }
    }

    #[inline(never)]
    fn get_outside(&self, b: BrickKey) -> u32 {
        self.outside.get(&b).copied().unwrap_or(EMPTY)
    }

    /// Gives brick `b` number `v`, in the dense box or the hash map.
    pub fn set(&mut self, b: BrickKey, v: u32) {
        match self.position(b) {
            Some(p) => self.slots[p] = v,
            None => {
                self.outside.insert(b, v);
            }
        }
    }

    /// Gives brick `b` number `v` if it lies in the dense box.
    pub fn set_dense(&mut self, b: BrickKey, v: u32) {
        if let Some(p) = self.position(b) {
            self.slots[p] = v;
        }
    }
}

/// The box of the bricks of the rays' origins and end points, which holds
/// every brick their walks enter (a walk stays between its end cells).
pub fn brick_box<'a>(
    shape: &BrickShape,
    rays: impl IntoIterator<Item = &'a FixedRay>,
) -> ([i32; 3], [i32; 3]) {
    let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
    for r in rays {
        for p in [r.origin, r.end] {
            let b = shape.brick_of(p.map(|v| v >> FRAC_BITS));
            for a in 0..3 {
                lo[a] = lo[a].min(b[a]);
                hi[a] = hi[a].max(b[a]);
            }
        }
    }
    (lo, hi)
}

/// The box of rays' origins and end points in fixed point, grown ray by
/// ray where the rays are gone through anyway (`brick_box` without a pass
/// of its own): shifts keep order, so its bricks are `brick_box`'s.
#[derive(Clone, Copy, Debug)]
pub struct PointBox {
    lo: [i32; 3],
    hi: [i32; 3],
}

impl Default for PointBox {
    fn default() -> Self {
        PointBox {
            lo: [i32::MAX; 3],
            hi: [i32::MIN; 3],
        }
    }
}

impl PointBox {
    #[inline(always)]
    pub fn add(&mut self, r: &FixedRay) {
        self.add_point(r.origin);
        self.add_point(r.end);
    }

    #[inline(always)]
    pub fn add_point(&mut self, p: [i32; 3]) {
        for (a, v) in p.into_iter().enumerate() {
            self.lo[a] = self.lo[a].min(v);
            self.hi[a] = self.hi[a].max(v);
        }
    }

    /// The bricks of the box, as `brick_box` gives them for the same rays
    /// (of none: an empty box).
    pub fn bricks(&self, shape: &BrickShape) -> ([i32; 3], [i32; 3]) {
        if self.lo[0] > self.hi[0] {
            return ([i32::MAX; 3], [i32::MIN; 3]);
        }
        let brick = |p: [i32; 3]| shape.brick_of(p.map(|v| v >> FRAC_BITS));
        (brick(self.lo), brick(self.hi))
    }
}
