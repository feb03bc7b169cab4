//! Inputs that can be read only once — `-`, `/dev/stdin` on a pipe, a FIFO,
//! a bzip2 stream through a pipe — map every scan, with and without
//! `--format`: the same map, bit for bit, as the file itself.

mod common;

use common::cli::{occmap, text};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const LOG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/2d/intel.gfs.log");

/// `occmap ARGS` in `dir` with `bytes` written to its standard input
/// through a pipe (by `cat`, as a shell would).
fn occmap_piped(dir: &Path, args: &[&str], input: &Path) -> Output {
    let mut cat = Command::new("cat")
        .arg(input)
        .stdout(Stdio::piped())
        .spawn()
        .expect("run cat");
    let out = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .current_dir(dir)
        .args(args)
        .stdin(cat.stdout.take().unwrap())
        .output()
        .expect("run occmap");
    cat.wait().unwrap();
    out
}

/// `occmap map INPUT -o OUT` (and `extra`), which must succeed.
fn map_ok(dir: &Path, o: &Output, what: &str) {
    assert!(o.status.success(), "{what}: {}", text(o));
    // Every scan of the log reached the map: the summary counts them.
    assert!(text(o).contains("910 scans"), "{what}: {}", text(o));
    let _ = dir;
}

fn assert_same(dir: &Path, a: &str, b: &str) {
    let o = occmap(dir, &["compare", "--exact", a, b]);
    assert!(o.status.success(), "{a} vs {b}: {}", text(&o));
}

fn mkfifo(p: &Path) {
    let s = Command::new("mkfifo").arg(p).status().expect("mkfifo");
    assert!(s.success());
}

/// Writes `bytes` into the FIFO `p` from a thread (the open blocks until a
/// reader opens it).
fn feed_fifo(p: PathBuf, bytes: Vec<u8>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut f = std::fs::OpenOptions::new().write(true).open(&p).unwrap();
        // The reader may stop early on an error: a broken pipe is its report.
        let _ = f.write_all(&bytes);
    })
}

#[test]
fn a_log_through_a_pipe_or_fifo_maps_as_the_file_does() {
    let dir = common::cli::tmp("pipes", "log");
    let o = occmap(&dir, &["map", LOG, "-o", "file.occ"]);
    map_ok(&dir, &o, "the file");
    // `-`, detected and with --format; /dev/stdin, detected and with --format.
    for (i, args) in [
        vec!["-"],
        vec!["-", "--format", "carmen"],
        vec!["/dev/stdin"],
        vec!["/dev/stdin", "--format", "carmen"],
    ]
    .into_iter()
    .enumerate()
    {
        let out = format!("pipe{i}.occ");
        let mut a = vec!["map"];
        a.extend(&args);
        a.extend(["-o", &out]);
        let o = occmap_piped(&dir, &a, Path::new(LOG));
        map_ok(&dir, &o, &format!("{args:?}"));
        assert_same(&dir, "file.occ", &out);
    }
    // A FIFO, detected and with --format.
    for (i, format) in [None, Some("carmen")].into_iter().enumerate() {
        let fifo = dir.join(format!("log{i}.fifo"));
        mkfifo(&fifo);
        let writer = feed_fifo(fifo.clone(), std::fs::read(LOG).unwrap());
        let out = format!("fifo{i}.occ");
        let mut a = vec!["map", fifo.to_str().unwrap(), "-o", &out];
        if let Some(f) = format {
            a.extend(["--format", f]);
        }
        let o = occmap(&dir, &a);
        writer.join().unwrap();
        map_ok(&dir, &o, &format!("FIFO {format:?}"));
        assert_same(&dir, "file.occ", &out);
    }
}

#[test]
fn a_bzip2_log_through_a_pipe_maps_as_the_file_does() {
    let dir = common::cli::tmp("pipes", "bz2");
    let mut enc = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::fast());
    enc.write_all(&std::fs::read(LOG).unwrap()).unwrap();
    let bz = dir.join("intel.gfs.log.bz2");
    std::fs::write(&bz, enc.finish().unwrap()).unwrap();
    let o = occmap(&dir, &["map", "intel.gfs.log.bz2", "-o", "file.occ"]);
    map_ok(&dir, &o, "the .bz2 file");
    let o = occmap_piped(&dir, &["map", "-", "-o", "pipe.occ"], &bz);
    map_ok(&dir, &o, "the .bz2 through a pipe");
    assert_same(&dir, "file.occ", "pipe.occ");
}

#[test]
fn a_pipe_named_twice_is_refused_not_mapped_empty() {
    let dir = common::cli::tmp("pipes", "twice");
    let o = occmap_piped(&dir, &["map", "-", "-", "-o", "x.occ"], Path::new(LOG));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("read only once"), "{}", text(&o));
    assert!(!dir.join("x.occ").exists());
}
