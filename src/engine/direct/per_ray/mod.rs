// Long: one engine; its tile order, quadrant plan and walks share the
// pool's private layout and are read together (see the module doc's steps).
//! The CPU engine under per-ray: each ray adds its increments into per-cell
//! sums, applied (with one clamp) at the end of the batch, as `update` does.
//!
//! A per-cell stamp (the batch's number, packed with the log-odds in one
//! word) marks the cells the batch touched. Per scan:
//! 1. **Bricks.** A dense window over the scan's bounding box maps brick
//!    coordinates to pool slots, so the walk never hashes a cell. Every ray
//!    is walked brick by brick (as `bricks` does) to find the bricks the map
//!    lacks; they get slots, in the same set as the stages allocate.
//! 2. **Cells, in parallel.** When every ray of a scan starts in one cell
//!    (one sensor), a ray whose end cell lies strictly on the +x side of the
//!    origin cell visits only cells with x >= the origin's, and likewise for
//!    -x and for y. Rays are sorted into the quadrants (in x and y) of their
//!    end cells; each quadrant's task owns the cells strictly inside it, so
//!    tasks never share a cell and need no locks. Cells on the two planes
//!    through the origin cell are shared: tasks defer them, and rays lying
//!    in such a plane are walked after the tasks, on one thread.
//!
//! Sums are added in integers, so the order of the additions never matters:
//! the map is the same bit for bit on any thread count, and equal to the
//! stages' (tests/cpu_engine.rs).

use super::window::{brick_box, Window};
use super::{
    atomic_i32, atomic_u32, grow, in_scan_order, out_of_memory, same_scan, step_times,
    PARALLEL_RAYS,
};
use crate::engine::contract::FixedRay;
use crate::engine::contract::{BatchInput, Params, EMPTY};
use crate::engine::fixed::{FRAC_BITS, UNKNOWN};
use crate::engine::key::{BrickKey, BrickShape};
use crate::engine::stages::common::Walk;
use crate::engine::stages::traverse::{increment, kind_at, Kind};
use crate::engine::stages::update::apply;
use crate::engine::timing::StageTime;
use crate::error::{Error, Result};
use crate::map::MapLayers;
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use std::sync::atomic::{AtomicI32, AtomicU32, Ordering::Relaxed};

mod tasks;
use tasks::{CellsView, Plan, TaskOut, Walker};

/// Most window entries (brick slots) a scan's dense window holds (16 MiB);
/// bricks of a larger bounding box are found in the hash index.
const WINDOW_CAP: usize = 1 << 22;

/// The per-ray CPU engine (see the module doc).
#[derive(Default)]
pub struct RayEngine {
    index: FxHashMap<BrickKey, u32>,
    keys: Vec<BrickKey>,
    /// Per cell, packed in one word (one cache line to touch, not two):
    /// its log-odds and the stamp of the last batch that touched it. See
    /// [`pack`].
    words: Vec<u32>,
    /// Hit and miss counts per cell (when the map keeps them), as in
    /// [`MapLayers`]; its `cells` stay empty until the map is handed out.
    layers: MapLayers,
    stamp: u8,
    /// Per cell, the batch's sum of increments, hit count and free count
    /// (zero outside a batch).
    sums: Vec<i32>,
    sum_hits: Vec<u32>,
    sum_frees: Vec<u32>,
    window: Window,
    /// The pool's order of a brick's cells (made at the first batch, from
    /// its brick shape).
    tiles: Option<Tiles>,
    /// Seconds in each step: bricks, cells (the tasks), shared cells (the
    /// serial part), sums (per-ray).
    seconds: [f64; 4],
}

/// The steps [`CpuEngine::seconds`] times.
const STEPS: [&str; 4] = ["bricks", "cells", "shared cells", "per-ray sums"];

impl RayEngine {
    /// The next stamp; when the 255 are used up every stamp is reset, so a
    /// stamp never matches a cell touched 255 scans ago.
    fn next_stamp(&mut self) -> u8 {
        if self.stamp == u8::MAX {
            self.words.par_iter_mut().for_each(|w| *w &= !STAMP_MASK);
            self.stamp = 0;
        }
        self.stamp += 1;
        self.stamp
    }

