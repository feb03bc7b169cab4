//! The CPU backend's engines (`engine::cpu`: per-scan bitsets, per-ray
//! stamped sums) build the same map as the stages' CPU twins
//! (`engine::twin`), byte for byte in the `.occ`, on any thread count:
//! shared-origin scans (the quadrant tasks), scans whose rays start in
//! different cells (runs of rays), both policies, the Gaussian model, count
//! layers, rays ending exactly on cell faces (the per-scan walk's shortened
//! checks), and more scans than the per-ray engine's 255 stamps.

mod common;

use occmap::io::occ::encode_occ;
use occmap::testing::direct::CpuEngine;
use occmap::testing::twin::TwinEngine;
use occmap::testing::Engine;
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

/// Two scans of `n` rays from one origin towards the corners of a cube
/// (the octant by the ray's number), every third a miss: `shape(ray, scan)`
/// gives the tilt off the corner, the slope's base and the length.
fn corner_scans(n: u32, shape: impl Fn(u32, u32) -> (f64, f64, f64)) -> Vec<Scan> {
    let origin = glam::DVec3::new(0.35, -0.2, 0.13);
    (0..2)
        .map(|s| {
            let rays = (0..n)
                .map(|i| {
                    let sign = |b: u32| if (i >> b) & 1 == 1 { 1.0 } else { -1.0 };
                    let (t, base, length) = shape(i, s);
                    let d = glam::DVec3::new(sign(0), sign(1) * (1.0 - t), sign(2) * (base + t));
                    let end = origin + d.normalize() * length;
                    if i % 3 == 0 {
                        occmap::Ray::miss(origin, end)
                    } else {
                        occmap::Ray::hit(origin, end)
                    }
                })
                .collect();
            Scan { rays, dropped: 0 }
        })
        .collect()
}

/// Rays 200 m long towards the corners of a cube: a quadrant task's box of
/// bricks (about 144 x 144 x 289) is too large for the dense window (2^20
/// bricks), so its bricks are found in a hash map.
#[test]
fn boxes_too_large_for_a_dense_window() {
    let c = MapConfig {
        max_range: 250.0,
        ..config(Dims::Three, Policy::PerScan, SensorModel::Constant, false)
    };
    let scans = corner_scans(24, |i, s| {
        let t = 0.05 * (i % 3) as f64 + 0.02 * s as f64;
        (t, 0.9, 200.0)
    });
    check(&c, &scans, "3D, 200 m rays");
}

/// Rays 30 m long towards the corners of a cube: a quadrant task's box
/// (about 38 x 38 x 38 bricks) is past the dense bits' cap (2^14 bricks) but
/// within the dense window's, so its rays are walked one at a time.
#[test]
fn boxes_too_large_for_dense_bits() {
    let c = MapConfig {
        max_range: 40.0,
        ..config(Dims::Three, Policy::PerScan, SensorModel::Constant, true)
    };
    let scans = corner_scans(400, |i, s| {
        let t = 0.003 * (i % 97) as f64 + 0.02 * s as f64;
        (t, 0.7, 30.0 - 0.01 * (i % 50) as f64)
    });
    check(&c, &scans, "3D, 30 m rays");
}

/// Scans of 9,000 rays at 5 cm, 12 m long and 4 m long in turn: the long
/// scans' task boxes are past the dense bits' cap (walked one ray at a
/// time), the short ones' within it (walked in lanes), so each task's bits
/// change between the two kinds from scan to scan.
#[test]
fn dense_and_windowed_tasks_in_one_run() {
    let c = MapConfig {
        resolution: 0.05,
        max_range: 12.0,
        ..config(Dims::Three, Policy::PerScan, SensorModel::Constant, true)
    };
    let long = one_origin(&common::random_scans(&c, 31, 3, 9000));
    let mut scans = Vec::new();
    for s in long {
        let short = Scan {
            rays: s
                .rays
                .iter()
                .map(|r| {
                    let mut r = *r;
                    let d = r.end - r.origin;
                    r.end = r.origin + d * (4.0 / d.length().max(4.0));
                    r
                })
                .collect(),
            dropped: 0,
        };
        scans.extend([s, short]);
    }
    check(&c, &scans, "3D, 5 cm, 12 m and 4 m scans");
}

/// Per-scan rays whose measured cell is not their end cell (a Gaussian tail:
/// the configuration only allows it per-ray, but the engines take any
/// batch): the CPU engine's map equals the twins'.
#[test]
fn per_scan_rays_that_walk_past_the_measured_cell() {
    let c = config(Dims::Three, Policy::PerScan, SensorModel::Constant, true);
    let params = occmap::testing::contract::Params::new(&c);
    let gauss = occmap::testing::contract::gauss_table(&c);
    let scans = one_origin(&common::random_scans(&c, 5, 4, 6000));
    let mut rays = Vec::new();
    for (s, scan) in scans.iter().enumerate() {
        for r in &scan.rays {
            if let occmap::testing::ray::Prepared::Ray(mut f) =
                occmap::testing::ray::prepare(r, &c, s as u32).unwrap()
            {
                if f.is_hit() && f.hit_step >= 4 {
                    f.hit_step -= 1 + f.hit_step % 3;
                }
                rays.push(f);
            }
        }
    }
    let batch = occmap::testing::contract::BatchInput {
        params: occmap::testing::contract::Params {
            n_rays: rays.len() as u32,
            ..params
        },
        rays: &rays,
        gauss: &gauss,
    };
    // Each engine's bricks with their cells, hits and misses, in key order
    // (the engines give bricks their slots in different orders).
    let cpb = c.brick_shape().cells_per_brick();
    let map = |mut e: Box<dyn Engine>| {
        e.run(&batch).unwrap();
        let (keys, l) = e.into_layers(true).unwrap();
        let mut bricks: Vec<_> = keys
            .iter()
            .enumerate()
            .map(|(slot, k)| {
                let r = slot * cpb..(slot + 1) * cpb;
                (
                    *k,
                    l.cells[r.clone()].to_vec(),
                    l.hits[r.clone()].to_vec(),
                    l.misses[r].to_vec(),
                )
            })
            .collect();
        bricks.sort_by_key(|b| b.0);
        bricks
    };
    let twin = map(Box::<TwinEngine>::default());
    assert!(twin.len() > 100, "too few bricks to mean anything");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let cpu = pool.install(|| map(Box::<CpuEngine>::default()));
        assert!(
            cpu == twin,
            "{threads} threads: the CPU engine's bricks differ from the twins'"
        );
    }
}
