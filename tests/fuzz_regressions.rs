//! Fuzzing on the stable toolchain: a seeded mutation driver (bit flips,
//! byte and token replacement with awkward values, insertion, deletion,
//! duplication, splicing) over a kept corpus in `fuzz/corpus/TARGET/`, one
//! target per reader (CARMEN, `.graph`, the `.graph` text log, `.bt`, PCD,
//! PLY, depth + pose + intrinsics, scene TOML, `.occ`, ROS 2 bags, one CDR
//! message) and one for the
//! command line's flags. Each input is read the way `occmap map` (or
//! `info` for maps) reads it, and mapped on the CPU: a panic, or an exit
//! status other than 0, 1 or 2 for the flags, is a crash. A crash is saved
//! to the corpus (`crash-HASH`) and so becomes a regression test here.
//!
//! `cargo test --test fuzz_regressions` runs every corpus file and a few
//! hundred mutations per target (seconds); `scripts/fuzz.sh TARGET SECONDS`
//! (`make fuzz`) runs the `fuzz` test below for as long as asked and prints
//! executions and crashes per target.

use occmap::input::{self, InputFormat, InputOptions};
use occmap::job;
use occmap::{Backend, MapConfig, Mapper};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const TARGETS: &[&str] = &[
    "carmen", "graph", "graphlog", "bt", "pcd", "ply", "depth", "scene", "occ", "flags", "bag",
    "cdr",
];

/// Small limits, so that a declared size cannot make the driver allocate
/// gigabytes (they are what the inputs are checked against).
fn fuzz_limits() {
    occmap::limits::set_override(Some(occmap::limits::Limits {
        max_beams: 10_000,
        max_points: 1_000_000,
        max_decompressed_bytes: 64 << 20,
        max_cells: 1 << 24,
    }));
}

fn corpus_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target)
}

fn corpus(target: &str) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(corpus_dir(target))
        .unwrap_or_else(|e| panic!("fuzz/corpus/{target}: {e}"))
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    assert!(!v.is_empty(), "fuzz/corpus/{target} is empty");
    v
}

