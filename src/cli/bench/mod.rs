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

/// The backends to measure: `--backends`, or the one `--backend` names
/// (cpu, gpu), or all three; both flags at once is an error.
fn backends(args: &BenchArgs) -> Result<Vec<String>> {
    let one = match args.map.backend {
        occmap::Backend::Auto => None,
        b => Some(occmap::text::name_of(&b)),
    };
    match (&args.backends, one) {
        (Some(list), Some(b)) => Err(occmap::Error::Invalid {
            what: "--backend",
            reason: format!(
                "`{b}` and --backends `{}` both say what to measure; give one",
                list.join(",")
            ),
        }),
        (Some(list), None) => Ok(list.clone()),
        (None, Some(b)) => Ok(vec![b]),
        (None, None) => Ok(["cpu1", "cpu", "gpu"].map(String::from).to_vec()),
    }
}

/// Flags of `occmap bench` (its description is on `Command::Bench`).
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scan set or scene; default: the embedded floor scene.
    pub input: Option<PathBuf>,
    #[command(flatten)]
    pub map: MapFlags,
    #[command(flatten)]
    pub read: InputFlags,
    /// Backends to measure, comma separated: cpu1 (one thread), cpu, gpu;
    /// default: all three, or the one `--backend` names.
    #[arg(long, value_delimiter = ',')]
    pub backends: Option<Vec<String>>,
    /// Runs per backend, at least 1; the best is reported.
    #[arg(long, default_value_t = 3, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..))]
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
    let backends = backends(&args)?;
    // OctoMap's baseline is built in a scratch folder of its own, not left
    // in the folder the user runs from.
    let work = std::env::temp_dir().join(format!("occmap-bench-{}", std::process::id()));
    let report = measure::run(
        &name,
        &config,
        &scans,
        &backends,
        args.repeats,
        args.octomap,
        &work,
    );
    let _ = std::fs::remove_dir_all(&work);
    let report = report?;
    if args.json {
        print_json(&serde_json::to_value(&report).map_err(json_err)?);
    } else {
        print!("{}", report.table());
    }
    Ok(0)
}
