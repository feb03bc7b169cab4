//! Scan inputs: which format a file is, and reading (or simulating) its
//! measurements, streamed one at a time where a sequence could be long.

use crate::error::{Error, Result};
use crate::io::carmen::{self, CarmenOptions};
use crate::ray::{RayKind, Scan};
use crate::sensor::{DepthImage, LaserScan, LidarScan, PointCloud, SonarReading};
use crate::sim::{self, Scene, Scene3d};
use crate::Dims;
use crate::MapConfig;
use std::path::Path;

/// Where a scan set came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum InputFormat {
    /// A scene file, simulated on the fly.
    Scene,
    /// A CARMEN log (FLASER / ROBOTLASER1), plain or bzip2.
    Carmen,
    /// An OctoMap binary scan graph (`.graph`).
    Graph,
    /// OctoMap's plain-text scan log (`NODE x y z roll pitch yaw`, then points).
    GraphLog,
    /// A PCD point cloud (ascii or binary).
    Pcd,
    /// A PLY point cloud (ascii or binary little/big endian).
    Ply,
    /// 16-bit depth PNGs with 4x4 pose files and camera intrinsics (a
    /// directory, or one frame's PNG).
    Depth,
}

impl InputFormat {
    pub const NAMES: &'static str = "scene, carmen, graph, graph-log, pcd, ply, depth";
}

const CARMEN_TAGS: &[&str] = &[
    "FLASER",
    "RLASER",
    "ROBOTLASER1",
    "ODOM",
    "PARAM",
    "SYNC",
    "NEFF",
    "TRUEPOS",
];

/// Guesses the format from a file's (decompressed) bytes first and its name
/// second: the content is what the readers depend on, and `.log` alone is
/// both a CARMEN log and an OctoMap scan log.
pub fn detect_format(path: &Path, bytes: &[u8]) -> Result<InputFormat> {
    if path.is_dir() {
        return Ok(InputFormat::Depth);
    }
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() == Some("toml") {
        return Ok(InputFormat::Scene);
    }
    if bytes.is_empty() {
        return Err(Error::input(path, 0, "", "file is empty"));
    }
    if bytes.starts_with(b"\x89PNG") {
        return Ok(InputFormat::Depth);
    }
    if bytes.starts_with(b"ply") {
        return Ok(InputFormat::Ply);
    }
    if crate::io::bt::is_bt(bytes) || crate::io::ot::is_ot(bytes) || crate::io::occ::is_occ(bytes) {
        return Err(Error::input(
            path,
            0,
            "format",
            "this is a map, not scans: read it with `occmap info`, `render` or `export`",
        ));
    }
    if crate::io::graph::looks_like_graph(bytes) || ext.as_deref() == Some("graph") {
        return Ok(InputFormat::Graph);
    }
    // Text formats: look at the first data line.
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(64 * 1024)]);
    let first = head
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && (!l.starts_with('#') || l.starts_with("# .PCD")));
    let word = first.and_then(|l| l.split_whitespace().next());
    match word {
        // "# .PCD v0.7" is the only comment line kept above.
        Some("#" | "VERSION" | "FIELDS") => return Ok(InputFormat::Pcd),
        Some("NODE") => return Ok(InputFormat::GraphLog),
        Some(w) if CARMEN_TAGS.contains(&w) => return Ok(InputFormat::Carmen),
        _ => {}
    }
    if ext.as_deref() == Some("pcd") {
        return Ok(InputFormat::Pcd);
    }
    match word {
        None => Err(Error::input(path, 0, "", "file is empty")),
        Some(_) => Err(Error::input(
            path,
            0,
            "format",
            format!(
                "unknown scan format (supported: {}); use --format to force one",
                InputFormat::NAMES
            ),
        )),
    }
}

