//! `occmap render` of a tile store draws it a tile at a time, never loading
//! it whole, and every picture is the merged map's byte for byte: slices,
//! series, projections, height maps, estimates, regions and 2D stores; a
//! slice or a region reads only the tiles it meets.

mod common;

use common::cli::{occmap, text, tmp};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn data(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(p)
        .display()
        .to_string()
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = occmap(dir, args);
    assert!(o.status.success(), "occmap {args:?} failed:\n{}", text(&o));
    text(&o)
}

/// A folder with `store` (tiles of `tile` metres) and `full.occ`, the
/// untiled map, of `input` mapped with `flags`.
fn store_and_map(name: &str, input: &str, flags: &[&str], tile: &str) -> PathBuf {
    let d = tmp("tile-render", name);
    let mut full = vec!["map", input, "-o", "full.occ"];
    full.extend(flags);
    ok(&d, &full);
    let mut tiled = vec!["map", input, "--tiles", "store", "--tile-size", tile];
    tiled.extend(flags);
    ok(&d, &tiled);
    ok(&d, &["merge", "store", "-o", "merged.occ"]);
    assert_eq!(
        std::fs::read(d.join("full.occ")).unwrap(),
        std::fs::read(d.join("merged.occ")).unwrap(),
        "{name}: the store is not the untiled map"
    );
    d
}

/// The street (3D, with counts) at 0.2 m in tiles of 3.2 m, made once.
fn street() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let flags = [
            "--resolution",
            "0.2",
            "--max-range",
            "10",
            "--backend",
            "cpu",
            "--counts",
        ];
        store_and_map("street", &data("tiles/street.toml"), &flags, "3.2")
    })
}

/// Renders the store and the merged map with `args` (each into its own
/// folder, so the messages name the same files) and checks the two wrote
/// the same files with the same bytes and said the same.
fn same_pictures(d: &Path, case: &str, args: &[&str]) {
    let mut out = Vec::new();
    for (map, sub) in [("store", "s"), ("full.occ", "f")] {
        let dir = d.join(format!("{case}-{sub}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let map = d.join(map).display().to_string();
        let mut all = vec!["render", map.as_str(), "-o", "pic.png"];
        all.extend(args);
        let said = ok(&dir, &all);
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap())
            .map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                (name, std::fs::read(e.path()).unwrap())
            })
            .collect();
        files.sort();
        assert!(!files.is_empty(), "{case}: nothing written");
        out.push((said, files));
        let _ = std::fs::remove_dir_all(&dir);
    }
    let names = |v: &[(String, Vec<u8>)]| v.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&out[0].1), names(&out[1].1), "{case}: files");
    for (a, b) in out[0].1.iter().zip(&out[1].1) {
        assert!(a.1 == b.1, "{case}: {} differs from the merged map's", a.0);
    }
    assert_eq!(out[0].0, out[1].0, "{case}: messages");
}

#[test]
fn every_view_of_a_store_is_the_merged_maps_picture() {
    let d = street();
    let cases: &[(&str, &[&str])] = &[
        ("auto", &[]),
        ("slice-z", &["--slice", "z=1.0"]),
        ("slice-y", &["--slice", "y=5.0", "--world-file", "yaml"]),
        ("slice-x", &["--slice", "x=20.3", "--no-annotations"]),
        ("project-z", &["--project", "z"]),
        ("project-x", &["--project", "x", "--style", "probability"]),
        ("project-y", &["--project", "y", "--world-file", "pgw"]),
        ("heightmap", &["--heightmap"]),
        (
            "mean",
            &[
                "--project",
                "z",
                "--estimate",
                "mean",
                "--style",
                "probability",
            ],
        ),
        ("ml-slice", &["--slice", "z=0.5", "--estimate", "ml"]),
        ("series", &["--slices", "z=-0.4:4.0:0.6"]),
        (
            "series-x",
            &["--slices", "x=4:40:9", "--style", "probability"],
        ),
    ];
    for (case, args) in cases {
        same_pictures(d, case, args);
    }
}

