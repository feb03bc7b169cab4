// Long: the map run, the map-file facts and saving in every format are the three jobs the CLI and
// Python share.
//! The jobs the CLI runs, as library functions: map measurements and time it.
//! Reading inputs is [`crate::input`].

use crate::config::Backend;
use crate::engine::mapper::{Mapper, MapperStats, MapperTimes};
use crate::engine::ray::Scan;
use crate::error::{num, Error, Result};
use crate::input::{in_file, map_dims, pose_reach, stream_input, InputOptions};
use crate::map::Map;
use crate::measurement::Measurement;
use crate::numbers::{count, round_to, s_int};
use crate::sensor::LaserScan;
use crate::{Dims, MapConfig};
use std::path::{Path, PathBuf};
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

/// What [`map_files`] did: the run, and what reading the inputs reported.
#[derive(Debug)]
pub struct FilesRun {
    /// The mapping run.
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
    let dims = map_dims(paths, opts);
    let config = MapConfig {
        dims,
        ..config.clone()
    };
    let opts = &InputOptions {
        reach: opts.reach.or(Some(pose_reach(&config))),
        ..opts.clone()
    };
    let mut runner = Runner::new(Mapper::new(config, backend)?, None);
    let (mut skipped, mut notes) = (Vec::new(), Vec::new());
    for path in paths {
        // Measurements go to the map as they are read: a long depth
        // sequence never has to fit in memory.
        let report = stream_input(path, opts, &mut |m| {
            runner.insert_checked(&m, path, opts.skip_bad, &mut skipped)
        })?;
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
    /// The map.
    pub map: Map,
    /// OctoMap's own facts, for a `.bt`.
    pub bt: Option<crate::io::bt::BtInfo>,
}

impl MapFile {
    /// Reads any map format occmap reads (told by content, not name).
    pub fn read(path: &Path) -> Result<MapFile> {
        use crate::io::bt;
        if path.is_dir() {
            return Ok(MapFile {
                map: crate::io::read_map(path)?,
                bt: None,
            });
        }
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
        info_json(Some(&self.map), self.bt.as_ref())
    }
}

/// `occmap info --json` of a map (keys in README.md), with OctoMap's facts
/// first when it came from a `.bt`; numbers rounded to what they mean. No
/// map (a `.bt` too large to expand): `"map": null`.
pub fn info_json(map: Option<&Map>, bt: Option<&crate::io::bt::BtInfo>) -> serde_json::Value {
    let summary = map.map_or(serde_json::Value::Null, |m| summary_json(&m.summary()));
    match bt {
        Some(info) => {
            let mut v = serde_json::to_value(info).unwrap_or_default();
            v["format"] = "bt".into();
            v["map"] = summary;
            for k in ["bounds_min", "bounds_max"] {
                v[k] = rounded(&v[k], 9);
            }
            // Sums of leaf volumes: float noise below a cubic millimetre.
            for k in ["occupied_volume_m3", "free_volume_m3"] {
                v[k] = rounded(&v[k], 6);
            }
            v
        }
        None => summary,
    }
}

/// A map summary as JSON, bounds rounded to a nanometre (float noise off).
pub fn summary_json(s: &crate::map::MapSummary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap_or_default();
    for k in ["bounds_min", "bounds_max"] {
        v[k] = rounded(&v[k], 9);
    }
    v
}

/// Numbers (or arrays of them) rounded to `digits` decimals; anything else as is.
pub fn rounded(v: &serde_json::Value, digits: i32) -> serde_json::Value {
    match v {
        serde_json::Value::Array(a) => a.iter().map(|x| rounded(x, digits)).collect(),
        serde_json::Value::Number(n) => {
            n.as_f64().map_or(v.clone(), |f| round_to(f, digits).into())
        }
        _ => v.clone(),
    }
}

/// How [`save_map`] writes the formats that take options.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SaveOptions {
    /// .pgm (required for a 3D map) and .npy: the layer holding height z (m).
    pub slice_z: Option<f64>,
    /// .npy: log-odds in nats instead of probabilities.
    pub log_odds: bool,
    /// .ply and .pcd: the free cells too, not only the occupied ones.
    pub free: bool,
}

