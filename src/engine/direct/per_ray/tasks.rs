//! The tasks of one scan under per-ray: how its rays are split among
//! quadrant tasks, the cells as the tasks share them, and the walk of one
//! task's rays (the parent module's doc, step 2).

use super::*;

/// How a scan's rays are split among tasks (module doc, step 2).
pub(super) struct Plan {
    /// The rays of each quadrant task (indices into the scan's rays).
    pub(super) tasks: Vec<Vec<u32>>,
    /// Rays walked on one thread after the tasks.
    pub(super) serial: Vec<u32>,
    /// The origin cell's coordinate on each split axis, or None: cells with
    /// such a coordinate are deferred by the tasks.
    pub(super) split: [Option<i32>; 3],
}

impl Plan {
    pub(super) fn of(rays: &[FixedRay]) -> Plan {
        let cell = |p: [i32; 3]| p.map(|v| v >> FRAC_BITS);
        let o = rays.first().map(|r| cell(r.origin)).unwrap_or_default();
        let one_origin = rays.iter().all(|r| cell(r.origin) == o);
        if !one_origin {
            return Plan {
                tasks: Vec::new(),
                serial: (0..rays.len() as u32).collect(),
                split: [None; 3],
            };
        }
        // Quadrants of x and y, not octants: a lidar's near-horizontal beams
        // stay in the origin's z slab for metres, and would all be deferred.
        let axes = 2;
        let mut tasks = vec![Vec::new(); 1 << axes];
        let mut serial = Vec::new();
        for (i, r) in rays.iter().enumerate() {
            let e = cell(r.end);
            if (0..axes).any(|a| e[a] == o[a]) {
                serial.push(i as u32);
            } else {
                let t = (0..axes).fold(0, |t, a| t | (((e[a] > o[a]) as usize) << a));
                tasks[t].push(i as u32);
            }
        }
        tasks.retain(|t| !t.is_empty());
        // Largest first, so the last task to start is a short one.
        tasks.sort_by_key(|t| std::cmp::Reverse(t.len()));
        let mut split = [None; 3];
        for a in 0..axes {
            split[a] = Some(o[a]);
        }
        Plan {
            tasks,
            serial,
            split,
        }
    }
}

/// What a task leaves for the serial part: deferred cells, as (cell index,
/// increment) for hits and (cell index, increment, kind) for the rest.
#[derive(Default)]
pub(super) struct TaskOut {
    pub(super) hits: Vec<(usize, i32)>,
    pub(super) frees: Vec<(usize, i32, Kind)>,
    pub(super) missing: u64,
}

/// The map's cells as the tasks share them. Each cell is only ever touched
/// by the one task that owns it (or, deferred, by the serial part), so plain
/// relaxed loads and stores suffice.
pub(super) struct CellsView<'a> {
    pub(super) params: &'a Params,
    pub(super) gauss: &'a [i32],
    pub(super) stamp: u8,
    pub(super) words: &'a [AtomicU32],
    pub(super) sums: &'a [AtomicI32],
    pub(super) sum_hits: &'a [AtomicU32],
    pub(super) sum_frees: &'a [AtomicU32],
}

impl CellsView<'_> {
    /// One cell's evidence from one ray: adds to the batch's sums.
    #[inline]
    pub(super) fn visit(&self, j: usize, inc: i32, kind: Kind) {
        let w = self.words[j].load(Relaxed);
        self.words[j].store((w & !STAMP_MASK) | self.stamp as u32, Relaxed);
        let s = &self.sums[j];
        s.store(s.load(Relaxed).wrapping_add(inc), Relaxed);
        let count = match kind {
            Kind::Hit => Some(&self.sum_hits[j]),
            Kind::Free => Some(&self.sum_frees[j]),
            Kind::Tail => None,
        };
        if let Some(c) = count {
            c.store(c.load(Relaxed) + 1, Relaxed);
        }
    }

    /// The increment of step `k` of `ray`, 0 when the cell takes no
    /// evidence.
    #[inline]
    pub(super) fn increment(&self, ray: &FixedRay, k: u32, kind: Kind) -> i32 {
        increment(self.params, self.gauss, ray, k, kind)
    }
}

