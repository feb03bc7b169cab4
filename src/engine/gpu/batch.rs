//! One batch on the GPU executor: how each step of the stage list
//! ([`crate::engine::run_stages`]) runs on the device. Rays are uploaded in
//! chunks of one binding each (one chunk stays on the device between
//! `bricks` and `traverse`); rays the `rays` stage made stay on the device.

use super::device_map::DeviceMap;
use super::raygen::{ray_counts, RayGen};
use super::timer::Stage;
use crate::engine::contract::{
    FixedRay, Params, RawScan, RayCounts, COUNTERS, COUNTER_BATCH_BRICKS, COUNTER_MISSING,
    COUNTER_OVERFLOW, COUNTER_SLOTS,
};
use crate::engine::stages::rays::generate;
use crate::engine::{bricks_in, check_missing, mark_bytes, BrickCounts, Capacity, Stages};
use crate::error::Result;
use std::borrow::Cow;

/// A chunk of a batch's rays: the rays to upload (None: already on the
/// device) and how many.
type RayChunk<'a> = (Option<&'a [FixedRay]>, u32);

/// One batch on the map on the device: its rays on the host, or
/// (`resident`) the count the `rays` stage left in the device's ray buffer.
pub(super) struct GpuBatch<'a> {
    pub(super) e: &'a mut DeviceMap,
    pub(super) raygen: &'a mut RayGen,
    pub(super) rays: Cow<'a, [FixedRay]>,
    pub(super) resident: Option<u32>,
    pub(super) pending: Option<Pending>,
    pub(super) raw: &'a [RawScan],
    pub(super) gauss: &'a [i32],
    /// What `rays` made (known after `bricks`).
    pub(super) counts: RayCounts,
}

/// A `rays` stage's count still on the device: until `bricks` reads it,
/// [`GpuBatch::resident`] holds the most rays there can be, which the
/// dispatches are sized for.
pub(super) struct Pending {
    most: u64,
    readings: u64,
    fixed: usize,
}

/// The batch's rays in chunks of `per_chunk` each: `(rays to upload,
/// count)`, or, for rays the `rays` stage left on the device, one chunk with
/// nothing to upload.
fn ray_chunks(rays: &[FixedRay], resident: Option<u32>, per_chunk: usize) -> Vec<RayChunk<'_>> {
    match resident {
        Some(0) => Vec::new(),
        Some(n) => vec![(None, n)],
        None => rays
            .chunks(per_chunk)
            .map(|c| (Some(c), c.len() as u32))
            .collect(),
    }
}

