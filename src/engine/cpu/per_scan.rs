//! The CPU engine under per-scan: each scan's evidence as two sets of
//! cells, then one update per cell.
//!
//! Under per-scan a cell changes at most once per scan, by `l_hit` when a
//! ray of the scan measured it and by `l_miss` when one only passed it. So a
//! scan's effect is fixed by two sets: the cells it hit and the cells it
//! passed. Per scan:
//!
//! 1. **Walks** (in parallel). Each task walks its rays and sets one bit
//!    per cell, in bitsets of its own, brick by brick: `free` for a cell a
//!    ray passes, `hit` for a ray's measured cell. A bit costs an `or` into
//!    a register, then into memory the task has to itself (a few hundred
//!    KB, in cache), so the walk reads nothing of the map and needs no
//!    locks; a task finds the bitset of a brick it enters in a dense window
//!    over its rays' box. A one-sensor scan splits by the quadrants (in x
//!    and y) of the rays' end cells, each into `SPLIT` runs of rays: rays of
//!    different quadrants share only the cells on the two planes through
//!    the sensor's cell.
//! 2. **Bricks** (serial, per touched brick). Every brick a task entered
//!    gets a pool slot (the stages allocate exactly the bricks of the walked
//!    cells, a miss ray's end cell included). A brick entered by one task
//!    is that task's; one entered by several is shared.
//! 3. **Updates** (in parallel). Each task applies its own bricks: every
//!    `hit` bit gets `l_hit`, every other `free` bit `l_miss`. The shared
//!    bricks are applied after, each from the union of its tasks' bits.
//!
//! The walks read nothing of the map, so a scan's walks run beside the last
//! scan's steps 2 and 3, which fill the threads its last walks leave idle.
//!
//! A cell's update depends only on whether the scan hit it and whether it
//! passed it, not on which task or ray saw it first: the map is the same bit
//! for bit on any thread count, and equal to the stages' (tests/cpu_engine.rs).

use super::pool::{Pool, PoolView};
use super::{grow, out_of_memory, step_times, PARALLEL_RAYS};
use crate::cpu::common::Walk;
use crate::error::{Error, Result};
use crate::fixed::FRAC_BITS;
use crate::key::{BrickKey, BrickShape};
use crate::map::MapLayers;
use crate::mapper::StageTime;
use crate::ray::FixedRay;
use crate::stage::{Params, EMPTY};
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// Most bricks a task's dense window spans (4 MiB of slots); bricks of a
/// larger box are found in a hash map.
const WINDOW_CAP: usize = 1 << 20;
/// Tasks a quadrant's rays are split into (runs of azimuth), so that the
/// threads end a scan together however unequal the quadrants are.
const SPLIT: usize = 2;

/// The steps [`ScanEngine::seconds`] times.
const STEPS: [&str; 3] = ["walks", "bricks", "updates"];

/// The per-scan CPU engine (see the module doc).
pub struct ScanEngine {
    index: FxHashMap<BrickKey, u32>,
    keys: Vec<BrickKey>,
    /// The map's log-odds, in the map's own layout (2 bytes a cell when
    /// they fit).
    pool: Pool,
    /// Hit and miss counts per cell (when the map keeps them); its `cells`
    /// stay empty, the log-odds are in `pool`.
    counts: MapLayers,
    /// The last scan walked, its steps 2 and 3 still to do.
    pending: Option<Walked>,
    /// Tasks to walk the next scan with, kept from scan to scan (with the
    /// pending scan's, two sets) so the steady state allocates nothing.
    spare: Vec<Task>,
    /// Per pool slot: the scan, task and task brick that claimed it last.
    claims: Vec<Claim>,
    /// Slots entered by several tasks in the current scan.
    shared: Vec<u32>,
    scan: u32,
    seconds: [f64; 3],
}

/// A scan after step 1: its tasks (the first `n` of `tasks`), and how to
/// apply them.
struct Walked {
    tasks: Vec<Task>,
    n: usize,
    params: Params,
    parallel: bool,
}