/// Options for reading scan inputs.
#[derive(Clone, Debug, Default)]
pub struct InputOptions {
    pub format: Option<InputFormat>,
    pub carmen: CarmenOptions,
    pub depth: crate::io::depth::DepthOptions,
    /// Skip readings that do not parse (lines, frames, files in a directory)
    /// instead of failing; they are counted in [`Loaded::skipped`].
    pub skip_bad: bool,
    /// The input world's up axis for 3D inputs: clouds are turned so it
    /// becomes +z (map layers are horizontal). SUN3D / 3DMatch: +y.
    pub up: Up,
    /// What a PCD's VIEWPOINT (or a pose file beside a PCD / PLY) means.
    pub cloud_frame: CloudFrame,
    /// Largest point data one cloud file may declare (bytes); None: the
    /// reader's default ([`crate::io::pcd::DEFAULT_MAX_DATA_BYTES`]).
    pub max_cloud_bytes: Option<u64>,
    /// How far from the map origin (metres, per axis) a sensor may be: see
    /// [`pose_reach`]. Readers that know lines report a pose past it as a
    /// bad line (skipped under `skip_bad`). None: checked only by the mapper.
    pub reach: Option<f64>,
}

/// An error about a reading of `path` (from `Runner::rays_of`) as an input
/// error naming the file; others unchanged.
pub fn in_file(path: &Path, e: Error) -> Error {
    match e {
        Error::Invalid { what, reason } => Error::input(path, 0, what, reason),
        e => e,
    }
}

/// How far from the map origin (metres, per axis) a sensor may stand for
/// every ray from it, cut at max range, to fit the map's fixed-point
/// coordinates: the map's extent less the longest ray and one cell.
pub fn pose_reach(config: &MapConfig) -> f64 {
    let tail = if config.model == crate::SensorModel::Gaussian {
        3.0 * config.sigma
    } else {
        0.0
    };
    let extent = crate::fixed::MAX_COORD_CELLS as f64 * config.resolution;
    (extent - config.max_range - tail - config.resolution).max(0.0)
}

/// The frame the points of a PCD or PLY file are in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum CloudFrame {
    /// PCL's meaning: the points are in the sensor frame, and the pose
    /// (`VIEWPOINT`, or a pose file) takes them to the world.
    #[default]
    Sensor,
    /// The points are already in the world frame; the pose gives only the
    /// sensor's origin, where every ray starts.
    World,
}

impl CloudFrame {
    /// The cloud as a sensor-frame cloud the mapper can use.
    pub fn apply(self, c: PointCloud) -> PointCloud {
        match self {
            CloudFrame::Sensor => c,
            CloudFrame::World => PointCloud {
                sensor_origin: c.rotation * c.sensor_origin + c.translation,
                translation: glam::DVec3::ZERO,
                rotation: glam::DQuat::IDENTITY,
                points: c.points,
            },
        }
    }
}

/// An axis of the input's world frame that points up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Up {
    X,
    Y,
    #[default]
    Z,
    #[value(name = "-x")]
    NegX,
    #[value(name = "-y")]
    NegY,
    #[value(name = "-z")]
    NegZ,
}

impl Up {
    /// The rotation that takes this axis to +z (shortest arc).
    pub fn to_z(self) -> glam::DQuat {
        use glam::DVec3;
        let from = match self {
            Up::X => DVec3::X,
            Up::NegX => -DVec3::X,
            Up::Y => DVec3::Y,
            Up::NegY => -DVec3::Y,
            Up::Z => DVec3::Z,
            Up::NegZ => -DVec3::Z,
        };
        if self == Up::NegZ {
            // Opposite vectors: any half turn about a horizontal axis.
            return glam::DQuat::from_rotation_x(std::f64::consts::PI);
        }
        glam::DQuat::from_rotation_arc(from, DVec3::Z)
    }
}

/// What reading one input gave.
#[derive(Debug, Default)]
pub struct Loaded {
    pub measurements: Vec<Measurement>,
    /// Readings skipped under `skip_bad`, with their errors.
    pub skipped: Vec<Error>,
    /// Facts worth telling the user (e.g. the no-return value chosen).
    pub notes: Vec<String>,
    /// Facts for a user who asks (`--verbose`): padding ignored, and such.
    pub details: Vec<String>,
}

impl Loaded {
    fn of(ms: impl IntoIterator<Item = Measurement>) -> Self {
        Loaded {
            measurements: ms.into_iter().collect(),
            ..Default::default()
        }
    }
}

