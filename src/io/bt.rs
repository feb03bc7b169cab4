//! OctoMap's binary octree, `.bt` (`OcTree::writeBinary` / `readBinary`).
//!
//! The file is a text header, then the tree depth first:
//!
//! ```text
//! # Octomap OcTree binary file
//! # (comments)
//! id OcTree
//! size N          every node of the tree, the root and inner nodes included
//! res R           leaf edge at the deepest level (16), metres
//! data
//! <tree>
//! ```
//!
//! Each node is two bytes, children 0–3 then 4–7, two bits per child: the
//! value `(byte >> 2i) & 3` is 0 for an unknown child (none), 1 for a free
//! leaf, 2 for an occupied leaf, 3 for an inner node. (OctoMap's comments
//! write the pair as (bit 2i, bit 2i+1), so its "01 occupied" is value 2.)
//! The bytes of a node's inner children follow in child order,
//! recursively. Child `i` sits at `+x` when bit 0 of `i` is set, `+y` for bit
//! 1, `+z` for bit 2. The tree is 16 levels deep: a key is
//! `floor(coordinate / res) + 32768` in 0..65536 per axis, so occmap cell `c`
//! is OctoMap key `c + 32768`, and a leaf at depth `d` covers `2^(16-d)` cells
//! per axis.
//!
//! The header, the node walk with its checks, and the streamed writer are
//! shared with `.ot` (`io/octree/`); this module reads and writes the
//! two-byte node record.
//!
//! `.bt` keeps only max-likelihood states, so cells read back as the clamping
//! bounds (occupied = `l_max`, free = `l_min`), as OctoMap's reader does.

use super::octree::node::{Children, Node, TreeFormat};
use super::octree::read::{self, Walk};
use super::octree::write::Tree;
use super::octree::{bricks_of, fill_leaf};
pub use super::octree::{Leaf, KEY_OFFSET, TREE_DEPTH};
use crate::config::MapConfig;
use crate::error::{Error, Result};
use crate::limits::Limit;
use crate::map::Map;
use std::io::Write;
use std::path::Path;

/// The first line of every `.bt` file.
pub const FILE_HEADER: &str = "# Octomap OcTree binary file";
/// A `.bt` expands into at most this many occmap cells (4 GiB of log-odds):
/// beyond it `read_map` refuses, and `info` still reports the tree.
pub const MAX_EXPANDED_CELLS: u64 = 1 << 30; // the default of `OCCMAP_MAX_CELLS`

/// What OctoMap itself would report for a tree.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BtInfo {
    /// The tree type (`OcTree`).
    pub id: String,
    /// Edge of a leaf at full depth (metres).
    pub resolution: f64,
    /// Nodes in the tree (OctoMap's `size()`): root, inner nodes and leaves.
    pub nodes: u64,
    /// Nodes with children.
    pub inner_nodes: u64,
    /// Occupied leaves, at any depth.
    pub occupied_leaves: u64,
    /// Free leaves, at any depth.
    pub free_leaves: u64,
    /// Sum of the occupied leaves' volumes, `(res * 2^(16-depth))^3`.
    pub occupied_volume_m3: f64,
    /// Sum of the free leaves' volumes.
    pub free_volume_m3: f64,
    /// Cells at `resolution` the leaves cover (what a map read from it holds).
    pub occupied_cells: u64,
    /// Free cells at `resolution` the leaves cover.
    pub free_cells: u64,
    /// Leaves per depth, 0..=16.
    pub leaves_per_depth: Vec<u64>,
    /// Metric bounds of the known leaves (min corner, max corner).
    pub bounds_min: Option<[f64; 3]>,
    /// Max corner of the known leaves (metres).
    pub bounds_max: Option<[f64; 3]>,
}

/// A `.bt` file as read: its facts and its leaves.
#[derive(Clone, Debug)]
pub struct BtTree {
    /// OctoMap's counts and extent.
    pub info: BtInfo,
    /// Every leaf.
    pub leaves: Vec<Leaf>,
}

/// True when `bytes` start like a `.bt` file.
pub fn is_bt(bytes: &[u8]) -> bool {
    bytes.starts_with(FILE_HEADER.as_bytes())
}

/// Reads a `.bt` file.
pub fn read_bt(path: &Path) -> Result<BtTree> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_bt(&bytes, path)
}

