//! Inverse sensor models and map estimators: hand-computed numbers, and exact
//! GPU/CPU parity for each (log-odds and hit/miss counts, both directions).

mod common;

use common::build;

use glam::DVec3;
use occmap::sensor::{Pose2, SonarReading};
use occmap::testing::estimate;
use occmap::{compare, Dims, Map, MapConfig, Policy, Ray, Scan, SensorModel};
use occmap::{BetaPrior, Estimate};

fn parity(config: MapConfig, scans: &[Scan]) {
    let what = format!(
        "{:?}/{:?}/{:?} counts={}",
        config.dims, config.policy, config.model, config.counts
    );
    let cpu = common::assert_parity(&config, scans, 500, &what);
    // Counts are compared cell by cell too (compare includes them); check
    // the layers are really there.
    if config.counts {
        assert!(cpu.count_layers().0.iter().any(|&h| h > 0));
    }
}

fn cfg(dims: Dims, policy: Policy, model: SensorModel, counts: bool) -> MapConfig {
    MapConfig {
        resolution: if dims == Dims::Two { 0.05 } else { 0.1 },
        dims,
        policy,
        model,
        counts,
        sigma: 0.12,
        max_range: 5.0,
        ..MapConfig::default()
    }
}

/// Seeded random sonar ring measurements (degenerate ranges included).
fn sonar_scans(seed: u64, n: usize) -> Vec<occmap::sensor::Measurement> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let ring = occmap::sensor::SonarRing::CLASSIC;
    (0..n)
        .map(|_| {
            let pose = Pose2::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-3.0..3.0),
            );
            let ranges: Vec<f64> = (0..ring.count)
                .map(|i| match i % 8 {
                    0 => ring.range_max, // no echo
                    1 => 0.0,            // zero range
                    2 => f64::NAN,       // dropped
                    _ => rng.random_range(0.05..ring.range_max),
                })
                .collect();
            occmap::sensor::Measurement::Sonar(ring.readings(pose, &ranges))
        })
        .collect()
}

#[test]
fn parity_every_model_and_estimator_layer() {
    for dims in [Dims::Two, Dims::Three] {
        let base = cfg(dims, Policy::PerRay, SensorModel::Constant, false);
        let scans = common::random_scans(&base, 7, 30, 300);
        for (policy, model) in [
            (Policy::PerScan, SensorModel::Constant),
            (Policy::PerRay, SensorModel::Constant),
            (Policy::PerRay, SensorModel::Gaussian),
        ] {
            for counts in [false, true] {
                parity(cfg(dims, policy, model, counts), &scans);
            }
        }
    }
    for policy in [Policy::PerScan, Policy::PerRay] {
        let c = cfg(Dims::Two, policy, SensorModel::Sonar, true);
        let scans: Vec<Scan> = sonar_scans(3, 25)
            .iter()
            .map(|m| m.to_scan(&c).unwrap())
            .collect();
        parity(c, &scans);
    }
}

const RES: f64 = 0.1;

fn one_ray(end_x: f64, config: &MapConfig) -> Map {
    let o = DVec3::new(0.05, 0.05, 0.0);
    let scan = Scan {
        rays: vec![Ray::hit(o, DVec3::new(end_x, 0.05, 0.0))],
        dropped: 0,
    };
    common::assert_parity(config, std::slice::from_ref(&scan), 1, "one ray")
}

