//! The map part of a picture: the cells a view shows, read with the chosen
//! estimate, coloured and placed at their pixels.

use super::source::Cells;
use super::view::{self, Axis, CellRef};
use super::{annotate, colormap, RenderOptions, Style, ABSOLUTE_MAX_PIXELS, MARGIN};
use crate::engine::fixed;
use crate::error::{Error, Result};
use crate::map::estimate::{self, Estimate};
use crate::map::{CellState, Map};
use crate::tiles::KnownPart;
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

    /// The smallest frame holding both.
    pub(super) fn union(self, o: Frame) -> Frame {
        Frame {
            lo: [self.lo[0].min(o.lo[0]), self.lo[1].min(o.lo[1])],
            hi: [self.hi[0].max(o.hi[0]), self.hi[1].max(o.hi[1])],
        }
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

/// The plane bounds of the known cells of `src` (with `layer`, of that
/// cell layer along `axis` only); None when there are none.
pub(super) fn frame_of(src: &dyn Cells, axis: Axis, layer: Option<i32>) -> Result<Option<Frame>> {
    let mut frame: Option<Frame> = None;
    src.parts(layer.map(|l| (axis, l)), &mut |part| {
        let here = Frame::around(view::cells(part, axis, layer).map(|c| plane_of(axis, c.c)));
        frame = match (frame, here) {
            (Some(a), Some(b)) => Some(a.union(b)),
            (a, b) => a.or(b),
        };
        Ok(())
    })?;
    Ok(frame)
}

/// Every known cell's plane bounds: the frame of projections and series.
pub(super) fn whole_frame(src: &dyn Cells, axis: Axis) -> Result<Frame> {
    extent(src, axis)?.0.ok_or_else(empty_map)
}

/// The error of a picture of a map without known cells.
pub(super) fn empty_map() -> Error {
    Error::Invalid {
        what: "render",
        reason: "the map is empty: it has no known cells to draw".into(),
    }
}

/// Lowest and highest cell layer along an axis of the known cells.
pub(super) type Layers = Option<(i32, i32)>;

/// In one pass: every known cell's plane bounds seen along `axis`, and the
/// lowest and highest cell layer along it of the known cells.
pub(super) fn extent(src: &dyn Cells, axis: Axis) -> Result<(Option<Frame>, Layers)> {
    let (mut frame, mut range): (Option<Frame>, Layers) = (None, None);
    let a = axis.index();
    let mut add = |lo: [i32; 3], hi: [i32; 3]| {
        let (l, h) = (plane_of(axis, lo), plane_of(axis, hi));
        let here = Frame {
            lo: [l[0] as i64, l[1] as i64],
            hi: [h[0] as i64, h[1] as i64],
        };
        frame = Some(frame.map_or(here, |f| f.union(here)));
        range = Some(range.map_or((lo[a], hi[a]), |(x, y)| (x.min(lo[a]), y.max(hi[a]))));
    };
    src.known(&mut |part| {
        match part {
            KnownPart::Box(b) => add(b.lo, b.hi),
            KnownPart::Map(m) => view::cells(m, axis, None).for_each(|c| add(c.c, c.c)),
        }
        Ok(())
    })?;
    Ok((frame, range))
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
    src: &dyn Cells,
    opts: &RenderOptions,
    axis: Axis,
    layer: i32,
    frame: Frame,
) -> Result<Grid> {
    let (w, h) = frame.size(opts)?;
    let mut image = RgbImage::from_pixel(w, h, unknown_colour(opts.style));
    src.parts(Some((axis, layer)), &mut |part| {
        for c in view::cells(part, axis, Some(layer)) {
            let (px, py) = frame.pixel(plane_of(axis, c.c));
            image.put_pixel(px, py, colour(reading(part, opts, &c), opts.style));
        }
        Ok(())
    })?;
    Ok(Grid {
        image,
        frame,
        axis,
        key: annotate::Key::of_style(opts.style),
    })
}

/// No cell in [`fold_columns`]' result (no rank reaches it).
const NO_CELL: u64 = u64::MAX;
/// The low 63 bits of a rank.
const LOW: u64 = u64::MAX >> 1;

/// For every pixel of `frame`, the highest rank along `axis` of its cells,
/// or [`NO_CELL`]. A rank is a flag (the top bit) and 63 bits below it;
/// equal ranks draw the same colour, so which cell of equals wins does not
/// matter, and the parts can come in any order. Eight bytes a pixel.
fn fold_columns(
    src: &dyn Cells,
    axis: Axis,
    frame: Frame,
    (w, h): (u32, u32),
    rank: impl Fn(&Map, &CellRef) -> Option<u64>,
) -> Result<Vec<u64>> {
    let mut best = crate::limits::try_filled(w as usize * h as usize, NO_CELL, "picture's pixels")?;
    src.parts(None, &mut |part| {
        for c in view::cells(part, axis, None) {
            let Some(r) = rank(part, &c) else { continue };
            let (px, py) = frame.pixel(plane_of(axis, c.c));
            let slot = &mut best[py as usize * w as usize + px as usize];
            if *slot == NO_CELL || r > *slot {
                *slot = r;
            }
        }
        Ok(())
    })?;
    Ok(best)
}

/// A reading as a rank: occupied first, then the probability (in [0, 1],
/// whose bits order as its values do).
fn reading_rank(r: Reading) -> u64 {
    (r.occupied as u64) << 63 | (r.p.to_bits() & LOW)
}

fn rank_reading(b: u64) -> Option<Reading> {
    (b != NO_CELL).then(|| Reading {
        p: f64::from_bits(b & LOW),
        occupied: b >> 63 == 1,
    })
}

pub(super) fn project_grid(
    src: &dyn Cells,
    opts: &RenderOptions,
    axis: Axis,
    frame: Frame,
) -> Result<Grid> {
    let (w, h) = frame.size(opts)?;
    // Occupied first, then the probability: "occupied wins" even where the
    // estimate's threshold and its probability could disagree.
    let best = fold_columns(src, axis, frame, (w, h), |part, c| {
        reading(part, opts, c).map(reading_rank)
    })?;
    let image = RgbImage::from_fn(w, h, |x, y| {
        colour(rank_reading(best[(y * w + x) as usize]), opts.style)
    });
    Ok(Grid {
        image,
        frame,
        axis,
        key: annotate::Key::of_style(opts.style),
    })
}

pub(super) fn heightmap_grid(src: &dyn Cells, opts: &RenderOptions, frame: Frame) -> Result<Grid> {
    let (w, h) = frame.size(opts)?;
    // A column's top occupied cell, else any known cell (free, nothing
    // occupied); cells the estimator has no value for are not known.
    let height = |z: i32| (z as i64 - i32::MIN as i64) as u64;
    let best = fold_columns(src, Axis::Z, frame, (w, h), |part, c| {
        reading(part, opts, c).map(|r| {
            let z = if r.occupied {
                height(c.c[2])
            } else {
                height(0)
            };
            (r.occupied as u64) << 63 | z
        })
    })?;
    let top = |b: u64| {
        (b != NO_CELL && b >> 63 == 1).then(|| ((b & LOW) as i64 + i32::MIN as i64) as i32)
    };
    let (lo, hi) = best
        .iter()
        .filter_map(|&b| top(b))
        .fold((i32::MAX, i32::MIN), |(a, b), z| (a.min(z), b.max(z)));
    let t = |z: i32| {
        if hi > lo {
            (z - lo) as f64 / (hi - lo) as f64
        } else {
            0.5
        }
    };
    let image = RgbImage::from_fn(w, h, |x, y| {
        let b = best[(y * w + x) as usize];
        match (b != NO_CELL, top(b)) {
            (_, Some(z)) => colormap::viridis(t(z)),
            (true, None) => colormap::HEIGHT_FREE,
            (false, None) => colormap::PROBABILITY_UNKNOWN,
        }
    });
    let r = src.config().resolution;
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
