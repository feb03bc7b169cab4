//! Writing OctoMap trees (`.bt`, `.ot`) straight from the brick map.
//!
//! OctoMap writes a pruned tree depth first, children in the order
//! `i = x | y << 1 | z << 2`: the Morton order of the keys. A brick is an
//! aligned block of cells, so it lies inside one aligned cube of the tree (a
//! subtree at depth `16 - log2(largest brick edge)`). Sorting the bricks by
//! their cube's Morton code puts every subtree's bricks in one run, and the
//! tree can be walked from the sorted bricks with no per-cell table.
//!
//! First each cube's subtree is pruned and its records made, cubes in
//! parallel; those records (a few bytes per node of the pruned tree) are
//! kept, with the node count the header needs before the data. Then the
//! levels above the cubes are walked and streamed out with the cubes'
//! records in between. A node's children are summarised before it is
//! written, since its record names them.

use super::morton::MortonBrick;
use super::node::{merge, Node, Scratch, Summary, TreeFormat};
use super::{KEY_OFFSET, TREE_DEPTH};
use crate::engine::fixed::UNKNOWN;
use crate::engine::key::CellKey;
use crate::error::{Error, Result};
use crate::map::Map;
use crate::progress::Delayed;
use rayon::prelude::*;
use std::io::Write;
use std::path::Path;

/// One brick inside its cube: its slot and the key of its min corner
/// relative to the cube's.
#[derive(Clone, Copy)]
struct Placed {
    morton: u64,
    slot: u32,
    local: [u32; 3],
}

/// The bricks of one cube (a run of `placed`) and the cube's summary.
struct Cube<L> {
    morton: u64,
    start: usize,
    end: usize,
    summary: Summary<L>,
    /// The records of the cube's subtree: the bottom levels of the file,
    /// a fraction of the map's memory (a few bytes per node of the pruned
    /// tree, against a few bytes per cell).
    records: Vec<u8>,
}

/// A map laid out as an OctoMap tree, ready to count and write.
pub(crate) struct Tree<'a, F: TreeFormat> {
    map: &'a Map,
    format: F,
    /// Depth of the cubes in the tree.
    cube_depth: u32,
    placed: Vec<Placed>,
    cubes: Vec<Cube<F::Leaf>>,
    /// The Morton order of a brick's cells, when bricks are cubes.
    morton: Option<MortonBrick>,
    root: Summary<F::Leaf>,
}

impl<'a, F: TreeFormat> Tree<'a, F> {
    /// Lays out `map`; `what` names the file kind in the error for a known
    /// cell outside OctoMap's key range.
    pub(crate) fn new(map: &'a Map, format: F, what: &'static str) -> Result<Self> {
        let shape = map.shape;
        let cube_log2 = *shape.log2.iter().max().unwrap_or(&0);
        let cube_depth = TREE_DEPTH - cube_log2;
        let key_range = 0..(1i64 << TREE_DEPTH);
        let mut placed = Vec::with_capacity(map.index().len());
        for (slot, (brick, cells)) in map.bricks().enumerate() {
            let min = [0, 1, 2].map(|a| ((brick[a] as i64) << shape.log2[a]) + KEY_OFFSET as i64);
            // Brick edges divide 2^15, so a brick is wholly inside the key
            // range or wholly outside it.
            if !min.iter().all(|k| key_range.contains(k)) {
                if let Some(i) = cells.iter().position(|&v| v != UNKNOWN) {
                    return Err(out_of_range(map, shape.cell_at(brick, i), what));
                }
                continue;
            }
            let cube = min.map(|k| (k as u64) >> cube_log2);
            placed.push(Placed {
                morton: morton(cube),
                slot: slot as u32,
                local: min.map(|k| (k as u64 & ((1 << cube_log2) - 1)) as u32),
            });
        }
        placed.sort_unstable_by_key(|p| p.morton);
        let mut tree = Tree {
            map,
            format,
            cube_depth,
            placed,
            cubes: Vec::new(),
            morton: MortonBrick::new(shape.log2),
            root: (None, 0),
        };
        let mut start = 0;
        while start < tree.placed.len() {
            let m = tree.placed[start].morton;
            let end = start + tree.placed[start..].partition_point(|p| p.morton == m);
            tree.cubes.push(Cube {
                morton: m,
                start,
                end,
                summary: (None, 0),
                records: Vec::new(),
            });
            start = end;
        }
        let made: Vec<_> = tree
            .cubes
            .par_iter()
            .map_init(Scratch::default, |s, c| {
                let summary = tree.emit_cube(c, s);
                (summary, s.records.as_slice().to_vec())
            })
            .collect();
        for (c, (summary, records)) in tree.cubes.iter_mut().zip(made) {
            c.summary = summary;
            c.records = records;
        }
        tree.root = tree.summarise_upper(0, tree.cubes.len(), 0);
        Ok(tree)
    }