/// A scratch directory for one driver thread.
fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-fuzz-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Maps what a reader gave, on the CPU, as `occmap map` does (rays checked,
/// bad readings skipped), capped so one input stays fast.
fn map_loaded(loaded: input::Loaded, three: bool) {
    let config = MapConfig {
        resolution: 0.1,
        max_range: 10.0,
        dims: if three {
            occmap::Dims::Three
        } else {
            occmap::Dims::Two
        },
        ..MapConfig::default()
    };
    let mut runner = job::Runner::new(Mapper::new(config, Backend::Cpu).unwrap(), None);
    let (mut rays, mut skipped) = (0, Vec::new());
    for m in loaded.measurements.iter().take(8) {
        if let Ok(scan) = m.to_scan(runner.config()) {
            rays += scan.rays.len();
            if rays > 200_000 {
                break;
            }
        }
        // A bad reading is skipped; the mapper may not fail on one it took.
        runner
            .insert_checked(m, std::path::Path::new("fuzz input"), true, &mut skipped)
            .expect("mapping checked rays fails");
    }
    let run = runner.finish().expect("finishing a CPU map fails");
    let _ = run.map.summary();
}

/// One execution of `target` on `input`. Errors are fine; panics are not.
fn exec(target: &str, input: &[u8], dir: &Path) {
    let read = |ext: &str, format: InputFormat, three: bool| {
        let path = dir.join(format!("input.{ext}"));
        std::fs::write(&path, input).unwrap();
        let opts = InputOptions {
            format: Some(format),
            skip_bad: input.first().is_some_and(|b| b & 1 == 1),
            reach: Some(input::pose_reach(&MapConfig::default())),
            ..Default::default()
        };
        if let Ok(l) = input::load_input(&path, &opts) {
            map_loaded(l, three);
        }
    };
    match target {
        "carmen" => read("log", InputFormat::Carmen, false),
        "graph" => read("graph", InputFormat::Graph, true),
        "graphlog" => read("log", InputFormat::GraphLog, true),
        "pcd" => read("pcd", InputFormat::Pcd, true),
        "ply" => read("ply", InputFormat::Ply, true),
        "scene" => {
            let path = dir.join("input.toml");
            std::fs::write(&path, input).unwrap();
            let Ok(text) = occmap::io::read_text(&path) else {
                return;
            };
            let Ok(scene) = occmap::sim::Scene::parse(&text, &path) else {
                return;
            };
            // Simulate only scenes small enough to stay fast.
            let t = &scene.trajectory;
            let scans = t.length() / t.step;
            if scans.is_finite() && scans * scene.laser.beams as f64 <= 50_000.0 {
                read("toml", InputFormat::Scene, false);
            }
        }
        "bt" | "occ" => {
            let path = dir.join(format!("input.{target}"));
            std::fs::write(&path, input).unwrap();
            if let Ok(map) = occmap::io::read_map(&path) {
                let _ = map.summary();
                let _ = occmap::io::pgm::to_map_server(&map, 0);
                let _ = occmap::io::occ::encode_occ(&map);
            }
        }
        "depth" => {
            // Intrinsics, pose and PNG, separated by `\0--\0`.
            let parts: Vec<&[u8]> = split(input, b"\0--\0");
            let frames = dir.join("frames");
            let _ = std::fs::remove_dir_all(&frames);
            std::fs::create_dir_all(&frames).unwrap();
            let part = |i: usize| parts.get(i).copied().unwrap_or(&[]);
            std::fs::write(frames.join("camera-intrinsics.txt"), part(0)).unwrap();
            std::fs::write(frames.join("frame-000000.pose.txt"), part(1)).unwrap();
            std::fs::write(frames.join("frame-000000.depth.png"), part(2)).unwrap();
            let opts = InputOptions {
                skip_bad: input.len() % 2 == 1,
                ..Default::default()
            };
            if let Ok(l) = input::load_input(&frames, &opts) {
                map_loaded(l, true);
            }
        }
        "flags" => flags(input, dir),
        // A ROS 2 bag (MCAP or SQLite3, told by its bytes), its one sensor
        // topic mapped with tf.
        "bag" => read("mcap", InputFormat::Bag, true),
        // One CDR message: the first byte picks the type, the rest is the
        // serialized message.
        "cdr" => {
            let types = occmap::io::bag::DECODED_TYPES;
            if let Some((&pick, data)) = input.split_first() {
                let ty = types[pick as usize % types.len()];
                if let Ok(Some(m)) = occmap::io::bag::decode_at_identity(ty, data) {
                    map_loaded(
                        input::Loaded {
                            measurements: vec![m],
                            ..Default::default()
                        },
                        ty != occmap::io::bag::LASER_SCAN,
                    );
                }
            }
        }
        t => panic!("unknown fuzz target {t}"),
    }
}

fn split<'a>(b: &'a [u8], sep: &[u8]) -> Vec<&'a [u8]> {
    let mut out = Vec::new();
    let mut start = 0;
    let mut i = 0;
    while i + sep.len() <= b.len() {
        if &b[i..i + sep.len()] == sep {
            out.push(&b[start..i]);
            i += sep.len();
            start = i;
        } else {
            i += 1;
        }
    }
    out.push(&b[start..]);
    out
}

