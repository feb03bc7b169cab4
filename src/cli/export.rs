//! `occmap export`: a map written as another format, chosen by extension.

use super::args::parse_slice;
use clap::Args;
use occmap::{Error, Result};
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
    use occmap::io;
    let m = io::read_map(input)?;
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "bt" => io::bt::write_bt(&m, output)?,
        "occ" => io::occ::write_occ(&m, output)?,
        "pgm" | "yaml" => {
            let pgm = output.with_extension("pgm");
            let layer = occmap::render::layer_of(&m, slice)?;
            let s = io::pgm::write_map_server(&m, &pgm, layer)?;
            println!(
                "wrote {} ({} x {} pixels) and {}",
                pgm.display(),
                s.width,
                s.height,
                io::pgm::yaml_path(&pgm).display()
            );
            return Ok(0);
        }
        "npy" => {
            let values = if log_odds {
                io::npy::NpyValues::LogOdds
            } else {
                io::npy::NpyValues::Probability
            };
            io::npy::write_npy(&m, output, values)?;
            println!(
                "wrote {} and {}",
                output.display(),
                io::npy::sidecar_path(output).display()
            );
            return Ok(0);
        }
        _ => {
            return Err(Error::input(
                output,
                0,
                "extension",
                "unknown export format (expected .bt, .pgm, .yaml, .npy or .occ)",
            ))
        }
    }
    println!("wrote {}", output.display());
    Ok(0)
}
