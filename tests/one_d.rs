//! The 1-D teaching case: library run, files, CSV, warnings, and the CLI.

use occmap::teaching::one_d::{self, OneDParams};
use std::path::PathBuf;
use std::process::Command;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-one-d-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn occmap(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args(args)
        .output()
        .expect("run occmap")
}

fn assert_png(path: &std::path::Path) {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        (img.width(), img.height()),
        (800, 500),
        "{}",
        path.display()
    );
}

#[test]
fn defaults_write_pictures_and_csv() {
    let dir = temp_dir("lib");
    let p = OneDParams::default();
    let (run, files) = one_d::run(&p, &dir).unwrap();
    assert!(run.warnings.is_empty(), "{:?}", run.warnings);
    let n = p.samples as usize;
    assert_eq!(files.len(), n + 2);
    for k in 1..=n {
        assert_png(&dir.join(format!("step-{k:02}.png")));
    }
    assert_png(&dir.join("final.png"));

    // CSV: header + samples x cells rows of 5 numeric columns.
    let text = std::fs::read_to_string(dir.join("one-d.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,cell_centre,p_z_given_occ,p_z_given_empty,posterior"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), n * p.cell_count());
    assert_eq!(p.cell_count(), 100);
    for r in &rows {
        assert_eq!(r.len(), 5);
        assert!((1.0..=n as f64).contains(&r[0]));
        for &v in &r[2..] {
            assert!((0.0..=1.0).contains(&v), "{r:?}");
        }
        assert!(
            (r[2] + r[3] - 1.0).abs() < 1e-12,
            "P(z|m^E) is the complement"
        );
    }
    // The last step's posteriors are the run's final belief.
    let last: Vec<f64> = rows[rows.len() - 100..].iter().map(|r| r[4]).collect();
    assert_eq!(last, run.final_posterior());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn final_posterior_peaks_at_the_obstacle() {
    // The defaults: the peak is the obstacle's cell.
    let run = one_d::simulate(&OneDParams::default()).unwrap();
    assert_eq!(run.obstacle_cell(), 50);
    assert_eq!(run.peak_cell(), 50);
    assert!(run.final_posterior()[50] > 0.99);
    // Elsewhere the peak follows the readings, whose mean is off by about
    // sigma / sqrt(n): allow three of those plus a cell.
    for (x, seed, n) in [(3.33, 1, 10), (7.77, 2, 10), (1.25, 3, 10), (6.04, 4, 100)] {
        let p = OneDParams {
            obstacle: x,
            seed,
            samples: n,
            ..Default::default()
        };
        let run = one_d::simulate(&p).unwrap();
        assert_eq!(run.obstacle_cell(), (x / 0.1) as usize);
        let peak = run.peak_cell();
        let slack = 3.0 * p.sigma / (n as f64).sqrt() + p.cell;
        assert!(
            (run.centres[peak] - x).abs() <= slack,
            "x {x}: peak cell {peak}, obstacle cell {}",
            run.obstacle_cell()
        );
        // Far from the obstacle the belief has collapsed.
        assert!(run.final_posterior()[0] < 1e-6);
    }
    // Coarse cells and a wide sensor: still the right cell.
    let p = OneDParams {
        obstacle: 6.5,
        sigma: 1.0,
        cell: 1.0,
        samples: 10,
        ..Default::default()
    };
    let run = one_d::simulate(&p).unwrap();
    assert_eq!(run.peak_cell(), 6);
}

#[test]
fn same_seed_same_readings() {
    let p = OneDParams::default();
    let a = one_d::simulate(&p).unwrap();
    let b = one_d::simulate(&p).unwrap();
    assert_eq!(a, b);
    let c = one_d::simulate(&OneDParams { seed: 2, ..p }).unwrap();
    assert_ne!(a.steps[0].z, c.steps[0].z);
}

#[test]
fn forward_model_shape() {
    let p = OneDParams::default();
    // A reading in the middle of cell 50 gives that cell the top value.
    let q = one_d::forward_model(&p, 5.05);
    let top = 1.0 - one_d::MODEL_FLOOR;
    assert!((q[50] - top).abs() < 1e-12, "{}", q[50]);
    assert!((q[49] - q[51]).abs() < 1e-12, "symmetric");
    assert!(q[0] == one_d::MODEL_FLOOR);
    // A reading on a border shares it between two cells equally.
    let q = one_d::forward_model(&p, 5.0);
    assert!((q[49] - q[50]).abs() < 1e-9);
    // Narrow sensor: a box of one cell, even so the top value is reached.
    let narrow = OneDParams {
        sigma: 0.001,
        ..p.clone()
    };
    let q = one_d::forward_model(&narrow, 2.05);
    assert!((q[20] - top).abs() < 1e-9);
    assert!(q[19] == one_d::MODEL_FLOOR && q[21] == one_d::MODEL_FLOOR);
}

#[test]
fn warnings_for_useless_pictures() {
    let p = OneDParams::default();
    let cols = 704;
    assert!(p.warnings(cols).is_empty());
    let w = OneDParams {
        sigma: 0.01,
        ..p.clone()
    }
    .warnings(cols);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("sigma"), "{w:?}");
    let w = OneDParams {
        sigma: 20.0,
        ..p.clone()
    }
    .warnings(cols);
    assert!(w[0].contains("flat"), "{w:?}");
    // Sub-pixel cells: both the ratio and the pixel-column warning.
    let w = OneDParams {
        cell: 0.005,
        ..p.clone()
    }
    .warnings(cols);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(w.iter().any(|m| m.contains("pixel columns")), "{w:?}");
    // More cells than columns only.
    let w = OneDParams {
        cell: 0.0125,
        ..p.clone()
    }
    .warnings(cols);
    assert_eq!(w.len(), 1, "{w:?}");
    // The run returns them, and the CLI prints them to stderr but succeeds.
    let run = one_d::simulate(&OneDParams {
        sigma: 0.01,
        samples: 1,
        ..p
    })
    .unwrap();
    assert_eq!(run.warnings.len(), 1);
    let dir = temp_dir("warn");
    let out = occmap(&[
        "one-d",
        "--sigma",
        "0.01",
        "-n",
        "1",
        "--out-dir",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("warning") && err.contains("sigma"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn invalid_parameters_are_errors() {
    let p = OneDParams::default();
    let cases = [
        (
            OneDParams {
                sigma: 0.0,
                ..p.clone()
            },
            "sigma",
        ),
        (
            OneDParams {
                sigma: -1.0,
                ..p.clone()
            },
            "sigma",
        ),
        (
            OneDParams {
                sigma: f64::NAN,
                ..p.clone()
            },
            "sigma",
        ),
        (
            OneDParams {
                cell: 20.0,
                ..p.clone()
            },
            "cell",
        ),
        (
            OneDParams {
                samples: 0,
                ..p.clone()
            },
            "samples",
        ),
        (
            OneDParams {
                samples: 101,
                ..p.clone()
            },
            "samples",
        ),
        (
            OneDParams {
                obstacle: 11.0,
                ..p.clone()
            },
            "obstacle",
        ),
        (
            OneDParams {
                length: f64::INFINITY,
                ..p.clone()
            },
            "length",
        ),
        (
            OneDParams {
                prior: 1.0,
                ..p.clone()
            },
            "prior",
        ),
        (
            OneDParams {
                cell: 0.0001,
                samples: 100,
                ..p.clone()
            },
            "samples",
        ),
        (
            OneDParams {
                cell: 1e-5,
                ..p.clone()
            },
            "cell",
        ),
    ];
    for (q, field) in cases {
        // Only the error is printed on failure: a whole run is megabytes.
        match one_d::simulate(&q).map(|r| r.steps.len()) {
            Err(occmap::Error::Config { field: f, .. }) => assert_eq!(f, field, "{q:?}"),
            other => panic!("{q:?}: expected a config error, got {other:?}"),
        }
    }
}

#[test]
fn cli_defaults_and_bad_flags() {
    let dir = temp_dir("cli");
    let d = dir.to_str().unwrap();
    let out = occmap(&["one-d", "--out-dir", d]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("peaks at cell"), "{stdout}");
    for f in ["step-01.png", "step-08.png", "final.png", "one-d.csv"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    assert!(!dir.join("step-09.png").exists());
    for (args, needle) in [
        (vec!["--sigma", "0"], "invalid sigma"),
        (vec!["--sigma", "-0.5"], "invalid sigma"),
        (vec!["--sigma", "NaN"], "invalid sigma"),
        (vec!["--cell", "11"], "invalid cell"),
        (vec!["-n", "0"], "invalid samples"),
        (vec!["--prior", "0"], "invalid prior"),
        (vec!["--sigma", "abc"], "invalid value"),
    ] {
        let mut a = vec!["one-d", "--out-dir", d];
        a.extend(&args);
        let out = occmap(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
