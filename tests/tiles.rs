//! Tile stores: `occmap map --tiles DIR` then `occmap merge DIR` gives the
//! untiled run's bytes, for every policy, model and kind of input; a store
//! is one map to the other commands; and a store that is not what it
//! should be is an error naming what is wrong.

mod common;

use common::cli::{occmap, text, tmp};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

fn data(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(p)
        .display()
        .to_string()
}

fn street() -> String {
    data("tiles/street.toml")
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = occmap(dir, args);
    assert!(o.status.success(), "occmap {args:?} failed:\n{}", text(&o));
    text(&o)
}

/// The untiled map of `input` with `flags`, made once per test process:
/// several tests compare their tiles with the same map.
fn untiled(input: &str, flags: &[&str]) -> PathBuf {
    type Cache = Mutex<HashMap<String, Arc<OnceLock<PathBuf>>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let key = format!("{input} {}", flags.join(" "));
    let cell = {
        let mut c = CACHE.get_or_init(Default::default).lock().unwrap();
        let n = c.len();
        let cell = c.entry(key).or_default().clone();
        (cell, n)
    };
    cell.0
        .get_or_init(|| {
            let d = tmp("tiles-untiled", &cell.1.to_string());
            let mut args = vec!["map", input, "-o", "full.occ"];
            args.extend(flags);
            ok(&d, &args);
            d.join("full.occ")
        })
        .clone()
}

/// Maps `input` with `flags` untiled and tiled (tile edge `tile`, at most
/// `group` tiles per group), merges the store, and checks the merged
/// `.occ` is the untiled one byte for byte (and `compare --exact` agrees).
/// Returns the scratch folder and the tiled run's JSON.
fn same_bytes(
    name: &str,
    input: &str,
    flags: &[&str],
    tile: &str,
    group: Option<usize>,
) -> (PathBuf, serde_json::Value) {
    let d = tmp("tiles", name);
    std::fs::copy(untiled(input, flags), d.join("full.occ")).unwrap();
    let g = group.map(|g| g.to_string());
    let mut tiled = vec![
        "map",
        input,
        "--tiles",
        "store",
        "--tile-size",
        tile,
        "--json",
    ];
    if let Some(g) = &g {
        tiled.extend(["--group-tiles", g.as_str()]);
    }
    tiled.extend(flags);
    let out = ok(&d, &tiled);
    let json: serde_json::Value = serde_json::from_str(out.trim()).expect("the run's JSON");
    ok(&d, &["merge", "store", "-o", "merged.occ"]);
    let a = std::fs::read(d.join("full.occ")).unwrap();
    let b = std::fs::read(d.join("merged.occ")).unwrap();
    assert!(
        a == b,
        "{name}: merged tiles differ from the untiled map ({} vs {} bytes)",
        a.len(),
        b.len()
    );
    let cmp = ok(&d, &["compare", "--exact", "full.occ", "merged.occ"]);
    assert!(cmp.contains("identical"), "{name}: {cmp}");
    (d, json)
}

const STREET: &[&str] = &[
    "--resolution",
    "0.1",
    "--max-range",
    "10",
    "--backend",
    "cpu",
];

