//! `occmap compare` by class: occmap's map against OctoMap's map of the same
//! scans (built by OctoMap in the test), a map against its own `.bt`, and
//! the messages people read. Needs OctoMap (liboctomap-dev, octomap-tools, g++).

mod common;

use common::octomap::{self, tmp};
use std::path::Path;
use std::process::{Command, Output};

const SPHERE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/octomap/spherical_scan.graph"
);

fn occmap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn compare_json(a: &Path, b: &Path) -> serde_json::Value {
    let o = occmap(&[
        "compare",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--json",
    ]);
    serde_json::from_str(&ok(&o)).unwrap()
}

/// occmap's map of the sphere scan, as .occ and as its own .bt export.
fn ours() -> (String, String) {
    let (occ, bt) = (tmp("ours.occ"), tmp("ours.bt"));
    let (occ, bt) = (occ.to_str().unwrap(), bt.to_str().unwrap());
    ok(&occmap(&[
        "map",
        SPHERE,
        "--resolution",
        "0.05",
        "--backend",
        "cpu",
        "-o",
        occ,
        "--bt",
        bt,
    ]));
    (occ.to_string(), bt.to_string())
}

#[test]
fn occmap_agrees_with_octomaps_map_of_the_same_scans() {
    let (occ, _) = ours();
    let (bt, ot) = (tmp("theirs.bt"), tmp("theirs.ot"));
    octomap::graph2tree(&["-i", SPHERE, "-res", "0.05"], &bt);
    octomap::map_ot(Path::new(SPHERE), 0.05, &ot);
    for theirs in [&bt, &ot] {
        let v = compare_json(Path::new(&occ), theirs);
        let agreement = v["agreement"].as_f64().unwrap();
        eprintln!("occmap vs OctoMap {}: {v}", theirs.display());
        assert!(agreement >= 0.99, "{v}");
        let c = &v["confusion"];
        let n = |a: &str, b: &str| c[a][b].as_u64().unwrap();
        // The confusion matrix adds up to the cells known in either.
        let total: u64 = ["occupied", "free", "unknown"]
            .iter()
            .flat_map(|a| ["occupied", "free", "unknown"].map(|b| n(a, b)))
            .sum();
        assert_eq!(total, v["known_in_either"].as_u64().unwrap());
        assert_eq!(n("unknown", "unknown"), 0);
        assert_eq!(
            n("occupied", "occupied") + n("free", "free"),
            v["agree"].as_u64().unwrap()
        );
        assert!(n("occupied", "occupied") > 5000, "{v}");
        // Float vs fixed-point ray walks: not bit for bit.
        assert_eq!(v["exact"], false);
    }
}

#[test]
fn a_map_agrees_with_its_own_bt_export() {
    let (occ, bt) = ours();
    let v = compare_json(Path::new(&occ), Path::new(&bt));
    assert_eq!(v["agreement"], 1.0, "{v}");
    assert_eq!(v["confusion"]["occupied"]["free"], 0);
    // The .bt holds classes only: bit for bit it differs, and --exact says so.
    let o = occmap(&["compare", &occ, &bt, "--exact"]);
    assert_eq!(o.status.code(), Some(1));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(!text.contains("Some(") && !text.contains("None"), "{text}");
    assert!(text.contains("(p = 0.") && text.contains("free"), "{text}");
    let o = occmap(&["compare", &occ, &occ, "--exact"]);
    assert!(ok(&o).contains("identical"));
}

#[test]
fn differences_read_as_classes_and_probabilities() {
    let dir = tmp("diff");
    std::fs::create_dir_all(&dir).unwrap();
    let mut a = occmap::Map::new(occmap::MapConfig::new_2d(0.1));
    let f = a.config.fixed();
    for x in 0..10 {
        a.set([x, 0, 0], f.l_min);
    }
    let mut b = a.clone();
    b.set([3, 0, 0], f.l_max);
    b.set([20, 0, 0], f.l_min);
    a.set([30, 0, 0], f.l_max);
    let (pa, pb) = (dir.join("a.occ"), dir.join("b.occ"));
    occmap::io::occ::write_occ(&a, &pa).unwrap();
    occmap::io::occ::write_occ(&b, &pb).unwrap();
    let o = occmap(&["compare", pa.to_str().unwrap(), pb.to_str().unwrap()]);
    let text = ok(&o);
    // 9 agree of 12 known in either.
    assert!(
        text.contains("9 of 12 cells known in either agree by class (75.00 %)"),
        "{text}"
    );
    assert!(
        text.contains(
            "cell [3, 0, 0] at (0.350, 0.050, 0.050) m: free (p = 0.119) vs occupied (p = 0.971)"
        ),
        "{text}"
    );
    assert!(text.contains("occupied (p = 0.971) vs unknown"), "{text}");
    let v = compare_json(&pa, &pb);
    assert_eq!(v["confusion"]["free"]["occupied"], 1);
    assert_eq!(v["confusion"]["unknown"]["free"], 1);
    assert_eq!(v["confusion"]["occupied"]["unknown"], 1);
    assert_eq!(v["examples"][0]["a_class"], "free");
    // Maps of different resolutions are not the same cells: refused.
    let c = occmap::Map::new(occmap::MapConfig::new_2d(0.2));
    let pc = dir.join("c.occ");
    occmap::io::occ::write_occ(&c, &pc).unwrap();
    let o = occmap(&["compare", pa.to_str().unwrap(), pc.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("different resolutions (0.1 m and 0.2 m)"));
}

/// The speed work must keep OctoMap's map: a smaller cut of the lidar
/// workload (two scans of a 32 x 512 lidar in the 40 x 40 x 6 m building),
/// mapped at 0.1 m / 20 m by occmap's CPU engine and by OctoMap's
/// graph2tree, agrees on at least 99.5 % of the voxels either calls known.
#[test]
fn lidar_building_agrees_with_octomap() {
    let scene = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/building-lidar-10.toml"
    ))
    .unwrap();
    let scene = scene
        .replace("beams = 64", "beams = 32")
        .replace("azimuth_steps = 1024", "azimuth_steps = 512")
        .lines()
        .map(|l| {
            if l.starts_with("waypoints") {
                "waypoints = [[4.0, 9.5, 1.8], [29.5, 9.5, 1.8]]\nstep = 12.0".to_string()
            } else if l.starts_with("step =") {
                String::new()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let (toml, graph, occ, bt) = (
        tmp("lidar.toml"),
        tmp("lidar.graph"),
        tmp("lidar.occ"),
        tmp("lidar-octomap.bt"),
    );
    std::fs::write(&toml, scene).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_string();
    ok(&occmap(&["simulate", &s(&toml), "-o", &s(&graph)]));
    let args = [
        "--resolution",
        "0.1",
        "--max-range",
        "20",
        "--backend",
        "cpu",
    ];
    ok(&occmap(
        &[&["map", &s(&graph), "-o", &s(&occ)][..], &args[..]].concat(),
    ));
    octomap::graph2tree(&["-i", &s(&graph), "-res", "0.1", "-m", "20"], &bt);
    // graph2tree writes its full tree (log-odds) beside the .bt.
    let full = Path::new(&format!("{}.ot", s(&bt))).to_path_buf();
    let v = compare_json(&occ, &full);
    eprintln!("occmap vs OctoMap on the lidar building: {v}");
    let c = &v["confusion"];
    assert!(c["occupied"]["occupied"].as_u64().unwrap() > 10_000, "{v}");
    assert!(v["agreement"].as_f64().unwrap() >= 0.995, "{v}");
}
