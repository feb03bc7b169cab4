//! `occmap bench`: mapping throughput per backend (and OctoMap's).

mod measure;
mod octomap;
mod report;

use super::flags::{input_options, map_config, InputFlags, MapFlags};
use super::output::{json_err, print_json};
use clap::Args;
use occmap::input;
use occmap::Result;
use std::path::PathBuf;

/// Flags of `occmap bench` (its description is on `Command::Bench`).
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
                    .map(occmap::sensor::Measurement::Laser)
                    .collect(),
            )
        }
    };
    let config = map_config(&args.map, occmap::sensor::dims_of(&scans))?;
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