/// Reads (or simulates) the laser scans of one input file.
pub fn load_laser_scans(path: &Path, opts: &InputOptions) -> Result<Vec<LaserScan>> {
    let mut out = Vec::new();
    for m in load_input(path, opts)?.measurements {
        match m {
            Measurement::Laser(l) => out.push(l),
            Measurement::Cloud(_) | Measurement::Lidar(_) | Measurement::Depth(_) => {
                return Err(Error::input(
                    path,
                    0,
                    "format",
                    "holds 3D scans, not planar laser scans",
                ))
            }
            Measurement::Sonar(_) => {
                return Err(Error::input(
                    path,
                    0,
                    "format",
                    "holds sonar ring readings, not laser scans",
                ))
            }
        }
    }
    Ok(out)
}

/// What reading an input reported besides its measurements.
#[derive(Debug, Default)]
pub struct LoadReport {
    /// Readings skipped under `skip_bad`, with their errors.
    pub skipped: Vec<Error>,
    /// Facts worth telling the user (e.g. the no-return value chosen).
    pub notes: Vec<String>,
    /// Facts for a user who asks (`--verbose`).
    pub details: Vec<String>,
}

/// Reads (or simulates) one input, with what was skipped.
pub fn load_input(path: &Path, opts: &InputOptions) -> Result<Loaded> {
    let mut measurements = Vec::new();
    let report = stream_input(path, opts, &mut |m| {
        measurements.push(m);
        Ok(())
    })?;
    Ok(Loaded {
        measurements,
        skipped: report.skipped,
        notes: report.notes,
        details: report.details,
    })
}

/// Reads (or simulates) one input and hands each measurement to `sink` as it
/// comes. Directories of depth frames or clouds are read one file at a time,
/// so a long sequence never has to fit in memory; other inputs are compact
/// and are read whole first. An error from `sink` ends the read.
pub fn stream_input(
    path: &Path,
    opts: &InputOptions,
    sink: &mut dyn FnMut(Measurement) -> Result<()>,
) -> Result<LoadReport> {
    use crate::io::depth;
    // A directory without camera intrinsics: every cloud file in it, in name order.
    if path.is_dir() && !path.join(depth::INTRINSICS_FILE).is_file() && opts.format.is_none() {
        return stream_cloud_dir(path, opts, sink);
    }
    let format = match opts.format {
        Some(f) => f,
        None if path.is_dir() => InputFormat::Depth,
        None => detect_format(path, &crate::io::read_prefix(path, 64 * 1024)?)?,
    };
    if format == InputFormat::Scene {
        // A 3D scene is simulated and mapped one scan at a time.
        let text = crate::io::read_text(path)?;
        if sim::is_3d_scene(&text) {
            Scene3d::parse(&text, path)?.for_each_scan(sink)?;
            return Ok(LoadReport::default());
        }
    }
    if format == InputFormat::Depth {
        let skipped = depth::for_each_frame(path, &opts.depth, opts.skip_bad, |c| {
            sink(Measurement::Cloud(upright(c, opts.up)))
        })?;
        return Ok(LoadReport {
            skipped,
            ..Default::default()
        });
    }
    let loaded = read_whole(path, format, opts)?;
    for m in loaded.measurements {
        sink(m)?;
    }
    Ok(LoadReport {
        skipped: loaded.skipped,
        notes: loaded.notes,
        details: loaded.details,
    })
}

/// A cloud turned so that the input's up axis becomes the map's +z.
fn upright(mut c: PointCloud, up: Up) -> PointCloud {
    if up != Up::Z {
        let turn = up.to_z();
        c.translation = turn * c.translation;
        c.rotation = (turn * c.rotation).normalize();
    }
    c
}

/// The map an input belongs in, told from its format without reading it
/// whole: CARMEN logs and scenes without a 3D sensor are planar, everything
/// else is 3D. An input whose format cannot be told counts as planar;
/// reading it reports why.
pub fn input_dims(path: &Path, opts: &InputOptions) -> Dims {
    if path.is_dir() {
        return Dims::Three;
    }
    let format = opts.format.or_else(|| {
        let head = crate::io::read_prefix(path, 64 * 1024).ok()?;
        detect_format(path, &head).ok()
    });
    let scene_3d = || crate::io::read_text(path).is_ok_and(|t| sim::is_3d_scene(&t));
    match format {
        Some(InputFormat::Scene) if scene_3d() => Dims::Three,
        None | Some(InputFormat::Scene | InputFormat::Carmen) => Dims::Two,
        Some(_) => Dims::Three,
    }
}

