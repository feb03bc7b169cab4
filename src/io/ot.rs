//! OctoMap's full octree, `.ot` (`AbstractOcTree::write` / `read` of an
//! `OcTree`): the log-odds of every node, not just its class.
//!
//! The header is the `.bt` header with another first line:
//!
//! ```text
//! # Octomap OcTree file
//! id OcTree
//! size N          every node, the root and inner nodes included
//! res R
//! data
//! <tree>
//! ```
//!
//! Each node, depth first from the root, is its value (`float` log-odds in
//! nats, little-endian) and a byte whose bit `i` says child `i` exists;
//! the existing children follow in order, recursively. A node without
//! children is a leaf; it covers `2^(16-d)` cells per axis at depth `d`.
//! Child `i` is at `+x` for bit 0 of `i`, `+y` for bit 1, `+z` for bit 2, and
//! keys are occmap cells plus 32768, as in `.bt`. An inner node's value is
//! the largest of its children's (OctoMap's `updateOccupancyChildren`).

use super::octree::node::{Children, Node, TreeFormat};
use super::octree::read::{self, Walk};
use super::octree::write::Tree;
use super::octree::{bricks_of, fill_leaf, Leaf, TREE_DEPTH};
use crate::engine::fixed;
use crate::error::{Error, Result};
use crate::limits::Limit;
use crate::map::Map;
use std::io::Write;
use std::path::Path;

/// The first line of every `.ot` file.
pub const FILE_HEADER: &str = "# Octomap OcTree file";

/// Largest |log-odds| a node may hold (nats): OctoMap clamps far below it,
/// and it keeps every value clear of occmap's `UNKNOWN`.
const MAX_LOG_ODDS: f32 = 1.0e6;

/// True when `bytes` start like an `.ot` file.
pub fn is_ot(bytes: &[u8]) -> bool {
    bytes.starts_with(FILE_HEADER.as_bytes())
}

/// A leaf of a full tree: where, how deep, its log-odds (nats).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OtLeaf {
    /// The OctoMap key of the leaf's min corner.
    pub key: [u32; 3],
    /// Its depth, 0 (root) to 16.
    pub depth: u8,
    /// Its log-odds.
    pub log_odds: f32,
}

/// An `.ot` file as read.
#[derive(Clone, Debug)]
pub struct OtTree {
    /// Edge of a leaf at full depth (metres).
    pub resolution: f64,
    /// Nodes in the tree (OctoMap's `size()`).
    pub nodes: u64,
    /// Nodes with children.
    pub inner_nodes: u64,
    /// Every leaf.
    pub leaves: Vec<OtLeaf>,
}

/// Reads an `.ot` file.
pub fn read_ot(path: &Path) -> Result<OtTree> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_ot(&bytes, path)
}

/// Parses the bytes of an `.ot` file (`path` for messages): the header,
/// then the nodes.
pub fn decode_ot(bytes: &[u8], path: &Path) -> Result<OtTree> {
    let h = read::header(bytes, path, FILE_HEADER, ".ot")?;
    let mut walk = Walk::new(bytes, path, &h);
    let mut t = OtTree {
        resolution: h.res,
        nodes: 0,
        inner_nodes: 0,
        leaves: Vec::new(),
    };
    // Depth first with an explicit stack: (key of the node's min corner, depth).
    let mut stack = if h.size > 0 {
        vec![([0u32; 3], 0u32)]
    } else {
        Vec::new()
    };
    while let Some((key, depth)) = stack.pop() {
        let (node_at, record) = walk.record(5)?;
        let value = f32::from_le_bytes(record[..4].try_into().unwrap());
        let children = record[4];
        walk.count(1, node_at)?;
        if !(value.is_finite() && value.abs() <= MAX_LOG_ODDS) {
            return Err(walk.bad_node(
                node_at,
                &format!("holds log-odds {value}, not a finite value within ±{MAX_LOG_ODDS}"),
            ));
        }
        if children == 0 {
            t.leaves.push(OtLeaf {
                key,
                depth: depth as u8,
                log_odds: value,
            });
            continue;
        }
        if depth >= TREE_DEPTH {
            return Err(walk.bad_node(
                node_at,
                &format!("has children below the tree's {TREE_DEPTH} levels"),
            ));
        }
        t.inner_nodes += 1;
        // Visit children in order: push in reverse.
        for i in (0..8u32).rev() {
            if children & (1 << i) != 0 {
                stack.push((read::child_key(key, depth, i), depth + 1));
            }
        }
    }
    t.nodes = walk.finish()?;
    Ok(t)
}

