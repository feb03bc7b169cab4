//! The 3D simulator: scene parsing and its errors, exact ray casting against
//! boxes, cylinders and planes, seeded simulation, the shipped scenes, the
//! `simulate` outputs other tools read, and maps checked against the scene
//! file's geometry.

mod common;

use glam::{DQuat, DVec3};
use occmap::input::{self, InputOptions};
use occmap::sensor::optical_to_body;
use occmap::sensor::Measurement;
use occmap::sim::{box_distance, cylinder_distance, ray_box, ray_cylinder, ray_plane};
use occmap::sim::{Cuboid, Cylinder, Plane, Scene3d, Sensor3d, Solids};
use occmap::testing::key::{cell_center, cell_of};
use occmap::{Backend, CellState, Dims, Error, Map, MapConfig, Mapper};
use std::path::{Path, PathBuf};
use std::process::Command;

const EPS: f64 = 1e-12;

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

fn load(name: &str) -> Scene3d {
    Scene3d::load(&scene_path(name)).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-sim3d-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const BASE: &str = r#"name = "t"
seed = 1

[lidar]
beams = 4
fov_up_deg = 10.0
fov_down_deg = -10.0
azimuth_steps = 16
range_min = 0.1
range_max = 20.0
sigma = 0.0

[trajectory]
waypoints = [[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]]
step = 1.0

[[plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]

[[box]]
min = [5.0, -1.0, 0.0]
max = [6.0, 3.0, 2.0]

[[cylinder]]
center = [2.0, 4.0]
radius = 0.5
z = [0.0, 3.0]
"#;

fn parse(text: &str) -> occmap::Result<Scene3d> {
    Scene3d::parse(text, Path::new("t3.toml"))
}

/// Parses `text`, expects an input error: (line, field, reason).
fn input_error(text: &str) -> (usize, String, String) {
    match parse(text) {
        Err(Error::Input {
            path,
            line,
            field,
            reason,
        }) => {
            assert_eq!(path, Path::new("t3.toml"));
            (line, field, reason)
        }
        Err(e) => panic!("expected an input error, got {e}"),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("`{needle}` not in the text"))
        + 1
}

#[test]
fn base_scene_parses() {
    let s = parse(BASE).unwrap();
    assert!(occmap::sim::is_3d_scene(BASE));
    let Sensor3d::Lidar(l) = &s.sensor else {
        panic!("a lidar scene")
    };
    assert_eq!(l.lidar.rays_per_scan(), 64);
    assert_eq!(s.scan_count(), 3);
    assert_eq!(s.solids.boxes.len(), 1);
    assert_eq!(s.solids.cylinders.len(), 1);
    assert_eq!(s.solids.planes.len(), 1);
    assert_eq!(s.solids.planes[0].offset, 0.0);
}

#[test]
fn errors_name_line_and_field() {
    let cases: &[(&str, &str, &str, &str)] = &[
        // (replace, with, the line holding, field)
        (
            "azimuth_steps = 16",
            "azimuth_steps = 0",
            "azimuth_steps",
            "lidar.azimuth_steps",
        ),
        (
            "range_max = 20.0",
            "range_max = 0.05",
            "range_max",
            "lidar.range_max",
        ),
        (
            "range_min = 0.1",
            "range_min = -0.1",
            "range_min",
            "lidar.range_min",
        ),
        (
            "fov_down_deg = -10.0",
            "fov_down_deg = 20.0",
            "fov_down_deg",
            "lidar.fov_down_deg",
        ),
        (
            "fov_up_deg = 10.0",
            "fov_up_deg = 100.0",
            "fov_up_deg",
            "lidar.fov_up_deg",
        ),
        ("beams = 4", "beams = 0", "beams", "lidar.beams"),
        ("sigma = 0.0", "sigma = -1.0", "sigma", "lidar.sigma"),
        (
            "max = [6.0, 3.0, 2.0]",
            "max = [6.0, -3.0, 2.0]",
            "max = [6.0",
            "box[0].max",
        ),
        (
            "radius = 0.5",
            "radius = -0.5",
            "radius",
            "cylinder[0].radius",
        ),
        ("z = [0.0, 3.0]", "z = [3.0, 0.0]", "z = [", "cylinder[0].z"),
        (
            "normal = [0.0, 0.0, 1.0]",
            "normal = [0.0, 0.0, 0.0]",
            "normal",
            "plane[0].normal",
        ),
        ("step = 1.0", "step = 0.0", "step =", "trajectory.step"),
        (
            "[3.0, 1.0, 1.0]]",
            "[3.0, 1.0]]",
            "waypoints",
            "trajectory.waypoints[1]",
        ),
        (
            "step = 1.0",
            "step = 0.0000001",
            "step =",
            "trajectory.step",
        ),
        ("seed = 1", "seed = 1\ncolour = 3", "colour", "colour"),
        (
            "sigma = 0.0",
            "sigma = 0.0\nmirror = true",
            "mirror",
            "lidar.mirror",
        ),
    ];
    for (from, to, at, field) in cases {
        let text = BASE.replacen(from, to, 1);
        assert_ne!(text, BASE, "{from}");
        let (line, f, reason) = input_error(&text);
        assert_eq!(&f, field, "{to}: {reason}");
        assert_eq!(line, line_of(&text, at), "{to}: {reason}");
    }
}

#[test]
fn sensor_tables_are_checked() {
    // Both sensors, or lidar angles given twice.
    let both = format!(
        "{BASE}\n[depth_camera]\nwidth = 4\nheight = 4\nfx = 2.0\nfy = 2.0\ncx = 1.5\ncy = 1.5\nrange_max = 5.0\n"
    );
    let (_, f, _) = input_error(&both);
    assert_eq!(f, "depth_camera");
    let twice = BASE.replacen("beams = 4", "beams = 4\nelevations_deg = [1.0]", 1);
    let (_, f, r) = input_error(&twice);
    assert_eq!(f, "lidar", "{r}");
    let camera = BASE.replacen(
        "[lidar]\nbeams = 4\nfov_up_deg = 10.0\nfov_down_deg = -10.0\nazimuth_steps = 16\nrange_min = 0.1\nrange_max = 20.0\nsigma = 0.0\n",
        "[depth_camera]\nwidth = 4\nheight = 4\nfx = 2.0\nfy = 0.0\ncx = 1.5\ncy = 1.5\nrange_max = 5.0\n",
        1,
    );
    let (line, f, _) = input_error(&camera);
    assert_eq!(
        (line, f.as_str()),
        (line_of(&camera, "fy"), "depth_camera.fy")
    );
    let deep = camera
        .replace("fy = 0.0", "fy = 2.0")
        .replace("range_max = 5.0", "range_max = 70.0");
    let (_, f, r) = input_error(&deep);
    assert_eq!(f, "depth_camera.range_max", "{r}");
    assert!(parse(&deep.replace("range_max = 70.0", "range_max = 5.0")).is_ok());
    // One scan of too many readings names the sensor.
    let huge = BASE.replacen("beams = 4", "beams = 1024", 1).replacen(
        "azimuth_steps = 16",
        "azimuth_steps = 65536",
        1,
    );
    let (_, f, r) = input_error(&huge);
    assert_eq!(f, "lidar", "{r}");
    // Explicit elevations.
    let explicit = BASE.replacen(
        "beams = 4\nfov_up_deg = 10.0\nfov_down_deg = -10.0",
        "elevations_deg = [2.0, -1.0, 95.0]",
        1,
    );
    let (line, f, _) = input_error(&explicit);
    assert_eq!(
        (line, f.as_str()),
        (line_of(&explicit, "elevations"), "lidar.elevations_deg")
    );
}

/// Garbage gives an input error naming the file, the line and the field;
/// every cut of the base scene's last table is either the whole scene (only
/// its final newline gone) or an error inside that table.
#[test]
fn garbage_never_panics() {
    let cases: &[(&str, usize, &str, &str)] = &[
        // (text, line, field, the reason starts with)
        ("", 1, "trajectory", "missing field `trajectory`"),
        ("[lidar", 1, "lidar", "unclosed table"),
        ("lidar = 3", 1, "lidar", "invalid type: integer `3`"),
        (
            "[lidar]\nbeams = \"x\"",
            2,
            "lidar.beams",
            "invalid type: string",
        ),
        ("\u{0}\u{1}", 1, "", "key with no value"),
    ];
    for &(junk, want_line, want_field, want_reason) in cases {
        let (line, field, reason) = input_error(junk);
        assert_eq!(
            (line, field.as_str()),
            (want_line, want_field),
            "{junk:?}: {reason}"
        );
        assert!(reason.starts_with(want_reason), "{junk:?}: {reason}");
    }

    let table = line_of(BASE, "[[cylinder]]");
    let mut text = BASE.to_string();
    text.pop();
    // Only the final newline gone: the same scene.
    let s = parse(&text).unwrap();
    assert_eq!(s.solids.cylinders.len(), 1);
    assert_eq!(s.solids.boxes.len(), 1);
    assert_eq!(s.solids.planes.len(), 1);
    let mut missing = Vec::new();
    for _ in 1..40 {
        text.pop();
        let last = text.lines().count();
        let (line, field, reason) = input_error(&text);
        assert!(
            (table..=last).contains(&line),
            "cut to {last} lines: error on line {line}: {reason}"
        );
        assert!(
            field.starts_with("cylinder[0]."),
            "cut to {last} lines: field `{field}`: {reason}"
        );
        if let Some(f) = reason.strip_prefix("missing field ") {
            assert_eq!(field, format!("cylinder[0].{}", f.trim_matches('`')));
            assert_eq!(line, table, "a missing field is the table's: {reason}");
            missing.push(field);
        }
    }
    // Cut before `z`, then before `radius`: each named once its line is gone.
    assert!(
        missing.contains(&"cylinder[0].z".to_string()),
        "{missing:?}"
    );
    assert!(
        missing.contains(&"cylinder[0].radius".to_string()),
        "{missing:?}"
    );
}

#[test]
fn box_cylinder_plane_distances_by_hand() {
    let b = Cuboid {
        min: DVec3::new(2.0, -1.0, 0.0),
        max: DVec3::new(3.0, 1.0, 2.0),
    };
    let o = DVec3::new(0.0, 0.0, 1.0);
    assert_eq!(ray_box(o, DVec3::X, &b), Some(2.0));
    assert_eq!(ray_box(o, -DVec3::X, &b), None);
    assert_eq!(
        ray_box(o, DVec3::Y, &b),
        None,
        "parallel to a slab, outside"
    );
    // 45 degrees up in x-z: enters the x slab at t = 2 sqrt 2 (z = 3, above the box).
    let d = DVec3::new(1.0, 0.0, 1.0).normalize();
    assert_eq!(ray_box(o, d, &b), None);
    let d = DVec3::new(2.0, 0.0, 0.5).normalize();
    let t = ray_box(o, d, &b).unwrap();
    assert!((t - 2.0 * 17f64.sqrt() / 4.0).abs() < EPS, "{t}");
    // From inside: the way out.
    assert_eq!(ray_box(DVec3::new(2.5, 0.0, 1.0), DVec3::Z, &b), Some(1.0));

    let c = Cylinder {
        center: [5.0, 0.0],
        radius: 1.0,
        z_min: 0.0,
        z_max: 2.0,
    };
    assert_eq!(ray_cylinder(o, DVec3::X, &c), Some(4.0));
    // Grazing the side at y = 1 touches it at x = 5.
    let t = ray_cylinder(DVec3::new(0.0, 1.0, 1.0), DVec3::X, &c).unwrap();
    assert!((t - 5.0).abs() < 1e-7, "{t}");
    assert_eq!(ray_cylinder(DVec3::new(0.0, 1.5, 1.0), DVec3::X, &c), None);
    // Straight down onto the top disc, and past its edge.
    assert_eq!(
        ray_cylinder(DVec3::new(5.5, 0.0, 4.0), -DVec3::Z, &c),
        Some(2.0)
    );
    assert_eq!(ray_cylinder(DVec3::new(6.5, 0.0, 4.0), -DVec3::Z, &c), None);
    // Over the top: from (0, 0, 3) level, never in the slab.
    assert_eq!(ray_cylinder(DVec3::new(0.0, 0.0, 3.0), DVec3::X, &c), None);
    // Down at 45 degrees from (0, 0, 5): the top disc at t = 3 sqrt 2 (x = 3 is
    // outside the disc), the side at x = 4, z = 1: t = 4 sqrt 2.
    let d = DVec3::new(1.0, 0.0, -1.0).normalize();
    let t = ray_cylinder(DVec3::new(0.0, 0.0, 5.0), d, &c).unwrap();
    assert!((t - 4.0 * 2f64.sqrt()).abs() < 1e-12, "{t}");
    // From inside: the way out.
    let t = ray_cylinder(DVec3::new(5.0, 0.0, 1.0), DVec3::X, &c).unwrap();
    assert!((t - 1.0).abs() < EPS);

    let floor = Plane {
        normal: DVec3::Z,
        offset: 0.0,
    };
    let d = DVec3::new(1.0, 0.0, -1.0).normalize();
    let t = ray_plane(DVec3::new(0.0, 0.0, 2.0), d, &floor).unwrap();
    assert!((t - 2.0 * 2f64.sqrt()).abs() < EPS);
    assert_eq!(ray_plane(DVec3::new(0.0, 0.0, 2.0), DVec3::X, &floor), None);
    assert_eq!(ray_plane(DVec3::new(0.0, 0.0, 2.0), DVec3::Z, &floor), None);

    let s = Solids {
        boxes: vec![b],
        cylinders: vec![c],
        planes: vec![floor],
    };
    assert_eq!(s.cast(o, DVec3::X, 10.0), Some(2.0), "the nearest");
    assert_eq!(s.cast(o, DVec3::X, 1.5), None, "beyond range");
    assert_eq!(s.cast(o, -DVec3::Z, 10.0), Some(1.0));
    // Distances to surfaces.
    assert!((box_distance(DVec3::new(4.0, 0.0, 1.0), &b) - 1.0).abs() < EPS);
    assert!((box_distance(DVec3::new(2.25, 0.0, 1.0), &b) - 0.25).abs() < EPS);
    assert!((cylinder_distance(DVec3::new(5.0, 3.0, 1.0), &c) - 2.0).abs() < EPS);
    assert!((cylinder_distance(DVec3::new(5.0, 0.0, 1.9), &c) - 0.1).abs() < 1e-12);
    assert!((s.distance(DVec3::new(0.0, 0.0, 0.4)) - 0.4).abs() < EPS);
    assert!(s.contains(DVec3::new(2.5, 0.0, 1.0)));
    assert!(!s.contains(DVec3::new(1.5, 0.0, 1.0)));
}

#[test]
fn trajectory_poses_and_orientations() {
    let s = parse(BASE).unwrap();
    let poses = s.trajectory.poses();
    assert_eq!(poses.len(), 3);
    for (i, p) in poses.iter().enumerate() {
        assert_eq!(p.translation, DVec3::new(1.0 + i as f64, 1.0, 1.0));
        assert!(
            (p.rotation * DVec3::X - DVec3::X).length() < EPS,
            "heading +x"
        );
    }
    // Along +y: turned 90 degrees.
    let north = BASE.replacen("[3.0, 1.0, 1.0]]", "[1.0, 3.0, 1.0]]", 1);
    let p = parse(&north).unwrap().trajectory.poses();
    assert!((p[1].rotation * DVec3::X - DVec3::Y).length() < EPS);
    // Explicit yaw, interpolated halfway: 0 and 90 degrees give 45.
    let yaw = BASE.replacen(
        "waypoints = [[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]]\nstep = 1.0",
        "waypoints = [[1.0, 1.0, 1.0, 0.0], [3.0, 1.0, 1.0, 90.0]]\nstep = 1.0",
        1,
    );
    let p = parse(&yaw).unwrap().trajectory.poses();
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!((p[1].rotation * DVec3::X - DVec3::new(h, h, 0.0)).length() < 1e-12);
    // Without a step: one pose per waypoint, pitch and roll as given.
    let six = BASE.replacen(
        "waypoints = [[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]]\nstep = 1.0",
        "waypoints = [[1.0, 1.0, 1.0, 90.0, 30.0, 0.0]]",
        1,
    );
    let p = parse(&six).unwrap().trajectory.poses();
    assert_eq!(p.len(), 1);
    // Yaw 90 then pitch 30 (nose down, right-handed about y): forward is
    // (0, cos 30, -sin 30).
    let want = DVec3::new(0.0, 30f64.to_radians().cos(), -30f64.to_radians().sin());
    assert!((p[0].rotation * DVec3::X - want).length() < 1e-12);
}

fn lidar_ranges(m: &Measurement) -> &[f64] {
    match m {
        Measurement::Lidar(l) => &l.ranges,
        _ => panic!("a lidar scan"),
    }
}

#[test]
fn noise_free_lidar_hits_the_surfaces_exactly() {
    let s = parse(BASE).unwrap();
    let scans = s.simulate().unwrap();
    assert_eq!(scans.len(), 3);
    let mut hits = 0;
    for m in &scans {
        let scan = m.to_scan(&MapConfig::new_3d(0.1)).unwrap();
        for r in scan.rays.iter().filter(|r| r.kind == occmap::RayKind::Hit) {
            assert!(s.solids.distance(r.end) < 1e-9, "{:?}", r.end);
            hits += 1;
        }
    }
    // Every downward beam hits the floor; the upward ones the box or nothing.
    assert!(hits >= 3 * 32, "{hits}");
    // The beam straight at the box from (1, 1, 1): beam 1 (elevation +3.33
    // degrees) at azimuth 0 reads 4 / cos(3.33 degrees).
    let e = (10.0f64 - 20.0 / 3.0).to_radians();
    let r = lidar_ranges(&scans[0])[16];
    assert!((r - 4.0 / e.cos()).abs() < 1e-12, "{r}");
}

#[test]
fn simulation_is_seeded_and_independent_of_threads() {
    let s = load("room-lidar.toml");
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| s.simulate().unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(3), "thread count changed the scans");
    assert_eq!(one, s.simulate().unwrap());
    let other = Scene3d {
        seed: s.seed + 1,
        ..s.clone()
    }
    .simulate()
    .unwrap();
    assert_ne!(lidar_ranges(&one[0]), lidar_ranges(&other[0]));
    // sigma 0.01: readings spread around the truth by about that much.
    let Sensor3d::Lidar(l) = &s.sensor else {
        panic!()
    };
    let pose = s.trajectory.poses()[0];
    let errs: Vec<f64> = lidar_ranges(&one[0])
        .iter()
        .enumerate()
        .filter_map(|(i, &r)| {
            let d = pose.rotation * l.lidar.direction(i);
            let t = s.solids.cast(pose.translation, d, l.lidar.range_max())?;
            Some(r - t)
        })
        .collect();
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let sd = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errs.len() as f64).sqrt();
    assert!(
        mean.abs() < 0.001 && (sd - 0.01).abs() < 0.001,
        "{mean} {sd}"
    );
    // The depth camera too.
    let d = load("room-depth.toml");
    let a = d.simulate().unwrap();
    let b = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| d.simulate().unwrap());
    assert_eq!(a, b);
}

