//! Outputs keep the kind of what they replace: device nodes and FIFOs are
//! written through, symlinks keep pointing where they did (their target is
//! replaced), a replaced file keeps its mode and owner, what cannot be
//! written is a clear error with exit status 1, and no temporary file is
//! ever left beside the output, not even by a process killed mid-write.

mod common;

use common::cli::{occmap, text};
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn tmp(name: &str) -> PathBuf {
    common::cli::tmp("writes", name)
}

fn scene() -> String {
    format!("{}/scenes/small.toml", env!("CARGO_MANIFEST_DIR"))
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    if !root {
        eprintln!("SKIPPED: this check needs root (mknod / chown); run the tests as root");
    }
    root
}

/// Every `.NAME.PID.tmp` (or other `.tmp`) file in `dir`.
fn temp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

/// The bytes `occmap map` writes for the small scene, through a plain file.
fn reference_occ(d: &Path) -> Vec<u8> {
    let o = occmap(d, &["map", &scene(), "--backend", "cpu", "-o", "ref.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::read(d.join("ref.occ")).unwrap()
}

fn mknod_null(path: &Path) {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let c = CString::new(path.as_os_str().as_bytes()).unwrap();
    // SAFETY: a NUL-terminated path; (1, 3) is /dev/null's device number.
    let rc = unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) };
    assert_eq!(rc, 0, "mknod: {}", std::io::Error::last_os_error());
}

