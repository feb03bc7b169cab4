//! Reading and writing files. Every writer goes through [`write_atomic`].

pub mod bt;
pub mod carmen;
pub mod depth;
pub mod graph;
pub mod header;
pub mod npy;
pub mod occ;
pub mod pcd;
pub mod pgm;
pub mod ply;
pub mod pose;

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
    Err(Error::input(
        path,
        0,
        "format",
        "unknown map format (supported: occmap .occ, OctoMap .bt)",
    ))
}
