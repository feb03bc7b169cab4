//! The beam mixture of sim::beam: its density, its sampler, the scene table
//! and that scenes without the table simulate exactly as before.

use occmap::sim::BeamModel;
use occmap::sim::{default_scene, simulate, Scene};
use occmap::Error;
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::path::Path;

/// CRC-32 of every range (f64 bits, little-endian) of a simulated scene.
fn ranges_crc(scene: &Scene) -> u32 {
    let mut h = crc32fast::Hasher::new();
    for s in simulate(scene).unwrap() {
        for r in &s.ranges {
            h.update(&r.to_le_bytes());
        }
    }
    h.finalize()
}

#[test]
fn scenes_without_the_table_simulate_as_before() {
    // Taken from the simulator before the beam model existed.
    assert_eq!(ranges_crc(&default_scene()), 0x9a3e_cef6);
    let small = Scene::load(Path::new("scenes/small.toml")).unwrap();
    assert_eq!(small.laser.beam_model, None);
    assert_eq!(ranges_crc(&small), 0xa096_d655);
}

const MIX: [f64; 4] = [0.8, 0.1, 0.05, 0.05];

fn model() -> BeamModel {
    BeamModel::new(MIX[0], MIX[1], MIX[2], MIX[3], 0.5).unwrap()
}

/// Simpson's rule over [a, b] with n (even) intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// Integral of the density over [0, z_max), split at z* where the short
/// part jumps, so the rule never straddles the discontinuity.
fn total_mass(m: &BeamModel, z_true: Option<f64>, sigma: f64, zmax: f64) -> f64 {
    let f = |z: f64| m.pdf(z, z_true, sigma, zmax);
    // Just inside z_max: the density is 0 at z_max itself (the point mass).
    let end = zmax * (1.0 - 1e-12);
    let cont = match z_true {
        Some(t) if t > 0.0 && t < zmax => {
            simpson(f, 0.0, t, 200_000) + simpson(f, t * (1.0 + 1e-12), end, 200_000)
        }
        _ => simpson(f, 0.0, end, 400_000),
    };
    cont + m.point_mass(z_true)
}

#[test]
fn weights_are_checked_and_normalised() {
    let m = BeamModel::new(8.0, 1.0, 0.5, 0.5, 2.0).unwrap();
    assert!((m.z_hit - 0.8).abs() < 1e-15 && (m.z_max - 0.05).abs() < 1e-15);
    assert!(BeamModel::new(-0.1, 1.0, 0.0, 0.0, 1.0).is_err());
    assert!(BeamModel::new(f64::NAN, 1.0, 0.0, 0.0, 1.0).is_err());
    assert!(BeamModel::new(0.0, 0.0, 0.0, 0.0, 1.0).is_err());
    assert!(BeamModel::new(1.0, 0.0, 0.0, 0.0, 0.0).is_err());
    assert!(BeamModel::new(1.0, 0.0, 0.0, 0.0, f64::INFINITY).is_err());
}

#[test]
fn pdf_integrates_to_one() {
    let m = model();
    for (z_true, sigma) in [
        (Some(4.0), 0.2),
        (Some(9.9), 0.2),  // the Gaussian is cut at z_max: eta renormalises it
        (Some(0.05), 0.1), // ... and at 0
        (Some(3.0), 0.01),
        (None, 0.2), // no obstacle: hit is the point mass
    ] {
        let total = total_mass(&m, z_true, sigma, 10.0);
        assert!(
            (total - 1.0).abs() < 1e-4,
            "{z_true:?} sigma {sigma}: {total}"
        );
    }
    // Each component on its own, too.
    for w in [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ] {
        let m = BeamModel::new(w[0], w[1], w[2], w[3], 0.7).unwrap();
        let total = total_mass(&m, Some(6.0), 0.3, 10.0);
        assert!((total - 1.0).abs() < 1e-4, "{w:?}: {total}");
    }
    // Outside [0, z_max) there is no density.
    assert_eq!(m.pdf(-0.1, Some(4.0), 0.2, 10.0), 0.0);
    assert_eq!(m.pdf(10.0, Some(4.0), 0.2, 10.0), 0.0);
    assert_eq!(m.pdf(f64::NAN, Some(4.0), 0.2, 10.0), 0.0);
}

