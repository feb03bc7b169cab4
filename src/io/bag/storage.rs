//! The two rosbag2 storages, read message by message in log order: MCAP
//! (Foxglove's streaming reader: a chunk at a time, CRCs checked) and
//! SQLite3 (`.db3`, rows streamed by rusqlite). A bag directory (rosbag2's
//! `metadata.yaml` beside its files) is its storage files in order.

use super::message::{RawMessage, Topics};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Which storage a file is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// MCAP (rosbag2's default since Iron).
    Mcap,
    /// SQLite3 (`.db3`).
    Sqlite,
}

/// The MCAP magic at the start of every MCAP file.
pub const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";

/// The storage a file's first bytes say it is.
pub fn kind_of_bytes(head: &[u8]) -> Option<Kind> {
    if head.starts_with(MCAP_MAGIC) {
        Some(Kind::Mcap)
    } else if head.starts_with(SQLITE_MAGIC) {
        Some(Kind::Sqlite)
    } else {
        None
    }
}

/// The storage files of a bag: the file itself, or a bag directory's
/// `.mcap` / `.db3` files in rosbag2's order (`NAME_0`, `NAME_1`, ...:
/// by the number before the extension, then by name).
pub fn files_of(path: &Path) -> Result<Vec<(PathBuf, Kind)>> {
    if !path.is_dir() {
        let head = crate::io::read_prefix(path, 16)?;
        let kind = kind_of_bytes(&head).ok_or_else(|| {
            Error::input(
                path,
                0,
                "format",
                "not a ROS 2 bag: neither MCAP nor SQLite3 (rosbag2 .db3)",
            )
        })?;
        return Ok(vec![(path.to_path_buf(), kind)]);
    }
    let mut files = Vec::new();
    for e in std::fs::read_dir(path).map_err(|e| Error::io(path, e))? {
        let p = e.map_err(|e| Error::io(path, e))?.path();
        let ext = p
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        let kind = match ext.as_deref() {
            Some("mcap") => Kind::Mcap,
            Some("db3") => Kind::Sqlite,
            _ => continue,
        };
        files.push((p, kind));
    }
    let number = |p: &Path| -> u64 {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let digits: String = stem
            .chars()
            .rev()
            .take_while(char::is_ascii_digit)
            .collect();
        digits
            .chars()
            .rev()
            .collect::<String>()
            .parse()
            .unwrap_or(0)
    };
    files.sort_by(|a, b| number(&a.0).cmp(&number(&b.0)).then(a.0.cmp(&b.0)));
    if files.is_empty() {
        return Err(Error::input(
            path,
            0,
            "",
            "a bag directory holds .mcap or .db3 files; this one has none",
        ));
    }
    Ok(files)
}

/// Reads every message of the bag at `path` in log order (file by file),
/// handing those `wanted` says yes to (by topic and type) to `f`. Every topic is
/// counted, wanted or not. An error of `f` ends the read.
pub fn read(
    path: &Path,
    wanted: &dyn Fn(&str, &str) -> bool,
    f: &mut dyn FnMut(&RawMessage) -> Result<()>,
) -> Result<Topics> {
    let mut topics = Topics::new();
    for (file, kind) in files_of(path)? {
        match kind {
            Kind::Mcap => super::mcap_read::read(&file, wanted, &mut topics, f)?,
            Kind::Sqlite => super::sqlite::read(&file, wanted, &mut topics, f)?,
        }
    }
    Ok(topics)
}
