//! A 3D tile store served a tile at a time: the server keeps the store's
//! manifest and the pyramids of its cells, built by reading one tile after
//! another, never the whole map; a click's query reads only the tiles it
//! needs. So a store opens in the memory of its occupied cells' pyramid
//! (13 bytes a cell and the coarser levels), not in that of the map.
//!
//! Every tile is checked against the manifest held here (size and CRC32),
//! so a tile that a later run rewrote is never mixed into this version:
//! its read fails, and the page is told that the store changed.

use occmap::tiles::TileGrid;
use occmap::tiles::{self, Manifest};
use occmap::MapSummary;
use occmap::{Map, MapConfig, Result};
use std::path::{Path, PathBuf};

pub struct TiledStore {
    dir: PathBuf,
    manifest: Manifest,
    pub config: MapConfig,
    grid: TileGrid,
    pub summary: MapSummary,
}

impl TiledStore {
    /// The store at `dir`, from its manifest (read and checked by the
    /// store's own code; the caller tells, from the manifest's stamp, that
    /// it did not change meanwhile).
    pub fn open(dir: &Path) -> Result<TiledStore> {
        let (manifest, config) = tiles::read_manifest(dir)?;
        let (summary, _) = tiles::store_summary(dir)?;
        let grid = tiles::grid_of(&manifest, &config);
        Ok(TiledStore {
            dir: dir.to_path_buf(),
            manifest,
            config,
            grid,
            summary,
        })
    }

    /// Every cell `pick` keeps (key and log-odds), a tile at a time.
    pub fn cells(&self, pick: impl Fn(&Map, i32) -> bool) -> Result<Vec<([i32; 3], i32)>> {
        let mut out = Vec::new();
        for e in self.manifest.tiles.iter().filter(|e| !e.file.is_empty()) {
            let tile = tiles::read_tile(&self.dir, e, &self.config, &self.grid)?;
            out.extend(tile.known_cells().filter(|(_, v)| pick(&tile, *v)));
        }
        Ok(out)
    }

    /// The map of the tiles that meet the box `lo..=hi` (metres): what a
    /// query inside the box needs.
    pub fn around(&self, lo: [f64; 3], hi: [f64; 3]) -> Result<Map> {
        let mut out = Map::new(self.config.clone());
        for e in self.manifest.tiles.iter().filter(|e| !e.file.is_empty()) {
            if (0..3).any(|a| e.bounds_max[a] <= lo[a] || e.bounds_min[a] > hi[a]) {
                continue;
            }
            let tile = tiles::read_tile(&self.dir, e, &self.config, &self.grid)?;
            for (k, v) in tile.known_cells() {
                out.set(k, v);
            }
        }
        Ok(out)
    }
}