#[test]
fn samples_follow_the_pdf() {
    let m = model();
    let (z_true, sigma, zmax) = (Some(4.0), 0.2, 10.0);
    let n = 200_000usize;
    let bins = 100usize;
    let width = zmax / bins as f64;
    let mut rng = StdRng::seed_from_u64(2024);
    let mut counts = vec![0usize; bins];
    let mut at_max = 0usize;
    for _ in 0..n {
        let z = m.sample(z_true, sigma, zmax, &mut rng);
        assert!((0.0..=zmax).contains(&z), "{z}");
        if z == zmax {
            at_max += 1;
        } else {
            counts[((z / width) as usize).min(bins - 1)] += 1;
        }
    }
    // Pearson's chi-square over bins expecting at least 5 readings; with
    // ~100 degrees of freedom its mean is ~100 and 200 is far in the tail.
    let mut chi2 = 0.0;
    let mut dof = 0;
    for (i, &c) in counts.iter().enumerate() {
        let (a, b) = (i as f64 * width, (i + 1) as f64 * width);
        let split = z_true.filter(|t| *t > a && *t < b);
        let p = match split {
            Some(t) => {
                simpson(|z| m.pdf(z, z_true, sigma, zmax), a, t, 2000)
                    + simpson(|z| m.pdf(z, z_true, sigma, zmax), t + 1e-12, b, 2000)
            }
            None => simpson(
                |z| m.pdf(z, z_true, sigma, zmax),
                a,
                b * (1.0 - 1e-12),
                2000,
            ),
        };
        let e = p * n as f64;
        if e >= 5.0 {
            chi2 += (c as f64 - e).powi(2) / e;
            dof += 1;
        } else {
            assert!(c < 30, "bin {i}: {c} readings where {e:.2} were expected");
        }
    }
    eprintln!("chi-square {chi2:.1} over {dof} bins");
    assert!(dof > 80, "{dof}");
    assert!(
        chi2 < 2.0 * dof as f64,
        "chi-square {chi2:.1} over {dof} bins"
    );
    // The point mass: 5 % of readings, within 5 binomial standard deviations.
    let pm = m.point_mass(z_true);
    let sd = (pm * (1.0 - pm) / n as f64).sqrt();
    let frac = at_max as f64 / n as f64;
    assert!((frac - pm).abs() < 5.0 * sd, "{frac} vs {pm}");
}

#[test]
fn no_obstacle_reads_range_max_unless_short_or_random() {
    let m = model();
    let mut rng = StdRng::seed_from_u64(5);
    let n = 20_000;
    let max = (0..n)
        .filter(|_| m.sample(None, 0.2, 10.0, &mut rng) == 10.0)
        .count();
    let expect = (MIX[0] + MIX[3]) * n as f64;
    assert!(
        (max as f64 - expect).abs() < 0.02 * n as f64,
        "{max} vs {expect}"
    );
}

#[test]
fn noisy_floor_scene_parses_and_is_deterministic() {
    let s = Scene::load(Path::new("scenes/floor-noisy.toml")).unwrap();
    let m = s.laser.beam_model.expect("floor-noisy has a beam model");
    assert!((m.z_hit - 0.8).abs() < 1e-12 && (m.z_short - 0.1).abs() < 1e-12);
    assert_eq!(m.lambda_short, 0.5);
    // Same world and path as the floor, so a map of one compares with the other.
    let floor = default_scene();
    assert_eq!(s.obstacles, floor.obstacles);
    assert_eq!(s.trajectory, floor.trajectory);
    let a = simulate(&s).unwrap();
    let b = simulate(&s).unwrap();
    assert_eq!(a, b, "same seed, same scans");
    let clean = simulate(&floor).unwrap();
    assert_eq!(a.len(), clean.len());
    let (mut total, mut short, mut max) = (0usize, 0usize, 0usize);
    for (x, y) in a.iter().zip(&clean) {
        for (&r, &t) in x.ranges.iter().zip(&y.ranges) {
            assert!((0.0..=s.laser.range_max).contains(&r), "{r}");
            total += 1;
            if r < t - 0.1 {
                short += 1;
            }
            if r == s.laser.range_max {
                max += 1;
            }
        }
    }
    let frac_short = short as f64 / total as f64;
    let frac_max = max as f64 / total as f64;
    eprintln!("floor-noisy: {frac_short:.4} short, {frac_max:.4} at range_max of {total} readings");
    // Short (10 %) and most random (5 %) readings fall well before the wall.
    assert!((0.10..0.16).contains(&frac_short), "{frac_short}");
    // The max component (5 %) plus beams that see nothing.
    assert!((0.045..0.10).contains(&frac_max), "{frac_max}");
}