fn with(extra: &[&'static str]) -> Vec<&'static str> {
    let mut v = STREET.to_vec();
    v.extend(extra);
    v
}

#[test]
fn street_per_scan_in_groups_is_the_untiled_map() {
    let (_, j) = same_bytes("per-scan", &street(), STREET, "3.2", Some(6));
    assert!(j["groups"].as_u64().unwrap() > 5, "{j}");
    assert_eq!(j["tiles"], j["mapped_tiles"]);
    assert_eq!(j["tile_bricks"], 4);
}

#[test]
fn street_per_ray_gaussian_keeps_batch_cuts() {
    // 6,144 rays a scan: batches are cut by ray count after 21 scans, and
    // by --batch-scans 5 in the second run; passed scans keep both cuts
    // (a few groups along the street, each passing the scans at the far end).
    let (_, j) = same_bytes(
        "per-ray-gauss",
        &street(),
        &with(&[
            "--policy", "per-ray", "--model", "gaussian", "--sigma", "0.1",
        ]),
        "4.8",
        Some(6),
    );
    assert!(j["groups"].as_u64().unwrap() >= 3, "{j}");
    let (_, j) = same_bytes(
        "per-ray-b5",
        &street(),
        &with(&["--policy", "per-ray", "--batch-scans", "5"]),
        "4",
        Some(12),
    );
    assert!(j["groups"].as_u64().unwrap() >= 3, "{j}");
}

#[test]
fn counts_per_scan_and_per_ray() {
    same_bytes("counts", &street(), &with(&["--counts"]), "3.2", Some(16));
    same_bytes(
        "counts-per-ray",
        &street(),
        &with(&["--counts", "--policy", "per-ray", "--batch-scans", "7"]),
        "4.8",
        Some(8),
    );
}

#[test]
fn tile_of_one_brick_odd_size_and_tiles_larger_than_the_map() {
    // One brick (1.6 m at 0.2 m), an odd 3 bricks (2.35 m rounds to 2.4 m),
    // and one tile bigger than the street.
    let (_, j) = same_bytes("one-brick", &street(), COARSE, "1.6", Some(300));
    assert_eq!(j["tile_bricks"], 1);
    let (_, j) = same_bytes("odd", &street(), STREET, "2.35", Some(40));
    assert_eq!(j["tile_bricks"], 3);
    assert_eq!(j["tile_size"], 2.4);
    // Tiles start at the map's origin, and the street's cells reach below
    // x = 0 and z = 0: a 500 m tile per octant holds everything.
    let (_, j) = same_bytes("one-tile", &street(), STREET, "500", None);
    assert!(j["tiles"].as_u64().unwrap() <= 8, "{j}");
    assert_eq!(j["groups"], 1);
}

#[test]
fn rgbd_frames() {
    same_bytes(
        "rgbd",
        &data("3d/rgbd_studyroom"),
        &[
            "--resolution",
            "0.05",
            "--up",
            "y",
            "--depth-stride",
            "4",
            "--max-range",
            "4",
            "--backend",
            "cpu",
        ],
        "0.8",
        Some(7),
    );
}

#[test]
fn intel_2d_log() {
    let (_, j) = same_bytes(
        "intel",
        &data("2d/intel.gfs.log"),
        &[
            "--resolution",
            "0.1",
            "--max-range",
            "15",
            "--backend",
            "cpu",
        ],
        "6.4",
        Some(8),
    );
    assert!(j["groups"].as_u64().unwrap() > 3, "{j}");
}

#[test]
fn gpu_backend_lavapipe() {
    // The GPU backend's tiles are the CPU's untiled map too.
    let (d, _) = same_bytes(
        "gpu",
        &street(),
        &[
            "--resolution",
            "0.2",
            "--max-range",
            "8",
            "--backend",
            "gpu",
        ],
        "6.4",
        Some(12),
    );
    assert_eq!(
        std::fs::read(untiled(&street(), COARSE)).unwrap(),
        std::fs::read(d.join("merged.occ")).unwrap()
    );
}

/// The street at 0.2 m (the stores the store tests change).
const COARSE: &[&str] = &[
    "--resolution",
    "0.2",
    "--max-range",
    "8",
    "--backend",
    "cpu",
];

/// A street store at 0.2 m in `name`'s folder, and its untiled map: a copy
/// of one made (and checked against the untiled map) once per process.
fn store(name: &str) -> PathBuf {
    static BASE: OnceLock<PathBuf> = OnceLock::new();
    let base = BASE.get_or_init(|| same_bytes("store", &street(), COARSE, "3.2", Some(10)).0);
    let d = tmp("tiles", name);
    copy_dir(&base.join("store"), &d.join("store"));
    std::fs::copy(base.join("full.occ"), d.join("full.occ")).unwrap();
    d
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

fn tile_files(d: &Path) -> Vec<PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(d.join("store/tiles"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".occ.zst"))
        .collect();
    v.sort();
    v
}

fn failing(d: &Path, args: &[&str]) -> String {
    let o = occmap(d, args);
    assert_eq!(o.status.code(), Some(2), "occmap {args:?}:\n{}", text(&o));
    text(&o)
}

#[test]
fn resume_maps_only_missing_tiles() {
    let d = store("resume");
    let street = street();
    let mut args = vec!["map", &street, "--tiles", "store", "--tile-size", "3.2"];
    args.extend(["--group-tiles", "10", "--json", "--resolution", "0.2"]);
    args.extend(["--max-range", "8", "--backend", "cpu"]);
    // A killed run: some groups' entries and a tile gone, the manifest not
    // written yet, and its lock left behind by a process that is gone.
    let entries: Vec<_> = std::fs::read_dir(d.join("store/tiles"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("done_")
        })
        .collect();
    let gone: Vec<serde_json::Value> = entries[..2]
        .iter()
        .flat_map(|p| {
            let v: Vec<serde_json::Value> =
                serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap();
            v
        })
        .collect();
    for p in &entries[..2] {
        std::fs::remove_file(p).unwrap();
    }
    std::fs::remove_file(d.join("store/manifest.json")).unwrap();
    std::fs::write(d.join("store/lock"), "999999999\n").unwrap();
    let out = ok(&d, &args);
    let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(
        j["mapped_tiles"].as_u64().unwrap(),
        gone.len() as u64,
        "{j}"
    );
    assert!(!d.join("store/lock").exists());
    ok(&d, &["merge", "store", "-o", "again.occ"]);
    assert_eq!(
        std::fs::read(d.join("full.occ")).unwrap(),
        std::fs::read(d.join("again.occ")).unwrap()
    );
    // Nothing missing: nothing mapped.
    let out = ok(&d, &args);
    let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(j["mapped_tiles"], 0);
}

#[test]
fn a_second_run_into_a_locked_store_refuses() {
    let d = store("lock");
    // This test's own process holds the lock: it is alive.
    std::fs::write(d.join("store/lock"), format!("{}\n", std::process::id())).unwrap();
    let street = street();
    let t = failing(
        &d,
        &[
            "map",
            &street,
            "--tiles",
            "store",
            "--tile-size",
            "3.2",
            "--resolution",
            "0.2",
            "--max-range",
            "8",
            "--backend",
            "cpu",
        ],
    );
    assert!(t.contains("another run") && t.contains("lock"), "{t}");
    assert!(d.join("store/lock").exists());
}

#[test]
fn damaged_or_missing_tile_is_named_and_nothing_written() {
    let d = store("damaged");
    let tiles = tile_files(&d);
    let victim = &tiles[tiles.len() / 2];
    let name = victim.file_name().unwrap().to_string_lossy().into_owned();
    // A point query reads the one tile that holds the point: one in
    // another tile is answered (as the untiled map answers it) while the
    // victim is damaged; one in the victim is refused, naming it.
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("store/manifest.json")).unwrap()).unwrap();
    let entries = manifest["tiles"].as_array().unwrap();
    let centre = |e: &serde_json::Value| -> String {
        let (lo, hi) = (&e["known_min"], &e["known_max"]);
        (0..3)
            .map(|a| {
                let v = (lo[a].as_f64().unwrap() + hi[a].as_f64().unwrap()) / 2.0;
                format!("{v}")
            })
            .collect::<Vec<_>>()
            .join(",")
    };
    let victim_entry = entries
        .iter()
        .find(|e| e["file"].as_str().unwrap().ends_with(&format!("/{name}")))
        .expect("the victim's entry");
    let other = entries
        .iter()
        .find(|e| e["key"] != victim_entry["key"] && e["known_cells"].as_u64().unwrap() > 0)
        .expect("another tile");
    let (here, there) = (centre(other), centre(victim_entry));
    let query = |map: &str, p: &str| {
        let o = occmap(&d, &["query", map, "--point", p, "--json"]);
        (o.status.code(), text(&o))
    };
    let before = query("full.occ", &here);
    assert_eq!(before.0, Some(0), "{}", before.1);
    let mut bytes = std::fs::read(victim).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x40;
    std::fs::write(victim, &bytes).unwrap();
    assert_eq!(query("store", &here), before, "a query of another tile");
    let (code, t) = query("store", &there);
    assert_eq!(code, Some(2), "{t}");
    assert!(t.contains(&name) && t.contains("damaged"), "{t}");
    for cmd in [
        vec!["merge", "store", "-o", "out.occ"],
        vec!["render", "store", "-o", "out.png", "--project", "z"],
    ] {
        let t = failing(&d, &cmd);
        assert!(t.contains(&name) && t.contains("damaged"), "{cmd:?}: {t}");
    }
    assert!(!d.join("out.occ").exists() && !d.join("out.png").exists());
    std::fs::remove_file(victim).unwrap();
    for cmd in [
        vec!["merge", "store", "-o", "out.occ"],
        vec!["info", "store"],
    ] {
        let t = failing(&d, &cmd);
        assert!(t.contains(&name) && t.contains("missing"), "{cmd:?}: {t}");
    }
    assert!(!d.join("out.occ").exists());
}

