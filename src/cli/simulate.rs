//! `occmap simulate`: a scene file's scans written for other tools: a 2D
//! scene as a CARMEN log; a 3D scene as an OctoMap scan graph (`.graph`,
//! `graph2tree` reads it) or a directory of PCD files with VIEWPOINT.

use clap::Args;
use occmap::input::{load_input, InputFormat, InputOptions};
use occmap::io::carmen::write_carmen;
use occmap::sensor::LaserScan;
use occmap::sensor::Measurement;
use occmap::sensor::PointCloud;
use occmap::sim::{is_3d_scene, Scene3d};
use occmap::{Error, Result};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Scene file (TOML; see scenes/README.md).
    pub scene: PathBuf,
    /// Output: a CARMEN log for 2D scenes; for 3D scenes `NAME.graph`
    /// (OctoMap scan graph) or `DIR/` (one PCD file per scan); any scene as
    /// `NAME.mcap` (a ROS 2 bag with tf).
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(a: SimulateArgs) -> Result<i32> {
    if occmap::io::bag::export::is_mcap(&a.output) {
        return super::bag::simulate(&a.scene, &a.output);
    }
    let text = occmap::io::read_text(&a.scene)?;
    if is_3d_scene(&text) {
        return run_3d(&Scene3d::parse(&text, &a.scene)?, &a.output);
    }
    if is_graph(&a.output) || is_dir(&a.output) {
        return Err(Error::input(
            &a.output,
            0,
            "output",
            "a 2D scene is written as a CARMEN log; .graph and PCD directories are for 3D scenes",
        ));
    }
    let scans = laser_scans(&a.scene)?;
    write_carmen(&a.output, &scans)?;
    let rays: usize = scans.iter().map(|s| s.ranges.len()).sum();
    println!(
        "simulated {}, {} -> {}",
        occmap::text::count(scans.len() as u64, "scan"),
        occmap::text::count(rays as u64, "beam"),
        a.output.display()
    );
    Ok(0)
}

/// The planar laser scans a 2D scene simulates (a sonar scene has none).
fn laser_scans(scene: &Path) -> Result<Vec<LaserScan>> {
    let opts = InputOptions {
        format: Some(InputFormat::Scene),
        ..Default::default()
    };
    load_input(scene, &opts)?
        .measurements
        .into_iter()
        .map(|m| match m {
            Measurement::Laser(l) => Ok(l),
            _ => Err(Error::input(
                scene,
                0,
                "",
                "is a sonar scene, and `simulate` writes laser logs only: \
                 map the scene itself (`occmap map SCENE`)",
            )),
        })
        .collect()
}

fn is_graph(p: &Path) -> bool {
    p.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("graph"))
}

/// A directory output: an existing directory, or a path ending in `/`.
fn is_dir(p: &Path) -> bool {
    p.is_dir() || p.as_os_str().to_string_lossy().ends_with('/')
}

fn run_3d(scene: &Scene3d, out: &Path) -> Result<i32> {
    let (graph, dir) = (is_graph(out), is_dir(out));
    if !(graph || dir) {
        return Err(Error::input(
            out,
            0,
            "output",
            "a 3D scene is written as NAME.graph (OctoMap scan graph) or DIR/ (PCD files)",
        ));
    }
    let mut clouds: Vec<PointCloud> = Vec::new();
    let mut readings = 0usize;
    scene.for_each_scan(|m| {
        readings += m.readings();
        clouds.push(m.to_cloud().ok_or_else(|| Error::Invalid {
            what: "3D scene",
            reason: "simulated a planar measurement".into(),
        })?);
        Ok(())
    })?;
    if graph {
        occmap::io::graph::write_graph(out, &clouds)?;
    } else {
        occmap::io::pcd_write::write_pcd_dir(out, &clouds)?;
    }
    let points: usize = clouds.iter().map(|c| c.points.len()).sum();
    println!(
        "simulated {} scans, {} readings, {} hits (no-returns left out) -> {}",
        occmap::text::s_int(clouds.len() as u64),
        occmap::text::s_int(readings as u64),
        occmap::text::s_int(points as u64),
        out.display()
    );
    Ok(0)
}
