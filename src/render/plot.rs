// Long: text, lines and the legend share the pixel helpers; splitting them would only add imports.
//! Small line plots drawn straight into an [`RgbImage`]: a frame, "nice"
//! ticks with labels, axis labels, a title and a legend. Enough for the
//! teaching pictures (`one_d`), without a plotting library.
//!
//! Text uses the public-domain 8x8 bitmap glyphs of the `font8x8` crate
//! (ASCII plus Greek, so σ and μ can be written), scaled by whole pixels.
//! A bitmap font needs no font file, no rasteriser and no anti-aliasing, and
//! the crate has no dependencies: it builds in about a second, where
//! `plotters` with a TrueType back end would add dozens of crates.

use crate::error::{Error, Result};
use image::{Rgb, RgbImage};
use std::path::Path;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeriesKind {
    /// A solid polyline through the points, 2 px wide.
    Line,
    /// A dashed polyline, 2 px wide.
    Dashed,
    /// A vertical line at the x of every point (its y is ignored), 1 px wide.
    VerticalLines,
    /// A dashed vertical line at the x of every point.
    DashedVerticalLines,
}

/// One data series of a plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Shown in the legend; an empty label keeps the series out of it.
    pub label: String,
    /// Its colour.
    pub colour: Rgb<u8>,
    /// How it is drawn.
    pub kind: SeriesKind,
    /// (x, y) in data units. A non-finite point breaks a polyline.
    pub points: Vec<[f64; 2]>,
}

/// A plot: data ranges, labels and series. [`Plot::draw`] renders it.
#[derive(Clone, Debug, PartialEq)]
pub struct Plot {
    /// Picture width (pixels).
    pub width: u32,
    /// Picture height (pixels).
    pub height: u32,
    /// Title, above the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// Data range shown along x, [min, max] with min < max.
    pub x_range: [f64; 2],
    /// Data range shown along y, [min, max] with min < max.
    pub y_range: [f64; 2],
    /// The data, drawn in order.
    pub series: Vec<Series>,
}

/// Pixels from the image edge to the plot area: left, right, top, bottom.
/// Left holds tick labels and the rotated y label; bottom the tick labels and
/// the x label; top the title.
pub const MARGINS: [u32; 4] = [72, 24, 44, 56];
/// Default picture size.
pub const DEFAULT_SIZE: [u32; 2] = [800, 500];

/// Background.
pub const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
/// Frame and ticks.
pub const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
const GRID: Rgb<u8> = Rgb([225, 225, 225]);
const TEXT: Rgb<u8> = Rgb([20, 20, 20]);

/// Glyph edge in font pixels.
const GLYPH: u32 = 8;

impl Plot {
    /// An empty 800 x 500 plot over [0, 1] x [0, 1].
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Plot {
        Plot {
            width: DEFAULT_SIZE[0],
            height: DEFAULT_SIZE[1],
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_range: [0.0, 1.0],
            y_range: [0.0, 1.0],
            series: Vec::new(),
        }
    }

    /// The plot area in pixels: (left, top, width, height).
    pub fn area(&self) -> (u32, u32, u32, u32) {
        let [l, r, t, b] = MARGINS;
        let w = self.width.saturating_sub(l + r).max(1);
        let h = self.height.saturating_sub(t + b).max(1);
        (l, t, w, h)
    }

    /// Width of the plot area in pixels: more data columns than this cannot
    /// all be told apart.
    pub fn area_width(&self) -> u32 {
        self.area().2
    }

    /// Pixel (x, y) of a data point; may lie outside the area.
    fn to_pixel(&self, p: [f64; 2]) -> (f64, f64) {
        let (l, t, w, h) = self.area();
        let [x0, x1] = self.x_range;
        let [y0, y1] = self.y_range;
        let px = l as f64 + (p[0] - x0) / (x1 - x0) * (w - 1) as f64;
        let py = t as f64 + (y1 - p[1]) / (y1 - y0) * (h - 1) as f64;
        (px, py)
    }

