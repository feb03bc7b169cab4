//! The jobs the CLI runs, as library functions: load scan inputs, map them.

use crate::error::{Error, Result};
use crate::io::carmen::{self, CarmenOptions};
use crate::map::Map;
use crate::mapper::{Backend, Mapper, MapperStats};
use crate::ray::Scan;
use crate::sensor::{LaserScan, PointCloud, SonarReading};
use crate::sim::{self, Scene};
use crate::Dims;
use crate::MapConfig;
use std::path::Path;
use std::time::{Duration, Instant};

/// Where a scan set came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputFormat {
    /// A scene file, simulated on the fly.
    Scene,
    /// A CARMEN log (FLASER / ROBOTLASER1).
    Carmen,
}

impl std::str::FromStr for InputFormat {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "scene" => Ok(InputFormat::Scene),
            "carmen" => Ok(InputFormat::Carmen),
            _ => Err(format!(
                "unknown input format `{s}` (expected scene or carmen)"
            )),
        }
    }
}

/// Guesses the format: `.toml` is a scene; text whose first data line is a
/// CARMEN record is a CARMEN log.
pub fn detect_format(path: &Path, text: &str) -> Result<InputFormat> {
    if path.extension().is_some_and(|e| e == "toml") {
        return Ok(InputFormat::Scene);
    }
    let first = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'));
    match first.and_then(|l| l.split_whitespace().next()) {
        Some(
            "FLASER" | "RLASER" | "ROBOTLASER1" | "ODOM" | "PARAM" | "SYNC" | "NEFF" | "TRUEPOS",
        ) => Ok(InputFormat::Carmen),
        None => Err(Error::input(path, 0, "", "file is empty")),
        Some(_) => Err(Error::input(
            path,
            0,
            "format",
            "unknown scan format (supported: scene .toml, CARMEN log); use --format to force one",
        )),
    }
}

/// Options for reading scan inputs.
#[derive(Clone, Debug, Default)]
pub struct InputOptions {
    pub format: Option<InputFormat>,
    pub carmen: CarmenOptions,
}

/// Reads (or simulates) the laser scans of one input file.
pub fn load_laser_scans(path: &Path, opts: &InputOptions) -> Result<Vec<LaserScan>> {
    let text = carmen::read_text(path)?;
    let format = match opts.format {
        Some(f) => f,
        None => detect_format(path, &text)?,
    };
    match format {
        InputFormat::Scene => sim::simulate(&Scene::parse(&text, path)?),
        InputFormat::Carmen => carmen::read_carmen(path, &text, &opts.carmen),
    }
}

/// One measurement at one pose, as the readers produce them.
#[derive(Clone, Debug, PartialEq)]
pub enum Measurement {
    Laser(LaserScan),
    Cloud(PointCloud),
    /// One measurement of a sonar ring: a reading per sonar.
    Sonar(Vec<SonarReading>),
}

impl Measurement {
    /// The rays of the measurement for a map with `config` (the sonar cone
    /// depends on the model and the resolution).
    pub fn to_scan(&self, config: &MapConfig) -> Result<Scan> {
        match self {
            Measurement::Laser(l) => l.to_scan(),
            Measurement::Cloud(c) => c.to_scan(),
            Measurement::Sonar(readings) => {
                let mut scan = Scan::default();
                for r in readings {
                    let s = r.to_scan(config.model, config.resolution)?;
                    scan.rays.extend(s.rays);
                    scan.dropped += s.dropped;
                }
                Ok(scan)
            }
        }
    }

    /// The map a measurement belongs in: lasers and sonars are planar, clouds 3D.
    pub fn dims(&self) -> Dims {
        match self {
            Measurement::Laser(_) | Measurement::Sonar(_) => Dims::Two,
            Measurement::Cloud(_) => Dims::Three,
        }
    }
}

impl From<LaserScan> for Measurement {
    fn from(l: LaserScan) -> Self {
        Measurement::Laser(l)
    }
}

/// Reads (or simulates) the measurements of one input file. A scene with a
/// `[sonar]` ring gives the ring's readings.
pub fn load_measurements(path: &Path, opts: &InputOptions) -> Result<Vec<Measurement>> {
    let text = carmen::read_text(path)?;
    let format = match opts.format {
        Some(f) => f,
        None => detect_format(path, &text)?,
    };
    if format == InputFormat::Scene {
        let scene = Scene::parse(&text, path)?;
        if let Some(rings) = sim::simulate_sonar(&scene)? {
            return Ok(rings.into_iter().map(Measurement::Sonar).collect());
        }
        return Ok(sim::simulate(&scene)?
            .into_iter()
            .map(Measurement::Laser)
            .collect());
    }
    Ok(load_laser_scans(path, opts)?
        .into_iter()
        .map(Measurement::Laser)
        .collect())
}

/// The dimensionality of a map for these measurements: 3D if any is 3D.
pub fn dims_of(ms: &[Measurement]) -> Dims {
    if ms.iter().any(|m| m.dims() == Dims::Three) {
        Dims::Three
    } else {
        Dims::Two
    }
}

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
pub fn run_mapper(mut mapper: Mapper, scans: &[Measurement]) -> Result<MapRun> {
    let backend = mapper.backend_name();
    let config = mapper.config().clone();
    let start = Instant::now();
    for (i, ls) in scans.iter().enumerate() {
        let scan = ls.to_scan(&config).map_err(|e| match e {
            Error::Invalid { what, reason } => Error::Invalid {
                what,
                reason: format!("scan {i}: {reason}"),
            },
            e => e,
        })?;
        mapper.insert_scan(&scan)?;
    }
    let (map, stats) = mapper.finish()?;
    Ok(MapRun {
        map,
        stats,
        backend,
        elapsed: start.elapsed(),
    })
}
