//! Flags and subcommands (clap).

use clap::{Args, Parser, Subcommand, ValueEnum};
use occmap::io::carmen::PoseSource;
use occmap::job::{InputFormat, Up};
use occmap::{Backend, Policy, SensorModel};
use std::path::PathBuf;

/// Occupancy grid mapping with known poses, on the GPU (WGSL via wgpu) or the
/// CPU, with bit-exact parity between the two.
///
/// With no subcommand: maps the embedded default scene (a 48 m x 40 m office
/// floor) on the `auto` backend and writes occmap-out/map.png and
/// occmap-out/map-probability.png.
#[derive(Parser, Debug)]
#[command(name = "occmap", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Output folder of the default job.
    #[arg(long, default_value = "occmap-out")]
    pub out_dir: PathBuf,
    #[command(flatten)]
    pub map: MapFlags,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Simulate a scene file and write its scans as a CARMEN log (ROBOTLASER1 lines).
    Simulate(super::simulate::SimulateArgs),
    /// Build a map from scan sets: CARMEN logs (.log, .clf, .gfs.log, also
    /// .bz2), OctoMap scan graphs (.graph) and scan logs, PCD/PLY clouds,
    /// depth image directories, or scene files (simulated on the fly).
    /// Planar lasers make a 2D map, anything 3D a 3D map.
    Map(super::map::MapArgs),
    /// Render a map (any format occmap reads) to PNG, with its resolution,
    /// a scale bar and a colour key under it.
    ///
    /// One pixel per cell. The band under the map gives the resolution and
    /// axes, what is shown, a scale bar in metres and a colour key
    /// (`--no-annotations` leaves the cells alone). A 2D map needs no view
    /// flag. A 3D map shows one of `--slice AXIS=M`, `--slices
    /// AXIS=START:STOP:STEP`, `--project AXIS` or `--heightmap`; with none,
    /// the horizontal layer nearest the middle of its known heights, and the
    /// command prints which.
    Render(super::render::RenderArgs),
    /// Facts about a map (resolution, bricks, cells, memory, bounds), or about the GPU.
    Info(super::info::InfoArgs),
    /// Write a map (any format occmap reads) as another format, by the output's
    /// extension: .bt (OctoMap), .pgm (ROS map_server, with .yaml beside it),
    /// .npy (NumPy probabilities, with .npy.json beside it), .occ.
    Export(super::export::ExportArgs),
    /// Compare two maps cell by cell, in both directions.
    Compare(super::compare::CompareArgs),
    /// Measure mapping throughput on each backend (and OctoMap, when installed).
    Bench(BenchArgs),
    /// The 1-D teaching case: Bayes updates of cells along a line from noisy
    /// readings of one obstacle; writes a picture per step, final.png and one-d.csv.
    OneD(OneDArgs),
    /// What a map holds at a world point, or the first occupied cell along a ray.
    Query(super::query::QueryArgs),
}

/// Flags of `occmap one-d` (see occmap::one_d for the model). Numbers may be
/// negative on the command line so that `--sigma -1` reaches the library's
/// check and its message, instead of being taken for a flag.
#[derive(Args, Debug)]
pub struct OneDArgs {
    /// Distance x of the obstacle from the sensor (m), in [0, length].
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub obstacle: f64,
    /// Standard deviation σ of a reading (m), > 0.
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true)]
    pub sigma: f64,
    /// Cell size c (m), in (0, length].
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub cell: f64,
    /// Covered length d (m), > 0.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pub length: f64,
    /// Number of readings (one picture each), 1 to 100.
    #[arg(long, short = 'n', default_value_t = 8)]
    pub samples: u32,
    /// Seeds the readings.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// P(m^O) of every cell before the first reading, in (0, 1).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub prior: f64,
    /// Output folder.
    #[arg(long, default_value = occmap::one_d::DEFAULT_OUT_DIR)]
    pub out_dir: PathBuf,
}

