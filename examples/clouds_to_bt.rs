//! Point clouds to an OctoMap `.bt`: every cloud of an OctoMap scan graph
//! (points in the sensor frame, one pose per node) mapped into a 3D map at
//! 10 cm, written as a binary OctoMap tree that `octovis` and OctoMap's
//! `readBinary` load.
//!
//! ```sh
//! cargo run --release --example clouds_to_bt [SCANS.graph] [OUT.bt]
//! ```
//!
//! Default: OctoMap's `spherical_scan.graph` (tests/data/octomap) to
//! `spherical_scan.bt`. Any input `occmap map` reads works (PCD, PLY, a
//! directory of clouds, depth images).

use occmap::input::{load_input, InputOptions};
use occmap::{Backend, MapConfig, Mapper};
use std::path::PathBuf;

fn main() -> occmap::Result<()> {
    let mut args = std::env::args_os().skip(1).map(PathBuf::from);
    let scans = args.next().unwrap_or_else(|| {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/octomap/spherical_scan.graph"
        ))
    });
    let bt = args
        .next()
        .unwrap_or_else(|| PathBuf::from("spherical_scan.bt"));

    let config = MapConfig {
        max_range: 10.0,
        ..MapConfig::new_3d(0.1)
    };
    let mut mapper = Mapper::new(config.clone(), Backend::Cpu)?;
    for cloud in load_input(&scans, &InputOptions::default())?.measurements {
        // Each cloud's rays start at its sensor origin and end at its points.
        mapper.insert_scan(&cloud.to_scan(&config)?)?;
    }
    let (map, stats) = mapper.finish()?;

    occmap::io::bt::write_bt(&map, &bt)?;
    let s = map.summary();
    println!(
        "{} clouds, {} rays -> {} occupied, {} free voxels; wrote {}",
        stats.scans,
        stats.rays,
        s.occupied_cells,
        s.free_cells,
        bt.display()
    );
    Ok(())
}