#[test]
fn beam_mixture_draws_short_random_and_max_readings() {
    let text = BASE.replacen(
        "sigma = 0.0\n",
        "sigma = 0.02\n\n[lidar.beam_model]\nz_hit = 0.5\nz_max = 0.5\n",
        1,
    );
    let s = parse(&text).unwrap();
    let scans = s.simulate().unwrap();
    let ranges: Vec<f64> = scans
        .iter()
        .flat_map(|m| lidar_ranges(m).to_vec())
        .collect();
    let at_max = ranges.iter().filter(|&&r| r == 20.0).count();
    // Half the beams read max by the mixture, and the up beams that see nothing.
    assert!(
        at_max > ranges.len() / 3 && at_max < ranges.len(),
        "{at_max}"
    );
    // The camera's mixture: max readings are 0 (no reading).
    let room = std::fs::read_to_string(scene_path("room-depth.toml")).unwrap();
    let zeros = |text: &str| -> usize {
        parse(text)
            .unwrap()
            .simulate()
            .unwrap()
            .iter()
            .map(|m| match m {
                Measurement::Depth(d) => d.depth.iter().filter(|&&z| z == 0).count(),
                _ => panic!("a depth image"),
            })
            .sum()
    };
    let plain = zeros(&room);
    let mixed = zeros(&room.replacen(
        "sigma = 0.005\n",
        "sigma = 0.005\n\n[depth_camera.beam_model]\nz_hit = 0.7\nz_max = 0.3\n",
        1,
    ));
    let pixels = 5 * 160 * 120;
    let want = plain as f64 + 0.3 * (pixels - plain) as f64;
    assert!(
        (mixed as f64 - want).abs() < 0.02 * pixels as f64,
        "{plain} {mixed}"
    );
    let (line, f, _) = input_error(&BASE.replacen(
        "sigma = 0.0\n",
        "sigma = 0.0\n\n[lidar.beam_model]\nz_hit = 1.0\n",
        1,
    ));
    assert_eq!(f, "lidar.sigma");
    assert!(line > 0);
}