#[test]
fn store_of_another_config_is_refused_and_left_alone() {
    let d = store("config");
    let before = listing(&d.join("store"));
    let street = street();
    let t = failing(
        &d,
        &[
            "map",
            &street,
            "--tiles",
            "store",
            "--tile-size",
            "3.2",
            "--resolution",
            "0.1",
        ],
    );
    assert!(t.contains("plan.json") && t.contains("resolution"), "{t}");
    let t = failing(
        &d,
        &[
            "map",
            &street,
            "--tiles",
            "store",
            "--tile-size",
            "1.6",
            "--resolution",
            "0.2",
            "--max-range",
            "8",
        ],
    );
    assert!(t.contains("tile"), "{t}");
    assert_eq!(before, listing(&d.join("store")));
    // A manifest edited to another resolution: its tiles are of another config.
    let m = d.join("store/manifest.json");
    let text_m = std::fs::read_to_string(&m).unwrap();
    let edited = text_m
        .replace("\"resolution\": 0.2", "\"resolution\": 0.25")
        .replace("3fc999999999999a", "3fd0000000000000");
    assert_ne!(edited, text_m);
    std::fs::write(&m, edited).unwrap();
    let t = failing(&d, &["merge", "store", "-o", "out.occ"]);
    assert!(
        t.contains("tile (") && t.contains("another map config"),
        "{t}"
    );
    assert!(!d.join("out.occ").exists());
}

