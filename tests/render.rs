//! Rendering: exact colours at exact pixels (with +y up), the colour map's
//! order, slices across every axis, slice series, projections and height
//! maps of 3D maps, the band that explains a picture (scale bar, colour
//! bar), world files, estimates, the `render` command's flags, and the
//! errors for empty and oversized pictures.

use occmap::render::colormap::{self, HEIGHT_FREE, PROBABILITY_UNKNOWN};
use occmap::render::world_file::{self, WorldFile};
use occmap::render::{
    annotate, chosen_view, picture, render, render_png, slice_path, slices, Axis, RenderOptions,
    Slice, SliceRange, Style, View, MARGIN,
};
use occmap::{BetaPrior, Estimate};
use occmap::{Error, Map, MapConfig};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const OCC: [u8; 3] = [0, 0, 0];
const FREE: [u8; 3] = [254, 254, 254];
const UNK: [u8; 3] = [205, 205, 205];

/// The cells alone: the pictures these exact-pixel tests look at.
fn opts(style: Style) -> RenderOptions {
    RenderOptions {
        style,
        annotations: false,
        ..Default::default()
    }
}

fn z_slice(at: f64) -> View {
    View::Slice(Slice { axis: Axis::Z, at })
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
        colormap::viridis(occmap::engine::fixed::probability(f.l_max))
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
            view: slice.map_or(View::Auto, z_slice),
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
    // No slice: the known layer nearest the middle of -3..=9 (3) is 2.
    one_cell(None, FREE);
    one_cell(Some(0.95), OCC);

    let o = RenderOptions {
        view: z_slice(0.5),
        ..opts(Style::MapServer)
    };
    let reason = invalid_reason(render(&map, &o));
    assert!(reason.contains("no known cells in layer z=5"), "{reason}");
    assert!(reason.contains("layers -3 to 9"), "{reason}");
    assert!(reason.contains("--slice"), "{reason}");

    let o = RenderOptions {
        view: z_slice(f64::NAN),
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
        map.set([1, 1, 0], occmap::engine::fixed::UNKNOWN);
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

fn annotated(style: Style) -> RenderOptions {
    RenderOptions {
        annotations: true,
        ..opts(style)
    }
}

/// Asserts a picture is exactly `unknown` except at the listed pixels.
fn assert_pixels(
    img: &image::RgbImage,
    unknown: [u8; 3],
    cells: &[((u32, u32), [u8; 3])],
    what: &str,
) {
    for (px, py, rgb) in img.enumerate_pixels() {
        let want = cells
            .iter()
            .find(|(p, _)| *p == (px, py))
            .map_or(unknown, |(_, c)| *c);
        assert_eq!(rgb.0, want, "{what}: pixel ({px}, {py})");
    }
}

/// A 3D map at 0.1 m: occupied (1, 2, 3), free (4, 2, 3) and (1, 5, 3),
/// occupied (1, 2, 6) in another brick.
fn cube_map() -> Map {
    let config = MapConfig::new_3d(0.1);
    let f = config.fixed();
    let mut map = Map::new(config);
    map.set([1, 2, 3], f.l_max);
    map.set([4, 2, 3], f.l_min);
    map.set([1, 5, 3], f.l_min);
    map.set([1, 2, 6], f.l_max);
    map
}

fn slice(axis: Axis, at: f64) -> RenderOptions {
    RenderOptions {
        view: View::Slice(Slice { axis, at }),
        ..opts(Style::MapServer)
    }
}

#[test]
fn slices_across_each_axis_land_the_right_pixels() {
    let map = cube_map();
    let m = MARGIN;
    // z = 0.35: layer 3, +x right, +y up. Cells x 1..=4, y 2..=5.
    let img = render(&map, &slice(Axis::Z, 0.35)).unwrap();
    assert_eq!(img.dimensions(), (4 + 2 * m, 4 + 2 * m));
    let at = |x: u32, y: u32| (x - 1 + m, 5 - y + m);
    let cells = [(at(1, 2), OCC), (at(4, 2), FREE), (at(1, 5), FREE)];
    assert_pixels(&img, UNK, &cells, "z slice");

    // y = 0.2: layer 2, +x right, +z up. Cells x 1..=4, z 3..=6.
    let img = render(&map, &slice(Axis::Y, 0.2)).unwrap();
    assert_eq!(img.dimensions(), (4 + 2 * m, 4 + 2 * m));
    let at = |x: u32, z: u32| (x - 1 + m, 6 - z + m);
    let cells = [(at(1, 3), OCC), (at(4, 3), FREE), (at(1, 6), OCC)];
    assert_pixels(&img, UNK, &cells, "y slice");

    // x = 0.15: layer 1, +y right, +z up. Cells y 2..=5, z 3..=6.
    let img = render(&map, &slice(Axis::X, 0.15)).unwrap();
    assert_eq!(img.dimensions(), (4 + 2 * m, 4 + 2 * m));
    let at = |y: u32, z: u32| (y - 2 + m, 6 - z + m);
    let cells = [(at(2, 3), OCC), (at(5, 3), FREE), (at(2, 6), OCC)];
    assert_pixels(&img, UNK, &cells, "x slice");

    // An x slice with nothing in it names the layers that hold cells.
    let reason = invalid_reason(render(&map, &slice(Axis::X, 0.95)));
    assert!(reason.contains("layer x=9"), "{reason}");
    assert!(reason.contains("layers 1 to 4"), "{reason}");
    assert!(reason.contains("--slice x="), "{reason}");
}

#[test]
fn the_default_slice_of_a_3d_map_is_the_known_layer_nearest_the_middle() {
    let map = cube_map();
    // Known layers 3 and 6: the middle 4 is empty; 3 is as near as 6... no:
    // |3 - 4| = 1 < |6 - 4| = 2.
    let View::Slice(s) = chosen_view(&map, View::Auto) else {
        panic!("Auto must become a slice");
    };
    assert_eq!(s.axis, Axis::Z);
    assert_eq!((s.at / 0.1).floor() as i32, 3);
    let pic = picture(&map, &opts(Style::MapServer)).unwrap();
    assert_eq!(pic.caption, "slice z=0.3..0.4 m (layer 3)");
    assert_eq!(pic.image, render(&map, &slice(Axis::Z, 0.35)).unwrap());
    // A 2D map: layer 0.
    let View::Slice(s) = chosen_view(&hand_map(), View::Auto) else {
        panic!("Auto must become a slice");
    };
    assert_eq!((s.at / 0.05).floor() as i32, 0);
}

#[test]
fn projection_keeps_the_most_occupied_cell_of_each_column() {
    let config = MapConfig::new_3d(0.1);
    let f = config.fixed();
    let mut map = Map::new(config);
    // Column (0, 0): free at z 0, occupied at z 9 (another brick).
    map.set([0, 0, 0], f.l_min);
    map.set([0, 0, 9], f.l_max);
    // Column (2, 0): free twice, p(-100) above p(l_min).
    map.set([2, 0, 1], f.l_min);
    map.set([2, 0, 4], -100);
    // Column (0, 3): one occupied cell, just above the threshold.
    map.set([0, 3, -5], f.l_occupied + 1);
    let m = MARGIN;
    let at = |x: u32, y: u32| (x + m, 3 - y + m);
    let o = RenderOptions {
        view: View::Project(Axis::Z),
        ..opts(Style::MapServer)
    };
    let img = render(&map, &o).unwrap();
    assert_eq!(img.dimensions(), (3 + 2 * m, 4 + 2 * m));
    let cells = [(at(0, 0), OCC), (at(2, 0), FREE), (at(0, 3), OCC)];
    assert_pixels(&img, UNK, &cells, "map-server projection");

    let o = RenderOptions {
        style: Style::Probability,
        ..o
    };
    let img = render(&map, &o).unwrap();
    let p = |v: i32| colormap::viridis(occmap::engine::fixed::probability(v)).0;
    let cells = [
        (at(0, 0), p(f.l_max)),
        (at(2, 0), p(-100)),
        (at(0, 3), p(f.l_occupied + 1)),
    ];
    assert_pixels(
        &img,
        PROBABILITY_UNKNOWN.0,
        &cells,
        "probability projection",
    );

    // Along x the picture is +y right, +z up: column (y 0, z 9) is occupied.
    let o = RenderOptions {
        view: View::Project(Axis::X),
        ..opts(Style::MapServer)
    };
    let img = render(&map, &o).unwrap();
    // y 0..=3, z -5..=9.
    assert_eq!(img.dimensions(), (4 + 2 * m, 15 + 2 * m));
    let at = |y: u32, z: i32| (y + m, (9 - z) as u32 + m);
    let cells = [
        (at(0, 9), OCC),
        (at(0, 0), FREE),
        (at(0, 1), FREE),
        (at(0, 4), FREE),
        (at(3, -5), OCC),
    ];
    assert_pixels(&img, UNK, &cells, "projection along x");
}

#[test]
fn heightmap_colours_the_top_occupied_voxel_of_each_column() {
    let config = MapConfig::new_3d(0.1);
    let f = config.fixed();
    let mut map = Map::new(config);
    // Tops at z layers 1, 3 (below a free cell) and 5; one free column.
    map.set([0, 0, 1], f.l_max);
    map.set([1, 0, 1], f.l_max);
    map.set([1, 0, 3], f.l_max);
    map.set([1, 0, 4], f.l_min);
    map.set([2, 0, 5], f.l_max);
    map.set([2, 0, 0], f.l_max);
    map.set([3, 0, 2], f.l_min);
    let o = RenderOptions {
        view: View::HeightMap,
        ..opts(Style::MapServer)
    };
    let pic = picture(&map, &o).unwrap();
    let m = MARGIN;
    assert_eq!(pic.image.dimensions(), (4 + 2 * m, 1 + 2 * m));
    let at = |x: u32| (x + m, m);
    let cells = [
        (at(0), colormap::viridis(0.0).0),
        (at(1), colormap::viridis(0.5).0),
        (at(2), colormap::viridis(1.0).0),
        (at(3), HEIGHT_FREE.0),
    ];
    assert_pixels(&pic.image, PROBABILITY_UNKNOWN.0, &cells, "height map");

    // The legend: a colour bar over 0.10 .. 0.50 m.
    let pic = picture(
        &map,
        &RenderOptions {
            annotations: true,
            ..o
        },
    )
    .unwrap();
    let bar = pic.layout.unwrap().colour_bar.expect("a height colour bar");
    for k in [0, bar.w / 2, bar.w - 1] {
        let want = colormap::viridis(k as f64 / (bar.w - 1) as f64);
        assert_eq!(
            *pic.image.get_pixel(bar.x + k, bar.y),
            want,
            "bar column {k}"
        );
    }
}

/// Pixels of row `y` from `x0` on that are black, until the first that is not.
fn black_run(img: &image::RgbImage, x0: u32, y: u32) -> u32 {
    (x0..img.width())
        .take_while(|&x| img.get_pixel(x, y).0 == OCC)
        .count() as u32
}

#[test]
fn scale_bar_is_n_metres_over_the_resolution() {
    // 10 pixels wide at 5 cm: 60 px is 3 m, the nicest below is 2 m, 40 px.
    assert_eq!(annotate::scale_bar(0.05, 10), (2.0, 40));
    // 1000 px wide: a quarter is 250 px, 12.5 m; 10 m is 200 px.
    assert_eq!(annotate::scale_bar(0.05, 1000), (10.0, 200));
    // 8 cm, 491 px: 122 px is 9.76 m; 5 m is 62.5 px, drawn 63 (rounded).
    assert_eq!(annotate::scale_bar(0.08, 491), (5.0, 63));
    // 1 mm cells: 60 px is 6 cm; 5 cm is 50 px.
    let (metres, px) = annotate::scale_bar(0.001, 10);
    assert!((metres - 0.05).abs() < 1e-12 && px == 50, "{metres} {px}");

    let map = hand_map();
    let pic = picture(&map, &annotated(Style::MapServer)).unwrap();
    let layout = pic.layout.unwrap();
    let bar = layout.scale_bar;
    assert_eq!((layout.scale_metres, bar.w), (2.0, 40));
    // Every row of the bar is exactly 40 black pixels, white on both sides
    // (the end ticks stand above and below it).
    for y in bar.y..bar.y + bar.h {
        assert_eq!(pic.image.get_pixel(bar.x - 1, y).0, [255; 3], "row {y}");
        assert_eq!(black_run(&pic.image, bar.x, y), 40, "row {y}");
    }
    assert!(bar.y >= pic.map_size.1, "the bar is under the map");
}

#[test]
fn annotations_add_a_band_and_keep_the_map_pixels() {
    let map = hand_map();
    for style in [Style::MapServer, Style::Probability] {
        let plain = render(&map, &opts(style)).unwrap();
        let pic = picture(&map, &annotated(style)).unwrap();
        assert_eq!(pic.map_size, plain.dimensions());
        assert!(pic.image.height() > plain.height() && pic.image.width() >= plain.width());
        for (x, y, p) in plain.enumerate_pixels() {
            assert_eq!(pic.image.get_pixel(x, y), p, "{style:?} ({x}, {y})");
        }
        // The default options annotate.
        assert_eq!(
            render(
                &map,
                &RenderOptions {
                    style,
                    ..Default::default()
                }
            )
            .unwrap(),
            pic.image
        );
        let layout = pic.layout.unwrap();
        match style {
            // Map-server pictures get swatches, not a colour bar.
            Style::MapServer => assert_eq!(layout.colour_bar, None),
            Style::Probability => {
                let bar = layout.colour_bar.expect("a probability colour bar");
                assert_eq!(
                    (bar.w, bar.h),
                    (annotate::RAMP_WIDTH, annotate::RAMP_HEIGHT)
                );
                for k in 0..bar.w {
                    let want = colormap::viridis(k as f64 / (bar.w - 1) as f64);
                    for y in bar.y..bar.y + bar.h {
                        assert_eq!(*pic.image.get_pixel(bar.x + k, y), want);
                    }
                }
            }
        }
        // Without annotations: no band, no bar, no layout.
        let off = picture(&map, &opts(style)).unwrap();
        assert!(off.layout.is_none());
        assert_eq!(off.image, plain);
        assert_eq!(off.image.dimensions(), off.map_size);
    }
}

#[test]
fn slice_series_share_one_frame() {
    let map = cube_map();
    let range: SliceRange = "z=0.0:0.7:0.1".parse().unwrap();
    assert_eq!(range.positions().len(), 8);
    let mut pics = Vec::new();
    slices(&map, &opts(Style::MapServer), &range, |at, pic| {
        pics.push((at, pic));
        Ok(())
    })
    .unwrap();
    let positions: Vec<f64> = pics.iter().map(|p| p.0).collect();
    assert_eq!(positions, range.positions());
    let pics: Vec<_> = pics.into_iter().map(|p| p.1).collect();
    assert_eq!(pics.len(), 8);
    let m = MARGIN;
    for (k, pic) in pics.iter().enumerate() {
        // The whole map seen from above: x 1..=4, y 2..=5.
        assert_eq!(pic.image.dimensions(), (4 + 2 * m, 4 + 2 * m), "slice {k}");
        let at = |x: u32, y: u32| (x - 1 + m, 5 - y + m);
        let cells: Vec<((u32, u32), [u8; 3])> = match k {
            3 => vec![(at(1, 2), OCC), (at(4, 2), FREE), (at(1, 5), FREE)],
            6 => vec![(at(1, 2), OCC)],
            _ => vec![],
        };
        assert_pixels(&pic.image, UNK, &cells, &format!("slice {k}"));
    }
    // A step finer than a cell would repeat layers.
    let fine: SliceRange = "z=0:1:0.05".parse().unwrap();
    let reason = match slices(&map, &opts(Style::MapServer), &fine, |_, _| Ok(())) {
        Err(Error::Invalid { reason, .. }) => reason,
        other => panic!("expected an error, got {other:?}"),
    };
    assert!(reason.contains("finer than"), "{reason}");

    let out = Path::new("/d/room.png");
    assert_eq!(
        slice_path(out, Axis::Z, 1.2, 2),
        PathBuf::from("/d/room-z1.20.png")
    );
    assert_eq!(
        slice_path(out, Axis::X, -0.4, 2),
        PathBuf::from("/d/room-x-0.40.png")
    );
    assert_eq!(
        slice_path(out, Axis::Y, -0.0001, 2),
        PathBuf::from("/d/room-y0.00.png")
    );
    assert_eq!("z=0:1:0.05".parse::<SliceRange>().unwrap().decimals(), 2);
    assert_eq!("z=0:1:0.125".parse::<SliceRange>().unwrap().decimals(), 3);
}

#[test]
fn a_slice_on_a_layer_boundary_is_the_layer_that_starts_there() {
    use occmap::render::layer_at;
    // 1.2 / 0.05 and 0.7 / 0.05 fall just short of 24 and 14 in floating point.
    assert_eq!(layer_at(1.2, 0.05, "z").unwrap(), 24);
    assert_eq!(layer_at(0.7, 0.05, "z").unwrap(), 14);
    assert_eq!(layer_at(-0.3, 0.1, "z").unwrap(), -3);
    assert_eq!(layer_at(1.2499, 0.05, "z").unwrap(), 24);
    assert_eq!(layer_at(-0.0001, 0.05, "z").unwrap(), -1);
    let config = MapConfig::new_3d(0.05);
    let f = config.fixed();
    let mut map = Map::new(config);
    map.set([0, 0, 24], f.l_max);
    let pic = picture(
        &map,
        &RenderOptions {
            view: z_slice(1.2),
            ..opts(Style::MapServer)
        },
    )
    .unwrap();
    assert_eq!(pic.caption, "slice z=1.20..1.25 m (layer 24)");
}

#[test]
fn slice_flags_parse_or_say_why_not() {
    let s: Slice = "y=-1.5".parse().unwrap();
    assert_eq!(
        s,
        Slice {
            axis: Axis::Y,
            at: -1.5
        }
    );
    for (bad, says) in [
        ("1.2", "expected AXIS=METRES"),
        ("w=1", "not an axis"),
        ("z=abc", "not a number"),
        ("z=inf", "not a finite"),
    ] {
        let e = bad.parse::<Slice>().unwrap_err();
        assert!(e.contains(says), "{bad}: {e}");
    }
    let r: SliceRange = "z=0.2:2.0:0.2".parse().unwrap();
    assert_eq!(r.positions().len(), 10);
    assert!((r.positions()[9] - 2.0).abs() < 1e-9);
    for (bad, says) in [
        ("z=0:1", "START:STOP:STEP"),
        ("z=1:0:0.1", "below the start"),
        ("z=0:1:0", "above 0"),
        ("z=0:1:-1", "above 0"),
        ("z=0:1000:0.1", "more than 1000"),
    ] {
        let e = bad.parse::<SliceRange>().unwrap_err();
        assert!(e.contains(says), "{bad}: {e}");
    }
}

/// A counts map: (0, 0) 1 hit, (1, 0) 2 hits 1 miss, (2, 0) 0 hits 3 misses.
fn counts_map() -> Map {
    let mut config = MapConfig::new_2d(0.05);
    config.counts = true;
    let f = config.fixed();
    let mut map = Map::new(config);
    for (x, v, h, m) in [(0, f.l_max, 1, 0), (1, f.l_max, 2, 1), (2, f.l_min, 0, 3)] {
        map.set([x, 0, 0], v);
        map.set_counts([x, 0, 0], h, m);
    }
    map
}

#[test]
fn estimate_pictures_differ() {
    let map = counts_map();
    let px = |x: u32| (x + MARGIN, MARGIN);
    let with = |estimate, style, prior| RenderOptions {
        estimate,
        prior,
        ..opts(style)
    };
    let uniform = BetaPrior::default();
    // Probability style shows each estimate's value.
    let mut seen = Vec::new();
    for (e, p0, p1, p2) in [
        (Estimate::Ml, 1.0, 2.0 / 3.0, 0.0),
        (Estimate::Map, 1.0, 2.0 / 3.0, 0.0),
        (Estimate::Mean, 2.0 / 3.0, 3.0 / 5.0, 1.0 / 5.0),
    ] {
        let img = render(&map, &with(e, Style::Probability, uniform)).unwrap();
        for (x, p) in [(0, p0), (1, p1), (2, p2)] {
            assert_eq!(
                *img.get_pixel(px(x).0, px(x).1),
                colormap::viridis(p),
                "{e:?} cell {x}"
            );
        }
        seen.push(img);
    }
    assert_ne!(seen[0], seen[2], "ml and mean pictures must differ");
    let logodds = render(&map, &with(Estimate::LogOdds, Style::Probability, uniform)).unwrap();
    assert_ne!(logodds, seen[0]);
    // Map-server style thresholds the estimate: with a prior of 1 pseudo
    // hit and 3 pseudo misses the mean of cell 1 is 3/7, free, while its ml
    // 2/3 is occupied.
    let prior = BetaPrior {
        alpha: 1.0,
        beta: 3.0,
    };
    let ml = render(&map, &with(Estimate::Ml, Style::MapServer, prior)).unwrap();
    let mean = render(&map, &with(Estimate::Mean, Style::MapServer, prior)).unwrap();
    assert_eq!(ml.get_pixel(px(1).0, px(1).1).0, OCC);
    assert_eq!(mean.get_pixel(px(1).0, px(1).1).0, FREE);
    // The annotation names the estimate, so even identical cells make
    // different pictures.
    let a = picture(
        &map,
        &RenderOptions {
            annotations: true,
            ..with(Estimate::Ml, Style::MapServer, uniform)
        },
    )
    .unwrap();
    let b = picture(
        &map,
        &RenderOptions {
            annotations: true,
            ..with(Estimate::Mean, Style::MapServer, uniform)
        },
    )
    .unwrap();
    assert_ne!(a.image, b.image);
}

fn yaml_field<'a>(yaml: &'a str, key: &str) -> &'a str {
    yaml.lines()
        .find_map(|l| l.strip_prefix(&format!("{key}: ")))
        .unwrap_or_else(|| panic!("no {key} in {yaml}"))
}

