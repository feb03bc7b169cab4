// Long: one executor; every stage's dispatch shares the device buffers, their
// growth and the paging, which live here and nowhere else.
//! The GPU executor: runs the WGSL stages with the map on the device for the
//! whole run. The brick table, the slot arrays and the cell pool grow as
//! bricks are added; the pool is split into pages of at most one storage
//! binding each, so a map is limited by device memory, not by a binding.
//! Per batch the host uploads rays and reads back four counters; for lidar
//! turns and depth images it uploads the raw readings instead, the `rays`
//! stage makes the rays on the device and the host reads back their count.
//! A batch whose rays would not fit one binding gets them from the CPU
//! twin (the same rays) and uploads them in chunks as any other batch.

use super::timer::{Stage, Timer};
use super::GpuContext;
use crate::engine::contract::{
    key_words, BatchInput, Params, RawScan, RayCounts, RayParams, COUNTERS, COUNTER_BATCH_BRICKS,
    COUNTER_MISSING, COUNTER_OVERFLOW, COUNTER_SLOTS, RAY_COUNTERS, RAY_COUNTER_CELLS_HI,
    RAY_COUNTER_CELLS_LO, RAY_COUNTER_RAYS, WORKGROUP,
};
use crate::engine::fixed::UNKNOWN;
use crate::engine::key::BrickKey;
use crate::engine::mapper::StageTime;
use crate::engine::ray::FixedRay;
use crate::engine::{
    check_missing, groups, keys_of_slots, rebuild_table, run_raw_on_host, Capacity, Engine,
};
use crate::error::{Error, Result};
use crate::map::MapLayers;
use std::sync::Arc;

/// A storage buffer that grows (by doubling) when a batch needs more.
struct Grow {
    buffer: wgpu::Buffer,
    usage: wgpu::BufferUsages,
    label: &'static str,
}

impl Grow {
    fn new(ctx: &GpuContext, label: &'static str) -> Self {
        let usage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        Grow {
            buffer: ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 256,
                usage,
                mapped_at_creation: false,
            }),
            usage,
            label,
        }
    }

    /// Makes room for `bytes`, at most `max`. New bytes are zero (wgpu
    /// zero-initialises buffers); old ones are copied over when `keep`.
    fn reserve(&mut self, ctx: &GpuContext, bytes: u64, max: u64, keep: bool) -> Result<()> {
        if bytes <= self.buffer.size() {
            return Ok(());
        }
        if bytes > max {
            return Err(Error::GpuLimit(format!(
                "the {} need {bytes} bytes, more than one storage binding of {} holds \
                 ({max} bytes); use a coarser resolution or --backend cpu",
                self.label, ctx.info.name
            )));
        }
        let size = bytes.next_power_of_two().clamp(256, max);
        let new = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(self.label),
            size,
            usage: self.usage,
            mapped_at_creation: false,
        });
        if keep {
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&self.buffer, 0, &new, 0, self.buffer.size());
            ctx.queue.submit([enc.finish()]);
        }
        self.buffer = new;
        Ok(())
    }
}

/// A chunk of a batch's rays: the rays to upload (None: already on the
/// device) and how many.
type RayChunk<'a> = (Option<&'a [FixedRay]>, u32);

/// The `rays` stage's buffers: the sensors' direction tables (kept for the
/// configurations seen last), the readings, the per-workgroup counts, the
/// counters, and a uniform block per part of a batch.
struct RayGen {
    sensors: Vec<(u64, wgpu::Buffer)>,
    words: Grow,
    groups: Grow,
    counters: wgpu::Buffer,
    params: Vec<wgpu::Buffer>,
}

/// Direction tables a GPU engine keeps (a run rarely has more than one sensor).
const SENSOR_CACHE: usize = 4;

impl RayGen {
    fn new(ctx: &GpuContext) -> Self {
        RayGen {
            sensors: Vec::new(),
            words: Grow::new(ctx, "raw readings"),
            groups: Grow::new(ctx, "reading group counts"),
            counters: ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ray counters"),
                size: (RAY_COUNTERS * 4) as u64,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            params: Vec::new(),
        }
    }