impl OtTree {
    /// Expands every leaf into cells at the tree's resolution, each holding
    /// the leaf's log-odds. Refuses trees whose leaves cover more than
    /// the cell limit (`OCCMAP_MAX_CELLS`), as a `.bt` does.
    pub fn to_map(&self, path: &Path) -> Result<Map> {
        let config = super::bt::config_for(self.resolution);
        config
            .validate()
            .map_err(|e| Error::input(path, 0, "res", format!("not usable as a map: {e}")))?;
        let cells = self
            .leaves
            .iter()
            .map(|l| 1u64 << (3 * (TREE_DEPTH - l.depth as u32)))
            .fold(0u64, u64::saturating_add);
        if cells > Limit::Cells.value() {
            return Err(Error::input(
                path,
                0,
                "",
                format!(
                    "the tree's leaves cover {cells} cells, more than a map read from an .ot may hold; {}",
                    Limit::Cells.hint()
                ),
            ));
        }
        let mut map = Map::new(config);
        let leaves = self.leaves.iter().map(|l| Leaf {
            key: l.key,
            depth: l.depth,
            occupied: false,
        });
        map.try_reserve_bricks(bricks_of(&map, leaves))?;
        for l in &self.leaves {
            let leaf = Leaf {
                key: l.key,
                depth: l.depth,
                occupied: false,
            };
            fill_leaf(&mut map, &leaf, fixed::to_fixed(l.log_odds as f64));
        }
        Ok(map)
    }
}

/// Reads an `.ot` into a map.
pub fn read_ot_map(path: &Path) -> Result<Map> {
    read_ot(path)?.to_map(path)
}

/// `.ot` nodes: each node's record is its value (log-odds in nats) and a
/// mask of the children that follow; an inner node holds the largest of its
/// children's values (OctoMap's `updateOccupancyChildren`).
struct OtFormat;

impl TreeFormat for OtFormat {
    type Leaf = f32;
    const INNER_LEN: usize = 5;

    fn leaf(&self, value: i32) -> f32 {
        fixed::to_nats(value) as f32
    }

    fn inner(&self, children: &Children<f32>) -> f32 {
        children
            .iter()
            .flatten()
            .map(|n| match n {
                Node::Leaf(v) | Node::Inner(v) => *v,
            })
            .fold(f32::NEG_INFINITY, f32::max)
    }

    #[inline]
    fn write_inner<W: Write + ?Sized>(
        &self,
        own: f32,
        children: &Children<f32>,
        out: &mut W,
    ) -> std::io::Result<()> {
        let mask = (0..8)
            .filter(|&i| children[i].is_some())
            .fold(0u8, |m, i| m | 1 << i);
        let v = own.to_le_bytes();
        out.write_all(&[v[0], v[1], v[2], v[3], mask])
    }

    #[inline]
    fn write_leaf<W: Write + ?Sized>(&self, value: f32, out: &mut W) -> std::io::Result<()> {
        let v = value.to_le_bytes();
        out.write_all(&[v[0], v[1], v[2], v[3], 0])
    }
}

/// The tree OctoMap writes for a pruned `OcTree`: every known cell a leaf at
/// depth 16 with its log-odds, eight leaf siblings of equal value merged into
/// their parent (`prune()`). A 2D map is a one-cell-thick tree.
fn ot_tree(map: &Map) -> Result<Tree<'_, OtFormat>> {
    Tree::new(map, OtFormat, "map for .ot")
}

/// Encodes a map as an `.ot` file's bytes (see [`write_ot`]).
pub fn encode_ot(map: &Map) -> Result<Vec<u8>> {
    Ok(ot_tree(map)?.encode(FILE_HEADER))
}

/// Writes `map` as an OctoMap `.ot`, atomically.
/// The tree is streamed to the file as it is walked, so memory stays the
/// map's.
pub fn write_ot(map: &Map, path: &Path) -> Result<()> {
    ot_tree(map)?.write_file(FILE_HEADER, path)
}
