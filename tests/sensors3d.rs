//! 3D sensors: the spinning lidar and the pinhole depth camera, their
//! configs checked field by field, and their rays against hand-computed ones.

use glam::{DQuat, DVec3};
use occmap::sensor::optical_to_body;
use occmap::sensor::Measurement;
use occmap::sensor::{
    beam_direction, DepthImage, Intrinsics, LidarScan, PinholeCamera, Pose3, SpinningLidar,
};
use occmap::{Error, MapConfig, RayKind};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

const EPS: f64 = 1e-12;

fn config_field(e: Error) -> &'static str {
    match e {
        Error::Config { field, .. } => field,
        e => panic!("expected a config error, got {e}"),
    }
}

fn pose(t: DVec3, q: DQuat) -> Pose3 {
    Pose3 {
        translation: t,
        rotation: q,
    }
}

fn os1_64() -> SpinningLidar {
    SpinningLidar::uniform(
        64,
        16.6f64.to_radians(),
        (-16.6f64).to_radians(),
        1024,
        0.3,
        100.0,
    )
    .unwrap()
}

#[test]
fn lidar_config_is_checked_field_by_field() {
    let up = 0.2;
    let down = -0.2;
    let cases: Vec<(occmap::Result<SpinningLidar>, &str)> = vec![
        (
            SpinningLidar::uniform(0, up, down, 16, 0.0, 10.0),
            "lidar.beams",
        ),
        (
            SpinningLidar::uniform(5000, up, down, 16, 0.0, 10.0),
            "lidar.beams",
        ),
        (
            SpinningLidar::uniform(4, f64::NAN, down, 16, 0.0, 10.0),
            "lidar.fov_up",
        ),
        (
            SpinningLidar::uniform(4, 2.0, down, 16, 0.0, 10.0),
            "lidar.fov_up",
        ),
        (
            SpinningLidar::uniform(4, up, -1.7, 16, 0.0, 10.0),
            "lidar.fov_down",
        ),
        (
            SpinningLidar::uniform(4, down, up, 16, 0.0, 10.0),
            "lidar.fov_down",
        ),
        (
            SpinningLidar::uniform(4, up, down, 0, 0.0, 10.0),
            "lidar.azimuth_steps",
        ),
        (
            SpinningLidar::uniform(4, up, down, 16, -1.0, 10.0),
            "lidar.range_min",
        ),
        (
            SpinningLidar::uniform(4, up, down, 16, f64::INFINITY, 10.0),
            "lidar.range_min",
        ),
        (
            SpinningLidar::uniform(4, up, down, 16, 2.0, 2.0),
            "lidar.range_max",
        ),
        (
            SpinningLidar::uniform(4, up, down, 16, 0.0, f64::NAN),
            "lidar.range_max",
        ),
        (
            SpinningLidar::new(vec![], 16, 0.0, 10.0),
            "lidar.elevations",
        ),
        (
            SpinningLidar::new(vec![0.1, f64::NAN], 16, 0.0, 10.0),
            "lidar.elevations",
        ),
        (
            SpinningLidar::new(vec![0.1, -1.6], 16, 0.0, 10.0),
            "lidar.elevations",
        ),
    ];
    for (i, (r, field)) in cases.into_iter().enumerate() {
        let e = r
            .err()
            .unwrap_or_else(|| panic!("case {i} ({field}) accepted"));
        assert_eq!(config_field(e), field, "case {i}");
    }
    assert!(SpinningLidar::new(vec![FRAC_PI_2, -FRAC_PI_2], 1, 0.0, 1.0).is_ok());
}

#[test]
fn lidar_elevations_and_azimuths() {
    let l = os1_64();
    assert_eq!(l.beams(), 64);
    assert_eq!(l.rays_per_scan(), 65_536);
    let e = l.elevations();
    assert!(
        (e[0] - 16.6f64.to_radians()).abs() < EPS,
        "first beam is the top"
    );
    assert!(
        (e[63] + 16.6f64.to_radians()).abs() < EPS,
        "last beam is the bottom"
    );
    assert!(e.windows(2).all(|w| w[1] < w[0]));
    assert_eq!(l.azimuth(0), 0.0);
    assert!((l.azimuth(256) - FRAC_PI_2).abs() < EPS);
    // The turn wraps: the last step is one step short of a full circle.
    assert!((l.azimuth(1023) - (TAU - TAU / 1024.0)).abs() < EPS);
    // Row-major: reading 1024 is beam 1 at azimuth 0.
    assert_eq!(l.direction(1024), beam_direction(e[1], 0.0));
    assert_eq!(l.direction(1023), beam_direction(e[0], l.azimuth(1023)));
    // One beam sits at fov_up.
    let one = SpinningLidar::uniform(1, 0.1, -0.1, 8, 0.0, 1.0).unwrap();
    assert_eq!(one.elevations(), &[0.1]);
}

