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
//!    ray passes, `hit` for a ray's measured cell. The bits are memory the
//!    task has to itself (a few hundred KB, in cache), so the walk reads
//!    nothing of the map and needs no locks. Over a small box they are dense
//!    and the rays are walked many at a time in vector lanes (`lanes`);
//!    otherwise one at a time, each brick's bits found in a window over the
//!    box (`Bits::walk`). A one-sensor scan splits by the quadrants (in x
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

use super::bits::Bits;
use super::pool::{Pool, PoolView};
use super::walkers::{walkers_for, Walkers};
use super::window::PointBox;
use super::{atomic_u32, grow, out_of_memory, step_times, PARALLEL_RAYS};
use crate::engine::contract::FixedRay;
use crate::engine::contract::Params;
use crate::engine::fixed::FRAC_BITS;
use crate::engine::key::{BrickKey, BrickShape};
use crate::engine::timing::StageTime;
use crate::error::{Error, Result};
use crate::map::MapLayers;
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering::Relaxed};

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

/// Step 1 for the rays of one scan, into `tasks` (grown as the plan needs);
/// the number of tasks used.
fn walk_scan(
    tasks: &mut Vec<Task>,
    shape: &BrickShape,
    rays: &[FixedRay],
    walks: &Walkers,
    parallel: bool,
    cancel: Option<&AtomicBool>,
) -> usize {
    let n = plan(rays, tasks);
    let tasks = &mut tasks[..n];
    let stop = || cancel.is_some_and(|c| c.load(Relaxed));
    let walk = |task: &mut Task| task.walk(shape, rays, walks, &stop);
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
    ///
    /// Once `cancel` is set, the tasks not yet walked are left out and the
    /// scan is dropped ([`Error::Cancelled`]); the last scan's steps are done.
    pub fn run_scan(
        &mut self,
        params: &Params,
        rays: &[FixedRay],
        cancel: Option<&AtomicBool>,
    ) -> Result<()> {
        let shape = params.shape();
        let walks = &walkers_for(&shape)?;
        let mut next = std::mem::take(&mut self.spare);
        let parallel = rays.len() >= PARALLEL_RAYS;
        let walk = |next: &mut Vec<Task>| {
            let t = std::time::Instant::now();
            let n = walk_scan(next, &shape, rays, walks, parallel, cancel);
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
        if cancel.is_some_and(|c| c.load(Relaxed)) {
            self.spare = next;
            applied.map_or(Ok(()), |(r, _)| r)?;
            return Err(Error::Cancelled("within a scan's walks".into()));
        }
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

/// Fills the rays (indices into the scan's) of each task, the first ones of
/// `tasks` (grown as needed), and returns how many there are: the
/// quadrants of the rays' end cells when every ray starts in one cell, each
/// in `SPLIT` runs, else runs of rays.
fn plan(rays: &[FixedRay], tasks: &mut Vec<Task>) -> usize {
    let cell = |p: [i32; 3]| p.map(|v| v >> FRAC_BITS);
    let o = rays.first().map(|r| cell(r.origin)).unwrap_or_default();
    let one_origin = rays.iter().all(|r| cell(r.origin) == o);
    let run = PARALLEL_RAYS.max(rays.len().div_ceil(rayon::current_num_threads()));
    let n = if one_origin {
        4 * SPLIT
    } else {
        rays.len().div_ceil(run).max(1)
    };
    if tasks.len() < n {
        tasks.resize_with(n, Task::default);
    }
    let tasks = &mut tasks[..n];
    for t in tasks.iter_mut() {
        t.rays.clear();
        t.cells = 0;
        t.bound = PointBox::default();
    }
    if !one_origin {
        for (k, t) in tasks.iter_mut().enumerate() {
            let end = ((k + 1) * run).min(rays.len());
            t.rays.extend((k * run) as u32..end as u32);
            rays[k * run..end].iter().for_each(|r| t.bound.add(r));
        }
        return n;
    }
    let quadrant = |r: &FixedRay| {
        let e = cell(r.end);
        (e[0] >= o[0]) as usize | ((e[1] >= o[1]) as usize) << 1
    };
    let mut count = [0usize; 4];
    for r in rays {
        count[quadrant(r)] += 1;
    }
    // Run k of a quadrant takes its rays of ranks k * half.. (in ray order),
    // counted down per quadrant (a division per ray cost as much as the
    // rest of the plan).
    let half = count.map(|c| c.div_ceil(SPLIT).max(1));
    let (mut run, mut left) = ([0usize; 4], half);
    for (i, r) in rays.iter().enumerate() {
        let q = quadrant(r);
        if left[q] == 0 {
            (run[q], left[q]) = (run[q] + 1, half[q]);
        }
        left[q] -= 1;
        let t = &mut tasks[q * SPLIT + run[q]];
        t.rays.push(i as u32);
        t.cells += r.cell_count();
        // The origins all lie in one cell, so one of them is enough (below).
        t.bound.add_point(r.end);
    }
    for t in tasks.iter_mut().filter(|t| !t.rays.is_empty()) {
        t.bound.add_point(rays[t.rays[0] as usize].origin);
    }
    // Largest first, so the last task to start is a short one; the empty
    // ones go last and are left out.
    tasks.sort_by_key(|t| std::cmp::Reverse(t.cells));
    tasks.iter().filter(|t| !t.rays.is_empty()).count()
}

/// One task of a scan: its rays, the cells they saw, and (after step 2) the
/// pool slot of each of its bricks and whether another task shares it.
#[derive(Default)]
struct Task {
    rays: Vec<u32>,
    /// Cells its rays cross.
    cells: u64,
    /// Its rays' box.
    bound: PointBox,
    bits: Bits,
    slots: Vec<u32>,
    shared: Vec<bool>,
}

impl Task {
    /// Step 1: walks the task's rays into its bitsets.
    fn walk(
        &mut self,
        shape: &BrickShape,
        rays: &[FixedRay],
        walks: &Walkers,
        stop: &dyn Fn() -> bool,
    ) {
        let (lo, hi) = self.bound.bricks(shape);
        self.bits.reset(shape, lo, hi);
        walks.walk_rays(&mut self.bits, rays, &self.rays, stop);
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
