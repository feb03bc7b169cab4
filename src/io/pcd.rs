//! PCD point clouds (PCL's format), `DATA ascii`, `binary` and
//! `binary_compressed` (LZF).
//!
//! The header names the fields; occmap reads `x y z` (float, 4 or 8 bytes)
//! and skips the rest. `VIEWPOINT tx ty tz qw qx qy qz` is the sensor pose;
//! a `NAME.pose.txt` 4x4 matrix beside the file overrides it (whether the
//! pose moves the points or only places the sensor is the input's
//! `CloudFrame`). Every disagreement between header and data (point count,
//! row length, data size, sizes that overflow) is an error naming the line
//! or byte; bytes after binary data are padding, as PCL writes it.

use super::header::HeaderLines;
use super::pose::{with_pose_beside, Pose3};
use crate::error::{Error, Result};
use crate::sensor::PointCloud;
use glam::{DQuat, DVec3};
use std::path::Path;

/// Largest data a PCD may declare (bytes of point records) unless the
/// caller sets another limit: checked before anything is allocated.
pub const DEFAULT_MAX_DATA_BYTES: u64 = 4 << 30;

/// LZF turns at most 3 input bytes into 264 output bytes (a back reference
/// of the longest length): a raw size beyond 88 times the compressed block
/// cannot be what the block holds.
const LZF_MAX_RATIO: u64 = 88;

/// A cloud as read, with what is worth telling a user who asks (`--verbose`).
#[derive(Clone, Debug)]
pub struct PcdCloud {
    /// The points and their sensor pose.
    pub cloud: PointCloud,
    /// What reading found but did not need (padding after the data, ...).
    pub notes: Vec<String>,
}

/// Reads a PCD file; a `NAME.pose.txt` beside it replaces its VIEWPOINT.
pub fn load_pcd(path: &Path, max_data_bytes: u64) -> Result<PcdCloud> {
    let bytes = super::read_bytes(path)?;
    let mut d = decode_pcd_with(path, &bytes, max_data_bytes)?;
    d.cloud = with_pose_beside(path, d.cloud)?;
    Ok(d)
}

struct Field {
    name: String,
    size: usize,
    kind: char,
    count: usize,
}

/// Decodes PCD bytes with the default data limit.
pub fn decode_pcd(path: &Path, bytes: &[u8]) -> Result<PointCloud> {
    decode_pcd_with(path, bytes, DEFAULT_MAX_DATA_BYTES).map(|d| d.cloud)
}