/// The walk for bricks of `shape`, with its masks and shifts and the ray's
/// direction on each axis as constants, one per octant.
fn walks_for(shape: &BrickShape) -> Result<&'static Walks> {
    macro_rules! walks {
        ($lx:literal, $ly:literal, $lz:literal) => {
            &[
                Bits::walk::<$lx, $ly, $lz, false, false, false>,
                Bits::walk::<$lx, $ly, $lz, true, false, false>,
                Bits::walk::<$lx, $ly, $lz, false, true, false>,
                Bits::walk::<$lx, $ly, $lz, true, true, false>,
                Bits::walk::<$lx, $ly, $lz, false, false, true>,
                Bits::walk::<$lx, $ly, $lz, true, false, true>,
                Bits::walk::<$lx, $ly, $lz, false, true, true>,
                Bits::walk::<$lx, $ly, $lz, true, true, true>,
            ]
        };
    }
    match shape.log2 {
        [3, 3, 3] => Ok(walks!(3, 3, 3)),
        [5, 5, 0] => Ok(walks!(5, 5, 0)),
        l => Err(Error::Internal(format!(
            "the CPU engine has no walk for bricks of 2^{l:?} cells"
        ))),
    }
}

/// Step 1 for the rays of one scan, into `tasks` (grown as the plan needs);
/// the number of tasks used.
fn walk_scan(
    tasks: &mut Vec<Task>,
    shape: &BrickShape,
    rays: &[FixedRay],
    walks: &Walks,
    parallel: bool,
) -> usize {
    let plan = plan(rays);
    if tasks.len() < plan.len() {
        tasks.resize_with(plan.len(), Task::default);
    }
    let tasks = &mut tasks[..plan.len()];
    for (task, rays_of) in tasks.iter_mut().zip(plan) {
        task.rays = rays_of;
    }
    let walk = |task: &mut Task| task.walk(shape, rays, walks);
    if parallel {
        tasks.par_iter_mut().for_each(walk);
    } else {
        tasks.iter_mut().for_each(walk);
    }
    tasks.len()
}

#[derive(Clone, Copy, Default)]
struct Claim {
    scan: u32,
    task: u32,
    brick: u32,
}

impl ScanEngine {
    /// An engine with an empty map of `params`.
    pub fn new(params: &Params) -> ScanEngine {
        ScanEngine {
            index: FxHashMap::default(),
            keys: Vec::new(),
            pool: Pool::new(params),
            counts: MapLayers::default(),
            pending: None,
            spare: Vec::new(),
            claims: Vec::new(),
            shared: Vec::new(),
            scan: 0,
            seconds: [0.0; 3],
        }
    }

    /// The engine continuing a saved map (slot-major layers, map order).
    pub fn load(params: &Params, keys: &[BrickKey], layers: MapLayers) -> Result<ScanEngine> {
        let mut e = ScanEngine::new(params);
        for &k in keys {
            e.slot_of(k);
        }
        let n = keys.len() * params.shape().cells_per_brick();
        e.pool = Pool::from_cells(params, &layers.cells[..n])?;
        e.grow_layers(params)?;
        if params.counts == 1 {
            e.counts.hits.copy_from_slice(&layers.hits[..n]);
            e.counts.misses.copy_from_slice(&layers.misses[..n]);
        }
        Ok(e)
    }

    /// The slot of brick `k`, given a fresh one when the map lacks it (the
    /// layers grow in [`Self::grow_layers`]).
    fn slot_of(&mut self, k: BrickKey) -> u32 {
        let next = self.keys.len() as u32;
        let slot = *self.index.entry(k).or_insert(next);
        if slot == next {
            self.keys.push(k);
        }
        slot
    }

    fn grow_layers(&mut self, params: &Params) -> Result<()> {
        self.pool.grow(self.keys.len())?;
        if params.counts == 1 {
            let n = self.keys.len() * params.shape().cells_per_brick();
            let oom = || out_of_memory("map's hit and miss counts", n * 8);
            grow(&mut self.counts.hits, n, 0).map_err(|_| oom())?;
            grow(&mut self.counts.misses, n, 0).map_err(|_| oom())?;
        }
        Ok(())
    }

