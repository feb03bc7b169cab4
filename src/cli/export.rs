//! `occmap export`: a map written as another format, chosen by extension.

use super::args::parse_slice;
use clap::Args;
use occmap::Result;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct ExportArgs {
    pub map: PathBuf,
    pub output: PathBuf,
    /// Layer of a 3D map for .pgm, e.g. `z=1.2` (metres); default layer 0.
    #[arg(long, value_parser = parse_slice)]
    pub slice: Option<f64>,
    /// .npy: write log-odds (nats) instead of probabilities.
    #[arg(long)]
    pub log_odds: bool,
}

pub fn run(a: ExportArgs) -> Result<i32> {
    export(&a.map, &a.output, a.slice, a.log_odds)
}

/// `occmap export`: the output's extension picks the writer.
fn export(input: &Path, output: &Path, slice: Option<f64>, log_odds: bool) -> Result<i32> {
    let m = occmap::io::read_map(input)?;
    let saved = occmap::job::save_map(&m, output, slice, log_odds)?;
    match (saved.pixels, saved.files.as_slice()) {
        (Some((w, h)), [pgm, yaml]) => println!(
            "wrote {} ({w} x {h} pixels) and {}",
            pgm.display(),
            yaml.display()
        ),
        (_, [f, sidecar]) => println!("wrote {} and {}", f.display(), sidecar.display()),
        _ => println!("wrote {}", output.display()),
    }
    Ok(0)
}
