//! The `rays` stage on the device: its buffers (the sensors' direction
//! tables, the readings, the per-workgroup counts, the counters) and its
//! three passes (count, offsets, rays) per raw scan of a batch.

use super::buffers::{bind_group, dispatch_size, Grow};
use super::device_map::DeviceMap;
use super::timer::Stage;
use super::GpuContext;
use crate::engine::contract::{
    FixedRay, RawScan, RayParams, SensorRays, RAY_COUNTERS, RAY_COUNTER_CELLS_HI,
    RAY_COUNTER_CELLS_LO, RAY_COUNTER_RAYS, WORKGROUP,
};
use crate::error::{Error, Result};

/// The `rays` stage's buffers: the sensors' direction tables (kept for the
/// configurations seen last), the readings, the per-workgroup counts, the
/// counters, and a uniform block per part of a batch.
pub(super) struct RayGen {
    sensors: Vec<(u64, wgpu::Buffer)>,
    words: Grow,
    groups: Grow,
    counters: wgpu::Buffer,
    params: Vec<wgpu::Buffer>,
}

/// Direction tables a GPU engine keeps (a run rarely has more than one sensor).
const SENSOR_CACHE: usize = 4;

impl RayGen {
    pub(super) fn new(ctx: &GpuContext) -> Self {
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
    fn sensor(&mut self, ctx: &GpuContext, sensor: &SensorRays) -> wgpu::Buffer {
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

    /// The `rays` stage: writes `fixed`, then the rays of every part of
    /// `raw` (in order, compacted), into `map`'s ray buffer, which holds
    /// `most` rays. The count of rays written and the cell updates of those
    /// made stay in [`RayGen::counters`]: nothing here waits for the device.
    pub(super) fn generate(
        &mut self,
        map: &mut DeviceMap,
        fixed: &[FixedRay],
        raw: &[RawScan],
        most: u64,
    ) -> Result<()> {
        let (ctx, max) = (map.ctx.clone(), map.max_binding());
        let ray_bytes = most * std::mem::size_of::<FixedRay>() as u64;
        map.rays.reserve(&ctx, ray_bytes.max(32), max, false)?;
        if !fixed.is_empty() {
            ctx.queue
                .write_buffer(&map.rays.buffer, 0, bytemuck::cast_slice(fixed));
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
        self.words
            .reserve(&ctx, (words.len() as u64 * 4).max(16), max, false)?;
        ctx.queue
            .write_buffer(&self.words.buffer, 0, bytemuck::cast_slice(&words));
        let group_bytes = (n_groups as u64 * 4).max(16);
        self.groups.reserve(&ctx, group_bytes, max, false)?;
        let start = [fixed.len() as u32, 0, 0, 0];
        ctx.queue
            .write_buffer(&self.counters, 0, bytemuck::cast_slice(&start));
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.groups.buffer, 0, Some(group_bytes));
        for (i, (s, p)) in raw.iter().zip(&parts).enumerate() {
            let uniform = self.params(&ctx, i, p);
            let dirs = self.sensor(&ctx, &s.sensor);
            let buffers = [
                &uniform,
                &self.words.buffer,
                &dirs,
                &self.groups.buffer,
                &map.rays.buffer,
                &self.counters,
            ];
            let bind = bind_group(&ctx.device, &ctx.rays.layout, &buffers);
            let (x, y) = dispatch_size(&ctx, p.n_readings);
            for (pipeline, size) in [
                (&ctx.rays.count, (x, y)),
                (&ctx.rays.offsets, (1, 1)),
                (&ctx.rays.main, (x, y)),
            ] {
                let timer = map.timer.as_mut().filter(|t| t.has_room());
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
        Ok(())
    }

    /// The stage's counters on the device (the ray count first), which the
    /// host reads with the brick counters.
    pub(super) fn counters(&self) -> &wgpu::Buffer {
        &self.counters
    }
}

/// The rays written and the cell updates of those made, from the stage's
/// counters as read back, checked against `most`, the rays there could be.
pub(super) fn ray_counts(c: &[u32], most: u64) -> Result<(u32, u64)> {
    let n = c[RAY_COUNTER_RAYS];
    if n as u64 > most {
        return Err(Error::Internal(format!(
            "the rays stage wrote {n} rays, more than the {most} readings and rays it had"
        )));
    }
    let cells = c[RAY_COUNTER_CELLS_LO] as u64 | (c[RAY_COUNTER_CELLS_HI] as u64) << 32;
    Ok((n, cells))
}
