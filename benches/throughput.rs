//! `cargo bench`: 2D mapping throughput of the embedded floor scene on each
//! backend (one CPU thread, all CPU threads, the GPU) and OctoMap on the same
//! rays, at both update policies. The same code runs as `occmap bench`.

use occmap::job::Measurement;
use occmap::{MapConfig, Policy};
use std::path::Path;

fn main() {
    let scene = occmap::sim::default_scene();
    let scans: Vec<Measurement> = occmap::sim::simulate(&scene)
        .expect("the embedded scene simulates")
        .into_iter()
        .map(Measurement::Laser)
        .collect();
    let backends: Vec<String> = ["cpu1", "cpu", "gpu"].map(String::from).to_vec();
    for policy in [Policy::PerScan, Policy::PerRay] {
        let config = MapConfig {
            policy,
            ..MapConfig::default()
        };
        match occmap::bench::run(
            &format!("embedded scene `{}`", scene.name),
            &config,
            &scans,
            &backends,
            3,
            policy == Policy::PerScan,
            Path::new("target/occmap-bench"),
        ) {
            Ok(report) => println!("{}", report.table()),
            Err(e) => {
                eprintln!("bench failed: {e}");
                std::process::exit(1);
            }
        }
    }
}
