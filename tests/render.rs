//! Rendering: exact colours at exact pixels (with +y up), the colour map's
//! order, slicing 3D maps, and the errors for empty and oversized pictures.

use occmap::render::colormap::{self, PROBABILITY_UNKNOWN};
use occmap::render::{render, render_png, RenderOptions, Style, MARGIN};
use occmap::{Error, Map, MapConfig};

const OCC: [u8; 3] = [0, 0, 0];
const FREE: [u8; 3] = [254, 254, 254];
const UNK: [u8; 3] = [205, 205, 205];

fn opts(style: Style) -> RenderOptions {
    RenderOptions {
        style,
        ..Default::default()
    }
}

/// Occupied at (3, 5), free at (-2, 1), p = 0.5 (free: not above the
/// threshold) at (0, 0); everything else unknown. Bounding box x -2..=3,
/// y 0..=5, so the image is 10 x 10 with the 2-cell margin.
fn hand_map() -> Map {
    let config = MapConfig::new_2d(0.05);
    let f = config.fixed();
    let mut map = Map::new(config);
    map.set([3, 5, 0], f.l_max);
    map.set([-2, 1, 0], f.l_min);
    map.set([0, 0, 0], 0);
    map
}

/// Pixel of cell (x, y) in `hand_map`'s picture: row 0 is y = 5 + margin.
fn pixel_of(x: i32, y: i32) -> (u32, u32) {
    let m = MARGIN as i32;
    ((x + 2 + m) as u32, (5 + m - y) as u32)
}

fn invalid_reason(r: occmap::Result<image::RgbImage>) -> String {
    match r {
        Err(Error::Invalid { reason, .. }) => reason,
        Err(e) => panic!("expected an Invalid error, got {e:?}"),
        Ok(_) => panic!("expected an error, got an image"),
    }
}

#[test]
fn map_server_colours_at_exact_pixels() {
    let img = render(&hand_map(), &opts(Style::MapServer)).unwrap();
    assert_eq!(img.dimensions(), (6 + 2 * MARGIN, 6 + 2 * MARGIN));
    assert_eq!(pixel_of(3, 5), (7, 2));
    assert_eq!(pixel_of(-2, 1), (2, 6));
    let mut expected = vec![UNK; (img.width() * img.height()) as usize];
    let w = img.width();
    for (c, colour) in [((3, 5), OCC), ((-2, 1), FREE), ((0, 0), FREE)] {
        let (px, py) = pixel_of(c.0, c.1);
        expected[(py * w + px) as usize] = colour;
    }
    for (px, py, rgb) in img.enumerate_pixels() {
        assert_eq!(
            rgb.0,
            expected[(py * w + px) as usize],
            "pixel ({px}, {py})"
        );
    }
    // The y flip: the occupied cell (largest y) is in the upper half.
    assert!(pixel_of(3, 5).1 < pixel_of(0, 0).1);
}

#[test]
fn occupied_threshold_decides_black() {
    let mut map = hand_map();
    map.config.occupied_threshold = 0.99;
    let img = render(&map, &opts(Style::MapServer)).unwrap();
    let (px, py) = pixel_of(3, 5);
    // l_max is p = 0.971, below the raised threshold: free.
    assert_eq!(img.get_pixel(px, py).0, FREE);
}

#[test]
fn probability_style_colours() {
    let map = hand_map();
    let img = render(&map, &opts(Style::Probability)).unwrap();
    let f = map.config.fixed();
    let (px, py) = pixel_of(3, 5);
    assert_eq!(
        *img.get_pixel(px, py),
        colormap::viridis(occmap::fixed::probability(f.l_max))
    );
    let (px, py) = pixel_of(0, 0);
    assert_eq!(*img.get_pixel(px, py), colormap::viridis(0.5));
    assert_eq!(*img.get_pixel(0, 0), PROBABILITY_UNKNOWN);
    let (px, py) = pixel_of(1, 1);
    assert_eq!(*img.get_pixel(px, py), PROBABILITY_UNKNOWN);
}

fn luma(rgb: [u8; 3]) -> f64 {
    0.2126 * rgb[0] as f64 + 0.7152 * rgb[1] as f64 + 0.0722 * rgb[2] as f64
}

#[test]
fn probability_style_is_monotone_in_p() {
    // One row of cells, log-odds rising with x.
    let mut map = Map::new(MapConfig::new_2d(0.1));
    let values: Vec<i32> = (-40..=40).map(|i| i * 100).collect();
    for (x, v) in values.iter().enumerate() {
        map.set([x as i32, 0, 0], *v);
    }
    let img = render(&map, &opts(Style::Probability)).unwrap();
    let row: Vec<f64> = (0..values.len() as u32)
        .map(|x| luma(img.get_pixel(x + MARGIN, MARGIN).0))
        .collect();
    for (i, pair) in row.windows(2).enumerate() {
        assert!(pair[1] > pair[0], "lightness falls at cell {i}: {pair:?}");
    }
    // The colour map itself, over the whole of [0, 1].
    let ramp: Vec<f64> = (0..=100)
        .map(|i| luma(colormap::viridis(i as f64 / 100.0).0))
        .collect();
    for (i, pair) in ramp.windows(2).enumerate() {
        assert!(pair[1] > pair[0], "viridis lightness falls at p = {i}%");
    }
    // Unknown grey is not on the ramp.
    for i in 0..=100 {
        assert_ne!(colormap::viridis(i as f64 / 100.0), PROBABILITY_UNKNOWN);
    }
}

