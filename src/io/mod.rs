//! Reading and writing files. Every writer goes through [`write_atomic`].

mod atomic;
pub mod bag;
pub mod bt;
pub mod carmen;
pub mod depth;
pub mod graph;
pub(crate) mod header;
pub mod npy;
pub mod occ;
mod octree;
pub mod ot;
pub mod pcd;
pub mod pcd_write;
pub mod pgm;
pub mod ply;
pub mod pose;
pub mod stream;
pub mod voxels;

use crate::error::{Error, Result};
use crate::limits::Limit;
use crate::map::Map;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

pub use atomic::{write_atomic, write_atomic_with};

/// Reads a map file of any supported format, told apart by its content (the
/// magic bytes), not by its extension.
/// A directory is a tile store ([`crate::tiles`]): its tiles are
/// read, checked and joined.
pub fn read_map(path: &Path) -> Result<Map> {
    if path.is_dir() {
        return crate::tiles::load_store(path, None);
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_map(&bytes, path)
}

/// A map from the bytes of a map file (any format [`read_map`] reads);
/// `path` names the file in errors. For readers that must know which bytes
/// they decoded (`occmap view` checksums them to tell versions apart).
pub fn decode_map(bytes: &[u8], path: &Path) -> Result<Map> {
    if occ::is_occ(bytes) {
        return occ::decode_occ(bytes, path);
    }
    if bt::is_bt(bytes) {
        return bt::decode_bt(bytes, path)?.to_map(path);
    }
    if ot::is_ot(bytes) {
        return ot::decode_ot(bytes, path)?.to_map(path);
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
/// One that fails before giving anything is an error.
pub fn read_prefix(path: &Path, n: usize) -> Result<Vec<u8>> {
    if stream::is_stream(path) {
        return stream::prefix(path, n, decoding)?.map_err(|e| read_error(path, 0, 0, e));
    }
    let mut out = Vec::new();
    match open(path)?.take(n as u64).read_to_end(&mut out) {
        Err(e) if out.is_empty() => Err(read_error(path, 0, 0, e)),
        _ => Ok(out),
    }
}

/// The bzip2 stream magic, `BZh` and a block size digit.
fn is_bzip2(bytes: &[u8]) -> bool {
    bytes.len() >= 4 && bytes.starts_with(b"BZh") && (b'1'..=b'9').contains(&bytes[3])
}

/// A UTF-8 byte order mark: some editors start text files with it.
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// Opens a file for reading, decompressing bzip2 (told by its magic, not its
/// name) as it is read. Decompressed bytes past the limit
/// (`OCCMAP_MAX_DECOMPRESSED_BYTES`) are a read error, so a bzip2 bomb
/// never fills memory.
pub fn open(path: &Path) -> Result<Box<dyn BufRead + Send>> {
    if stream::is_stream(path) {
        // A pipe is read once: see [`stream`].
        return stream::open(path, decoding);
    }
    decoding(
        path,
        Box::new(File::open(path).map_err(|e| Error::io(path, e))?),
    )
}

/// `raw`, decompressed when it starts with the bzip2 magic.
fn decoding(path: &Path, mut raw: Box<dyn Read + Send>) -> Result<Box<dyn BufRead + Send>> {
    // The magic's 4 bytes, however few a pipe gives per read.
    let mut magic = Vec::with_capacity(4);
    (&mut raw)
        .take(4)
        .read_to_end(&mut magic)
        .map_err(|e| Error::io(path, e))?;
    let is_bz = is_bzip2(&magic);
    let f = BufReader::new(std::io::Cursor::new(magic).chain(raw));
    if !is_bz {
        return Ok(Box::new(f));
    }
    let limit = Limit::DecompressedBytes.value();
    Ok(Box::new(BufReader::new(Capped {
        inner: bzip2::read::MultiBzDecoder::new(f),
        left: limit,
    })))
}

/// A reader that fails once more than `left` bytes have come out of it.
struct Capped<R> {
    inner: R,
    left: u64,
}

/// The message of the error [`Capped`] fails with.
const OVER_LIMIT: &str = "decompressed size over the limit";

impl<R: Read> Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        if n as u64 > self.left {
            return Err(std::io::Error::other(OVER_LIMIT));
        }
        self.left -= n as u64;
        Ok(n)
    }
}

/// The input error for a read that failed after `done` decompressed bytes.
fn read_error(path: &Path, line: usize, done: u64, e: std::io::Error) -> Error {
    if e.to_string() == OVER_LIMIT {
        let l = Limit::DecompressedBytes;
        return Error::input(
            path,
            line,
            "bzip2",
            format!(
                "decompresses to more than {} bytes; {}",
                l.value(),
                l.hint()
            ),
        );
    }
    if e.kind() == std::io::ErrorKind::OutOfMemory {
        return Error::OutOfMemory(format!(
            "reading {} needs more than the {done} bytes of host memory it had",
            path.display()
        ));
    }
    let plain = !stream::is_stream(path) && !is_bzip2(&raw_head(path));
    if plain {
        return Error::io(path, e);
    }
    let size = match std::fs::metadata(path) {
        Ok(m) if m.is_file() => format!("; the compressed file is {} bytes", m.len()),
        _ => String::new(),
    };
    Error::input(
        path,
        line,
        "bzip2",
        format!("corrupt .bz2 stream ({e}) after {done} decompressed bytes{size}"),
    )
}

/// A file's first 4 bytes as stored (empty when it cannot be read).
fn raw_head(path: &Path) -> Vec<u8> {
    let mut head = Vec::new();
    if let Ok(f) = File::open(path) {
        let _ = f.take(4).read_to_end(&mut head);
    }
    head
}

/// Reads a file's bytes, decompressing bzip2 transparently (see [`open`]).
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    match open(path)?.read_to_end(&mut out) {
        Ok(_) => Ok(out),
        Err(e) => Err(read_error(path, 0, out.len() as u64, e)),
    }
}

