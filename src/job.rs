//! The jobs the CLI runs, as library functions: map measurements and time it.
//! Reading inputs is [`crate::input`]; its names are re-exported here.

pub use crate::input::*;

use crate::error::{Error, Result};
use crate::map::Map;
use crate::mapper::{Backend, Mapper, MapperStats};
use crate::sensor::LaserScan;
use crate::{Dims, MapConfig};
use std::path::{Path, PathBuf};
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

/// What [`map_files`] did: the run, and what reading the inputs reported.
#[derive(Debug)]
pub struct FilesRun {
    pub run: MapRun,
    /// Readings skipped under `skip_bad`, with their errors.
    pub skipped: Vec<Error>,
    /// Facts worth telling the user, in input order.
    pub notes: Vec<String>,
    /// The sensor origin of the first ray mapped, if any.
    pub first_origin: Option<glam::DVec3>,
}

/// `occmap map`: the inputs streamed in order into one map on `backend`.
/// Planar inputs make a 2D map, any 3D input a 3D map (`config.dims` is
/// replaced). The configuration is checked before any input is read.
pub fn map_files(
    paths: &[PathBuf],
    config: &MapConfig,
    backend: Backend,
    opts: &InputOptions,
) -> Result<FilesRun> {
    config.validate()?;
    let dims = if paths.iter().any(|p| input_dims(p, opts) == Dims::Three) {
        Dims::Three
    } else {
        Dims::Two
    };
    let config = MapConfig {
        dims,
        ..config.clone()
    };
    let mut runner = Runner::new(Mapper::new(config, backend)?, None);
    let (mut skipped, mut notes) = (Vec::new(), Vec::new());
    for path in paths {
        // Measurements go to the map as they are read: a long depth
        // sequence never has to fit in memory.
        let report = stream_input(path, opts, &mut |m| runner.insert(&m))?;
        notes.extend(report.notes);
        skipped.extend(report.skipped);
    }
    let first_origin = runner.first_origin();
    Ok(FilesRun {
        run: runner.finish()?,
        skipped,
        notes,
        first_origin,
    })
}

/// A map file as `occmap info` reads it: the map, and OctoMap's own facts
/// when the file is a `.bt`.
#[derive(Clone, Debug)]
pub struct MapFile {
    pub map: Map,
    pub bt: Option<crate::io::bt::BtInfo>,
}

impl MapFile {
    /// Reads any map format occmap reads (told by content, not name).
    pub fn read(path: &Path) -> Result<MapFile> {
        use crate::io::bt;
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        if bt::is_bt(&bytes) {
            let tree = bt::decode_bt(&bytes, path)?;
            let map = tree.to_map(path)?;
            return Ok(MapFile {
                map,
                bt: Some(tree.info),
            });
        }
        Ok(MapFile {
            map: crate::io::read_map(path)?,
            bt: None,
        })
    }

    /// What `occmap info --json` prints (keys in README.md): the map's
    /// summary, or for a `.bt` OctoMap's facts with the summary under `map`.
    pub fn info_json(&self) -> serde_json::Value {
        let summary = serde_json::to_value(self.map.summary()).unwrap_or_default();
        match &self.bt {
            Some(info) => {
                let mut v = serde_json::to_value(info).unwrap_or_default();
                v["format"] = "bt".into();
                v["map"] = summary;
                v
            }
            None => summary,
        }
    }
}

/// What [`save_map`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Saved {
    /// The files written: the map, and a sidecar where the format has one.
    pub files: Vec<PathBuf>,
    /// A map_server picture's width and height in pixels.
    pub pixels: Option<(u32, u32)>,
}

/// Writes `map` in the format the extension of `path` names: `.occ`, `.bt`
/// (OctoMap), `.pgm` or `.yaml` (ROS map_server, the layer at height
/// `slice_z` metres, default layer 0), `.npy` (probabilities, or log-odds in
/// nats with `log_odds`).
pub fn save_map(map: &Map, path: &Path, slice_z: Option<f64>, log_odds: bool) -> Result<Saved> {
    use crate::io;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let one = |p: &Path| Saved {
        files: vec![p.to_path_buf()],
        pixels: None,
    };
    match ext.as_str() {
        "bt" => io::bt::write_bt(map, path).map(|_| one(path)),
        "occ" => io::occ::write_occ(map, path).map(|_| one(path)),
        "pgm" | "yaml" => {
            let pgm = path.with_extension("pgm");
            let layer = crate::render::layer_of(map, slice_z)?;
            let s = io::pgm::write_map_server(map, &pgm, layer)?;
            let yaml = io::pgm::yaml_path(&pgm);
            Ok(Saved {
                files: vec![pgm, yaml],
                pixels: Some((s.width, s.height)),
            })
        }
        "npy" => {
            let values = if log_odds {
                io::npy::NpyValues::LogOdds
            } else {
                io::npy::NpyValues::Probability
            };
            io::npy::write_npy(map, path, values)?;
            Ok(Saved {
                files: vec![path.to_path_buf(), io::npy::sidecar_path(path)],
                pixels: None,
            })
        }
        _ => Err(Error::input(
            path,
            0,
            "extension",
            "unknown export format (expected .bt, .pgm, .yaml, .npy or .occ)",
        )),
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
