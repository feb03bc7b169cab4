//! The readers and writers of issue 4 on real data and on bad input: CARMEN
//! (.gfs.log, .clf.bz2), OctoMap scan graphs and logs, PCD, PLY, depth image
//! directories, map_server PGM+YAML and .npy. Bad inputs are generated here.

use occmap::input::{self, InputFormat, InputOptions};
use occmap::io::{carmen, depth, graph, npy, pcd, pgm, ply};
use occmap::job;
use occmap::sensor::Measurement;
use occmap::{Backend, CellState, Error, MapConfig};
use std::path::{Path, PathBuf};
use std::process::Command;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

fn data(p: &str) -> PathBuf {
    Path::new(DATA).join(p)
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("occmap-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn write(name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = tmp(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn load(path: &Path, opts: &InputOptions) -> occmap::Result<input::Loaded> {
    input::load_input(path, opts)
}

/// The error text of a load that must fail with an input error; it must
/// name the file.
fn load_err(path: &Path, opts: &InputOptions) -> String {
    match load(path, opts) {
        Err(e @ Error::Input { .. }) => {
            let s = e.to_string();
            assert!(
                s.contains(&*path.to_string_lossy()),
                "no file name in `{s}`"
            );
            s
        }
        other => panic!(
            "expected an input error for {}, got {other:?}",
            path.display()
        ),
    }
}

fn occmap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args(args)
        .env("OCCMAP_NO_PROGRESS", "1")
        .output()
        .unwrap()
}

fn flaser(n: usize, pose: &str) -> String {
    let ranges = vec!["1.5"; n].join(" ");
    format!("FLASER {n} {ranges} {pose} 1.1 2.1 0.6 12.5 host 12.5\n")
}

/// Share of occupied cells with occupied neighbours on both sides in x and
/// in y: the inside of walls thicker than two cells, or of smeared walls.
fn thick_share(m: &occmap::Map) -> f64 {
    let occ = |c: [i32; 3]| m.state(c) == CellState::Occupied;
    let (mut n, mut thick) = (0u64, 0u64);
    for (c, _) in m.known_cells() {
        if !occ(c) {
            continue;
        }
        n += 1;
        let [x, y, z] = c;
        if occ([x - 1, y, z]) && occ([x + 1, y, z]) && occ([x, y - 1, z]) && occ([x, y + 1, z]) {
            thick += 1;
        }
    }
    thick as f64 / n.max(1) as f64
}

#[test]
fn intel_lab_maps_with_thin_walls_and_clf_is_blurred() {
    let opts = InputOptions::default();
    let config = MapConfig::new_2d(0.05);
    let gfs = load(&data("2d/intel.gfs.log"), &opts).unwrap();
    assert_eq!(gfs.measurements.len(), 910);
    let run = job::map_measurements(&config, Backend::Cpu, &gfs.measurements).unwrap();
    let s = run.map.summary();
    let share = thick_share(&run.map);
    eprintln!(
        "intel.gfs.log: {} occupied, {} free, thick share {share:.4}",
        s.occupied_cells, s.free_cells
    );
    // Walls one or two cells thick: 93 % of the occupied cells have at most
    // two occupied cells in a row through them on some axis (measured 6.4 %
    // inside 3x3 crosses: corners, pillars, furniture; 4.6 % when
    // no-returns cleared, eroding walls, before they were dropped).
    assert!(share < 0.07, "{share}");
    // The lab is about 30 m across: occupied cells stay within it.
    let occ: Vec<_> = run
        .map
        .known_cells()
        .filter(|(_, v)| run.map.state_of_value(*v) == CellState::Occupied)
        .collect();
    let span = |a: usize| {
        let lo = occ.iter().map(|(c, _)| c[a]).min().unwrap();
        let hi = occ.iter().map(|(c, _)| c[a]).max().unwrap();
        (hi - lo) as f64 * 0.05
    };
    assert!(
        span(0) < 45.0 && span(1) < 45.0,
        "{} x {}",
        span(0),
        span(1)
    );

    // The full raw log, bzip2, odometry only: the same lab, smeared.
    let clf = load(&data("2d/intel.clf.bz2"), &opts).unwrap();
    assert_eq!(clf.measurements.len(), 13_631);
    let Measurement::Laser(first) = &clf.measurements[0] else {
        panic!()
    };
    assert_eq!(first.range_max, 81.83, "no-return detected from the data");
    let run_clf = job::map_measurements(&config, Backend::Cpu, &clf.measurements).unwrap();
    let c = run_clf.map.summary();
    let clf_share = thick_share(&run_clf.map);
    eprintln!(
        "intel.clf.bz2: {} occupied, {} free, thick share {clf_share:.4}",
        c.occupied_cells, c.free_cells
    );
    // Odometry drift spreads the walls over more cells and a larger area.
    assert!(c.occupied_cells > s.occupied_cells);
    assert!(c.known_cells > 2 * s.known_cells);
    // ... and thickens them (measured 10.8 % against 6.4 % with no-returns
    // dropped; 11.9 % against 4.6 % when they cleared).
    assert!(clf_share > 1.5 * share, "{clf_share} vs {share}");
}

