//! The CPU backend's engines (`engine::cpu`: per-scan bitsets, per-ray
//! stamped sums) build the same map as the stages' CPU twins
//! (`engine::twin`), byte for byte in the `.occ`, on any thread count:
//! shared-origin scans (the quadrant tasks), scans whose rays start in
//! different cells (runs of rays), both policies, the Gaussian model, count
//! layers, rays ending exactly on cell faces (the per-scan walk's shortened
//! checks), and more scans than the per-ray engine's 255 stamps.

mod common;

use occmap::engine::cpu::CpuEngine;
use occmap::engine::twin::TwinEngine;
use occmap::engine::Engine;
use occmap::io::occ::encode_occ;
use occmap::{compare, Dims, Map, MapConfig, Mapper, Policy, Scan, SensorModel};

fn run(config: &MapConfig, scans: &[Scan], engine: Box<dyn Engine>) -> Map {
    let mut m = Mapper::with_engine(config.clone(), engine).unwrap();
    m.insert_scans(scans).unwrap();
    m.finish().unwrap().0
}

/// The same scans with every ray moved to start at its scan's first origin.
fn one_origin(scans: &[Scan]) -> Vec<Scan> {
    scans
        .iter()
        .map(|s| {
            let o = s.rays.first().map(|r| r.origin).unwrap_or_default();
            Scan {
                rays: s
                    .rays
                    .iter()
                    .map(|r| {
                        let mut r = *r;
                        r.end += o - r.origin;
                        r.origin = o;
                        r
                    })
                    .collect(),
                dropped: s.dropped,
            }
        })
        .collect()
}

fn check(config: &MapConfig, scans: &[Scan], what: &str) {
    let twin = run(config, scans, Box::new(TwinEngine::default()));
    let twin_bytes = encode_occ(&twin);
    for threads in [1, 2, 5] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let cpu = pool.install(|| run(config, scans, Box::new(CpuEngine::default())));
        let d = compare(&cpu, &twin);
        assert!(
            d.is_exact(),
            "{what}, {threads} threads: {} differ, {} only in the CPU engine's map, {} only in the \
             twins' (of {} agreeing); e.g. {:?}",
            d.differ,
            d.only_a,
            d.only_b,
            d.agree,
            d.examples
        );
        assert!(d.agree > 500, "{what}: too few cells to mean anything");
        assert!(
            encode_occ(&cpu) == twin_bytes,
            "{what}, {threads} threads: the .occ bytes differ (count layers or brick set)"
        );
    }
}

fn config(dims: Dims, policy: Policy, model: SensorModel, counts: bool) -> MapConfig {
    MapConfig {
        dims,
        policy,
        model,
        counts,
        resolution: if dims == Dims::Two { 0.05 } else { 0.1 },
        max_range: 4.0,
        ..MapConfig::default()
    }
}

#[test]
fn same_map_as_the_twins() {
    for dims in [Dims::Two, Dims::Three] {
        for (policy, model) in [
            (Policy::PerScan, SensorModel::Constant),
            (Policy::PerRay, SensorModel::Constant),
            (Policy::PerRay, SensorModel::Gaussian),
        ] {
            for counts in [false, true] {
                let c = config(dims, policy, model, counts);
                let scans = common::random_scans(&c, 7 + counts as u64, 40, 300);
                let what = format!("{dims:?} {policy:?} {model:?} counts {counts}");
                check(&c, &scans, &format!("{what}, mixed origins"));
                check(&c, &one_origin(&scans), &format!("{what}, one origin"));
            }
        }
    }
}

#[test]
fn more_scans_than_stamps() {
    for dims in [Dims::Two, Dims::Three] {
        for policy in [Policy::PerScan, Policy::PerRay] {
            let mut c = config(dims, policy, SensorModel::Constant, true);
            c.max_range = 1.5;
            // Few origins, so cells are seen again and again across 600
            // scans (per-ray: 600 batches, past the 255 stamps).
            c.batch_scans = 1;
            let scans: Vec<Scan> = common::random_scans(&c, 99, 600, 40);
            check(
                &c,
                &one_origin(&scans),
                &format!("{dims:?} {policy:?}, 600 scans"),
            );
        }
    }
}

/// Scans large enough for the quadrant tasks to run on several threads
/// (smaller ones run them on one).
#[test]
fn large_scans_split_among_threads() {
    for dims in [Dims::Two, Dims::Three] {
        for policy in [Policy::PerScan, Policy::PerRay] {
            let c = config(dims, policy, SensorModel::Constant, true);
            let scans = common::random_scans(&c, 21, 6, 9000);
            let what = format!("{dims:?} {policy:?}, 9,000 rays a scan");
            check(&c, &one_origin(&scans), &format!("{what}, one origin"));
            check(&c, &scans, &format!("{what}, mixed origins"));
        }
    }
}
