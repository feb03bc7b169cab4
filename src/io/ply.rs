//! PLY point clouds: the `vertex` element's `x y z` (float or double), in
//! `ascii`, `binary_little_endian` or `binary_big_endian`. PLY has no sensor
//! pose: a `NAME.pose.txt` 4x4 matrix beside the file gives it (else the
//! identity, the points seen from the origin); whether it moves the points
//! or only places the sensor is the input's `CloudFrame`. Elements after
//! `vertex` (faces) are ignored; list properties before or in `vertex` are
//! refused.

use super::header::HeaderLines;
use super::pose::with_pose_beside;
use crate::error::{Error, Result};
use crate::sensor::PointCloud;
use glam::{DQuat, DVec3};
use std::path::Path;

/// Reads a PLY point cloud.
pub fn load_ply(path: &Path) -> Result<PointCloud> {
    let bytes = super::read_bytes(path)?;
    with_pose_beside(path, decode_ply(path, &bytes)?)
}

fn type_size(t: &str) -> Option<usize> {
    Some(match t {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "int32" | "uint32" | "float" | "float32" => 4,
        "double" | "float64" => 8,
        _ => return None,
    })
}

/// Parses the bytes of a PLY point cloud (`path` for messages).
pub fn decode_ply(path: &Path, bytes: &[u8]) -> Result<PointCloud> {
    // A text header an editor saved with a byte order mark.
    let bytes = bytes.strip_prefix(super::BOM).unwrap_or(bytes);
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let mut lines = HeaderLines::new(bytes);
    let mut pos;
    let mut format = String::new();
    let mut n_vertex = None;
    let mut in_vertex = false;
    let mut seen_other_first = false;
    // (name, size) of the vertex properties, in order.
    let mut props: Vec<(String, usize, bool)> = Vec::new();
    loop {
        let Some(l) = lines.next_line() else {
            return Err(err(
                lines.number(),
                "end_header",
                format!(
                    "header ends at byte {} without `end_header`",
                    lines.offset()
                ),
            ));
        };
        let line_no = l.number;
        let line = std::str::from_utf8(l.bytes)
            .map_err(|_| {
                err(
                    line_no,
                    "",
                    format!("header line at byte {} is not text", l.start),
                )
            })?
            .trim_end_matches('\r');
        pos = lines.offset();
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.as_slice() {
            ["ply"] if line_no == 1 => {}
            _ if line_no == 1 => {
                return Err(err(
                    1,
                    "",
                    "not a PLY file (first line must be `ply`)".into(),
                ))
            }
            ["format", f, ..] => format = f.to_string(),
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => {
                let c: usize = count
                    .parse()
                    .map_err(|_| err(line_no, "element", format!("`{count}` is not a count")))?;
                in_vertex = *name == "vertex";
                if in_vertex {
                    if n_vertex.is_some() {
                        return Err(err(line_no, "element", "two vertex elements".into()));
                    }
                    n_vertex = Some(c);
                } else if n_vertex.is_none() && c > 0 {
                    seen_other_first = true;
                }
            }
            ["property", "list", ..] if in_vertex || seen_other_first => {
                return Err(err(
                    line_no,
                    "property",
                    "list properties before or in `vertex` are not supported".into(),
                ))
            }
            ["property", ty, name] => {
                if in_vertex {
                    let size = type_size(ty)
                        .ok_or_else(|| err(line_no, "property", format!("unknown type `{ty}`")))?;
                    let float = matches!(*ty, "float" | "float32" | "double" | "float64");
                    props.push((name.to_string(), size, float));
                } else if seen_other_first {
                    return Err(err(
                        line_no,
                        "element",
                        "elements before `vertex` are not supported".into(),
                    ));
                }
            }
            ["property", ..] => {}
            ["end_header"] => break,
            _ => return Err(err(line_no, "", format!("unexpected header line `{line}`"))),
        }
    }
    let header_lines = lines.number();
    let n =
        n_vertex.ok_or_else(|| err(0, "element", "no `element vertex` in the header".into()))?;
    let mut xyz = [None; 3];
    let mut off = 0;
    for (i, (name, size, float)) in props.iter().enumerate() {
        if let Some(a) = ["x", "y", "z"].iter().position(|c| c == name) {
            if !float {
                return Err(err(
                    0,
                    name,
                    format!("vertex `{name}` must be float or double"),
                ));
            }
            xyz[a] = Some((off, i, *size));
        }
        off += size;
    }
    let record = off;
    let xyz: Vec<(usize, usize, usize)> = xyz
        .iter()
        .copied()
        .collect::<Option<_>>()
        .ok_or_else(|| err(0, "property", "vertex has no x, y and z properties".into()))?;
    let mut pts = Vec::new();
    match format.as_str() {
        "ascii" => {
            let text = std::str::from_utf8(&bytes[pos..]).map_err(|e| {
                err(
                    0,
                    "",
                    format!("ascii data is not text at byte {}", pos + e.valid_up_to()),
                )
            })?;
            // A row is at least "0 0 0\n": no more vertices than that fit.
            pts.reserve(n.min(text.len() / 6 + 1));
            let mut lines = text
                .lines()
                .enumerate()
                .filter(|(_, l)| !l.trim().is_empty());
            for _ in 0..n {
                let Some((i, line)) = lines.next() else {
                    return Err(err(
                        0,
                        "vertex",
                        format!("header declares {n} vertices, the data holds {}", pts.len()),
                    ));
                };
                let ln = header_lines + i + 1;
                let toks: Vec<&str> = line.split_whitespace().collect();
                if toks.len() != props.len() {
                    return Err(err(
                        ln,
                        "",
                        format!(
                            "row has {} values, the header declares {}",
                            toks.len(),
                            props.len()
                        ),
                    ));
                }
                pts.push(crate::io::ascii_xyz(&toks, &xyz, ln, err)?);
            }
        }
        "binary_little_endian" | "binary_big_endian" => {
            let le = format == "binary_little_endian";
            let need = n as u128 * record as u128;
            if need > (bytes.len() - pos) as u128 {
                return Err(err(0, "vertex", format!(
                    "header declares {n} vertices of {record} bytes ({need} bytes from byte {pos}), the file holds {}",
                    bytes.len() - pos
                )));
            }
            pts.reserve(n);
            for i in 0..n {
                let base = pos + i * record;
                let mut p = [0.0; 3];
                for (a, &(o, _, size)) in xyz.iter().enumerate() {
                    let b = &bytes[base + o..base + o + size];
                    p[a] = match (size, le) {
                        (4, true) => f32::from_le_bytes(b.try_into().unwrap()) as f64,
                        (4, false) => f32::from_be_bytes(b.try_into().unwrap()) as f64,
                        (_, true) => f64::from_le_bytes(b.try_into().unwrap()),
                        (_, false) => f64::from_be_bytes(b.try_into().unwrap()),
                    };
                }
                pts.push(DVec3::from(p));
            }
        }
        other => return Err(err(0, "format", format!("unknown PLY format `{other}`"))),
    }
    Ok(PointCloud {
        points: pts,
        sensor_origin: DVec3::ZERO,
        translation: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
    })
}