    /// Steps 1 to 3 for the rays of one scan. Step 1 of this scan runs
    /// beside steps 2 and 3 of the last one (the walks read nothing of the
    /// map), which fill the threads a scan's last walks leave idle; this
    /// scan's steps 2 and 3 wait for the next scan, or for
    /// [`Self::finish_scans`].
    pub fn run_scan(&mut self, params: &Params, rays: &[FixedRay]) -> Result<()> {
        let shape = params.shape();
        let walks = walks_for(&shape)?;
        let mut next = std::mem::take(&mut self.spare);
        let parallel = rays.len() >= PARALLEL_RAYS;
        let walk = |next: &mut Vec<Task>| {
            let t = std::time::Instant::now();
            let n = walk_scan(next, &shape, rays, walks, parallel);
            (n, t.elapsed().as_secs_f64())
        };
        let ((n, seconds), applied) = match self.pending.take() {
            Some(mut last) => {
                let (walked, applied) = rayon::join(
                    || walk(&mut next),
                    || {
                        let r = self.apply_scan(&mut last);
                        (r, last)
                    },
                );
                (walked, Some(applied))
            }
            None => (walk(&mut next), None),
        };
        self.seconds[0] += seconds;
        self.pending = Some(Walked {
            tasks: next,
            n,
            params: *params,
            parallel,
        });
        if let Some((r, last)) = applied {
            self.spare = last.tasks;
            r?;
        }
        Ok(())
    }

    /// Steps 2 and 3 of the last scan walked, if they are still to do.
    pub fn finish_scans(&mut self) -> Result<()> {
        if let Some(mut last) = self.pending.take() {
            let r = self.apply_scan(&mut last);
            self.spare = last.tasks;
            r?;
        }
        Ok(())
    }

