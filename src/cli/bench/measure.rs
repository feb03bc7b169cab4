//! Throughput measurement of `occmap bench` (which `benches/throughput.rs` runs):
//! the same scans on each backend (and OctoMap, when it is installed), best
//! of N runs, with rays/s, cell updates/s, memory per cell and ratios.

use occmap::engine::gpu::GpuContext;
use occmap::job::{self, MapRun};
use occmap::measurement::Measurement;
use occmap::{Backend, Error, MapConfig, Mapper, Result};
use std::path::Path;
use std::sync::Arc;

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    pub backend: String,
    pub device: String,
    pub seconds: f64,
    /// Of `seconds`: host time preparing rays (for the GPU, the CPU's share
    /// of each batch) and time in the engine's batches.
    pub prepare_seconds: f64,
    pub engine_seconds: f64,
    /// Of `engine_seconds`, by stage (the CPU engine's steps).
    pub stage_seconds: Vec<occmap::StageTime>,
    pub rays_per_second: f64,
    pub cell_updates_per_second: f64,
    pub known_cells: u64,
    pub memory_bytes: u64,
    pub bytes_per_known_cell: f64,
    /// Speed relative to the one-thread CPU row (if measured).
    pub vs_cpu1: Option<f64>,
    /// Speed relative to OctoMap (if measured).
    pub vs_octomap: Option<f64>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    pub input: String,
    pub resolution: f64,
    pub policy: String,
    pub scans: u64,
    pub rays: u64,
    pub cell_updates: u64,
    pub repeats: u32,
    pub rows: Vec<BenchRow>,
    /// Why OctoMap was not measured, when asked for and not possible.
    pub octomap_note: Option<String>,
}

impl BenchReport {
    pub fn table(&self) -> String {
        let mut s = format!(
            "input {}: {} scans, {} rays, {} cell updates; resolution {} m, {}, best of {}\n",
            self.input,
            occmap::numbers::s_int(self.scans),
            occmap::numbers::s_int(self.rays),
            occmap::numbers::s_int(self.cell_updates),
            self.resolution,
            self.policy,
            self.repeats
        );
        s += &format!(
            "{:<8} {:>9} {:>9} {:>9} {:>12} {:>14} {:>12} {:>10} {:>9} {:>9}  device\n",
            "backend",
            "seconds",
            "prepare",
            "engine",
            "M rays/s",
            "M updates/s",
            "known cells",
            "B/cell",
            "vs cpu1",
            "vs octo"
        );
        let ratio = |r: Option<f64>| r.map(|v| format!("{v:.2}x")).unwrap_or_else(|| "-".into());
        for r in &self.rows {
            s += &format!(
                "{:<8} {:>9.4} {:>9.4} {:>9.4} {:>12.2} {:>14.1} {:>12} {:>10.2} {:>9} {:>9}  {}\n",
                r.backend,
                r.seconds,
                r.prepare_seconds,
                r.engine_seconds,
                r.rays_per_second / 1e6,
                r.cell_updates_per_second / 1e6,
                occmap::numbers::s_int(r.known_cells),
                r.bytes_per_known_cell,
                ratio(r.vs_cpu1),
                ratio(r.vs_octomap),
                r.device
            );
        }
        if let Some(n) = &self.octomap_note {
            s += &format!("octomap: {n}\n");
        }
        s
    }
}

fn best_of(repeats: u32, mut f: impl FnMut() -> Result<MapRun>) -> Result<MapRun> {
    let mut best: Option<MapRun> = None;
    for _ in 0..repeats.max(1) {
        let r = f()?;
        if best.as_ref().is_none_or(|b| r.elapsed < b.elapsed) {
            best = Some(r);
        }
    }
    Ok(best.expect("at least one run"))
}

fn row(name: &str, run: &MapRun) -> BenchRow {
    let s = run.map.summary();
    let secs = run.elapsed.as_secs_f64().max(1e-9);
    BenchRow {
        backend: name.into(),
        device: run.backend.clone(),
        seconds: secs,
        prepare_seconds: run.times.prepare_seconds,
        engine_seconds: run.times.engine_seconds,
        stage_seconds: run.times.stages.clone(),
        rays_per_second: run.stats.rays as f64 / secs,
        cell_updates_per_second: run.stats.cell_updates as f64 / secs,
        known_cells: s.known_cells,
        memory_bytes: s.memory_bytes,
        bytes_per_known_cell: s.memory_bytes as f64 / s.known_cells.max(1) as f64,
        vs_cpu1: None,
        vs_octomap: None,
    }
}

/// Measures `backends` ("cpu1", "cpu", "gpu") on `scans`; `octomap` adds
/// OctoMap's time on the same rays (built in `work_dir`).
pub fn run(
    input: &str,
    config: &MapConfig,
    scans: &[Measurement],
    backends: &[String],
    repeats: u32,
    octomap: bool,
    work_dir: &Path,
) -> Result<BenchReport> {
    let mut rows = Vec::new();
    let mut stats = None;
    for b in backends {
        let run = match b.as_str() {
            "cpu1" => {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .map_err(|e| Error::Invalid {
                        what: "thread pool",
                        reason: e.to_string(),
                    })?;
                pool.install(|| {
                    best_of(repeats, || {
                        job::map_measurements(config, Backend::Cpu, scans)
                    })
                })?
            }
            "cpu" => best_of(repeats, || {
                job::map_measurements(config, Backend::Cpu, scans)
            })?,
            "gpu" => {
                // Device creation is not part of the measurement.
                let ctx = Arc::new(GpuContext::new()?);
                best_of(repeats, || {
                    job::run_mapper(Mapper::with_gpu(config.clone(), ctx.clone())?, scans)
                })?
            }
            other => {
                return Err(Error::Invalid {
                    what: "backend",
                    reason: format!("`{other}` (expected cpu1, cpu or gpu)"),
                })
            }
        };
        stats.get_or_insert(run.stats.clone());
        rows.push(row(b, &run));
    }
    let stats = stats.unwrap_or_default();
    let mut octomap_note = None;
    if octomap {
        match super::octomap::measure(config, scans, stats.cell_updates, work_dir) {
            Ok(r) => rows.push(r),
            Err(e) => octomap_note = Some(e),
        }
    }
    let base = |name: &str| {
        rows.iter()
            .find(|r| r.backend == name)
            .map(|r| r.rays_per_second)
    };
    let (cpu1, octo) = (base("cpu1"), base("octomap"));
    for r in &mut rows {
        r.vs_cpu1 = cpu1.map(|b| r.rays_per_second / b);
        r.vs_octomap = octo.map(|b| r.rays_per_second / b);
    }
    Ok(BenchReport {
        input: input.into(),
        resolution: config.resolution,
        policy: config.policy.name().into(),
        scans: stats.scans,
        rays: stats.rays,
        cell_updates: stats.cell_updates,
        repeats,
        rows,
        octomap_note,
    })
}
