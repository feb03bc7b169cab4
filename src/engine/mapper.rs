//! The `Mapper`: cuts a stream of scans into batches and runs each batch on
//! an engine (see `engine` for the stages). Batching is a pure function of
//! the scans and the configuration, never of the backend, so every backend
//! builds the same map.

use crate::config::{Backend, MapConfig, Policy, SensorModel};
use crate::engine::backend::{engine_for, run_on_engine};
use crate::engine::contract::FixedRay;
use crate::engine::contract::{gauss_table, BatchInput, Params, RawScan, SensorRays};
use crate::engine::fixed::{MAX_RAYS_PER_RAY_BATCH, MAX_SCANS_PER_BATCH};
use crate::engine::gpu::{GpuContext, GpuEngine};
use crate::engine::raw::{sensor_rays, SensorKey};
use crate::engine::ray::source::{prepare_chunk, RaySource, TOO_SHORT};
use crate::engine::ray::{Ray, RayKind, Scan};
use crate::engine::stats::{MapperStats, MapperTimes};
use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::map::{BrickIndex, Map};
use crate::sensor::{DepthImage, LidarScan, PointCloud};
use bytemuck::Zeroable;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Sensor direction tables a mapper keeps.
const SENSOR_TABLES: usize = 8;

/// Builds a map from scans: cuts them into batches (see the module docs) and
/// runs each batch on its engine. `snapshot` copies the map out so far,
/// `finish` hands it over.
pub struct Mapper {
    config: MapConfig,
    params: Params,
    engine: Box<dyn Engine>,
    /// The open batch: its rays (scan index in each), its raw scans (whose
    /// rays the engine's `rays` stage makes, after `rays`), its readings
    /// and its scan count.
    rays: Vec<FixedRay>,
    raw: Vec<RawScan>,
    raw_readings: usize,
    scans: u32,
    /// While set, scans count toward their batch (scans and rays, as the
    /// cuts are made) but leave no rays: see [`Mapper::set_passing`].
    passing: bool,
    /// Rays of the open batch's passed scans.
    passed: usize,
    /// The direction tables of the sensor configurations seen so far
    /// (None: the `rays` stage cannot take that one).
    sensors: Vec<(SensorKey, Option<Arc<SensorRays>>)>,
    stats: MapperStats,
    times: MapperTimes,
    gauss: Vec<i32>,
    /// Set by the caller to stop the inserts (see [`Mapper::set_cancel`]).
    cancel: Option<Arc<AtomicBool>>,
    /// `--backend auto` on a GPU: a GPU limit met before any batch reached
    /// the map moves the mapper to the CPU (see `engine::backend::run_on_engine`).
    may_fall_back: bool,
}

/// The mapper's state before an insert, what a cancelled insert goes back
/// to: the open batch's lengths (an insert only appends to it until a batch
/// runs) and the stats.
struct Mark {
    rays: usize,
    raw: usize,
    raw_readings: usize,
    scans: u32,
    passed: usize,
    stats: MapperStats,
}

impl Mapper {
    /// A mapper on the chosen backend. `Gpu` fails with instructions when no
    /// adapter is found; `Auto` falls back to the CPU when no hardware GPU is.
    pub fn new(config: MapConfig, backend: Backend) -> Result<Self> {
        config.validate()?;
        let (engine, may_fall_back) = engine_for(backend)?;
        let mut m = Self::build(config, engine);
        m.may_fall_back = may_fall_back;
        Ok(m)
    }

    /// A mapper that goes on from `map` (one made by a mapper, or read from
    /// a `.occ`), with the map's own configuration: scans inserted now
    /// update it as if they had followed the scans that made it. Under
    /// per-scan that is exact; under per-ray the first new batch starts
    /// with the first new scan.
    pub fn from_map(map: Map, backend: Backend) -> Result<Self> {
        let mut m = Self::new(map.config.clone(), backend)?;
        m.load(map)?;
        Ok(m)
    }

    /// [`Mapper::from_map`] on an engine the caller made (`testing` feature).
    #[cfg(feature = "testing")]
    pub fn from_map_with_engine(map: Map, engine: Box<dyn Engine>) -> Result<Self> {
        let mut m = Self::with_engine(map.config.clone(), engine)?;
        m.load(map)?;
        Ok(m)
    }