#[test]
fn a_region_of_a_store_is_the_merged_maps_region() {
    let d = street();
    let region = ["--region", "9.9,1.1:21.7,8.3"];
    for (case, view) in [
        ("r-slice", vec!["--slice", "z=1.0"]),
        ("r-auto", vec![]),
        (
            "r-project",
            vec!["--project", "z", "--style", "probability"],
        ),
        ("r-project-y", vec!["--project", "y"]),
        ("r-heightmap", vec!["--heightmap"]),
        ("r-series", vec!["--slices", "z=0.2:2.2:1.0"]),
    ] {
        let mut args = region.to_vec();
        args.extend(view);
        same_pictures(d, case, &args);
    }
}

#[test]
fn a_2d_store_is_the_merged_maps_picture() {
    let flags = [
        "--resolution",
        "0.2",
        "--max-range",
        "15",
        "--backend",
        "cpu",
    ];
    let d = store_and_map("intel", &data("2d/intel.gfs.log"), &flags, "6.4");
    for (case, args) in [
        ("2d-auto", vec![]),
        (
            "2d-prob",
            vec!["--style", "probability", "--world-file", "yaml"],
        ),
        ("2d-project", vec!["--project", "z"]),
        ("2d-heightmap", vec!["--heightmap"]),
        ("2d-region", vec!["--region", "-3,-7:9.5,4"]),
    ] {
        same_pictures(&d, case, &args);
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The store's tile files whose key's `axis` coordinate passes `pick`.
fn tiles_where(store: &Path, pick: impl Fn([i32; 3]) -> bool) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(store.join("tiles")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        // t_X_Y_Z.occ, whatever the extension after it.
        let Some(key) = name.strip_prefix("t_").and_then(|n| n.split('.').next()) else {
            continue;
        };
        let k: Vec<i32> = key.split('_').map(|v| v.parse().unwrap()).collect();
        if pick([k[0], k[1], k[2]]) {
            out.push(p);
        }
    }
    out.sort();
    out
}

fn damage(p: &Path) {
    let mut b = std::fs::read(p).unwrap();
    let at = b.len() / 2;
    b[at] ^= 0x40;
    std::fs::write(p, b).unwrap();
}

#[test]
fn a_slice_or_a_region_reads_only_the_tiles_it_meets() {
    let src = street();
    let d = tmp("tile-render", "reads");
    let copy = |from: &Path, to: &Path| {
        std::fs::create_dir_all(to.join("tiles")).unwrap();
        for name in ["manifest.json", "plan.json"] {
            std::fs::copy(from.join(name), to.join(name)).unwrap();
        }
        for e in std::fs::read_dir(from.join("tiles")).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), to.join("tiles").join(e.file_name())).unwrap();
        }
    };
    copy(&src.join("store"), &d.join("store"));
    std::fs::copy(src.join("full.occ"), d.join("full.occ")).unwrap();
    // Tiles of 3.2 m: the slice at z = 1.0 m crosses the lowest row only,
    // and x in [10, 19) the tiles of x 3 to 5 only.
    let above = tiles_where(&d.join("store"), |k| k[2] != 0);
    let aside = tiles_where(&d.join("store"), |k| k[0] < 3 || k[0] > 5);
    assert!(
        !above.is_empty() && !aside.is_empty(),
        "{above:?} {aside:?}"
    );
    for p in above.iter().chain(&aside) {
        damage(p);
    }
    same_pictures(
        &d,
        "damaged-elsewhere",
        &["--slice", "z=1.0", "--region", "10,0:19,10"],
    );
    // A picture that needs a damaged tile says which, and writes nothing.
    for view in [["--project", "z"], ["--slice", "z=4.0"]] {
        let mut args = vec!["render", "store", "-o", "bad.png"];
        args.extend(view);
        let o = occmap(&d, &args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{t}");
        assert!(t.contains("damaged") && t.contains("tile ("), "{t}");
        assert!(!d.join("bad.png").exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_empty_slice_of_a_store_says_what_the_merged_maps_says() {
    let d = street();
    let mut said = Vec::new();
    for map in ["store", "full.occ"] {
        for view in [
            vec!["--slice", "z=100"],
            vec!["--slices", "z=50:60:1"],
            vec!["--project", "z", "--region", "500,500:501,501"],
        ] {
            let mut args = vec!["render", map, "-o", "none.png"];
            args.extend(view);
            let o = occmap(d, &args);
            assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
            said.push(text(&o).replace(map, "MAP"));
        }
    }
    assert!(!d.join("none.png").exists());
    assert_eq!(said[..3], said[3..]);
    assert!(said[0].contains("known cells are in layers"), "{}", said[0]);
}
