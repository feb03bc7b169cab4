//! The simulator: scene parsing and its errors, ray casting, simulation.

use occmap::sim::{default_scene, simulate, Circle, Obstacles, Scene, Segment, DEFAULT_SCENE};
use occmap::sim::{ray_circle, ray_segment};
use occmap::Error;
use std::path::Path;

const BASE: &str = r#"name = "t"
seed = 1

[laser]
beams = 8
fov_deg = 360.0
range_min = 0.05
range_max = 10.0
sigma = 0.0

[trajectory]
waypoints = [[1.0, 1.0], [3.0, 1.0]]
step = 0.5

[[wall]]
from = [0.0, 0.0]
to = [4.0, 0.0]

[[circle]]
center = [2.0, 3.0]
radius = 0.5
"#;

fn parse(text: &str) -> occmap::Result<Scene> {
    Scene::parse(text, Path::new("test.toml"))
}

/// Parses `text`, expects an input error, returns (line, field, reason).
fn input_error(text: &str) -> (usize, String, String) {
    match parse(text) {
        Err(Error::Input {
            path,
            line,
            field,
            reason,
        }) => {
            assert_eq!(path, Path::new("test.toml"));
            (line, field, reason)
        }
        other => panic!("expected an input error, got {other:?}"),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    let at = text.find(needle).expect("needle in text");
    text[..at].matches('\n').count() + 1
}

#[test]
fn base_scene_parses() {
    let s = parse(BASE).unwrap();
    assert_eq!(s.name, "t");
    assert_eq!(s.laser.beams, 8);
    assert_eq!(s.obstacles.segments.len(), 1);
    assert_eq!(s.obstacles.circles.len(), 1);
    assert_eq!(s.trajectory.poses().len(), 5);
}

#[test]
fn toml_syntax_error_names_line() {
    let text = BASE.replace("step = 0.5", "step = = 0.5");
    let (line, field, _) = input_error(&text);
    assert_eq!(line, line_of(&text, "step = ="));
    assert_eq!(field, "trajectory.step");
}

#[test]
fn unknown_key_names_line_and_key() {
    let text = BASE.replace("radius = 0.5", "radius = 0.5\ncolour = \"red\"");
    let (line, field, reason) = input_error(&text);
    assert_eq!(line, line_of(&text, "colour"));
    assert!(field.ends_with("colour"), "{field}");
    assert!(reason.contains("colour"), "{reason}");
}

#[test]
fn negative_radius_names_line_and_field() {
    let text = BASE.replace("radius = 0.5", "radius = -0.5");
    let (line, field, _) = input_error(&text);
    assert_eq!(line, line_of(&text, "radius"));
    assert_eq!(field, "circle[0].radius");
}

#[test]
fn missing_field_is_named() {
    let text = BASE.replace("range_max = 10.0\n", "");
    let (line, field, reason) = input_error(&text);
    assert!(line >= 1);
    assert!(field.ends_with("range_max"), "{field}");
    assert!(reason.contains("range_max"), "{reason}");
}

#[test]
fn wrong_type_names_line_and_field() {
    let text = BASE.replace("beams = 8", "beams = \"eight\"");
    let (line, field, _) = input_error(&text);
    assert_eq!(line, line_of(&text, "beams"));
    assert_eq!(field, "laser.beams");
}

#[test]
fn bad_values_name_line_and_field() {
    let cases = [
        ("beams = 8", "beams = 0", "laser.beams"),
        ("sigma = 0.0", "sigma = -0.1", "laser.sigma"),
        ("sigma = 0.0", "sigma = nan", "laser.sigma"),
        ("step = 0.5", "step = 0.0", "trajectory.step"),
        ("step = 0.5", "step = -1.0", "trajectory.step"),
        ("range_max = 10.0", "range_max = 0.01", "laser.range_max"),
        ("range_max = 10.0", "range_max = inf", "laser.range_max"),
        ("fov_deg = 360.0", "fov_deg = 361.0", "laser.fov_deg"),
        ("fov_deg = 360.0", "fov_deg = 0.0", "laser.fov_deg"),
        (
            "waypoints = [[1.0, 1.0], [3.0, 1.0]]",
            "waypoints = [[1.0, 1.0]]",
            "trajectory.waypoints",
        ),
        (
            "waypoints = [[1.0, 1.0], [3.0, 1.0]]",
            "waypoints = [[1.0, 1.0], [3.0, nan]]",
            "trajectory.waypoints[1]",
        ),
        ("to = [4.0, 0.0]", "to = [4.0, -inf]", "wall[0].to"),
        (
            "center = [2.0, 3.0]",
            "center = [2.0, inf]",
            "circle[0].center",
        ),
    ];
    for (from, to, want) in cases {
        let text = BASE.replace(from, to);
        let (line, field, reason) = input_error(&text);
        assert_eq!(field, want, "{to}: {reason}");
        assert_eq!(line, line_of(&text, to), "{to}: {reason}");
    }
}

#[test]
fn multi_line_arrays_name_the_element_line() {
    let text = BASE.replace(
        "waypoints = [[1.0, 1.0], [3.0, 1.0]]",
        "waypoints = [\n    [1.0, 1.0],\n    [3.0, 1.0],\n    [3.0, nan],\n]",
    );
    let (line, field, _) = input_error(&text);
    assert_eq!(field, "trajectory.waypoints[2]");
    assert_eq!(line, line_of(&text, "[3.0, nan]"));
    // A wrong type inside a multi-line array names the key it belongs to.
    let text = text.replace("[3.0, nan]", "[3.0, \"x\"]");
    let (line, field, _) = input_error(&text);
    assert_eq!(field, "trajectory.waypoints");
    assert_eq!(line, line_of(&text, "[3.0, \"x\"]"));
}

#[test]
fn second_table_of_an_array_is_indexed() {
    let text = format!("{BASE}\n[[circle]]\ncenter = [1.0, 3.0]\nradius = 0.0\n");
    let (line, field, _) = input_error(&text);
    assert_eq!(field, "circle[1].radius");
    assert_eq!(line, text.lines().count());
    // The same through the TOML error path: an unknown key in the second table.
    let text = format!("{BASE}\n[[circle]]\ncenter = [1.0, 3.0]\nradius = 1.0\nheight = 2.0\n");
    let (line, field, _) = input_error(&text);
    assert_eq!(field, "circle[1].height");
    assert_eq!(line, text.lines().count());
}

#[test]
fn garbage_never_panics() {
    let inputs = [
        "",
        "\u{0}\u{1}",
        "[laser",
        "[[wall]]\nfrom = 3",
        "laser = 5",
        "seed = -1",
        "seed = 1.5",
        "[laser]\nbeams = 99999999999999999999",
        "é = [",
        "[trajectory]\nwaypoints = [[1.0]]",
    ];
    for text in inputs {
        let full = format!("{text}\n");
        assert!(matches!(parse(&full), Err(Error::Input { .. })), "{text:?}");
    }
    // Every truncation of a valid file is either valid or an input error.
    for end in 0..BASE.len() {
        if let Err(e) = parse(&BASE[..end]) {
            assert!(matches!(e, Error::Input { .. }), "{e:?}");
        }
    }
}

#[test]
fn huge_requests_are_refused() {
    let text = BASE.replace("step = 0.5", "step = 1e-9");
    let (_, field, _) = input_error(&text);
    assert_eq!(field, "trajectory.step");
    let text = BASE.replace("beams = 8", "beams = 4000000000");
    let (_, field, _) = input_error(&text);
    assert_eq!(field, "laser.beams");
}

#[test]
fn ray_segment_distances() {
    let wall = Segment {
        a: [5.0, -1.0],
        b: [5.0, 1.0],
    };
    assert_eq!(ray_segment([0.0, 0.0], [1.0, 0.0], &wall), Some(5.0));
    // Behind the origin: no hit.
    assert_eq!(ray_segment([0.0, 0.0], [-1.0, 0.0], &wall), None);
    // Past the end of the segment.
    assert_eq!(ray_segment([0.0, 2.0], [1.0, 0.0], &wall), None);
    // At 45°, hits (5, 5·tan 45°)... wall spans y in [-1, 1]: from (4, 0) the hit is at (5, 1).
    let d = ray_segment([4.0, 0.0], [0.5f64.sqrt(), 0.5f64.sqrt()], &wall).unwrap();
    assert!((d - 2f64.sqrt()).abs() < 1e-12, "{d}");
    // Parallel: miss.
    assert_eq!(ray_segment([0.0, 0.0], [0.0, 1.0], &wall), None);
}

#[test]
fn ray_circle_distances() {
    let c = Circle {
        center: [10.0, 0.0],
        radius: 2.0,
    };
    assert_eq!(ray_circle([0.0, 0.0], [1.0, 0.0], &c), Some(8.0));
    assert_eq!(ray_circle([0.0, 0.0], [-1.0, 0.0], &c), None);
    assert_eq!(ray_circle([0.0, 3.0], [1.0, 0.0], &c), None);
    // From inside: the way out.
    assert_eq!(ray_circle([10.0, 0.0], [1.0, 0.0], &c), Some(2.0));
    // Off-centre chord: x = 10 - sqrt(4 - 1).
    let d = ray_circle([0.0, 1.0], [1.0, 0.0], &c).unwrap();
    assert!((d - (10.0 - 3f64.sqrt())).abs() < 1e-12, "{d}");
}

#[test]
fn cast_picks_nearest_and_respects_range() {
    let o = Obstacles {
        segments: vec![Segment {
            a: [6.0, -5.0],
            b: [6.0, 5.0],
        }],
        circles: vec![Circle {
            center: [3.0, 0.0],
            radius: 1.0,
        }],
    };
    assert_eq!(o.cast([0.0, 0.0], 0.0, 30.0), Some(2.0));
    assert_eq!(o.cast([0.0, 0.0], 0.0, 1.5), None);
    let d = o.cast([0.0, 3.0], 0.0, 30.0).unwrap();
    assert!((d - 6.0).abs() < 1e-12);
    assert_eq!(o.cast([0.0, 0.0], std::f64::consts::PI, 30.0), None);
}

#[test]
fn simulation_is_deterministic_per_seed() {
    let mut scene = Scene::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/small.toml"
    )))
    .unwrap();
    let a = simulate(&scene).unwrap();
    let b = simulate(&scene).unwrap();
    assert_eq!(a, b);
    assert!((15..=25).contains(&a.len()), "{} scans", a.len());
    assert!(a.iter().all(|s| s.ranges.len() == 180));
    scene.seed += 1;
    let c = simulate(&scene).unwrap();
    assert_ne!(a, c);
    assert_eq!(a.len(), c.len());
    assert_eq!(a[0].pose, c[0].pose);
}

