//! The map on the device: the brick table, the slot arrays, the cell pool
//! (split into pages of at most one storage binding each, so a map is
//! limited by device memory, not by a binding), the counters and the ray
//! buffer, with their growth and paging, the per-dispatch uniforms, the
//! submission of a pass and the read-backs. The executor ([`super::GpuEngine`])
//! owns one; `batch.rs` runs the stage list on it and `raygen.rs` writes
//! the `rays` stage's rays into its ray buffer.

use super::buffers::{bind_group, dispatch_size, Grow, Page};
use super::timer::{Stage, Timer};
use super::GpuContext;
use crate::engine::contract::{
    key_words, FixedRay, Params, COUNTERS, COUNTER_MISSING, RAY_COUNTERS, RAY_COUNTER_RAYS,
};
use crate::engine::fixed::UNKNOWN;
use crate::engine::key::BrickKey;
use crate::engine::{check_missing, keys_of_slots, rebuild_table, Capacity};
use crate::error::{Error, Result};
use crate::map::MapLayers;
use std::sync::Arc;

/// The map's bricks and cells on one device for the whole run, and the
/// buffers each batch's stages use beside them.
pub(super) struct DeviceMap {
    pub(super) ctx: Arc<GpuContext>,
    pub(super) capacity: Capacity,
    pub(super) table: Grow,
    pub(super) counters: wgpu::Buffer,
    pub(super) slot_keys: Grow,
    pub(super) stamps: Grow,
    pub(super) slot_local: Grow,
    pub(super) batch_slots: Grow,
    pub(super) marks: Grow,
    pub(super) rays: Grow,
    pub(super) gauss: Grow,
    pub(super) pages: Vec<Page>,
    pub(super) params: Vec<wgpu::Buffer>,
    /// Slots in use (known after each batch's `bricks`).
    pub(super) slots: u32,
    /// Slots whose cells are initialised (to UNKNOWN) on the device.
    pub(super) initialised: u32,
    /// The last batch number stamped.
    pub(super) batch: u32,
    pub(super) cells_log2: u32,
    /// Uniform buffers used so far in this batch.
    pub(super) dispatches: usize,
    /// A binding size below the device's, if set (see `with_binding_cap`).
    pub(super) binding_cap: Option<u64>,
    /// GPU time per stage, where the device has timestamp queries.
    pub(super) timer: Option<Timer>,
    /// Times the host waited for the device (read-backs), for benchmarks.
    pub(super) host_waits: std::cell::Cell<u64>,
}

