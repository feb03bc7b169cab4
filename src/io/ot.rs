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

use super::bt::{bricks_of, decode_header, fill_leaf, Leaf, KEY_OFFSET, TREE_DEPTH};
use crate::error::{Error, Result};
use crate::fixed;
use crate::limits::Limit;
use crate::map::Map;
use std::collections::HashMap;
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

/// Parses the bytes of an `.ot` file (`path` for messages).
pub fn decode_ot(bytes: &[u8], path: &Path) -> Result<OtTree> {
    let (_, size, res, data_start) = decode_header(bytes, path, FILE_HEADER, ".ot")?;
    let err = |field: &str, reason: String| Error::input(path, 0, field, reason);
    let mut t = OtTree {
        resolution: res,
        nodes: 0,
        inner_nodes: 0,
        leaves: Vec::new(),
    };
    let mut pos = data_start;
    // Depth first with an explicit stack: (key of the node's min corner, depth).
    let mut stack = if size > 0 {
        vec![([0u32; 3], 0u32)]
    } else {
        Vec::new()
    };
    while let Some((key, depth)) = stack.pop() {
        if pos + 5 > bytes.len() {
            return Err(err(
                "data",
                format!(
                    "tree data is truncated at byte {pos} after {} of {size} nodes \
                     (the size field or the file is wrong)",
                    t.nodes
                ),
            ));
        }
        let value = f32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap());
        let children = bytes[pos + 4];
        let node_at = pos;
        pos += 5;
        t.nodes += 1;
        if t.nodes > size {
            return Err(err(
                "size",
                format!(
                    "the tree holds more nodes than its size field ({size}) says \
                     (reading node at byte {node_at})"
                ),
            ));
        }
        if !(value.is_finite() && value.abs() <= MAX_LOG_ODDS) {
            return Err(err(
                "data",
                format!("node at byte {node_at} holds log-odds {value}, not a finite value within ±{MAX_LOG_ODDS}"),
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
            return Err(err(
                "data",
                format!("node at byte {node_at} has children below the tree's {TREE_DEPTH} levels"),
            ));
        }
        t.inner_nodes += 1;
        let half = 1u32 << (TREE_DEPTH - depth - 1);
        // Visit children in order: push in reverse.
        for i in (0..8u32).rev() {
            if children & (1 << i) != 0 {
                let child = [
                    key[0] + (i & 1) * half,
                    key[1] + ((i >> 1) & 1) * half,
                    key[2] + ((i >> 2) & 1) * half,
                ];
                stack.push((child, depth + 1));
            }
        }
    }
    if t.nodes != size {
        return Err(err(
            "size",
            format!(
                "size field says {size} nodes but the tree data holds {}",
                t.nodes
            ),
        ));
    }
    if pos != bytes.len() {
        return Err(err(
            "data",
            format!(
                "{} unexpected bytes at byte {pos} after the tree's {size} nodes \
                 (the size field or the file is wrong)",
                bytes.len() - pos
            ),
        ));
    }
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

#[derive(Clone, Copy, Debug, PartialEq)]
enum Node {
    Leaf(f32),
    Inner(f32),
}

impl Node {
    fn value(self) -> f32 {
        match self {
            Node::Leaf(v) | Node::Inner(v) => v,
        }
    }
}

/// Encodes a map as OctoMap writes a pruned `OcTree`: every known cell is a
/// leaf at depth 16 with its log-odds; eight leaf siblings of equal value
/// merge into their parent (`prune()`), and an inner node holds the largest
/// of its children's values. A 2D map is a one-cell-thick tree.
pub fn encode_ot(map: &Map) -> Result<Vec<u8>> {
    let depth = TREE_DEPTH as usize;
    let mut level: HashMap<[u32; 3], Node> = HashMap::new();
    for (c, v) in map.known_cells() {
        let mut key = [0u32; 3];
        for a in 0..3 {
            let k = c[a] as i64 + KEY_OFFSET as i64;
            if !(0..(1i64 << TREE_DEPTH)).contains(&k) {
                return Err(Error::Invalid {
                    what: "map for .ot",
                    reason: format!(
                        "cell {c:?} lies outside OctoMap's key range (cells -32768..32767 per axis)"
                    ),
                });
            }
            key[a] = k as u32;
        }
        level.insert(key, Node::Leaf(fixed::to_nats(v) as f32));
    }
    // children[d]: the children of each inner node at depth d.
    let mut children: Vec<HashMap<[u32; 3], [Option<Node>; 8]>> = vec![HashMap::new(); depth];
    for d in (0..depth).rev() {
        let mut parents: HashMap<[u32; 3], [Option<Node>; 8]> = HashMap::new();
        for (key, node) in level {
            parents.entry(key.map(|k| k >> 1)).or_insert([None; 8])[child_index(key)] = Some(node);
        }
        level = HashMap::with_capacity(parents.len());
        for (key, ch) in parents {
            let first = ch[0];
            let collapsible =
                matches!(first, Some(Node::Leaf(_))) && ch.iter().all(|c| *c == first);
            let node = if collapsible {
                first.unwrap()
            } else {
                let max = ch
                    .iter()
                    .flatten()
                    .map(|n| n.value())
                    .fold(f32::NEG_INFINITY, f32::max);
                children[d].insert(key, ch);
                Node::Inner(max)
            };
            level.insert(key, node);
        }
    }
    let mut data = Vec::new();
    let mut nodes = 0u64;
    if let Some(root) = level.get(&[0, 0, 0]) {
        write_node(&children, 0, [0, 0, 0], *root, &mut data, &mut nodes);
    }
    let mut out = format!(
        "{FILE_HEADER}\n# (feel free to add / change comments, but leave the first line as it is!)\n#\n\
         # written by occmap {}\nid OcTree\nsize {nodes}\nres {}\ndata\n",
        env!("CARGO_PKG_VERSION"),
        map.config.resolution
    )
    .into_bytes();
    out.extend_from_slice(&data);
    Ok(out)
}

/// A node and (for an inner node) its subtree, as `writeNodesRecurs` does.
fn write_node(
    children: &[HashMap<[u32; 3], [Option<Node>; 8]>],
    depth: usize,
    key: [u32; 3],
    node: Node,
    out: &mut Vec<u8>,
    nodes: &mut u64,
) {
    *nodes += 1;
    out.extend_from_slice(&node.value().to_le_bytes());
    let Node::Inner(_) = node else {
        out.push(0);
        return;
    };
    let ch = &children[depth][&key];
    let mask = (0..8)
        .filter(|&i| ch[i].is_some())
        .fold(0u8, |m, i| m | 1 << i);
    out.push(mask);
    for (i, c) in ch.iter().enumerate() {
        if let Some(c) = c {
            let i = i as u32;
            let child = [
                (key[0] << 1) | (i & 1),
                (key[1] << 1) | ((i >> 1) & 1),
                (key[2] << 1) | ((i >> 2) & 1),
            ];
            write_node(children, depth + 1, child, *c, out, nodes);
        }
    }
}

/// The index of a node among its siblings: the low bit of each axis' key.
fn child_index(key: [u32; 3]) -> usize {
    ((key[0] & 1) | ((key[1] & 1) << 1) | ((key[2] & 1) << 2)) as usize
}

/// Writes `map` as an OctoMap `.ot`, atomically.
pub fn write_ot(map: &Map, path: &Path) -> Result<()> {
    super::write_atomic(path, &encode_ot(map)?)
}