/// Reads a text input file whole (bzip2 decompressed, a leading BOM
/// dropped). A file that is not UTF-8 text (or holds NUL bytes) is an input
/// error giving the first bad byte's line and offset.
pub fn read_text(path: &Path) -> Result<String> {
    let mut text = String::new();
    for_each_line(path, &mut |_, line| {
        text.push_str(line);
        text.push('\n');
        Ok(())
    })?;
    Ok(text)
}

/// Streams a text input file line by line (bzip2 decompressed as it is
/// read, a leading BOM dropped): `f(line number, line)` with the line
/// without its `\n` (or `\r\n`). Memory stays one line however long the
/// file; text that is not UTF-8 (or holds NUL bytes) is an input error
/// giving the line and byte offset.
pub fn for_each_line(path: &Path, f: &mut dyn FnMut(usize, &str) -> Result<()>) -> Result<()> {
    // A binary file is told as such before its first line is parsed (a
    // parse error on it would say less): the first 64 KiB are checked whole.
    let head = read_prefix(path, 64 * 1024)?;
    let body = head.strip_prefix(BOM).unwrap_or(&head);
    // Text with a stray Latin-1 byte (a comment, a host name) is text; a
    // NUL byte says binary, and the first byte that is not text is named.
    let bad = body.contains(&0).then(|| first_bad_byte(body)).flatten();
    if let Some(at) = bad {
        let line = body[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        let at = at + (head.len() - body.len());
        let reason = format!("binary file passed as text (not UTF-8 text at byte offset {at})");
        return Err(Error::input(path, line, "", reason));
    }
    let mut r = open(path)?;
    let mut buf = Vec::new();
    let (mut offset, mut line) = (0u64, 0usize);
    loop {
        buf.clear();
        let n = r
            .read_until(b'\n', &mut buf)
            .map_err(|e| read_error(path, line + 1, offset, e))?;
        if n == 0 {
            return Ok(());
        }
        line += 1;
        let mut bytes = &buf[..];
        if line == 1 && bytes.starts_with(BOM) {
            bytes = &bytes[BOM.len()..];
            offset += BOM.len() as u64;
        }
        let bad = bytes.contains(&0).then(|| first_bad_byte(bytes)).flatten();
        if let Some(at) = bad {
            let reason = format!(
                "binary file passed as text (not UTF-8 text at byte offset {})",
                offset + at as u64
            );
            return Err(Error::input(path, line, "", reason));
        }
        offset += bytes.len() as u64;
        // Bytes that are not UTF-8 (Latin-1 in a field no reader parses)
        // read as U+FFFD: a field that is parsed then names them.
        let text = String::from_utf8_lossy(bytes);
        let text = text.strip_suffix('\n').unwrap_or(&text);
        f(line, text.strip_suffix('\r').unwrap_or(text))?;
    }
}

/// Orders file names as people number them: digit runs by their value
/// (`2` before `10`), the rest by character; ties by the plain name.
pub fn natural_order(a: &Path, b: &Path) -> std::cmp::Ordering {
    fn parts(p: &Path) -> Vec<(bool, String)> {
        let s = p.to_string_lossy();
        let mut v: Vec<(bool, String)> = Vec::new();
        for c in s.chars() {
            let d = c.is_ascii_digit();
            match v.last_mut() {
                Some((k, run)) if *k == d => run.push(c),
                _ => v.push((d, c.to_string())),
            }
        }
        v
    }
    let key = |p: &Path| {
        parts(p)
            .into_iter()
            .map(|(d, run)| {
                if d {
                    let t = run.trim_start_matches('0');
                    (0u8, format!("{:0>40}", t), run)
                } else {
                    (1u8, run, String::new())
                }
            })
            .collect::<Vec<_>>()
    };
    key(a).cmp(&key(b)).then_with(|| a.cmp(b))
}

/// Where `bytes` stop being UTF-8 text without NUL bytes (a character cut
/// at the end is not counted).
fn first_bad_byte(bytes: &[u8]) -> Option<usize> {
    match std::str::from_utf8(bytes) {
        Ok(s) => s.bytes().position(|b| b == 0),
        Err(e) => {
            let text = &bytes[..e.valid_up_to()];
            text.iter()
                .position(|&b| b == 0)
                .or(e.error_len().map(|_| e.valid_up_to()))
                .or_else(|| {
                    bytes[e.valid_up_to()..]
                        .contains(&0)
                        .then_some(e.valid_up_to())
                })
        }
    }
}

/// The point of one ASCII row of a cloud (PCD, PLY): the numbers in the
/// columns `xyz` names (`(_, column, _)` per axis); one that is not a
/// number is an error naming line `ln` and its axis.
pub(crate) fn ascii_xyz(
    toks: &[&str],
    xyz: &[(usize, usize, usize)],
    ln: usize,
    err: impl Fn(usize, &str, String) -> crate::error::Error,
) -> crate::error::Result<glam::DVec3> {
    let mut p = [0.0; 3];
    for (a, &(_, c, _)) in xyz.iter().enumerate() {
        p[a] = toks[c].parse::<f64>().map_err(|_| {
            err(
                ln,
                ["x", "y", "z"][a],
                format!("`{}` is not a number", toks[c]),
            )
        })?;
    }
    Ok(glam::DVec3::from(p))
}

/// What reading an input reported besides its measurements.
#[derive(Debug, Default)]
pub struct LoadReport {
    /// Readings skipped under `skip_bad`, with their errors.
    pub skipped: Vec<Error>,
    /// Facts worth telling the user (e.g. the no-return value chosen).
    pub notes: Vec<String>,
    /// Facts for a user who asks (`--verbose`): padding ignored, and such.
    pub details: Vec<String>,
}

impl LoadReport {
    pub(crate) fn append(&mut self, other: LoadReport) {
        self.skipped.extend(other.skipped);
        self.notes.extend(other.notes);
        self.details.extend(other.details);
    }
}
