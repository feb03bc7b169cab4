//! The map part of a picture: the cells a view shows, read with the chosen
//! estimate, coloured and placed at their pixels.

use super::view::{self, Axis, CellRef};
use super::{annotate, colormap, RenderOptions, Style, ABSOLUTE_MAX_PIXELS, MARGIN};
use crate::engine::fixed;
use crate::error::{Error, Result};
use crate::map::estimate::{self, Estimate};
use crate::map::{CellState, Map};
use image::{Rgb, RgbImage};

/// (right, up) cell coordinates of a cell seen along `axis`.
pub(super) fn plane_of(axis: Axis, c: [i32; 3]) -> [i32; 2] {
    let (u, v) = axis.plane();
    [c[u.index()], c[v.index()]]
}

/// The cells shown, in plane coordinates: inclusive bounds, without margin.
#[derive(Clone, Copy, Debug)]
pub(super) struct Frame {
    pub(super) lo: [i64; 2],
    pub(super) hi: [i64; 2],
}

impl Frame {
    pub(super) fn around(cells: impl Iterator<Item = [i32; 2]>) -> Option<Frame> {
        cells.fold(None, |acc, c| {
            let c = [c[0] as i64, c[1] as i64];
            Some(match acc {
                None => Frame { lo: c, hi: c },
                Some(f) => Frame {
                    lo: [f.lo[0].min(c[0]), f.lo[1].min(c[1])],
                    hi: [f.hi[0].max(c[0]), f.hi[1].max(c[1])],
                },
            })
        })
    }

    /// Image size with the margin, checked against the pixel limit.
    pub(super) fn size(&self, opts: &RenderOptions) -> Result<(u32, u32)> {
        let m = MARGIN as i64;
        let w = (self.hi[0] - self.lo[0] + 1 + 2 * m) as u64;
        let h = (self.hi[1] - self.lo[1] + 1 + 2 * m) as u64;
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
        Ok((w as u32, h as u32))
    }

    /// Pixel of a plane cell (row 0 is the largest "up" coordinate).
    pub(super) fn pixel(&self, p: [i32; 2]) -> (u32, u32) {
        let m = MARGIN as i64;
        (
            (p[0] as i64 - self.lo[0] + m) as u32,
            (self.hi[1] + m - p[1] as i64) as u32,
        )
    }
}

/// Every known cell's plane bounds: the frame of projections and series.
pub(super) fn whole_frame(map: &Map, axis: Axis) -> Result<Frame> {
    Frame::around(view::cells(map, axis, None).map(|c| plane_of(axis, c.c))).ok_or_else(|| {
        Error::Invalid {
            what: "render",
            reason: "the map is empty: it has no known cells to draw".into(),
        }
    })
}

/// A cell as the picture reads it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Reading {
    p: f64,
    occupied: bool,
}

/// The estimate of a cell; None when the estimator has no value for it.
fn reading(map: &Map, opts: &RenderOptions, c: &CellRef) -> Option<Reading> {
    if opts.estimate == Estimate::LogOdds {
        return Some(Reading {
            p: fixed::probability(c.v),
            occupied: map.state_of_value(c.v) == CellState::Occupied,
        });
    }
    let (hits, misses) = map.count_layers();
    let p = estimate::of_cell(c.v, hits[c.i], misses[c.i], opts.estimate, opts.prior)?;
    Some(Reading {
        p,
        occupied: p > map.config.occupied_threshold,
    })
}

fn unknown_colour(style: Style) -> Rgb<u8> {
    match style {
        Style::MapServer => colormap::MAP_SERVER_UNKNOWN,
        Style::Probability => colormap::PROBABILITY_UNKNOWN,
    }
}

fn colour(r: Option<Reading>, style: Style) -> Rgb<u8> {
    match (r, style) {
        (None, _) => unknown_colour(style),
        (Some(r), Style::Probability) => colormap::viridis(r.p),
        (Some(r), Style::MapServer) => colormap::map_server(if r.occupied {
            CellState::Occupied
        } else {
            CellState::Free
        }),
    }
}

/// The map part of a picture, and what the key needs to explain it.
pub(super) struct Grid {
    pub(super) image: RgbImage,
    pub(super) frame: Frame,
    pub(super) axis: Axis,
    pub(super) key: annotate::Key,
}

