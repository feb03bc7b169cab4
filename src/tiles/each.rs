//! A tile store read one tile at a time: what needs every cell of a store
//! (a picture of it) but not all of them at once holds one tile in memory,
//! whatever the store's size.

use super::store::{grid_of, read_manifest, read_tile, Manifest};
use super::TileGrid;
use crate::config::MapConfig;
use crate::error::Result;
use crate::map::Map;
use std::path::{Path, PathBuf};

/// A part of the plane: x in `[lo[0], hi[0])`, y in `[lo[1], hi[1])` (metres).
pub type Region = ([f64; 2], [f64; 2]);

/// A tile store (or its cells in a [`Region`]) opened to be read a tile at
/// a time. Its manifest is read and checked once, at [`StoreTiles::open`].
pub struct StoreTiles {
    dir: PathBuf,
    manifest: Manifest,
    config: MapConfig,
    grid: TileGrid,
    region: Option<Region>,
}

impl StoreTiles {
    /// The store in `dir`; with `region`, only its cells in that part of the
    /// plane (the cells a [`super::crop`] of the merged map keeps).
    pub fn open(dir: &Path, region: Option<Region>) -> Result<StoreTiles> {
        let (manifest, config) = read_manifest(dir)?;
        let grid = grid_of(&manifest, &config);
        Ok(StoreTiles {
            dir: dir.to_path_buf(),
            manifest,
            config,
            grid,
            region,
        })
    }

    /// The store's map config.
    pub fn config(&self) -> &MapConfig {
        &self.config
    }

    /// Calls `each` with every tile that holds a known cell (cropped to the
    /// region), one at a time, in the manifest's order; with `layer`
    /// (`(axis, cell layer)`), only the tiles that can hold a cell of that
    /// layer. Tiles are disjoint, so together they are the merged map's
    /// cells (in the region). Each tile is read and checked as a merge reads
    /// it: a damaged or missing one is an error naming it.
    pub fn each_tile(
        &self,
        layer: Option<(usize, i32)>,
        mut each: impl FnMut(&Map) -> Result<()>,
    ) -> Result<()> {
        for e in &self.manifest.tiles {
            if e.file.is_empty() || !self.in_region(e) {
                continue;
            }
            if let Some((a, l)) = layer {
                let b = self.grid.cell_box(e.key);
                if l < b.lo[a] || l > b.hi[a] {
                    continue;
                }
            }
            let tile = read_tile(&self.dir, e, &self.config, &self.grid)?;
            match self.region {
                Some((lo, hi)) => each(&super::crop(&tile, lo, hi))?,
                None => each(&tile)?,
            }
        }
        Ok(())
    }

    /// Whether tile `e` overlaps the region (as [`super::load_store`] picks
    /// the tiles of a box).
    fn in_region(&self, e: &super::TileEntry) -> bool {
        let Some((lo, hi)) = self.region else {
            return true;
        };
        !(0..2).any(|a| e.bounds_max[a] <= lo[a] || e.bounds_min[a] > hi[a])
    }
}
