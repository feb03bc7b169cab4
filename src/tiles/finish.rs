//! The manifest of a store whose tiles live elsewhere: `occmap.dask` with
//! an fsspec URL maps each group in a worker's own folder and uploads its
//! tiles; the client then has the plan and the groups' entries here, not
//! the tiles, and writes the manifest from those (the entries name each
//! tile's size and CRC32; the caller checks the uploaded files' sizes).

use super::open::{check_plan, store_error_plan};
use super::store::{self, Manifest, TileEntry};
use super::{store_error, TileGrid, TileKey};
use crate::config::MapConfig;
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// Writes the manifest of the store planned in `dir` (the same map:
/// `inputs`, `config`, tiles of `grid`) from the entries in
/// `dir/tiles/done_*.json`, without reading any tile. Every tile of the
/// plan must have an entry; an entry file that is not whole is an error
/// naming it.
pub fn manifest_from_entries(
    dir: &Path,
    inputs: &[String],
    config: &MapConfig,
    grid: &TileGrid,
) -> Result<Manifest> {
    let plan = store::read_plan(dir)?.ok_or_else(|| store_error_plan(dir))?;
    check_plan(dir, &plan, config, grid, inputs)?;
    let mut entries = read_entries(dir)?;
    let mut tiles = Vec::new();
    for t in plan.groups.iter().flatten() {
        match entries.remove(t) {
            Some(e) => tiles.push(e),
            None => {
                return Err(store_error(
                    &dir.join(store::TILES),
                    "tile",
                    format!(
                        "tile ({}, {}, {}) of the plan has no entry: its group was not mapped",
                        t[0], t[1], t[2]
                    ),
                ))
            }
        }
    }
    store::write_manifest(dir, config, grid, tiles)
}

/// Every entry of every `tiles/done_*.json`, by tile.
fn read_entries(dir: &Path) -> Result<HashMap<TileKey, TileEntry>> {
    let tiles = dir.join(store::TILES);
    let mut out = HashMap::new();
    let rd = match std::fs::read_dir(&tiles) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(Error::io(&tiles, e)),
    };
    for f in rd {
        let path = f.map_err(|e| Error::io(&tiles, e))?.path();
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        if !(name.starts_with("done_") && name.ends_with(".json")) {
            continue;
        }
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let list: Vec<TileEntry> = serde_json::from_slice(&bytes).map_err(|e| {
            Error::input(
                &path,
                e.line(),
                "json",
                format!("not a group's entries: {e}"),
            )
        })?;
        out.extend(list.into_iter().map(|e| (e.key, e)));
    }
    Ok(out)
}
