//! OctoMap `.ot` (full trees, float log-odds per node): OctoMap's own reader
//! on what occmap writes, occmap's reader on what OctoMap writes, and
//! corrupt trees. Needs liboctomap-dev and g++ (fails, never skips, without).

mod common;

use common::octomap::{self, tmp};
use occmap::engine::fixed;
use occmap::io::{bt, ot};
use occmap::Error;
use std::path::Path;
use std::process::Command;

const SPHERE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/octomap/spherical_scan.graph"
);

fn occmap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args(args)
        .output()
        .unwrap()
}

/// Every leaf OctoMap lists (key of its min corner, depth, log-odds)
/// checked against the cells of `map`: each covered cell holds the leaf's
/// log-odds, and the leaves cover exactly the map's known cells.
fn leaves_match_map(listing: &str, map: &occmap::Map) {
    let mut covered = 0u64;
    for line in listing.lines() {
        let v: Vec<f64> = line.split(' ').map(|t| t.parse().unwrap()).collect();
        let (key, depth, l) = (
            [v[0], v[1], v[2]].map(|k| k as i32 - bt::KEY_OFFSET),
            v[3] as u32,
            v[5],
        );
        let edge = 1i32 << (16 - depth);
        for z in 0..edge {
            for y in 0..edge {
                for x in 0..edge {
                    let c = [key[0] + x, key[1] + y, key[2] + z];
                    assert_eq!(
                        map.get(c),
                        Some(fixed::to_fixed(l)),
                        "cell {c:?} of leaf `{line}`"
                    );
                    covered += 1;
                }
            }
        }
    }
    assert_eq!(covered, map.summary().known_cells);
}

