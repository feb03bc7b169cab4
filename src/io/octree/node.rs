//! The pruned tree's nodes, shared by the cube-by-cube writer
//! ([`super::write`]) and the Morton-order brick summaries
//! ([`super::morton`]): what a format stores per node, and how eight
//! children's summaries merge into their parent's.

use std::io::Write;

/// What a tree file stores per node; `.bt` and `.ot` differ only here.
pub(crate) trait TreeFormat: Sync {
    /// A leaf's content: eight sibling leaves that are equal merge into one.
    type Leaf: Copy + PartialEq + Send + Sync;
    /// Bytes in an inner node's record.
    const INNER_LEN: usize;
    /// The leaf of a known cell with raw log-odds `value`.
    fn leaf(&self, value: i32) -> Self::Leaf;
    /// What an inner node carries, from its children.
    fn inner(&self, children: &Children<Self::Leaf>) -> Self::Leaf;
    /// The record of an inner node, before its children's. (Generic over
    /// the writer: a cube's records go to a `Vec`, a few bytes per node,
    /// and a call through `dyn Write` per node cost a fifth of the writing.)
    fn write_inner<W: Write + ?Sized>(
        &self,
        own: Self::Leaf,
        children: &Children<Self::Leaf>,
        out: &mut W,
    ) -> std::io::Result<()>;
    /// The record of a leaf (none in `.bt`, where the parent's record holds it).
    fn write_leaf<W: Write + ?Sized>(&self, leaf: Self::Leaf, out: &mut W) -> std::io::Result<()>;
}

/// A node of the pruned tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Node<L> {
    /// No children: covers its whole cube with one value.
    Leaf(L),
    /// Has children; carries what the format keeps for inner nodes.
    Inner(L),
}

/// The eight children of a node (`None`: nothing known there).
pub(crate) type Children<L> = [Option<Node<L>>; 8];

/// A subtree's root and how many nodes the subtree holds.
pub(super) type Summary<L> = (Option<Node<L>>, u64);

/// Eight children's summaries into their parent's: a leaf when all eight
/// are equal leaves (OctoMap's `prune`), otherwise an inner node.
pub(super) fn merge<F: TreeFormat>(
    format: &F,
    children: [Summary<F::Leaf>; 8],
) -> Summary<F::Leaf> {
    let nodes: u64 = children.iter().map(|c| c.1).sum();
    if nodes == 0 {
        return (None, 0);
    }
    let roots = children.map(|c| c.0);
    if let Some(Node::Leaf(first)) = roots[0] {
        if roots.iter().all(|c| *c == Some(Node::Leaf(first))) {
            return (Some(Node::Leaf(first)), 1);
        }
    }
    (Some(Node::Inner(format.inner(&roots))), nodes + 1)
}

/// Buffers reused from cube to cube: one cube's records, the node
/// summaries of a one-brick cube by level, and a cubic brick's leaves.
pub(super) struct Scratch<L> {
    pub(super) records: Vec<u8>,
    pub(super) levels: Vec<Vec<Summary<L>>>,
    pub(super) leaves: Vec<Option<L>>,
}

impl<L> Default for Scratch<L> {
    fn default() -> Self {
        Scratch {
            records: Vec::new(),
            levels: Vec::new(),
            leaves: Vec::new(),
        }
    }
}
