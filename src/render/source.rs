//! What a picture reads its cells from: one map in memory, or a tile store
//! read a tile at a time ([`crate::tiles::StoreTiles`]). A picture walks its
//! source's parts once to frame itself and once to draw, and keeps only
//! its pixels between parts, so a store of any size is drawn holding the
//! picture and one tile.

use crate::config::MapConfig;
use crate::error::Result;
use crate::map::Map;
use crate::tiles::{KnownPart, StoreTiles};

use super::view::Axis;

/// A map as pictures read it: disjoint parts, handed over one at a time.
pub trait Cells {
    /// The map's config.
    fn config(&self) -> &MapConfig;

    /// Calls `each` with parts of the map that together hold every known
    /// cell (with `layer`, every known cell whose coordinate along the axis
    /// is that cell layer; a part may hold others too). No cell is in two
    /// parts.
    fn parts(
        &self,
        layer: Option<(Axis, i32)>,
        each: &mut dyn FnMut(&Map) -> Result<()>,
    ) -> Result<()>;

    /// Calls `each` with the known cells of disjoint parts that together
    /// hold every known cell: a part, or only the box of its known cells
    /// where the source knows it without reading the part.
    fn known(&self, each: &mut dyn FnMut(KnownPart) -> Result<()>) -> Result<()> {
        self.parts(None, &mut |part| each(KnownPart::Map(part)))
    }
}

impl Cells for Map {
    fn config(&self) -> &MapConfig {
        &self.config
    }

    fn parts(
        &self,
        _layer: Option<(Axis, i32)>,
        each: &mut dyn FnMut(&Map) -> Result<()>,
    ) -> Result<()> {
        each(self)
    }
}

impl Cells for StoreTiles {
    fn config(&self) -> &MapConfig {
        StoreTiles::config(self)
    }

    fn parts(
        &self,
        layer: Option<(Axis, i32)>,
        each: &mut dyn FnMut(&Map) -> Result<()>,
    ) -> Result<()> {
        self.each_tile(layer.map(|(a, l)| (a.index(), l)), each)
    }

    fn known(&self, each: &mut dyn FnMut(KnownPart) -> Result<()>) -> Result<()> {
        self.each_known(each)
    }
}