/// What [`save_map`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Saved {
    /// The files written: the map, and a sidecar where the format has one.
    pub files: Vec<PathBuf>,
    /// A map_server picture's width and height in pixels.
    pub pixels: Option<(u32, u32)>,
    /// The layer of a 3D map a .pgm or .npy holds.
    pub layer: Option<i32>,
    /// Voxel centres a .ply or .pcd holds.
    pub points: Option<usize>,
}

/// The extensions [`save_map`] writes, for messages.
pub const SAVE_FORMATS: &str = ".occ, .bt, .ot, .pgm, .yaml, .npy, .ply or .pcd";

/// Writes `map` in the format the extension of `path` names: `.occ`, `.bt`
/// and `.ot` (OctoMap), `.pgm` or `.yaml` (ROS map_server), `.npy`, `.ply`
/// or `.pcd` (voxel centres). An option that does not apply to the format is
/// refused, not ignored.
pub fn save_map(map: &Map, path: &Path, opts: &SaveOptions) -> Result<Saved> {
    use crate::io;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let refuse = |flag: &str, what: &str| -> Result<()> {
        Err(Error::input(
            path,
            0,
            flag,
            format!("{flag} applies to {what}, not to a .{ext} file"),
        ))
    };
    if opts.slice_z.is_some() && !matches!(ext.as_str(), "pgm" | "yaml" | "npy") {
        refuse("--slice", ".pgm and .npy exports")?;
    }
    if opts.log_odds && ext != "npy" {
        refuse("--log-odds", ".npy exports")?;
    }
    if opts.free && !matches!(ext.as_str(), "ply" | "pcd") {
        refuse("--free", ".ply and .pcd exports")?;
    }
    let layer = opts
        .slice_z
        .map(|z| crate::render::layer_of(map, Some(z)))
        .transpose()?;
    let mut saved = Saved {
        files: vec![path.to_path_buf()],
        pixels: None,
        layer,
        points: None,
    };
    match ext.as_str() {
        "bt" => io::bt::write_bt(map, path)?,
        "ot" => io::ot::write_ot(map, path)?,
        "occ" => io::occ::write_occ(map, path)?,
        "pgm" | "yaml" => {
            if map.config.dims == Dims::Three && layer.is_none() {
                return Err(Error::input(
                    path,
                    0,
                    "--slice",
                    "a 3D map exports to map_server one layer at a time: pick it with --slice z=H (m)",
                ));
            }
            let pgm = path.with_extension("pgm");
            let s = io::pgm::write_map_server(map, &pgm, layer.unwrap_or(0))?;
            saved.pixels = Some((s.width, s.height));
            saved.files = vec![pgm.clone(), io::pgm::yaml_path(&pgm)];
        }
        "npy" => {
            let values = if opts.log_odds {
                io::npy::NpyValues::LogOdds
            } else {
                io::npy::NpyValues::Probability
            };
            io::npy::write_npy(map, path, values, layer)?;
            saved.files.push(io::npy::sidecar_path(path));
        }
        "ply" | "pcd" => {
            let format = if ext == "ply" {
                io::voxels::VoxelFormat::Ply
            } else {
                io::voxels::VoxelFormat::Pcd
            };
            saved.points = Some(io::voxels::write_voxels(map, path, format, opts.free)?);
        }
        _ => {
            return Err(Error::input(
                path,
                0,
                "extension",
                format!("unknown export format (expected {SAVE_FORMATS})"),
            ))
        }
    }
    Ok(saved)
}

