//! Issue 12's defects, each as it was reported: far rays, bad poses under
//! `--skip-bad`, the far-apart `.occ` that panicked `export .pgm`, a `.bt`
//! too large to expand, BOMs, control bytes and long numbers in messages,
//! angles that lose beam precision, and the no-return rule. Map outcomes
//! are checked on both backends and must be equal.

mod common;

use common::cli::text;

use glam::DVec3;
use occmap::sensor::{LaserScan, Pose2};
use occmap::{Backend, Error, Map, MapConfig, Mapper, Ray, Scan};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn occmap(dir: &Path, args: &[&str]) -> Output {
    occmap_env(dir, args, &[])
}

fn occmap_env(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_occmap"));
    c.current_dir(dir).args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run occmap")
}

fn tmp(name: &str) -> PathBuf {
    common::cli::tmp("bad", name)
}

/// A FLASER line of 180 beams, each reading `r`, at pose (x, 0, theta).
fn flaser(x: f64, theta: f64, r: &str) -> String {
    let ranges = vec![r; 180].join(" ");
    format!("FLASER 180 {ranges} {x} 0 {theta} {x} 0 {theta} 1.0 host 1.0\n")
}

fn both(config: &MapConfig, scans: &[Scan]) -> Map {
    common::assert_parity(config, scans, 1, "GPU and CPU")
}

#[test]
fn far_rays_are_cut_at_max_range_on_both_backends() {
    let config = MapConfig {
        max_range: 10.0,
        ..MapConfig::default()
    };
    let o = DVec3::ZERO;
    // A plain long ray, and ends whose squared length overflows: 1e200,
    // and 1e308 seen from -1e308 (the difference itself overflows).
    let want = both(
        &config,
        &[Scan {
            rays: vec![Ray::hit(o, DVec3::new(1000.0, 0.0, 0.0))],
            dropped: 0,
        }],
    );
    assert!(want.summary().free_cells >= 190, "{:?}", want.summary());
    for end in [DVec3::new(1e200, 0.0, 0.0), DVec3::new(f64::MAX, 0.0, 0.0)] {
        let got = both(
            &config,
            &[Scan {
                rays: vec![Ray::hit(o, end)],
                dropped: 0,
            }],
        );
        assert!(occmap::compare(&want, &got).is_exact(), "end {end:?}");
    }
    // The same through a laser: 180 beams of 1e200 m clear a 10 m disc.
    let scan = LaserScan {
        pose: Pose2::new(0.0, 0.0, 0.0),
        angle_min: 0.0,
        angle_increment: std::f64::consts::TAU / 180.0,
        ranges: vec![1e200; 180],
        range_min: 0.0,
        range_max: 1e300,
        timestamp: 0.0,
    };
    let map = both(&config, &[scan.to_scan().unwrap()]);
    let s = map.summary();
    // pi * (10 m / 5 cm)^2 = 125,664 cells; the beams leave gaps far out.
    assert!(s.free_cells > 20_000 && s.occupied_cells == 0, "{s:?}");
}