#[test]
fn shipped_scenes_are_what_they_say() {
    // The issue's workload: 40 x 40 x 6 m, 10 scans of 64 x 1024, sigma 0.02.
    let b = load("building-lidar-10.toml");
    let Sensor3d::Lidar(l) = &b.sensor else {
        panic!()
    };
    assert_eq!((l.lidar.beams(), l.lidar.azimuth_steps()), (64, 1024));
    assert_eq!(l.sigma, 0.02);
    assert_eq!(b.scan_count(), 10);
    assert_eq!(b.scan_count() * l.lidar.rays_per_scan(), 655_360);
    let (lo, hi) = extent(&b.solids);
    assert!(hi.x - lo.x >= 40.0 && hi.y - lo.y >= 40.0, "{lo} {hi}");
    assert!(
        b.solids.planes.iter().any(|p| p.offset.abs() >= 6.0),
        "a 6 m ceiling"
    );
    assert!(b.solids.cylinders.len() >= 4);
    // The warehouse: >= 40 x 40 x 6 m, >= 100 scans, >= 6.5 M rays.
    let w = load("warehouse.toml");
    let Sensor3d::Lidar(l) = &w.sensor else {
        panic!()
    };
    assert_eq!((l.lidar.beams(), l.lidar.azimuth_steps()), (64, 1024));
    assert!(w.scan_count() >= 100);
    assert!(w.scan_count() * l.lidar.rays_per_scan() >= 6_500_000);
    let (lo, hi) = extent(&w.solids);
    assert!(hi.x - lo.x >= 40.0 && hi.y - lo.y >= 40.0 && hi.z - lo.z >= 6.0);
    // Every pose is in open space, clear of the solids.
    for s in [&b, &w, &load("room-lidar.toml"), &load("room-depth.toml")] {
        for p in s.trajectory.poses() {
            assert!(!s.solids.contains(p.translation), "{}: {p:?}", s.name);
            assert!(s.solids.distance(p.translation) > 0.5, "{}: {p:?}", s.name);
        }
    }
}