/// Parses the bytes of a `.bt` file (`path` for messages): the header, the
/// tree's leaves, then OctoMap's counts of them.
pub fn decode_bt(bytes: &[u8], path: &Path) -> Result<BtTree> {
    let h = read::header(bytes, path, FILE_HEADER, ".bt")?;
    let (leaves, nodes, inner_nodes) = read_nodes(bytes, path, &h)?;
    let info = summarize(h.id, h.res, nodes, inner_nodes, &leaves);
    Ok(BtTree { info, leaves })
}

/// The tree's leaves, depth first, with the counts of all nodes and of
/// inner nodes. A node's record is the two-bit codes of its eight children.
fn read_nodes(bytes: &[u8], path: &Path, h: &read::Header) -> Result<(Vec<Leaf>, u64, u64)> {
    let mut walk = Walk::new(bytes, path, h);
    let mut leaves = Vec::new();
    let mut inner_nodes = 0;
    // Depth-first with an explicit stack: (key of the node, its depth).
    let mut stack = Vec::new();
    if h.size > 0 {
        walk.count(1, h.data_start)?;
        inner_nodes = 1;
        stack.push(([0u32; 3], 0u32));
    }
    while let Some((key, depth)) = stack.pop() {
        let (node_at, record) = walk.record(2)?;
        let codes = u16::from_le_bytes([record[0], record[1]]);
        if depth >= TREE_DEPTH {
            return Err(walk.bad_node(
                node_at,
                &format!("is deeper than the tree's {TREE_DEPTH} levels"),
            ));
        }
        let mut inner = Vec::new();
        let mut children = 0;
        for i in 0..8u32 {
            let code = (codes >> (2 * i)) & 3;
            if code == 0 {
                continue;
            }
            children += 1;
            let child = read::child_key(key, depth, i);
            if code == 3 {
                inner_nodes += 1;
                inner.push((child, depth + 1));
            } else {
                leaves.push(Leaf {
                    key: child,
                    depth: (depth + 1) as u8,
                    occupied: code == OCC_CODE as u16,
                });
            }
        }
        if codes == 0 {
            // OctoMap would make this "inner" node a leaf of no value.
            return Err(Error::input(
                path,
                0,
                "data",
                format!("inner node at byte {node_at} has no children (corrupt tree)"),
            ));
        }
        // Visit children in order: push in reverse.
        stack.extend(inner.into_iter().rev());
        walk.count(children, node_at)?;
    }
    let nodes = walk.finish()?;
    Ok((leaves, nodes, inner_nodes))
}

/// What OctoMap would report for a tree of these leaves.
fn summarize(id: String, res: f64, nodes: u64, inner_nodes: u64, leaves: &[Leaf]) -> BtInfo {
    let mut info = BtInfo {
        id,
        resolution: res,
        nodes,
        inner_nodes,
        occupied_leaves: 0,
        free_leaves: 0,
        occupied_volume_m3: 0.0,
        free_volume_m3: 0.0,
        occupied_cells: 0,
        free_cells: 0,
        leaves_per_depth: vec![0; TREE_DEPTH as usize + 1],
        bounds_min: None,
        bounds_max: None,
    };
    let mut lo = [u32::MAX; 3];
    let mut hi = [0u32; 3];
    for l in leaves {
        let edge = l.edge() as f64;
        let vol = (res * edge).powi(3);
        let cells = 1u64 << (3 * (TREE_DEPTH - l.depth as u32));
        info.leaves_per_depth[l.depth as usize] += 1;
        if l.occupied {
            info.occupied_leaves += 1;
            info.occupied_volume_m3 += vol;
            info.occupied_cells += cells;
        } else {
            info.free_leaves += 1;
            info.free_volume_m3 += vol;
            info.free_cells += cells;
        }
        for a in 0..3 {
            lo[a] = lo[a].min(l.key[a]);
            hi[a] = hi[a].max(l.key[a] + l.edge());
        }
    }
    if !leaves.is_empty() {
        let m = |k: u32| (k as f64 - KEY_OFFSET as f64) * res;
        info.bounds_min = Some(lo.map(m));
        info.bounds_max = Some(hi.map(m));
    }
    info
}

/// The occmap config a `.bt` map gets: 3D at the file's resolution, OctoMap's
/// defaults for everything else.
pub fn config_for(res: f64) -> MapConfig {
    MapConfig::new_3d(res)
}