    /// Steps 2 and 3 for a walked scan.
    fn apply_scan(&mut self, walked: &mut Walked) -> Result<()> {
        let params = &walked.params;
        let tasks = &mut walked.tasks[..walked.n];
        let t = std::time::Instant::now();
        self.claim_bricks(tasks);
        self.grow_layers(params)?;
        self.seconds[1] += t.elapsed().as_secs_f64();

        let t = std::time::Instant::now();
        let cells = Cells {
            params,
            cpb: params.shape().cells_per_brick(),
            pool: self.pool.view(),
            hits: atomic_u32(&mut self.counts.hits),
            misses: atomic_u32(&mut self.counts.misses),
        };
        let own = |task: &Task| task.apply_own(&cells);
        if walked.parallel {
            tasks.par_iter().for_each(own);
        } else {
            tasks.iter().for_each(own);
        }
        let words = tasks.first().map_or(0, |t| t.bits.words);
        let mut free = vec![0u64; words];
        let mut hit = vec![0u64; words];
        for &slot in &self.shared {
            let key = self.keys[slot as usize];
            free.fill(0);
            hit.fill(0);
            for task in tasks.iter() {
                if let Some(b) = task.bits.find(key) {
                    let (f, h) = task.bits.brick(b);
                    free.iter_mut().zip(f).for_each(|(a, b)| *a |= b);
                    hit.iter_mut().zip(h).for_each(|(a, b)| *a |= b);
                }
            }
            // SAFETY: on this thread alone, after the tasks.
            unsafe { cells.apply_brick(slot, &free, &hit) };
        }
        self.seconds[2] += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Step 2: a slot for every brick the tasks entered; the bricks entered
    /// by several tasks go to `shared`, flagged in each of those tasks.
    fn claim_bricks(&mut self, tasks: &mut [Task]) {
        self.scan = self.scan.wrapping_add(1);
        if self.scan == 0 {
            // Wrapped: no claim may look like this scan's.
            self.claims.fill(Claim::default());
            self.scan = 1;
        }
        self.shared.clear();
        for t in 0..tasks.len() {
            tasks[t].slots.clear();
            tasks[t].shared.clear();
            for b in 0..tasks[t].bits.keys.len() {
                let slot = self.slot_of(tasks[t].bits.keys[b]);
                if self.claims.len() <= slot as usize {
                    self.claims.resize(slot as usize + 1, Claim::default());
                }
                let claim = self.claims[slot as usize];
                let shared = claim.scan == self.scan;
                if shared {
                    let first = &mut tasks[claim.task as usize].shared[claim.brick as usize];
                    if !*first {
                        *first = true;
                        self.shared.push(slot);
                    }
                } else {
                    self.claims[slot as usize] = Claim {
                        scan: self.scan,
                        task: t as u32,
                        brick: b as u32,
                    };
                }
                tasks[t].slots.push(slot);
                tasks[t].shared.push(shared);
            }
        }
    }

    pub fn snapshot(&mut self) -> Result<(Vec<BrickKey>, MapLayers)> {
        self.finish_scans()?;
        let layers = MapLayers {
            cells: self.pool.to_layer(),
            ..self.counts.clone()
        };
        Ok((self.keys.clone(), layers))
    }

    pub fn into_layers(mut self) -> Result<(Vec<BrickKey>, MapLayers)> {
        self.finish_scans()?;
        // The scan buffers go before the map's layer is made.
        drop(self.spare);
        let layers = MapLayers {
            cells: self.pool.into_layer()?,
            ..self.counts
        };
        Ok((self.keys, layers))
    }

    /// The steps' seconds, the last scan's steps done first. The walks of
    /// one scan overlap the updates of the last, so on several threads the
    /// steps add up to more than the engine's time.
    pub fn stage_seconds(&mut self) -> Result<Vec<StageTime>> {
        self.finish_scans()?;
        Ok(step_times(&STEPS, &self.seconds))
    }
}

/// The rays (indices into the scan's) of each task: the quadrants of their
/// end cells when every ray starts in one cell, else runs of rays.
fn plan(rays: &[FixedRay]) -> Vec<Vec<u32>> {
    let cell = |p: [i32; 3]| p.map(|v| v >> FRAC_BITS);
    let o = rays.first().map(|r| cell(r.origin)).unwrap_or_default();
    if rays.iter().all(|r| cell(r.origin) == o) {
        let mut tasks = vec![Vec::new(); 4];
        for (i, r) in rays.iter().enumerate() {
            let e = cell(r.end);
            tasks[(e[0] >= o[0]) as usize | ((e[1] >= o[1]) as usize) << 1].push(i as u32);
        }
        tasks.retain(|t| !t.is_empty());
        let mut tasks: Vec<Vec<u32>> = tasks
            .into_iter()
            .flat_map(|t| {
                let half = t.len().div_ceil(SPLIT);
                t.chunks(half.max(1))
                    .map(|c| c.to_vec())
                    .collect::<Vec<_>>()
            })
            .collect();
        // Largest first, so the last task to start is a short one.
        tasks.sort_by_cached_key(|t| {
            std::cmp::Reverse(
                t.iter()
                    .map(|&i| rays[i as usize].cell_count())
                    .sum::<u64>(),
            )
        });
        tasks
    } else {
        let run = PARALLEL_RAYS.max(rays.len().div_ceil(rayon::current_num_threads()));
        (0..rays.len() as u32)
            .collect::<Vec<_>>()
            .chunks(run)
            .map(|c| c.to_vec())
            .collect()
    }
}

/// The per-scan walk for each octant of directions (x, y, z up: bits 0-2).
type Walks = [fn(&mut Bits, &FixedRay); 8];

/// One task of a scan: its rays, the cells they saw, and (after step 2) the
/// pool slot of each of its bricks and whether another task shares it.
#[derive(Default)]
struct Task {
    rays: Vec<u32>,
    bits: Bits,
    slots: Vec<u32>,
    shared: Vec<bool>,
}

impl Task {
    /// Step 1: walks the task's rays into its bitsets.
    fn walk(&mut self, shape: &BrickShape, rays: &[FixedRay], walks: &Walks) {
        let (lo, hi) =
            self.rays
                .iter()
                .fold(([i32::MAX; 3], [i32::MIN; 3]), |(mut lo, mut hi), &i| {
                    let r = &rays[i as usize];
                    for p in [r.origin, r.end] {
                        let b = shape.brick_of(p.map(|v| v >> FRAC_BITS));
                        for a in 0..3 {
                            lo[a] = lo[a].min(b[a]);
                            hi[a] = hi[a].max(b[a]);
                        }
                    }
                    (lo, hi)
                });
        self.bits.reset(shape, lo, hi);
        for &i in &self.rays {
            let r = &rays[i as usize];
            let up = |a: usize| (r.end[a] >= r.origin[a]) as usize;
            walks[up(0) | up(1) << 1 | up(2) << 2](&mut self.bits, r);
        }
    }

