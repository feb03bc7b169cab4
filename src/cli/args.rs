//! Flags and subcommands (clap).

use clap::{Args, Parser, Subcommand, ValueEnum};
use occmap::io::carmen::PoseSource;
use occmap::job::{CloudFrame, InputFormat, Up};
use occmap::{Backend, Policy, SensorModel};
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
    /// extension: .bt / .ot (OctoMap), .pgm (ROS map_server, with .yaml beside
    /// it), .npy (NumPy, with .npy.json beside it), .ply / .pcd (occupied
    /// voxel centres), .occ.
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
    /// Force the input format instead of detecting it from the content.
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// CARMEN: readings at or above this range (m) saw nothing and only
    /// clear free space [default: FLASER: the log's saturation reading,
    /// else 81.83; ROBOTLASER1: the line's max range].
    #[arg(long, value_name = "METRES")]
    pub no_return: Option<f64>,
    /// CARMEN: which pose places the laser.
    #[arg(long, value_enum, default_value_t = PoseArg::Laser)]
    pub pose: PoseArg,
    /// Skip readings (lines, frames, files) that do not parse, and report how many.
    #[arg(long)]
    pub skip_bad: bool,
    /// Depth images: metres per raw unit (3DMatch: 0.001, millimetres).
    #[arg(long, default_value_t = 0.001, value_name = "METRES")]
    pub depth_scale: f64,
    /// Depth images: drop depths beyond this (m) [default: keep all].
    #[arg(long, value_name = "METRES")]
    pub depth_trunc: Option<f64>,
    /// Depth images: use every N-th pixel in each direction (1 = all).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub depth_stride: u32,
    /// 3D inputs: the axis of their world frame that points up; it
    /// becomes the map's +z (SUN3D / 3DMatch depth frames: y).
    #[arg(long, value_enum, default_value_t = UpArg::Z, allow_hyphen_values = true)]
    pub up: UpArg,
    /// PCD / PLY clouds: the frame their points are in.
    #[arg(long, value_enum, default_value_t = CloudFrameArg::Sensor)]
    pub cloud_frame: CloudFrameArg,
    /// PCD clouds: refuse a file whose header declares more point data than
    /// this (bytes), before anything is allocated.
    #[arg(long, default_value_t = occmap::io::pcd::DEFAULT_MAX_DATA_BYTES, value_name = "BYTES")]
    pub max_cloud_bytes: u64,
    /// Also print what reading found but did not need (padding after PCD data, ...).
    #[arg(long, short)]
    pub verbose: bool,
}

