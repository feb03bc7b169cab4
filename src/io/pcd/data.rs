//! PCD point data in each of its layouts: ascii rows, binary records, and
//! LZF-compressed columns.

use super::header::{Header, Layout};
use super::lzf::{lzf_decompress, LZF_MAX_RATIO};
use crate::error::{Error, Result};
use glam::DVec3;
use std::path::Path;

/// The file's bytes, where the data starts, and how long the header says
/// the raw point data is.
pub(super) struct Data<'a> {
    pub(super) bytes: &'a [u8],
    pub(super) pos: usize,
    pub(super) len: usize,
}

impl Data<'_> {
    /// Bytes from the data's start to the end of the file.
    pub(super) fn left(&self) -> usize {
        self.bytes.len() - self.pos
    }
}

pub(super) fn ascii_points(
    path: &Path,
    d: &Data,
    h: &Header,
    layout: &Layout,
) -> Result<Vec<DVec3>> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let (bytes, pos, left, n) = (d.bytes, d.pos, d.left(), h.points);
    let (header_lines, columns, xyz) = (h.lines, layout.columns, &layout.xyz);
    let mut pts = Vec::new();
    let text = std::str::from_utf8(&bytes[pos..]).map_err(|e| {
        err(
            0,
            "DATA",
            format!("ascii data is not text at byte {}", pos + e.valid_up_to()),
        )
    })?;
    // A row is at least "0 0 0\n": no more points than that fit.
    pts.reserve(n.min(left / 6 + 1));
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let ln = header_lines + i + 1;
        if pts.len() == n {
            return Err(err(
                ln,
                "POINTS",
                format!("more data rows than the header's POINTS {n}"),
            ));
        }
        let toks: Vec<&str> = line.split_whitespace().collect();
        if toks.len() != columns {
            return Err(err(
                ln,
                "",
                format!(
                    "row has {} values, the header declares {columns}",
                    toks.len()
                ),
            ));
        }
        pts.push(crate::io::ascii_xyz(&toks, xyz, ln, err)?);
    }
    if pts.len() != n {
        return Err(err(
            h.at_line("POINTS"),
            "POINTS",
            format!("header declares {n} points, the data holds {}", pts.len()),
        ));
    }
    Ok(pts)
}

pub(super) fn binary_points(
    path: &Path,
    d: &Data,
    h: &Header,
    layout: &Layout,
    notes: &mut Vec<String>,
) -> Result<Vec<DVec3>> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let (bytes, pos, left, data_bytes, n) = (d.bytes, d.pos, d.left(), d.len, h.points);
    let (record, xyz) = (layout.record, &layout.xyz);
    let mut pts = Vec::new();
    if data_bytes > left {
        return Err(err(0, "POINTS", format!(
                "header declares {n} points of {record} bytes ({data_bytes} bytes from byte {pos}), the file holds {left}"
            )));
    }
    if left > data_bytes {
        let (extra, at) = (left - data_bytes, pos + data_bytes);
        // PCL pads to the next page with zeros; anything else is more
        // records than POINTS declares (the ASCII reader refuses those too).
        if extra >= PAGE || bytes[at..].iter().any(|&b| b != 0) {
            return Err(err(h.at_line("POINTS"), "POINTS", format!(
                "header declares {n} points of {record} bytes ({data_bytes} bytes from byte {pos}), \
                 the file holds {extra} bytes more, which are not PCL's zero padding to a page"
            )));
        }
        notes.push(padding_note(path, extra, at));
    }
    pts.reserve(n);
    for i in 0..n {
        let base = pos + i * record;
        pts.push(point_at(&bytes[base..base + record], xyz));
    }
    Ok(pts)
}

/// `binary_compressed`: u32 compressed size, u32 raw size, LZF data; the
/// raw data holds each field's column in turn (all x, then all y, ...).
pub(super) fn compressed_points(
    path: &Path,
    d: &Data,
    h: &Header,
    layout: &Layout,
    notes: &mut Vec<String>,
) -> Result<Vec<DVec3>> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let (bytes, pos, left, data_bytes, n) = (d.bytes, d.pos, d.left(), d.len, h.points);
    let (record, xyz) = (layout.record, &layout.xyz);
    let mut pts = Vec::new();
    if left < 8 {
        return Err(err(
            0,
            "DATA",
            format!("compressed data at byte {pos} is truncated: {left} bytes"),
        ));
    }
    let csize = u32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
    let raw_size = u32::from_le_bytes(bytes[pos + 4..pos + 8].try_into().unwrap()) as usize;
    if raw_size != data_bytes {
        return Err(err(0, "POINTS", format!(
                "header declares {n} points of {record} bytes ({data_bytes} bytes), the compressed block at byte {pos} holds {raw_size}"
            )));
    }
    if csize > left - 8 {
        return Err(err(
            0,
            "DATA",
            format!(
                "compressed block at byte {pos} declares {csize} bytes, {} follow",
                left - 8
            ),
        ));
    }
    if raw_size as u64 > csize as u64 * LZF_MAX_RATIO {
        return Err(err(
                0,
                "DATA",
                format!(
                    "compressed block at byte {pos} declares {raw_size} raw bytes from {csize} compressed, more than LZF can hold ({LZF_MAX_RATIO} x)"
                ),
            ));
    }
    if left - 8 > csize {
        notes.push(padding_note(path, left - 8 - csize, pos + 8 + csize));
    }
    let raw = lzf_decompress(&bytes[pos + 8..pos + 8 + csize], raw_size).map_err(|r| {
        err(
            0,
            "DATA",
            format!("corrupt LZF data after byte {}: {r}", pos + 8),
        )
    })?;
    pts.reserve(n);
    for i in 0..n {
        let mut p = [0.0; 3];
        for (a, &(o, _, size)) in xyz.iter().enumerate() {
            let at = o * n + i * size;
            p[a] = float_at(&raw[at..at + size]);
        }
        pts.push(DVec3::from(p));
    }
    Ok(pts)
}

/// The page PCL pads a binary file's data to.
const PAGE: usize = 4096;

fn padding_note(path: &Path, bytes: usize, at: usize) -> String {
    format!(
        "{}: {bytes} bytes of padding after the data (from byte {at}) ignored, as PCL does",
        path.display()
    )
}

/// A little-endian float of 4 or 8 bytes.
fn float_at(b: &[u8]) -> f64 {
    match b.len() {
        4 => f32::from_le_bytes(b.try_into().unwrap()) as f64,
        _ => f64::from_le_bytes(b.try_into().unwrap()),
    }
}

/// The x, y, z of one binary record.
fn point_at(record: &[u8], xyz: &[(usize, usize, usize)]) -> DVec3 {
    let mut p = [0.0; 3];
    for (a, &(o, _, size)) in xyz.iter().enumerate() {
        p[a] = float_at(&record[o..o + size]);
    }
    DVec3::from(p)
}