/// Every file under `dir` with its size and time of change.
fn listing(dir: &Path) -> Vec<(PathBuf, u64, std::time::SystemTime)> {
    let mut v: Vec<_> = walk(dir)
        .into_iter()
        .map(|e| {
            let m = std::fs::metadata(&e).unwrap();
            (e, m.len(), m.modified().unwrap())
        })
        .collect();
    v.sort();
    v
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn merging_into_a_tile_is_refused() {
    let d = store("into-tile");
    let tiles = tile_files(&d);
    let victim = tiles[0].clone();
    let before = std::fs::read(&victim).unwrap();
    let t = failing(&d, &["merge", "store", "-o", victim.to_str().unwrap()]);
    assert!(t.contains("inside the tile store"), "{t}");
    let t = failing(&d, &["merge", "store", "--bt", "store/manifest.json"]);
    assert!(t.contains("inside the tile store"), "{t}");
    assert_eq!(before, std::fs::read(&victim).unwrap());
}

#[test]
fn memory_limit_below_one_tile_is_refused_at_once() {
    let d = tmp("tiles", "limit");
    let street = street();
    // A tile of 32 bricks at 0.1 m: 32^3 bricks of 512 cells, 67 MB.
    let t = failing(
        &d,
        &[
            "map",
            &street,
            "--tiles",
            "store",
            "--tile-size",
            "25.6",
            "--resolution",
            "0.1",
            "--memory-limit",
            "10MB",
        ],
    );
    assert!(
        t.contains("one tile") && t.contains("needs up to 64.9 MiB"),
        "{t}"
    );
    assert!(!d.join("store").exists() || walk(&d.join("store")).is_empty());
    let t = failing(
        &d,
        &["map", &street, "--tiles", "s2", "--memory-limit", "lots"],
    );
    assert!(t.contains("not a size"), "{t}");
}

#[test]
fn memory_limit_sizes_groups_and_holds() {
    // Groups sized to the limit; the run adds no more than the limit to
    // the process's resident memory.
    let d = tmp("tiles", "groups");
    let street = street();
    let out = ok(
        &d,
        &[
            "map",
            &street,
            "--tiles",
            "store",
            "--tile-size",
            "1.6",
            "--resolution",
            "0.1",
            "--max-range",
            "10",
            "--memory-limit",
            "64MiB",
            "--json",
            "--backend",
            "cpu",
        ],
    );
    let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(j["groups"].as_u64().unwrap() >= 4, "{j}");
    let peak = j["peak_rss_bytes"].as_u64().unwrap();
    let base = j["baseline_rss_bytes"].as_u64().unwrap();
    assert!(peak <= base + (64 << 20), "{j}");
    assert!(
        j["untiled_memory_bytes"].as_u64().unwrap() > 16 << 20,
        "{j}"
    );
    ok(&d, &["merge", "store", "-o", "m.occ"]);
    assert_eq!(
        std::fs::read(untiled(&street, STREET)).unwrap(),
        std::fs::read(d.join("m.occ")).unwrap()
    );
}

#[test]
fn a_store_is_one_map_to_every_command() {
    let d = store("commands");
    let j: serde_json::Value = serde_json::from_str(&ok(&d, &["info", "store", "--json"])).unwrap();
    let f: serde_json::Value =
        serde_json::from_str(&ok(&d, &["info", "full.occ", "--json"])).unwrap();
    assert!(j["tiles"].as_u64().unwrap() > 4, "{j}");
    assert_eq!(j["tile_size"], 3.2);
    for k in [
        "known_cells",
        "occupied_cells",
        "bounds_min",
        "bounds_max",
        "memory_bytes",
    ] {
        assert_eq!(j[k], f[k], "{k}: {j} vs {f}");
    }
    ok(&d, &["compare", "--exact", "store", "full.occ"]);
    for (a, b) in [("store", "s.png"), ("full.occ", "f.png")] {
        ok(&d, &["render", a, "--slice", "z=1.0", "-o", b]);
    }
    assert_eq!(
        std::fs::read(d.join("s.png")).unwrap(),
        std::fs::read(d.join("f.png")).unwrap()
    );
    for (a, b) in [("store", "s.ply"), ("full.occ", "f.ply")] {
        ok(&d, &["export", a, b]);
    }
    assert_eq!(
        std::fs::read(d.join("s.ply")).unwrap(),
        std::fs::read(d.join("f.ply")).unwrap()
    );
    let q = |m: &str| ok(&d, &["query", m, "--point", "20.0,3.0,1.0", "--json"]);
    assert_eq!(q("store"), q("full.occ"));
    // A region: of a store only the tiles it overlaps are read, and of
    // either only its cells drawn: 10 m x 10 m at 0.2 m.
    for (m, png) in [("store", "rs.png"), ("full.occ", "rf.png")] {
        let args = ["render", m, "--slice", "z=1.0", "--region", "10,0:20,10"];
        let mut args = args.to_vec();
        args.extend(["--no-annotations", "-o", png]);
        ok(&d, &args);
    }
    // 50 cells a side, and the frame's margin.
    let (w, h) = image_size(&d.join("rs.png"));
    assert!(
        (50..=56).contains(&w) && (50..=56).contains(&h),
        "{w} x {h}"
    );
    assert_eq!(
        std::fs::read(d.join("rs.png")).unwrap(),
        std::fs::read(d.join("rf.png")).unwrap()
    );
    ok(&d, &["merge", "store", "--bt", "m.bt", "--ot", "m.ot"]);
    ok(&d, &["export", "full.occ", "f.bt"]);
    assert_eq!(
        std::fs::read(d.join("m.bt")).unwrap(),
        std::fs::read(d.join("f.bt")).unwrap()
    );
}

fn image_size(p: &Path) -> (u32, u32) {
    let b = std::fs::read(p).unwrap();
    (
        u32::from_be_bytes(b[16..20].try_into().unwrap()),
        u32::from_be_bytes(b[20..24].try_into().unwrap()),
    )
}

#[test]
fn a_ray_on_a_store_reads_only_the_tiles_it_crosses() {
    // Rays from inside and outside the map, in every direction, with and
    // without a range: the store's answer is the merged map's, exactly,
    // from fewer tiles than the store has; and with every tile it did not
    // read deleted, the answer is the same (it reads nothing else).
    let d = store("rays");
    let merged = occmap::io::read_map(&d.join("full.occ")).unwrap();
    let s = d.join("store");
    let all = tile_files(&d).len();
    let b = merged.bounds().unwrap();
    let mid = [0, 1, 2].map(|a| (b.min[a] + b.max[a]) / 2.0);
    let mut fewer = 0;
    let mut hits = 0;
    let mut probe = None;
    for k in 0..40 {
        let t = k as f64 * 0.61;
        let origin = match k % 3 {
            0 => mid,
            1 => [
                b.min[0] + 0.37 * k as f64 % (b.max[0] - b.min[0]),
                mid[1],
                mid[2] - 0.3,
            ],
            _ => [b.min[0] - 2.0, b.min[1] + 1.3, mid[2]],
        };
        let dir = [t.cos(), t.sin(), 0.2 * (1.7 * t).sin()];
        let range = if k % 4 == 3 { Some(3.5) } else { None };
        let want = merged.cast_ray(origin, dir, range).unwrap();
        let got = occmap::tiles::cast_ray_in_store(&s, origin, dir, range).unwrap();
        assert_eq!(got.hit, want, "ray {k} from {origin:?} along {dir:?}");
        hits += want.is_some() as usize;
        fewer += (got.tiles_read < all) as usize;
        if want.is_some() && range.is_none() && got.tiles_read < all {
            probe = Some((origin, dir));
        }
    }
    assert!(hits >= 10, "{hits} of 40 rays hit: the rays prove little");
    assert!(
        fewer > 30,
        "{fewer} of 40 rays read fewer than all {all} tiles"
    );

    let (origin, dir) = probe.expect("a ray that hits and reads fewer tiles");
    let want = merged.cast_ray(origin, dir, None).unwrap();
    let got = occmap::tiles::cast_ray_in_store(&s, origin, dir, None).unwrap();
    assert!(got.tiles_read < all);
    // Which tiles it read: those that, removed, change its answer or fail.
    let kept: Vec<PathBuf> = tile_files(&d)
        .into_iter()
        .filter(|f| {
            let moved = f.with_extension("moved");
            std::fs::rename(f, &moved).unwrap();
            let r = occmap::tiles::cast_ray_in_store(&s, origin, dir, None);
            std::fs::rename(&moved, f).unwrap();
            r.is_err()
        })
        .collect();
    assert_eq!(kept.len(), got.tiles_read, "the tiles it needs: {kept:?}");
    for f in tile_files(&d) {
        if !kept.contains(&f) {
            std::fs::remove_file(f).unwrap();
        }
    }
    let again = occmap::tiles::cast_ray_in_store(&s, origin, dir, None).unwrap();
    assert_eq!(again.hit, want);
    assert!(want.is_some());
}

/// Rewrites the store in `d` as a version-1 store: plain `.occ` tiles,
/// entries without `occ_bytes`, plan and manifest at version 1.
fn as_version_1(d: &Path) {
    let dir = d.join("store");
    let (manifest, config) = occmap::tiles::read_manifest(&dir).unwrap();
    let grid = occmap::tiles::grid_of(&manifest, &config);
    let path = dir.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    for (e, j) in manifest
        .tiles
        .iter()
        .zip(m["tiles"].as_array_mut().unwrap())
    {
        if e.file.is_empty() {
            continue;
        }
        let tile = occmap::tiles::read_tile(&dir, e, &config, &grid).unwrap();
        let plain = occmap::io::occ::encode_occ(&tile);
        let file = e.file.strip_suffix(".zst").unwrap().to_string();
        std::fs::write(dir.join(&file), &plain).unwrap();
        std::fs::remove_file(dir.join(&e.file)).unwrap();
        j["file"] = file.into();
        j["bytes"] = plain.len().into();
        j["crc32"] = format!("{:08x}", crc32fast::hash(&plain)).into();
        j.as_object_mut().unwrap().remove("occ_bytes").unwrap();
    }
    m["format_version"] = 1.into();
    std::fs::write(&path, serde_json::to_vec(&m).unwrap()).unwrap();
    let plan = dir.join("plan.json");
    let mut p: serde_json::Value = serde_json::from_slice(&std::fs::read(&plan).unwrap()).unwrap();
    p["format_version"] = 1.into();
    std::fs::write(&plan, serde_json::to_vec(&p).unwrap()).unwrap();
}

#[test]
fn tiles_are_compressed_and_a_version_1_store_is_read_not_resumed() {
    let d = store("version1");
    let zst = tile_files(&d);
    assert!(!zst.is_empty());
    for p in &zst {
        let plain = zstd::decode_all(std::fs::File::open(p).unwrap()).unwrap();
        assert!(occmap::io::occ::is_occ(&plain), "{}", p.display());
        let stored = std::fs::metadata(p).unwrap().len() as usize;
        assert!(
            stored * 2 < plain.len(),
            "{}: {stored} of {}",
            p.display(),
            plain.len()
        );
    }
    as_version_1(&d);
    assert!(tile_files(&d).is_empty());
    ok(&d, &["info", "store"]);
    ok(&d, &["merge", "store", "-o", "v1.occ"]);
    assert_eq!(
        std::fs::read(d.join("full.occ")).unwrap(),
        std::fs::read(d.join("v1.occ")).unwrap()
    );
    let before = listing(&d.join("store"));
    let street = street();
    let mut args = vec!["map", &street, "--tiles", "store", "--tile-size", "3.2"];
    args.extend(["--group-tiles", "10"]);
    args.extend(COARSE);
    let t = failing(&d, &args);
    assert!(
        t.contains("plan.json") && t.contains("version 1") && t.contains("new directory"),
        "{t}"
    );
    assert_eq!(before, listing(&d.join("store")));
    let path = d.join("store/manifest.json");
    let m = std::fs::read_to_string(&path).unwrap();
    std::fs::write(
        &path,
        m.replace("\"format_version\":1", "\"format_version\":3"),
    )
    .unwrap();
    let t = failing(&d, &["merge", "store", "-o", "v3.occ"]);
    assert!(
        t.contains("version 3") && t.contains("versions 1 to 2"),
        "{t}"
    );
    assert!(!d.join("v3.occ").exists());
}

#[test]
fn a_tile_holding_other_than_its_entry_says_is_damaged() {
    let d = store("occ-bytes");
    let path = d.join("store/manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let tiles = m["tiles"].as_array().unwrap();
    let i = tiles.iter().position(|e| e["occ_bytes"].is_u64()).unwrap();
    let name = tiles[i]["file"]
        .as_str()
        .unwrap()
        .rsplit('/')
        .next()
        .unwrap()
        .to_string();
    let n = tiles[i]["occ_bytes"].as_u64().unwrap();
    // One byte short, one byte over, and a claim of a terabyte (nothing of
    // that size is allocated).
    for n in [n - 1, n + 1, 1 << 40] {
        m["tiles"][i]["occ_bytes"] = n.into();
        std::fs::write(&path, serde_json::to_vec(&m).unwrap()).unwrap();
        let t = failing(&d, &["merge", "store", "-o", "out.occ"]);
        assert!(t.contains(&name) && t.contains("damaged"), "{t}");
        assert!(!d.join("out.occ").exists());
    }
}
