//! A tile store read one tile at a time: what needs every cell of a store
//! (a picture of it) but not all of them at once holds one tile in memory,
//! whatever the store's size.

use super::store::{grid_of, read_manifest, read_tile, Manifest};
use super::{CellBox, TileEntry, TileGrid};
use crate::config::MapConfig;
use crate::error::Result;
use crate::map::Map;
use std::path::{Path, PathBuf};

/// A part of the plane: x in `[lo[0], hi[0])`, y in `[lo[1], hi[1])` (metres).
pub type Region = ([f64; 2], [f64; 2]);

/// The known cells of a part of a map, as [`StoreTiles::each_known`]
/// hands them over.
pub enum KnownPart<'a> {
    /// Only the box of its known cells (lowest and highest cell per axis).
    Box(CellBox),
    /// The part itself.
    Map(&'a Map),
}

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

    /// Calls `each` with the known cells of every tile (in the region): the
    /// box the manifest gives, where that is the box of its cells in the
    /// region (no region, or the box inside it), else the tile read. What
    /// needs only the extent of a store (a picture's frame) reads only the
    /// tiles a region cuts.
    pub fn each_known(&self, mut each: impl FnMut(KnownPart) -> Result<()>) -> Result<()> {
        for e in &self.manifest.tiles {
            if e.file.is_empty() || !self.in_region(e) {
                continue;
            }
            match self.known_box(e).filter(|b| self.holds(b)) {
                Some(b) => each(KnownPart::Box(b))?,
                None => {
                    let tile = read_tile(&self.dir, e, &self.config, &self.grid)?;
                    match self.region {
                        Some((lo, hi)) => each(KnownPart::Map(&super::crop(&tile, lo, hi)))?,
                        None => each(KnownPart::Map(&tile))?,
                    }
                }
            }
        }
        Ok(())
    }

    /// The box of tile `e`'s known cells from its entry (whose corners are
    /// whole cells in metres), when it lies in the tile.
    fn known_box(&self, e: &TileEntry) -> Option<CellBox> {
        let r = self.config.resolution;
        let (lo, hi) = (e.known_min?, e.known_max?);
        let cell = |v: f64| {
            let c = (v / r).round();
            (c.abs() < i32::MAX as f64).then_some(c as i32)
        };
        let mut b = CellBox {
            lo: [0; 3],
            hi: [0; 3],
        };
        for a in 0..3 {
            b.lo[a] = cell(lo[a])?;
            b.hi[a] = cell(hi[a])? - 1;
        }
        let tile = self.grid.cell_box(e.key);
        let inside =
            (0..3).all(|a| tile.lo[a] <= b.lo[a] && b.lo[a] <= b.hi[a] && b.hi[a] <= tile.hi[a]);
        inside.then_some(b)
    }

    /// Whether the region keeps every cell of `b` (as [`super::crop`] picks
    /// cells).
    fn holds(&self, b: &CellBox) -> bool {
        let Some((lo, hi)) = self.region else {
            return true;
        };
        let r = self.config.resolution;
        (0..2).all(|a| {
            let (clo, chi) = ((lo[a] / r).floor() as i64, (hi[a] / r).ceil() as i64 - 1);
            clo <= b.lo[a] as i64 && b.hi[a] as i64 <= chi
        })
    }

    /// Whether tile `e` overlaps the region (as [`super::load_store`] picks
    /// the tiles of a box).
    fn in_region(&self, e: &TileEntry) -> bool {
        let Some((lo, hi)) = self.region else {
            return true;
        };
        !(0..2).any(|a| e.bounds_max[a] <= lo[a] || e.bounds_min[a] > hi[a])
    }
}