impl BtTree {
    /// True when the leaves cover few enough cells to expand into a map
    /// (the `OCCMAP_MAX_CELLS` limit).
    pub fn expands(&self) -> bool {
        self.info
            .occupied_cells
            .checked_add(self.info.free_cells)
            .is_some_and(|n| n <= Limit::Cells.value())
    }

    /// Expands every leaf into cells at the tree's resolution. Refuses trees
    /// whose leaves cover more than the cell limit (see [`BtTree::expands`]).
    pub fn to_map(&self, path: &Path) -> Result<Map> {
        let config = config_for(self.info.resolution);
        config
            .validate()
            .map_err(|e| Error::input(path, 0, "res", format!("not usable as a map: {e}")))?;
        if !self.expands() {
            let total = self
                .info
                .occupied_cells
                .saturating_add(self.info.free_cells);
            return Err(Error::input(
                path,
                0,
                "",
                format!(
                    "the tree's leaves cover {total} cells, more than a map read from a .bt may hold; \
                     `occmap info` still reports the tree; {}",
                    Limit::Cells.hint()
                ),
            ));
        }
        let f = config.fixed();
        let mut map = Map::new(config);
        map.try_reserve_bricks(bricks_of(&map, self.leaves.iter().copied()))?;
        for l in &self.leaves {
            let v = if l.occupied { f.l_max } else { f.l_min };
            fill_leaf(&mut map, l, v);
        }
        Ok(map)
    }
}

/// Reads a `.bt` into a map.
pub fn read_bt_map(path: &Path) -> Result<Map> {
    read_bt(path)?.to_map(path)
}

/// Child codes as numbers `(byte >> 2i) & 3`. OctoMap's comments write the
/// pair as (bit 2i, bit 2i+1), so its "01 occupied" is the value 2 here.
const UNKNOWN_CODE: u8 = 0;
const FREE_CODE: u8 = 1;
const OCC_CODE: u8 = 2;
const INNER_CODE: u8 = 3;

/// `.bt` nodes: a leaf is occupied or free, and an inner node's record is the
/// two-bit codes of its eight children. A cell is occupied above
/// `l_occupied` (the map's threshold, as [`Map::state_of_value`] reads it).
struct BtFormat {
    l_occupied: i32,
}

impl TreeFormat for BtFormat {
    type Leaf = u8;
    const INNER_LEN: usize = 2;

    fn leaf(&self, value: i32) -> u8 {
        if value > self.l_occupied {
            OCC_CODE
        } else {
            FREE_CODE
        }
    }

    fn inner(&self, _: &Children<u8>) -> u8 {
        INNER_CODE
    }

    fn write_inner<W: Write + ?Sized>(
        &self,
        _: u8,
        children: &Children<u8>,
        out: &mut W,
    ) -> std::io::Result<()> {
        let mut bytes = [0u8; 2];
        for (i, c) in children.iter().enumerate() {
            let code = match c {
                None => UNKNOWN_CODE,
                Some(Node::Leaf(code)) => *code,
                Some(Node::Inner(_)) => INNER_CODE,
            };
            bytes[i / 4] |= code << (2 * (i % 4));
        }
        out.write_all(&bytes)
    }

    fn write_leaf<W: Write + ?Sized>(&self, _: u8, _: &mut W) -> std::io::Result<()> {
        Ok(())
    }
}

/// The tree OctoMap would write after `toMaxLikelihood()` and `prune()`:
/// every known cell an occupied or free leaf at depth 16, and eight equal
/// leaf siblings merged into their parent, level by level. A 2D map becomes
/// a one-cell-thick tree at z in [0, res).
fn bt_tree(map: &Map) -> Result<Tree<'_, BtFormat>> {
    let l_occupied = map.config.fixed().l_occupied;
    Tree::new(map, BtFormat { l_occupied }, "map for .bt")
}

/// Encodes a map as a `.bt` file's bytes (see [`write_bt`]).
pub fn encode_bt(map: &Map) -> Result<Vec<u8>> {
    Ok(bt_tree(map)?.encode(FILE_HEADER))
}

/// Writes `map` as an OctoMap `.bt`, atomically.
/// The tree is streamed to the file as it is walked, so memory stays the
/// map's.
pub fn write_bt(map: &Map, path: &Path) -> Result<()> {
    bt_tree(map)?.write_file(FILE_HEADER, path)
}
