//! Flags and subcommands (clap).

use super::choice::{choice, name};
use clap::{Args, Parser, Subcommand};
use occmap::input::{CloudFrame, InputFormat, Up};
use occmap::io::carmen::PoseSource;
use occmap::io::depth::DepthOptions;
use occmap::{Backend, MapConfig, Policy, SensorModel};
use std::path::PathBuf;

/// Occupancy grid mapping with known poses, on the GPU (WGSL via wgpu) or the
/// CPU, with bit-exact parity between the two.
///
/// With no subcommand: maps the embedded default scene (a 50 m x 40 m office
/// floor) on the `auto` backend and writes occmap-out/map.png and
/// occmap-out/map-probability.png.
#[derive(Parser, Debug)]
#[command(name = "occmap", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Output folder of the default job (no subcommand).
    #[arg(long, default_value = "occmap-out", value_name = "DIR")]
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
    /// depth image directories, ROS 2 bags (.mcap, .db3, rosbag2
    /// directories; --topic), or scene files (simulated on the fly).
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
    /// extension: .bt / .ot (OctoMap), .pgm (ROS map_server, with .yaml beside
    /// it), .npy (NumPy, with .npy.json beside it), .ply / .pcd (occupied
    /// voxel centres), .occ, .html (`occmap view`'s page with the map inside),
    /// .mcap (ROS 2: OccupancyGrid, and a 3D map's Octomap).
    Export(super::export::ExportArgs),
    /// Compare two maps of the same resolution (any formats) cell by cell,
    /// in both directions: by class (occupied / free / unknown), or bit for
    /// bit with --exact.
    Compare(super::compare::CompareArgs),
    /// Measure mapping throughput on each backend (and OctoMap, when installed).
    Bench(BenchArgs),
    /// The 1-D teaching case: Bayes updates of cells along a line from noisy
    /// readings of one obstacle; writes a picture per step, final.png and one-d.csv.
    OneD(OneDArgs),
    /// What a map holds at a world point, or the first occupied cell along a ray.
    Query(super::query::QueryArgs),
    /// Serve a map to the browser: 3D maps as boxes to orbit, clip and click
    /// (with `query`'s readout), 2D maps as a zoomable picture.
    View(super::view::ViewArgs),
    /// What a ROS 2 bag holds (topics, counts, time range, tf tree), and
    /// where its sensor messages are placed.
    Bag(super::bag::BagArgs),
    /// Join a tile store (`occmap map --tiles DIR`) into one map file, in
    /// any format `occmap export` writes.
    Merge(super::tiles::MergeArgs),
}

/// Flags of `occmap one-d` (see occmap::teaching::one_d for the model). Numbers may be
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
    #[arg(long, default_value = occmap::teaching::one_d::DEFAULT_OUT_DIR)]
    pub out_dir: PathBuf,
}

/// How to read scan inputs (`map`, `bench`).
#[derive(Args, Debug, Clone)]
pub struct InputFlags {
    /// Force the input format instead of detecting it from the content.
    #[arg(long, value_parser = choice::<InputFormat>())]
    pub format: Option<InputFormat>,
    /// CARMEN: readings at or above this range (m) saw nothing (no-returns)
    /// [default: FLASER: the lowest of the log's saturation codes, else
    /// 81.83; ROBOTLASER1: the line's max range].
    #[arg(long, value_name = "METRES")]
    pub no_return: Option<f64>,
    /// CARMEN: let no-returns clear free space up to --max-range [default:
    /// they are dropped: on real logs they clear through walls].
    #[arg(long)]
    pub clear_no_return: bool,
    /// CARMEN: which pose places the laser.
    #[arg(long, value_parser = choice::<PoseSource>(), default_value = name(PoseSource::default()))]
    pub pose: PoseSource,
    /// Skip readings (lines, frames, files) that do not parse, and report how many.
    #[arg(long)]
    pub skip_bad: bool,
    /// Depth images: metres per raw unit (3DMatch: 0.001, millimetres).
    #[arg(long, default_value_t = DepthOptions::default().scale, value_name = "METRES")]
    pub depth_scale: f64,
    /// Depth images: drop depths beyond this (m) [default: keep all].
    #[arg(long, value_name = "METRES")]
    pub depth_trunc: Option<f64>,
    /// Depth images: the camera intrinsics (a 3x3 matrix) [default:
    /// camera-intrinsics.txt beside the frames or in the folder above].
    #[arg(long, value_name = "FILE")]
    pub intrinsics: Option<std::path::PathBuf>,
    /// Depth images: use every N-th pixel in each direction (1 = all).
    #[arg(long, default_value_t = DepthOptions::default().stride, value_name = "N")]
    pub depth_stride: u32,
    /// 3D inputs: the axis of their world frame that points up; it
    /// becomes the map's +z (SUN3D / 3DMatch depth frames: y).
    #[arg(long, value_parser = choice::<Up>(), default_value = name(Up::default()),
          allow_hyphen_values = true)]
    pub up: Up,
    /// PCD / PLY clouds: the frame their points are in.
    #[arg(long, value_parser = choice::<CloudFrame>(), default_value = name(CloudFrame::default()))]
    pub cloud_frame: CloudFrame,
    /// PCD clouds: refuse a file whose header declares more point data than
    /// this (bytes), before anything is allocated.
    #[arg(long, default_value_t = occmap::io::pcd::DEFAULT_MAX_DATA_BYTES, value_name = "BYTES")]
    pub max_cloud_bytes: u64,
    /// Also print what reading found but did not need (padding after PCD data, ...).
    #[arg(long, short)]
    pub verbose: bool,
    #[command(flatten)]
    pub bag: super::bag::BagFlags,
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
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub repeats: u32,
    /// Also measure OctoMap on the same rays (needs liboctomap-dev and g++).
    #[arg(long)]
    pub octomap: bool,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Map configuration flags; their defaults are `MapConfig::default()`'s
