//! GPU (lavapipe or a real GPU) and CPU build the same map, cell for cell,
//! bit for bit, compared in both directions.

mod common;

use occmap::{Dims, MapConfig, Policy};

fn check(config: MapConfig, seed: u64, scans: usize, rays: usize) {
    let data = common::random_scans(&config, seed, scans, rays);
    let what = format!("{:?} {:?} seed {seed}", config.dims, config.policy);
    let cpu = common::assert_parity(&config, &data, 1000, &what);
    assert!(cpu.summary().occupied_cells > 0, "{what}: no hit landed");
}

fn config(dims: Dims, policy: Policy, resolution: f64, max_range: f64) -> MapConfig {
    MapConfig {
        resolution,
        dims,
        policy,
        max_range,
        ..MapConfig::default()
    }
}

#[test]
fn parity_2d_per_scan() {
    for seed in 0..3 {
        check(config(Dims::Two, Policy::PerScan, 0.05, 6.0), seed, 70, 300);
    }
}

#[test]
fn parity_2d_per_ray() {
    for seed in 10..13 {
        check(config(Dims::Two, Policy::PerRay, 0.05, 6.0), seed, 70, 300);
    }
}

#[test]
fn parity_3d_per_scan() {
    for seed in 20..22 {
        check(
            config(Dims::Three, Policy::PerScan, 0.1, 4.0),
            seed,
            40,
            400,
        );
    }
}

#[test]
fn parity_3d_per_ray() {
    for seed in 30..32 {
        check(config(Dims::Three, Policy::PerRay, 0.1, 4.0), seed, 40, 400);
    }
}

#[test]
fn parity_small_batches_and_odd_resolution() {
    let mut c = config(Dims::Two, Policy::PerRay, 0.037, 3.0);
    c.batch_scans = 3;
    check(c, 40, 20, 500);
}

/// Per-scan batches of up to 4, 8 and 16 scans pack their marks in 4, 8 and
/// 16 bits per scan (several cells to a word), larger ones keep two words
/// per cell; batches of 3, 7, 12 and 20 scans, with a last shorter batch.
#[test]
fn parity_packed_marks() {
    for (seed, batch) in [(60, 3), (61, 7), (62, 12), (63, 20)] {
        let mut c = config(Dims::Three, Policy::PerScan, 0.1, 4.0);
        c.batch_scans = batch;
        check(c, seed, 25, 300);
    }
}

/// The `bricks` shader walks bricks where its i32 error terms allow (rays
/// under 2048 cells along every axis on 8-cell bricks) and cells past that;
/// rays on both sides of that bound build the twin's map.
#[test]
fn parity_3d_rays_past_the_brick_walk() {
    for (seed, policy) in [(50, Policy::PerScan), (51, Policy::PerRay)] {
        let c = config(Dims::Three, policy, 0.01, 25.0);
        let data = common::random_scans(&c, seed, 4, 60);
        let longest = |r: &occmap::Ray| (r.end - r.origin).abs().max_element() / c.resolution;
        let rays = || data.iter().flat_map(|s| &s.rays);
        assert!(rays().any(|r| longest(r) > 2100.0), "no ray past the bound");
        assert!(rays().any(|r| longest(r) < 2000.0), "no ray within it");
        let what = format!("long rays {policy:?}");
        common::assert_parity(&c, &data, 1000, &what);
    }
}

/// Real data, GPU vs CPU: the Intel lab log (2D, both policies) and the five
/// RGB-D frames (3D, every 4th pixel).
#[test]
fn parity_on_real_data() {
    use occmap::input::{load_input, InputOptions};
    use occmap::sensor::Measurement;
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
    let to_scans = |ms: &[Measurement], c: &MapConfig| -> Vec<occmap::Scan> {
        ms.iter().map(|m| m.to_scan(c).unwrap()).collect()
    };
    // No-returns clear free space here (`--clear-no-return`): many more
    // cells, and rays that end in misses.
    let intel = load_input(
        std::path::Path::new(&format!("{data}/2d/intel.gfs.log")),
        &InputOptions {
            clear_no_return: true,
            ..InputOptions::default()
        },
    )
    .unwrap()
    .measurements;
    for policy in [Policy::PerScan, Policy::PerRay] {
        let c = config(Dims::Two, policy, 0.05, 30.0);
        let scans = to_scans(&intel, &c);
        common::assert_parity(&c, &scans, 500_000, &format!("intel {policy:?}"));
    }
    let mut opts = InputOptions::default();
    opts.depth.stride = 4;
    let rgbd = load_input(
        std::path::Path::new(&format!("{data}/3d/rgbd_studyroom")),
        &opts,
    )
    .unwrap()
    .measurements;
    let c = config(Dims::Three, Policy::PerScan, 0.05, 8.0);
    let scans = to_scans(&rgbd, &c);
    common::assert_parity(&c, &scans, 100_000, "rgbd");
}