impl DeviceMap {
    /// An empty map on `ctx`'s device (the initial brick table and slot
    /// arrays allocated).
    pub(super) fn new(ctx: Arc<GpuContext>) -> Result<Self> {
        let c = &ctx;
        let counters = c.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("counters"),
            size: (COUNTERS * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut e = DeviceMap {
            capacity: Capacity::INITIAL,
            table: Grow::new(c, "brick table"),
            counters,
            slot_keys: Grow::new(c, "slot keys"),
            stamps: Grow::new(c, "slot stamps"),
            slot_local: Grow::new(c, "slot batch indices"),
            batch_slots: Grow::new(c, "batch brick list"),
            marks: Grow::new(c, "marks"),
            rays: Grow::new(c, "rays"),
            gauss: Grow::new(c, "gaussian table"),
            pages: Vec::new(),
            params: Vec::new(),
            slots: 0,
            initialised: 0,
            batch: 0,
            cells_log2: 0,
            dispatches: 0,
            binding_cap: None,
            timer: Timer::new(&c.device, &c.queue),
            host_waits: Default::default(),
            ctx: ctx.clone(),
        };
        e.reserve_slot_arrays(Capacity::INITIAL)?;
        e.upload_table(&[], 0, Capacity::INITIAL)?;
        Ok(e)
    }

    pub(super) fn max_binding(&self) -> u64 {
        let device = self.ctx.max_binding();
        self.binding_cap.map_or(device, |c| c.min(device)) & !255
    }

    fn reserve_slot_arrays(&mut self, c: Capacity) -> Result<()> {
        let (ctx, max, s) = (self.ctx.clone(), self.max_binding(), c.slots as u64);
        self.slot_keys.reserve(&ctx, s * 16, max, true)?;
        self.stamps.reserve(&ctx, s * 4, max, true)?;
        self.slot_local.reserve(&ctx, s * 4, max, false)?;
        self.batch_slots.reserve(&ctx, s * 4, max, false)
    }

    fn upload_table(&mut self, slot_keys: &[u32], n: usize, c: Capacity) -> Result<()> {
        let table = rebuild_table(slot_keys, n, c);
        let bytes = (table.len() * 4) as u64;
        let (ctx, max) = (self.ctx.clone(), self.max_binding());
        self.table.reserve(&ctx, bytes, max, false)?;
        ctx.queue
            .write_buffer(&self.table.buffer, 0, bytemuck::cast_slice(&table));
        Ok(())
    }

    /// Grows the slot arrays and rebuilds the table (on the host, from the
    /// slots' keys) for `to`.
    pub(super) fn grow(&mut self, to: Capacity) -> Result<()> {
        let n = self.slots.min(self.capacity.slots) as usize;
        let keys: Vec<u32> =
            bytemuck::pod_collect_to_vec(&self.read(&self.slot_keys.buffer, n as u64 * 16)?);
        self.reserve_slot_arrays(to)?;
        self.upload_table(&keys, n, to)?;
        self.capacity = to;
        Ok(())
    }

    /// A uniform buffer per dispatch of a batch (all in flight at once).
    pub(super) fn params_buffer(&mut self, p: &Params) -> wgpu::Buffer {
        let i = self.dispatches;
        self.dispatches += 1;
        while self.params.len() <= i {
            self.params
                .push(self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("params"),
                    size: std::mem::size_of::<Params>() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }));
        }
        self.ctx
            .queue
            .write_buffer(&self.params[i], 0, bytemuck::bytes_of(p));
        self.params[i].clone()
    }

    /// The counters, and the `rays` stage's after them when `rays` is given,
    /// in one wait.
    pub(super) fn read_counters(&self, rays: Option<&wgpu::Buffer>) -> Result<Vec<u32>> {
        let mut srcs = vec![(&self.counters, (COUNTERS * 4) as u64)];
        srcs.extend(rays.map(|r| (r, (RAY_COUNTERS * 4) as u64)));
        Ok(bytemuck::pod_collect_to_vec(&self.read_many(&srcs)?))
    }

    /// Copies the `rays` stage's ray count (the first word of `count`) into
    /// the `n_rays` of a dispatch's uniform block, on the device: the host
    /// sizes that dispatch for the most rays there can be and need not wait
    /// for the count.
    pub(super) fn n_rays_from(&self, count: &wgpu::Buffer, params: &wgpu::Buffer) {
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(count, (RAY_COUNTER_RAYS * 4) as u64, params, 0, 4);
        self.ctx.queue.submit([enc.finish()]);
    }

    /// Sets the first three counters. The missing count is left alone: the
    /// previous batch's `traverse` may still add to it.
    pub(super) fn write_counters(&self, c: [u32; COUNTER_MISSING]) {
        self.ctx
            .queue
            .write_buffer(&self.counters, 0, bytemuck::cast_slice(&c));
    }

    /// Rays per dispatch: as many as one binding holds.
    pub(super) fn chunk_rays(&self) -> usize {
        (self.max_binding() / std::mem::size_of::<FixedRay>() as u64) as usize
    }

    pub(super) fn upload_rays(&mut self, chunk: &[FixedRay]) -> Result<()> {
        let (ctx, max) = (self.ctx.clone(), self.max_binding());
        self.rays.reserve(
            &ctx,
            (std::mem::size_of_val(chunk) as u64).max(32),
            max,
            false,
        )?;
        ctx.queue
            .write_buffer(&self.rays.buffer, 0, bytemuck::cast_slice(chunk));
        Ok(())
    }

    /// Slots one page holds.
    pub(super) fn page_slots(&self) -> u32 {
        (self.max_binding() >> (self.cells_log2 + 2)).min(u32::MAX as u64) as u32
    }

    /// Adds pages and grows the last one so the pool holds `self.slots`
    /// slots; new slots' cells become UNKNOWN (counts start at zero, as new
    /// buffer bytes do).
    pub(super) fn reserve_pool(&mut self, counts: bool) -> Result<()> {
        let ctx = self.ctx.clone();
        let per_page = self.page_slots();
        let max = (per_page as u64) << (self.cells_log2 + 2);
        let pages_needed = self.slots.div_ceil(per_page) as usize;
        while self.pages.len() < pages_needed {
            self.pages.push(Page {
                cells: Grow::new(&ctx, "map cells"),
                hits: Grow::new(&ctx, "hit counts"),
                misses: Grow::new(&ctx, "miss counts"),
            });
        }
        for (p, page) in self.pages.iter_mut().enumerate() {
            let first = p as u32 * per_page;
            let used = self.slots.saturating_sub(first).min(per_page) as u64;
            let bytes = used << (self.cells_log2 + 2);
            page.cells.reserve(&ctx, bytes, max, true)?;
            if counts {
                page.hits.reserve(&ctx, bytes, max, true)?;
                page.misses.reserve(&ctx, bytes, max, true)?;
            }
        }
        // UNKNOWN into the new slots, a few MiB per write.
        const CHUNK: usize = 1 << 20;
        let fresh = vec![UNKNOWN; CHUNK];
        let mut cell = (self.initialised as u64) << self.cells_log2;
        let end = (self.slots as u64) << self.cells_log2;
        let page_cells = (per_page as u64) << self.cells_log2;
        while cell < end {
            let page = (cell / page_cells) as usize;
            let offset = cell % page_cells;
            let n = (end - cell).min(page_cells - offset).min(CHUNK as u64);
            ctx.queue.write_buffer(
                &self.pages[page].cells.buffer,
                offset * 4,
                bytemuck::cast_slice(&fresh[..n as usize]),
            );
            cell += n;
        }
        self.initialised = self.slots;
        Ok(())
    }

    pub(super) fn bind(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        bind_group(
            &self.ctx.device,
            &pipeline.get_bind_group_layout(0),
            buffers,
        )
    }

    pub(super) fn submit(
        &mut self,
        stage: Stage,
        pipeline: &wgpu::ComputePipeline,
        bind: &wgpu::BindGroup,
        invocations: u32,
    ) -> Result<()> {
        let ctx = self.ctx.clone();
        if let Some(t) = self.timer.as_mut().filter(|t| !t.has_room()) {
            t.read_back(&ctx.device, &ctx.queue)?;
            self.host_waits.set(self.host_waits.get() + 1);
        }
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        {
            let (x, y) = dispatch_size(&ctx, invocations);
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes: self.timer.as_mut().map(|t| t.writes(stage)),
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
        ctx.queue.submit([enc.finish()]);
        Ok(())
    }

    /// Reads a buffer back to the host (waits for the work before it).
    pub(super) fn read(&self, src: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>> {
        self.read_many(&[(src, bytes)])
    }

    /// Reads the first bytes of several buffers back to the host, one after
    /// another in one vector, in one wait for the device.
    pub(super) fn read_many(&self, srcs: &[(&wgpu::Buffer, u64)]) -> Result<Vec<u8>> {
        let bytes: u64 = srcs.iter().map(|s| s.1).sum();
        if bytes == 0 {
            return Ok(Vec::new());
        }
        self.host_waits.set(self.host_waits.get() + 1);
        let ctx = &self.ctx;
        let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let mut at = 0;
        for &(src, n) in srcs {
            enc.copy_buffer_to_buffer(src, 0, &staging, at, n);
            at += n;
        }
        ctx.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        ctx.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(e.to_string()))?;
        rx.recv()
            .map_err(|e| Error::Gpu(e.to_string()))?
            .map_err(|e| Error::Gpu(e.to_string()))?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| Error::Gpu(e.to_string()))?
            .to_vec();
        staging.unmap();
        ctx.check_errors()?;
        Ok(data)
    }

    /// The brick of each slot and the slot-major layers, read back.
    pub(super) fn snapshot(&mut self, counts: bool) -> Result<(Vec<BrickKey>, MapLayers)> {
        let c = self.read_counters(None)?;
        check_missing(c[COUNTER_MISSING])?;
        let n = self.slots as usize;
        let words: Vec<u32> =
            bytemuck::pod_collect_to_vec(&self.read(&self.slot_keys.buffer, n as u64 * 16)?);
        let per_page = self.page_slots() as u64;
        let mut layers = MapLayers::default();
        for (i, page) in self.pages.iter().enumerate() {
            let used = (n as u64).saturating_sub(i as u64 * per_page).min(per_page);
            let bytes = used << (self.cells_log2 + 2);
            layers.cells.extend(bytemuck::pod_collect_to_vec::<u8, i32>(
                &self.read(&page.cells.buffer, bytes)?,
            ));
            if counts {
                layers.hits.extend(bytemuck::pod_collect_to_vec::<u8, u32>(
                    &self.read(&page.hits.buffer, bytes)?,
                ));
                layers
                    .misses
                    .extend(bytemuck::pod_collect_to_vec::<u8, u32>(
                        &self.read(&page.misses.buffer, bytes)?,
                    ));
            }
        }
        Ok((keys_of_slots(&words, n), layers))
    }

    /// Replaces the map with `keys`' bricks and `layers`' cells.
    pub(super) fn load(
        &mut self,
        params: &Params,
        keys: &[BrickKey],
        layers: MapLayers,
    ) -> Result<()> {
        let ctx = self.ctx.clone();
        let n = keys.len() as u32;
        self.cells_log2 = params.cells_log2();
        let capacity = self.capacity.for_slots(n);
        let words: Vec<u32> = keys
            .iter()
            .flat_map(|&k| {
                let w = key_words(k);
                [w[0], w[1], w[2], 0]
            })
            .collect();
        self.reserve_slot_arrays(capacity)?;
        if !words.is_empty() {
            ctx.queue
                .write_buffer(&self.slot_keys.buffer, 0, bytemuck::cast_slice(&words));
        }
        self.upload_table(&words, n as usize, capacity)?;
        self.capacity = capacity;
        self.slots = n;
        self.write_counters([n, 0, 0]);
        let counts = params.counts == 1;
        self.reserve_pool(counts)?;
        let page_cells = (self.page_slots() as usize) << self.cells_log2;
        for (p, page) in self.pages.iter().enumerate() {
            let cells = p * page_cells..((p + 1) * page_cells).min(layers.cells.len());
            if cells.is_empty() {
                continue;
            }
            let write = |b: &wgpu::Buffer, v: &[u8]| ctx.queue.write_buffer(b, 0, v);
            write(
                &page.cells.buffer,
                bytemuck::cast_slice(&layers.cells[cells.clone()]),
            );
            if counts {
                write(
                    &page.hits.buffer,
                    bytemuck::cast_slice(&layers.hits[cells.clone()]),
                );
                write(
                    &page.misses.buffer,
                    bytemuck::cast_slice(&layers.misses[cells]),
                );
            }
        }
        ctx.check_errors()
    }
}
