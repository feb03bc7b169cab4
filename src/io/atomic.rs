//! Writing outputs without ever leaving a half-written or clobbered file.
//!
//! What is at the output path decides how it is written:
//! - nothing, or a regular file: the bytes go to an unnamed temporary file
//!   in the same directory (`O_TMPFILE`, so a process killed mid-write leaves
//!   nothing behind; only once complete does it get a temporary name, for
//!   the instant before the rename), which is synced, given the replaced file's mode and
//!   owner, and renamed over the path: a reader sees the old file or the new
//!   one, never a mix;
//! - a symlink: its target is replaced the same way, the link stays;
//! - a character or block device (`/dev/null`, `/dev/full`, a disk): the
//!   bytes are written through to it, the node stays;
//! - a FIFO: written through when a reader has it open, refused (never
//!   waited on) when none has;
//! - a directory or a socket: refused.
//!
//! Every failure is an [`Error::Write`] naming the path.

use crate::error::{Error, Result};
use std::fs::{File, Metadata, OpenOptions};
use std::io::Write;
use std::os::unix::fs::{FileTypeExt, MetadataExt, OpenOptionsExt};
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};

/// Symlink hops followed before giving up (the kernel's own limit is 40).
const MAX_LINK_HOPS: usize = 40;

/// Writes `bytes` to `path` as the module documentation says.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, &mut |w| w.write_all(bytes))
}

/// What a file's content is made by: a function writing it (perhaps twice,
/// when the first temporary file cannot be linked and a named one is used).
pub type Content<'a> = &'a mut dyn FnMut(&mut dyn Write) -> std::io::Result<()>;

/// As [`write_atomic`], with the content written by `content` instead of
/// held in memory (a large map is encoded straight into the file).
pub fn write_atomic_with(path: &Path, bytes: Content) -> Result<()> {
    let target = follow_links(path)?;
    match std::fs::metadata(&target) {
        Ok(m) => {
            let t = m.file_type();
            if t.is_file() {
                replace(path, &target, bytes, Some(&m))
            } else if t.is_char_device() || t.is_block_device() {
                write_through(path, &target, bytes, false)
            } else if t.is_fifo() {
                write_through(path, &target, bytes, true)
            } else if t.is_dir() {
                Err(Error::write(path, "it is a directory"))
            } else if t.is_socket() {
                Err(Error::write(
                    path,
                    "it is a socket (outputs are files, devices or FIFOs)",
                ))
            } else {
                Err(Error::write(path, "it is not a file, device or FIFO"))
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => replace(path, &target, bytes, None),
        Err(e) => Err(Error::write(path, e)),
    }
}

/// The path a chain of symlinks at `path` ends at (`path` itself when it is
/// no link). A dangling link gives its (missing) target, which is created.
fn follow_links(path: &Path) -> Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINK_HOPS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&p).map_err(|e| Error::write(path, e))?;
                p = match p.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(Error::write(
        path,
        format!("more than {MAX_LINK_HOPS} symlinks to follow (a loop?)"),
    ))
}

/// Writes into an existing device or FIFO, leaving the node as it is.
fn write_through(path: &Path, target: &Path, bytes: Content, fifo: bool) -> Result<()> {
    let mut opts = OpenOptions::new();
    opts.write(true);
    if fifo {
        // Opening a FIFO for writing blocks until a reader comes; with
        // O_NONBLOCK it fails at once (ENXIO) when there is none.
        opts.custom_flags(libc::O_NONBLOCK);
    }
    let mut f = opts.open(target).map_err(|e| {
        if fifo && e.raw_os_error() == Some(libc::ENXIO) {
            Error::write(path, "it is a FIFO and no process is reading it")
        } else {
            Error::write(path, e)
        }
    })?;
    if fifo {
        // Back to blocking writes, so a slow reader gets every byte.
        let fd = f.as_raw_fd();
        // SAFETY: fcntl on a descriptor this function owns.
        unsafe {
            let flags = libc::fcntl(fd, libc::F_GETFL);
            libc::fcntl(fd, libc::F_SETFL, flags & !libc::O_NONBLOCK);
        }
    }
    bytes(&mut f)
        .and_then(|_| f.flush())
        .map_err(|e| Error::write(path, e))
}

