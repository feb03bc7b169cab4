//! A 2D CARMEN log to a PNG: read the log's laser scans, map them on the
//! CPU at 5 cm, draw the map in ROS map_server colours.
//!
//! ```sh
//! cargo run --release --example carmen_to_png [LOG] [OUT.png]
//! ```
//!
//! Default: the Intel Research Lab (`tests/data/2d/intel.gfs.log`, corrected
//! poses) to `intel.png`.

use occmap::input::{load_input, InputOptions};
use occmap::render::{render_png, RenderOptions};
use occmap::{Backend, MapConfig, Mapper};
use std::path::PathBuf;

fn main() -> occmap::Result<()> {
    let mut args = std::env::args_os().skip(1).map(PathBuf::from);
    let log = args.next().unwrap_or_else(|| {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/2d/intel.gfs.log"
        ))
    });
    let png = args.next().unwrap_or_else(|| PathBuf::from("intel.png"));

    // The lab's no-return readings (81.83 m) would clear free space through
    // windows and doors: leave them out.
    let config = MapConfig {
        ignore_no_return: true,
        ..MapConfig::new_2d(0.05)
    };
    let mut mapper = Mapper::new(config.clone(), Backend::Cpu)?;
    for m in load_input(&log, &InputOptions::default())?.measurements {
        mapper.insert_scan(&m.to_scan(&config)?)?;
    }
    let (map, stats) = mapper.finish()?;

    let (w, h) = render_png(&map, &RenderOptions::default(), &png)?;
    let s = map.summary();
    println!(
        "{} scans, {} rays -> {} occupied, {} free cells; wrote {} ({w} x {h} px)",
        stats.scans,
        stats.rays,
        s.occupied_cells,
        s.free_cells,
        png.display()
    );
    Ok(())
}