/// "layer z 1.2 to 1.25 m".
pub fn layer_text(map: &Map, z: i32) -> String {
    let r = map.config.resolution;
    format!(
        "layer z {} to {} m",
        round_to(z as f64 * r, 6),
        round_to((z + 1) as f64 * r, 6)
    )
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

    /// The configuration of the map being built.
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

    /// While `on`, measurements are passed, not mapped: see
    /// [`Mapper::set_passing`] (a tile's run keeps every batch's cuts).
    pub fn set_passing(&mut self, on: bool) {
        self.mapper.set_passing(on);
    }

    /// Maps one measurement: [`Runner::rays_of`], then [`Runner::insert_rays`];
    /// a lidar turn or a depth image goes in as its raw readings instead
    /// ([`Runner::insert_readings`]).
    pub fn insert(&mut self, m: &Measurement) -> Result<()> {
        if self.check_readings(m)? {
            return self.insert_readings(m);
        }
        let scan = self.rays_of(m)?;
        self.insert_rays(&scan)
    }

    /// For a lidar turn, a depth image or a point cloud (Ok(true)), the
    /// checks [`Runner::rays_of`] makes: its readings and pose, and a sensor
    /// within the map's reach. Ok(false) for other measurements.
    pub fn check_readings(&mut self, m: &Measurement) -> Result<bool> {
        let i = self.scans;
        let (checked, origin) = match m {
            Measurement::Lidar(l) => (l.check(), l.pose.translation),
            Measurement::Depth(d) => (d.check(), d.pose.translation),
            Measurement::Cloud(c) => match c.rays() {
                Ok(rays) => (Ok(()), rays.origin),
                Err(e) => (Err(e), glam::DVec3::ZERO),
            },
            _ => return Ok(false),
        };
        checked.map_err(|e| match e {
            Error::Invalid { what, reason } => Error::Invalid {
                what,
                reason: format!("scan {i}: {reason}"),
            },
            e => e,
        })?;
        self.check_reach(origin)?;
        Ok(true)
    }

    /// Maps a lidar turn, a depth image or a point cloud
    /// [`Runner::check_readings`] took (the mapper's `rays` stage makes a
    /// turn's or an image's rays; a cloud's are prepared as they are made).
    pub fn insert_readings(&mut self, m: &Measurement) -> Result<()> {
        let start = Instant::now();
        let i = self.scans;
        let origin = match m {
            Measurement::Cloud(c) => {
                self.mapper.insert_cloud(c)?;
                c.rays()?.origin
            }
            Measurement::Lidar(l) => {
                self.mapper.insert_lidar(l)?;
                l.pose.translation
            }
            Measurement::Depth(d) => {
                self.mapper.insert_depth(d)?;
                d.pose.translation
            }
            _ => return self.insert(m),
        };
        self.first_origin.get_or_insert(origin);
        self.scans += 1;
        self.busy += start.elapsed();
        self.progress(i);
        Ok(())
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
        let mut last = None;
        for r in &scan.rays {
            if last == Some(r.origin) {
                continue;
            }
            last = Some(r.origin);
            self.check_reach(r.origin)?;
        }
        self.busy += start.elapsed();
        Ok(scan)
    }

    /// A sensor at `origin` is within the map's reach.
    fn check_reach(&self, origin: glam::DVec3) -> Result<()> {
        let (i, r) = (self.scans, origin);
        let reach = pose_reach(&self.config);
        if r.abs().max_element() > reach {
            return Err(Error::Invalid {
                    what: "pose",
                    reason: format!(
                        "scan {i}: sensor at ({}, {}, {}) m is farther from the map origin than the map reaches (±{} m at {} m resolution and {} m max range)",
                        num(r.x),
                        num(r.y),
                        num(r.z),
                        num(reach.floor()),
                        num(self.config.resolution),
                        num(self.config.max_range)
                    ),
                });
        }
        Ok(())
    }

    /// Maps one measurement of `path`. A reading the mapper cannot take (a
    /// pose beyond the map's reach) is a bad reading like one that does not
    /// parse: pushed to `skipped` under `skip_bad`, else an error naming the file.
    pub fn insert_checked(
        &mut self,
        m: &Measurement,
        path: &Path,
        skip_bad: bool,
        skipped: &mut Vec<Error>,
    ) -> Result<()> {
        let rays = match self.check_readings(m) {
            Ok(true) => return self.insert_readings(m),
            Ok(false) => self.rays_of(m),
            Err(e) => Err(e),
        };
        match rays {
            Ok(scan) => self.insert_rays(&scan),
            Err(e) if skip_bad => {
                skipped.push(in_file(path, e));
                Ok(())
            }
            Err(e) => Err(in_file(path, e)),
        }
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
