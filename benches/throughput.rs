//! `cargo bench`: 2D mapping throughput of the embedded floor scene on each
//! backend (one CPU thread, all CPU threads, the GPU) and OctoMap on the same
//! rays, at both update policies: `occmap bench`, the tool that measures it,
//! run as built for this bench.

use std::process::Command;

fn main() {
    for (policy, octomap) in [("per-scan", true), ("per-ray", false)] {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_occmap"));
        cmd.args(["bench", "--backends", "cpu1,cpu,gpu", "--repeats", "3"])
            .args(["--policy", policy]);
        if octomap {
            cmd.arg("--octomap");
        }
        match cmd.status() {
            Ok(s) if s.success() => {}
            Ok(s) => {
                eprintln!("occmap bench --policy {policy} failed: {s}");
                std::process::exit(1);
            }
            Err(e) => {
                eprintln!("could not run occmap bench: {e}");
                std::process::exit(1);
            }
        }
    }
}