/// (OctoMap's).
#[derive(Args, Debug, Clone)]
pub struct MapFlags {
    /// Cell edge length (m), in [0.0001, 100].
    #[arg(long, default_value_t = MapConfig::default().resolution,
          allow_negative_numbers = true, value_name = "METRES")]
    pub resolution: f64,
    /// Where the mapping runs.
    #[arg(long, value_parser = choice::<Backend>(), default_value = name(Backend::Auto))]
    pub backend: Backend,
    /// How a batch of rays updates a cell.
    #[arg(long, value_parser = choice::<Policy>(),
          default_value = name(MapConfig::default().policy))]
    pub policy: Policy,
    /// Rays are cut here and only clear free space (m); above --min-range,
    /// at most 8,000 cells.
    #[arg(long, default_value_t = MapConfig::default().max_range,
          allow_negative_numbers = true, value_name = "METRES")]
    pub max_range: f64,
    /// Rays shorter than this are dropped (m), >= 0.
    #[arg(long, default_value_t = MapConfig::default().min_range,
          allow_negative_numbers = true, value_name = "METRES")]
    pub min_range: f64,
    /// Probability that the cell at a measured end point is occupied, in
    /// (0.5, 0.99966] (OctoMap's 0.7).
    #[arg(long, default_value_t = MapConfig::default().p_hit,
          allow_negative_numbers = true, value_name = "P")]
    pub p_hit: f64,
    /// Probability that a cell a ray passed through is occupied, in
    /// [0.00034, 0.5) (OctoMap's 0.4).
    #[arg(long, default_value_t = MapConfig::default().p_miss,
          allow_negative_numbers = true, value_name = "P")]
    pub p_miss: f64,
    /// Lower clamp of a cell's probability, in (0, 0.5] (OctoMap's 0.1192):
    /// a cell never gets surer it is free, so it can change its mind.
    #[arg(long, default_value_t = MapConfig::default().clamp_min,
          allow_negative_numbers = true, value_name = "P")]
    pub clamp_min: f64,
    /// Upper clamp of a cell's probability, in [0.5, 1) (OctoMap's 0.971).
    #[arg(long, default_value_t = MapConfig::default().clamp_max,
          allow_negative_numbers = true, value_name = "P")]
    pub clamp_max: f64,
    /// Scans per batch, 1 to 32 (per-ray clamps once per batch).
    #[arg(long, default_value_t = MapConfig::default().batch_scans, value_name = "N")]
    pub batch_scans: u32,
    /// Inverse sensor model.
    #[arg(long, value_parser = choice::<SensorModel>(),
          default_value = name(MapConfig::default().model))]
    pub model: SensorModel,
    /// Range noise of the sensor (m), > 0, at most 80 cells (gaussian model).
    #[arg(long, default_value_t = MapConfig::default().sigma,
          allow_negative_numbers = true, value_name = "METRES")]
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