#[test]
fn octomap_reads_what_occmap_writes() {
    let (occ, out) = (tmp("sphere.occ"), tmp("sphere-occmap.ot"));
    let o = occmap(&[
        "map",
        SPHERE,
        "--resolution",
        "0.05",
        "--backend",
        "cpu",
        "-o",
        occ.to_str().unwrap(),
        "--ot",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let map = occmap::io::read_map(&occ).unwrap();
    let info = octomap::json("info", &[&out]);
    let t = ot::read_ot(&out).unwrap();
    assert_eq!(info["nodes"].as_u64().unwrap(), t.nodes);
    assert_eq!(
        info["occupied_leaves"].as_u64().unwrap() + info["free_leaves"].as_u64().unwrap(),
        t.leaves.len() as u64
    );
    // Pruned: fewer leaves than cells (136,776 cells, 18,994 leaves).
    assert!(t.leaves.len() * 4 < map.summary().known_cells as usize);
    leaves_match_map(&octomap::run("leaves", &[&out]), &map);
    // Read back by occmap: the same map, bit for bit.
    let back = ot::read_ot_map(&out).unwrap();
    assert!(occmap::compare(&map, &back).is_exact());
    // `info` reports the tree as OctoMap counts it.
    let o = occmap(&["info", out.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (v["format"].as_str(), v["nodes"].as_u64()),
        (Some("ot"), Some(t.nodes))
    );
    assert_eq!(v["map"]["known_cells"], map.summary().known_cells);
    // `export` writes the same bytes as `map --ot`.
    let exported = tmp("sphere-export.ot");
    let o = occmap(&["export", occ.to_str().unwrap(), exported.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(&exported).unwrap(),
        std::fs::read(&out).unwrap()
    );
}

#[test]
fn occmap_reads_what_octomap_writes() {
    let theirs = tmp("sphere-octomap.ot");
    octomap::map_ot(Path::new(SPHERE), 0.05, &theirs);
    let t = ot::read_ot(&theirs).unwrap();
    let info = octomap::json("info", &[&theirs]);
    assert_eq!(info["nodes"].as_u64().unwrap(), t.nodes);
    assert_eq!(t.resolution, 0.05);
    let map = ot::read_ot_map(&theirs).unwrap();
    // OctoMap's float log-odds, to the nearest 1/1024 nat.
    leaves_match_map(&octomap::run("leaves", &[&theirs]), &map);
    // The same tree written back by occmap is one OctoMap reads with the
    // same nodes (OctoMap's tree is pruned the same way).
    let again = tmp("sphere-again.ot");
    ot::write_ot(&map, &again).unwrap();
    assert_eq!(octomap::json("info", &[&again])["nodes"], info["nodes"]);
}

fn ot_error(bytes: &[u8]) -> String {
    match ot::decode_ot(bytes, Path::new("bad.ot")) {
        Err(e @ Error::Input { .. }) => e.to_string(),
        other => panic!("expected an input error, got {other:?}"),
    }
}

#[test]
fn corrupt_full_trees_are_errors() {
    let mut m = occmap::Map::new(occmap::MapConfig::new_3d(0.1));
    for x in 0..5 {
        m.set([x, 0, 0], 700 * x - 1000);
    }
    let good = ot::encode_ot(&m).unwrap();
    assert!(ot::decode_ot(&good, Path::new("good.ot")).is_ok());
    let data = good.windows(5).position(|w| w == b"data\n").unwrap() + 5;
    let e = ot_error(&good[..good.len() - 3]);
    assert!(e.contains("truncated at byte"), "{e}");
    let mut long = good.clone();
    long.push(0);
    assert!(ot_error(&long).contains("1 unexpected bytes"));
    let s = String::from_utf8_lossy(&good[..data]).into_owned();
    let size: u64 = s
        .lines()
        .find_map(|l| l.strip_prefix("size "))
        .unwrap()
        .parse()
        .unwrap();
    let lie = |n: u64| {
        let mut b = s
            .replace(&format!("size {size}"), &format!("size {n}"))
            .into_bytes();
        b.extend_from_slice(&good[data..]);
        b
    };
    assert!(ot_error(&lie(size + 1)).contains(&format!("says {}", size + 1)));
    assert!(ot_error(&lie(size - 1)).contains("more nodes than its size field"));
    let mut nan = good.clone();
    nan[data..data + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(
        ot_error(&nan).contains("not a finite value"),
        "{}",
        ot_error(&nan)
    );
    // A chain of 17 inner nodes goes below the deepest level.
    let mut deep = b"# Octomap OcTree file\nid OcTree\nsize 18\nres 0.1\ndata\n".to_vec();
    for _ in 0..17 {
        deep.extend_from_slice(&0f32.to_le_bytes());
        deep.push(1);
    }
    deep.extend_from_slice(&0f32.to_le_bytes());
    deep.push(0);
    assert!(
        ot_error(&deep).contains("below the tree's 16 levels"),
        "{}",
        ot_error(&deep)
    );
    assert!(
        ot_error(b"# Octomap OcTree file\nid ColorOcTree\nsize 0\nres 0.1\ndata\n")
            .contains("only `OcTree` .ot files")
    );
    // The .bt header is not an .ot one, and read_map tells them apart.
    assert!(
        ot_error(b"# Octomap OcTree binary file\nid OcTree\nsize 0\nres 0.1\ndata\n")
            .contains("not an OctoMap .ot file")
    );
    let empty = ot::decode_ot(
        b"# Octomap OcTree file\nid OcTree\nsize 0\nres 0.1\ndata\n",
        Path::new("e.ot"),
    )
    .unwrap();
    assert_eq!((empty.nodes, empty.leaves.len()), (0, 0));
}

#[test]
fn geb079_as_a_full_tree_has_octomaps_nodes() {
    // OctoMap's sample .bt (pruned by OctoMap) rewritten as .ot: the same
    // tree, so OctoMap counts the same nodes and leaves in it.
    let geb = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/octomap/geb079.bt");
    let out = tmp("geb079.ot");
    let o = occmap(&["export", geb, out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info = octomap::json("info", &[&out]);
    assert_eq!(info["nodes"], 532_566);
    assert_eq!(info["occupied_leaves"], 143_729);
    assert_eq!(info["free_leaves"], 284_415);
}
