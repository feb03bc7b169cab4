//! The band under a map picture that explains it: the resolution and the
//! picture's axes, a caption (what is shown), a scale bar in metres and a
//! colour key (a colour bar for probability and height pictures, swatches
//! for map_server greys).
//!
//! The band is white, drawn below the map part; when its contents are wider
//! than the map the image grows to the right (white as well). The map's
//! pixels are never drawn over.

use super::colormap;
use super::plot::{self, draw_text, text_width, BLACK, WHITE};
use super::view::Axis;
use super::Style;
use crate::map::estimate::Estimate;
use image::{Rgb, RgbImage};

/// Space around and between the band's rows, in pixels.
const PAD: u32 = 6;
/// Height of a text row (8-pixel glyphs plus spacing).
const LINE: u32 = 14;
/// Thickness of the scale bar.
pub const BAR_HEIGHT: u32 = 4;
/// Size of a colour bar (at band scale 1).
pub const RAMP_WIDTH: u32 = 128;
/// Height of a colour bar (at band scale 1).
pub const RAMP_HEIGHT: u32 = 10;
/// Edge of a colour swatch, its 1-pixel black border included.
const SWATCH: u32 = 10;
/// The scale bar is at most this long, or a quarter of the map, if longer.
const BAR_TARGET: u32 = 60;

/// What the colour key explains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Key {
    /// Occupied, free and unknown greys.
    MapServer,
    /// A colour bar from P = 0 to 1, and the unknown colour.
    Probability,
    /// A colour bar over the height range (metres) of the top occupied
    /// voxels (None when no column has one), plus the colours of columns
    /// with nothing occupied and of unknown columns.
    /// A height colour bar.
    Height {
        /// Lowest and highest top (metres).
        range: Option<(f64, f64)>,
    },
}

impl Key {
    /// The key of a cell style.
    pub fn of_style(style: Style) -> Key {
        match style {
            Style::MapServer => Key::MapServer,
            Style::Probability => Key::Probability,
        }
    }
}

/// A rectangle of pixels: left, top, width, height.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width (pixels).
    pub w: u32,
    /// Height (pixels).
    pub h: u32,
}

/// Where the overlays were drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// First row of the band (the map part's height).
    pub band_top: u32,
    /// The band's enlargement ([`band_scale`]).
    pub scale: u32,
    /// The scale bar (black, `BAR_HEIGHT` rows) and the metres it stands for.
    pub scale_bar: Rect,
    /// The length the scale bar stands for (metres).
    pub scale_metres: f64,
    /// The colour bar: column k has the ramp colour at k / (w - 1).
    pub colour_bar: Option<Rect>,
}

/// The first text row: cell size, the picture's axes and the estimator.
pub fn describe_resolution(resolution: f64, right: Axis, up: Axis, est: Estimate) -> String {
    let mut s = format!("{resolution} m/cell, +{right} right, +{up} up");
    if est != Estimate::LogOdds {
        s += &format!(", estimate {}", est.name());
    }
    s
}

/// The scale bar for a map part `map_width` pixels wide: the longest
/// 1, 2 or 5 x 10^k metres that fits in max(60 px, a quarter of the map),
/// and its length in pixels, `round(metres / resolution)` (at least 1).
pub fn scale_bar(resolution: f64, map_width: u32) -> (f64, u32) {
    let target = BAR_TARGET.max(map_width / 4) as f64 * resolution;
    let mag = 10f64.powf(target.log10().floor());
    let metres = [5.0, 2.0, 1.0]
        .iter()
        .map(|m| m * mag)
        .find(|m| *m <= target * (1.0 + 1e-9))
        .unwrap_or(mag);
    let px = ((metres / resolution).round() as u32).max(1);
    (metres, px)
}

/// "2 m", "0.5 m": as many decimals as the length needs.
fn metres_label(m: f64) -> String {
    format!("{} m", plot::format_tick(m, m))
}

/// One piece of a key row, left to right.
enum Item {
    Text(String),
    /// A colour bar.
    Ramp,
    Swatch(Rgb<u8>),
    Gap,
}

impl Item {
    /// Width at band scale `k`.
    fn width(&self, k: u32) -> u32 {
        match self {
            Item::Text(s) => text_width(s, k),
            Item::Ramp => RAMP_WIDTH * k,
            Item::Swatch(_) => SWATCH * k,
            Item::Gap => 4 * k,
        }
    }
}

/// How many times the band's text and keys are enlarged: 1 up to a map
/// 1599 pixels wide, then one more per 800 pixels, at most 4, so the band
/// stays readable when a wide picture is shown shrunk to a screen.
pub fn band_scale(map_width: u32) -> u32 {
    (map_width / 800).clamp(1, 4)
}

fn key_items(key: &Key, resolution: f64) -> Vec<Item> {
    use Item::*;
    let t = |s: &str| Text(s.to_string());
    match *key {
        Key::MapServer => vec![
            Swatch(colormap::MAP_SERVER_OCCUPIED),
            Gap,
            t("occupied"),
            Gap,
            Gap,
            Swatch(colormap::MAP_SERVER_FREE),
            Gap,
            t("free"),
            Gap,
            Gap,
            Swatch(colormap::MAP_SERVER_UNKNOWN),
            Gap,
            t("unknown"),
        ],
        Key::Probability => vec![
            t("P(occupied) 0"),
            Gap,
            Ramp,
            Gap,
            t("1"),
            Gap,
            Gap,
            Swatch(colormap::PROBABILITY_UNKNOWN),
            Gap,
            t("unknown"),
        ],
        Key::Height { range } => {
            let mut v = match range {
                Some((lo, hi)) => vec![
                    t(&format!(
                        "top occupied z (m) {}",
                        plot::format_tick(lo, resolution)
                    )),
                    Gap,
                    Ramp,
                    Gap,
                    t(&plot::format_tick(hi, resolution)),
                ],
                None => vec![t("no occupied voxel")],
            };
            v.extend([
                Gap,
                Gap,
                Swatch(colormap::HEIGHT_FREE),
                Gap,
                t("none occupied"),
                Gap,
                Gap,
                Swatch(colormap::PROBABILITY_UNKNOWN),
                Gap,
                t("unknown"),
            ]);
            v
        }
    }
}