    /// The direction table of `sensor`, uploaded the first time it is seen.
    fn sensor(
        &mut self,
        ctx: &GpuContext,
        sensor: &crate::engine::contract::SensorRays,
    ) -> wgpu::Buffer {
        if let Some((_, b)) = self.sensors.iter().find(|(id, _)| *id == sensor.id) {
            return b.clone();
        }
        let bytes: &[u8] = bytemuck::cast_slice(&sensor.dirs);
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sensor directions"),
            size: (bytes.len() as u64).max(16),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        ctx.queue.write_buffer(&buffer, 0, bytes);
        if self.sensors.len() >= SENSOR_CACHE {
            self.sensors.remove(0);
        }
        self.sensors.push((sensor.id, buffer.clone()));
        buffer
    }

    fn params(&mut self, ctx: &GpuContext, i: usize, p: &RayParams) -> wgpu::Buffer {
        while self.params.len() <= i {
            self.params
                .push(ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("ray params"),
                    size: std::mem::size_of::<RayParams>() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }));
        }
        ctx.queue
            .write_buffer(&self.params[i], 0, bytemuck::bytes_of(p));
        self.params[i].clone()
    }
}

/// One page of the cell pool: the cells of slots `first..first + page_slots`.
struct Page {
    cells: Grow,
    hits: Grow,
    misses: Grow,
}

/// The GPU engine: the map's bricks and cells live on one device for the
/// whole run, and each batch runs the WGSL stages there.
pub struct GpuEngine {
    ctx: Arc<GpuContext>,
    capacity: Capacity,
    table: Grow,
    counters: wgpu::Buffer,
    slot_keys: Grow,
    stamps: Grow,
    slot_local: Grow,
    batch_slots: Grow,
    marks: Grow,
    rays: Grow,
    gauss: Grow,
    /// The `rays` stage's buffers (raw readings in, rays into `rays`).
    raygen: RayGen,
    pages: Vec<Page>,
    params: Vec<wgpu::Buffer>,
    /// Slots in use (known after each batch's `bricks`).
    slots: u32,
    /// Slots whose cells are initialised (to UNKNOWN) on the device.
    initialised: u32,
    /// The last batch number stamped.
    batch: u32,
    cells_log2: u32,
    /// Uniform buffers used so far in this batch.
    dispatches: usize,
    /// A binding size below the device's, if set (see `with_binding_cap`).
    binding_cap: Option<u64>,
    /// GPU time per stage, where the device has timestamp queries.
    timer: Option<Timer>,
}

/// A bind group of `buffers`, bound in order (binding i = buffers[i]).
fn bind_group(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    buffers: &[&wgpu::Buffer],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = buffers
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout,
        entries: &entries,
    })
}

fn dispatch_size(ctx: &GpuContext, invocations: u32) -> (u32, u32) {
    let groups = invocations.div_ceil(WORKGROUP).max(1);
    let max_x = ctx.limits.max_compute_workgroups_per_dimension.max(1);
    let x = groups.min(max_x);
    (x, groups.div_ceil(x))
}

