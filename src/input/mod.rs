//! Scan inputs: which format a file is, and reading (or simulating) its
//! measurements. One entry point, [`stream_input`], hands each measurement
//! over as it is read (a long depth sequence never has to fit in memory);
//! [`load_input`] collects them.

mod detect;
mod frame;
mod read;

pub use detect::{detect_format, input_dims, map_dims, InputFormat};
pub use frame::{CloudFrame, Up};
pub use read::count_measurements;

use crate::config::MapConfig;
use crate::error::{Error, Result};
use crate::geometry::Reach;
use crate::io::carmen::PoseSource;
use crate::io::LoadReport;
use crate::measurement::Measurement;
use std::path::Path;

/// Options for reading scan inputs.
#[derive(Clone, Debug, Default)]
pub struct InputOptions {
    /// The format of every input; None: each input's is detected.
    pub format: Option<InputFormat>,
    /// CARMEN: readings at or above this range saw nothing and only clear
    /// free space (None: FLASER's saturation reading, ROBOTLASER1's max range).
    pub no_return: Option<f64>,
    /// CARMEN: let no-returns clear free space up to max range (else they
    /// are read as no reading, NaN, and dropped).
    pub clear_no_return: bool,
    /// CARMEN: which of a line's poses places the laser.
    pub pose: PoseSource,
    /// Depth images: scale, truncation and stride.
    pub depth: crate::io::depth::DepthOptions,
    /// Depth images: the camera intrinsics file; None: found beside the
    /// frames or in the folder above (3DMatch's scene folder).
    pub intrinsics: Option<std::path::PathBuf>,
    /// Skip readings that do not parse (lines, frames, files in a directory)
    /// instead of failing; they are listed in [`LoadReport::skipped`].
    pub skip_bad: bool,
    /// The input world's up axis for 3D inputs: clouds are turned so it
    /// becomes +z (map layers are horizontal). SUN3D / 3DMatch: +y.
    pub up: Up,
    /// What a PCD's VIEWPOINT (or a pose file beside a PCD / PLY) means.
    pub cloud_frame: CloudFrame,
    /// Largest point data one cloud file may declare (bytes); None: the
    /// reader's default ([`crate::io::pcd::DEFAULT_MAX_DATA_BYTES`]).
    pub max_cloud_bytes: Option<u64>,
    /// How far from the map origin (metres, per axis) a sensor may be for
    /// its rays to fit: see [`pose_reach`]. Readers that know lines report a
    /// pose past it as a bad line (skipped under `skip_bad`). None: checked
    /// only by the mapper.
    pub reach: Option<Reach>,
    /// ROS 2 bags: topics, fixed frame, pose topic, strictness.
    pub bag: crate::io::bag::BagOptions,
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
/// its rays, cut at max range, to fit the map's fixed-point coordinates:
/// the map's extent less the scan's longest ray, the tail and one cell.
pub fn pose_reach(config: &MapConfig) -> Reach {
    let tail = if config.model == crate::SensorModel::Gaussian {
        3.0 * config.sigma
    } else {
        0.0
    };
    let extent = crate::engine::fixed::MAX_COORD_CELLS as f64 * config.resolution;
    Reach {
        room: extent - tail - config.resolution,
        max_range: config.max_range,
    }
}

/// One input read whole: its measurements and the report.
#[derive(Debug, Default)]
pub struct Loaded {
    /// Every measurement, in the input's order.
    pub measurements: Vec<Measurement>,
    /// What reading reported besides.
    pub report: LoadReport,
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
    read::read_source(path, detect::source_of(path, opts)?, opts, sink)
}

/// Reads (or simulates) one input whole (failing on the first bad reading
/// unless `opts.skip_bad`).
pub fn load_input(path: &Path, opts: &InputOptions) -> Result<Loaded> {
    let mut measurements = Vec::new();
    let report = stream_input(path, opts, &mut |m| {
        measurements.push(m);
        Ok(())
    })?;
    Ok(Loaded {
        measurements,
        report,
    })
}
