//! The GPU executor: runs the WGSL stages with the map on the device for the
//! whole run ([`DeviceMap`]). Per batch the host uploads rays and reads back
//! four counters (one wait); for lidar turns and depth images it uploads
//! the raw readings instead, the `rays` stage ([`RayGen`]) makes the rays on
//! the device and their count stays there: `bricks` takes it from the
//! device, and the host reads it with the brick counters, in the same wait. A batch whose rays would not
//! fit one binding gets them from the CPU twin (the same rays) and uploads
//! them in chunks as any other batch. `batch.rs` says how each step of the
//! stage list runs on the device.

use super::batch::GpuBatch;
use super::device_map::DeviceMap;
use super::raygen::{ray_counts, RayGen};
use super::GpuContext;
use crate::engine::contract::{BatchInput, FixedRay, Params, RawScan, RayCounts, RAY_COUNTERS};
use crate::engine::key::BrickKey;
use crate::engine::timing::StageTime;
use crate::engine::{run_stages, Engine};
use crate::error::Result;
use crate::map::MapLayers;
use std::borrow::Cow;
use std::sync::Arc;

/// The GPU engine: the map's bricks and cells live on one device for the
/// whole run, and each batch runs the WGSL stages there.
pub struct GpuEngine {
    map: DeviceMap,
    /// The `rays` stage's buffers (raw readings in, rays into the map's ray
    /// buffer).
    raygen: RayGen,
}

impl GpuEngine {
    /// An engine on `ctx`'s device with an empty map (the initial brick table
    /// and slot arrays allocated).
    pub fn new(ctx: Arc<GpuContext>) -> Result<Self> {
        Ok(GpuEngine {
            raygen: RayGen::new(&ctx),
            map: DeviceMap::new(ctx)?,
        })
    }

    /// The device this engine runs on.
    pub fn context(&self) -> &GpuContext {
        &self.map.ctx
    }

    /// An engine that binds at most `bytes` per buffer, as a device with a
    /// smaller limit would: tests force many pages, groups and ray chunks on
    /// small maps with it. The map does not change.
    pub fn with_binding_cap(mut self, bytes: u64) -> Self {
        self.map.binding_cap = Some(bytes.max(4096));
        self
    }

    /// The rays the `rays` stage makes on the device of `raw`, read back
    /// (what `run_raw` maps, for tests and tools), with the cell updates.
    pub fn generate_rays(&mut self, raw: &[RawScan]) -> Result<(Vec<FixedRay>, u64)> {
        let most: u64 = raw.iter().map(|s| s.params.n_readings as u64).sum();
        self.raygen.generate(&mut self.map, &[], raw, most)?;
        let c = self
            .map
            .read_many(&[(self.raygen.counters(), (RAY_COUNTERS * 4) as u64)])?;
        let (n, cells) = ray_counts(&bytemuck::pod_collect_to_vec(&c), most)?;
        let bytes = n as u64 * std::mem::size_of::<FixedRay>() as u64;
        let rays = bytemuck::pod_collect_to_vec(&self.map.read(&self.map.rays.buffer, bytes)?);
        Ok((rays, cells))
    }

    fn run_batch(&mut self, batch: &BatchInput, raw: &[RawScan]) -> Result<RayCounts> {
        self.map.cells_log2 = batch.params.cells_log2();
        self.map.dispatches = 0;
        let mut b = GpuBatch {
            e: &mut self.map,
            raygen: &mut self.raygen,
            rays: Cow::Borrowed(batch.rays),
            resident: None,
            pending: None,
            raw,
            gauss: batch.gauss,
            counts: RayCounts::default(),
        };
        run_stages(&mut b, &batch.params)
    }
}

impl Engine for GpuEngine {
    fn run(&mut self, batch: &BatchInput) -> Result<()> {
        self.run_batch(batch, &[]).map(|_| ())
    }

    fn run_raw(&mut self, batch: &BatchInput, raw: &[RawScan]) -> Result<RayCounts> {
        self.run_batch(batch, raw)
    }

    fn snapshot(&mut self, counts: bool) -> Result<(Vec<BrickKey>, MapLayers)> {
        self.map.snapshot(counts)
    }

    fn describe(&self) -> String {
        format!("gpu ({})", self.map.ctx.describe())
    }

    fn load(&mut self, params: &Params, keys: &[BrickKey], layers: MapLayers) -> Result<()> {
        self.map.load(params, keys, layers)
    }

    fn host_waits(&self) -> Option<u64> {
        Some(self.map.host_waits.get())
    }

    fn stage_seconds(&mut self) -> Result<Vec<StageTime>> {
        let ctx = self.map.ctx.clone();
        match &mut self.map.timer {
            Some(t) => {
                t.read_back(&ctx.device, &ctx.queue)?;
                Ok(t.stage_seconds())
            }
            None => Ok(Vec::new()),
        }
    }
}
