//! render::plot: ticks and labels, and the exact pixels lines, text and the
//! legend land on.

use image::{Rgb, RgbImage};
use occmap::render::plot::{self, Plot, Series, SeriesKind};
use std::collections::BTreeSet;

#[test]
fn nice_ticks_and_labels() {
    let t = plot::nice_ticks(0.0, 10.0, 8);
    assert_eq!(t.step, 2.0);
    assert_eq!(t.values, vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
    let t = plot::nice_ticks(0.0, 1.0, 5);
    assert_eq!(t.step, 0.2);
    assert_eq!(plot::format_tick(t.values[1], t.step), "0.2");
    assert_eq!(plot::format_tick(-0.0001, 0.1), "0.0");
    assert_eq!(plot::format_tick(25.0, 5.0), "25");
    assert_eq!(plot::format_tick(0.25, 0.05), "0.25");
}

const RED: Rgb<u8> = Rgb([200, 0, 0]);
const BLUE: Rgb<u8> = Rgb([0, 0, 200]);

/// Every pixel of `img` that has colour `c`.
fn pixels_of(img: &RgbImage, c: Rgb<u8>) -> BTreeSet<(u32, u32)> {
    img.enumerate_pixels()
        .filter(|(_, _, p)| **p == c)
        .map(|(x, y, _)| (x, y))
        .collect()
}

fn series(label: &str, colour: Rgb<u8>, kind: SeriesKind, points: Vec<[f64; 2]>) -> Series {
    Series {
        label: label.into(),
        colour,
        kind,
        points,
    }
}

/// The default 800 x 500 picture's plot area is x 72..=775, y 44..=443
/// (MARGINS); data x in [0, 10] maps to 72 + x / 10 * 703, y in [0, 1] to
/// 44 + (1 - y) * 399, rounded. The frame is drawn over the data.
#[test]
fn lines_land_on_the_pixels_the_ranges_give() {
    let mut p = Plot::new("", "", "");
    p.x_range = [0.0, 10.0];
    assert_eq!(p.area(), (72, 44, 704, 400));
    p.series = vec![
        // y = 0.5: pixel row 243.5, rounded to 244; the line is 2 px wide.
        series("", RED, SeriesKind::Line, vec![[0.0, 0.5], [10.0, 0.5]]),
        // x = 5: pixel column 423.5, rounded to 424.
        series("", BLUE, SeriesKind::VerticalLines, vec![[5.0, 0.0]]),
    ];
    let img = p.draw();
    // Inside the frame (x 73..=774), except where the blue line crosses.
    let red: BTreeSet<_> = (73..=774)
        .flat_map(|x| [(x, 244), (x, 245)])
        .filter(|&(x, _)| x != 424)
        .collect();
    assert_eq!(pixels_of(&img, RED), red);
    // The vertical line is drawn after the curve, over it, 1 px wide.
    let blue: BTreeSet<_> = (45..=442).map(|y| (424, y)).collect();
    assert_eq!(pixels_of(&img, BLUE), blue);
    // Dashed: 6 pixels on, 4 off, counted from the top of the area.
    p.series[1].kind = SeriesKind::DashedVerticalLines;
    let dashed: BTreeSet<_> = (45..=442)
        .filter(|y| (y - 44) % 10 < 6)
        .map(|y| (424, y))
        .collect();
    assert_eq!(pixels_of(&p.draw(), BLUE), dashed);
}

/// A non-finite point ends a polyline: nothing joins its neighbours; a
/// point at 1e300 draws nothing inside the area and does not hang.
#[test]
fn non_finite_and_far_points_break_the_line() {
    let mut p = Plot::new("", "", "");
    p.x_range = [0.0, 10.0];
    let pts = |mid: f64| {
        vec![
            [0.0, 0.25],
            [4.0, 0.25],
            [mid, 0.5],
            [6.0, 0.75],
            [10.0, 0.75],
        ]
    };
    p.series = vec![series("", RED, SeriesKind::Line, pts(f64::NAN))];
    let broken = pixels_of(&p.draw(), RED);
    // Only the two level pieces: rows 343/344 (y 0.25: 343.25 -> 343) and
    // 144/145 (y 0.75: 143.75 -> 144).
    let (x4, x6) = (353, 494); // 72 + 0.4 * 703 = 353.2, 72 + 0.6 * 703 = 493.8
    let mut want = BTreeSet::new();
    for x in 73..=x4 + 1 {
        want.extend([(x, 343), (x, 344)]);
    }
    for x in x6..=774 {
        want.extend([(x, 144), (x, 145)]);
    }
    assert_eq!(broken, want);
    // Joined through a finite middle point, the pieces are connected.
    p.series[0].points = pts(5.0);
    let joined = pixels_of(&p.draw(), RED);
    assert!(joined.is_superset(&want));
    assert!(joined.contains(&(424, 244)), "the middle point (5, 0.5)");
    // A far point after the line's end adds nothing inside the frame.
    let mut far = pts(f64::NAN);
    far.push([1e300, -1e300]);
    p.series[0].points = far;
    assert_eq!(pixels_of(&p.draw(), RED), want);
}

/// Text is font8x8's glyphs, pixel for pixel: the title (scale 2) centred
/// in the top margin is the same pixels as the title drawn alone, and an
/// upward label is the same glyphs turned a quarter.
#[test]
fn text_is_the_glyphs_and_the_title_is_centred() {
    let title = "Title σ";
    let p = Plot::new(title, "", "");
    let img = p.draw();
    let mut alone = RgbImage::from_pixel(800, 500, plot::WHITE);
    let w = plot::text_width(title, 2) as i64;
    assert_eq!(w, 7 * 16);
    plot::draw_text(&mut alone, (800 - w) / 2, 12, title, 2, Rgb([20, 20, 20]));
    for y in 0..40 {
        for x in 0..800 {
            assert_eq!(img.get_pixel(x, y), alone.get_pixel(x, y), "({x}, {y})");
        }
    }
    // One glyph at scale 1 is its bitmap (bit k = column k), at the origin.
    for (ch, bits) in [
        ('A', font8x8::legacy::BASIC_LEGACY[b'A' as usize]),
        ('σ', font8x8::legacy::GREEK_LEGACY[0x3c3 - 0x390]),
    ] {
        let mut g = RgbImage::from_pixel(8, 8, plot::WHITE);
        plot::draw_text(&mut g, 0, 0, &ch.to_string(), 1, plot::BLACK);
        let mut up = RgbImage::from_pixel(8, 8, plot::WHITE);
        plot::draw_text_up(&mut up, 0, 7, &ch.to_string(), 1, plot::BLACK);
        for row in 0..8u32 {
            for col in 0..8u32 {
                let on = bits[row as usize] & (1 << col) != 0;
                assert_eq!(
                    *g.get_pixel(col, row) == plot::BLACK,
                    on,
                    "{ch} ({col}, {row})"
                );
                // Turned anticlockwise: glyph (col, row) at (row, 7 - col).
                assert_eq!(*up.get_pixel(row, 7 - col) == plot::BLACK, on, "{ch} up");
            }
        }
    }
}

/// The legend goes to the emptiest corner, top-right first among equals,
/// with a swatch of the series' colour and its label.
#[test]
fn legend_takes_the_emptiest_corner() {
    let mut p = Plot::new("", "", "");
    p.x_range = [0.0, 10.0];
    // "curve": 5 glyphs; the box is 8 + 24 + 6 + 40 + 8 = 86 wide, 22 high.
    p.series = vec![series(
        "curve",
        RED,
        SeriesKind::Line,
        vec![[0.0, 0.5], [10.0, 0.5]],
    )];
    let img = p.draw();
    let (x0, y0) = (775 - 8 - 86, 44 + 8);
    let corner = |img: &RgbImage, x0: u32, y0: u32| {
        [(x0, y0), (x0 + 86, y0), (x0, y0 + 22), (x0 + 86, y0 + 22)]
            .iter()
            .all(|&(x, y)| *img.get_pixel(x, y) == plot::BLACK)
    };
    assert!(corner(&img, x0, y0), "legend box at the top right");
    // The swatch: a 2 px line from x0 + 8 to x0 + 32 at the first row.
    for x in x0 + 8..=x0 + 32 {
        assert_eq!(*img.get_pixel(x, y0 + 9), RED, "swatch at {x}");
    }
    // A curve through the top right (and the top left) moves the legend to
    // the bottom right.
    p.series[0].points = vec![[0.0, 0.97], [10.0, 0.97]];
    let img = p.draw();
    assert!(
        corner(&img, x0, 443 - 8 - 22),
        "legend box at the bottom right"
    );
    assert!(!corner(&img, x0, y0));
}

#[test]
fn empty_reversed_ranges_and_tiny_pictures_draw() {
    let mut q = Plot::new("", "", "");
    q.x_range = [3.0, 3.0];
    q.y_range = [1.0, 0.0];
    q.width = 10;
    q.height = 10;
    q.series = vec![series(
        "",
        RED,
        SeriesKind::Line,
        vec![[3.0, 0.5], [3.2, 0.6]],
    )];
    assert_eq!(q.draw().dimensions(), (10, 10));
    let img = Plot::new("", "", "").draw();
    let png = plot::encode_png(&img, std::path::Path::new("x.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let back = image::load_from_memory(&png).unwrap().to_rgb8();
    assert_eq!(back, img);
}
