//! `occmap bench`: mapping throughput per backend (and OctoMap's).

mod measure;
mod octomap;

use super::args::BenchArgs;
use super::map::{input_options, map_config};
use super::output::{json_err, print_json};
use occmap::input;
use occmap::Result;
use std::path::PathBuf;

pub fn run(args: BenchArgs) -> Result<i32> {
    let (name, scans) = match &args.input {
        Some(p) => (
            p.display().to_string(),
            input::load_input(p, &input_options(&args.read))?.measurements,
        ),
        None => {
            let scene = occmap::sim::default_scene();
            let scans = occmap::sim::simulate(&scene)?;
            (
                format!("embedded scene `{}`", scene.name),
                scans
                    .into_iter()
                    .map(occmap::measurement::Measurement::Laser)
                    .collect(),
            )
        }
    };
    let config = map_config(&args.map, occmap::measurement::dims_of(&scans))?;
    let report = measure::run(
        &name,
        &config,
        &scans,
        &args.backends,
        args.repeats,
        args.octomap,
        &PathBuf::from("target/occmap-bench"),
    )?;
    if args.json {
        print_json(&serde_json::to_value(&report).map_err(json_err)?);
    } else {
        print!("{}", report.table());
    }
    Ok(0)
}
