//! Reading and writing files. Every writer goes through [`write_atomic`].

pub mod bt;
pub mod carmen;
pub mod depth;
pub mod graph;
pub mod header;
pub mod npy;
pub mod occ;
pub mod ot;
pub mod pcd;
pub mod pcd_write;
pub mod pgm;
pub mod ply;
pub mod pose;
pub mod voxels;

use crate::error::{Error, Result};
use crate::map::Map;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to a temporary file beside `path`, syncs it, then renames it
/// over `path`, so a reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.exists() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let name = path
        .file_name()
        .ok_or_else(|| Error::input(path, 0, "", "not a file path"))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// Reads a map file of any supported format, told apart by its content (the
/// magic bytes), not by its extension.
pub fn read_map(path: &Path) -> Result<Map> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if occ::is_occ(&bytes) {
        return occ::decode_occ(&bytes, path);
    }
    if bt::is_bt(&bytes) {
        return bt::decode_bt(&bytes, path)?.to_map(path);
    }
    if ot::is_ot(&bytes) {
        return ot::decode_ot(&bytes, path)?.to_map(path);
    }
    Err(Error::input(
        path,
        0,
        "format",
        "unknown map format (supported: occmap .occ, OctoMap .bt and .ot)",
    ))
}

/// Up to `n` bytes from the start of a file, decompressed when it is bzip2:
/// enough to tell its format without reading (or decompressing) all of it.
/// A stream that fails to decompress gives what came out before the failure.
pub fn read_prefix(path: &Path, n: usize) -> Result<Vec<u8>> {
    use std::io::Read;
    let mut raw = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(n as u64).read_to_end(&mut raw))
        .map_err(|e| Error::io(path, e))?;
    if !is_bzip2(&raw) {
        return Ok(raw);
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    let _ = bzip2::read::MultiBzDecoder::new(std::io::BufReader::new(file))
        .take(n as u64)
        .read_to_end(&mut out);
    Ok(out)
}

/// The bzip2 stream magic, `BZh` and a block size digit.
fn is_bzip2(bytes: &[u8]) -> bool {
    bytes.len() >= 4 && bytes.starts_with(b"BZh") && (b'1'..=b'9').contains(&bytes[3])
}

/// Reads a file's bytes, decompressing bzip2 (told by its magic, not its
/// name) transparently. A corrupt stream is an input error that says how
/// far decompression got.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if !is_bzip2(&bytes) {
        return Ok(bytes);
    }
    use std::io::Read;
    let mut out = Vec::new();
    let mut dec = bzip2::read::MultiBzDecoder::new(&bytes[..]);
    match dec.read_to_end(&mut out) {
        Ok(_) => Ok(out),
        Err(e) => Err(Error::input(
            path,
            0,
            "bzip2",
            format!(
                "corrupt .bz2 stream ({e}) after {} decompressed bytes; the compressed file is {} bytes",
                out.len(),
                bytes.len()
            ),
        )),
    }
}

/// Reads a text input file (bzip2 decompressed). A file that is not UTF-8
/// text (or holds NUL bytes) is an input error giving the first bad byte's offset.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = read_bytes(path)?;
    let bad = match std::str::from_utf8(&bytes) {
        Ok(s) => s.bytes().position(|b| b == 0),
        Err(e) => Some(e.valid_up_to()),
    };
    if let Some(offset) = bad {
        let line = bytes[..offset].iter().filter(|&&b| b == b'\n').count() + 1;
        let reason = format!("binary file passed as text (not UTF-8 text at byte offset {offset})");
        return Err(Error::input(path, line, "", reason));
    }
    String::from_utf8(bytes).map_err(|e| Error::input(path, 0, "", e.to_string()))
}