#[test]
fn world_files_place_a_known_cell_at_its_pixel() {
    // hand_map: occupied cell (3, 5) at 5 cm, its centre (0.175, 0.275).
    let map = hand_map();
    let centre = [0.175, 0.275];
    for annotations in [false, true] {
        let o = RenderOptions {
            annotations,
            ..opts(Style::MapServer)
        };
        let pic = picture(&map, &o).unwrap();
        let (w, h) = pic.image.dimensions();

        let yaml = world_file::contents(&pic.placement, "m.png", WorldFile::Yaml);
        assert_eq!(yaml_field(&yaml, "image"), "m.png");
        let r: f64 = yaml_field(&yaml, "resolution").parse().unwrap();
        assert_eq!(r, 0.05);
        let origin: Vec<f64> = yaml_field(&yaml, "origin")
            .trim_matches(['[', ']'])
            .split(',')
            .map(|v| v.trim().parse().unwrap())
            .collect();
        // map_server: origin is the lower-left corner of the image.
        let col = ((centre[0] - origin[0]) / r).floor() as u32;
        let row = h - 1 - ((centre[1] - origin[1]) / r).floor() as u32;
        assert_eq!(
            (col, row),
            pixel_of(3, 5),
            "yaml, annotations {annotations}"
        );
        assert_eq!(pic.image.get_pixel(col, row).0, OCC);

        let pgw = world_file::contents(&pic.placement, "m.png", WorldFile::Pgw);
        let v: Vec<f64> = pgw.lines().map(|l| l.parse().unwrap()).collect();
        assert_eq!(v.len(), 6);
        assert_eq!((v[0], v[1], v[2], v[3]), (r, 0.0, 0.0, -r));
        // v[4], v[5]: centre of the top-left pixel.
        let col = ((centre[0] - v[4]) / v[0] + 0.5).floor() as u32;
        let row = ((centre[1] - v[5]) / v[3] + 0.5).floor() as u32;
        assert_eq!((col, row), pixel_of(3, 5), "pgw, annotations {annotations}");
        assert_eq!(pic.placement.pixel_of(centre), Some(pixel_of(3, 5)));
        assert!(col < w);
    }
}