    /// The file: OctoMap's header (`first` is its first line, which tells
    /// `.bt` from `.ot`), then the nodes.
    pub(crate) fn encode(&self, first: &str) -> Vec<u8> {
        let mut out = self.header(first).into_bytes();
        self.write(&mut out).expect("writing to a Vec cannot fail");
        out
    }

    /// Writes the file to `path` atomically, the nodes streamed as they are
    /// walked, so memory stays the map's.
    pub(crate) fn write_file(&self, first: &str, path: &Path) -> Result<()> {
        let header = self.header(first);
        crate::io::write_atomic_with(path, &mut |w| {
            let mut w = std::io::BufWriter::with_capacity(1 << 20, w);
            w.write_all(header.as_bytes())?;
            self.write(&mut w)?;
            w.flush()
        })
    }

    fn header(&self, first: &str) -> String {
        format!(
            "{first}\n# (feel free to add / change comments, but leave the first line as it is!)\n#\n\
             # written by occmap {}\nid OcTree\nsize {}\nres {}\ndata\n",
            env!("CARGO_PKG_VERSION"),
            self.nodes(),
            self.map.config.resolution
        )
    }

    /// Nodes in the pruned tree: the root, inner nodes and leaves.
    pub(crate) fn nodes(&self) -> u64 {
        self.root.1
    }

    /// The tree's nodes, depth first (the file's `data` section).
    /// Past a second, a bar counts the cubes written.
    pub(crate) fn write(&self, out: &mut dyn Write) -> std::io::Result<()> {
        let mut bar = Delayed::new(self.cubes.len() as u64, "the tree");
        match self.root.0 {
            None => Ok(()),
            Some(Node::Leaf(l)) => self.format.write_leaf(l, out),
            Some(Node::Inner(_)) => self.write_upper(0, self.cubes.len(), 0, out, &mut bar),
        }
    }

    /// Index (0..8) of the child at `depth + 1` (of a node at `depth`
    /// above the cubes) holding the cube with Morton code `m`.
    fn child_of(&self, m: u64, depth: u32) -> usize {
        (m >> (3 * (self.cube_depth - 1 - depth)) & 7) as usize
    }

    /// The runs of cubes `lo..hi` (a node at `depth` above the cubes) that
    /// fall in each of its children: the cubes are in Morton order, so each
    /// child's run follows the one before.
    fn split(&self, lo: usize, hi: usize, depth: u32) -> [(usize, usize); 8] {
        let mut at = lo;
        std::array::from_fn(|i| {
            let start = at;
            at += self.cubes[at..hi].partition_point(|c| self.child_of(c.morton, depth) <= i);
            (start, at)
        })
    }

    fn summarise_upper(&self, lo: usize, hi: usize, depth: u32) -> Summary<F::Leaf> {
        if lo == hi {
            return (None, 0);
        }
        if depth == self.cube_depth {
            return self.cubes[lo].summary;
        }
        let runs = self.split(lo, hi, depth);
        self.merge(runs.map(|(a, b)| self.summarise_upper(a, b, depth + 1)))
    }

    /// Writes the inner node at `depth` over cubes `lo..hi` and its subtree;
    /// `scratch` holds one cube's records at a time.
    fn write_upper(
        &self,
        lo: usize,
        hi: usize,
        depth: u32,
        out: &mut dyn Write,
        bar: &mut Delayed,
    ) -> std::io::Result<()> {
        if depth == self.cube_depth {
            bar.inc();
            return out.write_all(&self.cubes[lo].records);
        }
        let runs = self.split(lo, hi, depth);
        let children = runs.map(|(a, b)| self.summarise_upper(a, b, depth + 1).0);
        self.format
            .write_inner(self.format.inner(&children), &children, out)?;
        for (&(a, b), child) in runs.iter().zip(children) {
            match child {
                None => {}
                Some(Node::Leaf(l)) => self.format.write_leaf(l, out)?,
                Some(Node::Inner(_)) => self.write_upper(a, b, depth + 1, out, bar)?,
            }
        }
        Ok(())
    }

