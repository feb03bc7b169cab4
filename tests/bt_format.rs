//! OctoMap `.bt`: the sample map's facts, byte-exact round trips, OctoMap's
//! own reader on what occmap writes, occmap's map against OctoMap's map of
//! the same scans, and corrupt trees. Needs liboctomap-dev, octomap-tools
//! and g++ (`apt-get install -y liboctomap-dev octomap-tools g++`): those
//! tests fail, never skip, when they are missing.

mod common;

use occmap::io::bt;
use occmap::Error;
use std::path::Path;
use std::process::Command;

const GEB079: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/octomap/geb079.bt");
const SPHERE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/octomap/spherical_scan.graph"
);
use common::octomap::tmp;

/// What the checker prints for `MODE ARGS`.
fn octomap(args: &[&Path], mode: &str) -> String {
    common::octomap::run(mode, args)
}

fn octomap_json(args: &[&Path], mode: &str) -> serde_json::Value {
    common::octomap::json(mode, args)
}

/// Builds OctoMap's own map with `graph2tree ARGS -o theirs` and compares it
/// cell by cell with `ours`: the checker's counts and the share that agree.
fn against_graph2tree(args: &[&str], theirs: &Path, ours: &Path) -> (serde_json::Value, f64) {
    common::octomap::graph2tree(args, theirs);
    let c = octomap_json(&[ours, theirs], "compare");
    let n = |k: &str| c[k].as_u64().unwrap();
    let total = n("agree") + n("differ") + n("only_a") + n("only_b");
    let agreement = n("agree") as f64 / total as f64;
    (c, agreement)
}

fn occmap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn geb079_info_matches_octomap() {
    let t = bt::read_bt(Path::new(GEB079)).unwrap();
    let i = &t.info;
    assert_eq!(i.nodes, 532_566);
    assert_eq!(i.occupied_leaves, 143_729);
    assert_eq!(i.free_leaves, 284_415);
    assert_eq!(i.resolution, 0.08);
    let o = octomap_json(&[Path::new(GEB079)], "info");
    assert_eq!(o["nodes"], 532_566);
    assert_eq!(o["occupied_leaves"], 143_729);
    assert_eq!(o["free_leaves"], 284_415);
    let vol = o["occupied_volume_m3"].as_f64().unwrap();
    assert!(
        (i.occupied_volume_m3 - vol).abs() < 1e-6,
        "{} vs {vol}",
        i.occupied_volume_m3
    );
}