#[test]
fn beam_direction_by_hand() {
    let d = beam_direction(0.0, 0.0);
    assert!((d - DVec3::X).length() < EPS);
    let d = beam_direction(0.0, FRAC_PI_2);
    assert!((d - DVec3::Y).length() < EPS);
    let d = beam_direction(FRAC_PI_2, 1.0);
    assert!((d - DVec3::Z).length() < EPS);
    // 30 degrees up, 45 degrees left: (cos 30 cos 45, cos 30 sin 45, sin 30).
    let d = beam_direction(PI / 6.0, PI / 4.0);
    let c = 3f64.sqrt() / 2.0 * 2f64.sqrt() / 2.0;
    assert!((d - DVec3::new(c, c, 0.5)).length() < EPS);
    assert!((d.length() - 1.0).abs() < EPS);
}

fn small_lidar() -> SpinningLidar {
    // Beams at +10 and -10 degrees, 4 azimuth steps (0, 90, 180, 270).
    SpinningLidar::new(
        vec![10f64.to_radians(), (-10f64).to_radians()],
        4,
        0.5,
        20.0,
    )
    .unwrap()
}

#[test]
fn lidar_scan_rays_hits_misses_and_drops() {
    let l = small_lidar();
    let t = DVec3::new(1.0, 2.0, 3.0);
    // Turned 90 degrees left: the sensor's +x is the map's +y.
    let q = DQuat::from_rotation_z(FRAC_PI_2);
    let ranges = vec![
        5.0,           // beam 0, az 0: hit
        20.0,          // at range_max: miss
        30.0,          // past it: miss at range_max
        f64::NAN,      // no return: miss
        0.0,           // beam 1: no return (Ouster reports 0)
        -1.0,          // no return
        f64::INFINITY, // no return
        0.2,           // below range_min: dropped
    ];
    let scan = LidarScan {
        lidar: l.clone(),
        ranges,
        pose: pose(t, q),
    }
    .to_scan()
    .unwrap();
    assert_eq!(scan.rays.len(), 7);
    assert_eq!(scan.dropped, 1);
    let kinds: Vec<RayKind> = scan.rays.iter().map(|r| r.kind).collect();
    assert_eq!(kinds[0], RayKind::Hit);
    assert!(kinds[1..].iter().all(|k| *k == RayKind::Miss));
    for r in &scan.rays {
        assert_eq!(r.origin, t);
    }
    // Hit: 5 m along (cos 10, 0, sin 10) turned to (0, cos 10, sin 10).
    let e = 10f64.to_radians();
    let want = t + 5.0 * DVec3::new(0.0, e.cos(), e.sin());
    assert!((scan.rays[0].end - want).length() < 1e-12);
    // Misses end at range_max.
    for r in &scan.rays[1..] {
        assert!(((r.end - r.origin).length() - 20.0).abs() < 1e-12);
    }
    // Beam 0 az 1 (90 degrees) turned by 90: along -x.
    let want = t + 20.0 * DVec3::new(-e.cos(), 0.0, e.sin());
    assert!((scan.rays[1].end - want).length() < 1e-12);
}

#[test]
fn lidar_no_returns_follow_ignore_no_return() {
    let l = small_lidar();
    let m = Measurement::Lidar(LidarScan {
        lidar: l,
        ranges: vec![5.0, f64::NAN, 0.0, 25.0, 3.0, 4.0, 0.1, 6.0],
        pose: pose(DVec3::ZERO, DQuat::IDENTITY),
    });
    let mut config = MapConfig::new_3d(0.1);
    let all = m.to_scan(&config).unwrap();
    assert_eq!((all.rays.len(), all.dropped), (7, 1));
    config.ignore_no_return = true;
    let hits = m.to_scan(&config).unwrap();
    assert_eq!((hits.rays.len(), hits.dropped), (4, 4));
    assert!(hits.rays.iter().all(|r| r.kind == RayKind::Hit));
}

#[test]
fn lidar_scan_errors() {
    let l = small_lidar();
    let bad_len = LidarScan {
        lidar: l.clone(),
        ranges: vec![1.0; 7],
        pose: pose(DVec3::ZERO, DQuat::IDENTITY),
    };
    assert!(bad_len.to_scan().unwrap_err().to_string().contains("8"));
    let bad_pose = LidarScan {
        lidar: l,
        ranges: vec![1.0; 8],
        pose: pose(DVec3::new(f64::NAN, 0.0, 0.0), DQuat::IDENTITY),
    };
    assert!(bad_pose.to_scan().is_err());
}