    /// The records of a cube's subtree into `scratch.records`, and its
    /// summary. A cube of one brick (every 3D cube, and 2D ones at z = 0)
    /// is summarised level by level over the brick's cells; others walk
    /// the cube node by node.
    fn emit_cube(&self, cube: &Cube<F::Leaf>, scratch: &mut Scratch<F::Leaf>) -> Summary<F::Leaf> {
        scratch.records.clear();
        if let Some(m) = &self.morton {
            let cpb = self.map.shape.cells_per_brick();
            let slot = self.placed[cube.start].slot as usize;
            let cells = &self.map.cells()[slot * cpb..][..cpb];
            return m.emit(&self.format, cells, scratch);
        }
        if cube.end - cube.start != 1 {
            return self.emit_local(cube, self.cube_depth, [0; 3], &mut scratch.records);
        }
        let p = self.placed[cube.start];
        let top = self.summarise_brick(p, &mut scratch.levels);
        let summary = scratch.levels[top][0];
        match summary.0 {
            Some(Node::Inner(_)) => {
                self.emit_brick(p, top, [0; 3], &scratch.levels, &mut scratch.records)
            }
            Some(Node::Leaf(l)) => self.format.write_leaf(l, &mut scratch.records),
            None => Ok(()),
        }
        .expect("writing to a Vec");
        summary
    }

    /// Nodes per axis at `level` (edge 2^level cells) over a brick's box.
    fn level_dims(&self, level: usize) -> [usize; 3] {
        self.map
            .shape
            .log2
            .map(|b| 1 << (b as usize).saturating_sub(level))
    }

    /// Fills `levels[j]` with the summary of every node of edge 2^j over
    /// the brick (x fastest), from its cells (j = 0) to its cube (the last
    /// level, returned).
    fn summarise_brick(&self, p: Placed, levels: &mut Vec<Vec<Summary<F::Leaf>>>) -> usize {
        let top = (TREE_DEPTH - self.cube_depth) as usize;
        levels.resize_with(top + 1, Vec::new);
        let cpb = self.map.shape.cells_per_brick();
        let cells = &self.map.cells()[p.slot as usize * cpb..][..cpb];
        levels[0].clear();
        levels[0].extend(cells.iter().map(|&v| {
            if v == UNKNOWN {
                (None, 0)
            } else {
                (Some(Node::Leaf(self.format.leaf(v))), 1)
            }
        }));
        for j in 1..=top {
            let (below, rest) = levels.split_at_mut(j);
            let (below, this) = (&below[j - 1], &mut rest[0]);
            let d = self.level_dims(j);
            this.clear();
            for i in 0..d[0] * d[1] * d[2] {
                let at = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
                this.push(self.merge(std::array::from_fn(|t| {
                    self.brick_child(p, j, at, t)
                        .map_or((None, 0), |c| below[c])
                })));
            }
        }
        top
    }

    /// The index in level `j - 1` of child `t` of the node at `at` in level
    /// `j`, or None where the child lies outside the brick (a thin axis).
    fn brick_child(&self, p: Placed, j: usize, at: [usize; 3], t: usize) -> Option<usize> {
        let d = self.level_dims(j - 1);
        let mut c = [0usize; 3];
        for a in 0..3 {
            let bit = (t >> a) & 1;
            if j > self.map.shape.log2[a] as usize {
                // One node spans the brick on this axis: the child on the
                // brick's side holds it, the other is outside.
                if bit != (p.local[a] as usize >> (j - 1)) & 1 {
                    return None;
                }
            } else {
                c[a] = 2 * at[a] + bit;
            }
        }
        Some(c[0] + d[0] * (c[1] + d[1] * c[2]))
    }

    /// Writes the inner node at `at` in level `j` of a one-brick cube and
    /// its subtree, from the summaries of [`Tree::summarise_brick`].
    fn emit_brick(
        &self,
        p: Placed,
        j: usize,
        at: [usize; 3],
        levels: &[Vec<Summary<F::Leaf>>],
        out: &mut Vec<u8>,
    ) -> std::io::Result<()> {
        let d = self.level_dims(j - 1);
        let index: [Option<usize>; 8] = std::array::from_fn(|t| self.brick_child(p, j, at, t));
        let children = index.map(|c| c.and_then(|c| levels[j - 1][c].0));
        let own = match levels[j]
            [at[0] + self.level_dims(j)[0] * (at[1] + self.level_dims(j)[1] * at[2])]
            .0
        {
            Some(Node::Inner(own)) => own,
            _ => unreachable!("emit_brick is called on inner nodes"),
        };
        self.format.write_inner(own, &children, out)?;
        for (c, child) in index.iter().zip(children) {
            match child {
                None => {}
                Some(Node::Leaf(l)) => self.format.write_leaf(l, out)?,
                Some(Node::Inner(_)) => {
                    let c = c.expect("a child that exists has an index");
                    let at = [c % d[0], (c / d[0]) % d[1], c / (d[0] * d[1])];
                    self.emit_brick(p, j - 1, at, levels, out)?
                }
            }
        }
        Ok(())
    }