/// Decodes PCD bytes. The header's sizes are checked (overflow, against the
/// file's length and against `max_data_bytes`) before any buffer for the
/// points is allocated. Bytes after binary data are padding (PCL's
/// `writeBinary` sizes its file to whole pages) and are reported in the notes.
pub fn decode_pcd_with(path: &Path, bytes: &[u8], max_data_bytes: u64) -> Result<PcdCloud> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let mut lines = HeaderLines::new(bytes);
    let mut pos;
    let mut names: Vec<String> = Vec::new();
    let (mut sizes, mut types, mut counts) = (Vec::new(), Vec::new(), Vec::new());
    let (mut width, mut height, mut points) = (None, None, None);
    // Line of each keyword, for errors found after the header is read.
    let mut line_of: Vec<(&'static str, usize)> = Vec::new();
    let mut pose = Pose3 {
        translation: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
    };
    let data_kind;
    loop {
        let Some(l) = lines.next_line() else {
            return Err(err(
                lines.number(),
                "DATA",
                format!("header ends at byte {} without a DATA line", lines.offset()),
            ));
        };
        let line_no = l.number;
        let line = std::str::from_utf8(l.bytes).map_err(|_| {
            err(
                line_no,
                "",
                format!(
                    "header line at byte {} is not text (a binary file passed as PCD?)",
                    l.start
                ),
            )
        })?;
        pos = lines.offset();
        let mut t = line.split_whitespace();
        let Some(key) = t.next() else { continue };
        if key.starts_with('#') {
            continue;
        }
        let rest: Vec<&str> = t.collect();
        let num = |f: &str, v: &str| -> Result<usize> {
            v.parse().map_err(|_| {
                err(
                    line_no,
                    f,
                    format!("`{v}` is not a whole number of at most {}", usize::MAX),
                )
            })
        };
        match key {
            "VERSION" => {}
            "FIELDS" => {
                line_of.push(("FIELDS", line_no));
                names = rest.iter().map(|s| s.to_string()).collect()
            }
            "SIZE" => {
                line_of.push(("SIZE", line_no));
                sizes = rest.iter().map(|v| num("SIZE", v)).collect::<Result<_>>()?
            }
            "TYPE" => {
                line_of.push(("TYPE", line_no));
                types = rest
                    .iter()
                    .map(|v| v.chars().next().unwrap_or('?'))
                    .collect()
            }
            "COUNT" => {
                line_of.push(("COUNT", line_no));
                counts = rest
                    .iter()
                    .map(|v| num("COUNT", v))
                    .collect::<Result<_>>()?
            }
            "WIDTH" => {
                line_of.push(("WIDTH", line_no));
                width = Some(num("WIDTH", rest.first().unwrap_or(&""))?)
            }
            "HEIGHT" => {
                line_of.push(("HEIGHT", line_no));
                height = Some(num("HEIGHT", rest.first().unwrap_or(&""))?)
            }
            "POINTS" => {
                line_of.push(("POINTS", line_no));
                points = Some(num("POINTS", rest.first().unwrap_or(&""))?)
            }
            "VIEWPOINT" => {
                let v: Vec<f64> = rest
                    .iter()
                    .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()))
                    .collect::<Option<_>>()
                    .filter(|v: &Vec<f64>| v.len() == 7)
                    .ok_or_else(|| {
                        err(
                            line_no,
                            "VIEWPOINT",
                            "expected 7 finite numbers: tx ty tz qw qx qy qz".into(),
                        )
                    })?;
                let q = DQuat::from_xyzw(v[4], v[5], v[6], v[3]);
                if q.length() < 1e-9 {
                    return Err(err(line_no, "VIEWPOINT", "the quaternion is zero".into()));
                }
                pose = Pose3 {
                    translation: DVec3::new(v[0], v[1], v[2]),
                    rotation: q.normalize(),
                };
            }
            "DATA" => {
                data_kind = rest.first().map(|s| s.to_string()).unwrap_or_default();
                break;
            }
            other => {
                return Err(err(
                    line_no,
                    other,
                    format!("unknown PCD header keyword `{other}`"),
                ))
            }
        }
    }
    let at_line = |key: &str| {
        line_of
            .iter()
            .rev()
            .find(|(k, _)| *k == key)
            .map_or(0, |(_, l)| *l)
    };
    let header_lines = lines.number();
    let n_fields = names.len();
    if counts.is_empty() {
        counts = vec![1; n_fields];
    }
    if sizes.len() != n_fields || types.len() != n_fields || counts.len() != n_fields {
        return Err(err(
            at_line("FIELDS"),
            "FIELDS",
            format!(
                "FIELDS names {n_fields} fields but SIZE has {}, TYPE {}, COUNT {}",
                sizes.len(),
                types.len(),
                counts.len()
            ),
        ));
    }
    let fields: Vec<Field> = (0..n_fields)
        .map(|i| Field {
            name: names[i].clone(),
            size: sizes[i],
            kind: types[i],
            count: counts[i],
        })
        .collect();
    let (w, h) = (width.unwrap_or(0), height.unwrap_or(1));
    let n = match points {
        Some(p) => p,
        None => w.checked_mul(h).ok_or_else(|| {
            err(
                at_line("WIDTH"),
                "WIDTH",
                format!("WIDTH x HEIGHT = {w} x {h} overflows"),
            )
        })?,
    };
    if width.is_some() && w.checked_mul(h) != Some(n) {
        return Err(err(
            at_line("POINTS"),
            "POINTS",
            format!("POINTS {n} disagrees with WIDTH x HEIGHT = {w} x {h}"),
        ));
    }
    // Offsets of x, y, z in a binary record and their index in an ascii
    // row; every sum and product is checked, so a header that declares
    // absurd sizes is an error instead of a wrapped offset.
    let mut at = [None; 3];
    let (mut off, mut col) = (0usize, 0usize);
    for f in &fields {
        if let Some(a) = ["x", "y", "z"].iter().position(|&c| c == f.name) {
            if f.kind != 'F' || !(f.size == 4 || f.size == 8) || f.count != 1 {
                return Err(err(
                    at_line("TYPE"),
                    &f.name,
                    format!(
                        "field `{}` must be a single float (TYPE F, SIZE 4 or 8, COUNT 1), not {} {} x{}",
                        f.name, f.kind, f.size, f.count
                    ),
                ));
            }
            at[a] = Some((off, col, f.size));
        }
        let bytes_of_field = f.size.checked_mul(f.count).ok_or_else(|| {
            // A count above 1 is the unusual one of the two.
            let blame = if f.count > 1 { "COUNT" } else { "SIZE" };
            err(
                at_line(blame),
                blame,
                format!(
                    "field `{}`: SIZE {} x COUNT {} overflows",
                    f.name, f.size, f.count
                ),
            )
        })?;
        off = off.checked_add(bytes_of_field).ok_or_else(|| {
            err(
                at_line("SIZE"),
                "SIZE",
                format!("field `{}`: the point record's size overflows", f.name),
            )
        })?;
        col = col.checked_add(f.count).ok_or_else(|| {
            err(
                at_line("COUNT"),
                "COUNT",
                format!("field `{}`: the row's value count overflows", f.name),
            )
        })?;
    }
    let Some(xyz) = at.iter().copied().collect::<Option<Vec<_>>>() else {
        return Err(err(
            at_line("FIELDS"),
            "FIELDS",
            "the cloud has no x, y and z fields".into(),
        ));
    };
    let (record, columns) = (off, col);
    let data_bytes = (n as u128) * (record as u128);
    if data_bytes > max_data_bytes as u128 {
        return Err(err(
            at_line("POINTS"),
            "POINTS",
            format!(
                "header declares {n} points of {record} bytes ({data_bytes} bytes), over the limit of {max_data_bytes} bytes"
            ),
        ));
    }
    let data_bytes = data_bytes as usize;
    let left = bytes.len() - pos;
    let mut notes = Vec::new();
    let mut pts = Vec::new();
    match data_kind.as_str() {
        "ascii" => {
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
                pts.push(DVec3::from(p));
            }
            if pts.len() != n {
                return Err(err(
                    at_line("POINTS"),
                    "POINTS",
                    format!("header declares {n} points, the data holds {}", pts.len()),
                ));
            }
        }
        "binary" => {
            if data_bytes > left {
                return Err(err(0, "POINTS", format!(
                    "header declares {n} points of {record} bytes ({data_bytes} bytes from byte {pos}), the file holds {left}"
                )));
            }
            if left > data_bytes {
                notes.push(padding_note(path, left - data_bytes, pos + data_bytes));
            }
            pts.reserve(n);
            for i in 0..n {
                let base = pos + i * record;
                pts.push(point_at(&bytes[base..base + record], &xyz));
            }
        }
        "binary_compressed" => {
            // u32 compressed size, u32 raw size, LZF data; the raw data holds
            // each field's column in turn (all x, then all y, ...).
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
        }
        other => {
            return Err(err(
                header_lines,
                "DATA",
                format!("DATA `{other}` is not supported (ascii, binary or binary_compressed)"),
            ))
        }
    }
    Ok(PcdCloud {
        cloud: PointCloud {
            points: pts,
            sensor_origin: DVec3::ZERO,
            translation: pose.translation,
            rotation: pose.rotation,
        },
        notes,
    })
}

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

