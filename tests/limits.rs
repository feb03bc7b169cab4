//! Inputs at and past the limits: a clear error, never a panic or a wrong map.

mod common;

use glam::DVec3;
use occmap::sensor::{LaserScan, Pose2};
use occmap::{Backend, Error, MapConfig, Mapper, Ray, Scan};

/// A refused scan leaves the map as it was: after the refusals, both
/// executors map the same good scan to the same bits as a fresh mapper.
#[test]
fn non_finite_rays_and_poses_are_errors() {
    let config = MapConfig::default();
    let good = Scan {
        rays: vec![Ray::hit(DVec3::ZERO, DVec3::new(2.0, 1.0, 0.0))],
        dropped: 0,
    };
    let mut maps = Vec::new();
    for gpu in [false, true] {
        let mut m = mapper(&config, gpu);
        let bad = Scan {
            rays: vec![Ray::hit(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::ONE)],
            dropped: 0,
        };
        let e = m.insert_scan(&bad).unwrap_err();
        assert!(e.to_string().contains("non-finite"), "{e}");
        let far = Scan {
            rays: vec![Ray::hit(
                DVec3::new(1e9, 0.0, 0.0),
                DVec3::new(1e9 + 1.0, 0.0, 0.0),
            )],
            dropped: 0,
        };
        let e = m.insert_scan(&far).unwrap_err();
        assert!(e.to_string().contains("cells from the map origin"), "{e}");
        m.insert_scan(&good).unwrap();
        maps.push(m.finish().unwrap().0);
    }
    let fresh = common::build(&config, std::slice::from_ref(&good), false);
    // 2 m across at 5 cm: about 40 free cells and the hit.
    common::assert_same_map(&maps[0], &fresh, 40, "CPU after refusals vs fresh");
    common::assert_same_map(&maps[0], &maps[1], 40, "CPU vs GPU after refusals");
    let scan = LaserScan {
        pose: Pose2::new(0.0, f64::NAN, 0.0),
        angle_min: 0.0,
        angle_increment: 0.01,
        ranges: vec![1.0],
        range_min: 0.0,
        range_max: 10.0,
        timestamp: 0.0,
    };
    assert!(scan.to_scan().unwrap_err().to_string().contains("pose"));
}

fn mapper(config: &MapConfig, gpu: bool) -> Mapper {
    if gpu {
        Mapper::with_gpu(config.clone(), common::gpu()).unwrap()
    } else {
        Mapper::new(config.clone(), Backend::Cpu).unwrap()
    }
}

#[test]
fn bad_readings_are_dropped_and_counted() {
    let scan = LaserScan {
        pose: Pose2::new(0.0, 0.0, 0.0),
        angle_min: 0.0,
        angle_increment: 0.1,
        ranges: vec![
            1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -1.0,
            0.01,
            20.0,
            2.0,
        ],
        range_min: 0.05,
        range_max: 10.0,
        timestamp: 0.0,
    };
    let s = scan.to_scan().unwrap();
    // NaN, +inf, -inf, negative, below min: dropped. 20 m >= range_max: a miss ray.
    assert_eq!(s.dropped, 5);
    assert_eq!(s.rays.len(), 3);
    assert_eq!(s.rays[1].kind, occmap::RayKind::Miss);
    let mut maps = Vec::new();
    for gpu in [false, true] {
        let mut m = mapper(&MapConfig::default(), gpu);
        m.insert_scan(&s).unwrap();
        let (map, stats) = m.finish().unwrap();
        assert_eq!(stats.dropped, 5);
        assert_eq!(stats.rays, 3);
        maps.push(map);
    }
    // Two hits (1 m, 2 m) and a 10 m miss: the cells of the longest ray.
    common::assert_same_map(&maps[0], &maps[1], 150, "CPU vs GPU");
    assert_eq!(maps[0].summary().occupied_cells, 2);
    // --ignore-no-return: the no-return reading is dropped too.
    let config = MapConfig {
        ignore_no_return: true,
        ..MapConfig::default()
    };
    let s = occmap::sensor::Measurement::Laser(scan)
        .to_scan(&config)
        .unwrap();
    assert_eq!((s.rays.len(), s.dropped), (2, 6));
    assert!(s.rays.iter().all(|r| r.kind == occmap::RayKind::Hit));
}

#[test]
fn every_config_field_is_validated() {
    let ok = MapConfig::default();
    ok.validate().unwrap();
    let cases: Vec<(&str, MapConfig)> = vec![
        (
            "resolution",
            MapConfig {
                resolution: 0.0,
                ..ok.clone()
            },
        ),
        (
            "resolution",
            MapConfig {
                resolution: f64::NAN,
                ..ok.clone()
            },
        ),
        (
            "p_hit",
            MapConfig {
                p_hit: 0.5,
                ..ok.clone()
            },
        ),
        (
            "p_hit",
            MapConfig {
                p_hit: 1.0,
                ..ok.clone()
            },
        ),
        (
            "p_miss",
            MapConfig {
                p_miss: 0.5,
                ..ok.clone()
            },
        ),
        (
            "p_miss",
            MapConfig {
                p_miss: 0.0,
                ..ok.clone()
            },
        ),
        (
            "clamp_min",
            MapConfig {
                clamp_min: 0.7,
                ..ok.clone()
            },
        ),
        (
            "clamp_max",
            MapConfig {
                clamp_max: 0.3,
                ..ok.clone()
            },
        ),
        (
            "occupied_threshold",
            MapConfig {
                occupied_threshold: 1.0,
                ..ok.clone()
            },
        ),
        (
            "min_range",
            MapConfig {
                min_range: -1.0,
                ..ok.clone()
            },
        ),
        (
            "max_range",
            MapConfig {
                max_range: 1e6,
                ..ok.clone()
            },
        ),
        (
            "max_range",
            MapConfig {
                max_range: f64::INFINITY,
                ..ok.clone()
            },
        ),
        (
            "batch_scans",
            MapConfig {
                batch_scans: 0,
                ..ok.clone()
            },
        ),
        (
            "batch_scans",
            MapConfig {
                batch_scans: 33,
                ..ok.clone()
            },
        ),
        (
            "sigma",
            MapConfig {
                sigma: -0.1,
                ..ok.clone()
            },
        ),
    ];
    for (field, c) in cases {
        let e = c.validate().unwrap_err();
        assert!(
            matches!(&e, Error::Config { field: f, .. } if *f == field),
            "{field}: {e}"
        );
        assert!(Mapper::new(c, Backend::Cpu).is_err());
    }
}
