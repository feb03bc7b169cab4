// Long: the reader, the writer and the tree expansion of one format, kept beside each other
// because they must agree.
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
//! `.bt` keeps only max-likelihood states, so cells read back as the clamping
//! bounds (occupied = `l_max`, free = `l_min`), as OctoMap's reader does.

use super::header::HeaderLines;
use super::octree::{Children, Node, Tree, TreeFormat};
use crate::config::MapConfig;
use crate::error::{Error, Result};
use crate::limits::Limit;
use crate::map::Map;
use std::io::Write;
use std::path::Path;

/// The first line of every `.bt` file.
pub const FILE_HEADER: &str = "# Octomap OcTree binary file";
/// OctoMap's tree depth: keys have 16 bits per axis.
pub const TREE_DEPTH: u32 = 16;
/// OctoMap key of occmap cell 0.
pub const KEY_OFFSET: i32 = 1 << (TREE_DEPTH - 1);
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

/// Parses the header the way OctoMap's `readHeader` does: keyword lines
/// `id`, `size`, `res` in any order, `#` comments, until `data`. `first` is
/// the first line (`.bt` and `.ot` differ only there), `ext` names the kind.
pub(crate) fn decode_header(
    bytes: &[u8],
    path: &Path,
    first: &str,
    ext: &str,
) -> Result<(String, u64, f64, usize)> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let mut lines = HeaderLines::new(bytes);
    let (mut id, mut size, mut res) = (None, None, None);
    loop {
        let Some(l) = lines.next_line() else {
            return Err(err(
                lines.number(),
                "data",
                format!(
                    "header ends at byte {} without a `data` line",
                    lines.offset()
                ),
            ));
        };
        let line_no = l.number;
        let Ok(line) = std::str::from_utf8(l.bytes) else {
            return Err(err(
                line_no,
                "",
                format!(
                    "header line at byte {} is not text (a binary file, or the header is cut off)",
                    l.start
                ),
            ));
        };
        let line = line.trim();
        if line_no == 1 {
            if !line.starts_with(first) {
                return Err(err(
                    1,
                    "",
                    format!("not an OctoMap {ext} file (first line must start with `{first}`)"),
                ));
            }
            continue;
        }
        let mut t = line.split_whitespace();
        match t.next() {
            None => {}
            Some(c) if c.starts_with('#') => {}
            Some("data") => break,
            Some("id") => id = t.next().map(str::to_string),
            Some("size") => {
                let v = t.next().unwrap_or("");
                size = Some(
                    v.parse::<u64>()
                        .map_err(|_| err(line_no, "size", format!("`{v}` is not a node count")))?,
                );
            }
            Some("res") => {
                let v = t.next().unwrap_or("");
                let r = v.parse::<f64>().ok().filter(|r| r.is_finite() && *r > 0.0);
                res = Some(r.ok_or_else(|| {
                    err(
                        line_no,
                        "res",
                        format!("`{v}` is not a resolution (finite metres > 0)"),
                    )
                })?);
            }
            // OctoMap warns about unknown keywords and goes on.
            Some(_) => {}
        }
    }
    let id = id.ok_or_else(|| err(0, "id", "header has no `id` line".into()))?;
    if id != "OcTree" {
        return Err(err(
            0,
            "id",
            format!("tree type `{id}` is not supported (only `OcTree` {ext} files)"),
        ));
    }
    let size = size.ok_or_else(|| err(0, "size", "header has no `size` line".into()))?;
    let res = res.ok_or_else(|| err(0, "res", "header has no `res` line".into()))?;
    Ok((id, size, res, lines.offset()))
}

/// Parses the bytes of a `.bt` file (`path` for messages).
pub fn decode_bt(bytes: &[u8], path: &Path) -> Result<BtTree> {
    let (id, size, res, data_start) = decode_header(bytes, path, FILE_HEADER, ".bt")?;
    let err = |field: &str, reason: String| Error::input(path, 0, field, reason);
    let mut info = BtInfo {
        id,
        resolution: res,
        nodes: 0,
        inner_nodes: 0,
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
    let mut leaves = Vec::new();
    let mut pos = data_start;
    if size > 0 {
        info.nodes = 1;
        info.inner_nodes = 1;
        // Depth-first with an explicit stack: (key of the node, its depth).
        let mut stack = vec![([0u32; 3], 0u32)];
        while let Some((key, depth)) = stack.pop() {
            if pos + 2 > bytes.len() {
                return Err(err(
                    "data",
                    format!(
                        "tree data is truncated at byte {pos} after {} of {size} nodes \
                         (the size field or the file is wrong)",
                        info.nodes
                    ),
                ));
            }
            let codes = u16::from_le_bytes([bytes[pos], bytes[pos + 1]]);
            let node_at = pos;
            pos += 2;
            if depth >= TREE_DEPTH {
                return Err(err(
                    "data",
                    format!("node at byte {node_at} is deeper than the tree's {TREE_DEPTH} levels"),
                ));
            }
            let half = 1u32 << (TREE_DEPTH - depth - 1);
            let mut inner = Vec::new();
            for i in 0..8u32 {
                let code = (codes >> (2 * i)) & 3;
                if code == 0 {
                    continue;
                }
                info.nodes += 1;
                let child = [
                    key[0] + (i & 1) * half,
                    key[1] + ((i >> 1) & 1) * half,
                    key[2] + ((i >> 2) & 1) * half,
                ];
                if code == 3 {
                    info.inner_nodes += 1;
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
                return Err(err(
                    "data",
                    format!("inner node at byte {node_at} has no children (corrupt tree)"),
                ));
            }
            // Visit children in order: push in reverse.
            stack.extend(inner.into_iter().rev());
            if info.nodes > size {
                return Err(err(
                    "size",
                    format!(
                        "the tree holds more nodes than its size field ({size}) says \
                         (reading node at byte {node_at})"
                    ),
                ));
            }
        }
    }
    if info.nodes != size {
        return Err(err(
            "size",
            format!(
                "size field says {size} nodes but the tree data holds {}",
                info.nodes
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
    let mut lo = [u32::MAX; 3];
    let mut hi = [0u32; 3];
    for l in &leaves {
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
    Ok(BtTree { info, leaves })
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

    fn write_inner(
        &self,
        _: u8,
        children: &Children<u8>,
        out: &mut dyn Write,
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

    fn write_leaf(&self, _: u8, _: &mut dyn Write) -> std::io::Result<()> {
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
