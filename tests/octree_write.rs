//! The `.bt` and `.ot` writers walk the brick map in OctoMap's depth-first
//! order (io/octree/write.rs). Checked here on maps made to exercise the walk:
//! uniform blocks that prune at every level (inside a brick, across bricks
//! and across cubes of bricks), cells at both ends of the key range, 2D and
//! 3D, and mixed values; what is written reads back as the map, the header's
//! node count is the tree's, the streamed file equals the encoded bytes, and
//! writing again what was read gives the same bytes. OctoMap's own reader
//! on these files is in bt_format.rs and ot_format.rs.

use occmap::io::{bt, ot};
use occmap::{CellState, Map, MapConfig};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::path::Path;

/// A map with uniform blocks of edge 2^k at aligned corners (k = 0..=5, so
/// blocks of 8 or more bricks prune above the bricks) and scattered cells,
/// some at the ends of OctoMap's key range.
fn made_map(config: MapConfig, seed: u64) -> Map {
    let two_d = config.dims == occmap::Dims::Two;
    let f = config.fixed();
    let mut map = Map::new(config);
    let mut rng = StdRng::seed_from_u64(seed);
    let values = [f.l_min, f.l_max, f.l_min / 2, f.l_max / 3, 7, -7];
    for _ in 0..40 {
        let k = rng.random_range(0..=5u32);
        let edge = 1i32 << k;
        let corner = [0, 1, 2].map(|_| rng.random_range(-200..200) * edge);
        let v = values[rng.random_range(0..values.len())];
        let ze = if two_d { 1 } else { edge };
        for z in 0..ze {
            for y in 0..edge {
                for x in 0..edge {
                    let zc = if two_d { 0 } else { corner[2] + z };
                    map.set([corner[0] + x, corner[1] + y, zc], v);
                }
            }
        }
    }
    for _ in 0..2000 {
        let c = [0, 1, 2].map(|_| rng.random_range(-300..300));
        let c = if two_d { [c[0], c[1], 0] } else { c };
        map.set(c, values[rng.random_range(0..values.len())]);
    }
    // The ends of the key range.
    for c in [[-32768, -32768, 0], [32767, 32767, 0], [32767, -32768, 0]] {
        let c = if two_d { c } else { [c[0], c[1], c[0]] };
        map.set(c, f.l_max);
    }
    map
}

fn configs() -> Vec<MapConfig> {
    vec![MapConfig::new_3d(0.1), MapConfig::new_2d(0.05)]
}

#[test]
fn bt_reads_back_as_the_maps_classes() {
    for (seed, config) in configs().into_iter().enumerate() {
        let map = made_map(config, seed as u64);
        let bytes = bt::encode_bt(&map).unwrap();
        let tree = bt::decode_bt(&bytes, Path::new("made.bt")).unwrap();
        let back = tree.to_map(Path::new("made.bt")).unwrap();
        let mut known = 0;
        for (c, v) in map.known_cells() {
            known += 1;
            let want = map.state_of_value(v);
            let want = if want == CellState::Occupied {
                want
            } else {
                CellState::Free
            };
            assert_eq!(back.state(c), want, "cell {c:?}");
        }
        assert_eq!(back.known_cells().count(), known, "no cell gained");
        // Pruning happened in 3D (a 2D tree is one cell thick: nothing
        // merges): uniform blocks became leaves above depth 16, some of them
        // above the bricks' depth (13).
        if map.config.dims == occmap::Dims::Three {
            assert!(tree.info.leaves_per_depth[..13].iter().sum::<u64>() > 0);
            assert!(tree.info.leaves_per_depth[13..16].iter().sum::<u64>() > 0);
        }
        // The header's size is the tree's node count.
        assert_eq!(
            tree.info.nodes,
            1 + tree.info.inner_nodes.saturating_sub(1) + tree.leaves.len() as u64
        );
    }
}

#[test]
fn ot_reads_back_as_the_maps_values() {
    for (seed, config) in configs().into_iter().enumerate() {
        let map = made_map(config, 10 + seed as u64);
        let bytes = ot::encode_ot(&map).unwrap();
        let tree = ot::decode_ot(&bytes, Path::new("made.ot")).unwrap();
        let back = tree.to_map(Path::new("made.ot")).unwrap();
        let mut known = 0;
        for (c, v) in map.known_cells() {
            known += 1;
            assert_eq!(back.get(c), Some(v), "cell {c:?}");
        }
        assert_eq!(back.known_cells().count(), known, "no cell gained");
        if map.config.dims == occmap::Dims::Three {
            assert!(
                tree.leaves.iter().any(|l| l.depth < 13),
                "pruned above the bricks"
            );
        }
        assert_eq!(tree.nodes, tree.inner_nodes + tree.leaves.len() as u64);
    }
}

#[test]
fn written_files_are_the_encoded_bytes_and_rewrite_the_same() {
    let dir = std::env::temp_dir().join(format!("occmap-octree-write-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (seed, config) in configs().into_iter().enumerate() {
        let map = made_map(config, 20 + seed as u64);
        let (bt_path, ot_path) = (dir.join("m.bt"), dir.join("m.ot"));
        bt::write_bt(&map, &bt_path).unwrap();
        ot::write_ot(&map, &ot_path).unwrap();
        let bt_bytes = std::fs::read(&bt_path).unwrap();
        let ot_bytes = std::fs::read(&ot_path).unwrap();
        assert_eq!(bt_bytes, bt::encode_bt(&map).unwrap());
        assert_eq!(ot_bytes, ot::encode_ot(&map).unwrap());
        // What was read, written again, is the same tree (a 2D map reads
        // back as a 3D map one cell thick, which writes the same tree).
        let bt_again = bt::read_bt_map(&bt_path).unwrap();
        assert_eq!(bt::encode_bt(&bt_again).unwrap(), bt_bytes);
        let ot_again = ot::read_ot_map(&ot_path).unwrap();
        assert_eq!(ot::encode_ot(&ot_again).unwrap(), ot_bytes);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn empty_maps_are_empty_trees_and_far_cells_are_errors() {
    let map = Map::new(MapConfig::new_3d(0.1));
    let tree = bt::decode_bt(&bt::encode_bt(&map).unwrap(), Path::new("e.bt")).unwrap();
    assert_eq!(tree.info.nodes, 0);
    assert_eq!(
        ot::decode_ot(&ot::encode_ot(&map).unwrap(), Path::new("e.ot"))
            .unwrap()
            .nodes,
        0
    );
    let mut far = Map::new(MapConfig::new_3d(0.1));
    far.set([1, 2, 3], 100);
    far.set([32768, 0, 0], 100);
    for e in [
        bt::encode_bt(&far).unwrap_err(),
        ot::encode_ot(&far).unwrap_err(),
    ] {
        let m = e.to_string();
        assert!(
            m.contains("[32768, 0, 0]") && m.contains("key range"),
            "{m}"
        );
    }
}
