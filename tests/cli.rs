//! The `occmap` binary as a user runs it: the default job, the pipeline
//! simulate -> map -> render/info/compare, GPU/CPU parity through files, and
//! bad input giving exit status 2 with file, line and field.

mod common;

use common::cli::{occmap, text};
use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    common::cli::tmp("cli", name)
}

fn scene(name: &str) -> String {
    format!("{}/scenes/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn default_job_writes_pictures_and_summary() {
    let d = tmp("default");
    let o = occmap(&d, &["--backend", "cpu"]);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("scans") && out.contains("rays/s") && out.contains("backend cpu"),
        "{out}"
    );
    for f in ["map.png", "map-probability.png", "map.occ"] {
        assert!(d.join("occmap-out").join(f).exists(), "{f} missing");
    }
    let img = image::open(d.join("occmap-out/map.png"))
        .unwrap()
        .to_luma8();
    // 50 m x 40 m at 5 cm: about 1000 x 800 pixels.
    assert!(
        img.width() > 900 && img.height() > 700,
        "{}x{}",
        img.width(),
        img.height()
    );
    let black = img.pixels().filter(|p| p.0[0] == 0).count();
    let white = img.pixels().filter(|p| p.0[0] == 254).count();
    assert!(black > 5000, "walls: {black} occupied pixels");
    assert!(white > 400_000, "rooms: {white} free pixels");
}

