//! The `Mapper`: cuts a stream of scans into batches and runs each batch on a
//! backend. Batching is a pure function of the scans and the configuration,
//! never of the backend, so both backends build the same map.

use crate::config::MapConfig;
use crate::config::{Policy, SensorModel};
use crate::cpu::bricks::{bricks_of_ray, BrickTable};
use crate::error::{Error, Result};
use crate::fixed::MAX_RAYS_PER_RAY_BATCH;
use crate::gpu::{GpuContext, GpuEngine};
use crate::key::BrickKey;
use crate::map::MapLayers;
use crate::map::{BrickIndex, Map};
use crate::ray::{prepare, FixedRay, Prepared, Scan};
use crate::stage::{Params, TABLE_SHIFT, WEIGHT_ONE};
use rayon::prelude::*;
use rustc_hash::{FxHashMap as HashMap, FxHashSet};
use std::sync::Arc;

/// Most cells (bricks x cells per brick) one batch may touch: two mark words
/// per cell must fit one GPU storage binding (64 MiB here, under lavapipe's 128).
pub const MAX_BATCH_CELLS: usize = 1 << 23;

/// Which engine runs the stages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The CPU twins, multi-threaded.
    Cpu,
    /// The WGSL stages on any adapter, software (lavapipe) included.
    Gpu,
    /// A hardware GPU if there is one, otherwise the CPU.
    Auto,
}

impl std::str::FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "cpu" => Ok(Backend::Cpu),
            "gpu" => Ok(Backend::Gpu),
            "auto" => Ok(Backend::Auto),
            _ => Err(format!("unknown backend `{s}` (expected auto, gpu or cpu)")),
        }
    }
}

/// Counts of what went into the map.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct MapperStats {
    pub scans: u64,
    pub rays: u64,
    /// Readings the sensors dropped plus rays shorter than min_range.
    pub dropped: u64,
    /// Cell visits of all rays (each is one mark; the end cell of a miss ray excluded).
    pub cell_updates: u64,
    pub batches: u64,
}

/// A batch's work, the same for every backend.
pub struct BatchInput<'a> {
    pub params: Params,
    pub rays: &'a [FixedRay],
    pub table: &'a BrickTable,
    /// Batch-local brick index -> slot in the map's pool.
    pub slots: &'a [u32],
    /// The Gaussian model's table (at least one entry, unused otherwise).
    pub gauss: &'a [i32],
}

/// The Gaussian model's table: `exp(-d^2 / 2 sigma^2)` in 1/1024 at
/// d = i / 16 cell, out to 3 sigma. Computed once in f64 and shared by both
/// backends, so they agree bit for bit.
pub fn gauss_table(config: &MapConfig) -> Vec<i32> {
    if config.model != SensorModel::Gaussian {
        return vec![0];
    }
    let sigma_cells = config.sigma / config.resolution;
    let step = (1u32 << TABLE_SHIFT) as f64 / 256.0;
    let len = (3.0 * sigma_cells / step).ceil() as usize + 1;
    (0..len)
        .map(|i| {
            let d = i as f64 * step;
            (WEIGHT_ONE as f64 * (-d * d / (2.0 * sigma_cells * sigma_cells)).exp()).round() as i32
        })
        .collect()
}

enum Engine {
    Cpu(crate::cpu::CpuEngine),
    Gpu(Box<GpuEngine>),
}

#[derive(Default)]
struct Batch {
    rays: Vec<FixedRay>,
    scans: u32,
    keys: Vec<BrickKey>,
    local: HashMap<BrickKey, u32>,
}

pub struct Mapper {
    config: MapConfig,
    params: Params,
    index: BrickIndex,
    engine: Engine,
    batch: Batch,
    stats: MapperStats,
    /// Scratch for one scan's rays and new bricks.
    scan_rays: Vec<FixedRay>,
    scan_keys: Vec<BrickKey>,
    gauss: Vec<i32>,
}

