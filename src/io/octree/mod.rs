//! What OctoMap's two tree files, `.bt` and `.ot`, share: the text header,
//! the depth-first walk with its checks ([`read`]), the streamed writer
//! ([`write`]), and the expansion of leaves into a map.
//!
//! The tree is 16 levels deep: a key is `floor(coordinate / res) + 32768` in
//! 0..65536 per axis, so occmap cell `c` is OctoMap key `c + 32768`, and a
//! leaf at depth `d` covers `2^(16-d)` cells per axis. Child `i` sits at `+x`
//! when bit 0 of `i` is set, `+y` for bit 1, `+z` for bit 2.
//!
//! The two formats differ only in a node's record, which [`super::bt`] and
//! [`super::ot`] read and write. May import `io`'s helpers, the map and the
//! fixed-point values; nothing above `io`.

mod morton;
pub(crate) mod node;
pub(crate) mod read;
pub(crate) mod write;

use crate::map::Map;

/// OctoMap's tree depth: keys have 16 bits per axis.
pub const TREE_DEPTH: u32 = 16;
/// OctoMap key of occmap cell 0.
pub const KEY_OFFSET: i32 = 1 << (TREE_DEPTH - 1);

/// A leaf: the OctoMap key of its min corner, its depth, and its state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Leaf {
    /// The OctoMap key of the leaf's min corner.
    pub key: [u32; 3],
    /// Its depth, 0 (root) to 16.
    pub depth: u8,
    /// Occupied or free.
    pub occupied: bool,
}

impl Leaf {
    /// Cells per axis the leaf covers.
    pub fn edge(&self) -> u32 {
        1 << (TREE_DEPTH - self.depth as u32)
    }
}

/// How many bricks of `map` the leaves fill: a leaf as large as a brick
/// fills whole bricks of its own (octree leaves do not overlap), smaller
/// ones share theirs.
pub(crate) fn bricks_of(map: &Map, leaves: impl Iterator<Item = Leaf>) -> u64 {
    let shape = map.shape;
    let be = [shape.edge(0), shape.edge(1), shape.edge(2)];
    let mut shared = std::collections::HashSet::new();
    let mut whole = 0u64;
    for l in leaves {
        let edge = l.edge() as i32;
        if (0..3).all(|a| edge >= be[a]) {
            let per = (0..3).map(|a| (edge / be[a]) as u64).product::<u64>();
            whole = whole.saturating_add(per);
        } else {
            let base = l.key.map(|k| k as i32 - KEY_OFFSET);
            shared.insert(shape.brick_of(base));
        }
    }
    whole.saturating_add(shared.len() as u64)
}

/// Sets every cell of a leaf, a brick at a time where the leaf covers whole
/// bricks (large free leaves are most of a building's volume).
pub(crate) fn fill_leaf(map: &mut Map, l: &Leaf, v: i32) {
    let shape = map.shape;
    let edge = l.edge() as i32;
    let base = l.key.map(|k| k as i32 - KEY_OFFSET);
    let be = [shape.edge(0), shape.edge(1), shape.edge(2)];
    if (0..3).all(|a| edge >= be[a]) {
        let cpb = shape.cells_per_brick();
        for bz in 0..edge / be[2] {
            for by in 0..edge / be[1] {
                for bx in 0..edge / be[0] {
                    let key = [
                        (base[0] >> shape.log2[0]) + bx,
                        (base[1] >> shape.log2[1]) + by,
                        (base[2] >> shape.log2[2]) + bz,
                    ];
                    let slot = map.ensure_brick(key) as usize;
                    map.layers_mut().cells[slot * cpb..(slot + 1) * cpb].fill(v);
                }
            }
        }
    } else {
        for z in 0..edge {
            for y in 0..edge {
                for x in 0..edge {
                    map.set([base[0] + x, base[1] + y, base[2] + z], v);
                }
            }
        }
    }
}