/// Walks rays over the window's bricks.
pub(super) struct Walker<'a> {
    pub(super) shape: BrickShape,
    pub(super) tiles: &'a Tiles,
    pub(super) window: &'a Window,
    pub(super) index: &'a FxHashMap<BrickKey, u32>,
}

impl Walker<'_> {
    /// One task: its rays' hits, then their free passes; cells on the split
    /// planes are deferred.
    pub(super) fn run<'r>(
        &self,
        cells: &CellsView,
        rays: impl Iterator<Item = &'r FixedRay> + Clone,
        split: [Option<i32>; 3],
    ) -> TaskOut {
        let mut out = TaskOut::default();
        let mut hits = Vec::new();
        out.missing += self.hits(cells, rays.clone(), split, &mut hits);
        out.hits = hits;
        let mut frees = Vec::new();
        out.missing += self.frees(cells, rays, split, &mut frees);
        out.frees = frees;
        out
    }

    #[inline]
    pub(super) fn cell_index(&self, c: [i32; 3]) -> Option<usize> {
        let slot = brick_slot(self.window, self.shape.brick_of(c), self.index);
        (slot != EMPTY)
            .then(|| (slot as usize) * self.shape.cells_per_brick() + self.tiles.of_cell(c))
    }

    /// Applies the hit cells of `rays`, deferring those with a coordinate in
    /// `split`; returns the cells that had no brick.
    pub(super) fn hits<'r>(
        &self,
        cells: &CellsView,
        rays: impl Iterator<Item = &'r FixedRay>,
        split: [Option<i32>; 3],
        deferred: &mut Vec<(usize, i32)>,
    ) -> u64 {
        let mut missing = 0;
        for ray in rays.filter(|r| r.is_hit()) {
            let c = hit_cell(ray);
            let inc = cells.increment(ray, ray.hit_step, Kind::Hit);
            if inc == 0 {
                continue;
            }
            let Some(j) = self.cell_index(c) else {
                missing += 1;
                continue;
            };
            if (0..3).any(|a| split[a] == Some(c[a])) {
                deferred.push((j, inc));
            } else {
                cells.visit(j, inc, Kind::Hit);
            }
        }
        missing
    }

    /// The free passes of `rays`: every cell but the hit cell (and a miss
    /// ray's end cell); cells with a coordinate in `split` are deferred.
    pub(super) fn frees<'r>(
        &self,
        cells: &CellsView,
        rays: impl Iterator<Item = &'r FixedRay>,
        split: [Option<i32>; 3],
        deferred: &mut Vec<(usize, i32, Kind)>,
    ) -> u64 {
        let shape = self.shape;
        let cpb = shape.cells_per_brick();
        let mut missing = 0;
        for ray in rays {
            let mut w = Walk::start(ray.origin, ray.end, [FRAC_BITS; 3]);
            let mut brick = [i32::MIN; 3];
            let mut base = None;
            let mut k = 0u32;
            loop {
                let last = w.done();
                if last && !ray.is_hit() {
                    break;
                }
                let kind = kind_at(ray, k);
                if kind != Kind::Hit {
                    let inc = cells.increment(ray, k, kind);
                    let c = w.cell();
                    let b = shape.brick_of(c);
                    if b != brick {
                        brick = b;
                        let slot = brick_slot(self.window, b, self.index);
                        base = (slot != EMPTY).then_some(slot as usize * cpb);
                    }
                    match base {
                        None => missing += 1,
                        Some(_) if inc == 0 => {}
                        Some(base) => {
                            let j = base + self.tiles.of_cell(c);
                            if (0..3).any(|a| split[a] == Some(c[a])) {
                                deferred.push((j, inc, kind));
                            } else {
                                cells.visit(j, inc, kind);
                            }
                        }
                    }
                }
                if last {
                    break;
                }
                k += 1;
                w.step();
            }
        }
        missing
    }
}

/// The cell of a hit ray's measurement: its end cell, unless the Gaussian
/// model walks on past it.
pub(super) fn hit_cell(ray: &FixedRay) -> [i32; 3] {
    if ray.hit_step as u64 + 1 == ray.cell_count() {
        return ray.end.map(|v| v >> FRAC_BITS);
    }
    let mut w = Walk::start(ray.origin, ray.end, [FRAC_BITS; 3]);
    for _ in 0..ray.hit_step {
        w.step();
    }
    w.cell()
}
