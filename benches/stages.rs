//! `cargo bench --bench stages`: each step of mapping on its own, on one
//! scan of the lidar workload (`scenes/building-lidar-10.toml`: 64 x 1024
//! rays, 0.1 m, max range 20 m), in rays per second:
//!
//! - `rays/f64` turns the sensor's f64 rays into the stages' fixed-point
//!   rays (`ray::prepare_run`, as the mapper does); `rays/stage` makes them from the raw ranges
//!   with the `rays` stage's CPU twin (`Mapper::insert_lidar` less the map);
//! - `walk` is the face-by-face cell walk alone (`cpu::common::walk`);
//! - `cpu engine` maps the scan into a map that already holds it (the
//!   steady state: bricks exist, cells get their once-per-scan update), and
//!   `cpu engine, new map` into an empty one (brick allocation included);
//! - `twins` runs the stages' CPU twins (`bricks`, `traverse`, `update`) on
//!   the same scan, as the GPU would run the shaders.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use occmap::engine::fixed::FRAC_BITS;
use occmap::sensor::Measurement;
use occmap::sim::Scene3d;
use occmap::testing::direct::CpuEngine;
use occmap::testing::ray::{prepare, prepare_run, Prepared, PREPARE_RUN};
use occmap::testing::stages::common::walk;
use occmap::testing::twin::TwinEngine;
use occmap::testing::Engine;
use occmap::{Dims, MapConfig, Mapper, Scan};
use std::path::Path;

fn workload() -> (MapConfig, Measurement, Scan) {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/building-lidar-10.toml"
    ));
    let scene = Scene3d::load(path).expect("the lidar scene parses");
    let mut first = None;
    scene
        .for_each_scan(|m| {
            first.get_or_insert(m);
            Ok(())
        })
        .expect("the scene simulates");
    let config = MapConfig {
        dims: Dims::Three,
        resolution: 0.1,
        max_range: 20.0,
        ..MapConfig::default()
    };
    let m = first.expect("the scene has a scan");
    let scan = m.to_scan(&config).expect("the scan has rays");
    (config, m, scan)
}

fn mapper(config: &MapConfig, engine: Box<dyn Engine>) -> Mapper {
    Mapper::with_engine(config.clone(), engine).expect("a valid config")
}

fn stages(c: &mut Criterion) {
    let (config, lidar, scan) = workload();
    let fixed: Vec<_> = scan
        .rays
        .iter()
        .filter_map(|r| match prepare(r, &config, 0).expect("rays prepare") {
            Prepared::Ray(f) => Some(f),
            Prepared::TooShort => None,
        })
        .collect();
    let mut g = c.benchmark_group("lidar scan (65,536 rays)");
    g.throughput(Throughput::Elements(scan.rays.len() as u64));
    g.sample_size(10);
    g.bench_function("rays/f64", |b| {
        let mut out = vec![None; scan.rays.len()];
        b.iter(|| {
            for (rays, out) in scan
                .rays
                .chunks(PREPARE_RUN)
                .zip(out.chunks_mut(PREPARE_RUN))
            {
                prepare_run(rays, &config, 0, out).unwrap();
            }
            out.len()
        })
    });
    if let Measurement::Lidar(l) = &lidar {
        // The same mapper each time: its rays-stage sensor is made once.
        let mut m = mapper(&config, Box::new(CpuEngine::default()));
        g.bench_function("rays/stage + cpu engine", |b| {
            b.iter(|| {
                m.insert_lidar(l).unwrap();
                m.flush().unwrap()
            })
        });
    }
    g.bench_function("walk", |b| {
        b.iter(|| {
            let mut n = 0u64;
            for r in &fixed {
                walk(r.origin, r.end, [FRAC_BITS; 3], |_, _| n += 1);
            }
            n
        })
    });
    let mut steady = mapper(&config, Box::new(CpuEngine::default()));
    steady.insert_scan(&scan).unwrap();
    steady.flush().unwrap();
    g.bench_function("cpu engine", |b| {
        b.iter(|| {
            steady.insert_scan(&scan).unwrap();
            steady.flush().unwrap()
        })
    });
    g.bench_function("cpu engine, new map", |b| {
        b.iter(|| {
            let mut m = mapper(&config, Box::new(CpuEngine::default()));
            m.insert_scan(&scan).unwrap();
            m.finish().unwrap().1
        })
    });
    let mut twins = mapper(&config, Box::new(TwinEngine::default()));
    twins.insert_scan(&scan).unwrap();
    twins.flush().unwrap();
    g.bench_function("twins", |b| {
        b.iter(|| {
            twins.insert_scan(&scan).unwrap();
            twins.flush().unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, stages);
criterion_main!(benches);