#[test]
fn noise_free_scans_hit_walls_exactly() {
    // A 10 m x 6 m box seen from (2, 3), heading east: 4 beams at 0°, 90°, 180°, 270°.
    let text = r#"
[laser]
beams = 4
fov_deg = 360.0
range_max = 30.0
[trajectory]
waypoints = [[2.0, 3.0], [4.0, 3.0]]
step = 1.0
[[polygon]]
points = [[0.0, 0.0], [10.0, 0.0], [10.0, 6.0], [0.0, 6.0]]
"#;
    let scene = parse(text).unwrap();
    let scans = simulate(&scene).unwrap();
    assert_eq!(scans.len(), 3);
    let s = &scans[0];
    assert_eq!((s.pose.x, s.pose.y, s.pose.theta), (2.0, 3.0, 0.0));
    assert_eq!(s.angle_min, -std::f64::consts::PI);
    assert_eq!(s.angle_increment, std::f64::consts::FRAC_PI_2);
    // Beams at 180°, 270°, 0°, 90°: west wall 2 m, floor 3 m, east wall 8 m, top 3 m.
    let want = [2.0, 3.0, 8.0, 3.0];
    for (r, w) in s.ranges.iter().zip(want) {
        assert!((r - w).abs() < 1e-12, "{:?}", s.ranges);
    }
    assert_eq!(scans[2].pose.x, 4.0);
    assert!((scans[2].ranges[2] - 6.0).abs() < 1e-12);
}