/// Replaces the regular file `target` (or creates it) atomically.
fn replace(path: &Path, target: &Path, bytes: Content, old: Option<&Metadata>) -> Result<()> {
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = target
        .file_name()
        .ok_or_else(|| Error::write(path, "not a file path"))?
        .to_string_lossy()
        .into_owned();
    if !dir.exists() {
        std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
    }
    remove_stale_temps(dir, &name);
    let tmp = dir.join(temp_name(&name, std::process::id()));
    let result = match File::options()
        .write(true)
        .custom_flags(libc::O_TMPFILE)
        .mode(0o666)
        .open(dir)
    {
        // An unnamed file: it only gets a name (the temporary one, for the
        // instant before the rename) once it is complete.
        Ok(mut f) => fill(&mut f, bytes, old)
            .and_then(|_| link_unnamed(&f, &tmp))
            .or_else(|_| write_named(&tmp, bytes, old)),
        // A file system without O_TMPFILE: a named temporary file.
        Err(_) => write_named(&tmp, bytes, old),
    }
    .and_then(|_| std::fs::rename(&tmp, target));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::write(path, e));
    }
    // Make the rename itself durable; a directory that cannot be synced
    // (some network file systems) still has the file.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// `.NAME.PID.tmp`: hidden, and naming the process that writes it.
fn temp_name(name: &str, pid: u32) -> String {
    format!(".{name}.{pid}.tmp")
}

/// Writes, gives the replaced file's owner and mode, syncs.
fn fill(f: &mut File, bytes: Content, old: Option<&Metadata>) -> std::io::Result<()> {
    bytes(&mut WriteBehind {
        file: f,
        written: 0,
        flushed: 0,
    })?;
    if let Some(m) = old {
        // The owner first: chown clears set-id bits, chmod puts them back.
        // Only root may give a file away; anyone else keeps their own.
        let fd = f.as_raw_fd();
        // SAFETY: fchown on a descriptor this function borrows.
        if unsafe { libc::fchown(fd, m.uid(), m.gid()) } != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::EPERM) {
                return Err(e);
            }
        }
        use std::os::unix::fs::PermissionsExt;
        f.set_permissions(std::fs::Permissions::from_mode(m.mode() & 0o7777))?;
    }
    f.sync_all()
}

/// Bytes written before the disk is asked to start on them.
const WRITE_BEHIND: u64 = 8 << 20;

/// A file being filled that starts writing each few MB to disk as they come
/// (`sync_file_range`), so the sync at the end waits for the last few only.
struct WriteBehind<'a> {
    file: &'a mut File,
    written: u64,
    flushed: u64,
}

impl Write for WriteBehind<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.written += n as u64;
        if self.written - self.flushed >= WRITE_BEHIND {
            #[cfg(target_os = "linux")]
            // SAFETY: sync_file_range on a descriptor this writer borrows;
            // it only starts writeback of bytes already written. A failure
            // is harmless: the sync at the end writes them anyway.
            unsafe {
                libc::sync_file_range(
                    self.file.as_raw_fd(),
                    self.flushed as i64,
                    (self.written - self.flushed) as i64,
                    libc::SYNC_FILE_RANGE_WRITE,
                );
            }
            self.flushed = self.written;
        }
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// Gives an `O_TMPFILE` file the name `tmp` (through /proc, which needs no
/// privilege, unlike `AT_EMPTY_PATH`).
fn link_unnamed(f: &File, tmp: &Path) -> std::io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let from = CString::new(format!("/proc/self/fd/{}", f.as_raw_fd()))?;
    let to = CString::new(tmp.as_os_str().as_bytes())?;
    // SAFETY: both are NUL-terminated C strings that outlive the call.
    let rc = unsafe {
        libc::linkat(
            libc::AT_FDCWD,
            from.as_ptr(),
            libc::AT_FDCWD,
            to.as_ptr(),
            libc::AT_SYMLINK_FOLLOW,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

fn write_named(tmp: &Path, bytes: Content, old: Option<&Metadata>) -> std::io::Result<()> {
    let _ = std::fs::remove_file(tmp);
    let mut f = File::options()
        .write(true)
        .create_new(true)
        .mode(0o666)
        .open(tmp)?;
    fill(&mut f, bytes, old)
}

/// Removes `.NAME.PID.tmp` files beside the output whose process is gone
/// (left by a writer killed in the instant between naming and renaming, or
/// on a file system without `O_TMPFILE`). A live writer's file is kept.
fn remove_stale_temps(dir: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let prefix = format!(".{name}.");
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(pid) = file
            .to_str()
            .and_then(|f| f.strip_prefix(&prefix))
            .and_then(|f| f.strip_suffix(".tmp"))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_parse_back() {
        let dir = std::env::temp_dir().join(format!("occmap-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A pid above the kernel's pid_max (2^22) is never alive.
        let stale = dir.join(temp_name("m.occ", 4_999_999));
        let live = dir.join(temp_name("m.occ", 1));
        std::fs::write(&stale, b"x").unwrap();
        std::fs::write(&live, b"x").unwrap();
        remove_stale_temps(&dir, "m.occ");
        assert!(!stale.exists());
        assert!(live.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