#[test]
fn carmen_bad_input_names_file_and_line() {
    let opts = InputOptions::default();
    let good = flaser(3, "1.0 2.0 0.5");
    let cases = [
        (
            "truncated.log",
            format!("{good}FLASER 3 1.5 1.5 1.5 1.0 2.0\n"),
            "line 2",
            "missing",
        ),
        (
            "nonnum.log",
            format!("{good}{}", flaser(3, "1.0 abc 0.5")),
            ":2",
            "`abc` is not a number",
        ),
        (
            "count.log",
            format!(
                "{good}{}",
                flaser(3, "1.0 2.0 0.5").replacen("FLASER 3", "FLASER 4", 1)
            ),
            ":2",
            "declares 4 beams but the line holds 3",
        ),
        (
            "nanpose.log",
            format!("{good}{}", flaser(3, "nan 2.0 0.5")),
            ":2",
            "not finite",
        ),
        (
            "infpose.log",
            format!("{}{good}", flaser(3, "1.0 2.0 inf")),
            ":1",
            "not finite",
        ),
    ];
    for (name, text, at, what) in &cases {
        let p = write(name, text);
        let e = load_err(&p, &opts);
        let at = if *at == "line 2" { ":2" } else { at };
        assert!(e.contains(&format!("{}{at}", p.display())), "{name}: {e}");
        assert!(e.contains(what), "{name}: {e}");
        // --skip-bad maps the rest and counts the bad line.
        let l = load(
            &p,
            &InputOptions {
                skip_bad: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(
            (l.measurements.len(), l.report.skipped.len()),
            (1, 1),
            "{name}"
        );
    }
    // Empty file; binary file as text; binary file forced to CARMEN.
    let e = load_err(&write("empty.log", ""), &opts);
    assert!(e.contains("empty"), "{e}");
    let bin = write(
        "bin.log",
        b"\x7fELF\x02\x01\x01\x00\x00\x00\xff\xfe\x00\x01",
    );
    let e = load_err(&bin, &opts);
    assert!(e.contains("unknown scan format"), "{e}");
    let forced = InputOptions {
        format: Some(InputFormat::Carmen),
        ..Default::default()
    };
    let e = load_err(&bin, &forced);
    assert!(
        e.contains("binary file passed as text") && e.contains("byte offset"),
        "{e}"
    );
}

#[test]
fn corrupt_bz2_is_an_error() {
    let real = std::fs::read(data("2d/intel.clf.bz2")).unwrap();
    // Cut off: the stream ends early.
    let cut = write("cut.clf.bz2", &real[..200_000]);
    let e = load_err(&cut, &InputOptions::default());
    assert!(e.contains("bz2"), "{e}");
    // Bytes flipped inside the first block: the block CRC fails.
    let mut bad = real[..300_000].to_vec();
    for b in &mut bad[1000..1100] {
        *b ^= 0x5a;
    }
    let flipped = write("flipped.clf.bz2", &bad);
    let e = load_err(&flipped, &InputOptions::default());
    assert!(e.contains("corrupt .bz2"), "{e}");
}

#[test]
fn cli_skip_bad_reports_the_count() {
    let good = flaser(3, "1.0 2.0 0.5");
    let p = write("mixed.log", format!("{good}{good}FLASER 3 x\n{good}"));
    let out = occmap(&["map", p.to_str().unwrap(), "--backend", "cpu", "--json"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("{}:3", p.display())), "{err}");
    let out = occmap(&[
        "map",
        p.to_str().unwrap(),
        "--backend",
        "cpu",
        "--skip-bad",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["skipped_readings"], 1);
    assert_eq!(v["stats"]["scans"], 3);
    assert!(String::from_utf8_lossy(&out.stderr).contains("skipped 1 bad reading"));
    // stderr is a pipe here: no progress bar, no escape codes, even unasked.
    let out = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args([
            "map",
            p.to_str().unwrap(),
            "--backend",
            "cpu",
            "--skip-bad",
            "--json",
        ])
        .env_remove("OCCMAP_NO_PROGRESS")
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(!out.stderr.contains(&0x1b) && !out.stdout.contains(&0x1b));
}

#[test]
fn octomap_scan_graph_and_log() {
    let g = load(
        &data("octomap/spherical_scan.graph"),
        &InputOptions::default(),
    )
    .unwrap();
    assert_eq!(g.measurements.len(), 1);
    let Measurement::Cloud(c) = &g.measurements[0] else {
        panic!()
    };
    assert_eq!(c.points.len(), 10_201);
    assert_eq!(c.translation, glam::DVec3::new(1.0, 0.0, -0.5));
    // Truncated: names the byte.
    let bytes = std::fs::read(data("octomap/spherical_scan.graph")).unwrap();
    let cut = write("cut.graph", &bytes[..5000]);
    let e = load_err(&cut, &InputOptions::default());
    assert!(
        e.contains("byte 4") && e.contains("declares 10201 points"),
        "{e}"
    );
    let e = graph::read_graph(Path::new("x.graph"), &bytes[..bytes.len() - 2])
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated at byte"), "{e}");
    // A point's dimension tag broken (point 7000 of the node): names its byte.
    let mut broken = bytes.clone();
    let at = 8 + 7000 * 28;
    broken[at..at + 4].copy_from_slice(&5u32.to_le_bytes());
    let e = graph::read_graph(Path::new("x.graph"), &broken)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("dimension tag at byte {at} is 5, expected 3")),
        "{e}"
    );

    // The plain-text log: two nodes, the second turned 90° about z.
    let log = "# log\nNODE 0 0 0 0 0 0\n1 0 0\n2 0 0\nNODE 1 1 0 0 0 1.5707963267948966\n1 0 0\n";
    let p = write("scans.log", log);
    let l = load(&p, &InputOptions::default()).unwrap();
    assert_eq!(l.measurements.len(), 2);
    let Measurement::Cloud(c) = &l.measurements[1] else {
        panic!()
    };
    let s = c.to_scan().unwrap();
    assert!(
        (s.rays[0].end - glam::DVec3::new(1.0, 2.0, 0.0)).length() < 1e-9,
        "{:?}",
        s.rays[0].end
    );
    let bad = write(
        "bad-scans.log",
        "NODE 0 0 0 0 0 0\n1 0\n1 2 x\nNODE 1 1 nan 0 0 0\n3 3 3\n",
    );
    let e = load_err(&bad, &InputOptions::default());
    assert!(e.contains(":2") && e.contains("missing"), "{e}");
    let l = load(
        &bad,
        &InputOptions {
            skip_bad: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(l.report.skipped.len(), 3);
    assert_eq!(l.measurements.len(), 1);
}

fn pcd_header(n: usize, data: &str) -> String {
    format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 1 2 3 0.7071067811865476 0 0 0.7071067811865476\nPOINTS {n}\nDATA {data}\n"
    )
}

#[test]
fn pcd_ascii_and_binary_with_viewpoint() {
    let pts = [[1.0f32, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]];
    let mut ascii = pcd_header(3, "ascii");
    for p in &pts {
        ascii += &format!("{} {} {} 7\n", p[0], p[1], p[2]);
    }
    let mut bin = pcd_header(3, "binary").into_bytes();
    for p in &pts {
        for v in [p[0], p[1], p[2], 7.0] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    for (name, bytes) in [
        ("a.pcd", ascii.clone().into_bytes()),
        ("b.pcd", bin.clone()),
    ] {
        let p = write(name, &bytes);
        let l = load(&p, &InputOptions::default()).unwrap();
        let Measurement::Cloud(c) = &l.measurements[0] else {
            panic!()
        };
        assert_eq!(c.points.len(), 3, "{name}");
        assert_eq!(c.translation, glam::DVec3::new(1.0, 2.0, 3.0));
        // VIEWPOINT turns 90° about z: x -> y.
        let s = c.to_scan().unwrap();
        assert!(
            (s.rays[0].end - glam::DVec3::new(1.0, 3.0, 3.0)).length() < 1e-9,
            "{:?}",
            s.rays[0].end
        );
    }
    // binary_compressed: columns (x x x, y y y, z z z, i i i), LZF with
    // literal runs and one back reference (the last two 7.0 intensities).
    let mut cols = Vec::new();
    for a in 0..3 {
        for p in &pts {
            cols.extend_from_slice(&p[a].to_le_bytes());
        }
    }
    cols.extend_from_slice(&7.0f32.to_le_bytes());
    // Literal runs hold at most 32 bytes.
    let mut lzf = Vec::new();
    for chunk in cols.chunks(32) {
        lzf.push((chunk.len() - 1) as u8);
        lzf.extend_from_slice(chunk);
    }
    // Copy 8 bytes from 4 back (overlapping): two more 7.0s.
    lzf.extend_from_slice(&[((8 - 2) << 5) as u8, 3]);
    let mut comp = pcd_header(3, "binary_compressed").into_bytes();
    comp.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
    comp.extend_from_slice(&48u32.to_le_bytes());
    comp.extend_from_slice(&lzf);
    let c = pcd::decode_pcd(Path::new("c.pcd"), &comp).unwrap();
    assert_eq!(c.points[1], glam::DVec3::new(0.0, 2.0, 0.0));
    assert_eq!(c.points[2], glam::DVec3::new(0.0, 0.0, 3.0));
    let mut bad = comp.clone();
    let last = bad.len() - 1;
    bad[last] = 200;
    let e = pcd::decode_pcd(Path::new("c.pcd"), &bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("corrupt LZF"), "{e}");
    // Header and data disagree.
    let short = ascii
        .replacen("POINTS 3", "POINTS 4", 1)
        .replacen("WIDTH 3", "WIDTH 4", 1);
    let e = load_err(&write("short.pcd", short), &InputOptions::default());
    assert!(e.contains("declares 4 points, the data holds 3"), "{e}");
    let e = load_err(
        &write("wh.pcd", ascii.replacen("WIDTH 3", "WIDTH 2", 1)),
        &InputOptions::default(),
    );
    assert!(e.contains("disagrees with WIDTH"), "{e}");
    let e = load_err(
        &write("cut.pcd", &bin[..bin.len() - 4]),
        &InputOptions::default(),
    );
    assert!(e.contains("the file holds 44"), "{e}");
    let row = ascii.replacen("0 2 0 7", "0 2 0", 1);
    let e = load_err(&write("row.pcd", row), &InputOptions::default());
    assert!(e.contains(":13") && e.contains("row has 3 values"), "{e}");
    let nn = ascii.replacen("0 2 0 7", "0 two 0 7", 1);
    let e = load_err(&write("nn.pcd", nn), &InputOptions::default());
    assert!(e.contains("`two` is not a number"), "{e}");
    let _ = pcd::decode_pcd(Path::new("x"), b"VERSION 0.7\n").unwrap_err();

    // A directory of clouds, one with a 4x4 pose file beside it that
    // overrides its VIEWPOINT; a bad one is skipped under --skip-bad.
    let dir = tmp("clouds");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("a.pcd"), &ascii).unwrap();
    std::fs::write(dir.join("b.pcd"), &bin).unwrap();
    std::fs::write(
        dir.join("b.pose.txt"),
        "1 0 0 5\n0 1 0 6\n0 0 1 7\n0 0 0 1\n",
    )
    .unwrap();
    std::fs::write(dir.join("c.pcd"), "VERSION 0.7\nFIELDS x\n").unwrap();
    let e = load_err(&dir, &InputOptions::default());
    assert!(e.contains("c.pcd"), "{e}");
    let l = load(
        &dir,
        &InputOptions {
            skip_bad: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((l.measurements.len(), l.report.skipped.len()), (2, 1));
    let Measurement::Cloud(b) = &l.measurements[1] else {
        panic!()
    };
    assert_eq!(b.translation, glam::DVec3::new(5.0, 6.0, 7.0));
}

#[test]
fn ply_ascii_and_binary() {
    let head = |f: &str| {
        format!("ply\nformat {f} 1.0\ncomment test\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n")
    };
    let ascii = head("ascii") + "1 2 3 255\n4 5 6 0\n";
    let mut le = head("binary_little_endian").into_bytes();
    let mut be = head("binary_big_endian").into_bytes();
    for p in [[1.0f32, 2.0, 3.0], [4.0, 5.0, 6.0]] {
        for v in p {
            le.extend_from_slice(&v.to_le_bytes());
            be.extend_from_slice(&v.to_be_bytes());
        }
        le.push(9);
        be.push(9);
    }
    for (name, b) in [
        ("a.ply", ascii.clone().into_bytes()),
        ("le.ply", le.clone()),
        ("be.ply", be),
    ] {
        let c = ply::decode_ply(Path::new(name), &b).unwrap();
        assert_eq!(
            c.points,
            vec![
                glam::DVec3::new(1.0, 2.0, 3.0),
                glam::DVec3::new(4.0, 5.0, 6.0)
            ],
            "{name}"
        );
    }
    let p = write("cut.ply", &le[..le.len() - 3]);
    let e = load_err(&p, &InputOptions::default());
    assert!(e.contains("declares 2 vertices"), "{e}");
}

fn depth_dir(name: &str, frames: &[(&str, image::DynamicImage)]) -> PathBuf {
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("camera-intrinsics.txt"),
        "100 0 2\n0 100 2\n0 0 1\n",
    )
    .unwrap();
    for (f, img) in frames {
        img.save(dir.join(format!("{f}.depth.png"))).unwrap();
        std::fs::write(
            dir.join(format!("{f}.pose.txt")),
            "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
        )
        .unwrap();
    }
    dir
}

#[test]
fn depth_frames_synthetic_and_bad_bit_depth() {
    let d16 = image::DynamicImage::ImageLuma16(image::ImageBuffer::from_fn(4, 4, |u, v| {
        image::Luma([if u == 0 && v == 0 { 0 } else { 2000 }])
    }));
    let d8 =
        image::DynamicImage::ImageLuma8(image::ImageBuffer::from_pixel(4, 4, image::Luma([20])));
    let dir = depth_dir("depth-ok", &[("frame-000000", d16.clone())]);
    let l = load(&dir, &InputOptions::default()).unwrap();
    let Measurement::Cloud(c) = &l.measurements[0] else {
        panic!()
    };
    assert_eq!(c.points.len(), 15, "raw 0 is no reading");
    // Pixel (2, 2) is the principal point: straight ahead at 2 m.
    assert!(c.points.contains(&glam::DVec3::new(0.0, 0.0, 2.0)));
    let trunc = InputOptions {
        depth: depth::DepthOptions {
            trunc: Some(1.5),
            ..Default::default()
        },
        ..Default::default()
    };
    let Measurement::Cloud(c) = &load(&dir, &trunc).unwrap().measurements[0] else {
        panic!()
    };
    assert!(c.points.is_empty());

    let dir = depth_dir("depth-bad", &[("frame-000000", d16), ("frame-000001", d8)]);
    let e = load_err(&dir, &InputOptions::default());
    assert!(
        e.contains("frame-000001.depth.png") && e.contains("16-bit") && e.contains("L8"),
        "{e}"
    );
    let l = load(
        &dir,
        &InputOptions {
            skip_bad: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((l.measurements.len(), l.report.skipped.len()), (1, 1));
}

#[test]
fn rgbd_studyroom_maps_to_a_room() {
    let opts = InputOptions {
        depth: depth::DepthOptions {
            stride: 4,
            ..Default::default()
        },
        up: occmap::input::Up::Y,
        ..Default::default()
    };
    let l = load(&data("3d/rgbd_studyroom"), &opts).unwrap();
    assert_eq!(l.measurements.len(), 5);
    assert_eq!(
        occmap::sensor::dims_of(&l.measurements),
        occmap::Dims::Three
    );
    let run =
        job::map_measurements(&MapConfig::new_3d(0.05), Backend::Cpu, &l.measurements).unwrap();
    let s = run.map.summary();
    let (lo, hi) = (s.bounds_min.unwrap(), s.bounds_max.unwrap());
    eprintln!("studyroom: {s:?}");
    // A room: a few metres across, about 2.5-4 m from floor to ceiling.
    assert!(s.occupied_cells > 10_000, "{s:?}");
    let height = hi[2] - lo[2];
    assert!((2.0..4.5).contains(&height), "{height}");
    assert!(
        hi[0] - lo[0] < 12.0 && hi[1] - lo[1] < 12.0,
        "{lo:?} {hi:?}"
    );
}

/// A ROS map_server style reader: YAML keys, P5 PGM, trinary thresholds.
fn read_map_server(yaml: &Path) -> (f64, [f64; 3], u32, u32, Vec<Option<bool>>) {
    let text = std::fs::read_to_string(yaml).unwrap();
    let get = |k: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{k}: ")))
            .unwrap_or_else(|| panic!("no {k}"))
            .to_string()
    };
    let res: f64 = get("resolution").parse().unwrap();
    let o: Vec<f64> = get("origin")
        .trim_matches(|c| c == '[' || c == ']')
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect();
    let occ_t: f64 = get("occupied_thresh").parse().unwrap();
    let free_t: f64 = get("free_thresh").parse().unwrap();
    assert_eq!(get("negate"), "0");
    let pgm = std::fs::read(yaml.with_file_name(get("image"))).unwrap();
    // P5 header: magic, comments, width height, maxval, one whitespace byte.
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while pgm[i].is_ascii_whitespace() {
            i += 1;
        }
        if pgm[i] == b'#' {
            while pgm[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let s = i;
        while !pgm[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&pgm[s..i]).into_owned());
    }
    assert_eq!(fields[0], "P5");
    let (w, h): (u32, u32) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let px = &pgm[i + 1..];
    assert_eq!(px.len(), (w * h) as usize);
    let cells = px
        .iter()
        .map(|&v| {
            let p = (255.0 - v as f64) / 255.0;
            if p > occ_t {
                Some(true)
            } else if p < free_t {
                Some(false)
            } else {
                None
            }
        })
        .collect();
    (res, [o[0], o[1], o[2]], w, h, cells)
}

#[test]
fn pgm_yaml_export_reads_back_like_map_server() {
    let l = load(&data("2d/intel.gfs.log"), &InputOptions::default()).unwrap();
    let run = job::map_measurements(
        &MapConfig::new_2d(0.05),
        Backend::Cpu,
        &l.measurements[..200],
    )
    .unwrap();
    let occ = tmp("intel200.occ");
    occmap::io::occ::write_occ(&run.map, &occ).unwrap();
    let out = tmp("intel200.pgm");
    let o = occmap(&["export", occ.to_str().unwrap(), out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (res, origin, w, h, cells) = read_map_server(&pgm::yaml_path(&out));
    assert_eq!(res, 0.05);
    let s = run.map.summary();
    let lo = s.bounds_min.unwrap();
    assert!(
        (origin[0] - lo[0]).abs() < 1e-9 && (origin[1] - lo[1]).abs() < 1e-9,
        "{origin:?} {lo:?}"
    );
    // Every pixel: the state of the cell under its centre.
    let mut known = 0;
    for row in 0..h {
        for col in 0..w {
            let x = origin[0] + (col as f64 + 0.5) * res;
            let y = origin[1] + ((h - 1 - row) as f64 + 0.5) * res;
            let c = occmap::testing::key::cell_of([x, y, 0.0], res);
            let want = match run.map.state(c) {
                CellState::Occupied => Some(true),
                CellState::Free => Some(false),
                CellState::Unknown => None,
            };
            known += want.is_some() as u64;
            assert_eq!(cells[(row * w + col) as usize], want, "pixel {col},{row}");
        }
    }
    assert_eq!(known, s.known_cells);
}

#[test]
fn npy_export_has_numpy_header_and_values() {
    let mut m = occmap::Map::new(MapConfig::new_3d(0.1));
    let f = m.config.fixed();
    m.set([-1, 2, 3], f.l_max);
    m.set([1, 2, 4], f.l_min);
    let p = tmp("m.npy");
    npy::write_npy(&m, &p, npy::NpyValues::Probability, None).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    assert_eq!((10 + hl) % 64, 0);
    let header = std::str::from_utf8(&b[10..10 + hl]).unwrap();
    assert!(
        header.contains("'descr': '<f4'") && header.contains("'shape': (2, 1, 3)"),
        "{header}"
    );
    let vals: Vec<f32> = b[10 + hl..]
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(vals.len(), 6);
    assert!((vals[0] as f64 - 0.971).abs() < 1e-3, "{vals:?}"); // z=3, x=-1
    assert!(vals[1].is_nan() && vals[2].is_nan());
    assert!((vals[5] as f64 - 0.1192).abs() < 1e-3, "{vals:?}"); // z=4, x=1
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(npy::sidecar_path(&p)).unwrap()).unwrap();
    assert_eq!(meta["axes"], "zyx");
    let o = meta["origin"].as_array().unwrap();
    assert!(
        (o[0].as_f64().unwrap() + 0.1).abs() < 1e-12
            && (o[2].as_f64().unwrap() - 0.3).abs() < 1e-12
    );
}

#[test]
fn carmen_pose_conventions() {
    let line = flaser(3, "1.0 2.0 0.5");
    let p = write("poses.log", &line);
    let odom = InputOptions {
        pose: carmen::PoseSource::Odometry,
        ..Default::default()
    };
    let Measurement::Laser(l) = &load(&p, &odom).unwrap().measurements[0] else {
        panic!()
    };
    assert_eq!((l.pose.x, l.pose.y, l.pose.theta), (1.1, 2.1, 0.6));
    let Measurement::Laser(l) = &load(&p, &InputOptions::default()).unwrap().measurements[0] else {
        panic!()
    };
    assert_eq!((l.pose.x, l.pose.y, l.pose.theta), (1.0, 2.0, 0.5));
    // No saturation value in a tiny log: the SICK default.
    assert_eq!(l.range_max, carmen::SICK_NO_RETURN);
}

/// Where to cut a file of `len` bytes: every length up to 400, then 200
/// spread over the rest, and the last 64 (a file that ends a few bytes
/// early is the likeliest damage).
fn cuts(len: usize) -> Vec<usize> {
    let mut c: Vec<usize> = (0..len.min(400)).collect();
    c.extend((0..200).map(|i| 400 + i * len.saturating_sub(400) / 200));
    c.extend(len.saturating_sub(64)..len);
    c.retain(|&n| n < len);
    c.sort_unstable();
    c.dedup();
    c
}

#[test]
fn decoders_reject_cut_input_and_never_panic_on_scrambled_input() {
    use occmap::io::bt;
    let p = Path::new("fuzz");
    let mut pcd_bin = pcd_header(2, "binary").into_bytes();
    pcd_bin.extend_from_slice(&[0u8; 32]);
    let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    ply.extend_from_slice(&[0u8; 24]);
    let graph_bytes = std::fs::read(data("octomap/spherical_scan.graph")).unwrap();
    let bt_bytes = std::fs::read(data("octomap/geb079.bt")).unwrap();
    type Decoder = fn(&Path, &[u8]) -> bool;
    let decoders: [(&str, Decoder); 4] = [
        ("pcd", |p, b| pcd::decode_pcd(p, b).is_ok()),
        ("ply", |p, b| ply::decode_ply(p, b).is_ok()),
        ("graph", |p, b| graph::read_graph(p, b).is_ok()),
        ("bt", |p, b| {
            bt::decode_bt(b, p).is_ok_and(|t| t.to_map(p).is_ok())
        }),
    ];
    // A scan graph's edges are optional: the file may end after its nodes.
    let clouds = graph::read_graph(p, &graph_bytes).unwrap();
    let graph_nodes_end = graph::encode_graph(&clouds).unwrap().len() - 4;
    let inputs = [&pcd_bin, &ply, &graph_bytes, &bt_bytes];
    for (i, input) in inputs.iter().enumerate() {
        let (name, own) = decoders[i];
        // The whole file is read by its own decoder and by no other.
        for (j, (other, decode)) in decoders.iter().enumerate() {
            assert_eq!(
                decode(p, input),
                i == j,
                "{other} decoder on a whole {name} file"
            );
        }
        // A file cut short is refused by every decoder (its own included),
        // whatever the cut: never a partial cloud or map.
        for cut in cuts(input.len()) {
            if name == "graph" && cut == graph_nodes_end {
                assert!(own(p, &input[..cut]), "a scan graph without edges");
                continue;
            }
            for (other, decode) in &decoders {
                assert!(
                    !decode(p, &input[..cut]),
                    "{other} decoder accepted a {name} file cut to {cut} of {} bytes",
                    input.len()
                );
            }
        }
        // Scrambled bytes at random places (xorshift: deterministic) may
        // still be a valid file; no decoder may panic on them, and one that
        // was cut short as well is still refused.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..300 {
            let mut b = input.to_vec();
            for _ in 0..4 {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                let at = (seed as usize) % b.len();
                b[at] = (seed >> 32) as u8;
            }
            for (_, decode) in &decoders {
                decode(p, &b);
            }
            let cut = (seed >> 8) as usize % b.len();
            if !(name == "graph" && cut == graph_nodes_end) {
                assert!(!own(p, &b[..cut]), "{name}: scrambled and cut to {cut}");
            }
        }
    }
}

/// A binary PCD of `pts` (x y z intensity, f32), as PCL's `writeBinary`
/// writes it: the file is rounded up to whole 4096-byte pages, zero padded.
fn pcl_binary(pts: &[[f32; 3]]) -> Vec<u8> {
    let mut b = pcd_header(pts.len(), "binary").into_bytes();
    for p in pts {
        for v in [p[0], p[1], p[2], 1.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b.resize(b.len().div_ceil(4096) * 4096, 0);
    b
}

#[test]
fn pcd_padded_as_pcl_writes_it_is_read_and_reported_with_verbose() {
    let pts = [[1.0f32, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]];
    let bytes = pcl_binary(&pts);
    assert_eq!(bytes.len(), 4096);
    let p = write("pcl.pcd", &bytes);
    let d = pcd::load_pcd(&p, pcd::DEFAULT_MAX_DATA_BYTES).unwrap();
    assert_eq!(d.cloud.points.len(), 3);
    assert_eq!(d.cloud.points[2], glam::DVec3::new(0.0, 0.0, 3.0));
    let pad = 4096 - (pcd_header(3, "binary").len() + 48);
    assert!(
        d.notes[0].contains(&format!("{pad} bytes of padding")),
        "{:?}",
        d.notes
    );
    // The CLI tells only when asked.
    let out = tmp("pcl.occ");
    let args = [
        "map",
        p.to_str().unwrap(),
        "--backend",
        "cpu",
        "-o",
        out.to_str().unwrap(),
    ];
    let o = occmap(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("padding"));
    let o = occmap(&[&args[..], &["--verbose"]].concat());
    assert!(String::from_utf8_lossy(&o.stderr).contains("bytes of padding after the data"));
    // binary_compressed is padded the same way: the block's own size says
    // where the data ends.
    let mut comp = pcd_header(1, "binary_compressed").into_bytes();
    let raw: Vec<u8> = [1.0f32, 2.0, 3.0, 4.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    comp.extend_from_slice(&17u32.to_le_bytes());
    comp.extend_from_slice(&16u32.to_le_bytes());
    comp.push(15);
    comp.extend_from_slice(&raw);
    comp.resize(4096, 0);
    let d = pcd::decode_pcd_with(Path::new("c.pcd"), &comp, pcd::DEFAULT_MAX_DATA_BYTES).unwrap();
    assert_eq!(d.cloud.points, vec![glam::DVec3::new(1.0, 2.0, 3.0)]);
    assert_eq!(d.notes.len(), 1);
}

fn pcd_err(bytes: &[u8], limit: u64) -> String {
    match pcd::decode_pcd_with(Path::new("bad.pcd"), bytes, limit) {
        Err(e @ Error::Input { .. }) => e.to_string(),
        other => panic!("expected an input error, got {other:?}"),
    }
}

#[test]
fn pcd_header_sizes_are_checked_before_anything_is_allocated() {
    // 211 bytes declaring 4 GB of raw data in a compressed block: refused
    // from the sizes alone (a 4 GB buffer is never asked for).
    let head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 357913941\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 357913941\nDATA binary_compressed\n";
    let mut b = head.as_bytes().to_vec();
    b.extend_from_slice(&40u32.to_le_bytes());
    b.extend_from_slice(&(357_913_941u32 * 12).to_le_bytes());
    b.resize(211, 0);
    let e = pcd_err(&b, pcd::DEFAULT_MAX_DATA_BYTES);
    assert!(e.contains("more than LZF can hold"), "{e}");
    // Through the CLI under a 1 GB address-space limit: the same refusal,
    // not an allocation failure (abort).
    let tiny = write("tiny-4gb.pcd", &b);
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 1000000; exec '{}' map '{}' --backend cpu --json",
            env!("CARGO_BIN_EXE_occmap"),
            tiny.display()
        ))
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("more than LZF can hold"));
    // The same under a smaller limit: refused by the limit, naming POINTS.
    let e = pcd_err(&b, 1 << 20);
    assert!(
        e.contains(":9") && e.contains("POINTS") && e.contains("over the limit of 1048576 bytes"),
        "{e}"
    );
    // The limit from the command line.
    let p = write("big.pcd", pcl_binary(&[[1.0, 2.0, 3.0]; 10]));
    let o = occmap(&[
        "map",
        p.to_str().unwrap(),
        "--json",
        "--max-cloud-bytes",
        "100",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("160 bytes), over the limit of 100 bytes"));
    // A padding field of SIZE 2^64 - 1: the record size overflows.
    let junk = "VERSION 0.7\nFIELDS x y z _\nSIZE 4 4 4 18446744073709551615\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n";
    let e = pcd_err(junk.as_bytes(), pcd::DEFAULT_MAX_DATA_BYTES);
    assert!(
        e.contains("bad.pcd:3") && e.contains("field `SIZE`") && e.contains("overflows"),
        "{e}"
    );
    // COUNT 2^63 of a 4-byte field: size x count overflows.
    let junk = "VERSION 0.7\nFIELDS x y z _\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 9223372036854775808\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n";
    let e = pcd_err(junk.as_bytes(), pcd::DEFAULT_MAX_DATA_BYTES);
    assert!(
        e.contains("bad.pcd:5")
            && e.contains("field `COUNT`")
            && e.contains("COUNT 9223372036854775808 overflows"),
        "{e}"
    );
    // Points x record overflows only in u128: still a clear refusal.
    let junk = "VERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 18446744073709551615\nDATA binary\n";
    let e = pcd_err(junk.as_bytes(), pcd::DEFAULT_MAX_DATA_BYTES);
    assert!(e.contains(":6") && e.contains("over the limit"), "{e}");
}

#[test]
fn world_frame_clouds_keep_their_points_and_start_rays_at_the_viewpoint() {
    // A wall at x = 4.05 m in the world, seen from a sensor at (1, 0.5,
    // 0.55) that is turned 90° about z; the points are stored in the world
    // frame, VIEWPOINT gives only the sensor.
    let mut text = String::new();
    let mut n = 0;
    for i in 0..20 {
        for k in 0..10 {
            text += &format!(
                "4.05 {} {}\n",
                -0.45 + 0.1 * i as f64,
                0.05 + 0.1 * k as f64
            );
            n += 1;
        }
    }
    let body = format!(
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 1 0.5 0.55 0.7071067811865476 0 0 0.7071067811865476\nPOINTS {n}\nDATA ascii\n{text}"
    );
    let p = write("world.pcd", &body);
    let ply_body = format!(
        "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n{text}"
    );
    let ply_path = write("world.ply", &ply_body);
    // A PLY has no VIEWPOINT: the pose file beside it places the sensor.
    write(
        "world.pose.txt",
        "0 -1 0 1\n1 0 0 0.5\n0 0 1 0.55\n0 0 0 1\n",
    );
    let config = MapConfig::new_3d(0.1);
    for path in [&p, &ply_path] {
        let opts = InputOptions {
            cloud_frame: input::CloudFrame::World,
            ..Default::default()
        };
        let ms = input::load_input(path, &opts).unwrap().measurements;
        let run = job::map_measurements(&config, Backend::Cpu, &ms).unwrap();
        let m = &run.map;
        let occupied: Vec<_> = m
            .known_cells()
            .filter(|(_, v)| m.state_of_value(*v) == CellState::Occupied)
            .map(|(c, _)| c)
            .collect();
        // Every wall point is a cell of the wall, at x = 40 (4.0 to 4.1 m).
        assert_eq!(occupied.len(), 200, "{}", path.display());
        assert!(occupied.iter().all(|c| c[0] == 40), "{occupied:?}");
        // The rays start at the sensor: its cell and the cells in front of
        // the wall are free, nothing behind the sensor is known.
        assert_eq!(m.state([10, 5, 5]), CellState::Free);
        assert_eq!(m.state([30, 5, 5]), CellState::Free);
        assert!(m.known_cells().all(|(c, _)| c[0] >= 10 && c[0] <= 40));
        // Read as sensor-frame points (PCL's meaning), the same file puts
        // the wall elsewhere: turned 90° and moved by the pose.
        let ms = input::load_input(path, &InputOptions::default())
            .unwrap()
            .measurements;
        let m = job::map_measurements(&config, Backend::Cpu, &ms)
            .unwrap()
            .map;
        assert!(m
            .known_cells()
            .filter(|(_, v)| m.state_of_value(*v) == CellState::Occupied)
            .all(|(c, _)| c[1] == 45));
    }
    // The flag on the command line.
    let out = tmp("world.occ");
    let o = occmap(&[
        "map",
        p.to_str().unwrap(),
        "--cloud-frame",
        "world",
        "--resolution",
        "0.1",
        "--backend",
        "cpu",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = occmap::io::read_map(&out).unwrap();
    assert_eq!(m.state([40, 0, 0]), CellState::Occupied);
}