/// The flags target: one argument per line; `@LOG` and `@OCC` stand for a
/// small log and map, `@OUT` for an output path. The binary must exit 0, 1
/// or 2 within a minute, without a panic.
fn flags(input: &[u8], dir: &Path) {
    let log = dir.join("flags.log");
    if !log.exists() {
        let ranges = vec!["3.5"; 180].join(" ");
        std::fs::write(
            &log,
            format!("FLASER 180 {ranges} 1 2 0 1 2 0 1.0 host 1.0\n"),
        )
        .unwrap();
    }
    let occ = dir.join("flags.occ");
    if !occ.exists() {
        let mut m = occmap::Map::new(MapConfig::default());
        m.set([0, 0, 0], 100);
        occmap::io::occ::write_occ(&m, &occ).unwrap();
    }
    let text = String::from_utf8_lossy(input);
    let args: Vec<String> = text
        .lines()
        .take(40)
        .map(|a| {
            a.replace("@LOG", log.to_str().unwrap())
                .replace("@OCC", occ.to_str().unwrap())
                .replace("@OUT", dir.join("out").to_str().unwrap())
        })
        .filter(|a| !a.contains('\0'))
        .collect();
    // Not the slow ones (the default job maps a whole floor, `bench` and
    // `one-d` run for seconds); `map` on the CPU (lavapipe is slow).
    let sub = args.first().map(String::as_str).unwrap_or("");
    if sub.is_empty() || sub.starts_with('-') || ["bench", "one-d"].contains(&sub) {
        return;
    }
    let backend: &[&str] = if sub == "map" {
        &["--backend=cpu"]
    } else {
        &[]
    };
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args(&args)
        .args(backend)
        .current_dir(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .stdin(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("occmap {args:?} ran for a minute");
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let mut err = String::new();
    use std::io::Read;
    let _ = child.stderr.take().unwrap().read_to_string(&mut err);
    let code = status.code();
    assert!(
        matches!(code, Some(0..=2)) && !err.contains("panicked"),
        "occmap {args:?} exited {code:?}: {err}"
    );
}

/// A small deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Values that break readers: extremes, non-numbers, separators, flags.
const TOKENS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "1e200",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999",
    "2147483648",
    "-2147483649",
    "0x10",
    "",
    " ",
    "\t",
    "\r\n",
    "\n",
    "#",
    "\u{feff}",
    "\x1b[2J",
    "\u{0}",
    "é",
    "FLASER",
    "ROBOTLASER1",
    "NODE",
    "DATA",
    "ascii",
    "binary",
    "binary_compressed",
    "end_header",
    "element",
    "property",
    "float",
    "double",
    "uchar",
    "list",
    "POINTS",
    "WIDTH",
    "HEIGHT",
    "[[wall]]",
    "[laser]",
    "=",
    "[",
    "]",
    "\"",
    "--resolution",
    "--max-range",
    "--batch-scans",
    "--policy",
    "per-ray",
    "--model",
    "gaussian",
    "sonar",
    "--skip-bad",
    "--format",
    "--slice",
    "z=1e300",
    "--depth-scale",
    "1e300",
    "--png",
    "@OUT",
    "@LOG",
    "@OCC",
    "map",
    "render",
    "export",
    "info",
    "compare",
    "simulate",
    "--json",
    "-o",
    "--bt",
    "--counts",
    "--sigma",
];

fn mutate(rng: &mut Rng, seed: &[u8], others: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = b.len();
        match rng.below(9) {
            0 if len > 0 => {
                let i = rng.below(len);
                b[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                b[i] = [0u8, 0xff, 0x7f, 0x80, b'\n', b' ', b'-', b'9'][rng.below(8)];
            }
            2 => {
                let i = rng.below(len + 1);
                let n = 1 + rng.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                b.splice(i..i, bytes);
            }
            3 if len > 0 => {
                let i = rng.below(len);
                let n = (1 + rng.below(64)).min(len - i);
                b.drain(i..i + n);
            }
            4 if len > 0 => {
                let i = rng.below(len);
                let n = (1 + rng.below(256)).min(len - i);
                let copy = b[i..i + n].to_vec();
                let at = rng.below(len + 1);
                b.splice(at..at, copy);
            }
            5 => {
                // Replace a whitespace-separated token (text formats).
                let starts: Vec<usize> = (0..len)
                    .filter(|&i| i == 0 || b[i - 1].is_ascii_whitespace())
                    .filter(|&i| !b[i].is_ascii_whitespace())
                    .collect();
                if !starts.is_empty() {
                    let s = starts[rng.below(starts.len())];
                    let e = (s..len)
                        .find(|&i| b[i].is_ascii_whitespace())
                        .unwrap_or(len);
                    let t = TOKENS[rng.below(TOKENS.len())].as_bytes().to_vec();
                    b.splice(s..e, t);
                }
            }
            6 if len >= 4 => {
                // An awkward 32-bit value over four bytes (binary formats).
                let i = rng.below(len - 3);
                let v: u32 = [
                    0,
                    1,
                    3,
                    0x7fff_ffff,
                    0x8000_0000,
                    0xffff_ffff,
                    1 << 20,
                    1 << 30,
                ][rng.below(8)];
                b[i..i + 4].copy_from_slice(&v.to_le_bytes());
            }
            7 if !others.is_empty() => {
                // Splice: this input's head with another's tail.
                let o = &others[rng.below(others.len())].1;
                let cut = rng.below(len + 1);
                let from = rng.below(o.len() + 1);
                b.truncate(cut);
                b.extend_from_slice(&o[from..]);
            }
            _ => {
                let i = rng.below(len + 1);
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes().to_vec();
                b.splice(i..i, t);
            }
        }
    }
    b.truncate(1 << 20);
    b
}

/// What a run found.
#[derive(Default)]
struct Report {
    execs: u64,
    crashes: Vec<(String, String)>,
    slowest: Duration,
}

/// Runs each corpus input, then mutations until `budget` has passed or
/// `max_execs` are done. Crashes are saved to the corpus when `save`.
fn drive(target: &str, seed: u64, budget: Duration, max_execs: u64, save: bool) -> Report {
    fuzz_limits();
    let seeds = corpus(target);
    let dir = scratch(target);
    let mut rng = Rng(seed | 1);
    let mut report = Report::default();
    let start = Instant::now();
    // The input being run, for the watchdog to save if one never returns.
    let current = Arc::new(Mutex::new((Vec::<u8>::new(), Instant::now())));
    let watch = current.clone();
    let hang_dir = corpus_dir(target);
    let t = target.to_string();
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let finished = done.clone();
    std::thread::spawn(move || loop {
        std::thread::sleep(Duration::from_secs(5));
        if finished.load(std::sync::atomic::Ordering::Relaxed) {
            return;
        }
        let (input, since) = watch.lock().unwrap().clone();
        if since.elapsed() > Duration::from_secs(120) {
            let name = format!("crash-hang-{:016x}", fxhash(&input));
            let _ = std::fs::write(hang_dir.join(&name), &input);
            eprintln!("fuzz {t}: an input ran for 2 minutes: saved as {name}");
            std::process::exit(3);
        }
    });
    let mut i = 0u64;
    while i < seeds.len() as u64 || (start.elapsed() < budget && report.execs < max_execs) {
        let (name, input) = if (i as usize) < seeds.len() {
            seeds[i as usize].clone()
        } else {
            let s = &seeds[rng.below(seeds.len())].1;
            (format!("mutation {i}"), mutate(&mut rng, s, &seeds))
        };
        i += 1;
        *current.lock().unwrap() = (input.clone(), Instant::now());
        let t0 = Instant::now();
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| exec(target, &input, &dir)));
        report.slowest = report.slowest.max(t0.elapsed());
        report.execs += 1;
        if let Err(p) = r {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            let file = format!("crash-{:016x}", fxhash(&input));
            if save {
                let _ = std::fs::write(corpus_dir(target).join(&file), &input);
            }
            report.crashes.push((format!("{name} -> {file}"), msg));
        }
    }
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = std::fs::remove_dir_all(&dir);
    report
}