    /// The child of a node inside a cube: its min corner relative to the cube.
    fn local_child(&self, depth: u32, origin: [u32; 3], i: usize) -> [u32; 3] {
        let half = 1u32 << (TREE_DEPTH - depth - 1);
        [0, 1, 2].map(|a| origin[a] + ((i as u32 >> a) & 1) * half)
    }

    /// Appends the records of the subtree at `depth` with min corner
    /// `origin` (cube-relative) to `out`, and returns its summary. A node's
    /// record is reserved before its children's and filled in after them;
    /// when the children merge into a leaf, what they wrote is taken back.
    fn emit_local(
        &self,
        cube: &Cube<F::Leaf>,
        depth: u32,
        origin: [u32; 3],
        out: &mut Vec<u8>,
    ) -> Summary<F::Leaf> {
        if depth == TREE_DEPTH {
            let Some(v) = self.cell(cube, origin) else {
                return (None, 0);
            };
            let leaf = self.format.leaf(v);
            self.format.write_leaf(leaf, out).expect("writing to a Vec");
            return (Some(Node::Leaf(leaf)), 1);
        }
        if !self.touches(cube, depth, origin) {
            return (None, 0);
        }
        let at = out.len();
        out.resize(at + F::INNER_LEN, 0);
        let children: [Summary<F::Leaf>; 8] = std::array::from_fn(|i| {
            self.emit_local(cube, depth + 1, self.local_child(depth, origin, i), out)
        });
        let roots = children.map(|c| c.0);
        let merged = self.merge(children);
        match merged.0 {
            None => out.truncate(at),
            Some(Node::Leaf(l)) => {
                out.truncate(at);
                self.format.write_leaf(l, out).expect("writing to a Vec");
            }
            Some(Node::Inner(own)) => {
                let mut record = &mut out[at..at + F::INNER_LEN];
                self.format
                    .write_inner(own, &roots, &mut record)
                    .expect("the record's length is INNER_LEN");
            }
        }
        merged
    }

    /// Eight children's summaries into their parent's: a leaf when all eight
    /// are equal leaves (OctoMap's `prune`), otherwise an inner node.
    fn merge(&self, children: [Summary<F::Leaf>; 8]) -> Summary<F::Leaf> {
        merge(&self.format, children)
    }

    /// True when some brick of `cube` overlaps the node at `depth` with min
    /// corner `origin` (cube-relative).
    fn touches(&self, cube: &Cube<F::Leaf>, depth: u32, origin: [u32; 3]) -> bool {
        let edge = 1u32 << (TREE_DEPTH - depth);
        let log2 = self.map.shape.log2;
        self.placed[cube.start..cube.end].iter().any(|p| {
            (0..3).all(|a| p.local[a] < origin[a] + edge && origin[a] < p.local[a] + (1 << log2[a]))
        })
    }

    /// The raw value of the known cell at `local` in `cube`, if any.
    fn cell(&self, cube: &Cube<F::Leaf>, local: [u32; 3]) -> Option<i32> {
        let log2 = self.map.shape.log2;
        let cpb = self.map.shape.cells_per_brick();
        self.placed[cube.start..cube.end].iter().find_map(|p| {
            let d = [0, 1, 2].map(|a| local[a].wrapping_sub(p.local[a]));
            if (0..3).any(|a| d[a] >= 1 << log2[a]) {
                return None;
            }
            // Brick edges divide the key offset, so a cell's place in its
            // brick is its key's offset from the brick's min corner.
            let i =
                d[0] as usize | (d[1] as usize) << log2[0] | (d[2] as usize) << (log2[0] + log2[1]);
            let v = self.map.cells()[p.slot as usize * cpb + i];
            (v != UNKNOWN).then_some(v)
        })
    }
}

/// Interleaves the bits of three coordinates, x lowest (child index order).
fn morton(c: [u64; 3]) -> u64 {
    let mut m = 0;
    for bit in 0..TREE_DEPTH as u64 {
        for (a, &v) in c.iter().enumerate() {
            m |= ((v >> bit) & 1) << (3 * bit + a as u64);
        }
    }
    m
}

fn out_of_range(map: &Map, c: CellKey, what: &'static str) -> Error {
    Error::Invalid {
        what,
        reason: format!(
            "cell {c:?} lies outside OctoMap's key range (cells -32768..32767 per axis, \
             ±{:.1} m at {} m)",
            KEY_OFFSET as f64 * map.config.resolution,
            map.config.resolution
        ),
    }
}
