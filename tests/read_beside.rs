//! `map_inputs` reads (or simulates) its inputs on a thread of its own,
//! beside the mapping: the map, the stats and the errors are those of
//! reading every input first and mapping it in order.

use occmap::input::{self, InputOptions};
use occmap::io::graph;
use occmap::job;
use occmap::sensor::PointCloud;
use occmap::{compare, Backend, Dims, MapConfig, Mapper};
use std::path::{Path, PathBuf};

fn data(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn config() -> MapConfig {
    MapConfig {
        dims: Dims::Three,
        max_range: 8.0,
        ..MapConfig::default()
    }
}

fn opts() -> InputOptions {
    let mut o = InputOptions::default();
    o.depth.stride = 4;
    o
}

/// A scan graph of `n` clouds of a wall, the sensor at x = `at(i)`.
fn wall_graph(name: &str, n: usize, at: impl Fn(usize) -> f64) -> PathBuf {
    let clouds: Vec<PointCloud> = (0..n)
        .map(|i| PointCloud {
            points: (0..400)
                .map(|k| glam::DVec3::new(3.0, (k % 20) as f64 * 0.1 - 1.0, (k / 20) as f64 * 0.1))
                .collect(),
            sensor_origin: glam::DVec3::ZERO,
            translation: glam::DVec3::new(at(i), 0.1 * i as f64, 0.0),
            rotation: glam::DQuat::IDENTITY,
        })
        .collect();
    let path =
        std::env::temp_dir().join(format!("occmap-beside-{name}-{}.graph", std::process::id()));
    std::fs::write(&path, graph::encode_graph(&clouds).unwrap()).unwrap();
    path
}

#[test]
fn several_inputs_read_beside_the_mapping_give_the_map_of_reading_them_first() {
    let g = wall_graph("same", 40, |_| 0.0);
    let paths = vec![
        data("tests/data/3d/rgbd_studyroom"),
        g.clone(),
        data("scenes/room-lidar.toml"),
    ];
    let mut whole = Vec::new();
    for p in &paths {
        whole.extend(input::load_input(p, &opts()).unwrap().measurements);
    }
    let a = job::run_mapper(Mapper::new(config(), Backend::Cpu).unwrap(), &whole).unwrap();
    let mut reports = 0;
    let b = job::map_inputs(
        Mapper::new(config(), Backend::Cpu).unwrap(),
        &paths,
        &opts(),
        &mut |_, _| reports += 1,
    )
    .unwrap();
    std::fs::remove_file(&g).ok();
    assert_eq!(reports, paths.len());
    assert_eq!(a.stats, b.run.stats);
    assert!(b.run.stats.scans > 40 + 5, "{:?}", b.run.stats);
    let d = compare(&a.map, &b.run.map);
    assert!(d.is_exact() && d.agree > 100_000, "{d:?}");
    assert_eq!(
        occmap::io::occ::encode_occ(&a.map),
        occmap::io::occ::encode_occ(&b.run.map)
    );
}

/// The error a CPU run of `paths` ends with.
fn run_error(paths: &[PathBuf]) -> String {
    let mapper = Mapper::new(config(), Backend::Cpu).unwrap();
    job::map_inputs(mapper, paths, &opts(), &mut |_, _| {})
        .unwrap_err()
        .to_string()
}

/// A scan the map cannot take ends the run with its error, even when the
/// reader has gone on to an input that fails to read.
#[test]
fn the_mappings_error_wins_over_a_later_read_error() {
    let far = wall_graph("far", 30, |i| if i == 20 { 1e9 } else { 0.0 });
    let paths = vec![far.clone(), data("tests/data/no-such-input.graph")];
    let e = run_error(&paths);
    std::fs::remove_file(&far).ok();
    assert!(e.contains("scan 20") && e.contains("pose"), "{e}");
    assert!(!e.contains("no-such-input"), "{e}");
}

/// A read error reaches the run after every measurement read before it
/// (with skip_bad, those are mapped and the run still fails on the file).
#[test]
fn a_read_error_after_good_scans_is_the_runs_error() {
    let g = wall_graph("cut", 30, |_| 0.0);
    let bytes = std::fs::read(&g).unwrap();
    std::fs::write(&g, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let paths = vec![data("tests/data/3d/rgbd_studyroom"), g.clone()];
    let e = run_error(&paths);
    let mut direct = None;
    let _ =
        input::stream_input(&g, &opts(), &mut |_| Ok(())).map_err(|e| direct = Some(e.to_string()));
    std::fs::remove_file(&g).ok();
    assert_eq!(Some(e.clone()), direct, "{e}");
    assert!(
        e.contains("occmap-beside-cut") && e.contains("truncated"),
        "{e}"
    );
}