#[test]
fn city_scene_is_city_scale() {
    // Issue 18: >= 1 km x 1 km of buildings of varied heights, a 64 x 1024
    // lidar, >= 2,000 scans and >= 130 M rays; past the 2D scenes' cap on
    // rays, as a 3D scene streams a scan at a time.
    let c = load("city.toml");
    let Sensor3d::Lidar(l) = &c.sensor else {
        panic!()
    };
    assert_eq!((l.lidar.beams(), l.lidar.azimuth_steps()), (64, 1024));
    let scans = c.scan_count();
    assert!(scans >= 2_000, "{scans}");
    assert!(scans * l.lidar.rays_per_scan() >= 130_000_000);
    assert!(scans * l.lidar.rays_per_scan() > occmap::sim::MAX_RAYS);
    // Buildings from 16 m to 1,000 m, streets round them to 1,016 m.
    let (lo, hi) = extent(&c.solids);
    assert!(hi.x - lo.x >= 980.0 && hi.y - lo.y >= 980.0, "{lo} {hi}");
    let poses = c.trajectory.poses();
    let (x, y) = (
        poses.iter().map(|p| p.translation.x),
        poses.iter().map(|p| p.translation.y),
    );
    let span = |v: Vec<f64>| {
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert!(span(x.collect()) >= 1_000.0 && span(y.collect()) >= 1_000.0);
    let tops: std::collections::BTreeSet<i64> = c
        .solids
        .boxes
        .iter()
        .map(|b| b.max.z.round() as i64)
        .collect();
    assert!(tops.len() >= 20, "varied heights: {tops:?}");
    for p in poses {
        assert!(!c.solids.contains(p.translation), "{p:?}");
        assert!(c.solids.distance(p.translation) > 0.5, "{p:?}");
    }
}

#[test]
fn too_many_streamed_rays_is_refused() {
    // 16 x 62,500 readings a scan, 2,001 scans: 2.0e9 readings.
    let text = BASE
        .replacen("beams = 4", "beams = 16", 1)
        .replacen("azimuth_steps = 16", "azimuth_steps = 62500", 1)
        .replacen("step = 1.0", "step = 0.001", 1);
    let (line, f, reason) = input_error(&text);
    assert_eq!(f, "trajectory.step");
    assert_eq!(line, line_of(&text, "step = 0.001"));
    assert!(reason.contains("more than 1000000000"), "{reason}");
}

/// The bounding box of the boxes and cylinders.
fn extent(s: &Solids) -> (DVec3, DVec3) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for b in &s.boxes {
        lo = lo.min(b.min);
        hi = hi.max(b.max);
    }
    for c in &s.cylinders {
        let r = DVec3::new(c.radius, c.radius, 0.0);
        let [x, y] = c.center;
        lo = lo.min(DVec3::new(x, y, c.z_min) - r);
        hi = hi.max(DVec3::new(x, y, c.z_max) + r);
    }
    (lo, hi)
}

