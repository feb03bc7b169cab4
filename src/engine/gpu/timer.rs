//! GPU time per stage, from timestamp queries where the adapter has them
//! (`Features::TIMESTAMP_QUERY`): each compute pass writes a timestamp at
//! its start and end into a query set that fills over many batches; it is
//! read back (a wait for the device) only when full and when asked.

use crate::engine::timing::StageTime;
use crate::error::{Error, Result};

/// The stages timed, in pipeline order.
pub const STAGES: [&str; 4] = ["rays", "bricks", "traverse", "update"];
/// Passes timed between two read-backs (two queries each).
const PASSES: u32 = 1024;

/// A stage of [`STAGES`], by index.
#[derive(Clone, Copy, Debug)]
pub enum Stage {
    Rays = 0,
    Bricks = 1,
    Traverse = 2,
    Update = 3,
}

pub struct Timer {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
    /// The stage of each pass written since the last read-back.
    passes: Vec<Stage>,
    /// Nanoseconds per timestamp tick.
    period: f64,
    seconds: [f64; STAGES.len()],
}

impl Timer {
    /// A timer on `device`, or None when it has no timestamp queries.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> Option<Timer> {
        if !device.features().contains(wgpu::Features::TIMESTAMP_QUERY) {
            return None;
        }
        let bytes = 2 * PASSES as u64 * wgpu::QUERY_SIZE as u64;
        let buffer = |label, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage,
                mapped_at_creation: false,
            })
        };
        use wgpu::BufferUsages as U;
        Some(Timer {
            set: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("stage timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * PASSES,
            }),
            resolve: buffer("timestamps", U::QUERY_RESOLVE | U::COPY_SRC),
            read: buffer("timestamps read-back", U::MAP_READ | U::COPY_DST),
            passes: Vec::new(),
            period: queue.get_timestamp_period() as f64,
            seconds: [0.0; STAGES.len()],
        })
    }

    /// Whether another pass can be timed before a read-back.
    pub fn has_room(&self) -> bool {
        (self.passes.len() as u32) < PASSES
    }

    /// The timestamp writes of the next pass, a pass of `stage` (call only
    /// when [`Timer::has_room`]).
    pub fn writes(&mut self, stage: Stage) -> wgpu::ComputePassTimestampWrites<'_> {
        let i = self.passes.len() as u32;
        self.passes.push(stage);
        wgpu::ComputePassTimestampWrites {
            query_set: &self.set,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        }
    }

    /// Reads back the passes written so far and adds their times.
    pub fn read_back(&mut self, device: &wgpu::Device, queue: &wgpu::Queue) -> Result<()> {
        let n = self.passes.len() as u32;
        if n == 0 {
            return Ok(());
        }
        let bytes = 2 * n as u64 * wgpu::QUERY_SIZE as u64;
        let mut enc = device.create_command_encoder(&Default::default());
        enc.resolve_query_set(&self.set, 0..2 * n, &self.resolve, 0);
        enc.copy_buffer_to_buffer(&self.resolve, 0, &self.read, 0, bytes);
        queue.submit([enc.finish()]);
        let slice = self.read.slice(..bytes);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        let gpu = |e: &dyn std::fmt::Display| Error::Gpu(format!("reading timestamps: {e}"));
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| gpu(&e))?;
        rx.recv().map_err(|e| gpu(&e))?.map_err(|e| gpu(&e))?;
        {
            let data = slice.get_mapped_range().map_err(|e| gpu(&e))?;
            let ticks: Vec<u64> = bytemuck::pod_collect_to_vec(&data);
            for (k, stage) in self.passes.iter().enumerate() {
                let d = ticks[2 * k + 1].saturating_sub(ticks[2 * k]);
                self.seconds[*stage as usize] += d as f64 * self.period * 1e-9;
            }
        }
        self.read.unmap();
        self.passes.clear();
        Ok(())
    }

    /// GPU seconds per stage so far.
    pub fn stage_seconds(&self) -> Vec<StageTime> {
        STAGES
            .iter()
            .zip(self.seconds)
            .map(|(&stage, seconds)| StageTime { stage, seconds })
            .collect()
    }
}
