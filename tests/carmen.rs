//! CARMEN logs: round trip, bad input, and the real Intel lab log.

use occmap::io::carmen::{load_carmen, read_carmen, write_carmen, CarmenOptions, SICK_NO_RETURN};
use occmap::sensor::{LaserScan, Pose2};
use occmap::sim::{default_scene, simulate};
use occmap::Error;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

const INTEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/2d/intel.gfs.log");

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("occmap-carmen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn read(text: &str) -> occmap::Result<Vec<LaserScan>> {
    read_carmen(Path::new("t.log"), text, &CarmenOptions::default())
}

/// Reads `text`, expects an input error, returns (line, field, reason).
fn input_error(text: &str) -> (usize, String, String) {
    match read(text) {
        Err(Error::Input {
            line,
            field,
            reason,
            ..
        }) => (line, field, reason),
        other => panic!("expected an input error, got {other:?}"),
    }
}

/// A valid FLASER line with `n` ranges of 1.0 (line 2 of the text below).
fn flaser(n: usize) -> String {
    let ranges = vec!["1.5"; n].join(" ");
    format!("FLASER {n} {ranges} 1.0 2.0 0.5 1.1 2.1 0.6 12.5 host 12.5")
}

#[test]
fn round_trip_is_lossless() {
    let mut scans = simulate(
        &occmap::sim::Scene::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/small.toml"
        )))
        .unwrap(),
    )
    .unwrap();
    // Awkward values too: tiny, huge, negative zero, a partial fov, another range_min.
    scans[1].ranges[0] = 1e-300;
    scans[1].ranges[1] = -0.0;
    scans[1].pose = Pose2::new(-1.0 / 3.0, 1e15 + 0.1, -PI);
    scans[2].angle_min = -1.234567890123;
    scans[2].angle_increment = 0.1 / 7.0;
    scans[2].range_min = 0.2;
    scans[3].ranges.clear();
    let path = tmp("round.log");
    write_carmen(&path, &scans).unwrap();
    let back = load_carmen(&path, &CarmenOptions::default()).unwrap();
    assert_eq!(back.len(), scans.len());
    for (a, b) in scans.iter().zip(&back) {
        assert_eq!(a, b);
        for (x, y) in a.ranges.iter().zip(&b.ranges) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
    }
}

#[test]
fn round_trip_keeps_nan_and_inf() {
    let scan = LaserScan {
        pose: Pose2::new(1.0, 2.0, 3.0),
        angle_min: -1.0,
        angle_increment: 0.5,
        ranges: vec![f64::NAN, f64::INFINITY, -1.0, f64::NEG_INFINITY],
        range_min: 0.0,
        range_max: 30.0,
        timestamp: 4.0,
    };
    let path = tmp("nan.log");
    write_carmen(&path, std::slice::from_ref(&scan)).unwrap();
    let back = load_carmen(&path, &CarmenOptions::default()).unwrap();
    let r = &back[0].ranges;
    assert!(r[0].is_nan());
    assert_eq!(&r[1..], &[f64::INFINITY, -1.0, f64::NEG_INFINITY]);
}

#[test]
fn default_scene_round_trips() {
    let scans = simulate(&default_scene()).unwrap();
    let path = tmp("floor.log");
    write_carmen(&path, &scans).unwrap();
    assert_eq!(
        load_carmen(&path, &CarmenOptions::default()).unwrap(),
        scans
    );
}

#[test]
fn flaser_geometry_and_defaults() {
    let text = format!(
        "# comment\n{}\nODOM 0 0 0 0 0 0 1 h 1\n\nPARAM x y\n",
        flaser(180)
    );
    let scans = read(&text).unwrap();
    assert_eq!(scans.len(), 1);
    let s = &scans[0];
    assert_eq!(s.pose, Pose2::new(1.0, 2.0, 0.5));
    assert_eq!(s.ranges.len(), 180);
    assert_eq!(s.angle_min, -PI / 2.0);
    assert_eq!(s.angle_increment, PI / 180.0);
    assert_eq!(s.range_max, SICK_NO_RETURN);
    assert_eq!(s.range_min, 0.0);
    assert_eq!(s.timestamp, 12.5);
    for (n, inc) in [
        (181, PI / 180.0),
        (360, PI / 360.0),
        (361, PI / 360.0),
        (100, PI / 99.0),
    ] {
        let s = &read(&flaser(n)).unwrap()[0];
        assert_eq!(
            (s.angle_min, s.angle_increment),
            (-PI / 2.0, inc),
            "n = {n}"
        );
    }
    let opts = CarmenOptions {
        no_return: Some(50.0),
        ..Default::default()
    };
    let s = &read_carmen(Path::new("t"), &flaser(180), &opts).unwrap()[0];
    assert_eq!(s.range_max, 50.0);
}

#[test]
fn odd_ranges_are_kept() {
    let line = flaser(4).replacen("1.5 1.5 1.5 1.5", "nan inf -2 NaN", 1);
    let s = &read(&line).unwrap()[0];
    assert!(s.ranges[0].is_nan() && s.ranges[3].is_nan());
    assert_eq!(s.ranges[1..3], [f64::INFINITY, -2.0]);
}