/// Share of samples that agree with the geometry, by what they sample.
#[derive(Debug, Default)]
struct Agreement {
    boxes: Tally,
    cylinders: Tally,
    /// Floor and ceiling. Beams from the other poses cross the cells just
    /// above a floor at grazing angles and their misses outvote some hits
    /// (the known weakness of ray-by-ray occupancy updates on large flat
    /// surfaces), so these are held to a looser share.
    planes: Tally,
    free: Tally,
    /// Occupied cells whose centre is near a surface.
    precise: Tally,
}

#[derive(Debug, Default)]
struct Tally {
    ok: usize,
    n: usize,
}

impl Tally {
    fn add(&mut self, ok: bool) {
        self.n += 1;
        self.ok += ok as usize;
    }
    fn share(&self) -> f64 {
        self.ok as f64 / self.n.max(1) as f64
    }
}

/// Checks `map` against the scene's geometry along every `every`-th beam of
/// each scan (noise-free, cast again here): where the beam meets a surface
/// the cell there (or the one just before or after it along the beam) must
/// be occupied; points along the beam farther than two cells from every
/// surface must be free; and every occupied cell must lie on a surface (its
/// centre within half a cell diagonal plus 4 sigma of one).
fn check_geometry(scene: &Scene3d, map: &Map, every: usize) -> Agreement {
    let res = map.config.resolution;
    let solids = &scene.solids;
    let (sigma, range_min) = match &scene.sensor {
        Sensor3d::Lidar(l) => (l.sigma, l.lidar.range_min()),
        Sensor3d::Camera(c) => (c.sigma, 0.0),
    };
    let state = |p: DVec3| map.state(cell_of(p.to_array(), res));
    let mut a = Agreement::default();
    for pose in scene.trajectory.poses() {
        let o = pose.translation;
        // (map-frame direction, reach, whether a no-return clears free space)
        let beams: Vec<(DVec3, f64, bool)> = match &scene.sensor {
            Sensor3d::Lidar(l) => (0..l.lidar.rays_per_scan())
                .step_by(every)
                .map(|i| {
                    let d = pose.rotation * l.lidar.direction(i);
                    (d, l.lidar.range_max(), true)
                })
                .collect(),
            Sensor3d::Camera(c) => {
                let cam = c.camera;
                let q = pose.rotation * optical_to_body();
                (0..cam.pixels())
                    .step_by(every)
                    .map(|i| {
                        let w = cam.width() as usize;
                        let ray = cam.pixel_direction((i % w) as u32, (i / w) as u32);
                        (q * ray, cam.range_max().unwrap() / ray.z, false)
                    })
                    .collect()
            }
        };
        for (d, reach, clears) in beams {
            let reach = reach.min(map.config.max_range);
            let truth = solids.cast(o, d, reach);
            if let Some(t) = truth.filter(|&t| t >= range_min && t < reach - res) {
                let p = o + d * t;
                let occupied = [-0.5, 0.0, 0.5]
                    .iter()
                    .any(|f| state(p + d * (f * res)) == CellState::Occupied);
                let kind = if solids.boxes.iter().any(|b| ray_box(o, d, b) == Some(t)) {
                    &mut a.boxes
                } else if solids
                    .cylinders
                    .iter()
                    .any(|c| ray_cylinder(o, d, c) == Some(t))
                {
                    &mut a.cylinders
                } else {
                    &mut a.planes
                };
                kind.add(occupied);
            }
            if truth.is_none() && !clears {
                continue;
            }
            let end = truth.unwrap_or(reach);
            for f in [0.2, 0.45, 0.7, 0.95] {
                let s = end * f;
                let q = o + d * s;
                if s < range_min.max(res) || s > end - 2.0 * res || solids.distance(q) < 2.0 * res {
                    continue;
                }
                a.free.add(state(q) == CellState::Free);
            }
        }
    }
    let near = res * 3f64.sqrt() / 2.0 + 4.0 * sigma + 1e-9;
    for (cell, v) in map.known_cells() {
        if map.state_of_value(v) == CellState::Occupied {
            let c = DVec3::from_array(cell_center(cell, res));
            a.precise.add(solids.distance(c) <= near);
        }
    }
    a
}

