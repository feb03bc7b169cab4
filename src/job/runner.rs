//! A mapping run fed one measurement at a time, as inputs stream in, and
//! what it did.

use crate::engine::mapper::Mapper;
use crate::engine::ray::Scan;
use crate::engine::stats::{MapperStats, MapperTimes};
use crate::error::{num, Error, Result};
use crate::input::{in_file, pose_reach};
use crate::map::Map;
use crate::measurement::Measurement;
use crate::numbers::{count, s_int};
use crate::sensor::{DepthImage, LidarScan, PointCloud};
use crate::MapConfig;
use std::path::Path;
use std::time::{Duration, Instant};

/// What a mapping run did.
#[derive(Clone, Debug)]
pub struct MapRun {
    /// The map built.
    pub map: Map,
    /// What went into it.
    pub stats: MapperStats,
    /// The engine that built it, in words.
    pub backend: String,
    /// Wall time of the mapping itself (rays to finished map), without I/O.
    pub elapsed: Duration,
    /// How much of it went to preparing rays and to the engine.
    pub times: MapperTimes,
}

/// The process's peak resident memory so far (Linux: VmHWM), in bytes.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

impl MapRun {
    /// Rays mapped per second of `elapsed`.
    pub fn rays_per_second(&self) -> f64 {
        self.stats.rays as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }

    /// One line for people: what went in, what came out, how fast.
    pub fn summary_line(&self) -> String {
        self.summary_line_of(&self.map.summary())
    }

