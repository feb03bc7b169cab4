//! The save job: a map written in the format its file's extension names.

use crate::error::{Error, Result};
use crate::map::Map;
use crate::numbers::round_to;
use crate::Dims;
use std::path::{Path, PathBuf};

/// How [`save_map`] writes the formats that take options.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SaveOptions {
    /// .pgm (required for a 3D map) and .npy: the layer holding height z (m).
    pub slice_z: Option<f64>,
    /// .npy: log-odds in nats instead of probabilities.
    pub log_odds: bool,
    /// .ply and .pcd: the free cells too, not only the occupied ones.
    pub free: bool,
}

/// What [`save_map`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Saved {
    /// The files written: the map, and a sidecar where the format has one.
    pub files: Vec<PathBuf>,
    /// A map_server picture's width and height in pixels.
    pub pixels: Option<(u32, u32)>,
    /// The layer of a 3D map a .pgm or .npy holds.
    pub layer: Option<i32>,
    /// Voxel centres a .ply or .pcd holds.
    pub points: Option<usize>,
}

/// The extensions [`save_map`] writes, for messages.
pub const SAVE_FORMATS: &str = ".occ, .bt, .ot, .pgm, .yaml, .npy, .ply or .pcd";

/// Writes `map` in the format the extension of `path` names: `.occ`, `.bt`
/// and `.ot` (OctoMap), `.pgm` or `.yaml` (ROS map_server), `.npy`, `.ply`
/// or `.pcd` (voxel centres). An option that does not apply to the format is
/// refused, not ignored.
pub fn save_map(map: &Map, path: &Path, opts: &SaveOptions) -> Result<Saved> {
    use crate::io;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let refuse = |flag: &str, what: &str| -> Result<()> {
        Err(Error::input(
            path,
            0,
            flag,
            format!("{flag} applies to {what}, not to a .{ext} file"),
        ))
    };
    if opts.slice_z.is_some() && !matches!(ext.as_str(), "pgm" | "yaml" | "npy") {
        refuse("--slice", ".pgm and .npy exports")?;
    }
    if opts.log_odds && ext != "npy" {
        refuse("--log-odds", ".npy exports")?;
    }
    if opts.free && !matches!(ext.as_str(), "ply" | "pcd") {
        refuse("--free", ".ply and .pcd exports")?;
    }
    let mut layer = opts
        .slice_z
        .map(|z| crate::render::layer_of(map, Some(z)))
        .transpose()?;
    // A 3D map of one layer (a 2D map read back from .bt or .ot) has only
    // that layer to show.
    if layer.is_none() && map.config.dims == Dims::Three && matches!(ext.as_str(), "pgm" | "yaml") {
        layer = only_layer(map);
    }
    let mut saved = Saved {
        files: vec![path.to_path_buf()],
        pixels: None,
        layer,
        points: None,
    };
    match ext.as_str() {
        "bt" => io::bt::write_bt(map, path)?,
        "ot" => io::ot::write_ot(map, path)?,
        "occ" => io::occ::write_occ(map, path)?,
        "pgm" | "yaml" => {
            if map.config.dims == Dims::Three && layer.is_none() {
                return Err(Error::input(
                    path,
                    0,
                    "--slice",
                    "a 3D map exports to map_server one layer at a time: pick it with --slice z=H (m)",
                ));
            }
            let pgm = path.with_extension("pgm");
            let s = io::pgm::write_map_server(map, &pgm, layer.unwrap_or(0))?;
            saved.pixels = Some((s.width, s.height));
            saved.files = vec![pgm.clone(), io::pgm::yaml_path(&pgm)];
        }
        "npy" => {
            let values = if opts.log_odds {
                io::npy::NpyValues::LogOdds
            } else {
                io::npy::NpyValues::Probability
            };
            io::npy::write_npy(map, path, values, layer)?;
            saved.files.push(io::npy::sidecar_path(path));
        }
        "ply" | "pcd" => {
            let format = if ext == "ply" {
                io::voxels::VoxelFormat::Ply
            } else {
                io::voxels::VoxelFormat::Pcd
            };
            saved.points = Some(io::voxels::write_voxels(map, path, format, opts.free)?);
        }
        _ => {
            return Err(Error::input(
                path,
                0,
                "extension",
                format!("unknown export format (expected {SAVE_FORMATS})"),
            ))
        }
    }
    Ok(saved)
}

/// The one layer every known cell of `map` is in, if there is one.
fn only_layer(map: &Map) -> Option<i32> {
    let mut cells = map.known_cells();
    let z = cells.next()?.0[2];
    cells.all(|(c, _)| c[2] == z).then_some(z)
}

/// "layer z 1.2 to 1.25 m".
pub fn layer_text(map: &Map, z: i32) -> String {
    let r = map.config.resolution;
    format!(
        "layer z {} to {} m",
        round_to(z as f64 * r, 6),
        round_to((z + 1) as f64 * r, 6)
    )
}