/// How to read scan inputs (`map`, `bench`).
#[derive(Args, Debug, Clone)]
pub struct InputFlags {
    /// Force the input format instead of detecting it (scene, carmen,
    /// graph, graph-log, pcd, ply, depth).
    #[arg(long)]
    pub format: Option<InputFormat>,
    /// CARMEN no-return reading in metres (default: the log's saturation
    /// reading for FLASER, else 81.83; the line's max_range for ROBOTLASER1).
    #[arg(long)]
    pub no_return: Option<f64>,
    /// Which CARMEN pose places the laser: laser (the first triple; corrected
    /// in .gfs.log) or odom (the odometry triple).
    #[arg(long, default_value = "laser")]
    pub pose: PoseSource,
    /// Skip readings (lines, frames) that do not parse, and report how many.
    #[arg(long)]
    pub skip_bad: bool,
    /// Depth images: metres per raw unit (3DMatch: millimetres).
    #[arg(long, default_value_t = 0.001)]
    pub depth_scale: f64,
    /// Depth images: drop depths beyond this (metres).
    #[arg(long)]
    pub depth_trunc: Option<f64>,
    /// Depth images: use every N-th pixel in each direction.
    #[arg(long, default_value_t = 1)]
    pub depth_stride: u32,
    /// 3D inputs: the axis of their world frame that points up; it
    /// becomes the map's +z (SUN3D / 3DMatch depth frames: y).
    #[arg(long, default_value = "z", allow_hyphen_values = true)]
    pub up: Up,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scan set or scene; default: the embedded floor scene.
    pub input: Option<PathBuf>,
    #[command(flatten)]
    pub map: MapFlags,
    #[command(flatten)]
    pub read: InputFlags,
    /// Backends to measure, comma separated: cpu1 (one thread), cpu, gpu.
    #[arg(long, value_delimiter = ',', default_value = "cpu1,cpu,gpu")]
    pub backends: Vec<String>,
    /// Runs per backend; the best is reported.
    #[arg(long, default_value_t = 3)]
    pub repeats: u32,
    /// Also measure OctoMap on the same rays (needs liboctomap-dev and g++).
    #[arg(long)]
    pub octomap: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum StyleArg {
    /// ROS map_server colours: occupied black, free white, unknown grey.
    MapServer,
    /// Occupancy probability as a colour map; unknown dark grey.
    Probability,
}

/// Map configuration flags (OctoMap's defaults).
#[derive(Args, Debug, Clone)]
pub struct MapFlags {
    /// Cell size in metres.
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    pub resolution: f64,
    #[arg(long, default_value = "auto")]
    pub backend: Backend,
    #[arg(long, default_value = "per-scan")]
    pub policy: Policy,
    /// Rays are cut here and only clear free space (metres).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub max_range: f64,
    /// Rays shorter than this are dropped (metres).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub min_range: f64,
    #[arg(long, default_value_t = 0.7, allow_negative_numbers = true)]
    pub p_hit: f64,
    #[arg(long, default_value_t = 0.4, allow_negative_numbers = true)]
    pub p_miss: f64,
    #[arg(long, default_value_t = 0.1192, allow_negative_numbers = true)]
    pub clamp_min: f64,
    #[arg(long, default_value_t = 0.971, allow_negative_numbers = true)]
    pub clamp_max: f64,
    /// Scans per batch (per-ray clamps once per batch).
    #[arg(long, default_value_t = 32)]
    pub batch_scans: u32,
    /// Inverse sensor model: constant (OctoMap's), gaussian (needs --policy per-ray), sonar.
    #[arg(long, default_value = "constant")]
    pub model: SensorModel,
    /// Range noise sigma of the sensor in metres (gaussian model).
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    pub sigma: f64,
    /// Keep hit/miss counts per cell (for `render --estimate ml|map|mean`).
    #[arg(long)]
    pub counts: bool,
    /// Drop readings that saw nothing (no-returns) instead of clearing free space with them.
    #[arg(long)]
    pub ignore_no_return: bool,
}

pub fn parse_slice(s: &str) -> Result<f64, String> {
    let v = s
        .strip_prefix("z=")
        .ok_or_else(|| format!("`{s}`: expected z=HEIGHT, e.g. z=1.2"))?;
    let z: f64 = v
        .parse()
        .map_err(|_| format!("`{v}` is not a number (expected z=HEIGHT in metres)"))?;
    if z.is_finite() {
        Ok(z)
    } else {
        Err(format!("`{v}` is not a finite height"))
    }
}