    /// Gives every brick in `missing` (in order, repeats allowed) a slot.
    fn insert_bricks(&mut self, missing: &[BrickKey], cpb: usize, params: &Params) -> Result<()> {
        let before = self.keys.len();
        for &k in missing {
            if let std::collections::hash_map::Entry::Vacant(e) = self.index.entry(k) {
                e.insert(self.keys.len() as u32);
                self.keys.push(k);
                self.window.set_dense(k, (self.keys.len() - 1) as u32);
            }
        }
        let n = self.keys.len() * cpb;
        if self.keys.len() == before {
            return Ok(());
        }
        let counts = params.counts == 1;
        let bytes = n * (16 + 8 * counts as usize);
        let oom = || out_of_memory("map's cells", bytes);
        grow(&mut self.words, n, pack(UNKNOWN_PACKED, 0)).map_err(|_| oom())?;
        if counts {
            grow(&mut self.layers.hits, n, 0).map_err(|_| oom())?;
            grow(&mut self.layers.misses, n, 0).map_err(|_| oom())?;
        }
        grow(&mut self.sums, n, 0).map_err(|_| oom())?;
        grow(&mut self.sum_hits, n, 0).map_err(|_| oom())?;
        grow(&mut self.sum_frees, n, 0).map_err(|_| oom())?;
        Ok(())
    }

    /// Step 1 for one scan: the window over its bricks, and slots for the
    /// bricks it adds.
    fn prepare_bricks(&mut self, params: &Params, rays: &[FixedRay]) -> Result<()> {
        let shape = params.shape();
        cover(&mut self.window, &shape, rays, &self.index, &self.keys);
        let shift = shape.log2.map(|l| FRAC_BITS + l);
        let (window, index) = (&self.window, &self.index);
        let missing: Vec<BrickKey> = rays
            .par_iter()
            .with_min_len(PARALLEL_RAYS / 4)
            .fold(Vec::new, |mut missing, ray| {
                let mut w = Walk::start(ray.origin, ray.end, shift);
                loop {
                    let b = w.cell();
                    if brick_slot(window, b, index) == EMPTY && missing.last() != Some(&b) {
                        missing.push(b);
                    }
                    if w.done() {
                        break;
                    }
                    w.step();
                }
                missing
            })
            .reduce(Vec::new, |mut a, b| {
                a.extend(b);
                a
            });
        self.insert_bricks(&missing, shape.cells_per_brick(), params)
    }

    /// Steps 1 and 2 for the rays of one scan.
    fn run_scan(&mut self, params: &Params, gauss: &[i32], rays: &[FixedRay]) -> Result<()> {
        let t = std::time::Instant::now();
        self.prepare_bricks(params, rays)?;
        self.seconds[0] += t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let stamp = self.stamp;
        let shape = params.shape();
        let plan = Plan::of(rays);
        let cells = CellsView {
            params,
            gauss,
            stamp,
            words: atomic_u32(&mut self.words),
            sums: atomic_i32(&mut self.sums),
            sum_hits: atomic_u32(&mut self.sum_hits),
            sum_frees: atomic_u32(&mut self.sum_frees),
        };
        let walker = Walker {
            shape,
            tiles: self.tiles.as_ref().expect("made at the first batch"),
            window: &self.window,
            index: &self.index,
        };
        let task = |task: &Vec<u32>| {
            walker.run(&cells, task.iter().map(|&i| &rays[i as usize]), plan.split)
        };
        // A small scan (a planar laser's few hundred rays) is done before
        // another thread could take a task.
        let outs: Vec<TaskOut> = if rays.len() >= PARALLEL_RAYS {
            plan.tasks.par_iter().map(task).collect()
        } else {
            plan.tasks.iter().map(task).collect()
        };
        let cells_seconds = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        // The shared cells and the rays in the planes, on this thread.
        let serial: Vec<&FixedRay> = plan.serial.iter().map(|&i| &rays[i as usize]).collect();
        let mut missing: u64 = outs.iter().map(|o| o.missing).sum();
        for o in &outs {
            o.hits
                .iter()
                .for_each(|&(j, inc)| cells.visit(j, inc, Kind::Hit));
        }
        missing += walker.hits(&cells, serial.iter().copied(), [None; 3], &mut Vec::new());
        for o in &outs {
            o.frees
                .iter()
                .for_each(|&(j, inc, kind)| cells.visit(j, inc, kind));
        }
        missing += walker.frees(&cells, serial.iter().copied(), [None; 3], &mut Vec::new());
        self.seconds[1] += cells_seconds;
        self.seconds[2] += t.elapsed().as_secs_f64();
        if missing == 0 {
            Ok(())
        } else {
            Err(Error::Internal(format!(
                "{missing} cells found no brick in the CPU engine's window"
            )))
        }
    }