    fn load(&mut self, map: Map) -> Result<()> {
        let (_, keys, layers) = map.into_parts();
        // A loaded map is not empty: a GPU limit later is an error.
        self.may_fall_back = false;
        self.engine.load(&self.params, &keys, layers)
    }

    /// A GPU mapper on a device the caller already has (tests share one).
    pub fn with_gpu(config: MapConfig, ctx: Arc<GpuContext>) -> Result<Self> {
        config.validate()?;
        Ok(Self::build(config, Box::new(GpuEngine::new(ctx)?)))
    }

    /// A mapper on an engine the caller made (e.g. with a smaller binding
    /// cap or mark budget), from `occmap::testing` (`testing` feature).
    #[cfg(feature = "testing")]
    pub fn with_engine(config: MapConfig, engine: Box<dyn Engine>) -> Result<Self> {
        config.validate()?;
        Ok(Self::build(config, engine))
    }

    fn build(config: MapConfig, engine: Box<dyn Engine>) -> Self {
        let gauss = gauss_table(&config);
        let mut params = Params::new(&config);
        if config.model == SensorModel::Gaussian {
            params.table_len = gauss.len() as u32;
        }
        Mapper {
            gauss,
            params,
            config,
            engine,
            rays: Vec::new(),
            raw: Vec::new(),
            raw_readings: 0,
            scans: 0,
            passing: false,
            passed: 0,
            sensors: Vec::new(),
            stats: MapperStats::default(),
            times: MapperTimes::default(),
            cancel: None,
            may_fall_back: false,
        }
    }

    /// A flag that stops the inserts: once it is set, an insert returns
    /// [`crate::Error::Cancelled`] soon (between runs of 1,024 rays while
    /// they are prepared, before each batch, and within a batch where the
    /// engine can: the CPU engine between the walks of a scan).
    ///
    /// A cancelled insert leaves the mapper exactly as it was before the
    /// call (map, open batch and stats) when it is stopped before one of
    /// its batches ran: always under per-scan (an insert's scan runs in one
    /// batch, the engine keeping none of it when it stops) and for per-ray
    /// inserts of at most `MAX_RAYS_PER_RAY_BATCH` rays. A longer per-ray
    /// insert stopped after some of its batches ran keeps those (its error
    /// says so): take a [`Mapper::snapshot`] before it to undo it, as the
    /// Python module does. Flushes, snapshots and `finish` are never
    /// cancelled. `None` removes the flag.
    pub fn set_cancel(&mut self, flag: Option<Arc<AtomicBool>>) {
        self.cancel = flag;
    }