pub(super) fn slice_grid(
    map: &Map,
    opts: &RenderOptions,
    axis: Axis,
    layer: i32,
    frame: Frame,
) -> Result<Grid> {
    let (w, h) = frame.size(opts)?;
    let mut image = RgbImage::from_pixel(w, h, unknown_colour(opts.style));
    for c in view::cells(map, axis, Some(layer)) {
        let (px, py) = frame.pixel(plane_of(axis, c.c));
        image.put_pixel(px, py, colour(reading(map, opts, &c), opts.style));
    }
    Ok(Grid {
        image,
        frame,
        axis,
        key: annotate::Key::of_style(opts.style),
    })
}

/// No cell in [`fold_columns`]' result.
const NO_CELL: u32 = u32::MAX;

/// For every pixel of `frame`, the cell along `axis` that ranks highest (the
/// first of equals): its index in the map's layers, or [`NO_CELL`]. Four
/// bytes a pixel; ranks are recomputed rather than stored.
fn fold_columns<R: PartialOrd>(
    map: &Map,
    axis: Axis,
    frame: Frame,
    (w, h): (u32, u32),
    rank: impl Fn(&CellRef) -> Option<R>,
) -> Result<Vec<u32>> {
    if map.cells().len() >= NO_CELL as usize {
        return Err(Error::Invalid {
            what: "render",
            reason: format!(
                "the map has {} cells, more than a projection can index ({NO_CELL})",
                map.cells().len()
            ),
        });
    }
    let mut best = crate::limits::try_filled(w as usize * h as usize, NO_CELL, "picture's pixels")?;
    for c in view::cells(map, axis, None) {
        let Some(r) = rank(&c) else { continue };
        let (px, py) = frame.pixel(plane_of(axis, c.c));
        let slot = &mut best[py as usize * w as usize + px as usize];
        if *slot == NO_CELL || rank(&view::cell_ref(map, *slot as usize)).is_none_or(|b| r > b) {
            *slot = c.i as u32;
        }
    }
    Ok(best)
}

/// The cell a [`fold_columns`] entry names.
fn folded(map: &Map, b: u32) -> Option<CellRef> {
    (b != NO_CELL).then(|| view::cell_ref(map, b as usize))
}

pub(super) fn project_grid(
    map: &Map,
    opts: &RenderOptions,
    axis: Axis,
    frame: Frame,
) -> Result<Grid> {
    let (w, h) = frame.size(opts)?;
    // Occupied first, then the probability: "occupied wins" even where the
    // estimate's threshold and its probability could disagree.
    let best = fold_columns(map, axis, frame, (w, h), |c| {
        reading(map, opts, c).map(|r| (r.occupied, r.p))
    })?;
    let image = RgbImage::from_fn(w, h, |x, y| {
        let r = folded(map, best[(y * w + x) as usize]).and_then(|c| reading(map, opts, &c));
        colour(r, opts.style)
    });
    Ok(Grid {
        image,
        frame,
        axis,
        key: annotate::Key::of_style(opts.style),
    })
}

pub(super) fn heightmap_grid(map: &Map, opts: &RenderOptions, frame: Frame) -> Result<Grid> {
    let (w, h) = frame.size(opts)?;
    // A column's top occupied cell, else any known cell (free, nothing
    // occupied); cells the estimator has no value for are not known.
    let best = fold_columns(map, Axis::Z, frame, (w, h), |c| {
        reading(map, opts, c).map(|r| (r.occupied, if r.occupied { c.c[2] } else { 0 }))
    })?;
    let top = |b: &u32| {
        folded(map, *b)
            .filter(|c| reading(map, opts, c).is_some_and(|r| r.occupied))
            .map(|c| c.c[2])
    };
    let (lo, hi) = best
        .iter()
        .filter_map(top)
        .fold((i32::MAX, i32::MIN), |(a, b), z| (a.min(z), b.max(z)));
    let t = |z: i32| {
        if hi > lo {
            (z - lo) as f64 / (hi - lo) as f64
        } else {
            0.5
        }
    };
    let image = RgbImage::from_fn(w, h, |x, y| {
        let b = &best[(y * w + x) as usize];
        match (*b != NO_CELL, top(b)) {
            (_, Some(z)) => colormap::viridis(t(z)),
            (true, None) => colormap::HEIGHT_FREE,
            (false, None) => colormap::PROBABILITY_UNKNOWN,
        }
    });
    let r = map.config.resolution;
    let key = annotate::Key::Height {
        range: (lo <= hi).then_some((lo as f64 * r, hi as f64 * r)),
    };
    Ok(Grid {
        image,
        frame,
        axis: Axis::Z,
        key,
    })
}