    /// Renders the plot. Ranges that are empty or not finite are widened to
    /// [v - 0.5, v + 0.5] (or [0, 1]) so drawing never divides by zero.
    pub fn draw(&self) -> RgbImage {
        let mut p = self.clone();
        p.x_range = usable_range(p.x_range);
        p.y_range = usable_range(p.y_range);
        let mut img = RgbImage::from_pixel(p.width.max(1), p.height.max(1), WHITE);
        let (l, t, w, h) = p.area();
        let clip = Clip {
            x0: l as i64,
            y0: t as i64,
            x1: (l + w - 1) as i64,
            y1: (t + h - 1) as i64,
        };
        // Grid and ticks.
        let xt = nice_ticks(p.x_range[0], p.x_range[1], (w / 80).max(2) as usize);
        let yt = nice_ticks(p.y_range[0], p.y_range[1], (h / 50).max(2) as usize);
        for &v in &xt.values {
            let (px, _) = p.to_pixel([v, 0.0]);
            let px = px.round() as i64;
            vline(&mut img, px, clip.y0, clip.y1, GRID, &clip, false);
            vline(&mut img, px, clip.y1 + 1, clip.y1 + 5, BLACK, &FULL, false);
            let s = format_tick(v, xt.step);
            let tw = text_width(&s, 1) as i64;
            draw_text(&mut img, px - tw / 2, clip.y1 + 9, &s, 1, TEXT);
        }
        for &v in &yt.values {
            let (_, py) = p.to_pixel([0.0, v]);
            let py = py.round() as i64;
            hline(&mut img, clip.x0, clip.x1, py, GRID, &clip);
            hline(&mut img, clip.x0 - 5, clip.x0 - 1, py, BLACK, &FULL);
            let s = format_tick(v, yt.step);
            let tw = text_width(&s, 1) as i64;
            draw_text(&mut img, clip.x0 - 8 - tw, py - 4, &s, 1, TEXT);
        }
        // Data.
        for s in &p.series {
            match s.kind {
                SeriesKind::Line | SeriesKind::Dashed => {
                    let dashed = s.kind == SeriesKind::Dashed;
                    let mut prev: Option<(f64, f64)> = None;
                    // The dash pattern runs on across segments: a staircase
                    // of short steps would otherwise restart it every step.
                    let mut phase = 0i64;
                    for &pt in &s.points {
                        if !(pt[0].is_finite() && pt[1].is_finite()) {
                            prev = None;
                            continue;
                        }
                        let q = p.to_pixel(pt);
                        if let Some(a) = prev {
                            line(
                                &mut img,
                                a,
                                q,
                                s.colour,
                                &clip,
                                dashed.then_some(&mut phase),
                            );
                        }
                        prev = Some(q);
                    }
                    if let (1, Some(a)) = (s.points.len(), prev) {
                        line(&mut img, a, a, s.colour, &clip, None);
                    }
                }
                SeriesKind::VerticalLines | SeriesKind::DashedVerticalLines => {
                    let dashed = s.kind == SeriesKind::DashedVerticalLines;
                    for pt in s.points.iter().filter(|q| q[0].is_finite()) {
                        let (px, _) = p.to_pixel(*pt);
                        vline(
                            &mut img,
                            px.round() as i64,
                            clip.y0,
                            clip.y1,
                            s.colour,
                            &clip,
                            dashed,
                        );
                    }
                }
            }
        }
        // Frame over the data, so curves at 0 and 1 do not hide it.
        hline(&mut img, clip.x0, clip.x1, clip.y0, BLACK, &FULL);
        hline(&mut img, clip.x0, clip.x1, clip.y1, BLACK, &FULL);
        vline(&mut img, clip.x0, clip.y0, clip.y1, BLACK, &FULL, false);
        vline(&mut img, clip.x1, clip.y0, clip.y1, BLACK, &FULL, false);
        // Labels.
        let tw = text_width(&p.title, 2) as i64;
        draw_text(&mut img, (p.width as i64 - tw) / 2, 12, &p.title, 2, TEXT);
        let xw = text_width(&p.x_label, 1) as i64;
        let xc = clip.x0 + (clip.x1 - clip.x0 - xw) / 2;
        draw_text(&mut img, xc, clip.y1 + 30, &p.x_label, 1, TEXT);
        let yw = text_width(&p.y_label, 1) as i64;
        let yc = clip.y0 + (clip.y1 - clip.y0 + yw) / 2;
        draw_text_up(&mut img, 14, yc, &p.y_label, 1, TEXT);
        legend(&mut img, &p.series, &clip);
        img
    }
}

/// The plot area, or the whole image, as inclusive pixel bounds.
struct Clip {
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
}