#[test]
fn cli_info_json_reports_the_tree() {
    let out = occmap(&["info", GEB079, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["format"], "bt");
    assert_eq!(v["nodes"], 532_566);
    assert_eq!(v["occupied_leaves"], 143_729);
    assert_eq!(v["free_leaves"], 284_415);
    assert_eq!(v["resolution"], 0.08);
    let vol = v["occupied_volume_m3"].as_f64().unwrap();
    assert!((vol - 95.064576).abs() < 1e-6, "{vol}");
    // The expanded map: every leaf's cells at 8 cm.
    assert_eq!(v["map"]["occupied_cells"], v["occupied_cells"]);
    assert_eq!(v["map"]["known_cells"], 185_673 + 950_759);
}

#[test]
fn geb079_round_trip_is_byte_exact() {
    // geb079 was written by OctoMap after pruning; occmap's writer prunes the
    // same way, so the tree bytes come back identical.
    let bytes = std::fs::read(GEB079).unwrap();
    let map = bt::read_bt_map(Path::new(GEB079)).unwrap();
    let back = bt::encode_bt(&map).unwrap();
    let data = |b: &[u8]| {
        let i = b.windows(5).position(|w| w == b"data\n").unwrap() + 5;
        b[i..].to_vec()
    };
    assert_eq!(data(&back), data(&bytes));
    let t = bt::decode_bt(&back, Path::new("back.bt")).unwrap();
    assert_eq!(t.info.nodes, 532_566);
}

#[test]
fn octomap_reads_what_occmap_writes() {
    let map = occmap::io::read_map(Path::new(GEB079)).unwrap();
    let out = tmp("geb079-out.bt");
    bt::write_bt(&map, &out).unwrap();
    let o = octomap_json(&[&out], "info");
    assert_eq!(o["nodes"], 532_566);
    assert_eq!(o["occupied_leaves"], 143_729);
    assert_eq!(o["free_leaves"], 284_415);
    // The same leaves, one by one, as OctoMap lists them.
    let a = octomap(&[Path::new(GEB079)], "leaves");
    let b = octomap(&[&out], "leaves");
    assert_eq!(a.lines().count(), 143_729 + 284_415);
    assert!(
        a == b,
        "OctoMap lists different leaves for the rewritten file"
    );
}

#[test]
fn occmap_map_matches_octomaps_map_of_the_same_scans() {
    let ours = tmp("sphere-occmap.bt");
    let theirs = tmp("sphere-octomap.bt");
    let out = occmap(&[
        "map",
        SPHERE,
        "--resolution",
        "0.05",
        "--backend",
        "cpu",
        "--bt",
        ours.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (c, agreement) = against_graph2tree(&["-i", SPHERE, "-res", "0.05"], &theirs, &ours);
    eprintln!("occmap vs OctoMap on spherical_scan.graph at 5 cm: {c} ({agreement:.5})");
    // Float vs fixed-point ray walks differ in a few grazing cells only.
    assert!(agreement > 0.999, "{c}");
}

fn bt_error(bytes: &[u8]) -> String {
    match bt::decode_bt(bytes, Path::new("bad.bt")) {
        Err(e @ Error::Input { .. }) => e.to_string(),
        other => panic!("expected an input error, got {other:?}"),
    }
}

#[test]
fn corrupt_trees_are_errors() {
    let good = std::fs::read(GEB079).unwrap();
    let text = |s: &str| s.as_bytes().to_vec();
    // The size field lies, both ways.
    let patch = |from: &str, to: &str| {
        let i = good
            .windows(from.len())
            .position(|w| w == from.as_bytes())
            .unwrap();
        let mut b = good[..i].to_vec();
        b.extend_from_slice(to.as_bytes());
        b.extend_from_slice(&good[i + from.len()..]);
        b
    };
    let e = bt_error(&patch("size 532566", "size 532570"));
    assert!(
        e.contains("size") && e.contains("532570") && e.contains("532566"),
        "{e}"
    );
    let e = bt_error(&patch("size 532566", "size 1000"));
    assert!(
        e.contains("more nodes than its size field (1000)") && e.contains("byte"),
        "{e}"
    );
    // Truncated data.
    let e = bt_error(&good[..good.len() - 100]);
    assert!(e.contains("truncated at byte"), "{e}");
    // Extra bytes after the tree.
    let mut long = good.clone();
    long.extend_from_slice(&[0, 0, 0]);
    let e = bt_error(&long);
    assert!(e.contains("3 unexpected bytes"), "{e}");
    // Header problems.
    assert!(
        bt_error(&text("# Octomap OcTree binary file\nid OcTree\nres 0.1\n"))
            .contains("without a `data` line")
    );
    assert!(bt_error(&text(
        "# Octomap OcTree binary file\nid ColorOcTree\nsize 0\nres 0.1\ndata\n"
    ))
    .contains("ColorOcTree"));
    assert!(bt_error(&text(
        "# Octomap OcTree binary file\nid OcTree\nsize x\nres 0.1\ndata\n"
    ))
    .contains("`x` is not a node count"));
    assert!(bt_error(&text(
        "# Octomap OcTree binary file\nid OcTree\nsize 1\nres nan\ndata\n"
    ))
    .contains("not a resolution"));
    assert!(bt_error(&text("not a tree\n")).contains("not an OctoMap .bt"));
    // A chain of inner nodes deeper than 16 levels.
    let mut deep = text("# Octomap OcTree binary file\nid OcTree\nsize 18\nres 0.1\ndata\n");
    for _ in 0..17 {
        deep.extend_from_slice(&[3, 0]);
    }
    assert!(
        bt_error(&deep).contains("deeper than"),
        "{}",
        bt_error(&deep)
    );
    // An empty tree is fine.
    let t = bt::decode_bt(
        &text("# Octomap OcTree binary file\nid OcTree\nsize 0\nres 0.1\ndata\n"),
        Path::new("e.bt"),
    )
    .unwrap();
    assert_eq!(t.info.nodes, 0);
}

#[test]
fn a_2d_map_exports_as_a_flat_tree_octomap_reads() {
    let mut m = occmap::Map::new(occmap::MapConfig::new_2d(0.1));
    let f = m.config.fixed();
    for x in -40..40 {
        for y in -40..40 {
            m.set([x, y, 0], if x == 0 || y == 7 { f.l_max } else { f.l_min });
        }
    }
    let out = tmp("flat.bt");
    bt::write_bt(&m, &out).unwrap();
    let o = octomap_json(&[&out], "info");
    let t = bt::read_bt(&out).unwrap();
    assert_eq!(o["nodes"].as_u64().unwrap(), t.info.nodes);
    assert_eq!(t.info.occupied_cells, 80 + 80 - 1);
    assert_eq!(t.info.free_cells, 80 * 80 - 159);
    // Outside OctoMap's key range: an error, not a wrapped key.
    m.set([40_000, 0, 0], f.l_max);
    assert!(bt::encode_bt(&m).is_err());
}

#[test]
fn rgbd_room_matches_octomaps_map_of_the_same_clouds() {
    use occmap::input::{self, InputOptions};
    use occmap::sensor::Measurement;
    // The five real depth frames, every 4th pixel, as a scan graph both
    // mappers read: the same f32 points and poses on both sides.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/3d/rgbd_studyroom");
    let opts = InputOptions {
        depth: occmap::io::depth::DepthOptions {
            stride: 4,
            ..Default::default()
        },
        ..Default::default()
    };
    let clouds: Vec<_> = input::load_input(Path::new(dir), &opts)
        .unwrap()
        .measurements
        .into_iter()
        .map(|m| match m {
            Measurement::Cloud(c) => c,
            _ => unreachable!(),
        })
        .collect();
    let graph = tmp("room.graph");
    occmap::io::graph::write_graph(&graph, &clouds).unwrap();
    let (ours, theirs) = (tmp("room-occmap.bt"), tmp("room-octomap.bt"));
    let out = occmap(&[
        "map",
        graph.to_str().unwrap(),
        "--resolution",
        "0.05",
        "--max-range",
        "10",
        "--backend",
        "cpu",
        "--bt",
        ours.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let args = ["-i", graph.to_str().unwrap(), "-res", "0.05", "-m", "10"];
    let (c, agreement) = against_graph2tree(&args, &theirs, &ours);
    eprintln!("occmap vs OctoMap on the RGB-D room at 5 cm: {c} ({agreement:.5})");
    assert!(agreement > 0.99, "{c}");
}
