//! Pictures of maps, one pixel per cell: a slice across any axis, a series
//! of slices, a projection along an axis, or a height map (see [`View`]),
//! with a band under the map that explains it (resolution, what is shown, a
//! scale bar in metres and a colour key; see [`annotate`]).
//!
//! The map part of a picture covers the bounding box of the shown cells plus
//! a [`MARGIN`] of unknown cells on every side, "right" and "up" as
//! [`Axis::plane`] says (for a z slice +x right, +y up; row 0 is the largest
//! y, as ROS map_server images are). It is the top-left part of the image;
//! annotations only add rows below it (and columns to its right when the
//! text is wider than the map), so a cell is at the same pixel with or
//! without them.
//!
//! A 2D map, or a 3D map with [`View::Auto`], shows the layer that
//! [`chosen_view`] picks: layer 0 of a 2D map, and for a 3D map the known
//! layer nearest the middle of the known heights (the picture's caption
//! says which). When a chosen slice is empty the error says which layers do
//! hold cells, so picking another is one step.

pub mod annotate;
pub mod colormap;
pub mod plot;
pub mod view;
pub mod world_file;

pub use view::{Axis, Slice, SliceRange, View};
pub use world_file::{Placement, WorldFile};

use crate::config::Dims;
use crate::error::{Error, Result};
use crate::estimate::{self, BetaPrior, Estimate};
use crate::fixed;
use crate::map::{CellState, Map};
use image::{Rgb, RgbImage};
use std::path::{Path, PathBuf};
use view::CellRef;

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
    /// What the picture shows.
    pub view: View,
    /// Largest map part, in pixels, that `render` will allocate (capped at
    /// [`ABSOLUTE_MAX_PIXELS`]).
    pub max_pixels: u64,
    /// What to read out of each cell (log-odds, or a counting estimator).
    pub estimate: Estimate,
    /// Prior of the Beta-posterior estimators.
    pub prior: BetaPrior,
    /// Draw the band under the map (resolution, caption, scale bar, colour
    /// key). Without it the picture is the cells alone.
    pub annotations: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            style: Style::MapServer,
            view: View::Auto,
            max_pixels: DEFAULT_MAX_PIXELS,
            estimate: Estimate::LogOdds,
            prior: BetaPrior::default(),
            annotations: true,
        }
    }
}

/// A rendered picture and what is needed to explain and place it.
#[derive(Clone, Debug)]
pub struct Picture {
    pub image: RgbImage,
    /// The view actually drawn ([`View::Auto`] resolved).
    pub view: View,
    /// What the picture shows, in words: `slice z=1.20..1.25 m (layer 24)`.
    pub caption: String,
    /// Width and height of the map part (the image's top-left corner).
    pub map_size: (u32, u32),
    /// Where the image lies in the world (for world files).
    pub placement: Placement,
    /// Where the overlays were drawn; None without annotations.
    pub layout: Option<annotate::Layout>,
}

/// The cell layer of a horizontal slice at `z` metres; None = layer 0 (the
/// layer a 2D map has). For writers that take one horizontal layer.
pub fn layer_of(map: &Map, z: Option<f64>) -> Result<i32> {
    match z {
        None => Ok(0),
        Some(z) => view::layer_at(z, map.config.resolution, "slice_z"),
    }
}

/// The view [`View::Auto`] stands for: layer 0 of a 2D map; for a 3D map the
/// known z layer nearest the middle of the lowest and highest known layers
/// (the lower one on a tie), so the default picture of a room cuts its walls
/// rather than its floor. Other views are returned as they are.
pub fn chosen_view(map: &Map, view: View) -> View {
    match view {
        View::Auto => View::Slice(auto_slice(map)),
        v => v,
    }
}