#[test]
fn partial_fov_and_no_returns() {
    let text = r#"
[laser]
beams = 3
fov_deg = 90.0
range_max = 5.0
[trajectory]
waypoints = [[0.0, 0.0], [0.0, 1.0]]
step = 1.0
[[wall]]
from = [-10.0, 4.0]
to = [10.0, 4.0]
"#;
    let scans = simulate(&parse(text).unwrap()).unwrap();
    let s = &scans[0];
    // Heading north; beams at 45° right, ahead, 45° left.
    assert!((s.pose.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert!((s.angle_min + std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    assert!((s.angle_increment - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    // Straight ahead 4 m; the diagonals are 4·√2 > 5 m: no return.
    assert_eq!(s.ranges, vec![5.0, 4.0, 5.0]);
    assert!((scans[1].ranges[1] - 3.0).abs() < 1e-12);
}

#[test]
fn poses_follow_the_polyline() {
    let text = BASE.replace(
        "waypoints = [[1.0, 1.0], [3.0, 1.0]]",
        "waypoints = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.5]]",
    );
    let poses = parse(&text).unwrap().trajectory.poses();
    let got: Vec<(f64, f64, f64)> = poses.iter().map(|p| (p.x, p.y, p.theta)).collect();
    let up = std::f64::consts::FRAC_PI_2;
    assert_eq!(
        got,
        vec![
            (0.0, 0.0, 0.0),
            (0.5, 0.0, 0.0),
            (1.0, 0.0, up),
            (1.0, 0.5, up),
            (1.0, 1.0, up),
            (1.0, 1.5, up)
        ]
    );
}

#[test]
fn default_scene_is_a_real_floor() {
    let scene = default_scene();
    assert_eq!(
        Scene::parse(DEFAULT_SCENE, Path::new("x"))
            .unwrap()
            .obstacles,
        scene.obstacles
    );
    let (lo, hi) = scene.extent();
    assert!(
        hi[0] - lo[0] >= 48.0 && hi[1] - lo[1] >= 40.0,
        "{lo:?} {hi:?}"
    );
    assert!(scene.obstacles.circles.len() >= 3);
    assert_eq!(scene.laser.beams, 720);
    let poses = scene.trajectory.poses();
    let rays = poses.len() * scene.laser.beams as usize;
    assert!((500_000..=1_000_000).contains(&rays), "{rays} rays");
    // The robot never goes through a wall and keeps clear of everything.
    let w = &scene.trajectory.waypoints;
    for p in w.windows(2) {
        assert!(
            !scene.obstacles.blocks(p[0], p[1]),
            "{:?} -> {:?}",
            p[0],
            p[1]
        );
    }
    for p in &poses {
        let c = scene.obstacles.clearance([p.x, p.y]);
        assert!(c >= 0.45, "pose {p:?} is {c} m from an obstacle");
    }
}

#[test]
fn default_scene_simulates() {
    let scene = default_scene();
    let scans = simulate(&scene).unwrap();
    assert_eq!(scans.len(), scene.trajectory.poses().len());
    // Closed building: every beam hits something within 30 m... except along
    // the 50 m corridor, so just check most beams return and none is NaN.
    let total: usize = scans.iter().map(|s| s.ranges.len()).sum();
    let returns = scans
        .iter()
        .flat_map(|s| &s.ranges)
        .filter(|&&r| r < scene.laser.range_max)
        .count();
    assert!(returns * 10 > total * 9, "{returns} of {total}");
    assert!(scans.iter().flat_map(|s| &s.ranges).all(|r| r.is_finite()));
}

#[test]
fn unknown_table_is_named() {
    let text = format!("{BASE}\n[[circles]]\ncenter = [1.0, 3.0]\n");
    let (line, field, _) = input_error(&text);
    assert_eq!(field, "circles");
    assert_eq!(line, line_of(&text, "[[circles]]"));
    let text = BASE.replace("[trajectory]", "[trajectori]");
    let (line, field, _) = input_error(&text);
    assert_eq!(field, "trajectori");
    assert_eq!(line, line_of(&text, "[trajectori]"));
}
