//! Stage `bricks` (CPU only for now): which bricks a batch of rays touches,
//! and the hash table the traversal looks them up in.
//!
//! It walks each ray at brick resolution (the same DDA as `traverse`, with
//! brick-sized steps), which visits exactly the bricks of the cells the
//! cell-level walk visits, at a fraction of the cost.

use crate::cpu::traverse::walk;
use crate::fixed::FRAC_BITS;
use crate::key::{brick_hash, BrickKey, BrickShape};
use crate::ray::FixedRay;
use crate::stage::{BrickEntry, EMPTY};

/// Calls `f` for each brick the ray's updated cells lie in (consecutive
/// duplicates removed; a brick may still repeat if the ray leaves and re-enters).
pub fn bricks_of_ray(ray: &FixedRay, shape: BrickShape, mut f: impl FnMut(BrickKey)) {
    let shift = shape.log2.map(|l| FRAC_BITS + l);
    // A miss ray does not update its end cell; when that cell is alone in its
    // brick the brick is still allocated, which is harmless: it stays unknown,
    // and unknown bricks are not written to files or compared.
    walk(ray.origin, ray.end, shift, |b, _| f(b));
}

/// An open-addressing table from brick key to batch-local index.
#[derive(Clone, Debug)]
pub struct BrickTable {
    pub entries: Vec<BrickEntry>,
    pub mask: u32,
}

impl BrickTable {
    /// Builds the table for `keys`; key i gets local index i. The capacity is
    /// a power of two at least twice the key count, so probes stay short and
    /// an empty slot always ends a probe sequence.
    pub fn build(keys: &[BrickKey]) -> Self {
        let capacity = (keys.len() * 2).next_power_of_two().max(16);
        let mask = (capacity - 1) as u32;
        let mut entries = vec![
            BrickEntry {
                key: [0; 3],
                index: EMPTY
            };
            capacity
        ];
        for (i, &key) in keys.iter().enumerate() {
            let mut h = brick_hash(key) & mask;
            while entries[h as usize].index != EMPTY {
                h = (h + 1) & mask;
            }
            entries[h as usize] = BrickEntry {
                key,
                index: i as u32,
            };
        }
        BrickTable { entries, mask }
    }
}