/// The scene's map, its lidar turns and depth images mapped as raw
/// readings (the `rays` stage), as `occmap map` maps them.
fn map_scene(scene: &Scene3d, config: &MapConfig) -> Map {
    let mut m = Mapper::new(config.clone(), Backend::Cpu).unwrap();
    scene
        .for_each_scan(|s| match s {
            Measurement::Lidar(l) => m.insert_lidar(&l),
            Measurement::Depth(d) => m.insert_depth(&d),
            s => m.insert_scan(&s.to_scan(config)?),
        })
        .unwrap();
    m.finish().unwrap().0
}

fn assert_agrees(what: &str, a: &Agreement, min_samples: usize) {
    println!("{what}: {a:?}");
    for (name, t) in [
        ("boxes", &a.boxes),
        ("cylinders", &a.cylinders),
        ("free", &a.free),
        ("occupied cells on surfaces", &a.precise),
    ] {
        assert!(t.n >= min_samples, "{what}: too few {name} samples: {t:?}");
        assert!(
            t.share() >= 0.95,
            "{what}: {name} agree {:.3}: {t:?}",
            t.share()
        );
    }
    let p = &a.planes;
    assert!(p.n >= min_samples, "{what}: too few plane samples: {p:?}");
    assert!(
        p.share() >= 0.85,
        "{what}: planes agree {:.3}: {p:?}",
        p.share()
    );
}

#[test]
fn lidar_map_matches_the_scene_geometry() {
    let s = load("room-lidar.toml");
    let config = MapConfig {
        max_range: 20.0,
        ..MapConfig::new_3d(0.1)
    };
    let map = map_scene(&s, &config);
    let a = check_geometry(&s, &map, 7);
    assert_agrees("room-lidar", &a, 100);
}

#[test]
fn depth_camera_map_matches_the_scene_geometry() {
    let s = load("room-depth.toml");
    let map = map_scene(&s, &MapConfig::new_3d(0.1));
    let a = check_geometry(&s, &map, 5);
    assert_agrees("room-depth", &a, 100);
}

#[test]
fn scenes_map_the_same_on_the_gpu() {
    for name in ["room-lidar.toml", "room-depth.toml"] {
        let s = load(name);
        let config = MapConfig::new_3d(0.1);
        let scans: Vec<_> = s
            .simulate()
            .unwrap()
            .iter()
            .map(|m| m.to_scan(&config).unwrap())
            .collect();
        let cpu = common::build(&config, &scans, false);
        let gpu = common::build(&config, &scans, true);
        let d = occmap::compare(&cpu, &gpu);
        assert!(d.is_exact() && d.agree > 100_000, "{name}: {d:?}");
    }
}

fn occmap_cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("run occmap")
}

fn ok(o: &std::process::Output) -> String {
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "{text}");
    text
}

/// The warehouse's geometry, its first aisle only (3 scans), mapped with one
/// command and read back: walls, racks and pillars occupied, aisles free.
#[test]
fn warehouse_prefix_maps_on_the_command_line() {
    let dir = tmp("warehouse");
    let text = std::fs::read_to_string(scene_path("warehouse.toml")).unwrap();
    let start = text.find("waypoints = ").unwrap();
    let end = start + text[start..].find("step = 1.5").unwrap() + "step = 1.5".len();
    let short = format!(
        "{}waypoints = [[4.0, 20.0, 2.0], [56.0, 20.0, 2.0]]\nstep = 26.0{}",
        &text[..start],
        &text[end..]
    );
    let scene_file = dir.join("warehouse-prefix.toml");
    std::fs::write(&scene_file, &short).unwrap();
    let out = dir.join("w.occ");
    ok(&occmap_cli(&[
        "map",
        scene_file.to_str().unwrap(),
        "--resolution",
        "0.2",
        "--max-range",
        "40",
        "--backend",
        "cpu",
        "-o",
        out.to_str().unwrap(),
    ]));
    let map = occmap::io::read_map(&out).unwrap();
    assert_eq!(map.config.dims, Dims::Three);
    let scene = Scene3d::load(&scene_file).unwrap();
    assert_eq!(scene.scan_count(), 3);
    let a = check_geometry(&scene, &map, 13);
    assert_agrees("warehouse prefix", &a, 100);
}