#[test]
fn gaussian_model_by_hand() {
    // sigma = 1 cell: the table holds round(1024 * exp(-d^2 / 2)) at d = i/16 cell.
    let c = MapConfig {
        resolution: RES,
        sigma: RES,
        policy: Policy::PerRay,
        model: SensorModel::Gaussian,
        ..MapConfig::default()
    };
    let f = c.fixed();
    let g = |d: f64| (1024.0 * (-d * d / 2.0f64).exp()).round() as i32;
    let m = one_ray(2.05, &c); // measured cell x = 20
    assert_eq!(m.get([20, 0, 0]), Some(f.l_hit), "measured cell");
    assert_eq!(
        m.get([19, 0, 0]),
        Some(f.l_miss + (((f.l_hit - f.l_miss) * g(1.0)) >> 10))
    );
    assert_eq!(
        m.get([18, 0, 0]),
        Some(f.l_miss + (((f.l_hit - f.l_miss) * g(2.0)) >> 10))
    );
    assert_eq!(m.get([10, 0, 0]), Some(f.l_miss), "far before: plain free");
    assert_eq!(m.get([21, 0, 0]), Some((f.l_hit * g(1.0)) >> 10), "tail");
    assert_eq!(
        m.get([23, 0, 0]),
        Some((f.l_hit * g(3.0)) >> 10),
        "tail at 3 sigma"
    );
    assert_eq!(m.get([24, 0, 0]), None, "unknown beyond 3 sigma");
    // Hand numbers with OctoMap's defaults: l_hit 868, l_miss -415, g(1) = 621.
    assert_eq!((f.l_hit, f.l_miss, g(1.0)), (868, -415, 621));
    assert_eq!(m.get([19, 0, 0]), Some(-415 + 778));
    // The Gaussian model needs per-ray.
    let bad = MapConfig {
        policy: Policy::PerScan,
        ..c
    };
    assert!(bad.validate().unwrap_err().to_string().contains("per-ray"));
}

#[test]
fn counts_and_estimators_by_hand() {
    // Cell 10 is hit in scans 0 and 1 and passed in scan 2; cell 5 is passed
    // every time; two rays of scan 3 end in cell 30.
    let o = DVec3::new(0.05, 0.05, 0.0);
    let hit10 = || Scan {
        rays: vec![Ray::hit(o, DVec3::new(1.05, 0.05, 0.0))],
        dropped: 0,
    };
    let pass10 = Scan {
        rays: vec![Ray::hit(o, DVec3::new(2.05, 0.05, 0.0))],
        dropped: 0,
    };
    let two30 = Scan {
        rays: vec![
            Ray::hit(o, DVec3::new(3.05, 0.05, 0.0)),
            Ray::hit(o, DVec3::new(3.06, 0.07, 0.0)),
        ],
        dropped: 0,
    };
    let scans = vec![hit10(), hit10(), pass10, two30];
    for policy in [Policy::PerScan, Policy::PerRay] {
        let c = MapConfig {
            resolution: RES,
            policy,
            counts: true,
            ..MapConfig::default()
        };
        for gpu in [false, true] {
            let m = build(&c, &scans, gpu);
            assert_eq!(
                m.counts([10, 0, 0]),
                Some((2, if policy == Policy::PerScan { 2 } else { 3 })),
                "{policy:?}"
            );
            let c30 = if policy == Policy::PerScan {
                (1, 0)
            } else {
                (2, 0)
            };
            assert_eq!(
                m.counts([30, 0, 0]),
                Some(c30),
                "{policy:?}: one scan counts once per-scan"
            );
            assert_eq!(m.counts([5, 0, 0]).unwrap().0, 0);
        }
    }
    // Per-scan: cell 10 saw hits 2, misses 2 (scans 2 and 3 pass it).
    let c = MapConfig {
        resolution: RES,
        counts: true,
        ..MapConfig::default()
    };
    let m = build(&c, &scans, false);
    let at = |e, p| estimate::at(&m, [10, 0, 0], e, p).unwrap();
    let uniform = BetaPrior::default();
    let p22 = BetaPrior {
        alpha: 2.0,
        beta: 2.0,
    };
    assert!((at(Estimate::Ml, uniform) - 2.0 / 4.0).abs() < 1e-12);
    assert!(
        (at(Estimate::Map, uniform) - 2.0 / 4.0).abs() < 1e-12,
        "uniform prior: mode = ML"
    );
    assert!((at(Estimate::Mean, uniform) - 3.0 / 6.0).abs() < 1e-12);
    assert!((at(Estimate::Map, p22) - 3.0 / 6.0).abs() < 1e-12);
    assert!((at(Estimate::Mean, p22) - 4.0 / 8.0).abs() < 1e-12);
    // Cell 30: hits 1, misses 0.
    let at30 = |e, p| estimate::at(&m, [30, 0, 0], e, p).unwrap();
    assert_eq!(at30(Estimate::Ml, uniform), 1.0);
    assert!((at30(Estimate::Mean, uniform) - 2.0 / 3.0).abs() < 1e-12);
    assert!((at30(Estimate::Map, p22) - 2.0 / 3.0).abs() < 1e-12);
    assert!((at30(Estimate::Mean, p22) - 3.0 / 5.0).abs() < 1e-12);
    // Unknown cells have no estimate; maps without counts refuse counting estimators.
    assert_eq!(estimate::at(&m, [-5, 0, 0], Estimate::Ml, uniform), None);
    let no_counts = build(
        &MapConfig {
            resolution: RES,
            ..MapConfig::default()
        },
        &scans,
        false,
    );
    assert!(estimate::check(&no_counts, Estimate::Ml, uniform)
        .unwrap_err()
        .to_string()
        .contains("--counts"));
}