fn auto_slice(map: &Map) -> Slice {
    let r = map.config.resolution;
    let z_slice = |layer: i32| Slice {
        axis: Axis::Z,
        at: (layer as f64 + 0.5) * r,
    };
    if map.config.dims == Dims::Two {
        return z_slice(0);
    }
    let layers: std::collections::BTreeSet<i32> = map.known_cells().map(|(c, _)| c[2]).collect();
    let (Some(&lo), Some(&hi)) = (layers.first(), layers.last()) else {
        return z_slice(0);
    };
    let mid = (lo as i64 + hi as i64).div_euclid(2);
    let nearest = layers
        .iter()
        .copied()
        .min_by_key(|&l| ((l as i64 - mid).abs(), l))
        .unwrap_or(0);
    z_slice(nearest)
}

/// The picture `opts` asks for, with its annotations when they are on.
pub fn picture(map: &Map, opts: &RenderOptions) -> Result<Picture> {
    estimate::check(map, opts.estimate, opts.prior)?;
    let view = chosen_view(map, opts.view);
    let grid = match view {
        View::Auto => slice_picture_grid(map, opts, auto_slice(map))?,
        View::Slice(s) => slice_picture_grid(map, opts, s)?,
        View::Project(axis) => project_grid(map, opts, axis, whole_frame(map, axis)?)?,
        View::HeightMap => heightmap_grid(map, opts, whole_frame(map, Axis::Z)?)?,
    };
    Ok(finish(map, opts, view, grid))
}

/// A single slice, framed by its own known cells.
fn slice_picture_grid(map: &Map, opts: &RenderOptions, s: Slice) -> Result<Grid> {
    let layer = view::layer_at(s.at, map.config.resolution, "slice")?;
    let frame = Frame::around(view::cells(map, s.axis, Some(layer)).map(|c| plane_of(s.axis, c.c)))
        .ok_or_else(|| empty_slice(map, s.axis, layer))?;
    slice_grid(map, opts, s.axis, layer, frame)
}

/// Renders the picture's image.
pub fn render(map: &Map, opts: &RenderOptions) -> Result<RgbImage> {
    Ok(picture(map, opts)?.image)
}

/// One picture per slice position of `range`, all with the same frame (the
/// bounding box of every known cell, seen along the axis), so they line up
/// and an empty slice is an all-unknown picture rather than an error.
pub fn slices(map: &Map, opts: &RenderOptions, range: &SliceRange) -> Result<Vec<Picture>> {
    estimate::check(map, opts.estimate, opts.prior)?;
    let r = map.config.resolution;
    if range.step < r * (1.0 - 1e-9) {
        return Err(Error::Invalid {
            what: "slices",
            reason: format!(
                "the step {} m is finer than the map's {r} m cells: slices would repeat",
                range.step
            ),
        });
    }
    let frame = whole_frame(map, range.axis)?;
    range
        .positions()
        .into_iter()
        .map(|at| {
            let layer = view::layer_at(at, r, "slices")?;
            let grid = slice_grid(map, opts, range.axis, layer, frame)?;
            let view = View::Slice(Slice {
                axis: range.axis,
                at,
            });
            Ok(finish(map, opts, view, grid))
        })
        .collect()
}

/// The file of the slice at `at` in a series written to `out`:
/// `OUT-z1.20.png` beside `out` (its stem, the axis, the position with
/// `decimals` decimals, its extension).
pub fn slice_path(out: &Path, axis: Axis, at: f64, decimals: usize) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = out
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_else(|| "png".into());
    // "-0.00" names the same slice as "0.00".
    let at = if at.abs() < 0.5 * 10f64.powi(-(decimals as i32)) {
        0.0
    } else {
        at
    };
    out.with_file_name(format!("{stem}-{axis}{at:.decimals$}.{ext}"))
}

/// Writes a picture as PNG atomically.
pub fn write_picture(pic: &Picture, path: &Path) -> Result<()> {
    plot::write_png(&pic.image, path)
}

/// Renders and writes a PNG atomically; returns (width, height).
pub fn render_png(map: &Map, opts: &RenderOptions, path: &Path) -> Result<(u32, u32)> {
    let pic = picture(map, opts)?;
    write_picture(&pic, path)?;
    Ok(pic.image.dimensions())
}

/// (right, up) cell coordinates of a cell seen along `axis`.
fn plane_of(axis: Axis, c: [i32; 3]) -> [i32; 2] {
    let (u, v) = axis.plane();
    [c[u.index()], c[v.index()]]
}