impl Stages for GpuBatch<'_> {
    fn rays(&mut self) -> Result<u64> {
        let raw = self.raw;
        let readings: u64 = raw.iter().map(|s| s.params.n_readings as u64).sum();
        let fixed = self.rays.len();
        let most = fixed as u64 + readings;
        if raw.is_empty() {
            return Ok(most);
        }
        let e = &mut *self.e;
        let max = e.max_binding();
        let dirs_fit = raw
            .iter()
            .all(|s| std::mem::size_of_val(s.sensor.dirs.as_slice()) as u64 <= max);
        let words: u64 = raw.iter().map(|s| s.words.len() as u64 * 4).sum();
        // Rays the stage makes stay in one binding; a batch that would need
        // several (or a sensor table or readings past one) gets its rays from
        // the CPU twin instead, which makes the same rays.
        if most > e.chunk_rays() as u64 || !dirs_fit || words > max {
            self.counts = generate(raw, self.rays.to_mut());
            return Ok(most);
        }
        self.raygen.generate(e, &self.rays, raw, most)?;
        self.resident = Some(most as u32);
        self.pending = Some(Pending {
            most,
            readings,
            fixed,
        });
        Ok(most)
    }

    fn ray_counts(&self) -> RayCounts {
        self.counts
    }

    fn host_rays(&self) -> (&[FixedRay], &[RawScan]) {
        let on_device = if self.pending.is_some() {
            self.raw
        } else {
            &[]
        };
        (&self.rays, on_device)
    }

    fn capacity(&self) -> Capacity {
        self.e.capacity
    }

    fn slots(&self) -> u32 {
        self.e.slots
    }

    fn grow(&mut self, to: Capacity) -> Result<()> {
        self.e.grow(to)
    }

    fn next_batch(&mut self) -> u32 {
        self.e.batch += 1;
        self.e.batch
    }

    fn bricks(&mut self, params: &Params) -> Result<BrickCounts> {
        let e = &mut *self.e;
        let ctx = e.ctx.clone();
        e.write_counters([e.slots, 0, 0]);
        for (chunk, n) in ray_chunks(&self.rays, self.resident, e.chunk_rays()) {
            if let Some(chunk) = chunk {
                e.upload_rays(chunk)?;
            }
            let p = e.params_buffer(&Params {
                n_rays: n,
                ..*params
            });
            if self.pending.is_some() {
                e.n_rays_from(self.raygen.counters(), &p);
            }
            let bind = e.bind(
                &ctx.bricks,
                &[
                    &p,
                    &e.rays.buffer,
                    &e.table.buffer,
                    &e.counters,
                    &e.slot_keys.buffer,
                    &e.stamps.buffer,
                    &e.slot_local.buffer,
                    &e.batch_slots.buffer,
                ],
            );
            e.submit(Stage::Bricks, &ctx.bricks, &bind, n)?;
        }
        let pending = self.pending.as_ref();
        let c = e.read_counters(pending.map(|_| self.raygen.counters()))?;
        if let Some(p) = self.pending.take() {
            let (n, cell_updates) = ray_counts(&c[COUNTERS..], p.most)?;
            self.resident = Some(n);
            self.counts = RayCounts {
                rays: (n as usize - p.fixed) as u64,
                readings: p.readings,
                cell_updates,
            };
        }
        check_missing(c[COUNTER_MISSING])?;
        e.slots = c[COUNTER_SLOTS].min(e.capacity.slots);
        Ok(BrickCounts {
            batch_bricks: c[COUNTER_BATCH_BRICKS],
            overflow: c[COUNTER_OVERFLOW],
        })
    }

    fn reserve_pool(&mut self, params: &Params) -> Result<u32> {
        let e = &mut *self.e;
        let ctx = e.ctx.clone();
        e.reserve_pool(params.counts == 1)?;
        let max = e.max_binding();
        let gauss_bytes = std::mem::size_of_val(self.gauss) as u64;
        e.gauss.reserve(&ctx, gauss_bytes, max, false)?;
        ctx.queue
            .write_buffer(&e.gauss.buffer, 0, bytemuck::cast_slice(self.gauss));
        Ok(bricks_in(params, max))
    }

    fn clear_marks(&mut self, params: &Params) -> Result<()> {
        let e = &mut *self.e;
        let ctx = e.ctx.clone();
        let mark_bytes = mark_bytes(params, params.group_bricks as u64);
        e.marks.reserve(&ctx, mark_bytes, e.max_binding(), false)?;
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&e.marks.buffer, 0, Some(mark_bytes));
        ctx.queue.submit([enc.finish()]);
        Ok(())
    }

    fn traverse(&mut self, params: &Params) -> Result<()> {
        let e = &mut *self.e;
        let ctx = e.ctx.clone();
        let chunks = ray_chunks(&self.rays, self.resident, e.chunk_rays());
        for &(chunk, n_rays) in &chunks {
            // One chunk stays in the ray buffer from `bricks`.
            if let (Some(chunk), true) = (chunk, chunks.len() > 1) {
                e.upload_rays(chunk)?;
            }
            let p = e.params_buffer(&Params { n_rays, ..*params });
            let traverse = ctx.traverse(params.policy);
            let bind = e.bind(
                traverse,
                &[
                    &p,
                    &e.rays.buffer,
                    &e.table.buffer,
                    &e.slot_local.buffer,
                    &e.marks.buffer,
                    &e.counters,
                    &e.gauss.buffer,
                ],
            );
            e.submit(Stage::Traverse, traverse, &bind, n_rays)?;
        }
        Ok(())
    }

    fn update(&mut self, params: &Params) -> Result<()> {
        let e = &mut *self.e;
        let ctx = e.ctx.clone();
        let per_page = e.page_slots();
        let cells = ((params.group_bricks as u64) << e.cells_log2) as u32;
        let pages: Vec<[wgpu::Buffer; 3]> = e
            .pages
            .iter()
            .map(|p| {
                [
                    p.cells.buffer.clone(),
                    p.hits.buffer.clone(),
                    p.misses.buffer.clone(),
                ]
            })
            .collect();
        for (i, [c, hits, misses]) in pages.iter().enumerate() {
            let p = e.params_buffer(&Params {
                page_first: i as u32 * per_page,
                page_slots: per_page,
                ..*params
            });
            let bind = e.bind(
                &ctx.update,
                &[&p, &e.marks.buffer, &e.batch_slots.buffer, c, hits, misses],
            );
            e.submit(Stage::Update, &ctx.update, &bind, cells)?;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.e.ctx.check_errors()
    }
}
