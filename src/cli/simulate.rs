//! `occmap simulate`: a scene file's scans written as a CARMEN log.

use clap::Args;
use occmap::io::carmen::write_carmen;
use occmap::job::{self, InputOptions};
use occmap::Result;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Scene file (TOML; see scenes/README.md).
    pub scene: PathBuf,
    /// Output scan set (CARMEN log).
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(a: SimulateArgs) -> Result<i32> {
    let scans = job::load_laser_scans(
        &a.scene,
        &InputOptions {
            format: Some(job::InputFormat::Scene),
            ..Default::default()
        },
    )?;
    write_carmen(&a.output, &scans)?;
    let rays: usize = scans.iter().map(|s| s.ranges.len()).sum();
    println!(
        "simulated {}, {} -> {}",
        job::count(scans.len() as u64, "scan"),
        job::count(rays as u64, "beam"),
        a.output.display()
    );
    Ok(0)
}