fn fill(img: &mut RgbImage, r: Rect, c: Rgb<u8>) {
    for y in r.y..(r.y + r.h).min(img.height()) {
        for x in r.x..(r.x + r.w).min(img.width()) {
            img.put_pixel(x, y, c);
        }
    }
}

/// The width of [`annotate`]'s picture of a map `map_width` pixels wide:
/// the map's, or the widest line of text, key or scale bar.
pub fn annotated_width(map_width: u32, resolution: f64, lines: &[String], key: &Key) -> u32 {
    let k = band_scale(map_width);
    let key_w: u32 = key_items(key, resolution).iter().map(|i| i.width(k)).sum();
    let (metres, bar_px) = scale_bar(resolution, map_width);
    let bar_w = bar_px + 6 * k + text_width(&metres_label(metres), k);
    let content = lines
        .iter()
        .map(|l| text_width(l, k))
        .chain([key_w, bar_w])
        .max()
        .unwrap_or(0);
    map_width.max(content + 2 * PAD * k)
}

/// The map part with the band under it, at least `min_width` wide (a
/// series of pictures shares one width).
pub fn annotate(
    map: &RgbImage,
    resolution: f64,
    lines: &[String],
    key: &Key,
    min_width: u32,
) -> (RgbImage, Layout) {
    let (mw, mh) = map.dimensions();
    let k = band_scale(mw);
    let (pad, line) = (PAD * k, LINE * k);
    let items = key_items(key, resolution);
    let (metres, bar_px) = scale_bar(resolution, mw);
    let label = metres_label(metres);
    let width = annotated_width(mw, resolution, lines, key).max(min_width);
    let text_top = mh + pad;
    let bar_top = text_top + lines.len() as u32 * line + 4 * k;
    let bar_h = BAR_HEIGHT * k;
    let key_top = bar_top + bar_h + 3 * k + pad;
    let height = key_top + RAMP_HEIGHT * k + pad;

    let mut img = RgbImage::from_pixel(width, height, WHITE);
    image::imageops::replace(&mut img, map, 0, 0);
    for (i, l) in lines.iter().enumerate() {
        let y = text_top + i as u32 * line;
        draw_text(&mut img, pad as i64, y as i64, l, k, BLACK);
    }

    let scale_bar = Rect {
        x: pad,
        y: bar_top,
        w: bar_px,
        h: bar_h,
    };
    draw_scale_bar(&mut img, scale_bar, &label, k);
    let colour_bar = draw_key(&mut img, &items, pad, key_top, k);
    let layout = Layout {
        band_top: mh,
        scale: k,
        scale_bar,
        scale_metres: metres,
        colour_bar,
    };
    (img, layout)
}

/// The scale bar at `bar`, its end ticks and its label, at band scale `k`.
fn draw_scale_bar(img: &mut RgbImage, bar: Rect, label: &str, k: u32) {
    fill(img, bar, BLACK);
    // End ticks stand out above and below the bar, inside its length.
    for x in [bar.x, bar.x + bar.w - 1] {
        let tick = Rect {
            x,
            y: bar.y - 3 * k,
            w: 1,
            h: bar.h + 6 * k,
        };
        fill(img, tick, BLACK);
    }
    let label_x = bar.x + bar.w + 6 * k;
    let label_y = bar.y as i64 + (bar.h as i64 - 8 * k as i64) / 2;
    draw_text(img, label_x as i64, label_y, label, k, BLACK);
}

/// The key's items left to right from column `x0`, row `key_top`; gives
/// where the colour bar went, if the key has one.
fn draw_key(img: &mut RgbImage, items: &[Item], x0: u32, key_top: u32, k: u32) -> Option<Rect> {
    let mut x = x0;
    let mut colour_bar = None;
    for item in items {
        match item {
            Item::Text(s) => {
                draw_text(img, x as i64, (key_top + k) as i64, s, k, BLACK);
            }
            Item::Ramp => {
                let r = Rect {
                    x,
                    y: key_top,
                    w: RAMP_WIDTH * k,
                    h: RAMP_HEIGHT * k,
                };
                for i in 0..r.w {
                    let c = colormap::viridis(i as f64 / (r.w - 1) as f64);
                    fill(
                        img,
                        Rect {
                            x: x + i,
                            w: 1,
                            ..r
                        },
                        c,
                    );
                }
                colour_bar = Some(r);
            }
            Item::Swatch(c) => {
                let (w, b) = (SWATCH * k, k);
                let outer = Rect {
                    x,
                    y: key_top,
                    w,
                    h: w,
                };
                fill(img, outer, BLACK);
                let inner = Rect {
                    x: x + b,
                    y: key_top + b,
                    w: w - 2 * b,
                    h: w - 2 * b,
                };
                fill(img, inner, *c);
            }
            Item::Gap => {}
        }
        x += item.width(k);
    }
    colour_bar
}