/// Reads a single-file input (not a depth sequence) whole.
fn read_whole(path: &Path, format: InputFormat, opts: &InputOptions) -> Result<Loaded> {
    use crate::io::{graph, pcd, ply};
    let clouds = |v: Vec<PointCloud>| {
        Loaded::of(
            v.into_iter()
                .map(|c| Measurement::Cloud(upright(c, opts.up))),
        )
    };
    match format {
        InputFormat::Scene => {
            // A scene with a `[sonar]` ring gives the ring's readings.
            let text = crate::io::read_text(path)?;
            let scene = Scene::parse(&text, path)?;
            if let Some(rings) = sim::simulate_sonar(&scene)? {
                return Ok(Loaded::of(rings.into_iter().map(Measurement::Sonar)));
            }
            Ok(Loaded::of(
                sim::simulate(&scene)?.into_iter().map(Measurement::Laser),
            ))
        }
        InputFormat::Carmen => {
            let copts = CarmenOptions {
                skip_bad: opts.skip_bad || opts.carmen.skip_bad,
                reach: opts.carmen.reach.or(opts.reach),
                ..opts.carmen.clone()
            };
            let log = carmen::parse_carmen_file(path, &copts)?;
            let mut l = Loaded::of(log.scans.into_iter().map(Measurement::Laser));
            l.skipped = log.skipped;
            if let (Some(v), None) = (log.flaser_no_return, opts.carmen.no_return) {
                l.notes.push(format!(
                    "{}: FLASER no-return reading {} m",
                    path.display(),
                    crate::error::num(v)
                ));
            }
            Ok(l)
        }
        InputFormat::Graph => Ok(clouds(graph::read_graph(
            path,
            &crate::io::read_bytes(path)?,
        )?)),
        InputFormat::GraphLog => {
            let (v, skipped) =
                graph::read_graph_log(path, &crate::io::read_text(path)?, opts.skip_bad)?;
            let mut l = clouds(v);
            l.skipped = skipped;
            Ok(l)
        }
        InputFormat::Pcd => {
            let limit = opts.max_cloud_bytes.unwrap_or(pcd::DEFAULT_MAX_DATA_BYTES);
            let d = pcd::load_pcd(path, limit)?;
            let mut l = clouds(vec![opts.cloud_frame.apply(d.cloud)]);
            l.details = d.notes;
            Ok(l)
        }
        InputFormat::Ply => Ok(clouds(vec![opts.cloud_frame.apply(ply::load_ply(path)?)])),
        InputFormat::Depth => {
            let (v, skipped) = crate::io::depth::load_depth(path, &opts.depth, opts.skip_bad)?;
            let mut l = clouds(v);
            l.skipped = skipped;
            Ok(l)
        }
    }
}

/// One measurement at one pose, as the readers produce them.
#[derive(Clone, Debug, PartialEq)]
pub enum Measurement {
    Laser(LaserScan),
    Cloud(PointCloud),
    /// One measurement of a sonar ring: a reading per sonar.
    Sonar(Vec<SonarReading>),
    /// One turn of a spinning lidar.
    Lidar(LidarScan),
    /// One depth camera image.
    Depth(DepthImage),
}

impl Measurement {
    /// The rays of the measurement for a map with `config` (the sonar cone
    /// depends on the model and the resolution). With
    /// `config.ignore_no_return`, readings that saw nothing are dropped (and
    /// counted) instead of clearing free space.
    pub fn to_scan(&self, config: &MapConfig) -> Result<Scan> {
        let mut scan = match self {
            Measurement::Laser(l) => l.to_scan()?,
            Measurement::Cloud(c) => c.to_scan()?,
            Measurement::Lidar(l) => l.to_scan()?,
            Measurement::Depth(d) => d.to_scan()?,
            Measurement::Sonar(readings) => {
                let mut scan = Scan::default();
                for r in readings {
                    let s = r.to_scan(config.model, config.resolution)?;
                    scan.rays.extend(s.rays);
                    scan.dropped += s.dropped;
                }
                scan
            }
        };
        if config.ignore_no_return {
            let before = scan.rays.len();
            scan.rays.retain(|r| r.kind == RayKind::Hit);
            scan.dropped += (before - scan.rays.len()) as u64;
        }
        Ok(scan)
    }

