//! `occmap export`: a map written as another format, chosen by extension.

use super::args::parse_slice;
use clap::Args;
use occmap::io::voxels::VoxelFormat;
use occmap::{Dims, Error, Map, Result};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Map to read (any format occmap reads: .occ, .bt, .ot).
    pub map: PathBuf,
    /// File to write; its extension picks the format: .occ, .bt, .ot,
    /// .pgm or .yaml (map_server), .npy, .ply or .pcd (voxel centres).
    pub output: PathBuf,
    /// One horizontal layer of a 3D map, the one holding height H (m), e.g.
    /// `z=1.2`: for .pgm (required for a 3D map) and .npy (a 2D array).
    #[arg(long, value_parser = parse_slice, value_name = "z=H")]
    pub slice: Option<f64>,
    /// .npy: write log-odds (nats) instead of probabilities.
    #[arg(long)]
    pub log_odds: bool,
    /// .ply / .pcd: also write the free cells (each point has its
    /// probability; occupied cells are those above the map's threshold).
    #[arg(long)]
    pub free: bool,
}

pub fn run(a: ExportArgs) -> Result<i32> {
    use occmap::io;
    let m = io::read_map(&a.map)?;
    let output = a.output.as_path();
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let refuse = |flag: &str, what: &str| -> Result<()> {
        Err(Error::input(
            output,
            0,
            flag,
            format!("{flag} applies to {what}, not to a .{ext} file"),
        ))
    };
    if a.slice.is_some() && !matches!(ext.as_str(), "pgm" | "yaml" | "npy") {
        refuse("--slice", ".pgm and .npy exports")?;
    }
    if a.log_odds && ext != "npy" {
        refuse("--log-odds", ".npy exports")?;
    }
    if a.free && !matches!(ext.as_str(), "ply" | "pcd") {
        refuse("--free", ".ply and .pcd exports")?;
    }
    match ext.as_str() {
        "bt" => io::bt::write_bt(&m, output)?,
        "ot" => io::ot::write_ot(&m, output)?,
        "occ" => io::occ::write_occ(&m, output)?,
        "pgm" | "yaml" => {
            let pgm = output.with_extension("pgm");
            if m.config.dims == Dims::Three && a.slice.is_none() {
                return Err(Error::input(
                    output,
                    0,
                    "--slice",
                    "a 3D map exports to map_server one layer at a time: pick it with --slice z=H (m)",
                ));
            }
            let layer = layer(&m, a.slice)?;
            let s = io::pgm::write_map_server(&m, &pgm, layer.unwrap_or(0))?;
            println!(
                "wrote {} ({} x {} pixels{}) and {}",
                pgm.display(),
                s.width,
                s.height,
                layer.map_or(String::new(), |z| format!(", {}", layer_text(&m, z))),
                io::pgm::yaml_path(&pgm).display()
            );
            return Ok(0);
        }
        "npy" => {
            let values = if a.log_odds {
                io::npy::NpyValues::LogOdds
            } else {
                io::npy::NpyValues::Probability
            };
            let layer = layer(&m, a.slice)?;
            io::npy::write_npy(&m, output, values, layer)?;
            println!(
                "wrote {}{} and {}",
                output.display(),
                layer.map_or(String::new(), |z| format!(" ({})", layer_text(&m, z))),
                io::npy::sidecar_path(output).display()
            );
            return Ok(0);
        }
        "ply" | "pcd" => {
            let format = if ext == "ply" {
                VoxelFormat::Ply
            } else {
                VoxelFormat::Pcd
            };
            let n = io::voxels::write_voxels(&m, output, format, a.free)?;
            println!(
                "wrote {} ({} centres of {} cells)",
                output.display(),
                occmap::job::s_int(n as u64),
                if a.free {
                    "occupied and free"
                } else {
                    "occupied"
                }
            );
            return Ok(0);
        }
        _ => {
            return Err(Error::input(
                output,
                0,
                "extension",
                "unknown export format (expected .occ, .bt, .ot, .pgm, .yaml, .npy, .ply or .pcd)",
            ))
        }
    }
    println!("wrote {}", output.display());
    Ok(0)
}

/// The layer of `--slice z=H`, if given.
fn layer(m: &Map, slice: Option<f64>) -> Result<Option<i32>> {
    slice
        .map(|z| occmap::render::layer_of(m, Some(z)))
        .transpose()
}

/// "layer z 1.20 to 1.25 m".
fn layer_text(m: &Map, z: i32) -> String {
    let r = m.config.resolution;
    format!(
        "layer z {} to {} m",
        occmap::job::round_to(z as f64 * r, 6),
        occmap::job::round_to((z + 1) as f64 * r, 6)
    )
}