#[test]
fn far_readings_of_every_sensor_clear_space() {
    let d = tmp("far");
    // FLASER: 180 x 1e200 (taken as the no-return value, so misses when
    // no-returns clear).
    std::fs::write(d.join("far.log"), flaser(0.0, 0.0, "1e200")).unwrap();
    let o = occmap(
        &d,
        &[
            "map",
            "far.log",
            "--backend",
            "cpu",
            "--json",
            "--clear-no-return",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["map"]["free_cells"].as_u64().unwrap() > 20_000, "{v}");
    // The note about the no-return value is short too.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("1e200") && !err.contains("0000000000"),
        "{err}"
    );

    // A scene whose laser reaches 1e160 m.
    let scene =
        std::fs::read_to_string(format!("{}/scenes/small.toml", env!("CARGO_MANIFEST_DIR")))
            .unwrap()
            .replace("range_max = 12.0", "range_max = 1e160");
    std::fs::write(d.join("far.toml"), scene).unwrap();
    let o = occmap(&d, &["map", "far.toml", "--backend", "cpu", "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["map"]["free_cells"].as_u64().unwrap() > 10_000, "{v}");

    // Depth frames: fx = 1e-300 and --depth-scale 1e300 put points past
    // 1e154 m (or past f64 when turned into the map frame: dropped).
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/3d/rgbd_studyroom");
    let frames = d.join("frames");
    std::fs::create_dir(&frames).unwrap();
    for f in ["frame-000000.depth.png", "frame-000000.pose.txt"] {
        std::fs::copy(src.join(f), frames.join(f)).unwrap();
    }
    let k = std::fs::read_to_string(src.join("camera-intrinsics.txt")).unwrap();
    for (intrinsics, scale) in [(k.clone(), "1e300"), (tiny_fx(&k), "0.001")] {
        std::fs::write(frames.join("camera-intrinsics.txt"), intrinsics).unwrap();
        let args = [
            "map",
            "frames",
            "--backend",
            "cpu",
            "--resolution",
            "0.1",
            "--max-range",
            "3",
            "--depth-stride",
            "8",
            "--depth-scale",
            scale,
            "--json",
        ];
        let o = occmap(&d, &args);
        assert!(o.status.success(), "{}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let free = v["map"]["free_cells"].as_u64().unwrap();
        let dropped = v["stats"]["dropped"].as_u64().unwrap();
        assert!(free > 100 || dropped > 0, "scale {scale}: {v}");
        assert!(free > 0, "nothing cleared: {v}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}

/// The intrinsics with fx (the first number) replaced by 1e-300.
fn tiny_fx(k: &str) -> String {
    let mut nums: Vec<String> = k.split_whitespace().map(String::from).collect();
    nums[0] = "1e-300".into();
    format!(
        "{} {} {}\n{} {} {}\n{} {} {}\n",
        nums[0], nums[1], nums[2], nums[3], nums[4], nums[5], nums[6], nums[7], nums[8]
    )
}

#[test]
fn out_of_range_poses_name_the_line_and_are_skipped_with_skip_bad() {
    let d = tmp("poses");
    let good = flaser(1.0, 0.0, "3.0");
    let log = format!("{good}{}{good}", flaser(1e12, 0.0, "3.0"));
    std::fs::write(d.join("p.log"), log).unwrap();
    let o = occmap(&d, &["map", "p.log", "--backend", "cpu", "-o", "m.occ"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("p.log:2") && t.contains("field `x`"), "{t}");
    assert!(t.contains("1e12"), "{t}");
    assert!(
        !t.contains("000000000000"),
        "a number printed digit by digit: {t}"
    );

    // --skip-bad: the two good scans are mapped, the bad one counted, and
    // the map equals the map of the good lines alone (both backends).
    std::fs::write(d.join("good.log"), format!("{good}{good}")).unwrap();
    for backend in ["cpu", "gpu"] {
        let o = occmap(
            &d,
            &[
                "map",
                "p.log",
                "--backend",
                backend,
                "--skip-bad",
                "-o",
                "skip.occ",
            ],
        );
        assert!(o.status.success(), "{}", text(&o));
        assert!(text(&o).contains("skipped 1 bad reading"), "{}", text(&o));
        let o = occmap(
            &d,
            &["map", "good.log", "--backend", backend, "-o", "good.occ"],
        );
        assert!(o.status.success(), "{}", text(&o));
        let o = occmap(&d, &["compare", "skip.occ", "good.occ", "--exact"]);
        assert!(o.status.success(), "{backend}: {}", text(&o));
    }

    // A 3D input (a scan graph log) whose NODE is far out: named by file.
    let glog = "NODE 1e12 0 0 0 0 0\n1 0 0\nNODE 0 0 0 0 0 0\n1 0 0\n";
    std::fs::write(d.join("far.graph.log"), glog).unwrap();
    let o = occmap(&d, &["map", "far.graph.log", "--backend", "cpu", "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("far.graph.log"), "{}", text(&o));
    assert!(
        text(&o).contains("farther from the map origin"),
        "{}",
        text(&o)
    );
    let o = occmap(
        &d,
        &[
            "map",
            "far.graph.log",
            "--backend",
            "cpu",
            "--skip-bad",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("skipped 1 bad reading"), "{}", text(&o));

    // The library backstop: a mapper never gets such a scan silently.
    let config = MapConfig::default();
    let mut runner = occmap::job::Runner::new(Mapper::new(config, Backend::Cpu).unwrap(), None);
    let far = occmap::sensor::Measurement::Laser(LaserScan {
        pose: Pose2::new(1e12, 0.0, 0.0),
        angle_min: 0.0,
        angle_increment: 0.1,
        ranges: vec![1.0; 3],
        range_min: 0.0,
        range_max: 30.0,
        timestamp: 0.0,
    });
    match runner.insert(&far) {
        Err(Error::Invalid {
            what: "pose",
            reason,
        }) => {
            assert!(reason.contains("scan 0"), "{reason}")
        }
        r => panic!("expected a pose error, got {r:?}"),
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn far_apart_bricks_give_clean_errors_in_every_export() {
    let d = tmp("far-occ");
    let mut map = Map::new(MapConfig::default());
    // Brick keys (-2^26, -2^26, 0) and (2^26 - 1, 2^26 - 1, 0) of 32 x 32 cells.
    map.set([i32::MIN, i32::MIN, 0], 100);
    map.set([i32::MAX, i32::MAX, 0], -100);
    occmap::io::occ::write_occ(&map, &d.join("far.occ")).unwrap();
    for (args, want) in [
        (vec!["export", "far.occ", "far.pgm"], "pixels"),
        (vec!["export", "far.occ", "far.npy"], ""),
        (vec!["render", "far.occ", "-o", "far.png"], ""),
    ] {
        let o = occmap(&d, &args);
        let t = text(&o);
        assert!(!t.contains("panicked"), "{args:?}: {t}");
        assert!(matches!(o.status.code(), Some(1 | 2)), "{args:?}: {t}");
        assert!(t.contains(want), "{args:?}: {t}");
    }
    // The PGM limit is the cell limit, and it is configurable.
    let o = occmap_env(
        &d,
        &["export", "far.occ", "far.pgm"],
        &[("OCCMAP_MAX_CELLS", "64")],
    );
    assert!(text(&o).contains("OCCMAP_MAX_CELLS"), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn info_reports_a_bt_too_large_to_expand() {
    let d = tmp("big-bt");
    let bt = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/octomap/geb079.bt");
    let bt = bt.to_str().unwrap();
    // With the cell limit below the tree's cells, the tree is not expanded
    // but still reported (as it is over 2^30 cells at the default limit).
    let env = [("OCCMAP_MAX_CELLS", "1000")];
    let o = occmap_env(&d, &["info", bt], &env);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("not expanded"), "{}", text(&o));
    let o = occmap_env(&d, &["info", bt, "--json"], &env);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["format"], "bt");
    assert!(v["map"].is_null(), "{v}");
    assert!(v["occupied_cells"].as_u64().unwrap() > 1000, "{v}");
    // Commands that need the cells say which limit stops them.
    let o = occmap_env(&d, &["render", bt, "-o", "x.png"], &env);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("OCCMAP_MAX_CELLS"), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_bom_is_accepted_in_every_text_input() {
    let d = tmp("bom");
    let log = flaser(1.0, 0.0, "3.0");
    std::fs::write(d.join("plain.log"), &log).unwrap();
    std::fs::write(d.join("bom.log"), format!("\u{feff}{log}")).unwrap();
    std::fs::write(d.join("bom.graph.log"), "\u{feff}NODE 0 0 0 0 0 0\n1 0 0\n").unwrap();
    for f in ["plain.log", "bom.log"] {
        let o = occmap(
            &d,
            &["map", f, "--backend", "cpu", "-o", &format!("{f}.occ")],
        );
        assert!(o.status.success(), "{f}: {}", text(&o));
    }
    let o = occmap(&d, &["compare", "plain.log.occ", "bom.log.occ", "--exact"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(&d, &["map", "bom.graph.log", "--backend", "cpu", "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    // Camera intrinsics and poses with a BOM.
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/3d/rgbd_studyroom");
    let frames = d.join("frames");
    std::fs::create_dir(&frames).unwrap();
    std::fs::copy(
        src.join("frame-000000.depth.png"),
        frames.join("frame-000000.depth.png"),
    )
    .unwrap();
    for f in ["camera-intrinsics.txt", "frame-000000.pose.txt"] {
        let t = std::fs::read_to_string(src.join(f)).unwrap();
        std::fs::write(frames.join(f), format!("\u{feff}{t}")).unwrap();
    }
    let o = occmap(
        &d,
        &[
            "map",
            "frames",
            "--backend",
            "cpu",
            "--resolution",
            "0.1",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn control_bytes_are_never_echoed_raw() {
    let d = tmp("controls");
    std::fs::write(
        d.join("c.log"),
        "FLASER 3 1.0 \x1b[2J 2.0 0 0 0 0 0 0 1 h 1\n",
    )
    .unwrap();
    let o = occmap(&d, &["map", "c.log", "--backend", "cpu", "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(!t.contains('\x1b'), "raw escape byte in {t:?}");
    assert!(t.contains("\\u{1b}"), "{t}");
    assert!(t.contains("c.log:1") && t.contains("range[1]"), "{t}");
    // A 300-character token is cut, not echoed whole.
    let long = "x".repeat(300);
    std::fs::write(
        d.join("l.log"),
        format!("FLASER 1 {long} 0 0 0 0 0 0 1 h 1\n"),
    )
    .unwrap();
    let o = occmap(&d, &["map", "l.log", "--backend", "cpu", "--json"]);
    assert!(text(&o).len() < 400, "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn large_numbers_are_printed_short() {
    assert_eq!(occmap::text::num(1e200), "1e200");
    assert_eq!(occmap::text::num(-2.5e-300), "-2.5e-300");
    assert_eq!(occmap::text::num(30.0), "30");
    assert_eq!(occmap::text::num(0.05), "0.05");
    let d = tmp("numbers");
    let line = "ROBOTLASER1 0 0 1 0.1 1e200 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 1 h 1\n";
    std::fs::write(d.join("r.log"), line.replace("1e200", "-1e200")).unwrap();
    let o = occmap(&d, &["map", "r.log", "--backend", "cpu", "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("-1e200"), "{}", text(&o));
    assert!(!text(&o).contains("0000000000"), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn angles_that_lose_beam_precision_are_refused() {
    let d = tmp("angles");
    std::fs::write(d.join("t.log"), flaser(0.0, 1e30, "3.0")).unwrap();
    let o = occmap(&d, &["map", "t.log", "--backend", "cpu", "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("t.log:1") && t.contains("field `theta`"), "{t}");
    assert!(t.contains("1e30"), "{t}");
    // ROBOTLASER1 with an angular step of 1e30 over 3 beams.
    let line = "ROBOTLASER1 0 0 1 1e30 30 0 0 3 1 1 1 0 0 0 0 0 0 0 0 0 0 0 0 1 h 1\n";
    std::fs::write(d.join("s.log"), line).unwrap();
    let o = occmap(&d, &["map", "s.log", "--backend", "cpu", "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("field `angular_res`"), "{}", text(&o));
    // --skip-bad skips such a line like any other bad one.
    let log = format!("{}{}", flaser(0.0, 1e30, "3.0"), flaser(0.0, 0.0, "3.0"));
    std::fs::write(d.join("m.log"), log).unwrap();
    let o = occmap(
        &d,
        &["map", "m.log", "--backend", "cpu", "--skip-bad", "--json"],
    );
    assert!(o.status.success(), "{}", text(&o));
    // The library says so too.
    let scan = LaserScan {
        pose: Pose2::new(0.0, 0.0, 1e30),
        angle_min: 0.0,
        angle_increment: 0.01,
        ranges: vec![1.0; 10],
        range_min: 0.0,
        range_max: 30.0,
        timestamp: 0.0,
    };
    assert!(scan.to_scan().is_err());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_wall_at_one_range_is_not_the_no_return_value() {
    // A robot facing a short wall at exactly 5.0 m, seen again and again:
    // the beams near straight ahead read 5.00 (cm quantised), the rest hit
    // the room around it at 1-4.99 m. 5.0 is the largest reading and
    // recurs, but readings do not pile up at it: it is a wall.
    let mut scans = Vec::new();
    for s in 0..200 {
        let (angle_min, angle_increment) = occmap::io::carmen::flaser_angles(180);
        let ranges = (0..180)
            .map(|i| {
                let a: f64 = angle_min + i as f64 * angle_increment;
                if a.abs() < 0.02 {
                    5.0
                } else {
                    let r = 1.0 + ((i * 7 + s * 3) % 400) as f64 / 100.0;
                    (r.min(4.99) * 100.0).round() / 100.0
                }
            })
            .collect();
        scans.push(LaserScan {
            pose: Pose2::new(0.0, 0.0, 0.0),
            angle_min,
            angle_increment,
            ranges,
            range_min: 0.0,
            range_max: 81.83,
            timestamp: s as f64,
        });
    }
    assert_eq!(
        occmap::io::carmen::detect_no_return(scans.iter()),
        occmap::io::carmen::SICK_NO_RETURN
    );
    // Saturation proper: many beams read the same maximum, few just below.
    for s in &mut scans {
        for r in s.ranges.iter_mut().skip(100) {
            *r = 5.6;
        }
    }
    assert_eq!(occmap::io::carmen::detect_no_return(scans.iter()), 5.6);
}

#[test]
fn cloud_points_past_f64_in_the_map_frame_are_dropped() {
    // A cloud's point past f64 in the map frame is dropped and counted.
    let c = occmap::sensor::PointCloud {
        points: vec![
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(f64::MAX, f64::MAX, 0.0),
        ],
        sensor_origin: DVec3::ZERO,
        translation: DVec3::new(f64::MAX, 0.0, 0.0),
        rotation: glam::DQuat::IDENTITY,
    };
    let s = c.to_scan().unwrap();
    assert_eq!((s.rays.len(), s.dropped), (1, 1));
}

// ---- Issue 19: no aborts under a memory cap ----

/// `occmap ARGS` in `dir` with its address space capped at `kib` KiB
/// (`ulimit -v`), as a user with a memory limit runs it.
fn occmap_capped(dir: &Path, kib: u64, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new("sh");
    c.current_dir(dir)
        .arg("-c")
        .arg(format!("ulimit -v {kib} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_occmap"))
        .args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run occmap")
}

/// A 4 GB address-space cap (the probe).
const CAP_4G: u64 = 4_000_000;

/// Ended cleanly: exit 1 or 2, an error message, no abort or panic.
fn assert_clean_failure(o: &Output, what: &str) {
    let t = text(o);
    assert!(
        matches!(o.status.code(), Some(1 | 2)),
        "{what}: {:?} {t}",
        o.status
    );
    assert!(t.contains("occmap: error"), "{what}: {t}");
    assert!(
        !t.contains("memory allocation of") && !t.contains("panicked"),
        "{what}: {t}"
    );
}

/// A `.bt` of one occupied leaf at depth 6: 2^10 cells per axis, 2^30 in
/// all (the default cell limit, so it is expanded), in 70-odd bytes.
fn tiny_bt() -> Vec<u8> {
    let mut b = b"# Octomap OcTree binary file\nid OcTree\nsize 7\nres 0.1\ndata\n".to_vec();
    // Depths 0..=4: child 0 is an inner node; depth 5: child 0 an occupied leaf.
    for _ in 0..5 {
        b.extend([0x03, 0x00]);
    }
    b.extend([0x02, 0x00]);
    b
}

/// The same tree as an `.ot`: each node its log-odds and its child mask.
fn tiny_ot() -> Vec<u8> {
    let mut b = b"# Octomap OcTree file\nid OcTree\nsize 7\nres 0.1\ndata\n".to_vec();
    for depth in 0..=6 {
        b.extend(2.0f32.to_le_bytes());
        b.push(if depth < 6 { 0x01 } else { 0x00 });
    }
    b
}

#[test]
fn tiny_trees_that_expand_to_2_30_cells_fail_cleanly_under_a_4gb_cap() {
    let d = tmp("tiny-tree");
    std::fs::write(d.join("tiny.bt"), tiny_bt()).unwrap();
    std::fs::write(d.join("tiny.ot"), tiny_ot()).unwrap();
    assert!(std::fs::metadata(d.join("tiny.bt")).unwrap().len() < 100);
    // Uncapped, `info` reads the tree's facts: 2^30 cells, one leaf.
    let o = occmap(&d, &["info", "tiny.bt", "--json"]);
    let t = text(&o);
    assert!(t.contains("1073741824"), "{t}");
    for tree in ["tiny.bt", "tiny.ot"] {
        for args in [
            vec!["info", tree],
            vec!["export", tree, "x.occ"],
            vec!["render", tree, "-o", "x.png"],
            vec!["query", tree, "--point", "0,0,0"],
            vec!["compare", tree, tree],
        ] {
            let o = occmap_capped(&d, CAP_4G, &args, &[]);
            assert_clean_failure(&o, &format!("{args:?}"));
            assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o));
            assert!(
                text(&o).contains("out of memory") && text(&o).contains("1073741824 cells"),
                "{args:?}: {}",
                text(&o)
            );
        }
    }
    assert!(!d.join("x.occ").exists() && !d.join("x.png").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn ot_expansion_honours_the_cell_limit_as_bt_does() {
    let d = tmp("ot-limit");
    std::fs::write(d.join("tiny.bt"), tiny_bt()).unwrap();
    std::fs::write(d.join("tiny.ot"), tiny_ot()).unwrap();
    for tree in ["tiny.bt", "tiny.ot"] {
        let o = occmap_env(
            &d,
            &["render", tree, "-o", "x.png"],
            &[("OCCMAP_MAX_CELLS", "1M")],
        );
        assert_eq!(o.status.code(), Some(2), "{tree}: {}", text(&o));
        assert!(
            text(&o).contains("OCCMAP_MAX_CELLS"),
            "{tree}: {}",
            text(&o)
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

/// A bzip2 file of `copies` streams, each ten FLASER lines of 100,000
/// beams that read -1 (no reading): 300 KB of text per scan, 800 KB
/// parsed. A multi-stream file decompresses as one.
fn flaser_bomb(copies: usize) -> Vec<u8> {
    use std::io::Write;
    let line = format!("FLASER 100000 {}0 0 0 0 0 0 1 h 1\n", "-1 ".repeat(100_000));
    let mut enc = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::fast());
    enc.write_all(line.repeat(10).as_bytes()).unwrap();
    enc.finish().unwrap().repeat(copies)
}

#[test]
fn a_bzip2_flaser_bomb_streams_in_bounded_memory() {
    // 1,400 scans, 420 MB of text: kept whole, their parsed ranges alone
    // (1.1 GB) are over a 1 GB cap; streamed, they map in a few MB. (A
    // bomb past a 4 GB cap takes four times as long to decompress and
    // shows the same.)
    let d = tmp("bz2-bomb");
    let bomb = flaser_bomb(140);
    assert!(bomb.len() < 1 << 20, "{}", bomb.len());
    std::fs::write(d.join("bomb.log.bz2"), bomb).unwrap();
    let o = occmap_capped(
        &d,
        1_000_000,
        &["map", "bomb.log.bz2", "--backend", "cpu", "-o", "bomb.occ"],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("1,400 scans"), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn pgm_export_of_far_bricks_past_memory_fails_cleanly() {
    // Two cells 370,000 apart: a 137 GB picture once the cell limit is
    // raised past it.
    let d = tmp("far-pgm");
    let mut map = Map::new(MapConfig::default());
    map.set([-185_000, -185_000, 0], 100);
    map.set([185_000, 185_000, 0], -100);
    occmap::io::occ::write_occ(&map, &d.join("far.occ")).unwrap();
    let env = [("OCCMAP_MAX_CELLS", "1024G")];
    for args in [
        vec!["export", "far.occ", "far.pgm"],
        vec!["export", "far.occ", "far.npy"],
        vec!["render", "far.occ", "-o", "far.png"],
    ] {
        let o = occmap_capped(&d, CAP_4G, &args, &env);
        assert_clean_failure(&o, &format!("{args:?}"));
    }
    let o = occmap_capped(&d, CAP_4G, &["export", "far.occ", "far.pgm"], &env);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("out of memory"), "{}", text(&o));
    assert!(!d.join("far.pgm").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

// ---- Issue 19: map outputs ----

/// A tiny log beside its map outputs.
fn log_dir(name: &str) -> PathBuf {
    let d = tmp(name);
    std::fs::write(d.join("scan.log"), flaser(0.0, 0.0, "3.0")).unwrap();
    d
}

#[test]
fn map_outputs_take_their_format_from_the_extension_or_are_refused() {
    let d = log_dir("out-ext");
    // -o x.bt is a .bt (OctoMap's), not .occ bytes under that name.
    let o = occmap(&d, &["map", "scan.log", "-o", "x.bt"]);
    assert!(o.status.success(), "{}", text(&o));
    let bytes = std::fs::read(d.join("x.bt")).unwrap();
    assert!(occmap::io::bt::is_bt(&bytes), "{:?}", &bytes[..16]);
    for (out, magic) in [("x.ot", "# Octomap OcTree file"), ("x.png", "\u{89}PNG")] {
        let o = occmap(&d, &["map", "scan.log", "-o", out]);
        assert!(o.status.success(), "{}", text(&o));
        let b = std::fs::read(d.join(out)).unwrap();
        let want: Vec<u8> = if out.ends_with("png") {
            b"\x89PNG".to_vec()
        } else {
            magic.as_bytes().to_vec()
        };
        assert!(b.starts_with(&want), "{out}");
    }
    // Wrong or unknown extensions are refused before the mapping.
    for args in [
        vec!["-o", "a.pgm"],
        vec!["--png", "a.occ"],
        vec!["--bt", "a.ot"],
        vec!["--ot", "a.png"],
    ] {
        let mut a = vec!["map", "scan.log"];
        a.extend(&args);
        let o = occmap(&d, &a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(
            text(&o).contains("the extension picks the format"),
            "{}",
            text(&o)
        );
        assert!(!text(&o).contains("scans"), "mapped first: {}", text(&o));
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_failing_output_is_found_before_mapping_and_nothing_is_written() {
    let d = log_dir("out-check");
    std::fs::create_dir(d.join("adir.bt")).unwrap();
    let fifo = d.join("noreader.bt");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    for bad in ["adir.bt", "noreader.bt", "/proc/x.bt", "missing/x.bt"] {
        let o = occmap(&d, &["map", "scan.log", "-o", "new.occ", "--bt", bad]);
        assert!(
            matches!(o.status.code(), Some(1 | 2)),
            "{bad}: {}",
            text(&o)
        );
        assert!(
            !text(&o).contains("scans"),
            "{bad}: mapped first: {}",
            text(&o)
        );
        assert!(!d.join("new.occ").exists(), "{bad}: new.occ was written");
    }
    // A missing folder is made only when asked.
    assert!(!d.join("missing").exists());
    let o = occmap(&d, &["map", "scan.log", "--bt", "missing/x.bt", "--mkdir"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(d.join("missing/x.bt").is_file());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn an_output_that_is_also_an_input_is_refused() {
    let d = log_dir("out-in");
    // A log named like a map (formats are told by content).
    std::fs::copy(d.join("scan.log"), d.join("log.occ")).unwrap();
    let before = std::fs::read(d.join("log.occ")).unwrap();
    for (args, why) in [
        (vec!["map", "log.occ", "-o", "log.occ"], "also an input"),
        (vec!["map", "log.occ", "-o", "./log.occ"], "also an input"),
        (
            vec!["map", "log.occ", "-o", "a.bt", "--bt", "a.bt"],
            "two outputs",
        ),
    ] {
        let o = occmap(&d, &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(why), "{args:?}: {}", text(&o));
    }
    assert_eq!(std::fs::read(d.join("log.occ")).unwrap(), before);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn latin1_bytes_in_fields_nobody_parses_are_tolerated() {
    let d = tmp("latin1");
    let scan = flaser(0.0, 0.0, "3.0");
    std::fs::write(d.join("clean.log"), &scan).unwrap();
    // A Latin-1 byte (0xE9, é) in a comment, a PARAM line, an ODOM line
    // and the FLASER line's host field.
    let mut log = b"# caf\xe9 log\nPARAM robot_name K\xf6ln\nODOM 0 0 0 0 0 0 1 h\xe9 1\n".to_vec();
    let (before, after) = scan.split_once(" host ").unwrap();
    log.extend(before.as_bytes());
    log.extend(b" h\xe9st ");
    log.extend(after.as_bytes());
    std::fs::write(d.join("latin1.log"), &log).unwrap();
    for f in ["clean.log", "latin1.log"] {
        let o = occmap(&d, &["map", f, "-o", &format!("{f}.occ")]);
        assert!(o.status.success(), "{f}: {}", text(&o));
    }
    let o = occmap(
        &d,
        &["compare", "--exact", "clean.log.occ", "latin1.log.occ"],
    );
    assert!(o.status.success(), "{}", text(&o));
    // A NUL byte still says binary.
    std::fs::write(d.join("nul.log"), b"FLASER 1 1.0\n\x00\x01binary").unwrap();
    let o = occmap(&d, &["map", "nul.log", "--format", "carmen", "-o", "n.occ"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("binary file passed as text"),
        "{}",
        text(&o)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn folders_are_read_in_natural_order() {
    let mut v: Vec<PathBuf> = ["f10.pcd", "f2.pcd", "f1.pcd", "f11.pcd", "g.pcd", "f02.pcd"]
        .iter()
        .map(PathBuf::from)
        .collect();
    v.sort_by(|a, b| occmap::io::natural_order(a, b));
    let names: Vec<_> = v.iter().map(|p| p.to_str().unwrap()).collect();
    assert_eq!(
        names,
        ["f1.pcd", "f02.pcd", "f2.pcd", "f10.pcd", "f11.pcd", "g.pcd"]
    );
}

#[test]
fn a_bom_is_accepted_in_pcd_and_ply() {
    let d = tmp("bom-clouds");
    let pcd = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n\
               WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 0 0\n0 1 0\n";
    let ply = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
               property float z\nend_header\n1 0 0\n0 1 0\n";
    for (name, body) in [("a.pcd", pcd), ("a.ply", ply)] {
        std::fs::write(d.join(name), format!("\u{FEFF}{body}")).unwrap();
        let o = occmap(&d, &["map", name, "--json"]);
        assert!(o.status.success(), "{name}: {}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["map"]["occupied_cells"], 2, "{name}: {v}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_limit_variable_that_is_not_utf8_is_an_error() {
    use std::os::unix::ffi::OsStrExt;
    let d = log_dir("env-utf8");
    let o = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .current_dir(&d)
        .args(["map", "scan.log", "-o", "x.occ"])
        .env("OCCMAP_MAX_BEAMS", std::ffi::OsStr::from_bytes(b"10\xff"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("OCCMAP_MAX_BEAMS"), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_short_line_with_a_large_beam_count_says_so_without_negative_counts() {
    let d = tmp("short-line");
    std::fs::write(d.join("s.log"), "FLASER 99999 1 2 3 host 1\n").unwrap();
    let o = occmap(&d, &["map", "s.log", "-o", "x.occ"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("holds only 7 fields"), "{}", text(&o));
    assert!(!text(&o).contains("holds -"), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}
