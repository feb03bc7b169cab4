//! The jobs the CLI runs, as library functions: map measurements and time it.
//! Reading inputs is [`crate::input`]; its names are re-exported here.

pub use crate::input::*;

use crate::error::{Error, Result};
use crate::map::Map;
use crate::mapper::{Backend, Mapper, MapperStats};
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
            "{}, {} ({} dropped) -> {} known, {} occupied, {} free; backend {}; {:.2} s, {:.2} M rays/s, {:.1} M cell updates/s",
            count(self.stats.scans, "scan"),
            count(self.stats.rays, "ray"),
            s_int(self.stats.dropped),
            count(s.known_cells, "cell"),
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

/// "1 scan", "2 scans", "1,234 cells": a count with its noun.
pub fn count(n: u64, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{} {noun}s", s_int(n))
    }
}

/// `v` rounded to `digits` decimals, for output meant for people and
/// scripts alike: 50.050000000000004 -> 50.05, -19.900000000000002 -> -19.9.
pub fn round_to(v: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    let r = (v * f).round() / f;
    if r == 0.0 {
        0.0
    } else {
        r
    }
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

    /// More measurements to come than the bar counted so far.
    pub fn add_total(&mut self, n: u64) {
        crate::progress::counted(&self.bar, n);
    }

    /// Shows which input is being read until its scans are counted.
    pub fn reading(&self, path: &std::path::Path) {
        let name = path.file_name().unwrap_or(path.as_os_str());
        crate::progress::reading(&self.bar, &name.to_string_lossy());
    }

    /// Prints a line on stderr above the progress bar (not into it).
    pub fn note(&self, line: &str) {
        self.bar.suspend(|| eprintln!("{line}"));
    }

    /// The sensor origin of the first ray mapped, if any.
    pub fn first_origin(&self) -> Option<glam::DVec3> {
        self.first_origin
    }

    pub fn insert(&mut self, m: &Measurement) -> Result<()> {
        let start = Instant::now();
        let i = self.scans;
        let scan = m.to_scan(&self.config).map_err(|e| match e {
            Error::Invalid { what, reason } => Error::Invalid {
                what,
                reason: format!("scan {i}: {reason}"),
            },
            e => e,
        })?;
        if self.first_origin.is_none() {
            self.first_origin = scan.rays.first().map(|r| r.origin);
        }
        self.mapper.insert_scan(&scan)?;
        self.scans += 1;
        self.busy += start.elapsed();
        if i.is_multiple_of(16) {
            self.bar.set_position(self.scans);
            // A rate needs some time behind it to mean anything.
            if self.busy.as_secs_f64() > 0.2 {
                let rate = self.mapper.stats().rays as f64 / self.busy.as_secs_f64();
                self.bar.set_message(format!("{:.2} M rays/s", rate / 1e6));
            }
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
