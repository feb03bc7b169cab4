//! GPU faults are clear errors (exit status 1), never a hang or a panic;
//! with `--backend auto` they are a fallback to the CPU that is said out
//! loud. Each fault is forced for real through `OCCMAP_GPU_FAULT` (see
//! `occmap::engine::FAULT_VAR`): a device that cannot be created, a lost
//! device, buffers the device cannot allocate, a wgpu validation error.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn scene() -> String {
    format!("{}/scenes/small.toml", env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-gpufault-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `occmap map` on the small scene with `env`; fails the test if it
/// runs past a minute (a hang). Returns (exit status, stdout + stderr).
fn map_with(backend: &str, env: &[(&str, &str)]) -> (i32, String) {
    let d = tmp(backend);
    let out = d.join("out.txt");
    let file = std::fs::File::create(&out).unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_occmap"));
    c.args(["map", &scene(), "--backend", backend, "-o"])
        .arg(d.join("m.occ"))
        .stdout(file.try_clone().unwrap())
        .stderr(file)
        .stdin(Stdio::null());
    for (k, v) in env {
        c.env(k, v);
    }
    let mut child = c.spawn().unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("occmap hung with {env:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(!text.contains("panicked"), "{env:?}: {text}");
    (status.code().unwrap_or(-1), text)
}

#[test]
fn gpu_faults_are_clear_errors() {
    for (fault, want) in [
        ("create", "could not open GPU"),
        ("lost", "was lost"),
        ("oom", "GPU limit"),
        ("validation", "validation error"),
    ] {
        let (code, text) = map_with("gpu", &[("OCCMAP_GPU_FAULT", fault)]);
        assert_eq!(code, 1, "{fault}: {text}");
        assert!(text.contains(want), "{fault}: {text}");
        assert!(
            text.lines().count() <= 12,
            "{fault}: a message, not a dump: {text}"
        );
    }
    // No adapter at all: the install hint.
    let (code, text) = map_with("gpu", &[("WGPU_ADAPTER_NAME", "no-such-adapter")]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("lavapipe"), "{text}");
}

#[test]
fn auto_falls_back_to_the_cpu_and_says_so() {
    // The CPU map, for comparison.
    let (code, cpu) = map_with("cpu", &[]);
    assert_eq!(code, 0, "{cpu}");
    for (fault, want) in [
        ("create", "could not open GPU"),
        ("lost", "was lost"),
        ("validation", "validation error"),
    ] {
        let (code, text) = map_with("auto", &[("OCCMAP_GPU_FAULT", fault)]);
        assert_eq!(code, 0, "{fault}: {text}");
        assert!(
            text.contains(want) && text.contains("falls back to the CPU"),
            "{fault}: {text}"
        );
        assert!(text.contains("backend cpu"), "{fault}: {text}");
    }
    // Buffers the device cannot hold, met before anything is in the map:
    // auto maps on the CPU and says why.
    let (code, text) = map_with("auto", &[("OCCMAP_GPU_FAULT", "oom")]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("GPU limit") && text.contains("falls back to the CPU"),
        "{text}"
    );
    assert!(text.contains("backend cpu"), "{text}");
    // A misspelt fault is bad input, not a GPU failure to fall back from.
    let (code, text) = map_with("auto", &[("OCCMAP_GPU_FAULT", "bogus")]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("OCCMAP_GPU_FAULT"), "{text}");
}