#[test]
fn simulate_map_render_info_compare() {
    let d = tmp("pipeline");
    let o = occmap(&d, &["simulate", &scene("small.toml"), "-o", "small.log"]);
    assert!(o.status.success(), "{}", text(&o));
    for backend in ["cpu", "gpu"] {
        let o = occmap(
            &d,
            &[
                "map",
                "small.log",
                "--backend",
                backend,
                "-o",
                &format!("{backend}.occ"),
                "--png",
                &format!("{backend}.png"),
            ],
        );
        assert!(o.status.success(), "{backend}: {}", text(&o));
    }
    // A scene file maps directly, simulated on the fly, to the same map.
    let o = occmap(
        &d,
        &[
            "map",
            &scene("small.toml"),
            "--backend",
            "cpu",
            "-o",
            "scene.occ",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));

    let o = occmap(&d, &["compare", "cpu.occ", "gpu.occ", "--exact"]);
    assert!(o.status.success(), "GPU and CPU maps differ: {}", text(&o));
    let o = occmap(
        &d,
        &["compare", "cpu.occ", "scene.occ", "--exact", "--json"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["exact"], true);
    assert!(v["agree"].as_u64().unwrap() > 10_000);

    let o = occmap(&d, &["info", "cpu.occ", "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "resolution",
        "bricks",
        "known_cells",
        "occupied_cells",
        "free_cells",
        "memory_bytes",
        "bounds_min",
        "bounds_max",
    ] {
        assert!(!v[k].is_null(), "info --json lacks {k}: {v}");
    }
    assert_eq!(v["resolution"], 0.05);
    assert_eq!(
        v["known_cells"].as_u64().unwrap(),
        v["occupied_cells"].as_u64().unwrap() + v["free_cells"].as_u64().unwrap()
    );

    let o = occmap(
        &d,
        &[
            "render",
            "cpu.occ",
            "-o",
            "prob.png",
            "--style",
            "probability",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(d.join("prob.png").exists());
}

#[test]
fn compare_exact_fails_on_different_maps() {
    let d = tmp("compare");
    let s = scene("small.toml");
    assert!(occmap(&d, &["map", &s, "--backend", "cpu", "-o", "a.occ"])
        .status
        .success());
    assert!(occmap(
        &d,
        &[
            "map",
            &s,
            "--backend",
            "cpu",
            "--policy",
            "per-ray",
            "-o",
            "b.occ"
        ]
    )
    .status
    .success());
    let o = occmap(&d, &["compare", "a.occ", "b.occ", "--exact"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("differ"));
    // Without --exact a difference is a report, not a failure.
    assert!(occmap(&d, &["compare", "a.occ", "b.occ"]).status.success());
}

#[test]
fn bad_input_is_exit_2_with_file_line_and_field() {
    let d = tmp("bad");
    std::fs::write(
        d.join("bad.toml"),
        "name = \"x\"\n[laser]\nbeams = 10\nfov_deg = 90.0\nrange_max = -4.0\n[trajectory]\nwaypoints = [[0.0, 0.0], [1.0, 0.0]]\nstep = 0.5\n",
    )
    .unwrap();
    let o = occmap(&d, &["map", "bad.toml", "-o", "x.occ"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.toml:5") && err.contains("range_max"),
        "{err}"
    );

    std::fs::write(d.join("bad.log"), "FLASER 3 1.0 2.0\n").unwrap();
    let o = occmap(&d, &["map", "bad.log", "-o", "x.occ"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("bad.log:1"),
        "{}",
        text(&o)
    );

    for args in [
        vec!["map", "bad.log", "--resolution", "-1"],
        vec!["map", "bad.log", "--resolution", "abc"],
        vec!["map", "bad.log", "--backend", "quantum"],
        vec!["map", "bad.log", "--p-hit", "0.3"],
        vec!["render", "nope.occ", "-o", "x.png"],
        vec!["render", "bad.log", "-o", "x.png", "--slice", "1.0"],
        vec!["info", "bad.toml"],
        vec!["no-such-command"],
    ] {
        let o = occmap(&d, &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(
            !text(&o).contains("panicked"),
            "{args:?} panicked: {}",
            text(&o)
        );
    }
    let o = occmap(&d, &["map", "bad.log", "--resolution", "-1"]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("resolution"),
        "{}",
        text(&o)
    );
}

#[test]
fn help_everywhere() {
    let d = tmp("help");
    for sub in ["", "simulate", "map", "render", "info", "compare", "bench"] {
        let args: Vec<&str> = if sub.is_empty() {
            vec!["--help"]
        } else {
            vec![sub, "--help"]
        };
        let o = occmap(&d, &args);
        assert!(o.status.success(), "{sub} --help: {}", text(&o));
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("Usage"),
            "{sub}"
        );
    }
}

#[test]
fn info_gpu_reports_the_adapter() {
    let d = tmp("gpu");
    let o = occmap(&d, &["info", "--gpu", "--json"]);
    assert!(
        o.status.success(),
        "no GPU adapter: install lavapipe (apt-get install mesa-vulkan-drivers libvulkan1): {}",
        text(&o)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let a = &v["adapters"][0];
    assert!(a["name"].as_str().is_some_and(|n| !n.is_empty()));
    assert!(a["max_storage_buffer_binding_size"].as_u64().unwrap() >= 1 << 27);
}

#[test]
fn models_and_estimators_from_the_command_line() {
    let d = tmp("models");
    let small = scene("small.toml");
    let o = occmap(&d, &["map", &small, "--model", "gaussian", "-o", "x.occ"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("per-ray"),
        "{}",
        text(&o)
    );

    for (name, input, flags) in [
        (
            "gauss",
            small.as_str(),
            vec![
                "--model", "gaussian", "--policy", "per-ray", "--sigma", "0.1",
            ],
        ),
        (
            "sonar",
            &scene("sonar-ring.toml"),
            vec!["--model", "sonar", "--policy", "per-ray"],
        ),
    ] {
        for backend in ["cpu", "gpu"] {
            let out = format!("{name}-{backend}.occ");
            let mut args = vec!["map", input, "--counts", "--backend", backend, "-o", &out];
            args.extend(&flags);
            let o = occmap(&d, &args);
            assert!(o.status.success(), "{name} {backend}: {}", text(&o));
        }
        let o = occmap(
            &d,
            &[
                "compare",
                &format!("{name}-cpu.occ"),
                &format!("{name}-gpu.occ"),
                "--exact",
            ],
        );
        assert!(
            o.status.success(),
            "{name}: GPU and CPU differ: {}",
            text(&o)
        );
        for e in ["logodds", "ml", "map", "mean"] {
            let png = format!("{name}-{e}.png");
            let o = occmap(
                &d,
                &[
                    "render",
                    &format!("{name}-cpu.occ"),
                    "-o",
                    &png,
                    "--estimate",
                    e,
                    "--style",
                    "probability",
                ],
            );
            assert!(o.status.success(), "{name} {e}: {}", text(&o));
        }
    }
    assert!(occmap(&d, &["map", &small, "-o", "plain.occ"])
        .status
        .success());
    let o = occmap(
        &d,
        &["render", "plain.occ", "-o", "x.png", "--estimate", "ml"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--counts"),
        "{}",
        text(&o)
    );
    let o = occmap(
        &d,
        &[
            "render",
            "gauss-cpu.occ",
            "-o",
            "x.png",
            "--estimate",
            "map",
            "--prior-alpha",
            "-1",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn no_adapter_is_a_failure_that_says_how_to_install_lavapipe() {
    let d = tmp("noadapter");
    // No adapter has this name, so the GPU path finds none.
    let o = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .current_dir(&d)
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .args([
            "map",
            &scene("small.toml"),
            "--backend",
            "gpu",
            "-o",
            "x.occ",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("mesa-vulkan-drivers libvulkan1"), "{err}");
    // auto falls back to the CPU instead.
    let o = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .current_dir(&d)
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .args([
            "map",
            &scene("small.toml"),
            "--backend",
            "auto",
            "-o",
            "x.occ",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("backend cpu"));
}

#[test]
fn map_without_an_output_refuses_at_once() {
    let d = tmp("nooutput");
    let start = std::time::Instant::now();
    let log = format!("{}/tests/data/2d/intel.clf.bz2", env!("CARGO_MANIFEST_DIR"));
    let o = occmap(&d, &["map", &log, "--pose", "odom", "--skip-bad"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("writes nothing") && err.contains("-o FILE.occ"),
        "{err}"
    );
    // Before reading 13,631 scans.
    assert!(start.elapsed().as_secs_f64() < 1.0, "{:?}", start.elapsed());
    // --json alone is an output: the summary.
    let o = occmap(
        &d,
        &["map", &scene("small.toml"), "--backend", "cpu", "--json"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["map"]["known_cells"].as_u64().unwrap() > 1000);
}

#[test]
fn a_closed_pipe_ends_quietly() {
    use std::process::Stdio;
    let geb = format!(
        "{}/tests/data/octomap/geb079.bt",
        env!("CARGO_MANIFEST_DIR")
    );
    for _ in 0..4 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_occmap"))
            .args(["info", &geb])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes away before occmap writes (reading the tree
        // takes it a while), as `| head -0` does.
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.is_empty(), "{err}");
        #[cfg(unix)]
        {
            use std::os::unix::process::ExitStatusExt;
            assert!(
                o.status.success() || o.status.signal() == Some(13),
                "{:?}",
                o.status
            );
        }
    }
}

#[test]
fn help_lists_values_and_units() {
    let d = tmp("helptext");
    let o = occmap(&d, &["map", "--help"]);
    let h = String::from_utf8_lossy(&o.stdout);
    for want in [
        "- cpu:",
        "- per-scan:",
        "- per-ray:",
        "- x:",
        "- -z:",
        "[default: z]",
        "- graph-log:",
        "[default: 0.001]",
        "--p-hit <P>",
        "(0.5, 0.99966]",
        "--clamp-min <P>",
        "--clamp-max <P>",
        "--resolution <METRES>",
        "--max-range <METRES>",
        "- sensor:",
        "- world:",
        "[default: sensor]",
        "- odom:",
    ] {
        assert!(h.contains(want), "map --help lacks `{want}`:\n{h}");
    }
    let o = occmap(&d, &["--help"]);
    let h = String::from_utf8_lossy(&o.stdout);
    assert!(h.contains("50 m x 40 m"), "{h}");
    for line in h
        .lines()
        .filter(|l| l.trim_start().starts_with("export") || l.trim_start().starts_with("compare"))
    {
        assert!(
            line.split_whitespace().count() > 2,
            "empty description: `{line}`"
        );
    }
    let o = occmap(&d, &["compare", "--help"]);
    let h = String::from_utf8_lossy(&o.stdout);
    assert!(h.contains("--json") && h.contains("confusion"), "{h}");
    let o = occmap(&d, &["render", "--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("- ml:"));
}

#[test]
fn output_has_no_rust_debug_names_or_float_noise() {
    let d = tmp("truth");
    let o = occmap(
        &d,
        &[
            "map",
            &scene("small.toml"),
            "--backend",
            "cpu",
            "-o",
            "m.occ",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(&d, &["info", "m.occ"]);
    let t = text(&o);
    assert!(t.contains("m, 2D") && t.contains("cells each"), "{t}");
    for bad in ["Two", "Three", "Some(", "None"] {
        assert!(!t.contains(bad), "`{bad}` in {t}");
    }
    let o = occmap(&d, &["info", "m.occ", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in ["bounds_min", "bounds_max"] {
        for x in v[k].as_array().unwrap() {
            let s = x.to_string();
            assert!(s.len() < 12, "{k}: {s}");
        }
    }
    let o = occmap(&d, &["export", "m.occ", "m.pgm"]);
    assert!(o.status.success(), "{}", text(&o));
    let yaml = std::fs::read_to_string(d.join("m.yaml")).unwrap();
    let origin = yaml.lines().find(|l| l.starts_with("origin")).unwrap();
    assert!(origin.len() < 30, "{origin}");
    // One scan is "1 scan".
    std::fs::write(
        d.join("one.pcd"),
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 0 0\n",
    )
    .unwrap();
    let o = occmap(&d, &["map", "one.pcd", "--backend", "cpu", "-o", "one.occ"]);
    let t = text(&o);
    assert!(t.starts_with("1 scan, 1 ray "), "{t}");
}

#[test]
fn toml_errors_name_the_table_that_is_broken() {
    let d = tmp("toml");
    std::fs::write(
        d.join("t.toml"),
        "name = \"x\"\nseed = 3\n[laser\nbeams = 10\n",
    )
    .unwrap();
    let o = occmap(&d, &["map", "t.toml", "-o", "t.occ"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("t.toml:3: field `laser`"), "{err}");
}
