//! No ceiling on scans or maps: a map larger than one storage binding, a scan
//! whose marks do not fit one binding, and a batch adding more bricks than
//! the brick table holds all map on both executors, to the same bits as an
//! unconstrained CPU run. Binding caps and mark budgets force the splits on
//! small maps (a device with a smaller limit would do the same).

mod common;

use glam::DVec3;
use occmap::testing::direct::CpuEngine;
use occmap::testing::gpu::GpuEngine;
use occmap::testing::twin::TwinEngine;
use occmap::{Dims, Map, MapConfig, Mapper, Policy, Ray, Scan};

fn run(config: &MapConfig, scans: &[Scan], engine: Box<dyn occmap::testing::Engine>) -> Map {
    let mut m = Mapper::with_engine(config.clone(), engine).unwrap();
    m.insert_scans(scans).unwrap();
    m.finish().unwrap().0
}

fn assert_same(a: &Map, b: &Map, what: &str) {
    common::assert_same_map(a, b, 1, what);
}

fn config(dims: Dims, policy: Policy) -> MapConfig {
    MapConfig {
        resolution: 0.05,
        dims,
        policy,
        max_range: 4.0,
        ..MapConfig::default()
    }
}

/// Every split at once: a binding cap of about 128 bytes per brick of the
/// map leaves room for the brick table but holds a sixteenth of the bricks'
/// cells per page, less of their marks per group, and a part of the rays.
#[test]
fn splits_by_page_group_and_chunk_change_no_bit() {
    for dims in [Dims::Two, Dims::Three] {
        for policy in [Policy::PerScan, Policy::PerRay] {
            let c = MapConfig {
                // 2D bricks are 32 x 32 cells: finer cells make as many.
                resolution: if dims == Dims::Two { 0.02 } else { 0.05 },
                ..config(dims, policy)
            };
            let rays = if dims == Dims::Two { 1500 } else { 600 };
            let scans = common::random_scans(&c, 7, 4, rays);
            let reference = run(&c, &scans, Box::new(CpuEngine::default()));
            let bricks = reference.summary().bricks;
            assert!(bricks > 100, "too few bricks ({bricks}) to force splits");
            let what = format!("{dims:?} {policy:?} ({bricks} bricks)");
            let cpu = run(&c, &scans, Box::new(TwinEngine::with_mark_budget(4096)));
            assert_same(&reference, &cpu, &format!("{what}: CPU in groups"));
            let cap = (128 * bricks as u64).next_power_of_two();
            let gpu = GpuEngine::new(common::gpu()).unwrap().with_binding_cap(cap);
            let gpu = run(&c, &scans, Box::new(gpu));
            assert_same(
                &reference,
                &gpu,
                &format!("{what}: GPU in pages and groups"),
            );
            eprintln!("{what}: same map");
            assert_same(
                &gpu,
                &reference,
                &format!("{what}: GPU in pages and groups, reversed"),
            );
        }
    }
}

/// Thousands of rays from one origin into the same few new bricks: many
/// invocations insert the same keys at once. Each brick is in the map once.
#[test]
fn many_invocations_inserting_the_same_bricks() {
    let c = config(Dims::Three, Policy::PerScan);
    let o = DVec3::new(0.01, 0.02, 0.03);
    let rays: Vec<Ray> = (0..20_000)
        .map(|i| {
            let a = i as f64 * 0.000_31;
            let e = DVec3::new(a.cos(), a.sin(), (i % 7) as f64 * 0.05) * 1.2;
            Ray::hit(o, o + e)
        })
        .collect();
    let scans = vec![Scan { rays, dropped: 0 }; 3];
    let cpu = run(&c, &scans, Box::new(CpuEngine::default()));
    let gpu = run(&c, &scans, Box::new(GpuEngine::new(common::gpu()).unwrap()));
    assert_same(&cpu, &gpu, "CPU vs GPU");
    for m in [&cpu, &gpu] {
        let mut keys: Vec<_> = m.bricks().map(|(k, _)| k).collect();
        let n = keys.len();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), n, "a brick was given two slots");
    }
}

/// One scan crossing far more bricks than a batch's first table holds, so
/// `bricks` overflows and runs again on a grown table, mid-batch.
#[test]
fn a_batch_that_outgrows_the_brick_table() {
    let c = MapConfig {
        max_range: 30.0,
        ..config(Dims::Three, Policy::PerScan)
    };
    let o = DVec3::new(0.3, -0.2, 0.1);
    let rays: Vec<Ray> = (0..256)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 256.0;
            Ray::hit(
                o,
                o + DVec3::new(a.cos(), a.sin(), 0.2 * (a * 3.0).sin()) * 25.0,
            )
        })
        .collect();
    let scans = vec![Scan { rays, dropped: 0 }];
    let cpu = run(&c, &scans, Box::new(CpuEngine::default()));
    assert!(cpu.summary().bricks > 4 * 1024, "{}", cpu.summary().bricks);
    let gpu = run(&c, &scans, Box::new(GpuEngine::new(common::gpu()).unwrap()));
    assert_same(&cpu, &gpu, "CPU vs GPU");
}