#[test]
fn beta_helpers() {
    let p = BetaPrior::default();
    assert_eq!(estimate::ml(3, 1), Some(0.75));
    assert_eq!(estimate::ml(0, 0), None);
    assert_eq!(estimate::beta_mode(3, 1, p), Some(0.75));
    assert!((estimate::beta_mean(3, 1, p) - 4.0 / 6.0).abs() < 1e-12);
    assert_eq!(
        estimate::beta_mode(0, 0, p),
        None,
        "flat posterior has no unique mode"
    );
    let half = BetaPrior {
        alpha: 0.5,
        beta: 0.5,
    };
    assert_eq!(estimate::beta_mode(0, 3, half), Some(0.0));
    assert!(BetaPrior {
        alpha: -1.0,
        beta: 1.0
    }
    .validate()
    .is_err());
}

#[test]
fn sonar_cone_by_hand() {
    let reading = SonarReading {
        pose: Pose2::new(0.025, 0.025, 0.0),
        range: 2.0,
        opening: 15f64.to_radians(),
        range_max: 6.0,
    };
    let c = MapConfig {
        resolution: 0.05,
        policy: Policy::PerRay,
        model: SensorModel::Sonar,
        ..MapConfig::default()
    };
    let scan = reading.to_scan(c.model, c.resolution).unwrap();
    assert!(scan.rays.len() > 10, "a fan: {}", scan.rays.len());
    let m = common::assert_parity(&c, std::slice::from_ref(&scan), 10, "sonar fan");
    let cell = |x: f64, y: f64| [(x / 0.05).floor() as i32, (y / 0.05).floor() as i32, 0];
    // Occupied on the arc at 2 m, most on the axis.
    let axis = m.get(cell(2.02, 0.02)).unwrap();
    let edge_angle = 7.0f64.to_radians();
    let edge = m
        .get(cell(2.02 * edge_angle.cos(), 2.02 * edge_angle.sin()))
        .unwrap();
    assert!(
        axis > 0 && edge > 0,
        "arc occupied: axis {axis}, edge {edge}"
    );
    assert!(axis > edge, "weighted by angle: axis {axis} > edge {edge}");
    // Free inside the cone, unknown outside it and beyond the arc.
    assert!(m.get(cell(1.0, 0.05)).unwrap() < 0);
    assert_eq!(m.get(cell(1.0, 0.6)), None, "outside the cone");
    assert_eq!(m.get(cell(2.5, 0.0)), None, "beyond the arc");
    // Near the apex every ray crosses the same cells: the density weighting
    // keeps their evidence near one ray's worth, not the fan's.
    let near = m.get(cell(0.3, 0.02)).unwrap();
    let f = c.fixed();
    assert!(near < 0 && near >= 2 * f.l_miss, "near apex {near}");
    // Without the sonar model the reading is the axis ray alone.
    let single = reading.to_scan(SensorModel::Constant, 0.05).unwrap();
    assert_eq!(single.rays.len(), 1);
}

#[test]
fn occ_round_trip_keeps_counts() {
    let c = MapConfig {
        resolution: RES,
        counts: true,
        ..MapConfig::default()
    };
    let scans = common::random_scans(&c, 5, 10, 100);
    let m = build(&c, &scans, false);
    let dir = std::env::temp_dir().join(format!("occmap-models-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("counts.occ");
    occmap::io::occ::write_occ(&m, &p).unwrap();
    let back = occmap::io::occ::read_occ(&p).unwrap();
    assert!(back.config.counts);
    assert!(compare(&m, &back).is_exact());
    for (cell, _) in m.known_cells() {
        assert_eq!(m.counts(cell), back.counts(cell));
    }
}