fn fxhash(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf2_9ce4_8422_2325, |h, &x| {
        (h ^ x as u64).wrapping_mul(0x100_0000_01b3)
    })
}

/// The regression run: every kept input (crashes found earlier included)
/// and a few hundred mutations per target must run without a crash.
#[test]
fn corpus_and_mutations_never_crash() {
    // Silence the panic messages of crashes being collected; they are
    // reported below with their inputs.
    let mut failures = Vec::new();
    for target in TARGETS {
        let execs = if *target == "flags" { 60 } else { 300 };
        let r = drive(target, 12, Duration::from_secs(3), execs, false);
        eprintln!(
            "fuzz {target}: {} executions, {} crashes, slowest {:?}",
            r.execs,
            r.crashes.len(),
            r.slowest
        );
        for (what, msg) in r.crashes {
            failures.push(format!("{target}: {what}: {msg}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The long run: `FUZZ_TARGET` (or `all`) for `FUZZ_SECONDS` each, seeded
/// by `FUZZ_SEED`; crashes are saved to the corpus. `scripts/fuzz.sh`.
#[test]
#[ignore = "long: run by scripts/fuzz.sh"]
fn fuzz() {
    let target = std::env::var("FUZZ_TARGET").unwrap_or_else(|_| "all".into());
    let secs: u64 = std::env::var("FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let seed: u64 = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
        });
    let targets: Vec<&str> = if target == "all" {
        TARGETS.to_vec()
    } else {
        vec![TARGETS
            .iter()
            .copied()
            .find(|t| *t == target)
            .unwrap_or_else(|| panic!("unknown target {target}; one of {TARGETS:?} or all"))]
    };
    let mut total_crashes = 0;
    for t in targets {
        let r = drive(t, seed, Duration::from_secs(secs), u64::MAX, true);
        println!(
            "fuzz {t}: {} executions in {secs} s, {} crashes, slowest input {:?} (seed {seed})",
            r.execs,
            r.crashes.len(),
            r.slowest
        );
        for (what, msg) in &r.crashes {
            println!("  {what}: {}", msg.lines().next().unwrap_or(""));
        }
        total_crashes += r.crashes.len();
    }
    assert_eq!(total_crashes, 0, "crashes were saved to fuzz/corpus/");
}

/// Writes the seed corpus from small real-format inputs (run once; the
/// files are kept in the repository).
#[test]
#[ignore = "writes fuzz/corpus seeds: make fuzz-seeds"]
fn write_seed_corpus() {
    use glam::{DQuat, DVec3};
    let put = |t: &str, name: &str, b: &[u8]| {
        std::fs::create_dir_all(corpus_dir(t)).unwrap();
        std::fs::write(corpus_dir(t).join(name), b).unwrap();
    };
    let ranges = (0..180)
        .map(|i| format!("{:.2}", 1.0 + (i % 17) as f64 * 0.3))
        .collect::<Vec<_>>()
        .join(" ");
    let flaser = format!("FLASER 180 {ranges} 1.5 2.5 0.3 1.5 2.5 0.3 1.0 host 1.0\n");
    let robot = "ROBOTLASER1 0 -1.57 3.14 0.785 30 0.1 0 5 1.0 2.0 31 3.5 0.2 0 1 2 0.5 1 2 0.5 0 0 0.5 0.5 0 1.0 host 1.0\n";
    put("carmen", "flaser.log", flaser.as_bytes());
    put(
        "carmen",
        "robotlaser.log",
        format!("# occmap range_min 0.1\n{robot}ODOM 1 2 3 0 0 0 1 h 1\n").as_bytes(),
    );
    let mut z = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::fast());
    std::io::Write::write_all(&mut z, flaser.as_bytes()).unwrap();
    put("carmen", "flaser.log.bz2", &z.finish().unwrap());

    let cloud = occmap::sensor::PointCloud {
        points: vec![DVec3::new(1.0, 0.5, 0.2), DVec3::new(2.0, -1.0, 0.0)],
        sensor_origin: DVec3::ZERO,
        translation: DVec3::new(0.5, 0.0, 1.0),
        rotation: DQuat::from_rotation_z(0.3),
    };
    put(
        "graph",
        "two.graph",
        &occmap::io::graph::encode_graph(&[cloud.clone(), cloud]).unwrap(),
    );
    put(
        "graphlog",
        "scan.log",
        b"# comment\nNODE 0.5 0 1 0 0 0.3\n1 0.5 0.2\n2 -1 0\nNODE 1 1 1 0.1 0.2 0.3\n3 3 3\n",
    );

    let mut map = occmap::Map::new(MapConfig::new_3d(0.1));
    for i in 0..40 {
        map.set([i % 9, i / 9, i % 3], if i % 4 == 0 { 800 } else { -400 });
    }
    put("bt", "small.bt", &occmap::io::bt::encode_bt(&map).unwrap());
    put("occ", "small3d.occ", &occmap::io::occ::encode_occ(&map));
    let mut map2 = occmap::Map::new(MapConfig {
        counts: true,
        ..MapConfig::default()
    });
    map2.set([3, -4, 0], 300);
    map2.set_counts([3, -4, 0], 2, 1);
    put("occ", "counts2d.occ", &occmap::io::occ::encode_occ(&map2));

    put("pcd", "ascii.pcd", b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n1 0 0\n0 2 0.5\nnan nan nan\n");
    let mut bin = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0.5 0 1 1 0 0 0\nPOINTS 2\nDATA binary\n".to_vec();
    for v in [1.0f32, 0.0, 0.0, 0.0, 2.0, 0.5] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    put("pcd", "binary.pcd", &bin);
    put("ply", "ascii.ply", b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 0 0\n0 2 0.5\n");
    let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nend_header\n".to_vec();
    for v in [1.0f64, 0.0, 0.0, 0.0, 2.0, 0.5] {
        ply.extend_from_slice(&v.to_le_bytes());
    }
    put("ply", "binary.ply", &ply);

    let mut png = Vec::new();
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(8, 6, |x, y| {
        image::Luma([if (x + y) % 5 == 0 {
            0
        } else {
            1000 + 100 * x as u16
        }])
    });
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let mut depth = b"4 0 4\n0 4 3\n0 0 1\n\0--\0".to_vec();
    depth.extend_from_slice(b"1 0 0 0.5\n0 1 0 0\n0 0 1 1\n0 0 0 1\n\0--\0");
    depth.extend_from_slice(&png);
    put("depth", "frame", &depth);

    let scene =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small.toml")).unwrap();
    put("scene", "small.toml", &scene);

    put("flags", "map", b"map\n@LOG\n--resolution\n0.1\n-o\n@OUT\n");
    put(
        "flags",
        "render",
        b"render\n@OCC\n-o\n@OUT\n--style\nprobability\n",
    );
    put("flags", "export", b"export\n@OCC\n@OUT.pgm\n");
    put("flags", "info", b"info\n@OCC\n--json\n");
    put(
        "flags",
        "per-ray",
        b"map\n@LOG\n--policy\nper-ray\n--model\ngaussian\n--sigma\n0.1\n--counts\n--png\n@OUT\n",
    );
}

/// The seeds are valid inputs, so mutations start deep inside each reader.
#[test]
fn seeds_are_valid_inputs() {
    fuzz_limits();
    let dir = scratch("seeds");
    for target in TARGETS {
        for (name, input) in corpus(target) {
            if name.starts_with("crash-") {
                continue;
            }
            let ok = match *target {
                "bt" | "occ" => {
                    let p = dir.join(format!("seed.{target}"));
                    std::fs::write(&p, &input).unwrap();
                    occmap::io::read_map(&p)
                        .map(|_| ())
                        .map_err(|e| e.to_string())
                }
                "scene" => {
                    let p = dir.join("seed.toml");
                    std::fs::write(&p, &input).unwrap();
                    occmap::sim::Scene::load(&p)
                        .map(|_| ())
                        .map_err(|e| e.to_string())
                }
                "flags" => Ok(()),
                "cdr" => {
                    let types = occmap::io::bag::DECODED_TYPES;
                    let (&pick, data) = input.split_first().expect("a cdr seed");
                    occmap::io::bag::decode_at_identity(types[pick as usize % types.len()], data)
                        .map(|_| ())
                }
                "bag" => {
                    let p = dir.join("seed.mcap");
                    std::fs::write(&p, &input).unwrap();
                    let opts = InputOptions {
                        format: Some(InputFormat::Bag),
                        ..Default::default()
                    };
                    input::load_input(&p, &opts)
                        .map(|l| assert!(!l.measurements.is_empty(), "bag/{name}"))
                        .map_err(|e| e.to_string())
                }
                "depth" => {
                    exec("depth", &input, &dir);
                    input::load_input(&dir.join("frames"), &InputOptions::default())
                        .map(|l| assert!(!l.measurements.is_empty(), "{name}"))
                        .map_err(|e| e.to_string())
                }
                t => {
                    let (ext, format) = match t {
                        "carmen" => ("log", InputFormat::Carmen),
                        "graph" => ("graph", InputFormat::Graph),
                        "graphlog" => ("log", InputFormat::GraphLog),
                        "pcd" => ("pcd", InputFormat::Pcd),
                        _ => ("ply", InputFormat::Ply),
                    };
                    let p = dir.join(format!("seed.{ext}"));
                    std::fs::write(&p, &input).unwrap();
                    let opts = InputOptions {
                        format: Some(format),
                        ..Default::default()
                    };
                    input::load_input(&p, &opts)
                        .map(|l| assert!(!l.measurements.is_empty(), "{t}/{name}"))
                        .map_err(|e| e.to_string())
                }
            };
            assert!(ok.is_ok(), "seed {target}/{name}: {}", ok.unwrap_err());
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