#[test]
fn scene_input_is_3d() {
    let opts = InputOptions::default();
    assert_eq!(
        input::input_dims(&scene_path("room-lidar.toml"), &opts),
        Dims::Three
    );
    assert_eq!(
        input::input_dims(&scene_path("small.toml"), &opts),
        Dims::Two
    );
    let ms = input::load_input(&scene_path("room-depth.toml"), &opts)
        .unwrap()
        .measurements;
    assert_eq!(ms.len(), 5);
    assert!(ms.iter().all(|m| matches!(m, Measurement::Depth(_))));
    // A lidar scene's measurements are lidar turns, in a 3D map.
    let ms = input::load_input(&scene_path("room-lidar.toml"), &opts)
        .unwrap()
        .measurements;
    assert!(!ms.is_empty() && ms.iter().all(|m| matches!(m, Measurement::Lidar(_))));
    assert_eq!(occmap::sensor::dims_of(&ms), Dims::Three);
}

#[test]
fn simulate_writes_a_graph_that_octomap_reads() {
    let dir = tmp("graph");
    let graph = dir.join("room.graph");
    let text = ok(&occmap_cli(&[
        "simulate",
        "scenes/room-lidar.toml",
        "-o",
        graph.to_str().unwrap(),
    ]));
    assert!(text.contains("4 scans"), "{text}");
    // Read back: one cloud per scan at the scan's pose, hits only.
    let scene = load("room-lidar.toml");
    let clouds = occmap::io::graph::read_graph(&graph, &std::fs::read(&graph).unwrap()).unwrap();
    let sims = scene.simulate().unwrap();
    assert_eq!(clouds.len(), sims.len());
    for (c, m) in clouds.iter().zip(&sims) {
        let want = m.to_cloud().unwrap();
        assert_eq!(c.points.len(), want.points.len());
        assert!((c.translation - want.translation).length() < 1e-6);
        assert!(
            c.rotation.abs_diff_eq(want.rotation, 1e-6)
                || c.rotation.abs_diff_eq(-want.rotation, 1e-6)
        );
        assert!(c.points.len() > 60_000 / 4, "{}", c.points.len());
    }
    // OctoMap's own graph2tree reads it and builds a tree.
    let bt = dir.join("room.bt");
    let g2t = Command::new("graph2tree")
        .args([
            "-i",
            graph.to_str().unwrap(),
            "-o",
            bt.to_str().unwrap(),
            "-res",
            "0.2",
        ])
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "graph2tree not found ({e}): install octomap-tools (scripts/install-test-deps.sh)"
            )
        });
    assert!(
        g2t.status.success(),
        "{}",
        String::from_utf8_lossy(&g2t.stderr)
    );
    assert!(std::fs::metadata(&bt).unwrap().len() > 1000);
}

#[test]
fn simulate_writes_a_pcd_directory_with_viewpoints() {
    let dir = tmp("pcd");
    let out = format!("{}/", dir.join("scans").display());
    ok(&occmap_cli(&[
        "simulate",
        "scenes/room-depth.toml",
        "-o",
        &out,
    ]));
    let mut files: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 5);
    let scene = load("room-depth.toml");
    let sims = scene.simulate().unwrap();
    for (f, m) in files.iter().zip(&sims) {
        let c = occmap::io::pcd::load_pcd(f, occmap::io::pcd::DEFAULT_MAX_DATA_BYTES)
            .unwrap()
            .cloud;
        let want = m.to_cloud().unwrap();
        assert_eq!(c.points.len(), want.points.len());
        assert!((c.translation - want.translation).length() < 1e-12);
        let q: DQuat = want.rotation.normalize();
        assert!(c.rotation.abs_diff_eq(q, 1e-12) || c.rotation.abs_diff_eq(-q, 1e-12));
        for (a, b) in c.points.iter().zip(&want.points) {
            assert!((*a - *b).length() < 1e-5);
        }
    }
    // The directory maps as a 3D input.
    let mapped = dir.join("dir.occ");
    ok(&occmap_cli(&[
        "map",
        &out,
        "--resolution",
        "0.1",
        "--backend",
        "cpu",
        "-o",
        mapped.to_str().unwrap(),
    ]));
    assert_eq!(
        occmap::io::read_map(&mapped).unwrap().config.dims,
        Dims::Three
    );
    // Wrong outputs are refused with the reason.
    let o = occmap_cli(&["simulate", "scenes/room-lidar.toml", "-o", "x.log"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains(".graph"));
    let o = occmap_cli(&["simulate", "scenes/small.toml", "-o", "x.graph"]);
    assert_eq!(o.status.code(), Some(2));
}

/// The geometry check is not lenient: the same map read against a scene
/// whose solids moved 0.3 m fails it.
#[test]
fn geometry_check_catches_a_wrong_map() {
    let s = load("room-lidar.toml");
    let config = MapConfig {
        max_range: 20.0,
        ..MapConfig::new_3d(0.1)
    };
    let map = map_scene(&s, &config);
    let mut moved = s.clone();
    for b in &mut moved.solids.boxes {
        b.min.x += 0.3;
        b.max.x += 0.3;
    }
    for c in &mut moved.solids.cylinders {
        c.center[0] += 0.3;
    }
    let a = check_geometry(&moved, &map, 7);
    assert!(a.boxes.share() < 0.8, "{a:?}");
    assert!(a.precise.share() < 0.9, "{a:?}");
}

