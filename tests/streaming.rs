//! Inputs stream into the map one measurement at a time, giving the same map
//! as reading them whole; errors of the map side are never taken for bad files.

use occmap::input::{self, InputOptions};
use occmap::job::{self, Runner};
use occmap::{compare, Backend, Dims, Error, MapConfig, Mapper};
use std::path::Path;

fn rgbd() -> &'static Path {
    Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/3d/rgbd_studyroom"
    ))
}

fn opts() -> InputOptions {
    let mut o = InputOptions::default();
    o.depth.stride = 4;
    o
}

#[test]
fn streamed_depth_frames_give_the_same_map_as_read_whole() {
    let config = MapConfig {
        dims: Dims::Three,
        max_range: 8.0,
        ..MapConfig::default()
    };
    let whole = input::load_input(rgbd(), &opts()).unwrap().measurements;
    assert_eq!(whole.len(), 5);
    let a = job::run_mapper(Mapper::new(config.clone(), Backend::Cpu).unwrap(), &whole).unwrap();

    let mut runner = Runner::new(Mapper::new(config, Backend::Cpu).unwrap(), None);
    let mut seen = 0;
    let report = input::stream_input(rgbd(), &opts(), &mut |m| {
        seen += 1;
        runner.insert(&m)
    })
    .unwrap();
    assert_eq!((seen, report.skipped.len()), (5, 0));
    let b = runner.finish().unwrap();
    let d = compare(&a.map, &b.map);
    assert!(d.is_exact() && d.agree > 100_000, "{d:?}");
    assert_eq!(a.stats, b.stats);
}

#[test]
fn an_error_of_the_sink_ends_the_read_even_with_skip_bad() {
    let mut o = opts();
    o.skip_bad = true;
    let mut calls = 0;
    let err = input::stream_input(rgbd(), &o, &mut |_| {
        calls += 1;
        Err(Error::Invalid {
            what: "test",
            reason: "the map is full".into(),
        })
    })
    .unwrap_err();
    assert_eq!(calls, 1);
    assert!(err.to_string().contains("the map is full"), "{err}");
}

#[test]
fn input_dims_are_told_without_reading_everything() {
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
    let o = InputOptions::default();
    assert_eq!(
        input::input_dims(Path::new(&format!("{data}/2d/intel.gfs.log")), &o),
        Dims::Two
    );
    assert_eq!(
        input::input_dims(Path::new(&format!("{data}/2d/intel.clf.bz2")), &o),
        Dims::Two
    );
    assert_eq!(
        input::input_dims(Path::new(&format!("{data}/3d/rgbd_studyroom")), &o),
        Dims::Three
    );
    assert_eq!(
        input::input_dims(
            Path::new(&format!("{data}/octomap/spherical_scan.graph")),
            &o
        ),
        Dims::Three
    );
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/small.toml");
    assert_eq!(input::input_dims(Path::new(scene), &o), Dims::Two);
}

/// A scan graph is read a node at a time (`io::graph::for_each_node`), its
/// node count known up front, and gives the nodes `read_graph` gives from
/// the whole file, in order; a graph cut short fails after the nodes before
/// the cut were handed over.
#[test]
fn a_scan_graph_streams_node_by_node() {
    use occmap::io::graph;
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/octomap/spherical_scan.graph"
    ));
    let bytes = std::fs::read(path).unwrap();
    let whole = graph::read_graph(path, &bytes).unwrap();
    let mut streamed = Vec::new();
    graph::for_each_node(path, &mut |c| {
        streamed.push(c);
        Ok(())
    })
    .unwrap();
    assert_eq!(streamed.len(), whole.len());
    for (a, b) in streamed.iter().zip(&whole) {
        assert_eq!(a.points, b.points);
        assert_eq!((a.translation, a.rotation), (b.translation, b.rotation));
    }
    assert_eq!(
        input::count_measurements(path, &InputOptions::default()),
        Some(whole.len() as u64)
    );
    let cut = std::env::temp_dir().join(format!("occmap-cut-{}.graph", std::process::id()));
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let mut n = 0;
    let e = graph::for_each_node(&cut, &mut |_| {
        n += 1;
        Ok(())
    })
    .unwrap_err();
    std::fs::remove_file(&cut).ok();
    // The file's own length bounds every count: the cut is found before
    // its node's points are read.
    assert!(e.to_string().contains("bytes are left"), "{e}");
    assert!(n < whole.len(), "{n} nodes before the cut");
}

/// The next node is read beside the sink: an error of the sink at a node
/// ends the read there (the reader is not left waiting), and is the error
/// returned; the nodes come in order.
#[test]
fn a_sink_error_stops_the_graph_reader() {
    use occmap::io::graph;
    use occmap::sensor::PointCloud;
    let clouds: Vec<PointCloud> = (0..20)
        .map(|i| PointCloud {
            points: vec![glam::DVec3::new(1.0 + i as f64, 0.5, 0.25); 1000 + i],
            sensor_origin: glam::DVec3::ZERO,
            translation: glam::DVec3::new(i as f64, 0.0, 0.0),
            rotation: glam::DQuat::IDENTITY,
        })
        .collect();
    let path = std::env::temp_dir().join(format!("occmap-nodes-{}.graph", std::process::id()));
    std::fs::write(&path, graph::encode_graph(&clouds).unwrap()).unwrap();
    let mut seen = Vec::new();
    let e = graph::for_each_node(&path, &mut |c| {
        seen.push(c.points.len());
        if seen.len() == 3 {
            return Err(occmap::Error::Invalid {
                what: "scan",
                reason: "the third one".into(),
            });
        }
        Ok(())
    })
    .unwrap_err();
    std::fs::remove_file(&path).ok();
    assert!(e.to_string().contains("the third one"), "{e}");
    assert_eq!(seen, [1000, 1001, 1002]);
}
