//! A store's directory opened for a run: a new or empty one, or the plan
//! that a stopped run of the same map left there, checked against this run.

use super::spill::SPILL;
use super::store::{self, Plan};
use super::TileGrid;
use crate::config::MapConfig;
use crate::error::{Error, Result};
use std::path::Path;

/// The plan of an existing store in `dir`, or None for a new or empty
/// directory (created). Anything else there is refused.
pub(super) fn open_dir(dir: &Path) -> Result<Option<Plan>> {
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => {
            return Err(Error::input(
                dir,
                0,
                "--tiles",
                "is not a directory (a tile store is a directory)",
            ))
        }
        Ok(_) => {}
        Err(_) => {
            std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
            return Ok(None);
        }
    }
    if let Some(p) = store::read_plan(dir)? {
        return Ok(Some(p));
    }
    // A spill is what a run stopped in its first pass leaves.
    let empty = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok())
        .all(|e| e.file_name() == SPILL);
    if !empty {
        return Err(Error::input(
            dir,
            0,
            "--tiles",
            format!(
                "holds files but no {}: not a tile store (use a new or empty directory)",
                store::PLAN
            ),
        ));
    }
    Ok(None)
}

pub(super) fn store_error_plan(dir: &Path) -> Error {
    Error::input(
        dir,
        0,
        "--tile-group",
        format!(
            "no {} in the store: plan it first (--tile-plan)",
            store::PLAN
        ),
    )
}

/// A store planned by another run must be of the same map: config, tile
/// edge and inputs.
pub(super) fn check_plan(
    dir: &Path,
    p: &Plan,
    config: &MapConfig,
    grid: &TileGrid,
    inputs: &[String],
) -> Result<()> {
    let path = dir.join(store::PLAN);
    let theirs = store::config_of(&p.config, &path)?;
    let same = crate::io::occ::encode_header(&theirs) == crate::io::occ::encode_header(config);
    let err = |field: &str, reason: String| Err(Error::input(&path, 0, field, reason));
    if !same {
        let what = if theirs.resolution != config.resolution {
            format!(
                "resolution {} m, this run asks {} m",
                theirs.resolution, config.resolution
            )
        } else {
            "another map config than this run's".into()
        };
        return err(
            "config",
            format!("the tile store was made with {what}; use another directory"),
        );
    }
    if p.tile_bricks != grid.bricks {
        return err(
            "tile_bricks",
            format!(
                "the tile store has tiles of {} bricks, this run asks {}",
                p.tile_bricks, grid.bricks
            ),
        );
    }
    if p.inputs != inputs {
        return err(
            "inputs",
            format!(
                "the tile store was made from {:?}, this run maps {:?}",
                p.inputs, inputs
            ),
        );
    }
    Ok(())
}