#[test]
fn bad_lines_name_line_and_field() {
    let good = flaser(40);
    let ranges = vec!["1.5"; 40].join(" ");
    let cut_ranges = vec!["1.5"; 37].join(" ");
    let cases: Vec<(String, &str)> = vec![
        // Truncated inside the ranges and inside the poses.
        (format!("FLASER 40 {cut_ranges}"), "range[37]"),
        (format!("FLASER 40 {ranges} 1.0 2.0 0.5"), "odom_x"),
        (
            format!("FLASER 40 {ranges} 1.0 2.0 0.5 1 2 3 12.5 host"),
            "logger_timestamp",
        ),
        ("FLASER".to_string(), "n"),
        // Not numbers.
        (good.replacen("1.5", "x1.5", 1), "range[0]"),
        (good.replace(" 2.0 0.5 ", " 2.0 abc "), "theta"),
        (good.replace(" 1.1 ", " ? "), "odom_x"),
        // Declared count off by one either way.
        (good.replacen("FLASER 40", "FLASER 41", 1), "n"),
        (good.replacen("FLASER 40", "FLASER 39", 1), "n"),
        // Negative, fractional, absurd counts.
        (good.replacen("FLASER 40", "FLASER -40", 1), "n"),
        (good.replacen("FLASER 40", "FLASER 4.5", 1), "n"),
        (good.replacen("FLASER 40", "FLASER 99999999999", 1), "n"),
        // Non-finite pose.
        (good.replace(" 1.0 2.0 0.5 ", " nan 2.0 0.5 "), "x"),
        (good.replace(" 1.0 2.0 0.5 ", " 1.0 inf 0.5 "), "y"),
        (good.replace(" 1.0 2.0 0.5 ", " 1.0 2.0 -inf "), "theta"),
        // Extra field after the end.
        (format!("{good} 7"), "logger_timestamp"),
    ];
    for (line, want) in cases {
        let text = format!("# header\n{good}\n{line}\n{good}\n");
        let (l, field, reason) = input_error(&text);
        assert_eq!((l, field.as_str()), (3, want), "{line}: {reason}");
    }
}

#[test]
fn bad_robotlaser_lines() {
    let scan = LaserScan {
        pose: Pose2::new(1.0, 2.0, 3.0),
        angle_min: -1.0,
        angle_increment: 0.5,
        ranges: vec![1.0, 2.0, 3.0, 4.0],
        range_min: 0.0,
        range_max: 30.0,
        timestamp: 4.0,
    };
    let path = tmp("rl.log");
    write_carmen(&path, std::slice::from_ref(&scan)).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let line = text.lines().find(|l| l.starts_with("ROBOTLASER1")).unwrap();
    assert_eq!(read(line).unwrap(), vec![scan]);
    let cases = [
        (line.replace(" 4 1 2 3 4 0 ", " 5 1 2 3 4 0 "), "n"),
        (
            line.replace(" 1 2 3 4 0 1 2 3 ", " 1 2 3 4 0 nan 2 3 "),
            "laser_x",
        ),
        (
            line.replace(" 1 2 3 4 0 1 2 3 ", " 1 2 3 4 0 1 2 inf "),
            "laser_theta",
        ),
        (line.replace(" 1 2 3 4 0 ", " 1 2 x 4 0 "), "range[2]"),
        (line.replace(" 30 ", " -30 "), "max_range"),
        (line[..line.len() - 20].to_string(), "tv"),
    ];
    for (bad, want) in cases {
        let (l, field, reason) = input_error(&bad);
        assert_eq!((l, field.as_str()), (1, want), "{bad}: {reason}");
    }
    // With remissions: they are read past, not mistaken for the pose.
    let with_rem = line.replace(" 1 2 3 4 0 ", " 1 2 3 4 2 0.5 0.6 ");
    assert_eq!(read(&with_rem).unwrap()[0].pose, Pose2::new(1.0, 2.0, 3.0));
}

#[test]
fn binary_file_is_refused() {
    let path = tmp("bin.log");
    std::fs::write(&path, b"FLASER 1 1.0\n\xff\xfe\x00binary").unwrap();
    match load_carmen(&path, &CarmenOptions::default()) {
        Err(Error::Input { line, reason, .. }) => {
            assert_eq!(line, 2);
            assert!(reason.contains("binary file passed as text"), "{reason}");
            assert!(reason.contains("13"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn intel_lab_log() {
    let scans = load_carmen(Path::new(INTEL), &CarmenOptions::default()).unwrap();
    assert_eq!(scans.len(), 910);
    assert!(scans.iter().all(|s| s.ranges.len() == 180));
    let first = &scans[0];
    assert_eq!(first.pose, Pose2::new(0.600266, -0.0320327, -0.354665));
    assert_eq!(first.ranges[0], 1.09);
    assert_eq!(first.ranges[179], 1.23);
    assert_eq!(first.timestamp, 32.9068);
    assert_eq!(first.range_max, SICK_NO_RETURN);
    assert_eq!(
        (first.angle_min, first.angle_increment),
        (-PI / 2.0, PI / 180.0)
    );
    let last = &scans[909];
    assert_eq!(last.pose, Pose2::new(-0.596494, -0.101202, 0.0119294));
    assert_eq!(last.timestamp, 2683.77);
    // Some beams saw nothing: they read the SICK no-return value.
    assert!(scans
        .iter()
        .flat_map(|s| &s.ranges)
        .any(|&r| r >= first.range_max));
}
