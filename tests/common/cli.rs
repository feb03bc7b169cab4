//! Running the `occmap` binary from a test.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `occmap ARGS`, run in `dir`.
pub fn occmap(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run occmap")
}

/// A fresh scratch folder, `occmap-KIND-NAME-PID` in the temp dir.
pub fn tmp(kind: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-{kind}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What the run printed: stdout, then stderr.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