#[test]
fn slice_picks_the_right_layer_of_a_3d_map() {
    let config = MapConfig::new_3d(0.1);
    let f = config.fixed();
    let mut map = Map::new(config);
    map.set([0, 0, 0], f.l_max); // layer 0
    map.set([1, 0, 2], f.l_min); // layer 2: 0.2 <= z < 0.3
    map.set([-1, -1, -3], f.l_max); // layer -3: -0.3 <= z < -0.2
    map.set([5, 7, 9], f.l_max); // layer 9, another brick

    let one_cell = |slice: Option<f64>, colour: [u8; 3]| {
        let o = RenderOptions {
            slice_z: slice,
            ..opts(Style::MapServer)
        };
        let img = render(&map, &o).unwrap();
        let side = 1 + 2 * MARGIN;
        assert_eq!(img.dimensions(), (side, side), "slice {slice:?}");
        for (px, py, rgb) in img.enumerate_pixels() {
            let want = if (px, py) == (MARGIN, MARGIN) {
                colour
            } else {
                UNK
            };
            assert_eq!(rgb.0, want, "slice {slice:?} pixel ({px}, {py})");
        }
    };
    one_cell(Some(0.25), FREE);
    one_cell(Some(0.2), FREE);
    one_cell(Some(-0.25), OCC);
    one_cell(Some(0.05), OCC);
    one_cell(None, OCC);
    one_cell(Some(0.95), OCC);

    let o = RenderOptions {
        slice_z: Some(0.5),
        ..opts(Style::MapServer)
    };
    let reason = invalid_reason(render(&map, &o));
    assert!(reason.contains("no known cells in layer z=5"), "{reason}");
    assert!(reason.contains("z=-3..=9"), "{reason}");
    assert!(reason.contains("--slice"), "{reason}");

    let o = RenderOptions {
        slice_z: Some(f64::NAN),
        ..opts(Style::MapServer)
    };
    assert!(matches!(render(&map, &o), Err(Error::Invalid { .. })));
}

#[test]
fn empty_map_errors() {
    for config in [MapConfig::new_2d(0.05), MapConfig::new_3d(0.05)] {
        let mut map = Map::new(config);
        let reason = invalid_reason(render(&map, &opts(Style::MapServer)));
        assert!(
            reason.contains("map has no known cells in layer z=0"),
            "{reason}"
        );
        assert!(reason.contains("empty"), "{reason}");
        // Allocated but unknown cells are still nothing to draw.
        map.set([1, 1, 0], occmap::fixed::UNKNOWN);
        let reason = invalid_reason(render(&map, &opts(Style::Probability)));
        assert!(reason.contains("map has no known cells"), "{reason}");
    }
}

#[test]
fn max_pixels_errors() {
    let mut map = Map::new(MapConfig::new_2d(0.05));
    map.set([0, 0, 0], 0);
    map.set([999, 0, 0], 0);
    let (w, h) = (1000 + 2 * MARGIN as u64, 1 + 2 * MARGIN as u64);
    let limit = |max_pixels| RenderOptions {
        max_pixels,
        ..opts(Style::MapServer)
    };
    let reason = invalid_reason(render(&map, &limit(w * h - 1)));
    assert!(
        reason.contains(&format!("{w} x {h} = {}", w * h)),
        "{reason}"
    );
    assert!(
        reason.contains(&format!("limit of {}", w * h - 1)),
        "{reason}"
    );
    let img = render(&map, &limit(w * h)).unwrap();
    assert_eq!(img.dimensions(), (w as u32, h as u32));

    // Far-apart cells must fail on the limit, not try to allocate.
    map.set([i32::MIN, i32::MAX, 0], 0);
    let reason = invalid_reason(render(&map, &limit(u64::MAX)));
    assert!(
        reason.contains("over the limit of 2147483648 pixels"),
        "{reason}"
    );
}

#[test]
fn png_file_matches_render() {
    let dir = std::env::temp_dir().join(format!("occmap-render-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let path = dir.join("sub/map.png");
    let map = hand_map();
    for style in [Style::MapServer, Style::Probability] {
        let dims = render_png(&map, &opts(style), &path).unwrap();
        let img = render(&map, &opts(style)).unwrap();
        assert_eq!(dims, img.dimensions());
        let back = image::open(&path).unwrap().to_rgb8();
        assert_eq!(back, img);
    }
    // A failed render leaves the last picture in place.
    let before = std::fs::read(&path).unwrap();
    let empty = Map::new(MapConfig::new_2d(0.05));
    assert!(render_png(&empty, &opts(Style::MapServer), &path).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), before);
    std::fs::remove_dir_all(&dir).unwrap();
}
