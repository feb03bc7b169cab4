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
mod grid;
pub mod plot;
mod source;
pub(crate) mod view;
pub mod world_file;

pub use source::Cells;
pub use view::{layer_at, Axis, Slice, SliceRange, View};
use world_file::Placement;

use crate::config::{Dims, MapConfig};
use crate::error::{Error, Result};
use crate::map::estimate::{self, BetaPrior, Estimate};
use crate::map::Map;
use grid::{frame_of, heightmap_grid, project_grid, slice_grid, whole_frame, Grid};
use image::RgbImage;
use std::path::{Path, PathBuf};

/// Unknown cells drawn around the known ones, so the edge of the map is visible.
pub const MARGIN: u32 = 2;
/// Default pixel limit: 10^8 pixels is a 300 MB RGB image.
pub const DEFAULT_MAX_PIXELS: u64 = 100_000_000;
/// Limit that applies whatever `max_pixels` says: 2^31 pixels is a 6 GiB RGB
/// buffer, and beyond it a stray far-away cell would abort the process on
/// allocation instead of giving an error.
pub const ABSOLUTE_MAX_PIXELS: u64 = 1 << 31;

/// How cells are coloured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// ROS map_server trinary greys: occupied 0, free 254, unknown 205.
    MapServer,
    /// Occupancy probability on the viridis colour map; unknown dark grey.
    Probability,
}

/// What to draw and how.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// The cells' colours.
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
    /// The pixels.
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
        View::Auto => View::Slice(auto_slice(map).unwrap_or(Slice {
            axis: Axis::Z,
            at: 0.5 * map.config.resolution,
        })),
        v => v,
    }
}

fn auto_slice(src: &dyn Cells) -> Result<Slice> {
    let r = src.config().resolution;
    let z_slice = |layer: i32| Slice {
        axis: Axis::Z,
        at: (layer as f64 + 0.5) * r,
    };
    if src.config().dims == Dims::Two {
        return Ok(z_slice(0));
    }
    let mut layers = std::collections::BTreeSet::new();
    src.parts(None, &mut |part| {
        layers.extend(part.known_cells().map(|(c, _)| c[2]));
        Ok(())
    })?;
    let (Some(&lo), Some(&hi)) = (layers.first(), layers.last()) else {
        return Ok(z_slice(0));
    };
    let mid = (lo as i64 + hi as i64).div_euclid(2);
    let nearest = layers
        .iter()
        .copied()
        .min_by_key(|&l| ((l as i64 - mid).abs(), l))
        .unwrap_or(0);
    Ok(z_slice(nearest))
}

/// The picture `opts` asks for, with its annotations when they are on.
pub fn picture(map: &Map, opts: &RenderOptions) -> Result<Picture> {
    picture_of(map, opts)
}

/// [`picture`] of any [`Cells`]: of a tile store read a tile at a time
/// ([`crate::tiles::StoreTiles`]), the same picture as of its merged map,
/// holding only the picture and one tile.
pub fn picture_of(src: &dyn Cells, opts: &RenderOptions) -> Result<Picture> {
    check_estimate(src.config(), opts)?;
    let mut view = opts.view;
    let grid = match opts.view {
        View::Auto => {
            let s = auto_slice(src)?;
            view = View::Slice(s);
            slice_picture_grid(src, opts, s)?
        }
        View::Slice(s) => slice_picture_grid(src, opts, s)?,
        View::Project(axis) => project_grid(src, opts, axis, whole_frame(src, axis)?)?,
        View::HeightMap => heightmap_grid(src, opts, whole_frame(src, Axis::Z)?)?,
    };
    Ok(finish(src.config(), opts, view, grid, 0))
}

fn check_estimate(config: &MapConfig, opts: &RenderOptions) -> Result<()> {
    estimate::check(&Map::new(config.clone()), opts.estimate, opts.prior)
}

/// A single slice, framed by its own known cells.
fn slice_picture_grid(src: &dyn Cells, opts: &RenderOptions, s: Slice) -> Result<Grid> {
    let layer = view::layer_at(s.at, src.config().resolution, "slice")?;
    let frame = match frame_of(src, s.axis, Some(layer))? {
        Some(f) => f,
        None => return Err(empty_slice(src, s.axis, layer)?),
    };
    slice_grid(src, opts, s.axis, layer, frame)
}

/// Renders the picture's image.
pub fn render(map: &Map, opts: &RenderOptions) -> Result<RgbImage> {
    Ok(picture(map, opts)?.image)
}

/// One picture per slice position of `range`, handed to `each` with its
/// position in order
/// (so a long series is never all in memory), all with the same frame (the
/// bounding box of every known cell, seen along the axis): they line up,
/// and an empty slice is an all-unknown picture rather than an error.
/// Returns the positions outside the map's known layers (drawn unknown);
/// a series with none inside is an error.
pub fn slices(
    map: &Map,
    opts: &RenderOptions,
    range: &SliceRange,
    each: impl FnMut(f64, Picture) -> Result<()>,
) -> Result<Vec<f64>> {
    slices_of(map, opts, range, each)
}

