//! Renders one horizontal layer of a map to an image, one pixel per cell.
//!
//! The picture covers the bounding box of the layer's known cells plus a
//! [`MARGIN`] of unknown cells on every side, +x to the right and +y up (row 0
//! is the largest y), as ROS map_server images are.
//!
//! The layer is the cell layer `floor(z / resolution)` of
//! [`RenderOptions::slice_z`]. Without a slice both 2D and 3D maps render
//! layer 0 (the cells with 0 <= z < resolution): it is the only layer of a 2D
//! map and, for a 3D map built in a frame whose z = 0 is the sensor or floor
//! height, a useful default. When the chosen layer is empty the error says
//! which layers do hold cells, so picking another is one step.

pub mod colormap;
pub mod plot;

use crate::error::{Error, Result};
use crate::estimate::{self, BetaPrior, Estimate};
use crate::fixed::{self, UNKNOWN};
use crate::map::{CellState, Map};
use image::RgbImage;
use std::path::Path;

/// Unknown cells drawn around the known ones, so the edge of the map is visible.
pub const MARGIN: u32 = 2;
/// Default pixel limit: 10^8 pixels is a 300 MB RGB image.
pub const DEFAULT_MAX_PIXELS: u64 = 100_000_000;
/// Limit that applies whatever `max_pixels` says: 2^31 pixels is a 6 GiB RGB
/// buffer, and beyond it a stray far-away cell would abort the process on
/// allocation instead of giving an error.
pub const ABSOLUTE_MAX_PIXELS: u64 = 1 << 31;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// ROS map_server trinary greys: occupied 0, free 254, unknown 205.
    MapServer,
    /// Occupancy probability on the viridis colour map; unknown dark grey.
    Probability,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    pub style: Style,
    /// Height of the layer to draw, in metres; None = layer 0 (see module docs).
    pub slice_z: Option<f64>,
    /// Largest image, in pixels, that `render` will allocate (capped at
    /// [`ABSOLUTE_MAX_PIXELS`]).
    pub max_pixels: u64,
    /// What to read out of each cell (log-odds, or a counting estimator).
    pub estimate: Estimate,
    /// Prior of the Beta-posterior estimators.
    pub prior: BetaPrior,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            style: Style::MapServer,
            slice_z: None,
            max_pixels: DEFAULT_MAX_PIXELS,
            estimate: Estimate::LogOdds,
            prior: BetaPrior::default(),
        }
    }
}

/// The cell layer that `opts` selects.
pub fn layer_of(map: &Map, opts: &RenderOptions) -> Result<i32> {
    let Some(z) = opts.slice_z else {
        return Ok(0);
    };
    let layer = (z / map.config.resolution).floor();
    if !layer.is_finite() || layer < i32::MIN as f64 || layer > i32::MAX as f64 {
        return Err(Error::Invalid {
            what: "slice_z",
            reason: format!("{z} m is not a height inside the map's grid"),
        });
    }
    Ok(layer as i32)
}

/// Every known cell of one layer as (x, y, value, index in the map's
/// layers), reading only the bricks that intersect the layer.
fn layer_cells(map: &Map, layer: i32) -> impl Iterator<Item = (i32, i32, i32, usize)> + '_ {
    let shape = map.shape;
    let cpb = shape.cells_per_brick();
    let plane = (shape.edge(0) * shape.edge(1)) as usize;
    let lz = (layer & (shape.edge(2) - 1)) as usize;
    let brick_z = layer >> shape.log2[2];
    map.bricks()
        .enumerate()
        .filter(move |(_, (key, _))| key[2] == brick_z)
        .flat_map(move |(slot, (key, cells))| {
            cells[lz * plane..(lz + 1) * plane]
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != UNKNOWN)
                .map(move |(i, v)| {
                    let c = shape.cell_at(key, lz * plane + i);
                    (c[0], c[1], *v, slot * cpb + lz * plane + i)
                })
        })
}

