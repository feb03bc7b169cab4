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

/// Parses the bytes of a PLY point cloud (`path` for messages): the header,
/// where x, y and z lie in a vertex, then the vertices.
pub fn decode_ply(path: &Path, bytes: &[u8]) -> Result<PointCloud> {
    // A text header an editor saved with a byte order mark.
    let bytes = bytes.strip_prefix(super::BOM).unwrap_or(bytes);
    let h = parse_header(path, bytes)?;
    let n = h
        .vertices
        .ok_or_else(|| Error::input(path, 0, "element", "no `element vertex` in the header"))?;
    let layout = layout(path, &h.props)?;
    let points = match h.format.as_str() {
        "ascii" => ascii_vertices(path, bytes, &h, &layout, n)?,
        "binary_little_endian" | "binary_big_endian" => {
            let le = h.format == "binary_little_endian";
            binary_vertices(path, bytes, h.data_start, &layout, n, le)?
        }
        other => {
            return Err(Error::input(
                path,
                0,
                "format",
                format!("unknown PLY format `{other}`"),
            ))
        }
    };
    Ok(PointCloud {
        points,
        sensor_origin: DVec3::ZERO,
        translation: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
    })
}

/// A vertex property: its name, its size in bytes, and whether it is a float.
struct Property {
    name: String,
    size: usize,
    float: bool,
}

/// What the header says: the data's format, the vertex count and
/// properties, and where the data starts.
struct Header {
    format: String,
    vertices: Option<usize>,
    props: Vec<Property>,
    /// Lines up to and including `end_header`.
    lines: usize,
    /// First byte of the data.
    data_start: usize,
}

/// Reads the header lines up to `end_header`.
fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let mut lines = HeaderLines::new(bytes);
    let mut h = Header {
        format: String::new(),
        vertices: None,
        props: Vec::new(),
        lines: 0,
        data_start: 0,
    };
    let mut in_vertex = false;
    let mut seen_other_first = false;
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
        h.data_start = lines.offset();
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
            ["format", f, ..] => h.format = f.to_string(),
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => {
                let c: usize = count
                    .parse()
                    .map_err(|_| err(line_no, "element", format!("`{count}` is not a count")))?;
                in_vertex = *name == "vertex";
                if in_vertex {
                    if h.vertices.is_some() {
                        return Err(err(line_no, "element", "two vertex elements".into()));
                    }
                    h.vertices = Some(c);
                } else if h.vertices.is_none() && c > 0 {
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
                    h.props.push(Property {
                        name: name.to_string(),
                        size,
                        float,
                    });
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
    h.lines = lines.number();
    Ok(h)
}

/// Where x, y and z are in a vertex: (byte offset in a binary record,
/// column in an ascii row, size), and the record's length.
struct Layout {
    xyz: Vec<(usize, usize, usize)>,
    record: usize,
    columns: usize,
}

/// The layout of the vertex properties; x, y and z must be floats.
fn layout(path: &Path, props: &[Property]) -> Result<Layout> {
    let mut xyz = [None; 3];
    let mut off = 0;
    for (i, p) in props.iter().enumerate() {
        if let Some(a) = ["x", "y", "z"].iter().position(|c| *c == p.name) {
            if !p.float {
                return Err(Error::input(
                    path,
                    0,
                    &p.name,
                    format!("vertex `{}` must be float or double", p.name),
                ));
            }
            xyz[a] = Some((off, i, p.size));
        }
        off += p.size;
    }
    let xyz =
        xyz.iter().copied().collect::<Option<_>>().ok_or_else(|| {
            Error::input(path, 0, "property", "vertex has no x, y and z properties")
        })?;
    Ok(Layout {
        xyz,
        record: off,
        columns: props.len(),
    })
}

/// `n` vertices as text rows after the header; blank lines are skipped.
fn ascii_vertices(
    path: &Path,
    bytes: &[u8],
    h: &Header,
    layout: &Layout,
    n: usize,
) -> Result<Vec<DVec3>> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let pos = h.data_start;
    let text = std::str::from_utf8(&bytes[pos..]).map_err(|e| {
        err(
            0,
            "",
            format!("ascii data is not text at byte {}", pos + e.valid_up_to()),
        )
    })?;
    // A row is at least "0 0 0\n": no more vertices than that fit.
    let mut pts = Vec::with_capacity(n.min(text.len() / 6 + 1));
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
        let ln = h.lines + i + 1;
        let toks: Vec<&str> = line.split_whitespace().collect();
        if toks.len() != layout.columns {
            return Err(err(
                ln,
                "",
                format!(
                    "row has {} values, the header declares {}",
                    toks.len(),
                    layout.columns
                ),
            ));
        }
        pts.push(crate::io::ascii_xyz(&toks, &layout.xyz, ln, err)?);
    }
    Ok(pts)
}

/// `n` binary vertex records from byte `pos`, little- or big-endian.
fn binary_vertices(
    path: &Path,
    bytes: &[u8],
    pos: usize,
    layout: &Layout,
    n: usize,
    le: bool,
) -> Result<Vec<DVec3>> {
    let record = layout.record;
    let need = n as u128 * record as u128;
    if need > (bytes.len() - pos) as u128 {
        return Err(Error::input(path, 0, "vertex", format!(
            "header declares {n} vertices of {record} bytes ({need} bytes from byte {pos}), the file holds {}",
            bytes.len() - pos
        )));
    }
    let mut pts = Vec::with_capacity(n);
    for i in 0..n {
        let base = pos + i * record;
        let mut p = [0.0; 3];
        for (a, &(o, _, size)) in layout.xyz.iter().enumerate() {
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
    Ok(pts)
}