impl GpuEngine {
    /// An engine on `ctx`'s device with an empty map (the initial brick table
    /// and slot arrays allocated).
    pub fn new(ctx: Arc<GpuContext>) -> Result<Self> {
        let c = &ctx;
        let counters = c.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("counters"),
            size: (COUNTERS * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut e = GpuEngine {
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
            raygen: RayGen::new(c),
            pages: Vec::new(),
            params: Vec::new(),
            slots: 0,
            initialised: 0,
            batch: 0,
            cells_log2: 0,
            dispatches: 0,
            binding_cap: None,
            timer: Timer::new(&c.device, &c.queue),
            ctx: ctx.clone(),
        };
        e.reserve_slot_arrays(Capacity::INITIAL)?;
        e.upload_table(&[], 0, Capacity::INITIAL)?;
        Ok(e)
    }

    /// The device this engine runs on.
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// An engine that binds at most `bytes` per buffer, as a device with a
    /// smaller limit would: tests force many pages, groups and ray chunks on
    /// small maps with it. The map does not change.
    pub fn with_binding_cap(mut self, bytes: u64) -> Self {
        self.binding_cap = Some(bytes.max(4096));
        self
    }

    fn max_binding(&self) -> u64 {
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
    fn grow(&mut self, to: Capacity) -> Result<()> {
        let n = self.slots.min(self.capacity.slots) as usize;
        let keys: Vec<u32> =
            bytemuck::pod_collect_to_vec(&self.read(&self.slot_keys.buffer, n as u64 * 16)?);
        self.reserve_slot_arrays(to)?;
        self.upload_table(&keys, n, to)?;
        self.capacity = to;
        Ok(())
    }

    /// A uniform buffer per dispatch of a batch (all in flight at once).
    fn params_buffer(&mut self, p: &Params) -> wgpu::Buffer {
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

    fn read_counters(&self) -> Result<[u32; COUNTERS]> {
        let v: Vec<u32> = bytemuck::pod_collect_to_vec(&self.read(&self.counters, 16)?);
        Ok([v[0], v[1], v[2], v[3]])
    }

    /// Sets the first three counters. The missing count is left alone: the
    /// previous batch's `traverse` may still add to it.
    fn write_counters(&self, c: [u32; COUNTER_MISSING]) {
        self.ctx
            .queue
            .write_buffer(&self.counters, 0, bytemuck::cast_slice(&c));
    }

    /// Rays per dispatch: as many as one binding holds.
    fn chunk_rays(&self) -> usize {
        (self.max_binding() / std::mem::size_of::<FixedRay>() as u64) as usize
    }

    /// The batch's rays in chunks of one binding each: `(rays to upload,
    /// count)`, or, for rays the `rays` stage left on the device, one chunk
    /// with nothing to upload.
    fn ray_chunks<'a>(&self, batch: &BatchInput<'a>, resident: Option<u32>) -> Vec<RayChunk<'a>> {
        match resident {
            Some(0) => Vec::new(),
            Some(n) => vec![(None, n)],
            None => batch
                .rays
                .chunks(self.chunk_rays())
                .map(|c| (Some(c), c.len() as u32))
                .collect(),
        }
    }

    /// Runs `bricks` over every chunk of rays until no insertion overflows;
    /// returns the params that held and the batch's brick count.
    fn run_bricks(&mut self, batch: &BatchInput, chunks: &[RayChunk]) -> Result<(Params, u32)> {
        let ctx = self.ctx.clone();
        loop {
            self.batch += 1;
            let params = self.capacity.bricks_params(self.batch, &batch.params);
            self.write_counters([self.slots, 0, 0]);
            for &(chunk, n) in chunks {
                if let Some(chunk) = chunk {
                    self.upload_rays(chunk)?;
                }
                let p = self.params_buffer(&Params {
                    n_rays: n,
                    ..params
                });
                let bind = self.bind(
                    &ctx.bricks,
                    &[
                        &p,
                        &self.rays.buffer,
                        &self.table.buffer,
                        &self.counters,
                        &self.slot_keys.buffer,
                        &self.stamps.buffer,
                        &self.slot_local.buffer,
                        &self.batch_slots.buffer,
                    ],
                );
                self.submit(Stage::Bricks, &ctx.bricks, &bind, n)?;
            }
            let c = self.read_counters()?;
            check_missing(c[COUNTER_MISSING])?;
            self.slots = c[COUNTER_SLOTS].min(self.capacity.slots);
            if c[COUNTER_OVERFLOW] == 0 {
                return Ok((params, c[COUNTER_BATCH_BRICKS]));
            }
            self.grow(self.capacity.after_overflow())?;
        }
    }

    /// The `rays` stage: writes `fixed`, then the rays of every part of
    /// `raw` (in order, compacted), into the ray buffer, which holds `most`
    /// rays. Returns the rays written and the cell updates of those made.
    fn generate(&mut self, fixed: &[FixedRay], raw: &[RawScan], most: u64) -> Result<(u32, u64)> {
        let (ctx, max) = (self.ctx.clone(), self.max_binding());
        let ray_bytes = most * std::mem::size_of::<FixedRay>() as u64;
        self.rays.reserve(&ctx, ray_bytes.max(32), max, false)?;
        if !fixed.is_empty() {
            ctx.queue
                .write_buffer(&self.rays.buffer, 0, bytemuck::cast_slice(fixed));
        }
        let mut words = Vec::new();
        let mut parts = Vec::with_capacity(raw.len());
        let mut n_groups = 0u32;
        for s in raw {
            let p = RayParams {
                word_offset: words.len() as u32,
                group_first: n_groups,
                ..s.params
            };
            words.extend_from_slice(&s.words);
            n_groups += p.n_readings.div_ceil(WORKGROUP);
            parts.push(p);
        }
        let g = &mut self.raygen;
        g.words
            .reserve(&ctx, (words.len() as u64 * 4).max(16), max, false)?;
        ctx.queue
            .write_buffer(&g.words.buffer, 0, bytemuck::cast_slice(&words));
        let group_bytes = (n_groups as u64 * 4).max(16);
        g.groups.reserve(&ctx, group_bytes, max, false)?;
        let start = [fixed.len() as u32, 0, 0, 0];
        ctx.queue
            .write_buffer(&g.counters, 0, bytemuck::cast_slice(&start));
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&g.groups.buffer, 0, Some(group_bytes));
        for (i, (s, p)) in raw.iter().zip(&parts).enumerate() {
            let uniform = g.params(&ctx, i, p);
            let dirs = g.sensor(&ctx, &s.sensor);
            let buffers = [
                &uniform,
                &g.words.buffer,
                &dirs,
                &g.groups.buffer,
                &self.rays.buffer,
                &g.counters,
            ];
            let bind = bind_group(&ctx.device, &ctx.rays.layout, &buffers);
            let (x, y) = dispatch_size(&ctx, p.n_readings);
            for (pipeline, size) in [
                (&ctx.rays.count, (x, y)),
                (&ctx.rays.offsets, (1, 1)),
                (&ctx.rays.main, (x, y)),
            ] {
                let timer = self.timer.as_mut().filter(|t| t.has_room());
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: None,
                    timestamp_writes: timer.map(|t| t.writes(Stage::Rays)),
                });
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(size.0, size.1, 1);
            }
        }
        ctx.queue.submit([enc.finish()]);
        let c: Vec<u32> = bytemuck::pod_collect_to_vec(
            &self.read(&self.raygen.counters, (RAY_COUNTERS * 4) as u64)?,
        );
        let n = c[RAY_COUNTER_RAYS];
        if n as u64 > most {
            return Err(Error::Internal(format!(
                "the rays stage wrote {n} rays, more than the {most} readings and rays it had"
            )));
        }
        let cells = c[RAY_COUNTER_CELLS_LO] as u64 | (c[RAY_COUNTER_CELLS_HI] as u64) << 32;
        Ok((n, cells))
    }

    /// The rays the `rays` stage makes on the device of `raw`, read back
    /// (what `run_raw` maps, for tests and tools), with the cell updates.
    pub fn generate_rays(&mut self, raw: &[RawScan]) -> Result<(Vec<FixedRay>, u64)> {
        let most: u64 = raw.iter().map(|s| s.params.n_readings as u64).sum();
        let (n, cells) = self.generate(&[], raw, most)?;
        let bytes = n as u64 * std::mem::size_of::<FixedRay>() as u64;
        let rays = bytemuck::pod_collect_to_vec(&self.read(&self.rays.buffer, bytes)?);
        Ok((rays, cells))
    }

    fn upload_rays(&mut self, chunk: &[FixedRay]) -> Result<()> {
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
    fn page_slots(&self) -> u32 {
        (self.max_binding() >> (self.cells_log2 + 2)).min(u32::MAX as u64) as u32
    }

    /// Adds pages and grows the last one so the pool holds `self.slots`
    /// slots; new slots' cells become UNKNOWN (counts start at zero, as new
    /// buffer bytes do).
    fn reserve_pool(&mut self, counts: bool) -> Result<()> {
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

    fn bind(&self, pipeline: &wgpu::ComputePipeline, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        bind_group(
            &self.ctx.device,
            &pipeline.get_bind_group_layout(0),
            buffers,
        )
    }

    fn submit(
        &mut self,
        stage: Stage,
        pipeline: &wgpu::ComputePipeline,
        bind: &wgpu::BindGroup,
        invocations: u32,
    ) -> Result<()> {
        let ctx = self.ctx.clone();
        if let Some(t) = self.timer.as_mut().filter(|t| !t.has_room()) {
            t.read_back(&ctx.device, &ctx.queue)?;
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
    fn read(&self, src: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>> {
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let ctx = &self.ctx;
        let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, 0, &staging, 0, bytes);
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
}

impl GpuEngine {
    /// Runs the stages after `rays`; `resident`: the batch's rays are
    /// already on the device (that many, in the ray buffer).
    fn run_stages(&mut self, batch: &BatchInput, resident: Option<u32>) -> Result<()> {
        let ctx = self.ctx.clone();
        self.cells_log2 = batch.params.cells_log2();
        let grown = self.capacity.for_slots(self.slots);
        if grown != self.capacity {
            self.grow(grown)?;
        }
        self.dispatches = 0;
        let chunks = self.ray_chunks(batch, resident);
        let (mut params, n) = self.run_bricks(batch, &chunks)?;
        let counts = params.counts == 1;
        self.reserve_pool(counts)?;
        let (max, cpb) = (self.max_binding(), 1u64 << self.cells_log2);
        let gauss_bytes = std::mem::size_of_val(batch.gauss) as u64;
        self.gauss.reserve(&ctx, gauss_bytes, max, false)?;
        ctx.queue
            .write_buffer(&self.gauss.buffer, 0, bytemuck::cast_slice(batch.gauss));
        let words = params.mark_words as u64;
        let max_group = (max / (words * cpb * 4)) as u32;
        let per_page = self.page_slots();
        let pages: Vec<[wgpu::Buffer; 3]> = self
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
        for (first, count) in groups(n, max_group) {
            params.group_first = first;
            params.group_bricks = count;
            let mark_bytes = count as u64 * cpb * words * 4;
            self.marks.reserve(&ctx, mark_bytes, max, false)?;
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            enc.clear_buffer(&self.marks.buffer, 0, Some(mark_bytes));
            ctx.queue.submit([enc.finish()]);
            for &(chunk, n_rays) in &chunks {
                // One chunk stays in the ray buffer from `bricks`.
                if let (Some(chunk), true) = (chunk, chunks.len() > 1) {
                    self.upload_rays(chunk)?;
                }
                let p = self.params_buffer(&Params { n_rays, ..params });
                let bind = self.bind(
                    &ctx.traverse,
                    &[
                        &p,
                        &self.rays.buffer,
                        &self.table.buffer,
                        &self.slot_local.buffer,
                        &self.marks.buffer,
                        &self.counters,
                        &self.gauss.buffer,
                    ],
                );
                self.submit(Stage::Traverse, &ctx.traverse, &bind, n_rays)?;
            }
            for (i, [cells, hits, misses]) in pages.iter().enumerate() {
                let p = self.params_buffer(&Params {
                    page_first: i as u32 * per_page,
                    page_slots: per_page,
                    ..params
                });
                let bind = self.bind(
                    &ctx.update,
                    &[
                        &p,
                        &self.marks.buffer,
                        &self.batch_slots.buffer,
                        cells,
                        hits,
                        misses,
                    ],
                );
                self.submit(
                    Stage::Update,
                    &ctx.update,
                    &bind,
                    ((count as u64) * cpb) as u32,
                )?;
            }
        }
        ctx.check_errors()
    }
}

impl Engine for GpuEngine {
    fn run(&mut self, batch: &BatchInput) -> Result<()> {
        self.run_stages(batch, None)
    }

    fn run_raw(&mut self, batch: &BatchInput, raw: &[RawScan]) -> Result<RayCounts> {
        let readings: u64 = raw.iter().map(|s| s.params.n_readings as u64).sum();
        let most = batch.rays.len() as u64 + readings;
        let max = self.max_binding();
        let dirs_fit = raw
            .iter()
            .all(|s| std::mem::size_of_val(s.sensor.dirs.as_slice()) as u64 <= max);
        let words: u64 = raw.iter().map(|s| s.words.len() as u64 * 4).sum();
        // Rays the stage makes stay in one binding; a batch that would need
        // several (or a sensor table or readings past one) gets its rays from
        // the CPU twin instead, which makes the same rays.
        if most > self.chunk_rays() as u64 || !dirs_fit || words > max {
            return run_raw_on_host(self, batch, raw);
        }
        let (n, cell_updates) = self.generate(batch.rays, raw, most)?;
        let input = BatchInput {
            params: Params {
                n_rays: n,
                ..batch.params
            },
            rays: &[],
            gauss: batch.gauss,
        };
        self.run_stages(&input, Some(n))?;
        Ok(RayCounts {
            rays: (n as usize - batch.rays.len()) as u64,
            readings,
            cell_updates,
        })
    }

    fn snapshot(&mut self, counts: bool) -> Result<(Vec<BrickKey>, MapLayers)> {
        let c = self.read_counters()?;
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

    fn describe(&self) -> String {
        format!("gpu ({})", self.ctx.describe())
    }

    fn load(&mut self, params: &Params, keys: &[BrickKey], layers: MapLayers) -> Result<()> {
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

    fn stage_seconds(&mut self) -> Result<Vec<StageTime>> {
        let ctx = self.ctx.clone();
        match &mut self.timer {
            Some(t) => {
                t.read_back(&ctx.device, &ctx.queue)?;
                Ok(t.stage_seconds())
            }
            None => Ok(Vec::new()),
        }
    }
}
