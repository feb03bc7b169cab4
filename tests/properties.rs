//! Property tests (proptest): for random valid scans on random configs the
//! GPU map equals the CPU map; batch size and how the scans are split into
//! calls never change a map; `.occ` round trips are lossless; a `.bt`
//! export read back keeps every cell's class. GPU cases are few (lavapipe
//! is slow); `PROPTEST_CASES` raises every count for a longer run.

mod common;

use occmap::io::{bt, occ};
use occmap::{Backend, CellState, Dims, Map, MapConfig, Mapper, Policy, Scan, SensorModel};
use proptest::prelude::*;

/// `default` cases, or `PROPTEST_CASES` for a longer run.
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A random valid config: resolution, dims, policy, model, ranges, counts.
fn config() -> impl Strategy<Value = MapConfig> {
    (
        prop::sample::select(vec![0.05, 0.1, 0.25, 0.3]),
        any::<bool>(),
        any::<bool>(),
        prop::sample::select(vec![SensorModel::Constant, SensorModel::Gaussian]),
        2.0f64..12.0,
        0.0f64..0.5,
        prop::sample::select(vec![1u32, 2, 5, 32]),
        any::<bool>(),
    )
        .prop_map(
            |(resolution, three, per_ray, model, max_range, min_range, batch, counts)| {
                let c = MapConfig {
                    resolution,
                    dims: if three { Dims::Three } else { Dims::Two },
                    policy: if per_ray {
                        Policy::PerRay
                    } else {
                        Policy::PerScan
                    },
                    // The Gaussian model needs the per-ray policy.
                    model: if per_ray {
                        model
                    } else {
                        SensorModel::Constant
                    },
                    sigma: 2.0 * resolution,
                    max_range,
                    min_range,
                    batch_scans: batch,
                    counts,
                    ..MapConfig::default()
                };
                c.validate().expect("the strategy makes valid configs");
                c
            },
        )
}

fn cpu_map(config: &MapConfig, scans: &[Scan], splits: &[usize]) -> Map {
    let mut m = Mapper::new(config.clone(), Backend::Cpu).unwrap();
    let mut at = 0;
    for &s in splits {
        let end = (at + s).min(scans.len());
        m.insert_scans(&scans[at..end]).unwrap();
        at = end;
    }
    m.insert_scans(&scans[at..]).unwrap();
    m.finish().unwrap().0
}

fn assert_exact(a: &Map, b: &Map) -> Result<(), TestCaseError> {
    let d = occmap::compare(a, b);
    prop_assert!(d.is_exact(), "maps differ: {:?}", d);
    let d = occmap::compare(b, a);
    prop_assert!(d.is_exact(), "maps differ: {:?}", d);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(16)))]

    #[test]
    fn gpu_map_equals_cpu_map(config in config(), seed in any::<u64>(), n in 1usize..6, rays in 1usize..60) {
        let scans = common::random_scans(&config, seed, n, rays);
        let cpu = common::build(&config, &scans, false);
        let gpu = common::build(&config, &scans, true);
        assert_exact(&cpu, &gpu)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(64)))]

    #[test]
    fn batch_size_and_splitting_never_change_a_per_scan_map(
        config in config(),
        seed in any::<u64>(),
        n in 1usize..12,
        rays in 1usize..40,
        batch in prop::sample::select(vec![1u32, 3, 7, 32]),
        splits in prop::collection::vec(0usize..5, 0..4),
    ) {
        let config = MapConfig { policy: Policy::PerScan, model: SensorModel::Constant, ..config };
        let scans = common::random_scans(&config, seed, n, rays);
        let whole = cpu_map(&config, &scans, &[]);
        let other = MapConfig { batch_scans: batch, ..config };
        assert_exact(&whole, &cpu_map(&other, &scans, &splits))?;
    }

    #[test]
    fn occ_round_trip_is_lossless(
        config in config(),
        cells in prop::collection::vec(((-3000i32..3000, -3000i32..3000, -40i32..40), any::<i32>(), any::<u32>(), any::<u32>()), 0..300),
    ) {
        let mut map = Map::new(config.clone());
        for ((x, y, z), v, h, m) in cells {
            let z = if config.dims == Dims::Two { 0 } else { z };
            // i32::MIN is the unknown marker, never a stored value.
            map.set([x, y, z], v.max(i32::MIN + 1));
            if config.counts {
                map.set_counts([x, y, z], h, m);
            }
        }
        let back = occ::decode_occ(&occ::encode_occ(&map), std::path::Path::new("<test>")).unwrap();
        assert_exact(&map, &back)?;
        prop_assert_eq!(&back.config, &map.config);
        if config.counts {
            prop_assert_eq!(back.count_layers().0.len(), map.count_layers().0.len());
            for (c, _) in map.known_cells() {
                prop_assert_eq!(back.counts(c), map.counts(c));
            }
        }
    }

    #[test]
    fn bt_export_keeps_every_cells_class(
        res in prop::sample::select(vec![0.05, 0.1, 0.2]),
        cells in prop::collection::vec(((-500i32..500, -500i32..500, -100i32..100), -2000i32..2000), 1..400),
    ) {
        let mut map = Map::new(MapConfig::new_3d(res));
        for ((x, y, z), v) in cells {
            map.set([x, y, z], v);
        }
        let tree = bt::decode_bt(&bt::encode_bt(&map).unwrap(), std::path::Path::new("<test>")).unwrap();
        let back = tree.to_map(std::path::Path::new("<test>")).unwrap();
        let class = |m: &Map, s: CellState| m.known_cells().filter(|(_, v)| m.state_of_value(*v) == s).count();
        for (c, v) in map.known_cells() {
            let want = match map.state_of_value(v) {
                CellState::Occupied => CellState::Occupied,
                _ => CellState::Free,
            };
            prop_assert_eq!(back.state(c), want, "cell {:?} value {}", c, v);
        }
        prop_assert_eq!(back.summary().known_cells, map.summary().known_cells);
        prop_assert_eq!(class(&back, CellState::Occupied), class(&map, CellState::Occupied));
    }
}