#[test]
fn device_nodes_are_written_through_by_every_writer() {
    if !is_root() {
        return;
    }
    let d = tmp("devices");
    let n = d.join("n");
    mknod_null(&n);
    let log = d.join("small.log");
    let o = occmap(&d, &["simulate", &scene(), "-o", "small.log"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = occmap(&d, &["map", "small.log", "--backend", "cpu", "-o", "m.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    let scene = scene();
    let runs: Vec<Vec<&str>> = vec![
        vec!["map", "small.log", "--backend", "cpu", "-o", "n"],
        vec!["map", "small.log", "--backend", "cpu", "--png", "n"],
        vec!["map", "small.log", "--backend", "cpu", "--bt", "n"],
        vec!["render", "m.occ", "-o", "n"],
        vec!["simulate", &scene, "-o", "n"],
    ];
    for args in &runs {
        let o = occmap(&d, args);
        assert!(o.status.success(), "{args:?}: {}", text(&o));
        let m = std::fs::symlink_metadata(&n).unwrap();
        assert!(m.file_type().is_char_device(), "{args:?} replaced the node");
        assert_eq!(m.rdev(), libc::makedev(1, 3));
    }
    // /dev/null itself stays a device.
    let before = std::fs::metadata("/dev/null").unwrap();
    let o = occmap(
        &d,
        &["map", "small.log", "--backend", "cpu", "-o", "/dev/null"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let after = std::fs::metadata("/dev/null").unwrap();
    assert!(after.file_type().is_char_device());
    assert_eq!((before.ino(), before.rdev()), (after.ino(), after.rdev()));
    assert!(log.exists());
    assert!(temp_files(&d).is_empty(), "{:?}", temp_files(&d));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_full_device_is_a_write_error_with_exit_status_1() {
    if !Path::new("/dev/full").exists() {
        panic!("/dev/full is missing: the write-failure path cannot be tested");
    }
    let d = tmp("full");
    let o = occmap(
        &d,
        &["map", &scene(), "--backend", "cpu", "-o", "/dev/full"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("cannot write /dev/full") && t.contains("No space left"),
        "{t}"
    );
    assert!(std::fs::metadata("/dev/full")
        .unwrap()
        .file_type()
        .is_char_device());
    // A directory in the way: exit 1, named.
    std::fs::create_dir(d.join("dir.occ")).unwrap();
    let o = occmap(&d, &["map", &scene(), "--backend", "cpu", "-o", "dir.occ"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("dir.occ: it is a directory"),
        "{}",
        text(&o)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn fifos_are_written_through_or_refused_without_waiting() {
    let d = tmp("fifo");
    let want = reference_occ(&d);
    let fifo = d.join("pipe");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);

    // No reader: refused at once (a hang would trip the test's timeout).
    let start = std::time::Instant::now();
    let o = occmap(&d, &["map", &scene(), "--backend", "cpu", "-o", "pipe"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("no process is reading it"),
        "{}",
        text(&o)
    );
    assert!(start.elapsed() < Duration::from_secs(30));

    // A reader: it gets the same bytes as a plain file, the FIFO stays.
    let path = fifo.clone();
    let reader = std::thread::spawn(move || std::fs::read(path).unwrap());
    std::thread::sleep(Duration::from_millis(300));
    let o = occmap(&d, &["map", &scene(), "--backend", "cpu", "-o", "pipe"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(reader.join().unwrap(), want);
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn symlinks_keep_pointing_and_their_target_is_replaced() {
    let d = tmp("symlink");
    let want = reference_occ(&d);
    std::fs::create_dir(d.join("real")).unwrap();
    std::fs::write(d.join("real/target.occ"), b"old").unwrap();
    std::os::unix::fs::symlink("real/target.occ", d.join("link.occ")).unwrap();
    // A chain of two links, and a dangling one (its target is created).
    std::os::unix::fs::symlink("link.occ", d.join("link2.occ")).unwrap();
    std::os::unix::fs::symlink("real/new.occ", d.join("dangling.occ")).unwrap();
    for (link, target) in [
        ("link2.occ", "real/target.occ"),
        ("dangling.occ", "real/new.occ"),
    ] {
        let o = occmap(&d, &["map", &scene(), "--backend", "cpu", "-o", link]);
        assert!(o.status.success(), "{}", text(&o));
        let m = std::fs::symlink_metadata(d.join(link)).unwrap();
        assert!(m.file_type().is_symlink(), "{link} was replaced by a file");
        assert_eq!(std::fs::read(d.join(target)).unwrap(), want, "{target}");
    }
    assert!(std::fs::symlink_metadata(d.join("link.occ"))
        .unwrap()
        .file_type()
        .is_symlink());
    // A loop is refused, not followed forever.
    std::os::unix::fs::symlink("loop-b", d.join("loop-a")).unwrap();
    std::os::unix::fs::symlink("loop-a", d.join("loop-b")).unwrap();
    let o = occmap(&d, &["map", &scene(), "--backend", "cpu", "-o", "loop-a"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("symlinks"), "{}", text(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_replaced_file_keeps_its_mode_and_owner() {
    let d = tmp("mode");
    let out = d.join("m.occ");
    std::fs::write(&out, b"old").unwrap();
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o640)).unwrap();
    let root = is_root();
    if root {
        std::os::unix::fs::chown(&out, Some(1234), Some(4321)).unwrap();
    }
    let o = occmap(&d, &["map", &scene(), "--backend", "cpu", "-o", "m.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    let m = std::fs::metadata(&out).unwrap();
    assert_eq!(m.mode() & 0o7777, 0o640);
    if root {
        assert_eq!((m.uid(), m.gid()), (1234, 4321));
    }
    assert_ne!(std::fs::read(&out).unwrap(), b"old");
    // A new file gets the usual mode (0666 less the umask), not 0600.
    let o = occmap(&d, &["map", &scene(), "--backend", "cpu", "-o", "new.occ"]);
    assert!(o.status.success(), "{}", text(&o));
    let mode = std::fs::metadata(d.join("new.occ")).unwrap().mode() & 0o777;
    // SAFETY: umask has no preconditions; it is set back at once.
    let mask = unsafe {
        let m = libc::umask(0o022);
        libc::umask(m);
        m
    };
    assert_eq!(mode, 0o666 & !(mask as u32));
    std::fs::remove_dir_all(&d).unwrap();
}

/// The child half of the SIGKILL test: rewrites one file in a loop until killed.
#[test]
#[ignore = "run by killed_writers_leave_no_temporary_files"]
fn writer_child() {
    let Some(path) = std::env::var_os("OCCMAP_TEST_WRITER") else {
        return;
    };
    let bytes = vec![7u8; 8 << 20];
    loop {
        occmap::io::write_atomic(Path::new(&path), &bytes).unwrap();
    }
}

#[test]
fn killed_writers_leave_no_temporary_files() {
    let d = tmp("sigkill");
    let out = d.join("out.occ");
    for i in 0..15u64 {
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args(["writer_child", "--exact", "--ignored", "--test-threads=1"])
            .env("OCCMAP_TEST_WRITER", &out)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Killed at different points of its write loop.
        std::thread::sleep(Duration::from_millis(150 + 37 * i));
        child.kill().unwrap();
        child.wait().unwrap();
        // The file is unnamed while it is written; it has its temporary
        // name only for the instant between being complete and the
        // rename, so a kill there leaves a whole file (which the next
        // write removes, tested below), never a partial one.
        for t in temp_files(&d) {
            let len = std::fs::metadata(d.join(&t)).unwrap().len();
            assert_eq!(len, 8 << 20, "kill {i}: a partial temporary file {t}");
            std::fs::remove_file(d.join(&t)).unwrap();
        }
    }
    assert!(out.exists(), "the writer never finished a write");
    // A stale temp file of a dead process (as an older occmap left) is
    // removed by the next write beside it; one of a live process is kept.
    let stale = d.join(".out.occ.4999999.tmp");
    let live = d.join(".out.occ.1.tmp"); // pid 1 is always alive
    std::fs::write(&stale, b"x").unwrap();
    std::fs::write(&live, b"x").unwrap();
    occmap::io::write_atomic(&out, b"new").unwrap();
    assert!(!stale.exists());
    assert!(live.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

/// A FLASER line: 180 beams of `r` metres at pose (x, y, 0).
fn flaser(x: f64, r: f64) -> String {
    let ranges = vec![format!("{r}"); 180].join(" ");
    format!("FLASER 180 {ranges} {x} 0 0 {x} 0 0 1.0 host 1.0\n")
}

#[test]
fn a_failing_bt_leaves_no_file_and_exits_1() {
    let d = tmp("bt-fails");
    // 2 km from the origin: beyond OctoMap's ±32768 cells at 5 cm.
    std::fs::write(d.join("far.log"), flaser(2000.0, 3.0)).unwrap();
    let o = occmap(
        &d,
        &[
            "map",
            "far.log",
            "--backend",
            "cpu",
            "-o",
            "m.occ",
            "--bt",
            "m.bt",
            "--png",
            "m.png",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("cannot write m.bt"), "{}", text(&o));
    assert!(text(&o).contains("OctoMap's key range"), "{}", text(&o));
    for f in ["m.occ", "m.bt", "m.png"] {
        assert!(!d.join(f).exists(), "{f} was written");
    }
    std::fs::remove_dir_all(&d).unwrap();
}
