//! Flags and subcommands (clap).

use super::flags::MapFlags;
use clap::{Parser, Subcommand};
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
    Bench(super::bench::BenchArgs),
    /// The 1-D teaching case: Bayes updates of cells along a line from noisy
    /// readings of one obstacle; writes a picture per step, final.png and one-d.csv.
    OneD(super::one_d::OneDArgs),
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