#[test]
fn lidar_cloud_keeps_hits_in_the_sensor_frame() {
    let l = small_lidar();
    let s = LidarScan {
        lidar: l.clone(),
        ranges: vec![5.0, f64::NAN, 0.0, 25.0, 3.0, 4.0, 0.1, 6.0],
        pose: pose(DVec3::new(1.0, 0.0, 0.0), DQuat::from_rotation_z(1.0)),
    };
    let c = s.to_cloud();
    assert_eq!(c.points.len(), 4);
    assert_eq!(c.points[0], l.direction(0) * 5.0);
    assert_eq!(c.translation, s.pose.translation);
    // The cloud maps to the same hit rays as the scan.
    let from_cloud = c.to_scan().unwrap();
    let hits: Vec<_> = s
        .to_scan()
        .unwrap()
        .rays
        .into_iter()
        .filter(|r| r.kind == RayKind::Hit)
        .collect();
    for (a, b) in from_cloud.rays.iter().zip(&hits) {
        assert!((a.end - b.end).length() < 1e-12);
    }
}

fn k() -> Intrinsics {
    Intrinsics {
        fx: 500.0,
        fy: 400.0,
        cx: 320.0,
        cy: 240.0,
    }
}

#[test]
fn camera_config_is_checked_field_by_field() {
    // (intrinsics, width, height, depth_scale, range_max, the field named)
    type Case = (Intrinsics, u32, u32, f64, Option<f64>, &'static str);
    let cases: Vec<Case> = vec![
        (
            Intrinsics { fx: 0.0, ..k() },
            640,
            480,
            0.001,
            None,
            "camera.fx",
        ),
        (
            Intrinsics {
                fy: f64::NAN,
                ..k()
            },
            640,
            480,
            0.001,
            None,
            "camera.fy",
        ),
        (
            Intrinsics {
                cx: f64::INFINITY,
                ..k()
            },
            640,
            480,
            0.001,
            None,
            "camera.cx",
        ),
        (
            Intrinsics {
                cy: f64::NAN,
                ..k()
            },
            640,
            480,
            0.001,
            None,
            "camera.cy",
        ),
        (k(), 0, 480, 0.001, None, "camera.width"),
        (k(), 640, 100_000, 0.001, None, "camera.height"),
        (k(), 640, 480, 0.0, None, "camera.depth_scale"),
        (k(), 640, 480, f64::NAN, None, "camera.depth_scale"),
        (k(), 640, 480, 0.001, Some(-1.0), "camera.range_max"),
        (
            k(),
            640,
            480,
            0.001,
            Some(f64::INFINITY),
            "camera.range_max",
        ),
    ];
    for (i, (k, w, h, s, r, field)) in cases.into_iter().enumerate() {
        let e = PinholeCamera::new(k, w, h, s, r).expect_err(field);
        assert_eq!(config_field(e), field, "case {i}");
    }
}

#[test]
fn depth_pixel_backprojects_by_hand() {
    // Pixel (420, 140) at raw 2000 x 1 mm = 2 m: x = (420 - 320) 2 / 500 =
    // 0.4, y = (140 - 240) 2 / 400 = -0.5, z = 2.
    let p = k().backproject(420, 140, 2.0);
    assert_eq!(p, DVec3::new(0.4, -0.5, 2.0));
    let cam = PinholeCamera::new(k(), 640, 480, 0.001, Some(5.0)).unwrap();
    let mut depth = vec![0u16; 640 * 480];
    depth[140 * 640 + 420] = 2000;
    depth[0] = 6000; // 6 m, past range_max: a miss at depth 5
    let t = DVec3::new(1.0, 1.0, 1.0);
    let img = DepthImage {
        camera: cam,
        depth,
        pose: pose(t, DQuat::IDENTITY),
    };
    let scan = img.to_scan().unwrap();
    assert_eq!(scan.rays.len(), 2);
    assert_eq!(scan.dropped, 640 * 480 - 2);
    let miss = &scan.rays[0];
    assert_eq!(miss.kind, RayKind::Miss);
    assert_eq!(
        miss.end,
        t + DVec3::new(-320.0 * 5.0 / 500.0, -240.0 * 5.0 / 400.0, 5.0)
    );
    let hit = &scan.rays[1];
    assert_eq!(hit.kind, RayKind::Hit);
    assert_eq!(hit.origin, t);
    assert!((hit.end - (t + DVec3::new(0.4, -0.5, 2.0))).length() < 1e-15);
    // The cloud holds only the reading within range.
    let c = img.to_cloud();
    assert_eq!(c.points, vec![DVec3::new(0.4, -0.5, 2.0)]);
    // A wrong pixel count is an error.
    let short = DepthImage {
        depth: vec![0; 10],
        ..img
    };
    assert!(short.to_scan().is_err());
}

#[test]
fn optical_frame_looks_along_body_x() {
    let q = optical_to_body();
    assert!((q * DVec3::Z - DVec3::X).length() < 1e-12, "forward");
    assert!((q * DVec3::X + DVec3::Y).length() < 1e-12, "right is -y");
    assert!((q * DVec3::Y + DVec3::Z).length() < 1e-12, "down is -z");
}