impl Mapper {
    /// A mapper on the chosen backend. `Gpu` fails with instructions when no
    /// adapter is found; `Auto` falls back to the CPU when no hardware GPU is.
    pub fn new(config: MapConfig, backend: Backend) -> Result<Self> {
        config.validate()?;
        let engine = match backend {
            Backend::Cpu => Engine::Cpu(crate::cpu::CpuEngine::default()),
            Backend::Gpu => Engine::Gpu(Box::new(GpuEngine::new(Arc::new(GpuContext::new()?)))),
            Backend::Auto => match GpuContext::new_hardware() {
                Some(ctx) => Engine::Gpu(Box::new(GpuEngine::new(Arc::new(ctx)))),
                None => Engine::Cpu(crate::cpu::CpuEngine::default()),
            },
        };
        Ok(Self::with_engine(config, engine))
    }

    /// A GPU mapper on a device the caller already has (tests share one).
    pub fn with_gpu(config: MapConfig, ctx: Arc<GpuContext>) -> Result<Self> {
        config.validate()?;
        Ok(Self::with_engine(
            config,
            Engine::Gpu(Box::new(GpuEngine::new(ctx))),
        ))
    }

    fn with_engine(config: MapConfig, engine: Engine) -> Self {
        let gauss = gauss_table(&config);
        let mut params = Params::new(&config);
        if config.model == SensorModel::Gaussian {
            params.table_len = gauss.len() as u32;
        }
        Mapper {
            gauss,
            params,
            config,
            index: BrickIndex::default(),
            engine,
            batch: Batch::default(),
            stats: MapperStats::default(),
            scan_rays: Vec::new(),
            scan_keys: Vec::new(),
        }
    }

    /// "cpu (N threads)" or "gpu (adapter name, backend)".
    pub fn backend_name(&self) -> String {
        match &self.engine {
            Engine::Cpu(_) => format!(
                "cpu ({} thread{})",
                rayon::current_num_threads(),
                if rayon::current_num_threads() == 1 {
                    ""
                } else {
                    "s"
                }
            ),
            Engine::Gpu(g) => format!("gpu ({})", g.context().describe()),
        }
    }

    pub fn config(&self) -> &MapConfig {
        &self.config
    }

    pub fn stats(&self) -> &MapperStats {
        &self.stats
    }

    /// Adds one scan. It joins the current batch unless the batch is full.
    pub fn insert_scan(&mut self, scan: &Scan) -> Result<()> {
        self.stats.scans += 1;
        self.stats.dropped += scan.dropped;
        // Per-ray sums must fit i32: a scan with more rays than a per-ray batch
        // holds goes in as several parts (per-ray has no per-scan semantics).
        if self.config.policy == Policy::PerRay && scan.rays.len() > MAX_RAYS_PER_RAY_BATCH {
            for part in scan.rays.chunks(MAX_RAYS_PER_RAY_BATCH) {
                self.insert_rays(part)?;
            }
            return Ok(());
        }
        self.insert_rays(&scan.rays)
    }