// ---- The scene table and its errors.

const BASE: &str = r#"seed = 3

[laser]
beams = 16
fov_deg = 360.0
range_max = 10.0
sigma = 0.05

[laser.beam_model]
z_hit = 0.7
z_short = 0.2
z_rand = 0.1

[trajectory]
waypoints = [[1.0, 1.0], [3.0, 1.0]]
step = 0.5

[[wall]]
from = [0.0, 0.0]
to = [4.0, 0.0]
"#;

fn input_error(text: &str) -> (usize, String, String) {
    match Scene::parse(text, Path::new("t.toml")) {
        Err(Error::Input {
            line,
            field,
            reason,
            ..
        }) => (line, field, reason),
        other => panic!("expected an input error, got {:?}", other.map(|s| s.name)),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn table_parses_with_defaults() {
    let s = Scene::parse(BASE, Path::new("t.toml")).unwrap();
    let m = s.laser.beam_model.unwrap();
    assert_eq!((m.z_max, m.lambda_short), (0.0, 1.0));
    assert!((m.z_hit + m.z_short + m.z_rand - 1.0).abs() < 1e-15);
    // Laser::pdf uses the scene's sigma and range_max.
    let p = s.laser.pdf(2.0, Some(2.0));
    assert!(p > 5.0, "{p}");
    assert_eq!(s.laser.point_mass(Some(2.0)), 0.0);
    assert!(simulate(&s).is_ok());
}

#[test]
fn table_errors_name_line_and_field() {
    let t = BASE.replace("z_short = 0.2", "z_short = -0.2");
    let (line, field, reason) = input_error(&t);
    assert_eq!(
        (line, field.as_str()),
        (line_of(&t, "z_short"), "laser.beam_model.z_short")
    );
    assert!(reason.contains(">= 0"), "{reason}");

    let t = BASE.replace("z_rand = 0.1", "z_rand = nan");
    let (line, field, _) = input_error(&t);
    assert_eq!(
        (line, field.as_str()),
        (line_of(&t, "z_rand"), "laser.beam_model.z_rand")
    );

    let t = BASE
        .replace("z_hit = 0.7", "z_hit = 0.0")
        .replace("z_short = 0.2", "")
        .replace("z_rand = 0.1", "");
    let (line, field, reason) = input_error(&t);
    assert_eq!(field, "laser.beam_model");
    assert!(reason.contains("sum"), "{reason}");
    assert!(line >= line_of(&t, "[laser.beam_model]"), "{line}");

    let t = BASE.replace("z_rand = 0.1", "z_rand = 0.1\nlambda_short = 0");
    let (line, field, _) = input_error(&t);
    assert_eq!(
        (line, field.as_str()),
        (line_of(&t, "lambda_short"), "laser.beam_model.lambda_short")
    );

    let t = BASE.replace("z_rand = 0.1", "z_rand = 0.1\nz_miss = 0.1");
    let (line, field, _) = input_error(&t);
    assert_eq!(
        (line, field.as_str()),
        (line_of(&t, "z_miss"), "laser.beam_model.z_miss")
    );

    let t = BASE.replace("z_hit = 0.7", "z_hit = \"lots\"");
    let (line, field, _) = input_error(&t);
    assert_eq!(
        (line, field.as_str()),
        (line_of(&t, "z_hit"), "laser.beam_model.z_hit")
    );

    // A Gaussian hit needs a width.
    let t = BASE.replace("sigma = 0.05", "sigma = 0.0");
    let (line, field, _) = input_error(&t);
    assert_eq!(
        (line, field.as_str()),
        (line_of(&t, "sigma"), "laser.sigma")
    );
    // ... but short and random readings alone do not.
    let t = BASE
        .replace("sigma = 0.05", "sigma = 0.0")
        .replace("z_hit = 0.7", "z_hit = 0");
    assert!(Scene::parse(&t, Path::new("t.toml")).is_ok());
}