/// [`slices`] of any [`Cells`]: of a tile store, each slice reads the
/// tiles that cross it, one at a time.
pub fn slices_of(
    src: &dyn Cells,
    opts: &RenderOptions,
    range: &SliceRange,
    mut each: impl FnMut(f64, Picture) -> Result<()>,
) -> Result<Vec<f64>> {
    check_estimate(src.config(), opts)?;
    let r = src.config().resolution;
    if range.step < r * (1.0 - 1e-9) {
        return Err(Error::Invalid {
            what: "slices",
            reason: format!(
                "the step {} m is finer than the map's {r} m cells: slices would repeat",
                range.step
            ),
        });
    }
    let (frame, known) = grid::extent(src, range.axis)?;
    let frame = frame.ok_or_else(grid::empty_map)?;
    let (mut width, mut outside) = (0, Vec::new());
    for at in range.positions() {
        let layer = view::layer_at(at, r, "slices")?;
        if known.is_none_or(|(a, b)| layer < a || layer > b) {
            outside.push(at);
        }
        let view = View::Slice(Slice {
            axis: range.axis,
            at,
        });
        if opts.annotations {
            // One width for the series: the widest caption's.
            let (right, up) = range.axis.plane();
            let lines = [
                annotate::describe_resolution(r, right, up, opts.estimate),
                caption(view, r),
            ];
            let key = annotate::Key::of_style(opts.style);
            let map_w = frame.size(opts)?.0;
            width = width.max(annotate::annotated_width(map_w, r, &lines, &key));
        }
    }
    // A series that misses the map is a mistake, as --slice z=100 is; one
    // that runs past it draws those slices unknown and says which.
    let positions = range.positions();
    if outside.len() == positions.len() {
        let layer = view::layer_at(positions[0], r, "slices")?;
        return Err(empty_slice_in(r, range.axis, layer, known));
    }
    for at in positions {
        let layer = view::layer_at(at, r, "slices")?;
        let grid = slice_grid(src, opts, range.axis, layer, frame)?;
        let view = View::Slice(Slice {
            axis: range.axis,
            at,
        });
        each(at, finish(src.config(), opts, view, grid, width))?;
    }
    Ok(outside)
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

/// Caption, placement and annotations of a drawn grid.
/// `min_width`: the picture's least width in pixels (0: as drawn).
fn finish(
    config: &MapConfig,
    opts: &RenderOptions,
    view: View,
    grid: Grid,
    min_width: u32,
) -> Picture {
    let r = config.resolution;
    // A 2D map's only layer is the map itself, not a slice of it.
    let whole_2d = config.dims == Dims::Two
        && matches!(view, View::Slice(s) if s.axis == Axis::Z && s.at >= 0.0 && s.at < r);
    let caption = if whole_2d {
        "2D map".to_string()
    } else {
        caption(view, r)
    };
    let map_size = grid.image.dimensions();
    let m = MARGIN as i64;
    let (right, up) = grid.axis.plane();
    let (image, layout) = if opts.annotations {
        let lines = [
            annotate::describe_resolution(r, right, up, opts.estimate),
            caption.clone(),
        ];
        let (img, layout) = annotate::annotate(&grid.image, r, &lines, &grid.key, min_width);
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

/// The error for a slice without known cells, naming the layers that have
/// some (which reads `src` once more).
fn empty_slice(src: &dyn Cells, axis: Axis, layer: i32) -> Result<Error> {
    let (_, known) = grid::extent(src, axis)?;
    Ok(empty_slice_in(src.config().resolution, axis, layer, known))
}

/// The error for a slice without known cells, given the layers that have
/// some along `axis` (None: the map is empty).
fn empty_slice_in(r: f64, axis: Axis, layer: i32, known: Option<(i32, i32)>) -> Error {
    let here = format!(
        "map has no known cells in layer {axis}={layer} ({:.4} to {:.4} m)",
        layer as f64 * r,
        (layer as f64 + 1.0) * r
    );
    let reason = match known {
        Some((a, b)) => format!(
            "{here}; its known cells are in layers {a} to {b} ({:.4} to {:.4} m): \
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

impl crate::choice::Choice for Style {
    const VALUES: &'static [crate::choice::Named<Self>] = &[
        crate::choice::aka(
            Style::MapServer,
            "map-server",
            &["map_server"],
            "ROS map_server trinary greys: occupied 0, free 254, unknown 205",
        ),
        crate::choice::named(
            Style::Probability,
            "probability",
            "Occupancy probability on the viridis colour map; unknown dark grey",
        ),
    ];
}
