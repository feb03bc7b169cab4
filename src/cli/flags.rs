//! Flag groups several subcommands share (how to read inputs, the map's
//! configuration), and the library options they stand for.

use super::choice::{choice, name};
use clap::Args;
use occmap::input::{CloudFrame, InputFormat, InputOptions, Up};
use occmap::io::carmen::PoseSource;
use occmap::io::depth::DepthOptions;
use occmap::{Backend, Dims, MapConfig, Policy, Result, SensorModel};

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

/// The map configuration from flags, validated.
pub fn map_config(f: &MapFlags, dims: Dims) -> Result<MapConfig> {
    let c = MapConfig {
        resolution: f.resolution,
        dims,
        p_hit: f.p_hit,
        p_miss: f.p_miss,
        clamp_min: f.clamp_min,
        clamp_max: f.clamp_max,
        min_range: f.min_range,
        max_range: f.max_range,
        policy: f.policy,
        batch_scans: f.batch_scans,
        model: f.model,
        sigma: f.sigma,
        counts: f.counts,
        ignore_no_return: f.ignore_no_return,
        ..MapConfig::default()
    };
    c.validate().map_err(as_flag)?;
    Ok(c)
}

/// A configuration error naming the flag the user wrote (`--max-range`),
/// not the library's field (`max_range`).
fn as_flag(e: occmap::Error) -> occmap::Error {
    match e {
        occmap::Error::Config { field, reason } => occmap::Error::Config {
            field: match field {
                "resolution" => "--resolution",
                "p_hit" => "--p-hit",
                "p_miss" => "--p-miss",
                "clamp_min" => "--clamp-min",
                "clamp_max" => "--clamp-max",
                "min_range" => "--min-range",
                "max_range" => "--max-range",
                "sigma" => "--sigma",
                "model" => "--model",
                "batch_scans" => "--batch-scans",
                other => other,
            },
            reason,
        },
        e => e,
    }
}

/// Reading options from the input flags.
pub fn input_options(f: &InputFlags) -> InputOptions {
    InputOptions {
        format: f.format,
        no_return: f.no_return,
        clear_no_return: f.clear_no_return,
        pose: f.pose,
        depth: DepthOptions {
            scale: f.depth_scale,
            trunc: f.depth_trunc,
            stride: f.depth_stride,
        },
        intrinsics: f.intrinsics.clone(),
        skip_bad: f.skip_bad,
        up: f.up,
        cloud_frame: f.cloud_frame,
        max_cloud_bytes: Some(f.max_cloud_bytes),
        reach: None,
        bag: f.bag.options(),
    }
}