    /// Step 3 for the bricks only this task entered.
    fn apply_own(&self, cells: &Cells) {
        for (b, (&slot, &shared)) in self.slots.iter().zip(&self.shared).enumerate() {
            if !shared {
                let (free, hit) = self.bits.brick(b as u32);
                // SAFETY: only this task entered the brick (step 2), and
                // the shared bricks are applied after every task.
                unsafe { cells.apply_brick(slot, free, hit) };
            }
        }
    }
}

/// The cells one task's rays saw in one scan, as bitsets per brick (bit `i`
/// of a brick is its cell `i` in the map's order, x fastest).
#[derive(Default)]
struct Bits {
    window: Window,
    /// The bricks entered, in order; brick `b`'s bits are words
    /// `b * words ..` of `free` and `hit`.
    keys: Vec<BrickKey>,
    free: Vec<u64>,
    hit: Vec<u64>,
    words: usize,
}

impl Bits {
    fn reset(&mut self, shape: &BrickShape, lo: [i32; 3], hi: [i32; 3]) {
        self.window.reset(lo, hi);
        self.keys.clear();
        self.free.clear();
        self.hit.clear();
        self.words = shape.cells_per_brick().div_ceil(64);
    }

    /// The number of brick `k` in this task, given bitsets when new.
    #[inline(always)]
    fn enter(&mut self, k: BrickKey) -> u32 {
        let b = self.window.get(k);
        if b != EMPTY {
            return b;
        }
        self.add(k)
    }

    /// `enter` for the brick a step moved into, at `pos` in a dense window.
    #[inline(always)]
    fn next(&mut self, dense: bool, pos: usize, k: BrickKey) -> u32 {
        if !dense {
            return self.enter(k);
        }
        match self.window.slots[pos] {
            EMPTY => self.add(k),
            b => b,
        }
    }

    #[inline(never)]
    fn add(&mut self, k: BrickKey) -> u32 {
        let b = self.keys.len() as u32;
        self.keys.push(k);
        self.free.resize(self.free.len() + self.words, 0);
        self.hit.resize(self.hit.len() + self.words, 0);
        self.window.set(k, b);
        b
    }

    fn find(&self, k: BrickKey) -> Option<u32> {
        Some(self.window.get(k)).filter(|&b| b != EMPTY)
    }

    fn brick(&self, b: u32) -> (&[u64], &[u64]) {
        let r = b as usize * self.words..(b as usize + 1) * self.words;
        (&self.free[r.clone()], &self.hit[r])
    }

