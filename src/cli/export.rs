//! `occmap export`: a map written as another format, chosen by extension.

use clap::Args;
use occmap::job::{layer_text, save_map, SaveOptions};
use occmap::text::s_int;
use occmap::{Error, Result};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Map to read (any format occmap reads: .occ, .bt, .ot).
    pub map: PathBuf,
    /// File to write; its extension picks the format: .occ, .bt, .ot,
    /// .pgm or .yaml (map_server), .npy, .ply or .pcd (voxel centres),
    /// .html (a self-contained page of `occmap view`, for small maps).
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
    if super::view::page::is_html(&a.output) {
        return super::view::page::export_run(&a.map, &a.output);
    }
    if occmap::io::bag::export::is_mcap(&a.output) {
        return super::bag::export(&a.map, &a.output, a.slice);
    }
    let m = occmap::io::read_map(&a.map)?;
    let opts = SaveOptions {
        slice_z: a.slice,
        log_odds: a.log_odds,
        free: a.free,
    };
    let saved = save_map(&m, &a.output, &opts).map_err(|e| match e {
        // The library names its option; here it is the flag.
        Error::Invalid {
            what: "slice_z",
            reason,
        } => Error::Invalid {
            what: "--slice",
            reason,
        },
        e => e,
    })?;
    let layer = |before: &str, after: &str| {
        saved.layer.map_or(String::new(), |z| {
            format!("{before}{}{after}", layer_text(&m, z))
        })
    };
    match (saved.pixels, saved.points, saved.files.as_slice()) {
        (Some((w, h)), _, [pgm, yaml]) => println!(
            "wrote {} ({w} x {h} pixels{}) and {}",
            pgm.display(),
            layer(", ", ""),
            yaml.display()
        ),
        (_, Some(n), [f]) => println!(
            "wrote {} ({} centres of {} cells)",
            f.display(),
            s_int(n as u64),
            if a.free {
                "occupied and free"
            } else {
                "occupied"
            }
        ),
        (_, _, [f, sidecar]) => println!(
            "wrote {}{} and {}",
            f.display(),
            layer(" (", ")"),
            sidecar.display()
        ),
        _ => println!("wrote {}", a.output.display()),
    }
    Ok(0)
}

/// `--slice z=H`: the height H (m) of the layer to export.
pub fn parse_slice(s: &str) -> std::result::Result<f64, String> {
    let v = s
        .strip_prefix("z=")
        .ok_or_else(|| format!("`{s}`: expected z=HEIGHT, e.g. z=1.2"))?;
    let z: f64 = v
        .parse()
        .map_err(|_| format!("`{v}` is not a number (expected z=HEIGHT in metres)"))?;
    if z.is_finite() {
        Ok(z)
    } else {
        Err(format!("`{v}` is not a finite height"))
    }
}
