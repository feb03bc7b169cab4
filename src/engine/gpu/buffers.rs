//! The GPU executor's device buffers: a storage buffer that grows, a page
//! of the cell pool, and the bind groups and dispatch sizes of a pass.

use super::GpuContext;
use crate::engine::contract::WORKGROUP;
use crate::error::{Error, Result};

/// A storage buffer that grows (by doubling) when a batch needs more.
pub(super) struct Grow {
    pub(super) buffer: wgpu::Buffer,
    usage: wgpu::BufferUsages,
    label: &'static str,
}

impl Grow {
    pub(super) fn new(ctx: &GpuContext, label: &'static str) -> Self {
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
    pub(super) fn reserve(
        &mut self,
        ctx: &GpuContext,
        bytes: u64,
        max: u64,
        keep: bool,
    ) -> Result<()> {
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

/// One page of the cell pool: the cells of slots `first..first + page_slots`.
pub(super) struct Page {
    pub(super) cells: Grow,
    pub(super) hits: Grow,
    pub(super) misses: Grow,
}

/// A bind group of `buffers`, bound in order (binding i = buffers[i]).
pub(super) fn bind_group(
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

pub(super) fn dispatch_size(ctx: &GpuContext, invocations: u32) -> (u32, u32) {
    let groups = invocations.div_ceil(WORKGROUP).max(1);
    let max_x = ctx.limits.max_compute_workgroups_per_dimension.max(1);
    let x = groups.min(max_x);
    (x, groups.div_ceil(x))
}