    /// The end points of a 3D measurement as a cloud in its sensor frame,
    /// for formats that hold end points only; None for planar ones.
    pub fn to_cloud(&self) -> Option<PointCloud> {
        match self {
            Measurement::Cloud(c) => Some(c.clone()),
            Measurement::Lidar(l) => Some(l.to_cloud()),
            Measurement::Depth(d) => Some(d.to_cloud()),
            Measurement::Laser(_) | Measurement::Sonar(_) => None,
        }
    }

    /// Readings in the measurement (hits, no-returns and dropped ones alike).
    pub fn readings(&self) -> usize {
        match self {
            Measurement::Laser(l) => l.ranges.len(),
            Measurement::Cloud(c) => c.points.len(),
            Measurement::Sonar(s) => s.len(),
            Measurement::Lidar(l) => l.ranges.len(),
            Measurement::Depth(d) => d.depth.len(),
        }
    }

    /// The map a measurement belongs in: lasers and sonars are planar,
    /// clouds, lidar scans and depth images 3D.
    pub fn dims(&self) -> Dims {
        match self {
            Measurement::Laser(_) | Measurement::Sonar(_) => Dims::Two,
            Measurement::Cloud(_) | Measurement::Lidar(_) | Measurement::Depth(_) => Dims::Three,
        }
    }
}

impl From<LaserScan> for Measurement {
    fn from(l: LaserScan) -> Self {
        Measurement::Laser(l)
    }
}

/// How many measurements a directory will give, told from its file names
/// without reading them: a depth frame or a cloud file is one each. None
/// for anything else.
pub fn count_measurements(path: &Path, opts: &InputOptions) -> Option<u64> {
    if !path.is_dir() {
        return None;
    }
    let depth = opts.format == Some(InputFormat::Depth)
        || path.join(crate::io::depth::INTRINSICS_FILE).is_file();
    let n = std::fs::read_dir(path)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| {
            let name = e.file_name().to_string_lossy().to_ascii_lowercase();
            if depth {
                name.ends_with(".depth.png")
            } else {
                name.ends_with(".pcd") || name.ends_with(".ply")
            }
        })
        .count();
    Some(n as u64)
}

/// The `.pcd` and `.ply` files of a directory, sorted by name; under
/// `skip_bad` a file that fails is skipped.
fn stream_cloud_dir(
    dir: &Path,
    opts: &InputOptions,
    sink: &mut dyn FnMut(Measurement) -> Result<()>,
) -> Result<LoadReport> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("pcd") || e.eq_ignore_ascii_case("ply"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::input(
            dir,
            0,
            "",
            format!(
                "directory holds neither {} (depth frames) nor .pcd/.ply clouds",
                crate::io::depth::INTRINSICS_FILE
            ),
        ));
    }
    let mut report = LoadReport::default();
    for f in files {
        // Each file is read whole before its clouds go to the sink, so a
        // file skipped under skip_bad never half-reached the map, and an
        // error of the sink is never taken for a bad file.
        match load_input(&f, opts) {
            Ok(l) => {
                report.skipped.extend(l.skipped);
                report.notes.extend(l.notes);
                report.details.extend(l.details);
                for m in l.measurements {
                    sink(m)?;
                }
            }
            Err(e) if opts.skip_bad => report.skipped.push(e),
            Err(e) => return Err(e),
        }
    }
    Ok(report)
}

/// Reads (or simulates) the measurements of one input file (failing on the
/// first bad reading unless `opts.skip_bad`).
pub fn load_measurements(path: &Path, opts: &InputOptions) -> Result<Vec<Measurement>> {
    Ok(load_input(path, opts)?.measurements)
}

/// The dimensionality of a map for these measurements: 3D if any is 3D.
pub fn dims_of(ms: &[Measurement]) -> Dims {
    if ms.iter().any(|m| m.dims() == Dims::Three) {
        Dims::Three
    } else {
        Dims::Two
    }
}
