//! Going on from a saved map: map scans A, save the map as `.occ`, read it
//! back, continue with scans B — the result is the map of A then B made in
//! one run, byte for byte, on every engine (the CPU engine, the stages'
//! twins, the GPU), in 2D and 3D, with count layers.

mod common;

use occmap::io::occ::{decode_occ, encode_occ};
use occmap::testing::direct::CpuEngine;
use occmap::testing::gpu::GpuEngine;
use occmap::testing::twin::TwinEngine;
use occmap::testing::Engine;
use occmap::{Dims, Map, MapConfig, Mapper, Policy, Scan};
use std::path::Path;

type MakeEngine = fn() -> Box<dyn Engine>;

fn engines() -> Vec<(&'static str, MakeEngine)> {
    vec![
        ("cpu", || Box::new(CpuEngine::default())),
        ("twins", || Box::new(TwinEngine::default())),
        ("gpu", || Box::new(GpuEngine::new(common::gpu()).unwrap())),
    ]
}

fn map(config: &MapConfig, scans: &[Scan], engine: Box<dyn Engine>) -> Map {
    let mut m = Mapper::with_engine(config.clone(), engine).unwrap();
    m.insert_scans(scans).unwrap();
    m.finish().unwrap().0
}

#[test]
fn continuing_a_saved_map_equals_one_run() {
    for dims in [Dims::Two, Dims::Three] {
        let config = MapConfig {
            dims,
            policy: Policy::PerScan,
            counts: true,
            resolution: if dims == Dims::Two { 0.05 } else { 0.1 },
            max_range: 4.0,
            ..MapConfig::default()
        };
        let scans = common::random_scans(&config, 5, 50, 300);
        let (a, b) = scans.split_at(30);
        for (name, engine) in engines() {
            let whole = encode_occ(&map(&config, &scans, engine()));
            let first = map(&config, a, engine());
            let saved = decode_occ(&encode_occ(&first), Path::new("a.occ")).unwrap();
            let mut m = Mapper::from_map_with_engine(saved, engine()).unwrap();
            m.insert_scans(b).unwrap();
            let continued = encode_occ(&m.finish().unwrap().0);
            assert!(
                continued == whole,
                "{dims:?} on {name}: A, saved, then B is not the map of A then B"
            );
        }
    }
}

#[test]
fn an_empty_saved_map_continues_too() {
    let config = MapConfig {
        dims: Dims::Three,
        ..MapConfig::default()
    };
    let scans = common::random_scans(&config, 9, 5, 100);
    for (name, engine) in engines() {
        let mut m = Mapper::from_map_with_engine(Map::new(config.clone()), engine()).unwrap();
        m.insert_scans(&scans).unwrap();
        let got = encode_occ(&m.finish().unwrap().0);
        assert!(got == encode_occ(&map(&config, &scans, engine())), "{name}");
    }
}
