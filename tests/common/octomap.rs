//! OctoMap's side of the tests: `tests/octomap/bt_check.cpp` built once per
//! test binary against the system's liboctomap, and `graph2tree`. Missing
//! tools fail the test (never skip) with the install line.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

pub const INSTALL: &str =
    "this test needs OctoMap: apt-get install -y liboctomap-dev octomap-tools g++";

/// A fresh temporary folder for this test binary.
pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("occmap-octomap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The checker, built on first use.
pub fn checker() -> &'static Path {
    static EXE: OnceLock<PathBuf> = OnceLock::new();
    EXE.get_or_init(|| {
        let exe = tmp("bt_check");
        let src = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/octomap/bt_check.cpp");
        let out = Command::new("g++")
            .args(["-O2", "-std=c++17", "-o"])
            .arg(&exe)
            .arg(src)
            .args(["-loctomap", "-loctomath"])
            .output()
            .unwrap_or_else(|e| panic!("g++ not found ({e}); {INSTALL}"));
        assert!(
            out.status.success(),
            "could not build the OctoMap checker; {INSTALL}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        exe
    })
}

/// `bt_check MODE ARGS…`'s standard output; fails the test if OctoMap refuses.
pub fn run(mode: &str, args: &[&Path]) -> String {
    let out = Command::new(checker())
        .arg(mode)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "OctoMap refused {mode} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// `bt_check MODE ARGS…`'s JSON answer.
pub fn json(mode: &str, args: &[&Path]) -> serde_json::Value {
    serde_json::from_str(&run(mode, args)).unwrap()
}

/// OctoMap's own map of a scan graph: `graph2tree ARGS -o out` (a `.bt`).
pub fn graph2tree(args: &[&str], out: &Path) {
    let g2t = Command::new("graph2tree")
        .args(args)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap_or_else(|e| panic!("graph2tree not found ({e}); {INSTALL}"));
    assert!(
        g2t.status.success(),
        "{}",
        String::from_utf8_lossy(&g2t.stderr)
    );
}

/// OctoMap's full tree (`.ot`, log-odds per node) of a scan graph at `res`,
/// built as graph2tree builds it.
pub fn map_ot(graph: &Path, res: f64, out: &Path) {
    let r = res.to_string();
    run("map-ot", &[graph, Path::new(&r), out]);
}