/// LZF (liblzf, as PCL uses it): a control byte below 32 copies that many
/// plus one literal bytes; otherwise its top 3 bits (7: plus the next byte)
/// plus 2 is a length to copy from `1 + (low 5 bits << 8 | next byte)` bytes
/// back. The output must come out exactly `expected` bytes long.
pub fn lzf_decompress(input: &[u8], expected: usize) -> std::result::Result<Vec<u8>, String> {
    // Never more than LZF can make of the input, whatever `expected` says.
    let mut out =
        Vec::with_capacity(expected.min(input.len().saturating_mul(LZF_MAX_RATIO as usize)));
    let mut ip = 0;
    while ip < input.len() {
        let ctrl = input[ip] as usize;
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            if ip + len > input.len() {
                return Err(format!("literal run of {len} bytes passes the end"));
            }
            out.extend_from_slice(&input[ip..ip + len]);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += *input.get(ip).ok_or("length byte missing")? as usize;
                ip += 1;
            }
            let back =
                ((ctrl & 0x1f) << 8) + *input.get(ip).ok_or("offset byte missing")? as usize + 1;
            ip += 1;
            if back > out.len() {
                return Err(format!("back reference {back} before the start"));
            }
            let start = out.len() - back;
            // Byte by byte: the copy may overlap what it writes.
            for k in 0..len + 2 {
                let b = out[start + k];
                out.push(b);
            }
        }
        if out.len() > expected {
            return Err(format!("more than the {expected} bytes declared"));
        }
    }
    if out.len() != expected {
        return Err(format!(
            "{} bytes instead of the {expected} declared",
            out.len()
        ));
    }
    Ok(out)
}
