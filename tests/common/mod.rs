//! Shared test helpers: one GPU device for the whole test binary, and seeded
//! random scans with the awkward cases mixed in.
#![allow(dead_code)]

pub mod cli;
pub mod octomap;

use glam::DVec3;
use occmap::engine::GpuContext;
use occmap::{Backend, Dims, Map, MapConfig, Mapper, Ray, Scan};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::sync::{Arc, OnceLock};

/// The device GPU tests run on. Panics (fails the test, never skips) when
/// there is none, with the message that says how to install lavapipe.
pub fn gpu() -> Arc<GpuContext> {
    static CTX: OnceLock<Result<Arc<GpuContext>, String>> = OnceLock::new();
    match CTX.get_or_init(|| GpuContext::new().map(Arc::new).map_err(|e| e.to_string())) {
        Ok(c) => c.clone(),
        Err(e) => panic!("GPU test cannot run: {e}"),
    }
}

/// The map of `scans` on the GPU (`gpu`) or the multi-threaded CPU path.
pub fn build(config: &MapConfig, scans: &[Scan], gpu: bool) -> Map {
    let mut m = if gpu {
        Mapper::with_gpu(config.clone(), self::gpu()).unwrap()
    } else {
        Mapper::new(config.clone(), Backend::Cpu).unwrap()
    };
    m.insert_scans(scans).unwrap();
    m.finish().unwrap().0
}

/// Asserts that two maps hold the same cells, bit for bit (log-odds and,
/// when kept, hit/miss counts), compared in both directions, and that they
/// agree on at least `min_agree` cells (an empty or tiny map proves
/// nothing). Returns how many cells agree.
pub fn assert_same_map(a: &Map, b: &Map, min_agree: u64, what: &str) -> u64 {
    for (x, y, dir) in [(a, b, "a vs b"), (b, a, "b vs a")] {
        let d = occmap::compare(x, y);
        assert!(
            d.is_exact(),
            "{what} ({dir}): {} differ, {} only in the first, {} only in the second \
             (of {} agreeing); e.g. {:?}",
            d.differ,
            d.only_a,
            d.only_b,
            d.agree,
            d.examples
        );
        assert!(
            d.agree >= min_agree,
            "{what}: {} cells agree, too few to mean anything (want {min_agree})",
            d.agree
        );
    }
    assert_eq!(a.config, b.config, "{what}: configs differ");
    occmap::compare(a, b).agree
}

/// The map of `scans` on the multi-threaded CPU path, after asserting
/// (with [`assert_same_map`]) that the GPU builds the same one.
pub fn assert_parity(config: &MapConfig, scans: &[Scan], min_agree: u64, what: &str) -> Map {
    let cpu = build(config, scans, false);
    let gpu = build(config, scans, true);
    assert_same_map(&cpu, &gpu, min_agree, what);
    cpu
}

/// Random scans around the origin (negative coordinates included), with
/// axis-aligned, diagonal, zero-length, max-range and out-of-range rays,
/// rays starting or ending exactly on cell faces, and rays crossing brick
/// borders.
pub fn random_scans(
    config: &MapConfig,
    seed: u64,
    scans: usize,
    rays_per_scan: usize,
) -> Vec<Scan> {
    let mut rng = StdRng::seed_from_u64(seed);
    let r = config.resolution;
    let max = config.max_range;
    let three = config.dims == Dims::Three;
    let mut out = Vec::new();
    for _ in 0..scans {
        let origin = DVec3::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            if three {
                rng.random_range(-1.0..1.0)
            } else {
                0.0
            },
        );
        let mut rays = Vec::new();
        for i in 0..rays_per_scan {
            let kind = rng.random_range(0..10);
            let dir = match i % 7 {
                // axis-aligned
                0 => [
                    DVec3::X,
                    DVec3::NEG_X,
                    DVec3::Y,
                    DVec3::NEG_Y,
                    DVec3::Z,
                    DVec3::NEG_Z,
                ][rng.random_range(0..if three { 6 } else { 4 })],
                // exact diagonals
                1 => DVec3::new(
                    if rng.random_bool(0.5) { 1.0 } else { -1.0 },
                    if rng.random_bool(0.5) { 1.0 } else { -1.0 },
                    if three && rng.random_bool(0.5) {
                        1.0
                    } else {
                        0.0
                    },
                )
                .normalize(),
                _ => {
                    let v = DVec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        if three {
                            rng.random_range(-1.0..1.0)
                        } else {
                            0.0
                        },
                    );
                    if v.length() < 1e-6 {
                        DVec3::X
                    } else {
                        v.normalize()
                    }
                }
            };
            let len = match kind {
                0 => 0.0,                              // zero-length
                1 => rng.random_range(0.0..r),         // inside one cell
                2 => max,                              // exactly max range
                3 => max * rng.random_range(1.0..3.0), // beyond max range
                _ => rng.random_range(0.0..max),
            };
            // Start some rays exactly on cell faces and corners.
            let o = if i % 11 == 0 {
                (origin / r).round() * r
            } else {
                origin
            };
            let end = o + dir * len;
            // End some exactly on cell faces, edges and corners too: a walk
            // going down an axis ends there on the face it would cross next.
            let end = if i % 13 == 0 {
                (end / r).round() * r
            } else {
                end
            };
            rays.push(if rng.random_range(0..4) == 0 {
                Ray::miss(o, end)
            } else {
                Ray::hit(o, end)
            });
        }
        out.push(Scan { rays, dropped: 0 });
    }
    out
}
