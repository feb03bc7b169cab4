//! The jobs the CLI runs, as library functions: map measurements and time it.
//! Reading inputs is [`crate::input`]; its names are re-exported here.

pub use crate::input::*;

use crate::error::{num, Error, Result};
use crate::map::Map;
use crate::mapper::{Backend, Mapper, MapperStats};
use crate::ray::Scan;
use crate::sensor::LaserScan;
use crate::MapConfig;
use std::time::{Duration, Instant};

/// What a mapping run did.
#[derive(Clone, Debug)]
pub struct MapRun {
    pub map: Map,
    pub stats: MapperStats,
    pub backend: String,
    /// Wall time of the mapping itself (rays to finished map), without I/O.
    pub elapsed: Duration,
}

impl MapRun {
    pub fn rays_per_second(&self) -> f64 {
        self.stats.rays as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }

    /// One line for people: what went in, what came out, how fast.
    pub fn summary_line(&self) -> String {
        let s = self.map.summary();
        format!(
            "{} scans, {} rays ({} dropped) -> {} cells known, {} occupied, {} free; backend {}; {:.3} s, {:.2} M rays/s, {:.1} M cell updates/s",
            s_int(self.stats.scans),
            s_int(self.stats.rays),
            s_int(self.stats.dropped),
            s_int(s.known_cells),
            s_int(s.occupied_cells),
            s_int(s.free_cells),
            self.backend,
            self.elapsed.as_secs_f64(),
            self.rays_per_second() / 1e6,
            self.stats.cell_updates as f64 / self.elapsed.as_secs_f64().max(1e-9) / 1e6,
        )
    }
}

/// 1234567 -> "1,234,567".
pub fn s_int(v: u64) -> String {
    let s = v.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Maps measurements with a new mapper on `backend`.
pub fn map_measurements(
    config: &MapConfig,
    backend: Backend,
    scans: &[Measurement],
) -> Result<MapRun> {
    let mapper = Mapper::new(config.clone(), backend)?;
    run_mapper(mapper, scans)
}

/// Maps laser scans with a new mapper on `backend`.
pub fn map_laser_scans(
    config: &MapConfig,
    backend: Backend,
    scans: &[LaserScan],
) -> Result<MapRun> {
    let ms: Vec<Measurement> = scans.iter().cloned().map(Measurement::Laser).collect();
    map_measurements(config, backend, &ms)
}

/// Feeds measurements to a mapper and times it (conversion to rays included).
pub fn run_mapper(mapper: Mapper, scans: &[Measurement]) -> Result<MapRun> {
    let mut runner = Runner::new(mapper, Some(scans.len() as u64));
    for m in scans {
        runner.insert(m)?;
    }
    runner.finish()
}

/// A mapping run fed one measurement at a time (as inputs stream in), timing
/// only the mapping itself: conversion to rays, the stages, the download.
pub struct Runner {
    mapper: Mapper,
    config: MapConfig,
    backend: String,
    busy: Duration,
    scans: u64,
    first_origin: Option<glam::DVec3>,
    bar: indicatif::ProgressBar,
}

impl Runner {
    /// `total`: the number of measurements, when known (for the progress bar).
    pub fn new(mapper: Mapper, total: Option<u64>) -> Self {
        Runner {
            config: mapper.config().clone(),
            backend: mapper.backend_name(),
            mapper,
            busy: Duration::ZERO,
            scans: 0,
            first_origin: None,
            bar: crate::progress::mapping(total),
        }
    }

    pub fn config(&self) -> &MapConfig {
        &self.config
    }

    /// The sensor origin of the first ray mapped, if any.
    pub fn first_origin(&self) -> Option<glam::DVec3> {
        self.first_origin
    }

    /// Maps one measurement: [`Runner::rays_of`], then [`Runner::insert_rays`].
    pub fn insert(&mut self, m: &Measurement) -> Result<()> {
        let scan = self.rays_of(m)?;
        self.insert_rays(&scan)
    }

    /// The rays of a measurement, checked: an error here is the reading's
    /// fault (a bad pose, one beyond the map's reach), nothing reached the
    /// map, and the run may go on without it (`--skip-bad`).
    pub fn rays_of(&mut self, m: &Measurement) -> Result<Scan> {
        let start = Instant::now();
        let i = self.scans;
        let scan = m.to_scan(&self.config).map_err(|e| match e {
            Error::Invalid { what, reason } => Error::Invalid {
                what,
                reason: format!("scan {i}: {reason}"),
            },
            e => e,
        })?;
        let reach = pose_reach(&self.config);
        let mut last = None;
        for r in &scan.rays {
            if last == Some(r.origin) {
                continue;
            }
            last = Some(r.origin);
            if r.origin.abs().max_element() > reach {
                return Err(Error::Invalid {
                    what: "pose",
                    reason: format!(
                        "scan {i}: sensor at ({}, {}, {}) m is farther from the map origin than the map reaches (±{} m at {} m resolution and {} m max range)",
                        num(r.origin.x),
                        num(r.origin.y),
                        num(r.origin.z),
                        num(reach.floor()),
                        num(self.config.resolution),
                        num(self.config.max_range)
                    ),
                });
            }
        }
        self.busy += start.elapsed();
        Ok(scan)
    }

    /// Maps rays that [`Runner::rays_of`] made.
    pub fn insert_rays(&mut self, scan: &Scan) -> Result<()> {
        let start = Instant::now();
        let i = self.scans;
        if self.first_origin.is_none() {
            self.first_origin = scan.rays.first().map(|r| r.origin);
        }
        self.mapper.insert_scan(scan)?;
        self.scans += 1;
        self.busy += start.elapsed();
        if i.is_multiple_of(16) {
            self.bar.set_position(self.scans);
            let rate = self.mapper.stats().rays as f64 / self.busy.as_secs_f64().max(1e-9);
            self.bar.set_message(format!("{:.2} M", rate / 1e6));
        }
        Ok(())
    }

    /// Runs what is left and returns the map.
    pub fn finish(self) -> Result<MapRun> {
        let start = Instant::now();
        let (map, stats) = self.mapper.finish()?;
        self.bar.finish_and_clear();
        Ok(MapRun {
            map,
            stats,
            backend: self.backend,
            elapsed: self.busy + start.elapsed(),
        })
    }
}