/// The per-origin caster the simulator uses (nearest solids first, early
/// stop) gives exactly what casting against every solid gives.
#[test]
fn ordered_cast_equals_the_full_cast() {
    use rand::{RngExt, SeedableRng};
    let w = load("warehouse.toml");
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let mut hits = 0;
    for pose in w.trajectory.poses().iter().step_by(10) {
        let from = w.solids.from_origin(pose.translation);
        for _ in 0..2000 {
            let d = DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-0.5..0.5),
            )
            .normalize();
            let max = rng.random_range(1.0..90.0);
            let want = w.solids.cast(pose.translation, d, max);
            assert_eq!(from.cast(d, max), want, "{pose:?} {d}");
            hits += want.is_some() as usize;
        }
    }
    assert!(hits > 10_000, "{hits}");
}

/// Every ray the simulator casts in the shipped lidar scenes (every third
/// scan) meets what casting against every solid meets, to the bit: the
/// azimuth sectors drop no solid a ray could hit first, so the simulated
/// ranges (the same casts, the same noise draws) are the brute-force ones.
#[test]
fn every_simulated_ray_equals_the_full_cast() {
    for name in [
        "warehouse.toml",
        "building-lidar-10.toml",
        "room-lidar.toml",
    ] {
        let w = load(name);
        let Sensor3d::Lidar(l) = &w.sensor else {
            panic!("{name} has a lidar")
        };
        let range_max = l.lidar.range_max();
        let mut hits = 0;
        for pose in w.trajectory.poses().iter().step_by(3) {
            let from = w.solids.from_origin(pose.translation);
            for i in 0..l.lidar.rays_per_scan() {
                let d = pose.rotation * l.lidar.direction(i);
                let want = w.solids.cast(pose.translation, d, range_max);
                assert_eq!(from.cast(d, range_max), want, "{name} {pose:?} ray {i}");
                hits += want.is_some() as usize;
            }
        }
        assert!(hits > 1000, "{name}: {hits}");
    }
}

/// The sectored cast on the rays most likely to fall between sectors: to
/// every corner of every box and to both tangents of every cylinder (and a
/// hair either side), along the axes (the pseudo-angle's wrap at -x),
/// straight up and down, from origins inside, on and beside solids.
#[test]
fn sectored_cast_equals_the_full_cast_at_edges_and_tangents() {
    let w = load("warehouse.toml");
    let s = &w.solids;
    let mut origins = vec![
        DVec3::new(30.0, 20.0, 2.0),
        DVec3::new(8.0, 4.0, 1.0),         // a box's corner
        DVec3::new(10.0, 7.0, 2.5),        // a box's face
        DVec3::new(10.3, 16.0, 2.0),       // a pillar's side
        DVec3::new(10.0, 16.0, 2.0),       // a pillar's axis
        DVec3::new(9.0, 4.5, 2.0),         // inside a rack
        DVec3::new(59.8, 20.0, 5.0),       // inside the wall over the door
        DVec3::new(18.5 + 1e-9, 5.2, 2.0), // a hair off an edge
    ];
    origins.extend(
        w.trajectory
            .poses()
            .iter()
            .step_by(17)
            .map(|p| p.translation),
    );
    let mut corners = Vec::new();
    for b in &s.boxes {
        for x in [b.min.x, b.max.x] {
            for y in [b.min.y, b.max.y] {
                corners.push(DVec3::new(x, y, 0.5 * (b.min.z + b.max.z)));
            }
        }
    }
    let mut checked = 0;
    for &o in &origins {
        let from = s.from_origin(o);
        let mut dirs: Vec<DVec3> = vec![
            DVec3::X,
            -DVec3::X,
            DVec3::Y,
            -DVec3::Y,
            DVec3::Z,
            -DVec3::Z,
            DVec3::new(-1.0, -0.0, 0.1),
            DVec3::new(-1.0, 1e-300, 0.0),
            DVec3::new(1e-300, 0.0, -1.0),
        ];
        let mut targets = corners.clone();
        for c in &s.cylinders {
            let v = DVec3::new(c.center[0] - o.x, c.center[1] - o.y, 0.0);
            let d = v.length();
            if d > c.radius {
                let half = (c.radius / d).asin();
                for a in [-half, half] {
                    let t = DQuat::from_rotation_z(a) * v;
                    targets.push(o + t + DVec3::new(0.0, 0.0, 0.3));
                }
            }
        }
        for t in &targets {
            let v = *t - o;
            for turn in [-1e-12, 0.0, 1e-12] {
                dirs.push(DQuat::from_rotation_z(turn) * v);
            }
        }
        for d in dirs.into_iter().filter(|d| *d != DVec3::ZERO) {
            let d = d.normalize();
            assert_eq!(from.cast(d, 90.0), s.cast(o, d, 90.0), "from {o} along {d}");
            checked += 1;
        }
    }
    assert!(checked > 2000, "{checked}");
}

/// A bad 3D scene on the command line: exit status 2, the file, line and field.
#[test]
fn bad_3d_scene_on_the_command_line() {
    let dir = tmp("bad");
    let bad = BASE.replacen("radius = 0.5", "radius = -0.5", 1);
    let f = dir.join("bad.toml");
    std::fs::write(&f, &bad).unwrap();
    let want = format!(
        "{}:{}: field `cylinder[0].radius`",
        f.display(),
        line_of(&bad, "radius")
    );
    for args in [
        vec!["map", f.to_str().unwrap(), "-o", "x.occ"],
        vec!["simulate", f.to_str().unwrap(), "-o", "x.graph"],
    ] {
        let o = occmap_cli(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(&want), "{args:?}: {err}");
    }
}
