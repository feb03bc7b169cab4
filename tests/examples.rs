//! The programs in examples/ build and run from a clean checkout (their
//! data is tests/data), and print what they claim: each example is built
//! with cargo (the same profile as this test) and run in a fresh folder.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// target/<profile>/examples, after building every example once.
fn examples_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // This test runs from target/<profile>/deps.
        let deps = std::env::current_exe()
            .unwrap()
            .parent()
            .unwrap()
            .to_path_buf();
        let profile_dir = deps.parent().unwrap().to_path_buf();
        let release = profile_dir.file_name().is_some_and(|n| n == "release");
        let mut cargo = Command::new(env!("CARGO"));
        cargo
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["build", "--examples", "--quiet"]);
        if release {
            cargo.arg("--release");
        }
        let out = cargo.output().unwrap();
        assert!(
            out.status.success(),
            "building the examples failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        profile_dir.join("examples")
    })
}

/// Runs an example in a fresh folder; returns its stdout and the folder.
fn run(name: &str, args: &[&str]) -> (String, PathBuf) {
    let dir = std::env::temp_dir().join(format!("occmap-example-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = Command::new(examples_dir().join(name))
        .args(args)
        .current_dir(&dir)
        .env("NODEVICE_SELECT", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{name} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (stdout, dir)
}

#[test]
fn carmen_to_png_draws_the_intel_lab() {
    let (out, dir) = run("carmen_to_png", &[]);
    assert!(out.contains("910 scans"), "{out}");
    let png = image::open(dir.join("intel.png")).unwrap().to_rgb8();
    // 5 cm cells over the lab's ~39 x 36 m, and the annotation band below.
    assert!(
        png.width() > 700 && png.height() > png.width(),
        "{:?}",
        png.dimensions()
    );
    let black = png.pixels().filter(|p| p.0 == [0, 0, 0]).count();
    assert!(black > 10_000, "occupied pixels: {black}");
}

#[test]
fn clouds_to_bt_writes_a_tree_occmap_reads_back() {
    let (out, dir) = run("clouds_to_bt", &[]);
    let bt = occmap::io::bt::read_bt(&dir.join("spherical_scan.bt")).unwrap();
    assert!(
        bt.info.occupied_leaves > 0 && bt.info.free_leaves > 0,
        "{:?}",
        bt.info
    );
    // The tree holds the voxels the example counted.
    assert!(
        out.contains(&format!("{} occupied", bt.info.occupied_cells)),
        "{out} vs {:?}",
        bt.info
    );
}

#[test]
fn map_queries_find_the_wall_and_the_corridor() {
    let (out, _) = run("map_queries", &[]);
    assert!(
        out.contains("wall [-7.625, -16.175, 0.0]: occupied"),
        "{out}"
    );
    assert!(
        out.contains("corridor [-7.625, -16.975, 0.0]: free"),
        "{out}"
    );
    assert!(
        out.contains("hits cell [-153, -324, 0] at 0.800 m"),
        "{out}"
    );
    // The snapshot after half the scans knows fewer cells than the end.
    let known: Vec<u64> = out
        .lines()
        .find(|l| l.starts_with("known cells"))
        .unwrap()
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    assert!(known.len() == 2 && known[0] < known[1], "{out}");
}

#[test]
fn parity_check_finds_cpu_and_gpu_equal() {
    let (out, _) = run("parity_check", &[]);
    assert!(out.contains("parity: exact"), "{out}");
    assert!(out.contains("cpu (") && out.contains("gpu ("), "{out}");
}
