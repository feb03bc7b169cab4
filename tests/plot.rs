//! render::plot: ticks, labels, and that drawing odd data never panics.

use image::Rgb;
use occmap::render::plot::{self, Plot, Series, SeriesKind};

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

#[test]
fn draws_text_curves_and_survives_bad_data() {
    let mut p = Plot::new("Title σ", "x (m)", "probability");
    p.x_range = [0.0, 10.0];
    p.series = vec![
        Series {
            label: "curve".into(),
            colour: Rgb([200, 0, 0]),
            kind: SeriesKind::Line,
            points: vec![
                [0.0, 0.0],
                [5.0, 1.0],
                [f64::NAN, 0.5],
                [10.0, 0.0],
                [1e300, -1e300],
            ],
        },
        Series {
            label: String::new(),
            colour: Rgb([0, 0, 200]),
            kind: SeriesKind::DashedVerticalLines,
            points: vec![[5.0, 0.0], [f64::INFINITY, 0.0]],
        },
    ];
    let img = p.draw();
    assert_eq!(img.dimensions(), (800, 500));
    let red = img.pixels().filter(|px| **px == Rgb([200, 0, 0])).count();
    let blue = img.pixels().filter(|px| **px == Rgb([0, 0, 200])).count();
    assert!(red > 500, "{red}");
    assert!(blue > 100, "{blue}");
    // Title text is drawn in the top margin.
    let top_dark = (0..800)
        .flat_map(|x| (0..40).map(move |y| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y)[0] < 100)
        .count();
    assert!(top_dark > 50, "{top_dark}");
    // Empty and reversed ranges, and a tiny image, draw without panicking.
    let mut q = Plot::new("", "", "");
    q.x_range = [3.0, 3.0];
    q.y_range = [1.0, 0.0];
    q.width = 10;
    q.height = 10;
    let _ = q.draw();
    let png = plot::encode_png(&img, std::path::Path::new("x.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}