    /// Per-ray: applies the batch's sums to every cell it touched.
    fn apply_sums(&mut self, params: &Params) {
        let stamp = self.stamp;
        let counts = params.counts == 1;
        let chunk = 1 << 12;
        let l = &mut self.layers;
        let (mut hits, mut misses) = (l.hits.chunks_mut(chunk), l.misses.chunks_mut(chunk));
        let work: Vec<_> = self
            .words
            .chunks_mut(chunk)
            .zip(self.sums.chunks_mut(chunk))
            .zip(self.sum_hits.chunks_mut(chunk))
            .zip(self.sum_frees.chunks_mut(chunk))
            .map(|(((w, s), sh), sf)| (w, s, sh, sf, hits.next(), misses.next()))
            .collect();
        work.into_par_iter()
            .for_each(|(w, s, sh, sf, mut h, mut m)| {
                for i in 0..w.len() {
                    if w[i] as u8 != stamp {
                        continue;
                    }
                    w[i] = pack(step(params, w[i], s[i]), stamp);
                    if counts {
                        if let (Some(h), Some(m)) = (h.as_deref_mut(), m.as_deref_mut()) {
                            h[i] += sh[i];
                            m[i] += sf[i];
                        }
                    }
                    (s[i], sh[i], sf[i]) = (0, 0, 0);
                }
            });
    }

    /// Puts each brick's cells of `layers` in the map's order.
    fn to_map_order(&self, layers: &mut MapLayers) {
        if let Some(t) = &self.tiles {
            t.to_map_order(&mut layers.cells, |v| v);
            t.to_map_order(&mut layers.hits, |v| v);
            t.to_map_order(&mut layers.misses, |v| v);
        }
    }

    /// The map's layers, with each cell's log-odds unpacked.
    fn unpacked(words: Vec<u32>) -> Vec<i32> {
        // Same size and alignment: collects in place, no second buffer.
        words.into_iter().map(log_odds).collect()
    }
}

impl RayEngine {
    pub fn run(&mut self, batch: &BatchInput) -> Result<()> {
        let params = &batch.params;
        if self.tiles.is_none() {
            self.tiles = Some(Tiles::new(&params.shape()));
        }
        let rays = &batch.rays[..params.n_rays as usize];
        self.next_stamp();
        for scan in in_scan_order(rays).chunk_by(same_scan) {
            self.run_scan(params, batch.gauss, scan)?;
        }
        let t = std::time::Instant::now();
        self.apply_sums(params);
        self.seconds[3] += t.elapsed().as_secs_f64();
        Ok(())
    }

    pub fn snapshot(&self) -> (Vec<BrickKey>, MapLayers) {
        let mut layers = MapLayers {
            cells: self.words.par_iter().map(|&w| log_odds(w)).collect(),
            ..self.layers.clone()
        };
        self.to_map_order(&mut layers);
        (self.keys.clone(), layers)
    }

    pub fn into_layers(mut self) -> (Vec<BrickKey>, MapLayers) {
        let mut layers = std::mem::take(&mut self.layers);
        layers.cells = Self::unpacked(std::mem::take(&mut self.words));
        self.to_map_order(&mut layers);
        (std::mem::take(&mut self.keys), layers)
    }

    pub fn load(&mut self, params: &Params, keys: &[BrickKey], layers: MapLayers) -> Result<()> {
        let shape = params.shape();
        let cpb = shape.cells_per_brick();
        let tiles = Tiles::new(&shape);
        self.insert_bricks(keys, cpb, params)?;
        // Fresh slots come in key order; the pool's cells go in tile order.
        let order: Vec<usize> = (0..cpb)
            .map(|i| tiles.of_cell(shape.cell_at([0; 3], i)))
            .collect();
        let counts = params.counts == 1;
        for (slot, brick) in layers.cells.chunks(cpb).enumerate() {
            let base = slot * cpb;
            for (i, &l) in brick.iter().enumerate() {
                let l = if l == UNKNOWN { UNKNOWN_PACKED } else { l };
                self.words[base + order[i]] = pack(l, 0);
                if counts {
                    self.layers.hits[base + order[i]] = layers.hits[base + i];
                    self.layers.misses[base + order[i]] = layers.misses[base + i];
                }
            }
        }
        self.tiles = Some(tiles);
        Ok(())
    }

    pub fn stage_seconds(&self) -> Vec<StageTime> {
        step_times(&STEPS, &self.seconds)
    }
}

/// Bits of a packed cell word holding the stamp; the log-odds (at most 60
/// nats, 61,440 in fixed point: `MapConfig::validate`) fills the other 24.
const STAMP_BITS: u32 = 8;
const STAMP_MASK: u32 = (1 << STAMP_BITS) - 1;
/// The packed log-odds of an unknown cell (beyond any clamped value).
const UNKNOWN_PACKED: i32 = -(1 << 23);

/// A cell's word: log-odds `l` (or UNKNOWN_PACKED) and `stamp`.
#[inline]
fn pack(l: i32, stamp: u8) -> u32 {
    ((l << STAMP_BITS) as u32) | stamp as u32
}