    /// Sets the bits of one ray: `hit` for its measured cell, `free` for
    /// every other cell but a miss ray's end cell (which only has its brick
    /// entered, as the stages allocate it).
    ///
    /// The hot loop. The walk's state is its error terms, its crossings left
    /// per axis and one bit index (the brick's bits, then the cell's in the
    /// brick), so it stays in registers: a step adds to the index, and a
    /// step out of a brick flips the local coordinate of that axis (from
    /// its last value to its first) and finds the next brick in the window.
    #[inline(never)]
    fn walk<
        const LX: u32,
        const LY: u32,
        const LZ: u32,
        const PX: bool,
        const PY: bool,
        const PZ: bool,
    >(
        &mut self,
        ray: &FixedRay,
    ) {
        let shape = BrickShape { log2: [LX, LY, LZ] };
        let lg = shape.log2;
        let walk = Walk::start(ray.origin, ray.end, [FRAC_BITS; 3]);
        // The directions as constants (an axis the ray does not move along
        // takes either: it is never stepped).
        let sign = |p: bool| if p { 1 } else { -1 };
        let [dx, dy, dz] = [sign(PX), sign(PY), sign(PZ)];
        let moves = walk.direction().map(|d| d != 0);
        let (_, [mut exy, mut exz, mut eyz], de) = walk.parts();
        let [ux_ady, ux_adz, uy_adx, uy_adz, uz_adx, uz_ady] = de;
        let c = walk.cell();
        let mut brick = shape.brick_of(c);
        // Per axis: the local coordinate's bits in the index, what a step
        // adds to the index, and the local coordinate a step leaves from.
        let shifts = [0, lg[0], lg[0] + lg[1]];
        let mask = [0, 1, 2].map(|a| ((1usize << lg[a]) - 1) << shifts[a]);
        let d = [dx, dy, dz];
        let [ax, ay, az] = [0, 1, 2].map(|a| ((d[a] as isize) << shifts[a]) as usize);
        let [ex, ey, ez] = [0, 1, 2].map(|a| if d[a] > 0 { mask[a] } else { 0 });
        let [mx, my, mz] = mask;
        let local =
            |c: [i32; 3]| (0..3).fold(0, |i, a| i | ((c[a] as usize) << shifts[a]) & mask[a]);
        let bits = 1usize << (LX + LY + LZ);
        let mut bit = self.enter(brick) as usize * bits + local(c);
        // The brick's place in a dense window, followed from brick to brick
        // (the task's box holds every brick of its rays).
        let dense = self.window.dims != [0; 3];
        let mut pos = self.window.position(brick).unwrap_or(0);
        let wd = self.window.dims.map(|d| d as isize);
        let [px, py, pz] = [
            dx as isize,
            dy as isize * wd[0],
            dz as isize * wd[0] * wd[1],
        ];
        // The bits of the word the walk is in gather in a register; the
        // word goes to memory when the walk leaves it (a step along x or y
        // inside a brick never does: a word holds whole rows of x). An `or`
        // into memory per cell would chain each cell on the last one's store.
        let (mut word, mut acc) = (bit >> 6, 0u64);
        let rows_in_word = lg[0] <= 6;
        let planes_in_word = lg[0] + lg[1] <= 6;
        // Error terms that decide for an axis the ray does not move along:
        // a static axis always loses. Then, until the last two steps, the
        // walk needs no crossings-left counts: an axis whose crossings are
        // used up crosses next at t >= 1, after every crossing left but
        // those at t = 1 exactly, and at most two of those can be left.
        const BIG: i64 = 1 << 62;
        let decide = |a: bool, b: bool, e: i64| match (a, b) {
            (false, _) => BIG,
            (_, false) => -BIG,
            _ => e,
        };
        let [mvx, mvy, mvz] = moves;
        (exy, exz, eyz) = (
            decide(mvx, mvy, exy),
            decide(mvx, mvz, exz),
            decide(mvy, mvz, eyz),
        );
        let steps = walk.steps_left();
        // Crossings left per axis: kept only for the last two steps, which
        // count them from the cell the walk is in.
        let mut n = [0i64; 3];
        macro_rules! step {
            ($x:expr, $y:expr, $count:expr) => {{
                acc |= 1 << (bit & 63);
                if $x {
                    if $count {
                        n[0] -= 1;
                    }
                    exy += ux_ady;
                    exz += ux_adz;
                    if bit & mx == ex {
                        brick[0] += dx;
                        pos = pos.wrapping_add(px as usize);
                        bit = self.next(dense, pos, brick) as usize * bits
                            + ((bit & (bits - 1)) ^ mx);
                    } else {
                        bit = bit.wrapping_add(ax);
                        if rows_in_word {
                            continue;
                        }
                    }
                } else if $y {
                    if $count {
                        n[1] -= 1;
                    }
                    exy -= uy_adx;
                    eyz += uy_adz;
                    if bit & my == ey {
                        brick[1] += dy;
                        pos = pos.wrapping_add(py as usize);
                        bit = self.next(dense, pos, brick) as usize * bits
                            + ((bit & (bits - 1)) ^ my);
                    } else {
                        bit = bit.wrapping_add(ay);
                        if planes_in_word {
                            continue;
                        }
                    }
                } else {
                    if $count {
                        n[2] -= 1;
                    }
                    exz -= uz_adx;
                    eyz -= uz_ady;
                    if bit & mz == ez {
                        brick[2] += dz;
                        pos = pos.wrapping_add(pz as usize);
                        bit = self.next(dense, pos, brick) as usize * bits
                            + ((bit & (bits - 1)) ^ mz);
                    } else {
                        bit = bit.wrapping_add(az);
                    }
                }
                if bit >> 6 != word {
                    self.free[word] |= acc;
                    (word, acc) = (bit >> 6, 0);
                }
            }};
        }
        for _ in 0..steps.saturating_sub(2) {
            step!(exy <= 0 && exz <= 0, eyz <= 0, false);
        }
        // The crossings left, from the cell the walk is in.
        let end = ray.end.map(|v| v >> FRAC_BITS);
        let at = |a: usize| (brick[a] << lg[a]) + ((bit & mask[a]) >> shifts[a]) as i32;
        n = [0, 1, 2].map(|a| (end[a] - at(a)).unsigned_abs() as i64);
        for _ in steps.saturating_sub(2)..steps {
            step!(
                n[0] > 0 && (n[1] == 0 || exy <= 0) && (n[2] == 0 || exz <= 0),
                n[1] > 0 && (n[2] == 0 || eyz <= 0),
                true
            );
        }
        self.free[word] |= acc;
        if !ray.is_hit() {
            return;
        }
        if ray.hit_step as u64 + 1 == ray.cell_count() {
            self.hit[bit >> 6] |= 1 << (bit & 63);
            return;
        }
        // The Gaussian model walks past the measured cell: the end cell is
        // a free pass too, and the measured cell is found by walking again.
        self.free[bit >> 6] |= 1 << (bit & 63);
        let mut w = Walk::start(ray.origin, ray.end, [FRAC_BITS; 3]);
        for _ in 0..ray.hit_step {
            w.step();
        }
        let c = w.cell();
        let bit = self.enter(shape.brick_of(c)) as usize * bits + local(c);
        self.hit[bit >> 6] |= 1 << (bit & 63);
    }
}

/// A map from the bricks of a box to numbers: dense over the box when it
/// spans at most [`WINDOW_CAP`] bricks, a hash map otherwise.
#[derive(Default)]
struct Window {
    min: [i32; 3],
    dims: [u32; 3],
    slots: Vec<u32>,
    outside: FxHashMap<BrickKey, u32>,
}

impl Window {
    fn reset(&mut self, lo: [i32; 3], hi: [i32; 3]) {
        let dims = [0, 1, 2].map(|a| (hi[a] as i64 - lo[a] as i64 + 1).max(0));
        let volume = dims.iter().product::<i64>();
        self.slots.clear();
        self.outside.clear();
        if volume as u64 > WINDOW_CAP as u64 {
            self.dims = [0; 3];
        } else {
            self.min = lo;
            self.dims = dims.map(|d| d as u32);
            self.slots.resize(volume as usize, EMPTY);
        }
    }