pub fn render(map: &Map, opts: &RenderOptions) -> Result<RgbImage> {
    estimate::check(map, opts.estimate, opts.prior)?;
    let layer = layer_of(map, opts)?;
    let mut lo = [i64::MAX; 2];
    let mut hi = [i64::MIN; 2];
    for (x, y, _, _) in layer_cells(map, layer) {
        lo = [lo[0].min(x as i64), lo[1].min(y as i64)];
        hi = [hi[0].max(x as i64), hi[1].max(y as i64)];
    }
    if lo[0] > hi[0] {
        return Err(empty_layer(map, layer));
    }
    let m = MARGIN as i64;
    let w = (hi[0] - lo[0] + 1 + 2 * m) as u64;
    let h = (hi[1] - lo[1] + 1 + 2 * m) as u64;
    let pixels = w as u128 * h as u128;
    let limit = opts.max_pixels.min(ABSOLUTE_MAX_PIXELS);
    // Below the absolute limit both sides fit u32, as the image needs.
    if pixels > limit as u128 {
        return Err(Error::Invalid {
            what: "render size",
            reason: format!(
                "the image would be {w} x {h} = {pixels} pixels, over the limit of {limit} pixels \
                 (raise max_pixels, at most {ABSOLUTE_MAX_PIXELS}, or use a coarser map)"
            ),
        });
    }
    let unknown = match opts.style {
        Style::MapServer => colormap::MAP_SERVER_UNKNOWN,
        Style::Probability => colormap::PROBABILITY_UNKNOWN,
    };
    let mut img = RgbImage::from_pixel(w as u32, h as u32, unknown);
    let (hits, misses) = map.count_layers();
    let threshold = map.config.occupied_threshold;
    for (x, y, v, i) in layer_cells(map, layer) {
        let px = (x as i64 - lo[0] + m) as u32;
        // Row 0 is the top of the picture, the largest y.
        let py = (hi[1] + m - y as i64) as u32;
        let colour = if opts.estimate == Estimate::LogOdds {
            match opts.style {
                Style::MapServer => colormap::map_server(map.state_of_value(v)),
                Style::Probability => colormap::viridis(fixed::probability(v)),
            }
        } else {
            let (h, ms) = (hits[i], misses[i]);
            match (
                estimate::of_cell(v, h, ms, opts.estimate, opts.prior),
                opts.style,
            ) {
                (None, _) => unknown,
                (Some(p), Style::Probability) => colormap::viridis(p),
                (Some(p), Style::MapServer) => colormap::map_server(if p > threshold {
                    CellState::Occupied
                } else {
                    CellState::Free
                }),
            }
        };
        img.put_pixel(px, py, colour);
    }
    Ok(img)
}

/// Renders and writes a PNG atomically; returns (width, height).
pub fn render_png(map: &Map, opts: &RenderOptions, path: &Path) -> Result<(u32, u32)> {
    let img = render(map, opts)?;
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    crate::io::write_atomic(path, &png)?;
    Ok(img.dimensions())
}

/// The error for a layer without known cells, naming the layers that have some.
fn empty_layer(map: &Map, layer: i32) -> Error {
    let r = map.config.resolution;
    let (zmin, zmax) = map
        .known_cells()
        .fold(None, |acc: Option<(i32, i32)>, (c, _)| {
            Some(acc.map_or((c[2], c[2]), |(a, b)| (a.min(c[2]), b.max(c[2]))))
        })
        .unzip();
    let here = format!(
        "map has no known cells in layer z={layer} ({:.4} to {:.4} m)",
        layer as f64 * r,
        (layer as f64 + 1.0) * r
    );
    let reason = match (zmin, zmax) {
        (Some(a), Some(b)) => format!(
            "{here}; its known cells are in layers z={a}..={b} ({:.4} to {:.4} m): \
             pick one with --slice z=H (metres)",
            a as f64 * r,
            (b as f64 + 1.0) * r
        ),
        _ => format!("{here}: the map is empty"),
    };
    Error::Invalid {
        what: "render slice",
        reason,
    }
}