    /// [`MapRun::summary_line`] with the map's summary counted already.
    pub fn summary_line_of(&self, s: &crate::map::MapSummary) -> String {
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

/// A measurement checked and ready for the mapper: a lidar turn, a depth
/// image or a point cloud as its readings (the mapper's `rays` stage makes
/// a turn's or an image's rays; a cloud's are prepared as they are made),
/// anything else as rays.
enum Checked<'m> {
    Lidar(&'m LidarScan),
    Depth(&'m DepthImage),
    Cloud(&'m PointCloud, glam::DVec3),
    Rays(Scan),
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
    /// `total`: the number of measurements, when known (for the progress
    /// bar); `Some(0)` when inputs will say (`progress::mapping`).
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

    /// The configuration of the map being built.
    pub fn config(&self) -> &MapConfig {
        &self.config
    }

    /// More measurements to come than the bar counted so far.
    pub(super) fn add_total(&mut self, n: u64) {
        crate::progress::counted(&self.bar, n);
    }

    /// Shows which input is being read until its scans are counted.
    pub(super) fn reading(&self, path: &Path) {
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

    /// While `on`, measurements are passed, not mapped: see
    /// [`Mapper::set_passing`] (a tile's run keeps every batch's cuts).
    pub fn set_passing(&mut self, on: bool) {
        self.mapper.set_passing(on);
    }

    /// Maps one measurement. An error of the reading (a bad pose, a sensor
    /// beyond the map's reach) names the scan, and nothing reached the map.
    pub fn insert(&mut self, m: &Measurement) -> Result<()> {
        let checked = self.check(m)?;
        self.map(checked)
    }

    /// Maps one measurement of `path`. A reading the mapper cannot take (a
    /// pose beyond the map's reach) is a bad reading like one that does not
    /// parse: pushed to `skipped` under `skip_bad`, else an error naming the
    /// file. Errors of the mapper itself are never skipped.
    pub fn insert_checked(
        &mut self,
        m: &Measurement,
        path: &Path,
        skip_bad: bool,
        skipped: &mut Vec<Error>,
    ) -> Result<()> {
        match self.check(m) {
            Ok(checked) => self.map(checked),
            Err(e) if skip_bad => {
                skipped.push(in_file(path, e));
                Ok(())
            }
            Err(e) => Err(in_file(path, e)),
        }
    }

    /// A measurement's readings and pose checked, and the sensor within the
    /// map's reach: an error here is the reading's fault, nothing reached
    /// the map, and the run may go on without it (`--skip-bad`).
    fn check<'m>(&mut self, m: &'m Measurement) -> Result<Checked<'m>> {
        let start = Instant::now();
        let in_scan = |e| in_scan(self.scans, e);
        let checked = match m {
            Measurement::Lidar(l) => {
                l.check().map_err(in_scan)?;
                self.check_reach(l.pose.translation, lidar_longest(l, &self.config))?;
                Checked::Lidar(l)
            }
            Measurement::Depth(d) => {
                d.check().map_err(in_scan)?;
                self.check_reach(d.pose.translation, self.config.max_range)?;
                Checked::Depth(d)
            }
            Measurement::Cloud(c) => {
                let origin = c.rays().map_err(in_scan)?.origin;
                let longest = c
                    .points
                    .iter()
                    .map(|p| (*p - c.sensor_origin).length())
                    .filter(|l| l.is_finite())
                    .fold(0.0, f64::max);
                self.check_reach(origin, longest)?;
                Checked::Cloud(c, origin)
            }
            _ => {
                let scan = m.to_scan(&self.config).map_err(in_scan)?;
                let longest = scan
                    .rays
                    .iter()
                    .map(|r| (r.end - r.origin).length())
                    .fold(0.0, f64::max);
                let mut last = None;
                for r in &scan.rays {
                    if last != Some(r.origin) {
                        last = Some(r.origin);
                        self.check_reach(r.origin, longest)?;
                    }
                }
                Checked::Rays(scan)
            }
        };
        self.busy += start.elapsed();
        Ok(checked)
    }

    /// A sensor at `origin` whose longest ray is `longest` metres (cut at
    /// max range) is within the map's reach.
    fn check_reach(&self, origin: glam::DVec3, longest: f64) -> Result<()> {
        let (i, r) = (self.scans, origin);
        let longest = longest.min(self.config.max_range);
        let reach = pose_reach(&self.config).with_rays(longest);
        if r.abs().max_element() > reach {
            return Err(Error::Invalid {
                    what: "pose",
                    reason: format!(
                        "scan {i}: sensor at ({}, {}, {}) m is farther from the map origin than the map reaches for its rays (±{} m with rays up to {} m at {} m resolution)",
                        num(r.x),
                        num(r.y),
                        num(r.z),
                        num(reach.floor()),
                        num(longest),
                        num(self.config.resolution),
                    ),
                });
        }
        Ok(())
    }

    /// Maps a measurement [`Runner::check`] took.
    fn map(&mut self, checked: Checked) -> Result<()> {
        let start = Instant::now();
        let i = self.scans;
        let origin = match checked {
            Checked::Lidar(l) => {
                self.mapper.insert_lidar(l)?;
                Some(l.pose.translation)
            }
            Checked::Depth(d) => {
                self.mapper.insert_depth(d)?;
                Some(d.pose.translation)
            }
            Checked::Cloud(c, origin) => {
                self.mapper.insert_cloud(c)?;
                Some(origin)
            }
            Checked::Rays(scan) => {
                self.mapper.insert_scan(&scan)?;
                scan.rays.first().map(|r| r.origin)
            }
        };
        if self.first_origin.is_none() {
            self.first_origin = origin;
        }
        self.scans += 1;
        self.busy += start.elapsed();
        self.progress(i);
        Ok(())
    }

    /// The progress bar after scan `i`.
    fn progress(&mut self, i: u64) {
        if i.is_multiple_of(16) {
            self.bar.set_position(self.scans);
            // A rate needs some time behind it to mean anything.
            if self.busy.as_secs_f64() > 0.2 {
                let rate = self.mapper.stats().rays as f64 / self.busy.as_secs_f64();
                self.bar.set_message(format!("{:.2} M rays/s", rate / 1e6));
            }
        }
    }

    /// Runs what is left and returns the map.
    pub fn finish(mut self) -> Result<MapRun> {
        let start = Instant::now();
        // The last batch runs here: flush first so its time is counted.
        self.mapper.flush()?;
        let times = self.mapper.times()?;
        let (map, stats) = self.mapper.finish()?;
        self.bar.finish_and_clear();
        Ok(MapRun {
            map,
            stats,
            backend: self.backend,
            elapsed: self.busy + start.elapsed(),
            times,
        })
    }
}

/// The longest ray of a lidar turn as the mapper makes them (before the
/// cut at max range): a hit's range, a no-return's range_max unless
/// no-returns are dropped; readings below range_min make none.
fn lidar_longest(l: &LidarScan, config: &MapConfig) -> f64 {
    let (min, max) = (l.lidar.range_min(), l.lidar.range_max());
    l.ranges
        .iter()
        .filter_map(|&r| {
            let no_return = !(r.is_finite() && r > 0.0) || r >= max;
            match no_return {
                true if config.ignore_no_return => None,
                true => Some(max),
                false if r < min => None,
                false => Some(r),
            }
        })
        .fold(0.0, f64::max)
}

/// A reading's error, naming the scan it is in.
fn in_scan(i: u64, e: Error) -> Error {
    match e {
        Error::Invalid { what, reason } => Error::Invalid {
            what,
            reason: format!("scan {i}: {reason}"),
        },
        e => e,
    }
}
