//! Throughput measurement of `occmap bench` (which `benches/throughput.rs` runs):
//! the same scans on each backend (and OctoMap, when it is installed), best
//! of N runs, with rays/s, cell updates/s, memory per cell and ratios.

use super::report::{BenchReport, BenchRow};
use occmap::engine::GpuContext;
use occmap::job::{self, MapRun};
use occmap::sensor::Measurement;
use occmap::{Backend, Error, MapConfig, Mapper, Result};
use std::path::Path;
use std::sync::Arc;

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