/// The log-odds of a cell's word, as the map stores them.
#[inline]
fn log_odds(w: u32) -> i32 {
    match w as i32 >> STAMP_BITS {
        UNKNOWN_PACKED => UNKNOWN,
        l => l,
    }
}

/// `update`'s Bayes step on a packed cell: its new log-odds.
#[inline]
fn step(params: &Params, w: u32, increment: i32) -> i32 {
    apply(params, log_odds(w), increment)
}

/// A dense map from the bricks of a box to their slots.
/// Covers the bricks of `rays` (their bounding box, when it has at most
/// `WINDOW_CAP` bricks; otherwise nothing) with the slots they have.
fn cover(
    window: &mut Window,
    shape: &BrickShape,
    rays: &[FixedRay],
    index: &FxHashMap<BrickKey, u32>,
    keys: &[BrickKey],
) {
    let (lo, hi) = brick_box(shape, rays);
    window.reset(lo, hi, WINDOW_CAP);
    if !window.is_dense() {
        return;
    }
    let dims = window.dims.map(|d| d as i32);
    if window.slots.len() < keys.len() {
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let b = [lo[0] + x, lo[1] + y, lo[2] + z];
                    if let Some(&s) = index.get(&b) {
                        window.set_dense(b, s);
                    }
                }
            }
        }
    } else {
        for (s, &b) in keys.iter().enumerate() {
            window.set_dense(b, s as u32);
        }
    }
}

/// The slot of brick `b`, or EMPTY when the map lacks it: from the window,
/// or outside its box from the map's index.
#[inline]
fn brick_slot(window: &Window, b: BrickKey, index: &FxHashMap<BrickKey, u32>) -> u32 {
    window
        .dense(b)
        .unwrap_or_else(|| index.get(&b).copied().unwrap_or(EMPTY))
}

/// The order of a brick's cells in the engine's pool: tiles of 4 x 4
/// cells in x and y fill a cache line (16 words), where the map's order
/// (x fastest) fills one with two rows of x. A ray crosses a tile's line
/// in about four cells whichever way it goes in x and y, a row's in one
/// unless it runs along x: the walk touches half as many lines. The map
/// gets its own order back in [`Tiles::to_map_order`].
#[derive(Clone, Debug)]
struct Tiles {
    log2: [u32; 3],
    /// What a local coordinate on each axis adds to the index.
    part: [[u32; 32]; 3],
}

impl Tiles {
    fn new(shape: &BrickShape) -> Tiles {
        let [lx, ly, _] = shape.log2;
        let tiled = lx >= 2 && ly >= 2;
        let mut part = [[0u32; 32]; 3];
        for v in 0..32u32 {
            let v_ = v as usize;
            if tiled {
                // Within a tile 2 bits of x, then 2 of y; then the tile's x
                // (lx - 2 bits) and y; then z.
                part[0][v_] = (v & 3) | (v >> 2) << 4;
                part[1][v_] = (v & 3) << 2 | (v >> 2) << (4 + lx - 2);
            } else {
                part[0][v_] = v;
                part[1][v_] = v << lx;
            }
            part[2][v_] = v << (lx + ly);
        }
        Tiles {
            log2: shape.log2,
            part,
        }
    }

    /// The pool index in a brick of the cell with local coordinates `l`.
    #[inline(always)]
    fn index(&self, l: [i32; 3]) -> usize {
        (self.part[0][(l[0] & 31) as usize]
            + self.part[1][(l[1] & 31) as usize]
            + self.part[2][(l[2] & 31) as usize]) as usize
    }

    /// The pool index in its brick of cell `c`.
    #[inline]
    fn of_cell(&self, c: [i32; 3]) -> usize {
        self.index([0, 1, 2].map(|a| c[a] & ((1 << self.log2[a]) - 1)))
    }

    /// Rewrites each brick of a pool layer (bricks of `cpb` cells) from the
    /// engine's order into the map's, turning each value with `f`.
    fn to_map_order<T: Copy + Send + Sync>(&self, layer: &mut [T], f: impl Fn(T) -> T + Sync) {
        let cpb = 1usize << (self.log2[0] + self.log2[1] + self.log2[2]);
        let [bx, by, bz] = self.log2;
        let order: Vec<usize> = (0..cpb)
            .map(|i| {
                let l = [
                    (i & ((1 << bx) - 1)) as i32,
                    ((i >> bx) & ((1 << by) - 1)) as i32,
                    ((i >> (bx + by)) & ((1 << bz) - 1)) as i32,
                ];
                self.index(l)
            })
            .collect();
        layer.par_chunks_mut(cpb).for_each(|brick| {
            let tiled: Vec<T> = brick.to_vec();
            for (i, v) in brick.iter_mut().enumerate() {
                *v = f(tiled[order[i]]);
            }
        });
    }
}
