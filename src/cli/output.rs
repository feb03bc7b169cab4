//! Printing machine-readable output.

use occmap::{Error, Result};
use std::fs::{File, OpenOptions};
use std::os::unix::fs::{FileTypeExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

pub fn json_err(e: serde_json::Error) -> Error {
    Error::Invalid {
        what: "json",
        reason: e.to_string(),
    }
}

pub fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).unwrap_or_else(|e| e.to_string())
    );
}

/// What a `map` output file holds, chosen by its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapOutput {
    /// occmap's own lossless map.
    Occ,
    /// OctoMap's binary tree.
    Bt,
    /// OctoMap's full tree.
    Ot,
    /// A picture.
    Png,
}

impl MapOutput {
    fn of(ext: &str) -> Option<MapOutput> {
        Some(match ext {
            "occ" => MapOutput::Occ,
            "bt" => MapOutput::Bt,
            "ot" => MapOutput::Ot,
            "png" => MapOutput::Png,
            _ => return None,
        })
    }
}

/// The kind of output `path`, given with `flag`, is by its extension: one
/// of `allowed` (without one: the first, the flag's own), or an error
/// saying which extensions the flag takes.
pub fn output_kind(flag: &str, path: &Path, allowed: &[MapOutput]) -> Result<MapOutput> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    // No extension (a device, a FIFO, a plain name): the flag's own format.
    if ext.is_empty() {
        return Ok(allowed[0]);
    }
    match MapOutput::of(&ext).filter(|k| allowed.contains(k)) {
        Some(k) => Ok(k),
        None => {
            let names: Vec<String> = allowed
                .iter()
                .map(|k| format!(".{}", format!("{k:?}").to_ascii_lowercase()))
                .collect();
            Err(Error::Invalid {
                what: "output",
                reason: format!(
                    "{flag} {}: the extension picks the format, and {flag} writes {} \
                     (`occmap export` writes the others)",
                    path.display(),
                    names.join(", ")
                ),
            })
        }
    }
}

/// Checks, before any input is read, that every output can be written:
/// not an input, not named twice, not a directory or socket, its folder
/// there (made when `mkdir`) and writable, a FIFO with a reader. Returns
/// the FIFOs opened to check them, to be held open until they are written
/// (closing them would end their readers' input).
pub fn check_outputs(outputs: &[&Path], inputs: &[PathBuf], mkdir: bool) -> Result<Vec<File>> {
    let mut held = Vec::new();
    for (i, out) in outputs.iter().enumerate() {
        if outputs[..i].iter().any(|o| same_file(o, out)) {
            return Err(refused(out, "it is named as two outputs"));
        }
        if let Some(input) = inputs.iter().find(|p| same_file(p, out)) {
            return Err(refused(
                out,
                &format!(
                    "it is also an input ({}): it would be overwritten",
                    input.display()
                ),
            ));
        }
        match std::fs::metadata(out) {
            Ok(m) if m.is_dir() => return Err(Error::write(out, "it is a directory")),
            Ok(m) if m.file_type().is_socket() => return Err(Error::write(out, "it is a socket")),
            Ok(m) if m.file_type().is_fifo() => {
                // No reader: ENXIO at once, never a wait.
                match OpenOptions::new()
                    .write(true)
                    .custom_flags(libc::O_NONBLOCK)
                    .open(out)
                {
                    Ok(f) => held.push(f),
                    Err(e) if e.raw_os_error() == Some(libc::ENXIO) => {
                        return Err(Error::write(
                            out,
                            "it is a FIFO and no process is reading it",
                        ))
                    }
                    Err(e) => return Err(Error::write(out, e)),
                }
            }
            Ok(m) if m.file_type().is_char_device() || m.file_type().is_block_device() => {
                OpenOptions::new()
                    .write(true)
                    .open(out)
                    .map_err(|e| Error::write(out, e))?;
            }
            _ => check_folder(out, mkdir)?,
        }
    }
    Ok(held)
}

/// The folder of a file to be made is there (or made, when `mkdir`) and a
/// file can be made in it.
fn check_folder(out: &Path, mkdir: bool) -> Result<()> {
    let target = std::fs::canonicalize(out).unwrap_or_else(|_| out.to_path_buf());
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.exists() {
        if !mkdir {
            return Err(refused(
                out,
                &format!(
                    "its folder {} does not exist (--mkdir makes it)",
                    dir.display()
                ),
            ));
        }
        std::fs::create_dir_all(&dir).map_err(|e| Error::write(&dir, e))?;
    }
    if !dir.is_dir() {
        return Err(Error::write(
            out,
            format!("{} is not a folder", dir.display()),
        ));
    }
    // A file made and removed at once: the folder takes new files.
    let probe = dir.join(format!(".occmap-probe.{}", std::process::id()));
    match OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Error::write(out, describe(&e))),
    }
}

fn describe(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::PermissionDenied => "its folder is not writable".into(),
        _ => format!("no file can be made in its folder ({})", e.kind()),
    }
}

fn refused(out: &Path, why: &str) -> Error {
    Error::Invalid {
        what: "output",
        reason: format!("{}: {why}", out.display()),
    }
}

/// True when `a` and `b` name one file (the same inode), or, for names not
/// there yet, the same path.
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => a == b,
    }
}
