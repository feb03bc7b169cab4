//! PCD point clouds (PCL's format), `DATA ascii`, `binary` and
//! `binary_compressed` (LZF).
//!
//! The header names the fields; occmap reads `x y z` (float, 4 or 8 bytes)
//! and skips the rest. `VIEWPOINT tx ty tz qw qx qy qz` is the sensor pose;
//! a `NAME.pose.txt` 4x4 matrix beside the file overrides it. Every
//! disagreement between header and data (point count, row length, data
//! size) is an error naming the line or byte.

use super::header::HeaderLines;
use super::pose::{with_pose_beside, Pose3};
use crate::error::{Error, Result};
use crate::sensor::PointCloud;
use glam::{DQuat, DVec3};
use std::path::Path;

pub fn load_pcd(path: &Path) -> Result<PointCloud> {
    let bytes = super::read_bytes(path)?;
    with_pose_beside(path, decode_pcd(path, &bytes)?)
}

struct Field {
    name: String,
    size: usize,
    kind: char,
    count: usize,
}

pub fn decode_pcd(path: &Path, bytes: &[u8]) -> Result<PointCloud> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let mut lines = HeaderLines::new(bytes);
    let mut pos;
    let mut names: Vec<String> = Vec::new();
    let (mut sizes, mut types, mut counts) = (Vec::new(), Vec::new(), Vec::new());
    let (mut width, mut height, mut points) = (None, None, None);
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
            v.parse()
                .map_err(|_| err(line_no, f, format!("`{v}` is not a whole number")))
        };
        match key {
            "VERSION" => {}
            "FIELDS" => names = rest.iter().map(|s| s.to_string()).collect(),
            "SIZE" => sizes = rest.iter().map(|v| num("SIZE", v)).collect::<Result<_>>()?,
            "TYPE" => {
                types = rest
                    .iter()
                    .map(|v| v.chars().next().unwrap_or('?'))
                    .collect()
            }
            "COUNT" => {
                counts = rest
                    .iter()
                    .map(|v| num("COUNT", v))
                    .collect::<Result<_>>()?
            }
            "WIDTH" => width = Some(num("WIDTH", rest.first().unwrap_or(&""))?),
            "HEIGHT" => height = Some(num("HEIGHT", rest.first().unwrap_or(&""))?),
            "POINTS" => points = Some(num("POINTS", rest.first().unwrap_or(&""))?),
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
    let header_lines = lines.number();
    let n_fields = names.len();
    if counts.is_empty() {
        counts = vec![1; n_fields];
    }
    if sizes.len() != n_fields || types.len() != n_fields || counts.len() != n_fields {
        return Err(err(
            0,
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
        None => w * h,
    };
    if width.is_some() && w.checked_mul(h) != Some(n) {
        return Err(err(
            0,
            "POINTS",
            format!("POINTS {n} disagrees with WIDTH x HEIGHT = {w} x {h}"),
        ));
    }
    // Offsets of x, y, z in a binary record and their index in an ascii row.
    let mut at = [None; 3];
    let (mut off, mut col) = (0usize, 0usize);
    for f in &fields {
        if let Some(a) = ["x", "y", "z"].iter().position(|&c| c == f.name) {
            if f.kind != 'F' || !(f.size == 4 || f.size == 8) || f.count != 1 {
                return Err(err(
                    0,
                    &f.name,
                    format!(
                        "field `{}` must be a single float (TYPE F, SIZE 4 or 8), not {} {} x{}",
                        f.name, f.kind, f.size, f.count
                    ),
                ));
            }
            at[a] = Some((off, col, f.size));
        }
        off += f.size * f.count;
        col += f.count;
    }
    let Some(xyz) = at.iter().copied().collect::<Option<Vec<_>>>() else {
        return Err(err(
            0,
            "FIELDS",
            "the cloud has no x, y and z fields".into(),
        ));
    };
    let (record, columns) = (off, col);
    let mut pts = Vec::with_capacity(n.min(bytes.len()));
    match data_kind.as_str() {
        "ascii" => {
            let text = std::str::from_utf8(&bytes[pos..]).map_err(|e| {
                err(
                    0,
                    "DATA",
                    format!("ascii data is not text at byte {}", pos + e.valid_up_to()),
                )
            })?;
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
                    0,
                    "POINTS",
                    format!("header declares {n} points, the data holds {}", pts.len()),
                ));
            }
        }
        "binary" => {
            let need = n as u128 * record as u128;
            let have = (bytes.len() - pos) as u128;
            if need != have {
                return Err(err(0, "POINTS", format!(
                    "header declares {n} points of {record} bytes ({need} bytes from byte {pos}), the file holds {have}"
                )));
            }
            for i in 0..n {
                let base = pos + i * record;
                let mut p = [0.0; 3];
                for (a, &(o, _, size)) in xyz.iter().enumerate() {
                    let b = &bytes[base + o..base + o + size];
                    p[a] = if size == 4 {
                        f32::from_le_bytes(b.try_into().unwrap()) as f64
                    } else {
                        f64::from_le_bytes(b.try_into().unwrap())
                    };
                }
                pts.push(DVec3::from(p));
            }
        }
        "binary_compressed" => {
            // u32 compressed size, u32 raw size, LZF data; the raw data holds
            // each field's column in turn (all x, then all y, ...).
            let left = bytes.len() - pos;
            if left < 8 {
                return Err(err(
                    0,
                    "DATA",
                    format!("compressed data at byte {pos} is truncated: {left} bytes"),
                ));
            }
            let csize = u32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
            let usize_ = u32::from_le_bytes(bytes[pos + 4..pos + 8].try_into().unwrap()) as usize;
            let need = n as u128 * record as u128;
            if usize_ as u128 != need {
                return Err(err(0, "POINTS", format!(
                    "header declares {n} points of {record} bytes ({need} bytes), the compressed block at byte {pos} holds {usize_}"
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
            let raw = lzf_decompress(&bytes[pos + 8..pos + 8 + csize], usize_).map_err(|r| {
                err(
                    0,
                    "DATA",
                    format!("corrupt LZF data after byte {}: {r}", pos + 8),
                )
            })?;
            for i in 0..n {
                let mut p = [0.0; 3];
                for (a, &(o, _, size)) in xyz.iter().enumerate() {
                    let at = o * n + i * size;
                    let b = &raw[at..at + size];
                    p[a] = if size == 4 {
                        f32::from_le_bytes(b.try_into().unwrap()) as f64
                    } else {
                        f64::from_le_bytes(b.try_into().unwrap())
                    };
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
    Ok(PointCloud {
        points: pts,
        sensor_origin: DVec3::ZERO,
        translation: pose.translation,
        rotation: pose.rotation,
    })
}

/// LZF (liblzf, as PCL uses it): a control byte below 32 copies that many
/// plus one literal bytes; otherwise its top 3 bits (7: plus the next byte)
/// plus 2 is a length to copy from `1 + (low 5 bits << 8 | next byte)` bytes
/// back. The output must come out exactly `expected` bytes long.
pub fn lzf_decompress(input: &[u8], expected: usize) -> std::result::Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(expected);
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