const FULL: Clip = Clip {
    x0: i64::MIN,
    y0: i64::MIN,
    x1: i64::MAX,
    y1: i64::MAX,
};

fn usable_range(r: [f64; 2]) -> [f64; 2] {
    let [a, b] = r;
    if a.is_finite() && b.is_finite() && a < b {
        [a, b]
    } else if a.is_finite() {
        [a - 0.5, a + 0.5]
    } else {
        [0.0, 1.0]
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>, clip: &Clip) {
    if x < clip.x0 || x > clip.x1 || y < clip.y0 || y > clip.y1 {
        return;
    }
    if x >= 0 && y >= 0 && (x as u64) < img.width() as u64 && (y as u64) < img.height() as u64 {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn hline(img: &mut RgbImage, x0: i64, x1: i64, y: i64, c: Rgb<u8>, clip: &Clip) {
    for x in x0.max(clip.x0)..=x1.min(clip.x1) {
        put(img, x, y, c, clip);
    }
}

fn vline(img: &mut RgbImage, x: i64, y0: i64, y1: i64, c: Rgb<u8>, clip: &Clip, dashed: bool) {
    for y in y0.max(clip.y0)..=y1.min(clip.y1) {
        if !dashed || (y - y0).rem_euclid(10) < 6 {
            put(img, x, y, c, clip);
        }
    }
}

/// A 2-px line from a to b (pixel coordinates); with a dash phase, dashed in
/// 6-on 4-off pixel steps counted from (and advancing) the phase.
/// Endpoints far outside the image are clamped first, so a point at 1e300
/// does not make the loop run forever.
fn line(
    img: &mut RgbImage,
    a: (f64, f64),
    b: (f64, f64),
    c: Rgb<u8>,
    clip: &Clip,
    mut dash: Option<&mut i64>,
) {
    let lim = 1e6;
    let (ax, ay) = (a.0.clamp(-lim, lim), a.1.clamp(-lim, lim));
    let (bx, by) = (b.0.clamp(-lim, lim), b.1.clamp(-lim, lim));
    let steps = (bx - ax).abs().max((by - ay).abs()).ceil().max(1.0) as i64;
    for i in 0..=steps {
        if let Some(phase) = dash.as_deref_mut() {
            // The last pixel of a segment is the first of the next one.
            let on = phase.rem_euclid(10) < 6;
            if i < steps {
                *phase += 1;
            }
            if !on {
                continue;
            }
        }
        let f = i as f64 / steps as f64;
        let x = (ax + (bx - ax) * f).round() as i64;
        let y = (ay + (by - ay) * f).round() as i64;
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            put(img, x + dx, y + dy, c, clip);
        }
    }
}

/// Legend on a white box in the corner of the plot area that hides the
/// fewest drawn data pixels (top-right first among equals), so it covers
/// the curves as little as it can.
fn legend(img: &mut RgbImage, series: &[Series], clip: &Clip) {
    let entries: Vec<&Series> = series.iter().filter(|s| !s.label.is_empty()).collect();
    if entries.is_empty() {
        return;
    }
    let swatch = 24i64;
    let row = 14i64;
    let text_w = entries
        .iter()
        .map(|s| text_width(&s.label, 1))
        .max()
        .unwrap_or(0) as i64;
    let w = 8 + swatch + 6 + text_w + 8;
    let h = 6 + row * entries.len() as i64 + 2;
    let (left, right) = (clip.x0 + 8, clip.x1 - 8 - w);
    let (top, bottom) = (clip.y0 + 8, clip.y1 - 8 - h);
    let covered = |x0: i64, y0: i64| -> usize {
        let mut n = 0;
        for y in y0.max(0)..=(y0 + h).min(img.height() as i64 - 1) {
            for x in x0.max(0)..=(x0 + w).min(img.width() as i64 - 1) {
                let p = *img.get_pixel(x as u32, y as u32);
                if p != WHITE && p != GRID {
                    n += 1;
                }
            }
        }
        n
    };
    let corners = [(right, top), (left, top), (right, bottom), (left, bottom)];
    let (x0, y0) = corners
        .iter()
        .copied()
        .min_by_key(|&(x, y)| covered(x, y))
        .unwrap_or((right, top));
    for y in y0..y0 + h {
        hline(img, x0, x0 + w, y, WHITE, clip);
    }
    hline(img, x0, x0 + w, y0, BLACK, clip);
    hline(img, x0, x0 + w, y0 + h, BLACK, clip);
    vline(img, x0, y0, y0 + h, BLACK, clip, false);
    vline(img, x0 + w, y0, y0 + h, BLACK, clip, false);
    for (i, s) in entries.iter().enumerate() {
        let y = y0 + 6 + row * i as i64 + 3;
        let dashed = matches!(s.kind, SeriesKind::Dashed | SeriesKind::DashedVerticalLines);
        let a = ((x0 + 8) as f64, y as f64);
        let b = ((x0 + 8 + swatch) as f64, y as f64);
        line(img, a, b, s.colour, clip, dashed.then_some(&mut 0));
        draw_text(img, x0 + 8 + swatch + 6, y - 3, &s.label, 1, TEXT);
    }
}

/// Tick positions: multiples of a "nice" step (1, 2 or 5 times a power of
/// ten) inside [lo, hi], at most about `max_ticks` of them.
#[derive(Clone, Debug, PartialEq)]
pub struct Ticks {
    /// Distance between ticks.
    pub step: f64,
    /// The ticks, ascending.
    pub values: Vec<f64>,
}

/// About `max_ticks` ticks at multiples of a nice step inside [lo, hi].
pub fn nice_ticks(lo: f64, hi: f64, max_ticks: usize) -> Ticks {
    let [lo, hi] = usable_range([lo, hi]);
    let raw = (hi - lo) / max_ticks.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let values = (first..=last).map(|k| k as f64 * step).collect();
    Ticks { step, values }
}

/// A tick label with as many decimals as the step needs ("0.25", "10").
pub fn format_tick(v: f64, step: f64) -> String {
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10() - 1e-9).ceil().max(0.0) as usize
    } else {
        2
    };
    let s = format!("{:.*}", decimals.min(12), v);
    // "-0.0" reads as a different number from "0.0".
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// Width in pixels of `text` at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    text.chars().count() as u32 * GLYPH * scale
}

