//! Issue 19's Low list and the far pose, as a user meets them through the
//! `occmap` binary: each test here failed before its fix.

mod common;

use common::cli::{occmap, text};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    common::cli::tmp("low", name)
}

/// A FLASER log of `scans` turns of 181 beams, each `range` m, at `x` m.
fn far_log(x: f64, range: f64, scans: usize) -> String {
    let mut s = String::new();
    for i in 0..scans {
        let ranges = vec![format!("{range}"); 181].join(" ");
        let y = i as f64 * 0.1;
        s += &format!("FLASER 181 {ranges} {x} {y} 0 {x} {y} 0 {i}.0 host {i}.0\n");
    }
    s
}

#[test]
fn far_pose_with_short_rays_maps() {
    let d = tmp("far-pose");
    // 2^22 cells at 5 cm reach ±209,715.2 m: a sensor at -209,699 m with
    // 2 m rays fits, though one with 30 m (max range) rays would not.
    std::fs::write(d.join("far.log"), far_log(-209_699.0, 2.0, 3)).unwrap();
    let o = occmap(&d, &["map", "far.log", "--backend", "cpu", "-o", "far.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    let info = occmap(&d, &["info", "far.occ"]);
    assert!(info.status.success(), "{}", text(&info));
    let out = text(&o);
    assert!(out.contains("3 scans"), "{out}");
    assert!(!out.contains(" 0 occupied"), "{out}");

    // Rays that do not fit are still refused, naming the line and field.
    std::fs::write(d.join("over.log"), far_log(-209_714.0, 2.0, 1)).unwrap();
    let o = occmap(
        &d,
        &["map", "over.log", "--backend", "cpu", "-o", "over.occ"],
    );
    let e = text(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("over.log:1:") && e.contains("`x`"), "{e}");
    assert!(e.contains("2 m"), "the message says the rays' length: {e}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// A small 2D map (and its log) in `d`: `s.log`, `s.occ`.
fn small_map(d: &std::path::Path) {
    let scene = format!("{}/scenes/small.toml", env!("CARGO_MANIFEST_DIR"));
    let o = occmap(d, &["simulate", &scene, "-o", "s.log"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(d, &["map", "s.log", "--backend", "cpu", "-o", "s.occ"]);
    assert!(o.status.success(), "{}", text(&o));
}

/// `args` fails with exit 2, its message holding each of `want` and no
/// run of more than 12 digits.
fn refused(d: &std::path::Path, args: &[&str], want: &[&str]) {
    let o = occmap(d, args);
    let e = text(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    for w in want {
        assert!(e.contains(w), "{args:?}: wants {w:?}: {e}");
    }
    let mut run = 0;
    for c in e.chars() {
        run = if c.is_ascii_digit() { run + 1 } else { 0 };
        assert!(run <= 12, "{args:?}: a long number: {e}");
    }
}

#[test]
fn config_messages_name_the_flag_and_print_numbers_short() {
    let d = tmp("config-messages");
    small_map(&d);
    let map = |extra: &[&'static str]| {
        let mut a = vec!["map", "s.log", "-o", "x.occ"];
        a.extend_from_slice(extra);
        a
    };
    refused(
        &d,
        &map(&["--resolution", "1e300"]),
        &["--resolution", "1e300"],
    );
    refused(
        &d,
        &map(&["--max-range", "1e300"]),
        &["--max-range", "1e300"],
    );
    refused(
        &d,
        &map(&["--min-range", "-1e300"]),
        &["--min-range", "-1e300"],
    );
    refused(&d, &map(&["--p-hit", "1e300"]), &["--p-hit", "1e300"]);
    refused(&d, &map(&["--batch-scans", "0"]), &["--batch-scans"]);
    refused(
        &d,
        &map(&[
            "--model", "gaussian", "--policy", "per-ray", "--sigma", "1e300",
        ]),
        &["--sigma", "1e300"],
    );
    for args in [
        map(&["--resolution", "1e300"]),
        map(&["--max-range", "1e300"]),
        map(&["--p-hit", "2"]),
    ] {
        let e = text(&occmap(&d, &args));
        for field in ["max_range", "min_range", "p_hit", "batch_scans"] {
            assert!(!e.contains(field), "{args:?} names a Rust field: {e}");
        }
    }
    // The documented minimum resolution maps with the constant model and
    // the default sigma (which only the gaussian model reads).
    let o = occmap(&d, &map(&["--resolution", "0.0001", "--max-range", "0.05"]));
    assert!(o.status.success(), "{}", text(&o));
    // The query's and the slice's numbers, and the flags.
    refused(
        &d,
        &[
            "query",
            "s.occ",
            "--ray",
            "1,1,0",
            "1,0,0",
            "--max-range",
            "-1e300",
        ],
        &["--max-range", "-1e300"],
    );
    refused(
        &d,
        &["export", "s.occ", "a.pgm", "--slice", "z=1e300"],
        &["--slice", "1e300"],
    );
    // A layer is told in metres, not as its index.
    refused(
        &d,
        &["export", "s.occ", "a.pgm", "--slice", "z=10"],
        &["z 10 to 10.05 m"],
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn query_directions_are_normalised_safely() {
    let d = tmp("query-direction");
    small_map(&d);
    let hit = |dir: &str| {
        let o = occmap(&d, &["query", "s.occ", "--ray", "1,1,0", dir, "--json"]);
        assert!(o.status.success(), "{dir}: {}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (v["cell"].clone(), v["centre"].clone(), v["center"].clone())
    };
    let want = hit("1,1,0");
    assert!(want.0.is_array() && want.1.is_array(), "{want:?}");
    // `centre`, as compare spells it; `center` is kept as the older key.
    assert_eq!(want.1, want.2);
    assert_eq!(hit("1e200,1e200,0"), want);
    assert_eq!(hit("1e-200,1e-200,0"), want);
    refused(
        &d,
        &["query", "s.occ", "--ray", "1,1,0", "0,0,0"],
        &["ray direction", "(0, 0, 0)"],
    );
    let o = occmap(&d, &["query", "s.occ", "--point", "1,1", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["centre"].is_array() && v["centre"] == v["center"], "{v}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bench_flags_are_taken_or_refused() {
    let d = tmp("bench");
    small_map(&d);
    refused(&d, &["bench", "s.log", "--repeats", "0"], &["--repeats"]);
    refused(
        &d,
        &["bench", "s.log", "--backend", "cpu", "--backends", "gpu"],
        &["--backend", "--backends"],
    );
    let o = occmap(
        &d,
        &[
            "bench",
            "s.log",
            "--backend",
            "cpu",
            "--repeats",
            "1",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows: Vec<&str> = v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["backend"].as_str().unwrap())
        .collect();
    assert_eq!(rows, ["cpu"], "{v}");
    // OctoMap's baseline (built or not) leaves nothing where bench runs.
    let o = occmap(
        &d,
        &[
            "bench",
            "s.log",
            "--backends",
            "cpu",
            "--repeats",
            "1",
            "--octomap",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(!d.join("target").exists(), "bench left ./target behind");
    std::fs::remove_dir_all(&d).unwrap();
}

fn graph() -> String {
    format!(
        "{}/tests/data/octomap/spherical_scan.graph",
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn planar_and_3d_inputs_are_not_mixed() {
    let d = tmp("mixed");
    small_map(&d);
    let g = graph();
    refused(
        &d,
        &["map", "s.log", &g, "-o", "x.occ"],
        &["s.log", "2D", "3D"],
    );
    assert!(!d.join("x.occ").exists());
    let o = occmap(&d, &["map", &g, "--backend", "cpu", "-o", "g.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    // A 2D map against a 3D one with other layers: refused.
    refused(
        &d,
        &["compare", "s.occ", "g.occ"],
        &["s.occ", "g.occ", "2D", "3D"],
    );
    // A 2D map read back from .bt is 3D with one layer: it compares with
    // the 2D map and exports to PGM without --slice.
    let o = occmap(&d, &["export", "s.occ", "s.bt"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(&d, &["compare", "s.occ", "s.bt"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(&d, &["export", "s.bt", "back.pgm"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(d.join("back.pgm").exists() && d.join("back.yaml").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn map_png_and_render_draw_the_same_layer() {
    let d = tmp("png-rule");
    // The camera stands at 0.3 m; the known heights' middle is lower.
    let g = format!(
        "{}/tests/data/3d/rgbd_studyroom",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = occmap(
        &d,
        &[
            "map",
            &g,
            "--backend",
            "cpu",
            "-o",
            "g.occ",
            "--png",
            "map.png",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(&d, &["render", "g.occ", "-o", "render.png"]);
    assert!(o.status.success(), "{}", text(&o));
    let a = image::open(d.join("map.png")).unwrap().to_rgb8();
    let b = image::open(d.join("render.png")).unwrap().to_rgb8();
    assert!(a == b, "map --png and render draw different pictures");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn slices_share_one_width_and_stay_inside_the_map() {
    let d = tmp("slices");
    let o = occmap(&d, &["map", &graph(), "--backend", "cpu", "-o", "g.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    // Known layers: z from -2.2 to 1.25 m.
    let o = occmap(
        &d,
        &[
            "render",
            "g.occ",
            "-o",
            "r.png",
            "--slices",
            "z=-1.0:1.0:0.5",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let mut widths = std::collections::BTreeSet::new();
    for z in ["-1.00", "-0.50", "0.00", "0.50", "1.00"] {
        let p = d.join(format!("r-z{z}.png"));
        widths.insert(image::open(&p).unwrap().width());
    }
    assert_eq!(widths.len(), 1, "slice widths {widths:?}");
    // Outside the known layers, as --slice z=100: refused, nothing written.
    refused(
        &d,
        &[
            "render",
            "g.occ",
            "-o",
            "far.png",
            "--slices",
            "z=2.0:50:10",
        ],
        &["no known cells", "layers -44 to 24"],
    );
    assert!(!d.join("far-z2.00.png").exists() && !d.join("far-z12.00.png").exists());
    // A series that runs past the map says which slices are outside it.
    let o = occmap(
        &d,
        &["render", "g.occ", "-o", "p.png", "--slices", "z=1.0:11:10"],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("outside the map's known layers") && text(&o).contains("z=11"),
        "{}",
        text(&o)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// `occmap ARGS` in `d` with `OCCMAP_GPU_FAULT=oom`: a GPU whose buffers
/// hold 256 bytes, forced for real (see `occmap::engine::FAULT_VAR`).
fn with_gpu_oom(d: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_occmap"))
        .current_dir(d)
        .args(args)
        .env("OCCMAP_GPU_FAULT", "oom")
        .output()
        .expect("run occmap")
}

#[test]
fn gpu_oom_under_auto_falls_back_to_the_same_cpu_map() {
    let d = tmp("gpu-oom");
    small_map(&d);
    let o = with_gpu_oom(&d, &["map", "s.log", "--backend", "auto", "-o", "a.occ"]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("GPU limit"), "says why: {out}");
    assert!(out.contains("falls back to the CPU"), "{out}");
    assert!(out.contains("backend cpu"), "{out}");
    let o = occmap(&d, &["compare", "--exact", "a.occ", "s.occ"]);
    assert!(o.status.success(), "the CPU's map: {}", text(&o));
    assert!(text(&o).contains("0 differ"), "{}", text(&o));

    // Asked for the GPU by name, the limit stays an error.
    let o = with_gpu_oom(&d, &["map", "s.log", "--backend", "gpu", "-o", "g.occ"]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(
        out.contains("GPU limit") && out.contains("--backend cpu"),
        "{out}"
    );
    assert!(!out.contains("falls back"), "{out}");
    assert!(!d.join("g.occ").exists(), "{out}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn simulate_on_a_sonar_scene_names_no_format_field() {
    let d = tmp("sonar-sim");
    let scene = format!("{}/scenes/sonar-ring.toml", env!("CARGO_MANIFEST_DIR"));
    let o = occmap(&d, &["simulate", &scene, "-o", "s.log"]);
    let e = text(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("sonar-ring.toml") && e.contains("sonar scene"),
        "{e}"
    );
    assert!(e.contains("occmap map"), "says what to do: {e}");
    assert!(!e.contains("format"), "simulate has no --format: {e}");
    assert!(!d.join("s.log").exists(), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// A binary PCD header of `n` points of x y z floats.
fn pcd_head(n: usize) -> Vec<u8> {
    format!(
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\n\
         HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )
    .into_bytes()
}

fn pcd_points(pts: &[[f32; 3]]) -> Vec<u8> {
    pts.iter()
        .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
        .collect()
}

#[test]
fn a_binary_pcd_with_more_records_than_points_is_refused() {
    let d = tmp("pcd-extra");
    let mut b = pcd_head(2);
    b.extend(pcd_points(&[
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ]));
    std::fs::write(d.join("extra.pcd"), &b).unwrap();
    let o = occmap(&d, &["map", "extra.pcd", "--backend", "cpu", "-o", "x.occ"]);
    let e = text(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("extra.pcd:9") && e.contains("`POINTS`"), "{e}");
    assert!(
        e.contains("declares 2 points") && e.contains("12 bytes more"),
        "{e}"
    );
    assert!(!d.join("x.occ").exists(), "{e}");

    // PCL's zero padding to a page is still read (and the cloud mapped).
    let mut b = pcd_head(2);
    b.extend(pcd_points(&[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]));
    b.resize(4096, 0);
    std::fs::write(d.join("padded.pcd"), &b).unwrap();
    let o = occmap(&d, &["map", "padded.pcd", "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["map"]["occupied_cells"], 2, "{v}");

    // More than a page of zeros is not padding either.
    b.resize(3 * 4096, 0);
    std::fs::write(d.join("zeros.pcd"), &b).unwrap();
    let o = occmap(&d, &["map", "zeros.pcd", "-o", "z.occ"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("`POINTS`"), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_huge_sparse_pcd_is_refused_by_its_size_before_it_is_read() {
    let d = tmp("pcd-sparse");
    let mut b = pcd_head(1);
    b.extend(pcd_points(&[[1.0, 0.0, 0.0]]));
    let path = d.join("big.pcd");
    std::fs::write(&path, &b).unwrap();
    // 6 GB that take no room on disk.
    let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    f.set_len(6_000_000_000).unwrap();
    drop(f);
    let o = occmap(&d, &["map", "big.pcd", "-o", "b.occ"]);
    let e = text(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(!e.contains("bz2"), "{e}");
    assert!(
        e.contains("big.pcd") && e.contains("6000000000 bytes") && e.contains("--max-cloud-bytes"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_ray_on_a_tile_store_reads_only_the_tiles_it_crosses() {
    let d = tmp("store-ray");
    small_map(&d);
    let o = occmap(
        &d,
        &[
            "map",
            "s.log",
            "--backend",
            "cpu",
            "--tiles",
            "store",
            "--tile-size",
            "1.6",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(&d, &["merge", "store", "-o", "merged.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    // Rays up the first column of tiles (x < 1.6 m) never come near the
    // tiles from x = 4.8 m on: spoil those, and the store still answers.
    let mut spoilt = 0;
    for e in std::fs::read_dir(d.join("store/tiles")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_str().unwrap().to_string();
        if name.starts_with("t_3_") || name.starts_with("t_4_") || name.starts_with("t_5_") {
            std::fs::write(&p, b"not a tile").unwrap();
            spoilt += 1;
        }
    }
    assert!(spoilt > 0, "the store has tiles from x = 4.8 m on");
    let rays: [&[&str]; 4] = [
        &["--ray", "0.5,0.5", "0,1"],
        &["--ray", "0.5,0.5", "0,1", "--json"],
        &["--ray", "0.8,7.5", "0,-1", "--max-range", "3", "--json"],
        &["--ray", "0.5,0.5,0", "0.1,1,0", "--json"],
    ];
    for ray in rays {
        let run = |map: &str| {
            let o = occmap(&d, &[&["query", map][..], ray].concat());
            assert!(o.status.success(), "{map} {ray:?}: {}", text(&o));
            String::from_utf8(o.stdout).unwrap()
        };
        let (store, merged) = (run("store"), run("merged.occ"));
        assert_eq!(store, merged, "{ray:?}");
        assert!(store.contains("hit"), "{ray:?}: {store}");
    }
    // A ray into the spoilt tiles reads them (and says so).
    let o = occmap(&d, &["query", "store", "--ray", "4.0,4.0", "1,0"]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("t_"), "names the tile: {}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}
