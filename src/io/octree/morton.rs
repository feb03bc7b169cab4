//! A cubic brick (edge 2^b cells on every axis: every 3D map's) is its own
//! cube of the tree, and over its cells in Morton order the subtree is
//! implicit: the node at level `j` (edge 2^j) with index `k` has children
//! `8k..8k + 8` at level `j - 1`, in OctoMap's child order. So the brick is
//! summarised level by level over flat runs of eight, and written depth
//! first, with no index arithmetic per node.

use super::node::{merge, Node, Scratch, Summary, TreeFormat};

/// The brick's cells in Morton order: `order[m]` is the place in the brick
/// (x fastest) of the cell with Morton index `m`.
pub(super) struct MortonBrick {
    order: Vec<u32>,
    /// log2 of the brick's edge: the levels above its cells.
    levels: usize,
}

impl MortonBrick {
    /// The order for bricks of edge 2^`log2` (at least 2) on every axis;
    /// None for any other shape (a 2D map's flat bricks).
    pub(super) fn new(log2: [u32; 3]) -> Option<Self> {
        let b = log2[0];
        if log2 != [b; 3] || b == 0 {
            return None;
        }
        let order = (0..1u32 << (3 * b))
            .map(|m| {
                let axis = |a: u32| (0..b).fold(0, |v, bit| v | ((m >> (3 * bit + a)) & 1) << bit);
                axis(0) | axis(1) << b | axis(2) << (2 * b)
            })
            .collect();
        Some(MortonBrick {
            order,
            levels: b as usize,
        })
    }

    /// The records of the subtree over a brick's `cells` (x fastest) into
    /// `scratch.records`, and its summary. The cells' leaves are kept apart
    /// from the levels above them (most of the nodes, and all of one kind).
    pub(super) fn emit<F: TreeFormat>(
        &self,
        format: &F,
        cells: &[i32],
        scratch: &mut Scratch<F::Leaf>,
    ) -> Summary<F::Leaf> {
        use crate::engine::fixed::UNKNOWN;
        let Scratch {
            records: out,
            levels,
            leaves,
        } = scratch;
        leaves.clear();
        leaves.extend(self.order.iter().map(|&i| match cells[i as usize] {
            UNKNOWN => None,
            v => Some(format.leaf(v)),
        }));
        levels.resize_with(self.levels + 1, Vec::new);
        levels[1].clear();
        levels[1].extend(leaves.chunks_exact(8).map(|c| merge_leaves(format, c)));
        for j in 2..=self.levels {
            let (below, rest) = levels.split_at_mut(j);
            let this = &mut rest[0];
            this.clear();
            this.extend(
                below[j - 1]
                    .chunks_exact(8)
                    .map(|c| merge(format, std::array::from_fn(|t| c[t]))),
            );
        }
        let summary = levels[self.levels][0];
        match summary.0 {
            Some(Node::Inner(_)) => emit_node(format, self.levels, 0, leaves, levels, out),
            Some(Node::Leaf(l)) => format.write_leaf(l, out),
            None => Ok(()),
        }
        .expect("writing to a Vec");
        summary
    }
}

/// [`merge`] of eight cells: a leaf when all are known and equal.
fn merge_leaves<F: TreeFormat>(format: &F, c: &[Option<F::Leaf>]) -> Summary<F::Leaf> {
    let c: &[Option<F::Leaf>; 8] = c.try_into().expect("cells come in eights");
    let first = c[0];
    if c.iter().all(|l| *l == first) {
        return match first {
            Some(l) => (Some(Node::Leaf(l)), 1),
            None => (None, 0),
        };
    }
    let known = c.iter().filter(|l| l.is_some()).count() as u64;
    let roots = c.map(|l| l.map(Node::Leaf));
    (Some(Node::Inner(format.inner(&roots))), known + 1)
}

/// Writes inner node `k` of level `j` and its subtree.
fn emit_node<F: TreeFormat>(
    format: &F,
    j: usize,
    k: usize,
    leaves: &[Option<F::Leaf>],
    levels: &[Vec<Summary<F::Leaf>>],
    out: &mut Vec<u8>,
) -> std::io::Result<()> {
    let Some(Node::Inner(own)) = levels[j][k].0 else {
        unreachable!("emit_node is called on inner nodes")
    };
    if j == 1 {
        let cells = &leaves[8 * k..8 * k + 8];
        let children: [_; 8] = std::array::from_fn(|t| cells[t].map(Node::Leaf));
        format.write_inner(own, &children, out)?;
        return cells
            .iter()
            .flatten()
            .try_for_each(|&l| format.write_leaf(l, out));
    }
    let children: [_; 8] = std::array::from_fn(|t| levels[j - 1][8 * k + t].0);
    format.write_inner(own, &children, out)?;
    for (t, child) in children.into_iter().enumerate() {
        match child {
            None => {}
            Some(Node::Leaf(l)) => format.write_leaf(l, out)?,
            Some(Node::Inner(_)) => emit_node(format, j - 1, 8 * k + t, leaves, levels, out)?,
        }
    }
    Ok(())
}