/// A clap value enum mirroring a library enum, and the conversion to it:
/// `--help` lists each value with its doc comment.
macro_rules! value_enum {
    ($(#[$m:meta])* $name:ident => $lib:ty { $($(#[$vm:meta])* $v:ident => $lv:expr),* $(,)? }) => {
        $(#[$m])*
        #[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
        pub enum $name { $($(#[$vm])* $v),* }
        impl From<$name> for $lib {
            fn from(a: $name) -> Self {
                match a { $($name::$v => $lv),* }
            }
        }
    };
}

value_enum!(BackendArg => Backend {
    /// The CPU engine (the same map as the shaders, bit for bit), on every core.
    Cpu => Backend::Cpu,
    /// The WGSL stages on any adapter, software (lavapipe) included.
    Gpu => Backend::Gpu,
    /// A hardware GPU if there is one, otherwise the CPU.
    Auto => Backend::Auto,
});

value_enum!(PolicyArg => Policy {
    /// OctoMap's: a cell changes at most once per scan, a hit wins over a free pass.
    PerScan => Policy::PerScan,
    /// Every ray adds its increment; the batch's sum is clamped once.
    PerRay => Policy::PerRay,
});

value_enum!(ModelArg => SensorModel {
    /// OctoMap's: logit(p-hit) at the end point, logit(p-miss) on the way.
    Constant => SensorModel::Constant,
    /// The hit spread by a Gaussian of --sigma around the range (needs --policy per-ray).
    Gaussian => SensorModel::Gaussian,
    /// Sonar cones: a fan of rays over the opening angle.
    Sonar => SensorModel::Sonar,
});

value_enum!(UpArg => Up {
    X => Up::X,
    Y => Up::Y,
    Z => Up::Z,
    #[value(name = "-x")]
    NegX => Up::NegX,
    #[value(name = "-y")]
    NegY => Up::NegY,
    #[value(name = "-z")]
    NegZ => Up::NegZ,
});

value_enum!(FormatArg => InputFormat {
    /// A scene file (.toml), simulated on the fly.
    Scene => InputFormat::Scene,
    /// A CARMEN log (FLASER / ROBOTLASER1), plain or bzip2.
    Carmen => InputFormat::Carmen,
    /// An OctoMap binary scan graph (.graph).
    Graph => InputFormat::Graph,
    /// OctoMap's text scan log (NODE lines, then points).
    GraphLog => InputFormat::GraphLog,
    /// A PCD point cloud (ascii, binary, binary_compressed).
    Pcd => InputFormat::Pcd,
    /// A PLY point cloud (ascii, binary little / big endian).
    Ply => InputFormat::Ply,
    /// 16-bit depth PNGs with pose files and camera intrinsics.
    Depth => InputFormat::Depth,
});

value_enum!(PoseArg => PoseSource {
    /// The first pose triple (corrected in a .gfs.log).
    Laser => PoseSource::Laser,
    /// The odometry triple.
    Odom => PoseSource::Odometry,
});

value_enum!(CloudFrameArg => CloudFrame {
    /// The points are in the sensor frame; VIEWPOINT (or NAME.pose.txt)
    /// moves them to the world (PCL's meaning).
    Sensor => CloudFrame::Sensor,
    /// The points are already in the world frame; the pose only places the
    /// sensor origin the rays start from.
    World => CloudFrame::World,
});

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
    /// Cell edge length (m), in [0.0001, 100].
    #[arg(
        long,
        default_value_t = 0.05,
        allow_negative_numbers = true,
        value_name = "METRES"
    )]
    pub resolution: f64,
    /// Where the mapping runs.
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
    /// How a batch of rays updates a cell.
    #[arg(long, value_enum, default_value_t = PolicyArg::PerScan)]
    pub policy: PolicyArg,
    /// Rays are cut here and only clear free space (m); above --min-range,
    /// at most 8,000 cells.
    #[arg(
        long,
        default_value_t = 30.0,
        allow_negative_numbers = true,
        value_name = "METRES"
    )]
    pub max_range: f64,
    /// Rays shorter than this are dropped (m), >= 0.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_negative_numbers = true,
        value_name = "METRES"
    )]
    pub min_range: f64,
    /// Probability that the cell at a measured end point is occupied, in
    /// (0.5, 0.99966] (OctoMap's 0.7).
    #[arg(
        long,
        default_value_t = 0.7,
        allow_negative_numbers = true,
        value_name = "P"
    )]
    pub p_hit: f64,
    /// Probability that a cell a ray passed through is occupied, in
    /// [0.00034, 0.5) (OctoMap's 0.4).
    #[arg(
        long,
        default_value_t = 0.4,
        allow_negative_numbers = true,
        value_name = "P"
    )]
    pub p_miss: f64,
    /// Lower clamp of a cell's probability, in (0, 0.5] (OctoMap's 0.1192):
    /// a cell never gets surer it is free, so it can change its mind.
    #[arg(
        long,
        default_value_t = 0.1192,
        allow_negative_numbers = true,
        value_name = "P"
    )]
    pub clamp_min: f64,
    /// Upper clamp of a cell's probability, in [0.5, 1) (OctoMap's 0.971).
    #[arg(
        long,
        default_value_t = 0.971,
        allow_negative_numbers = true,
        value_name = "P"
    )]
    pub clamp_max: f64,
    /// Scans per batch, 1 to 32 (per-ray clamps once per batch).
    #[arg(long, default_value_t = 32, value_name = "N")]
    pub batch_scans: u32,
    /// Inverse sensor model.
    #[arg(long, value_enum, default_value_t = ModelArg::Constant)]
    pub model: ModelArg,
    /// Range noise of the sensor (m), > 0, at most 80 cells (gaussian model).
    #[arg(
        long,
        default_value_t = 0.05,
        allow_negative_numbers = true,
        value_name = "METRES"
    )]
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
