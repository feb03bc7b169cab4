//! Bounded memory: a bzip2 log is decompressed as it is parsed, never held
//! whole, and a stream that decompresses past the limit is an input error,
//! not an allocation abort.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-mem-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A bzip2 CARMEN log of about `mb` MB of text: odometry lines (skipped by
/// the reader) with a FLASER line every 10,000 lines.
fn bz2_log(path: &Path, mb: usize) {
    let f = std::fs::File::create(path).unwrap();
    let mut z = bzip2::write::BzEncoder::new(f, bzip2::Compression::fast());
    let ranges = vec!["3.5"; 180].join(" ");
    let laser = format!("FLASER 180 {ranges} 1 2 0 1 2 0 1.0 host 1.0\n");
    let odom = "ODOM 1.000000 2.000000 0.000000 0.000000 0.000000 0.000000 1.0 host 1.0\n";
    let mut written = 0;
    let mut i = 0;
    while written < mb << 20 {
        let line = if i % 10_000 == 0 {
            laser.as_str()
        } else {
            odom
        };
        z.write_all(line.as_bytes()).unwrap();
        written += line.len();
        i += 1;
    }
    z.finish().unwrap();
}

/// Runs occmap and returns (exit status, peak resident memory in bytes, stderr).
fn run_measured(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> (i32, u64, String) {
    let err = dir.join("stderr.txt");
    let mut c = Command::new(env!("CARGO_BIN_EXE_occmap"));
    c.current_dir(dir)
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&err).unwrap());
    for (k, v) in env {
        c.env(k, v);
    }
    // Reaped by wait4 below, which Child::wait cannot replace (no rusage).
    #[allow(clippy::zombie_processes)]
    let child = c.spawn().unwrap();
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid; wait4 fills it for this child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    // wait4 gives this child's own peak RSS (RUSAGE_CHILDREN would mix in
    // the other tests' children).
    let rc = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(rc, pid, "wait4: {}", std::io::Error::last_os_error());
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    (
        code,
        usage.ru_maxrss as u64 * 1024,
        std::fs::read_to_string(err).unwrap(),
    )
}

#[test]
fn a_bzip2_log_is_streamed_in_bounded_memory() {
    let d = tmp("stream");
    let log = d.join("big.log.bz2");
    bz2_log(&log, 24);
    let (code, rss, err) = run_measured(
        &d,
        &["map", "big.log.bz2", "--backend", "cpu", "--json"],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    // Held whole, the 24 MB text alone would take 24 MB (it took 4x the
    // log's size before); streamed, the process stays far below.
    eprintln!("peak RSS {} MB for a 24 MB log", rss >> 20);
    assert!(rss < 16 << 20, "peak RSS {} MB", rss >> 20);

    // Past the decompression limit: an input error naming the limit.
    let env = [("OCCMAP_MAX_DECOMPRESSED_BYTES", "1M")];
    let (code, _, err) = run_measured(
        &d,
        &["map", "big.log.bz2", "--backend", "cpu", "--json"],
        &env,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("big.log.bz2") && err.contains("OCCMAP_MAX_DECOMPRESSED_BYTES"),
        "{err}"
    );
    // A malformed limit is refused, not ignored.
    let env = [("OCCMAP_MAX_DECOMPRESSED_BYTES", "lots")];
    let (code, _, err) = run_measured(
        &d,
        &["map", "big.log.bz2", "--backend", "cpu", "--json"],
        &env,
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("OCCMAP_MAX_DECOMPRESSED_BYTES"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn the_beam_limit_is_configurable() {
    let d = tmp("beams");
    let ranges = vec!["3.5"; 180].join(" ");
    std::fs::write(
        d.join("l.log"),
        format!("FLASER 180 {ranges} 1 2 0 1 2 0 1.0 host 1.0\n"),
    )
    .unwrap();
    let (code, _, err) = run_measured(
        &d,
        &["map", "l.log", "--backend", "cpu", "--json"],
        &[("OCCMAP_MAX_BEAMS", "100")],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("l.log:1") && err.contains("OCCMAP_MAX_BEAMS") && err.contains("100"),
        "{err}"
    );
    let (code, _, err) = run_measured(&d, &["map", "l.log", "--backend", "cpu", "--json"], &[]);
    assert_eq!(code, 0, "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}
