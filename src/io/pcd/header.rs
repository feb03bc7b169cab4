//! The PCD header: keywords up to DATA, checked against each other, and
//! where x, y and z lie in a point.

use super::super::header::HeaderLines;
use crate::error::{Error, Result};
use crate::geometry::Pose3;
use glam::{DQuat, DVec3};
use std::path::Path;

pub(super) struct Field {
    pub(super) name: String,
    pub(super) size: usize,
    pub(super) kind: char,
    pub(super) count: usize,
}

/// A parsed header: the fields, the point count, the pose, and where and
/// how the data is stored.
pub(super) struct Header {
    pub(super) fields: Vec<Field>,
    pub(super) points: usize,
    pub(super) pose: Pose3,
    pub(super) data_kind: String,
    /// First byte of the data.
    pub(super) data_start: usize,
    /// Lines up to and including DATA.
    pub(super) lines: usize,
    /// Line of each keyword, for errors found after the header is read.
    pub(super) line_of: Vec<(&'static str, usize)>,
}

impl Header {
    /// The line a keyword was on (the last, if repeated; 0 if absent).
    pub(super) fn at_line(&self, key: &str) -> usize {
        self.line_of
            .iter()
            .rev()
            .find(|(k, _)| *k == key)
            .map_or(0, |(_, l)| *l)
    }
}

/// Where x, y and z are in a point: (byte offset in a binary record,
/// column in an ascii row, size), and the record's and row's lengths.
pub(super) struct Layout {
    pub(super) xyz: Vec<(usize, usize, usize)>,
    pub(super) record: usize,
    pub(super) columns: usize,
}

/// The keyword lines as read, before they are checked against each other.
#[derive(Default)]
struct Keywords {
    names: Vec<String>,
    sizes: Vec<usize>,
    types: Vec<char>,
    counts: Vec<usize>,
    width: Option<usize>,
    height: Option<usize>,
    points: Option<usize>,
    pose: Option<Pose3>,
    line_of: Vec<(&'static str, usize)>,
}

impl Keywords {
    /// Takes one keyword line (`key` and the words after it). Gives the DATA
    /// kind once the DATA line is reached.
    fn take(
        &mut self,
        path: &Path,
        line_no: usize,
        key: &str,
        rest: &[&str],
    ) -> Result<Option<String>> {
        let num = |f: &str, v: &str| -> Result<usize> {
            v.parse().map_err(|_| {
                Error::input(
                    path,
                    line_no,
                    f,
                    format!("`{v}` is not a whole number of at most {}", usize::MAX),
                )
            })
        };
        let first = rest.first().unwrap_or(&"");
        let mut at = |k: &'static str| self.line_of.push((k, line_no));
        match key {
            "VERSION" => {}
            "FIELDS" => {
                at("FIELDS");
                self.names = rest.iter().map(|s| s.to_string()).collect()
            }
            "SIZE" => {
                at("SIZE");
                self.sizes = rest.iter().map(|v| num("SIZE", v)).collect::<Result<_>>()?
            }
            "TYPE" => {
                at("TYPE");
                self.types = rest
                    .iter()
                    .map(|v| v.chars().next().unwrap_or('?'))
                    .collect()
            }
            "COUNT" => {
                at("COUNT");
                self.counts = rest
                    .iter()
                    .map(|v| num("COUNT", v))
                    .collect::<Result<_>>()?
            }
            "WIDTH" => {
                at("WIDTH");
                self.width = Some(num("WIDTH", first)?)
            }
            "HEIGHT" => {
                at("HEIGHT");
                self.height = Some(num("HEIGHT", first)?)
            }
            "POINTS" => {
                at("POINTS");
                self.points = Some(num("POINTS", first)?)
            }
            "VIEWPOINT" => self.pose = Some(viewpoint(path, line_no, rest)?),
            "DATA" => return Ok(Some(first.to_string())),
            other => {
                return Err(Error::input(
                    path,
                    line_no,
                    other,
                    format!("unknown PCD header keyword `{other}`"),
                ))
            }
        }
        Ok(None)
    }
}

/// Reads the header lines up to DATA, then checks them against each other.
pub(super) fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let mut lines = HeaderLines::new(bytes);
    let mut k = Keywords::default();
    let data_kind = loop {
        let Some(l) = lines.next_line() else {
            return Err(Error::input(
                path,
                lines.number(),
                "DATA",
                format!("header ends at byte {} without a DATA line", lines.offset()),
            ));
        };
        let line = std::str::from_utf8(l.bytes).map_err(|_| {
            Error::input(
                path,
                l.number,
                "",
                format!(
                    "header line at byte {} is not text (a binary file passed as PCD?)",
                    l.start
                ),
            )
        })?;
        let mut t = line.split_whitespace();
        let Some(key) = t.next() else { continue };
        if key.starts_with('#') {
            continue;
        }
        let rest: Vec<&str> = t.collect();
        if let Some(kind) = k.take(path, l.number, key, &rest)? {
            break kind;
        }
    };
    let mut h = Header {
        fields: Vec::new(),
        points: 0,
        pose: k.pose.unwrap_or(Pose3 {
            translation: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
        }),
        data_kind,
        data_start: lines.offset(),
        lines: lines.number(),
        line_of: k.line_of,
    };
    h.fields = fields_of(path, &h, k.names, k.sizes, k.types, k.counts)?;
    h.points = point_count(path, &h, k.width, k.height, k.points)?;
    Ok(h)
}

/// FIELDS, SIZE, TYPE and COUNT (default 1 each) as one list; they must
/// agree in length.
fn fields_of(
    path: &Path,
    h: &Header,
    names: Vec<String>,
    sizes: Vec<usize>,
    types: Vec<char>,
    mut counts: Vec<usize>,
) -> Result<Vec<Field>> {
    let n_fields = names.len();
    if counts.is_empty() {
        counts = vec![1; n_fields];
    }
    if sizes.len() != n_fields || types.len() != n_fields || counts.len() != n_fields {
        return Err(Error::input(
            path,
            h.at_line("FIELDS"),
            "FIELDS",
            format!(
                "FIELDS names {n_fields} fields but SIZE has {}, TYPE {}, COUNT {}",
                sizes.len(),
                types.len(),
                counts.len()
            ),
        ));
    }
    Ok((0..n_fields)
        .map(|i| Field {
            name: names[i].clone(),
            size: sizes[i],
            kind: types[i],
            count: counts[i],
        })
        .collect())
}

/// POINTS, or WIDTH x HEIGHT; when both are given they must agree.
fn point_count(
    path: &Path,
    h: &Header,
    width: Option<usize>,
    height: Option<usize>,
    points: Option<usize>,
) -> Result<usize> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let at_line = |key: &str| h.at_line(key);
    let (w, ht) = (width.unwrap_or(0), height.unwrap_or(1));
    let n = match points {
        Some(p) => p,
        None => w.checked_mul(ht).ok_or_else(|| {
            err(
                at_line("WIDTH"),
                "WIDTH",
                format!("WIDTH x HEIGHT = {w} x {ht} overflows"),
            )
        })?,
    };
    if width.is_some() && w.checked_mul(ht) != Some(n) {
        return Err(err(
            at_line("POINTS"),
            "POINTS",
            format!("POINTS {n} disagrees with WIDTH x HEIGHT = {w} x {ht}"),
        ));
    }
    Ok(n)
}