    /// Adds the rays of one scan (or of one part of a large per-ray scan).
    fn insert_rays(&mut self, rays: &[crate::ray::Ray]) -> Result<()> {
        let full = |b: &Batch, policy: Policy, rays: usize, bricks: usize, cpb: usize| {
            (b.keys.len() + bricks) * cpb > MAX_BATCH_CELLS
                || (policy == Policy::PerRay && b.rays.len() + rays > MAX_RAYS_PER_RAY_BATCH)
        };
        let scan_index = self.batch.scans;
        let config = &self.config;
        let prepared: Vec<Prepared> = rays
            .par_iter()
            .map(|ray| prepare(ray, config, scan_index))
            .collect::<Result<_>>()?;
        self.scan_rays.clear();
        let mut dropped = 0;
        for p in prepared {
            match p {
                Prepared::Ray(r) => self.scan_rays.push(r),
                Prepared::TooShort => dropped += 1,
            }
        }
        // The bricks this scan adds to the batch, found in parallel and
        // sorted, so slot order does not depend on thread timing.
        let shape = self.config.brick_shape();
        let local = &self.batch.local;
        let new: FxHashSet<BrickKey> = self
            .scan_rays
            .par_iter()
            .with_min_len(4096)
            .fold(FxHashSet::default, |mut set, r| {
                bricks_of_ray(r, shape, |b| {
                    if !local.contains_key(&b) {
                        set.insert(b);
                    }
                });
                set
            })
            .reduce(FxHashSet::default, |mut a, mut b| {
                if a.len() < b.len() {
                    std::mem::swap(&mut a, &mut b);
                }
                a.extend(b);
                a
            });
        self.scan_keys.clear();
        self.scan_keys.extend(new);
        self.scan_keys.sort_unstable();
        let cpb = shape.cells_per_brick();
        if self.scan_keys.len() * cpb > MAX_BATCH_CELLS {
            return Err(Error::GpuLimit(format!(
                "one scan touches {} bricks ({} cells); a batch holds at most {} cells",
                self.scan_keys.len(),
                self.scan_keys.len() * cpb,
                MAX_BATCH_CELLS
            )));
        }
        let policy = self.config.policy;
        if self.batch.scans > 0
            && full(
                &self.batch,
                policy,
                self.scan_rays.len(),
                self.scan_keys.len(),
                cpb,
            )
        {
            self.flush()?;
            // The scan now opens a new batch: renumber it and recollect its bricks.
            return self.insert_rays(rays);
        }
        for &k in &self.scan_keys {
            self.batch.local.insert(k, self.batch.keys.len() as u32);
            self.batch.keys.push(k);
        }
        self.stats.rays += self.scan_rays.len() as u64;
        self.stats.dropped += dropped;
        self.stats.cell_updates += self
            .scan_rays
            .iter()
            .map(|r| r.cell_count() - (!r.is_hit()) as u64)
            .sum::<u64>();
        self.batch.rays.extend_from_slice(&self.scan_rays);
        self.batch.scans += 1;
        if self.batch.scans >= self.config.batch_scans {
            self.flush()?;
        }
        Ok(())
    }

    pub fn insert_scans<'a>(&mut self, scans: impl IntoIterator<Item = &'a Scan>) -> Result<()> {
        for s in scans {
            self.insert_scan(s)?;
        }
        Ok(())
    }

    /// Runs the current batch, if any.
    pub fn flush(&mut self) -> Result<()> {
        if self.batch.scans == 0 {
            return Ok(());
        }
        let batch = std::mem::take(&mut self.batch);
        let slots: Vec<u32> = batch
            .keys
            .iter()
            .map(|&k| self.index.get_or_insert(k).0)
            .collect();
        let table = BrickTable::build(&batch.keys);
        let cpb = self.config.brick_shape().cells_per_brick();
        let params = Params {
            n_rays: batch.rays.len() as u32,
            n_cells: (batch.keys.len() * cpb) as u32,
            table_mask: table.mask,
            n_scans: batch.scans,
            ..self.params
        };
        let input = BatchInput {
            params,
            rays: &batch.rays,
            table: &table,
            slots: &slots,
            gauss: &self.gauss,
        };
        let total_slots = self.index.len();
        match &mut self.engine {
            Engine::Cpu(e) => e.run(&input, total_slots)?,
            Engine::Gpu(e) => e.run(&input, total_slots)?,
        }
        self.stats.batches += 1;
        Ok(())
    }

    /// The map so far: runs the pending batch and copies the map out, leaving
    /// the mapper usable. Equal to `finish` on the scans inserted until now.
    pub fn snapshot(&mut self) -> Result<Map> {
        self.flush()?;
        let layers: MapLayers = match &mut self.engine {
            Engine::Cpu(e) => e.layers.clone(),
            Engine::Gpu(e) => e.download(self.index.len(), self.config.counts)?,
        };
        Ok(Map::from_parts(
            self.config.clone(),
            self.index.clone(),
            layers,
        ))
    }

    /// Runs what is left and returns the map.
    pub fn finish(mut self) -> Result<(Map, MapperStats)> {
        self.flush()?;
        let layers: MapLayers = match &mut self.engine {
            Engine::Cpu(e) => std::mem::take(&mut e.layers),
            Engine::Gpu(e) => e.download(self.index.len(), self.config.counts)?,
        };
        let map = Map::from_parts(self.config, self.index, layers);
        Ok((map, self.stats))
    }
}
