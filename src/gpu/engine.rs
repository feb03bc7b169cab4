//! Runs batches on the GPU. The map's cell pool lives on the device for the
//! whole run (one buffer, grown by doubling up to the binding limit); the CPU
//! keeps only the brick index. Per batch: upload rays, brick table and slots;
//! clear the marks; dispatch `traverse` (in chunks of rays) then `update`.

use super::GpuContext;
use crate::error::{Error, Result};
use crate::fixed::UNKNOWN;
use crate::map::MapLayers;
use crate::mapper::BatchInput;
use crate::ray::FixedRay;
use crate::stage::{Params, WORKGROUP};
use std::sync::Arc;
use wgpu::util::DeviceExt;

/// Rays per traverse dispatch: 32 MiB of rays, well under any binding limit.
const CHUNK_RAYS: usize = 1 << 20;

/// A storage buffer that grows (by doubling) when a batch needs more.
struct Grow {
    buffer: wgpu::Buffer,
    usage: wgpu::BufferUsages,
    label: &'static str,
}

impl Grow {
    fn new(device: &wgpu::Device, label: &'static str, usage: wgpu::BufferUsages) -> Self {
        let usage = usage | wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        Grow {
            buffer: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 256,
                usage,
                mapped_at_creation: false,
            }),
            usage,
            label,
        }
    }

    /// Makes room for `bytes`; returns whether the buffer was replaced. The
    /// old contents are copied over when `keep` is set.
    fn reserve(&mut self, ctx: &GpuContext, bytes: u64, keep: bool) -> Result<()> {
        if bytes <= self.buffer.size() {
            return Ok(());
        }
        let max = ctx.max_binding() & !255;
        if bytes > max {
            return Err(Error::GpuLimit(format!(
                "{} needs {bytes} bytes but {} allows {max} per storage binding; \
                 use a coarser resolution, fewer scans per batch, or --backend cpu",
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

pub struct GpuEngine {
    ctx: Arc<GpuContext>,
    cells: Grow,
    hits: Grow,
    misses: Grow,
    gauss: Grow,
    rays: Grow,
    table: Grow,
    marks: Grow,
    slots: Grow,
    status: wgpu::Buffer,
    params: Vec<wgpu::Buffer>,
    /// Slots whose cells on the device are initialised (to UNKNOWN).
    initialised_slots: usize,
    /// log2 of cells per brick, known from the first batch.
    cells_log2: u32,
    /// The last batch's submission, not yet waited for.
    in_flight: Option<wgpu::SubmissionIndex>,
}

fn dispatch_size(ctx: &GpuContext, invocations: u32) -> (u32, u32) {
    let groups = invocations.div_ceil(WORKGROUP).max(1);
    let max_x = ctx.limits.max_compute_workgroups_per_dimension.max(1);
    let x = groups.min(max_x);
    (x, groups.div_ceil(x))
}

impl GpuEngine {
    pub fn new(ctx: Arc<GpuContext>) -> Self {
        let d = &ctx.device;
        let src = wgpu::BufferUsages::COPY_SRC;
        GpuEngine {
            cells: Grow::new(d, "map cells", src),
            hits: Grow::new(d, "hit counts", src),
            misses: Grow::new(d, "miss counts", src),
            gauss: Grow::new(d, "gaussian table", wgpu::BufferUsages::empty()),
            rays: Grow::new(d, "rays", wgpu::BufferUsages::empty()),
            table: Grow::new(d, "brick table", wgpu::BufferUsages::empty()),
            marks: Grow::new(d, "marks", wgpu::BufferUsages::empty()),
            slots: Grow::new(d, "slots", wgpu::BufferUsages::empty()),
            status: d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("status"),
                contents: &[0u8; 16],
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
            }),
            params: Vec::new(),
            initialised_slots: 0,
            cells_log2: 0,
            in_flight: None,
            ctx,
        }
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// A uniform buffer per dispatch of a batch: each traverse chunk has its
    /// own ray count, and all of them are in flight in one submission.
    fn params_buffer(&mut self, i: usize, p: &Params) -> &wgpu::Buffer {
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
        &self.params[i]
    }

    pub fn run(&mut self, batch: &BatchInput, total_slots: usize) -> Result<()> {
        let ctx = self.ctx.clone();
        let p = batch.params;
        self.cells_log2 = p.cells_log2();
        let cpb = 1u64 << p.cells_log2();
        let cell_bytes = total_slots as u64 * cpb * 4;
        self.cells.reserve(&ctx, cell_bytes, true)?;
        if p.counts == 1 {
            self.hits.reserve(&ctx, cell_bytes, true)?;
            self.misses.reserve(&ctx, cell_bytes, true)?;
        }
        // New bricks start unknown, with no counts.
        if total_slots > self.initialised_slots {
            let first = self.initialised_slots as u64 * cpb * 4;
            let n = ((total_slots - self.initialised_slots) as u64 * cpb) as usize;
            let fresh = vec![UNKNOWN; n];
            ctx.queue
                .write_buffer(&self.cells.buffer, first, bytemuck::cast_slice(&fresh));
            if p.counts == 1 {
                let zero = vec![0u32; n];
                for b in [&self.hits.buffer, &self.misses.buffer] {
                    ctx.queue
                        .write_buffer(b, first, bytemuck::cast_slice(&zero));
                }
            }
            self.initialised_slots = total_slots;
        }
        let gauss_bytes = std::mem::size_of_val(batch.gauss) as u64;
        self.gauss.reserve(&ctx, gauss_bytes, false)?;
        ctx.queue
            .write_buffer(&self.gauss.buffer, 0, bytemuck::cast_slice(batch.gauss));
        let mark_bytes = p.mark_words as u64 * p.n_cells as u64 * 4;
        self.marks.reserve(&ctx, mark_bytes, false)?;
        let table_bytes = std::mem::size_of_val(batch.table.entries.as_slice()) as u64;
        self.table.reserve(&ctx, table_bytes, false)?;
        ctx.queue.write_buffer(
            &self.table.buffer,
            0,
            bytemuck::cast_slice(&batch.table.entries),
        );
        self.slots
            .reserve(&ctx, (batch.slots.len() as u64 * 4).max(4), false)?;
        ctx.queue
            .write_buffer(&self.slots.buffer, 0, bytemuck::cast_slice(batch.slots));
        let chunk_bytes =
            (CHUNK_RAYS.min(batch.rays.len()) * std::mem::size_of::<FixedRay>()) as u64;
        self.rays.reserve(&ctx, chunk_bytes.max(32), false)?;

        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(
            &self.marks.buffer,
            0,
            Some(mark_bytes.max(4).next_multiple_of(4)),
        );
        ctx.queue.submit([enc.finish()]);
        // One submission per chunk: the ray buffer is rewritten between them,
        // and queue writes land before the submissions that follow them.
        for (i, chunk) in batch.rays.chunks(CHUNK_RAYS).enumerate() {
            ctx.queue
                .write_buffer(&self.rays.buffer, 0, bytemuck::cast_slice(chunk));
            let cp = Params {
                n_rays: chunk.len() as u32,
                ..p
            };
            let params = self.params_buffer(i + 1, &cp).clone();
            let bind = self.bind(
                &ctx.traverse,
                &[
                    &params,
                    &self.rays.buffer,
                    &self.table.buffer,
                    &self.marks.buffer,
                    &self.status,
                    &self.gauss.buffer,
                ],
            );
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            self.pass(&mut enc, &ctx.traverse, &bind, chunk.len() as u32);
            ctx.queue.submit([enc.finish()]);
        }
        let params = self.params_buffer(0, &p).clone();
        let bind = self.bind(
            &ctx.update,
            &[
                &params,
                &self.marks.buffer,
                &self.slots.buffer,
                &self.cells.buffer,
                &self.hits.buffer,
                &self.misses.buffer,
            ],
        );
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        self.pass(&mut enc, &ctx.update, &bind, p.n_cells);
        let done = ctx.queue.submit([enc.finish()]);
        // Wait for the batch before this one only: the CPU prepares the next
        // batch while the device runs this one, and uploads never pile up
        // more than one batch ahead. (Queue order keeps the reused buffers
        // safe: a write lands after the submissions before it.)
        if let Some(previous) = self.in_flight.replace(done) {
            ctx.device
                .poll(wgpu::PollType::Wait {
                    submission_index: Some(previous),
                    timeout: None,
                })
                .map_err(|e| Error::Gpu(e.to_string()))?;
        }
        ctx.check_errors()
    }

    fn bind(&self, pipeline: &wgpu::ComputePipeline, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        self.ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &pipeline.get_bind_group_layout(0),
                entries: &entries,
            })
    }

    fn pass(
        &self,
        enc: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        bind: &wgpu::BindGroup,
        invocations: u32,
    ) {
        let (x, y) = dispatch_size(&self.ctx, invocations);
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bind, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }

    /// Reads a buffer back to the host.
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

    /// The map's layers, slot-major, after checking the traversal found every brick.
    pub fn download(&mut self, total_slots: usize, counts: bool) -> Result<MapLayers> {
        let status: Vec<u32> = bytemuck::pod_collect_to_vec(&self.read(&self.status, 16)?);
        if status[0] != 0 {
            return Err(Error::Gpu(format!(
                "internal error: {} cells had no brick in the table",
                status[0]
            )));
        }
        let bytes = total_slots as u64 * (1u64 << self.cells_log2) * 4;
        let layer = |b: &wgpu::Buffer| -> Result<Vec<u8>> { self.read(b, bytes) };
        Ok(MapLayers {
            cells: bytemuck::pod_collect_to_vec(&layer(&self.cells.buffer)?),
            hits: if counts {
                bytemuck::pod_collect_to_vec(&layer(&self.hits.buffer)?)
            } else {
                Vec::new()
            },
            misses: if counts {
                bytemuck::pod_collect_to_vec(&layer(&self.misses.buffer)?)
            } else {
                Vec::new()
            },
        })
    }
}