    #[inline(always)]
    fn position(&self, b: BrickKey) -> Option<usize> {
        let r = [0, 1, 2].map(|a| b[a].wrapping_sub(self.min[a]) as u32);
        ((0..3).all(|a| r[a] < self.dims[a])).then(|| {
            let (dx, dy) = (self.dims[0] as usize, self.dims[1] as usize);
            r[0] as usize + dx * (r[1] as usize + dy * r[2] as usize)
        })
    }

    #[inline(always)]
    fn get(&self, b: BrickKey) -> u32 {
        match self.position(b) {
            Some(p) => self.slots[p],
            None => self.get_outside(b),
        }
    }

    #[inline(never)]
    fn get_outside(&self, b: BrickKey) -> u32 {
        self.outside.get(&b).copied().unwrap_or(EMPTY)
    }

    fn set(&mut self, b: BrickKey, v: u32) {
        match self.position(b) {
            Some(p) => self.slots[p] = v,
            None => {
                self.outside.insert(b, v);
            }
        }
    }
}

/// The map's layers as the update step shares them: each brick is applied
/// by one thread (its task's, or the serial pass for shared bricks), so
/// relaxed loads and stores suffice.
struct Cells<'a> {
    params: &'a Params,
    cpb: usize,
    pool: PoolView<'a>,
    hits: &'a [AtomicU32],
    misses: &'a [AtomicU32],
}

impl Cells<'_> {
    /// Step 3 for one brick: `l_hit` for its `hit` cells, `l_miss` for its
    /// other `free` cells.
    ///
    /// # Safety
    /// No other thread touches brick `slot` during the call.
    unsafe fn apply_brick(&self, slot: u32, free: &[u64], hit: &[u64]) {
        let p = self.params;
        // SAFETY: passed on from the caller.
        unsafe { self.pool.apply(slot, free, hit, p) };
        if p.counts == 1 {
            let base = slot as usize * self.cpb;
            for (w, (&f, &h)) in free.iter().zip(hit).enumerate() {
                for (mut bits, layer) in [(h, self.hits), (f & !h, self.misses)] {
                    while bits != 0 {
                        let c = &layer[base + w * 64 + bits.trailing_zeros() as usize];
                        bits &= bits - 1;
                        c.store(c.load(Relaxed) + 1, Relaxed);
                    }
                }
            }
        }
    }
}

fn atomic_u32(v: &mut [u32]) -> &[AtomicU32] {
    // SAFETY: AtomicU32 has the size, alignment and bit validity of u32, and
    // the &mut borrow makes this view the only access.
    unsafe { &*(v as *mut [u32] as *const [AtomicU32]) }
}