fn occmap_cli(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run occmap")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-render-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn render_command_views_files_and_notes() {
    let d = tmp("cli");
    occmap::io::occ::write_occ(&cube_map(), &d.join("cube.occ")).unwrap();
    occmap::io::occ::write_occ(&counts_map(), &d.join("counts.occ")).unwrap();

    // A 3D map without a view says which slice it drew.
    let o = occmap_cli(&d, &["render", "cube.occ", "-o", "a.png"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("rendered slice z=0.3..0.4 m (layer 3) of a 3D map")
            && text(&o).contains("--slice"),
        "{}",
        text(&o)
    );
    let a = image::open(d.join("a.png")).unwrap().to_rgb8();
    let want = picture(&cube_map(), &annotated(Style::MapServer)).unwrap();
    assert_eq!(a, want.image);

    // --slices: one file per slice, named by position.
    let o = occmap_cli(
        &d,
        &[
            "render",
            "cube.occ",
            "-o",
            "s.png",
            "--slices",
            "z=0.3:0.6:0.1",
            "--world-file",
            "yaml",
            "--no-annotations",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    for z in ["0.30", "0.40", "0.50", "0.60"] {
        assert!(
            d.join(format!("s-z{z}.png")).exists(),
            "s-z{z}.png: {}",
            text(&o)
        );
        assert!(d.join(format!("s-z{z}.yaml")).exists(), "s-z{z}.yaml");
    }
    assert!(!d.join("s-z0.70.png").exists() && !d.join("s.png").exists());
    let top = image::open(d.join("s-z0.60.png")).unwrap().to_rgb8();
    assert_eq!(top.get_pixel(MARGIN, 3 + MARGIN).0, OCC, "cell (1, 2, 6)");

    // Other views and a world file.
    for (flags, file) in [
        (vec!["--project", "x"], "p.png"),
        (vec!["--heightmap", "--world-file", "pgw"], "h.png"),
        (vec!["--slice", "y=0.25"], "y.png"),
    ] {
        let mut args = vec!["render", "cube.occ", "-o", file];
        args.extend(&flags);
        let o = occmap_cli(&d, &args);
        assert!(o.status.success(), "{flags:?}: {}", text(&o));
        assert!(d.join(file).exists());
    }
    assert!(d.join("h.pgw").exists());

    // One view at a time.
    let o = occmap_cli(
        &d,
        &[
            "render",
            "cube.occ",
            "-o",
            "x.png",
            "--heightmap",
            "--project",
            "z",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    for bad in [
        ["--slice", "q=1"],
        ["--slices", "z=1:0:1"],
        ["--project", "w"],
        ["--world-file", "tiff"],
    ] {
        let o = occmap_cli(&d, &["render", "cube.occ", "-o", "x.png", bad[0], bad[1]]);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", text(&o));
        assert!(!text(&o).contains("panicked"), "{bad:?}");
    }

    // The map-server style hides the difference between ml and mean: said.
    let o = occmap_cli(
        &d,
        &["render", "counts.occ", "-o", "ml.png", "--estimate", "ml"],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("note: the map-server style"),
        "{}",
        text(&o)
    );
    let o = occmap_cli(
        &d,
        &[
            "render",
            "counts.occ",
            "-o",
            "mlp.png",
            "--estimate",
            "ml",
            "--style",
            "probability",
        ],
    );
    assert!(
        o.status.success() && !text(&o).contains("note:"),
        "{}",
        text(&o)
    );
    let o = occmap_cli(
        &d,
        &[
            "render",
            "counts.occ",
            "-o",
            "meanp.png",
            "--estimate",
            "mean",
            "--style",
            "probability",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert_ne!(
        std::fs::read(d.join("mlp.png")).unwrap(),
        std::fs::read(d.join("meanp.png")).unwrap()
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn every_render_flag_says_what_it_takes() {
    let d = tmp("help");
    let o = occmap_cli(&d, &["render", "--help"]);
    assert!(o.status.success(), "{}", text(&o));
    let help = String::from_utf8_lossy(&o.stdout).to_string();
    // Each option's help text follows its name on the same line or the next.
    let lines: Vec<&str> = help.lines().collect();
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        if !(t.starts_with("--") || t.starts_with("-o"))
            || t.starts_with("--help")
            || t.starts_with("-h")
        {
            continue;
        }
        let next = lines.get(i + 1).map_or("", |n| n.trim());
        assert!(
            !next.is_empty() && !next.starts_with('-'),
            "no help for `{t}`:\n{help}"
        );
    }
    for words in [
        "<PNG>",
        "<AXIS=METRES>",
        "<AXIS=START:STOP:STEP>",
        "room-z0.20.png",
        "- x:",
        "- z:",
        "map-server",
        "probability",
        "logodds",
        "yaml",
        "pgw",
        "metres",
        "--no-annotations",
    ] {
        assert!(help.contains(words), "help lacks `{words}`:\n{help}");
    }
}

#[test]
fn map_png_of_a_3d_map_says_which_slice_it_drew() {
    let d = tmp("map3d");
    let graph = format!(
        "{}/tests/data/octomap/spherical_scan.graph",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = occmap_cli(
        &d,
        &[
            "map",
            &graph,
            "--backend",
            "cpu",
            "-o",
            "m.occ",
            "--png",
            "m.png",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let out = text(&o);
    // "picture: slice z=A..B m (layer N) (the first sensor's height ...)"
    let layer: i32 = out
        .split("picture: slice z=")
        .nth(1)
        .and_then(|s| s.split("(layer ").nth(1))
        .and_then(|s| s.split(')').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no slice named: {out}"));
    let map = occmap::io::read_map(&d.join("m.occ")).unwrap();
    let r = map.config.resolution;
    let want = picture(
        &map,
        &RenderOptions {
            view: z_slice((layer as f64 + 0.5) * r),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(want.layout.is_some());
    assert_eq!(image::open(d.join("m.png")).unwrap().to_rgb8(), want.image);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn wide_pictures_get_a_larger_band() {
    assert_eq!(
        [799, 1599, 1600, 2400, 99_999].map(annotate::band_scale),
        [1, 1, 2, 3, 4]
    );
    // 1996 cells + margin = 2000 pixels wide at 5 cm: scale 2.
    let mut map = Map::new(MapConfig::new_2d(0.05));
    map.set([0, 0, 0], 0);
    map.set([1995, 0, 0], 0);
    let pic = picture(&map, &annotated(Style::Probability)).unwrap();
    assert_eq!(pic.map_size, (2000, 1 + 2 * MARGIN));
    let layout = pic.layout.unwrap();
    assert_eq!(layout.scale, 2);
    // A quarter of 2000 px is 25 m; 20 m is 400 px, drawn 8 rows thick.
    let bar = layout.scale_bar;
    assert_eq!((layout.scale_metres, bar.w, bar.h), (20.0, 400, 8));
    for y in bar.y..bar.y + bar.h {
        assert_eq!(black_run(&pic.image, bar.x, y), 400, "row {y}");
    }
    let ramp = layout.colour_bar.unwrap();
    assert_eq!((ramp.w, ramp.h), (256, 20));
    for i in 0..ramp.w {
        let want = colormap::viridis(i as f64 / 255.0);
        assert_eq!(*pic.image.get_pixel(ramp.x + i, ramp.y + ramp.h - 1), want);
    }
}

#[test]
fn a_2d_map_is_captioned_as_itself() {
    let pic = picture(&hand_map(), &annotated(Style::MapServer)).unwrap();
    assert_eq!(pic.caption, "2D map");
    let pic = picture(&cube_map(), &slice(Axis::Z, 0.35)).unwrap();
    assert_eq!(pic.caption, "slice z=0.3..0.4 m (layer 3)");
}