/// The cells shown, in plane coordinates: inclusive bounds, without margin.
#[derive(Clone, Copy, Debug)]
struct Frame {
    lo: [i64; 2],
    hi: [i64; 2],
}

impl Frame {
    fn around(cells: impl Iterator<Item = [i32; 2]>) -> Option<Frame> {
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
    fn size(&self, opts: &RenderOptions) -> Result<(u32, u32)> {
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
    fn pixel(&self, p: [i32; 2]) -> (u32, u32) {
        let m = MARGIN as i64;
        (
            (p[0] as i64 - self.lo[0] + m) as u32,
            (self.hi[1] + m - p[1] as i64) as u32,
        )
    }
}

/// Every known cell's plane bounds: the frame of projections and series.
fn whole_frame(map: &Map, axis: Axis) -> Result<Frame> {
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
struct Grid {
    image: RgbImage,
    frame: Frame,
    axis: Axis,
    key: annotate::Key,
}

fn slice_grid(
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
    let mut best = vec![NO_CELL; w as usize * h as usize];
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

fn project_grid(map: &Map, opts: &RenderOptions, axis: Axis, frame: Frame) -> Result<Grid> {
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

fn heightmap_grid(map: &Map, opts: &RenderOptions, frame: Frame) -> Result<Grid> {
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

/// Caption, placement and annotations of a drawn grid.
fn finish(map: &Map, opts: &RenderOptions, view: View, grid: Grid) -> Picture {
    let r = map.config.resolution;
    let caption = caption(view, r);
    let map_size = grid.image.dimensions();
    let m = MARGIN as i64;
    let (right, up) = grid.axis.plane();
    let (image, layout) = if opts.annotations {
        let lines = [
            annotate::describe_resolution(r, right, up, opts.estimate),
            caption.clone(),
        ];
        let (img, layout) = annotate::annotate(&grid.image, r, &lines, &grid.key);
        (img, Some(layout))
    } else {
        (grid.image, None)
    };
    let placement = Placement {
        resolution: r,
        right,
        up,
        left: (grid.frame.lo[0] - m) as f64 * r,
        top: (grid.frame.hi[1] + m + 1) as f64 * r,
        width: image.width(),
        height: image.height(),
        caption: caption.clone(),
        map_server_greys: opts.style == Style::MapServer && !matches!(view, View::HeightMap),
    };
    Picture {
        image,
        view,
        caption,
        map_size,
        placement,
        layout,
    }
}

/// What a view shows, in words, with the cell layer of a slice.
pub fn caption(view: View, resolution: f64) -> String {
    let r = resolution;
    match view {
        View::Auto => "layer 0".into(),
        View::Slice(s) => match view::layer_at(s.at, r, "slice") {
            Ok(l) => format!(
                "slice {}={}..{} m (layer {l})",
                s.axis,
                plot::format_tick(l as f64 * r, r),
                plot::format_tick((l as f64 + 1.0) * r, r)
            ),
            Err(_) => format!("slice {}={} m", s.axis, s.at),
        },
        View::Project(a) => format!("projection along {a}: the most occupied cell of each column"),
        View::HeightMap => "height map: top occupied voxel of each z column".into(),
    }
}

/// The error for a slice without known cells, naming the layers that have some.
fn empty_slice(map: &Map, axis: Axis, layer: i32) -> Error {
    let r = map.config.resolution;
    let here = format!(
        "map has no known cells in layer {axis}={layer} ({:.4} to {:.4} m)",
        layer as f64 * r,
        (layer as f64 + 1.0) * r
    );
    let reason = match view::known_range(map, axis) {
        Some((a, b)) => format!(
            "{here}; its known cells are in layers {axis}={a}..={b} ({:.4} to {:.4} m): \
             pick one with --slice {axis}=M (metres)",
            a as f64 * r,
            (b as f64 + 1.0) * r
        ),
        None => format!("{here}: the map is empty"),
    };
    Error::Invalid {
        what: "render slice",
        reason,
    }
}