fn glyph(c: char) -> [u8; 8] {
    let u = c as u32;
    let basic = &font8x8::legacy::BASIC_LEGACY;
    let greek = &font8x8::legacy::GREEK_LEGACY;
    if (u as usize) < basic.len() {
        basic[u as usize]
    } else if (0x390..0x390 + greek.len() as u32).contains(&u) {
        greek[(u - 0x390) as usize]
    } else {
        basic['?' as usize]
    }
}

/// Draws `text` with its top-left corner at (x, y). Bit k of a glyph row is
/// column k from the left (font8x8's layout).
pub fn draw_text(img: &mut RgbImage, x: i64, y: i64, text: &str, scale: u32, c: Rgb<u8>) {
    let s = scale.max(1) as i64;
    for (i, ch) in text.chars().enumerate() {
        let gx = x + i as i64 * GLYPH as i64 * s;
        for (row, bits) in glyph(ch).iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    for dy in 0..s {
                        for dx in 0..s {
                            put(img, gx + col * s + dx, y + row as i64 * s + dy, c, &FULL);
                        }
                    }
                }
            }
        }
    }
}

/// Draws `text` rotated a quarter turn anticlockwise (reading upwards), with
/// the start of the text at the bottom: (x, y) is its bottom-left corner.
pub fn draw_text_up(img: &mut RgbImage, x: i64, y: i64, text: &str, scale: u32, c: Rgb<u8>) {
    let s = scale.max(1) as i64;
    for (i, ch) in text.chars().enumerate() {
        let gy = y - i as i64 * GLYPH as i64 * s;
        for (row, bits) in glyph(ch).iter().enumerate() {
            for col in 0..8i64 {
                if bits & (1 << col) != 0 {
                    // Glyph (col, row) goes to (row, -col): the top of the
                    // letter faces left.
                    for dy in 0..s {
                        for dx in 0..s {
                            put(img, x + row as i64 * s + dx, gy - col * s - dy, c, &FULL);
                        }
                    }
                }
            }
        }
    }
}

/// PNG bytes of an image, encoded in memory (so a failure writes nothing).
pub fn encode_png(img: &RgbImage, path: &Path) -> Result<Vec<u8>> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    Ok(png)
}

/// Encodes and writes a PNG atomically.
pub fn write_png(img: &RgbImage, path: &Path) -> Result<()> {
    let png = encode_png(img, path)?;
    crate::io::write_atomic(path, &png)
}
