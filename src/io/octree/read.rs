//! Reading an OctoMap tree file: the header, then the nodes depth first.
//! [`Walk`] holds the checks both formats make on the node data (truncation,
//! the node count against the `size` field, bytes after the tree); a format
//! reads each node's record and says how many nodes it has counted.

use super::TREE_DEPTH;
use crate::error::{Error, Result};
use crate::io::header::HeaderLines;
use std::path::Path;

/// The header's facts, and where the node data starts.
pub(crate) struct Header {
    /// The tree type (`OcTree`).
    pub(crate) id: String,
    /// The `size` field: every node of the tree.
    pub(crate) size: u64,
    /// The `res` field (metres).
    pub(crate) res: f64,
    /// First byte of the node data.
    pub(crate) data_start: usize,
}

/// Parses the header the way OctoMap's `readHeader` does: keyword lines
/// `id`, `size`, `res` in any order, `#` comments, until `data`. `first` is
/// the first line (`.bt` and `.ot` differ only there), `ext` names the kind.
pub(crate) fn header(bytes: &[u8], path: &Path, first: &str, ext: &str) -> Result<Header> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let mut lines = HeaderLines::new(bytes);
    let (mut id, mut size, mut res) = (None, None, None);
    loop {
        let Some(l) = lines.next_line() else {
            return Err(err(
                lines.number(),
                "data",
                format!(
                    "header ends at byte {} without a `data` line",
                    lines.offset()
                ),
            ));
        };
        let line_no = l.number;
        let Ok(line) = std::str::from_utf8(l.bytes) else {
            return Err(err(
                line_no,
                "",
                format!(
                    "header line at byte {} is not text (a binary file, or the header is cut off)",
                    l.start
                ),
            ));
        };
        let line = line.trim();
        if line_no == 1 {
            if !line.starts_with(first) {
                return Err(err(
                    1,
                    "",
                    format!("not an OctoMap {ext} file (first line must start with `{first}`)"),
                ));
            }
            continue;
        }
        let mut t = line.split_whitespace();
        match t.next() {
            None => {}
            Some(c) if c.starts_with('#') => {}
            Some("data") => break,
            Some("id") => id = t.next().map(str::to_string),
            Some("size") => {
                let v = t.next().unwrap_or("");
                size = Some(
                    v.parse::<u64>()
                        .map_err(|_| err(line_no, "size", format!("`{v}` is not a node count")))?,
                );
            }
            Some("res") => {
                let v = t.next().unwrap_or("");
                let r = v.parse::<f64>().ok().filter(|r| r.is_finite() && *r > 0.0);
                res = Some(r.ok_or_else(|| {
                    err(
                        line_no,
                        "res",
                        format!("`{v}` is not a resolution (finite metres > 0)"),
                    )
                })?);
            }
            // OctoMap warns about unknown keywords and goes on.
            Some(_) => {}
        }
    }
    let id = id.ok_or_else(|| err(0, "id", "header has no `id` line".into()))?;
    if id != "OcTree" {
        return Err(err(
            0,
            "id",
            format!("tree type `{id}` is not supported (only `OcTree` {ext} files)"),
        ));
    }
    let size = size.ok_or_else(|| err(0, "size", "header has no `size` line".into()))?;
    let res = res.ok_or_else(|| err(0, "res", "header has no `res` line".into()))?;
    Ok(Header {
        id,
        size,
        res,
        data_start: lines.offset(),
    })
}

/// A cursor over the node data, counting nodes against the `size` field.
pub(crate) struct Walk<'a> {
    bytes: &'a [u8],
    path: &'a Path,
    /// Next byte to read.
    pos: usize,
    /// The `size` field.
    size: u64,
    /// Nodes counted so far (a format counts a node when it first knows of it).
    pub(crate) nodes: u64,
}

impl<'a> Walk<'a> {
    /// The node data of a file whose header is `h`.
    pub(crate) fn new(bytes: &'a [u8], path: &'a Path, h: &Header) -> Self {
        Walk {
            bytes,
            path,
            pos: h.data_start,
            size: h.size,
            nodes: 0,
        }
    }

    fn err(&self, field: &str, reason: String) -> Error {
        Error::input(self.path, 0, field, reason)
    }

    /// The next node's record of `len` bytes, and the byte it starts at.
    pub(crate) fn record(&mut self, len: usize) -> Result<(usize, &'a [u8])> {
        let at = self.pos;
        if at + len > self.bytes.len() {
            return Err(self.err(
                "data",
                format!(
                    "tree data is truncated at byte {at} after {} of {} nodes \
                     (the size field or the file is wrong)",
                    self.nodes, self.size
                ),
            ));
        }
        self.pos += len;
        Ok((at, &self.bytes[at..at + len]))
    }

    /// Counts `n` more nodes, found reading the node at byte `node_at`: more
    /// than the `size` field says is an error.
    pub(crate) fn count(&mut self, n: u64, node_at: usize) -> Result<()> {
        self.nodes += n;
        if self.nodes > self.size {
            return Err(self.err(
                "size",
                format!(
                    "the tree holds more nodes than its size field ({}) says \
                     (reading node at byte {node_at})",
                    self.size
                ),
            ));
        }
        Ok(())
    }

    /// An error about the node at byte `node_at`.
    pub(crate) fn bad_node(&self, node_at: usize, reason: &str) -> Error {
        self.err("data", format!("node at byte {node_at} {reason}"))
    }

    /// After the last node: the count must be the `size` field's, and no
    /// bytes may follow.
    pub(crate) fn finish(self) -> Result<u64> {
        let (pos, size) = (self.pos, self.size);
        if self.nodes != size {
            return Err(self.err(
                "size",
                format!(
                    "size field says {size} nodes but the tree data holds {}",
                    self.nodes
                ),
            ));
        }
        if pos != self.bytes.len() {
            return Err(self.err(
                "data",
                format!(
                    "{} unexpected bytes at byte {pos} after the tree's {size} nodes \
                     (the size field or the file is wrong)",
                    self.bytes.len() - pos
                ),
            ));
        }
        Ok(self.nodes)
    }
}

/// The key of child `i` of the node at `key`, `depth`.
pub(crate) fn child_key(key: [u32; 3], depth: u32, i: u32) -> [u32; 3] {
    let half = 1u32 << (TREE_DEPTH - depth - 1);
    [
        key[0] + (i & 1) * half,
        key[1] + ((i >> 1) & 1) * half,
        key[2] + ((i >> 2) & 1) * half,
    ]
}