    fn cancelled(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|c| c.load(Ordering::Relaxed))
    }

    fn mark(&self) -> Mark {
        Mark {
            rays: self.rays.len(),
            raw: self.raw.len(),
            raw_readings: self.raw_readings,
            scans: self.scans,
            passed: self.passed,
            stats: self.stats.clone(),
        }
    }

    /// Runs one insert under the cancel flag; a cancelled one is undone
    /// (see [`Mapper::set_cancel`]).
    fn cancellable(&mut self, insert: impl FnOnce(&mut Self) -> Result<()>) -> Result<()> {
        let Some(flag) = self.cancel.clone() else {
            return insert(self);
        };
        let mark = self.mark();
        self.engine.set_cancel(Some(flag));
        let result = insert(self);
        self.engine.set_cancel(None);
        let Err(Error::Cancelled(_)) = result else {
            return result;
        };
        let ran = self.stats.batches - mark.stats.batches;
        if ran == 0 {
            // Nothing of it ran: the open batch goes back to what it held.
            self.rays.truncate(mark.rays);
            self.raw.truncate(mark.raw);
            (self.raw_readings, self.scans, self.passed) =
                (mark.raw_readings, mark.scans, mark.passed);
            self.stats = mark.stats;
            return Err(Error::Cancelled(
                "the insert was stopped; the map is as it was before it".into(),
            ));
        }
        // Batches of it ran, so the open batch holds only its rays.
        self.rays.clear();
        self.raw.clear();
        (self.raw_readings, self.scans, self.passed) = (0, 0, 0);
        Err(Error::Cancelled(format!(
            "the insert was stopped after {ran} of its batches went into the map (the rest were dropped)"
        )))
    }

    /// "cpu (N threads)" or "gpu (adapter name, backend)".
    pub fn backend_name(&self) -> String {
        self.engine.describe()
    }

    /// The configuration the map is built with.
    pub fn config(&self) -> &MapConfig {
        &self.config
    }

    /// What went into the map so far.
    pub fn stats(&self) -> &MapperStats {
        &self.stats
    }

    /// Where the time went so far (waits for a GPU to read its timestamps).
    pub fn times(&mut self) -> Result<MapperTimes> {
        // What an engine finishes here (the CPU engine's last updates, the
        // GPU's wait for its timestamps) is engine time too.
        let t = std::time::Instant::now();
        let stages = self.engine.stage_seconds()?;
        self.times.engine_seconds += t.elapsed().as_secs_f64();
        Ok(MapperTimes {
            stages,
            host_waits: self.engine.host_waits(),
            ..self.times.clone()
        })
    }

    /// Scans per batch: the configuration's, at most the bits of a mark.
    /// A per-scan map does not depend on where batches end (each scan is
    /// applied in turn), so an engine that gains nothing from batching runs
    /// scan by scan and holds one scan's rays, not 32.
    fn batch_scans(&self) -> u32 {
        if self.config.policy == Policy::PerScan && !self.engine.gains_from_batches() {
            return 1;
        }
        self.config.batch_scans.min(MAX_SCANS_PER_BATCH)
    }

    /// While `on`, inserted scans are passed: each takes its place in the
    /// open batch (its scan and its rays count where batches are cut, as
    /// if it were mapped) but none of its rays reaches the map. A spatial
    /// tile is mapped exactly by passing the scans that cannot reach it:
    /// per-ray sums are clamped once per batch, so the batches must end
    /// where they end for the whole map.
    pub fn set_passing(&mut self, on: bool) {
        self.passing = on;
    }

    /// Rays and readings the open batch holds, passed ones included.
    fn batch_rays(&self) -> usize {
        self.rays.len() + self.raw_readings + self.passed
    }

    /// Adds one scan. It joins the open batch, which runs when full.
    pub fn insert_scan(&mut self, scan: &Scan) -> Result<()> {
        self.cancellable(|m| m.add_scan(scan))
    }

    fn add_scan(&mut self, scan: &Scan) -> Result<()> {
        self.stats.scans += 1;
        self.stats.dropped += scan.dropped;
        if self.config.policy == Policy::PerRay {
            // Per-ray sums must fit i32: a batch holds at most
            // MAX_RAYS_PER_RAY_BATCH rays, and a larger scan goes in as
            // several parts (per-ray has no per-scan semantics to keep).
            for part in scan.rays.chunks(MAX_RAYS_PER_RAY_BATCH) {
                if self.batch_rays() + part.len() > MAX_RAYS_PER_RAY_BATCH {
                    self.run_batch()?;
                }
                self.insert_rays(part)?;
            }
            return Ok(());
        }
        self.insert_rays(&scan.rays)
    }

    /// Adds the rays of one scan (or one part of a large per-ray scan) as
    /// the open batch's next scan.
    fn insert_rays(&mut self, rays: &[Ray]) -> Result<()> {
        self.insert_each(rays.len(), rays)
    }

    /// Adds one point cloud as a scan: [`PointCloud::to_scan`]'s rays,
    /// each prepared as it is made (a lidar turn's 65,536 rays are not
    /// made into a vector first).
    pub fn insert_cloud(&mut self, cloud: &PointCloud) -> Result<()> {
        self.cancellable(|m| m.add_cloud(cloud))
    }

    fn add_cloud(&mut self, cloud: &PointCloud) -> Result<()> {
        if self.config.policy == Policy::PerRay {
            // Per-ray scans go in as parts (`insert_scan`).
            return self.insert_host(cloud.to_scan()?);
        }
        let rays = cloud.rays()?;
        self.stats.scans += 1;
        self.insert_each(rays.len(), &rays)
    }

    /// Adds `source`'s `n` rays as the open batch's next scan.
    fn insert_each(&mut self, n: usize, source: &(impl RaySource + ?Sized)) -> Result<()> {
        let t = std::time::Instant::now();
        let scan = self.scans;
        let config = &self.config;
        let cancel = self.cancel.as_deref();
        // Straight into the batch, in parallel; the stats add up on the way.
        let start = self.rays.len();
        // Zeroed in parallel too: a lidar turn's slots are megabytes, and
        // filling them on one thread was a tenth of preparing them.
        self.rays
            .par_extend(rayon::iter::repeat_n(FixedRay::zeroed(), n));
        // Chunks of rays, each counted in registers (a fold per ray through
        // its Result cost as much as preparing the ray).
        const CHUNK: usize = 1024;
        let counted = self.rays[start..]
            .par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, out)| {
                if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                    return Err(Error::Cancelled("while its rays were prepared".into()));
                }
                prepare_chunk(source, c * CHUNK, config, scan, out)
            })
            .try_reduce(|| (0u64, 0u64), |a, b| Ok((a.0 + b.0, a.1 + b.1)));
        let (kept, cells) = match counted {
            Ok(c) => c,
            Err(e) => {
                self.rays.truncate(start);
                return Err(e);
            }
        };
        if self.passing {
            self.rays.truncate(start);
            self.passed += kept as usize;
        } else {
            if kept < n as u64 {
                // No real scan number is TOO_SHORT (a batch holds a few scans).
                self.rays.retain(|r| r.scan != TOO_SHORT);
            }
            self.stats.rays += kept;
            self.stats.dropped += n as u64 - kept;
            self.stats.cell_updates += cells;
        }
        self.scans += 1;
        self.times.prepare_seconds += t.elapsed().as_secs_f64();
        if self.scans >= self.batch_scans() {
            self.run_batch()?;
        }
        Ok(())
    }

    /// Adds one lidar turn as its raw ranges: the engine's `rays` stage
    /// makes the rays (the GPU engine on the device, from the uploaded
    /// ranges; the CPU engine with the stage's twin), in fixed point from a
    /// fixed-point pose. The map takes the readings as
    /// [`LidarScan::to_scan`] gives them (with `ignore_no_return`, the
    /// no-returns dropped), end points within 1/256 cell of those rays; a
    /// scan the stage cannot take (a 2D map, see `engine::raw`) is mapped
    /// through `to_scan`. Bad scans are the same errors as `to_scan`'s.
    pub fn insert_lidar(&mut self, scan: &LidarScan) -> Result<()> {
        self.cancellable(|m| m.add_lidar(scan))
    }

    fn add_lidar(&mut self, scan: &LidarScan) -> Result<()> {
        let t = std::time::Instant::now();
        let raw = match self.sensor(SensorKey::Lidar(scan.lidar.clone())) {
            Some(sensor) => scan.to_raw(sensor, &self.config)?,
            None => None,
        };
        self.times.prepare_seconds += t.elapsed().as_secs_f64();
        match raw {
            Some(raw) => self.insert_raw(raw),
            None => self.insert_host(scan.to_scan()?),
        }
    }

    /// Adds one depth image as its raw `u16` depths, as
    /// [`Mapper::insert_lidar`] adds a lidar turn (the rays are those of
    /// [`DepthImage::to_scan`]).
    pub fn insert_depth(&mut self, image: &DepthImage) -> Result<()> {
        self.cancellable(|m| m.add_depth(image))
    }

    fn add_depth(&mut self, image: &DepthImage) -> Result<()> {
        let t = std::time::Instant::now();
        let raw = match self.sensor(SensorKey::Camera(image.camera)) {
            Some(sensor) => image.to_raw(sensor, &self.config)?,
            None => None,
        };
        self.times.prepare_seconds += t.elapsed().as_secs_f64();
        match raw {
            Some(raw) => self.insert_raw(raw),
            None => self.insert_host(image.to_scan()?),
        }
    }

    /// A sensor's scan through the host path: as `Measurement::to_scan`
    /// gives it to `insert_scan`.
    fn insert_host(&mut self, mut scan: Scan) -> Result<()> {
        if self.config.ignore_no_return {
            let before = scan.rays.len();
            scan.rays.retain(|r| r.kind == RayKind::Hit);
            scan.dropped += (before - scan.rays.len()) as u64;
        }
        self.add_scan(&scan)
    }

    /// The direction table of a sensor configuration, made the first time.
    fn sensor(&mut self, key: SensorKey) -> Option<Arc<SensorRays>> {
        if let Some((_, s)) = self.sensors.iter().find(|(k, _)| *k == key) {
            return s.clone();
        }
        let s = sensor_rays(&key).map(Arc::new);
        // A run rarely has more than one sensor; a stream of ever new
        // configurations must not keep every table.
        if self.sensors.len() >= SENSOR_TABLES {
            self.sensors.remove(0);
        }
        self.sensors.push((key, s.clone()));
        s
    }

    /// Adds one raw scan to the open batch (under per-ray, in parts of at
    /// most MAX_RAYS_PER_RAY_BATCH readings, as `insert_scan` parts rays).
    fn insert_raw(&mut self, raw: RawScan) -> Result<()> {
        self.stats.scans += 1;
        let n = raw.params.n_readings as usize;
        let part = if self.config.policy == Policy::PerRay {
            MAX_RAYS_PER_RAY_BATCH
        } else {
            n.max(1)
        };
        for first in (0..n.max(1)).step_by(part) {
            let count = part.min(n - first.min(n));
            if self.config.policy == Policy::PerRay
                && self.batch_rays() + count > MAX_RAYS_PER_RAY_BATCH
            {
                self.run_batch()?;
            }
            if self.passing {
                self.passed += count;
            } else {
                let mut p = raw.clone();
                p.params.first = first as u32;
                p.params.n_readings = count as u32;
                p.params.scan = self.scans;
                self.raw_readings += count;
                self.raw.push(p);
            }
            self.scans += 1;
            if self.scans >= self.batch_scans() {
                self.run_batch()?;
            }
        }
        Ok(())
    }

    /// Adds the scans in order, as `insert_scan` each.
    pub fn insert_scans<'a>(&mut self, scans: impl IntoIterator<Item = &'a Scan>) -> Result<()> {
        for s in scans {
            self.insert_scan(s)?;
        }
        Ok(())
    }

    /// Runs the open batch, if any (never cancelled).
    pub fn flush(&mut self) -> Result<()> {
        let cancel = self.cancel.take();
        let r = self.run_batch();
        self.cancel = cancel;
        r
    }

    /// Runs the open batch, if any: an insert's, which stops before the
    /// batch (or, with the engine, within it) when the cancel flag is set.
    fn run_batch(&mut self) -> Result<()> {
        if self.cancelled() {
            return Err(Error::Cancelled("before a batch".into()));
        }
        if self.scans == 0 {
            return Ok(());
        }
        if self.rays.is_empty() && self.raw.is_empty() && self.passed > 0 {
            // Only passed scans: nothing reaches the map.
            self.scans = 0;
            self.passed = 0;
            return Ok(());
        }
        let input = BatchInput {
            params: Params {
                n_rays: self.rays.len() as u32,
                n_scans: self.scans,
                ..self.params
            },
            rays: &self.rays,
            gauss: &self.gauss,
        };
        let t = std::time::Instant::now();
        let counts = run_on_engine(
            &mut self.engine,
            &mut self.may_fall_back,
            self.stats.batches == 0,
            &input,
            &self.raw,
            // What `cancellable` gave the engine (none in a flush).
            self.cancel.clone(),
        )?;
        if let Some(c) = counts {
            self.stats.rays += c.rays;
            self.stats.dropped += c.readings - c.rays;
            self.stats.cell_updates += c.cell_updates;
            self.raw.clear();
            self.raw_readings = 0;
        }
        self.times.engine_seconds += t.elapsed().as_secs_f64();
        self.rays.clear();
        self.scans = 0;
        self.passed = 0;
        self.stats.batches += 1;
        Ok(())
    }

    /// The map so far: runs the open batch and copies the map out, leaving
    /// the mapper usable. Equal to `finish` on the scans inserted until now
    /// (under per-ray, an early flush also ends a batch early, which moves
    /// where later sums are clamped).
    pub fn snapshot(&mut self) -> Result<Map> {
        self.flush()?;
        let (keys, layers) = self.engine.snapshot(self.config.counts)?;
        Ok(Map::from_parts(
            self.config.clone(),
            BrickIndex::from_keys(keys),
            layers,
        ))
    }

    /// Runs what is left and returns the map (handed over, not copied).
    pub fn finish(mut self) -> Result<(Map, MapperStats)> {
        self.flush()?;
        // The batch buffers go before the engine hands over the map.
        (self.rays, self.raw) = (Vec::new(), Vec::new());
        let (keys, layers) = self.engine.into_layers(self.config.counts)?;
        let map = Map::from_parts(self.config, BrickIndex::from_keys(keys), layers);
        Ok((map, self.stats))
    }
}