/// `VIEWPOINT tx ty tz qw qx qy qz`: the sensor pose.
fn viewpoint(path: &Path, line: usize, rest: &[&str]) -> Result<Pose3> {
    let err = |reason: &str| Error::input(path, line, "VIEWPOINT", reason);
    let v: Vec<f64> = rest
        .iter()
        .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .filter(|v: &Vec<f64>| v.len() == 7)
        .ok_or_else(|| err("expected 7 finite numbers: tx ty tz qw qx qy qz"))?;
    let q = DQuat::from_xyzw(v[4], v[5], v[6], v[3]);
    if q.length() < 1e-9 {
        return Err(err("the quaternion is zero"));
    }
    Ok(Pose3 {
        translation: DVec3::new(v[0], v[1], v[2]),
        rotation: q.normalize(),
    })
}

/// Offsets of x, y, z in a binary record and their index in an ascii row;
/// every sum and product is checked, so a header that declares absurd
/// sizes is an error instead of a wrapped offset.
pub(super) fn layout(path: &Path, h: &Header) -> Result<Layout> {
    let err = |line: usize, field: &str, reason: String| Error::input(path, line, field, reason);
    let at_line = |key: &str| h.at_line(key);
    let mut at = [None; 3];
    let (mut off, mut col) = (0usize, 0usize);
    for f in &h.fields {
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
    Ok(Layout {
        xyz,
        record: off,
        columns: col,
    })
}
