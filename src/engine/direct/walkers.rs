//! The walks a per-scan task's bits are set by, for one brick shape: the
//! lanes' walk over dense bits (`lanes`) and the one-ray walk otherwise
//! (`Bits::walk`). Both depend on `bits`; this picks between them, so that
//! `bits` depends on neither.

use super::bits::Bits;
use super::lanes::{lane_walk_for, LaneWalk};
use crate::engine::contract::FixedRay;
use crate::engine::key::BrickShape;
use crate::error::{Error, Result};

/// The per-scan walk for each octant of directions (x, y, z up: bits 0-2).
pub type Walks = [fn(&mut Bits, &FixedRay); 8];

/// The walks for bricks of one shape: one ray at a time (each octant), and
/// in lanes over dense bits.
pub struct Walkers {
    rays: &'static Walks,
    lanes: LaneWalk,
}

/// The walks for bricks of `shape`.
pub fn walkers_for(shape: &BrickShape) -> Result<Walkers> {
    Ok(Walkers {
        rays: walks_for(shape)?,
        lanes: lane_walk_for(shape.log2)?,
    })
}

/// The walk for bricks of `shape`, with its masks and shifts and the ray's
/// direction on each axis as constants, one per octant.
fn walks_for(shape: &BrickShape) -> Result<&'static Walks> {
    macro_rules! walks {
        ($lx:literal, $ly:literal, $lz:literal) => {
            &[
                Bits::walk::<$lx, $ly, $lz, false, false, false>,
                Bits::walk::<$lx, $ly, $lz, true, false, false>,
                Bits::walk::<$lx, $ly, $lz, false, true, false>,
                Bits::walk::<$lx, $ly, $lz, true, true, false>,
                Bits::walk::<$lx, $ly, $lz, false, false, true>,
                Bits::walk::<$lx, $ly, $lz, true, false, true>,
                Bits::walk::<$lx, $ly, $lz, false, true, true>,
                Bits::walk::<$lx, $ly, $lz, true, true, true>,
            ]
        };
    }
    match shape.log2 {
        [3, 3, 3] => Ok(walks!(3, 3, 3)),
        [5, 5, 0] => Ok(walks!(5, 5, 0)),
        l => Err(Error::Internal(format!(
            "the CPU engine has no walk for bricks of 2^{l:?} cells"
        ))),
    }
}

impl Walkers {
    /// Walks rays `which` of `rays` into `bits`: in lanes when the bits are
    /// dense, else one at a time; `stop` is asked every 16,384 rays (a
    /// cancelled scan's bits are dropped half made).
    pub fn walk_rays(
        &self,
        bits: &mut Bits,
        rays: &[FixedRay],
        which: &[u32],
        stop: &dyn Fn() -> bool,
    ) {
        if bits.is_dense() {
            for part in which.chunks(1 << 14).take_while(|_| !stop()) {
                (self.lanes)(bits, rays, part);
            }
            bits.collect();
            return;
        }
        for (k, &i) in which.iter().enumerate() {
            if k % (1 << 14) == 0 && stop() {
                return;
            }
            let r = &rays[i as usize];
            let up = |a: usize| (r.end[a] >= r.origin[a]) as usize;
            (self.rays[up(0) | up(1) << 1 | up(2) << 2])(bits, r);
        }
    }
}
