//! OctoMap scan graphs: the binary `.graph` (`ScanGraph::writeBinary`) and
//! the plain-text log that `log2graph` reads (`ScanGraph::readPlainASCII`).
//!
//! Binary layout, little endian (OctoMap writes its native ints and doubles):
//!
//! ```text
//! u32 n_nodes
//! n_nodes x node:
//!   u32 n_points, n_points x (i32 3, f64 x, f64 y, f64 z)   points, sensor frame
//!   i32 3, f64 x, f64 y, f64 z                              pose translation
//!   i32 4, f64 w, f64 x, f64 y, f64 z                       pose rotation
//!   u32 id
//! u32 n_edges, then edges (u32 first, u32 second, pose 64 bytes, f64 weight)
//! ```
//!
//! OctoMap stores the points as `float`, so they are rounded to f32 here as
//! OctoMap does when it reads them. Each node becomes one point cloud seen
//! from the pose's translation (`graph2tree` inserts it the same way).
//!
//! The text log: `NODE x y z roll pitch yaw` starts a scan, each following
//! `x y z` line is a point of it; `#` comments and blank lines are skipped.

use crate::error::{shown, Error, Result};
use crate::sensor::PointCloud;
use glam::{DQuat, DVec3, EulerRot};
use std::path::Path;

/// Bytes of a node's pose: translation (4 + 24) and rotation (4 + 32).
const POSE_BYTES: usize = 28 + 36;
const POINT_BYTES: usize = 28;
const EDGE_BYTES: usize = 8 + POSE_BYTES + 8;

/// A `.graph` starts with a node count, then the first node's point count,
/// then that point's dimension tag 3 (or, with no points, the pose's 3).
pub fn looks_like_graph(bytes: &[u8]) -> bool {
    bytes.len() >= 12 && u32_at(bytes, 8) == 3 && u32_at(bytes, 0) > 0
}

fn u32_at(b: &[u8], off: usize) -> u32 {
    u32::from_le_bytes(b[off..off + 4].try_into().unwrap())
}

/// Reads the binary layout from any byte stream of known length, checking
/// every count against the bytes left before it allocates.
struct Reader<'a, R: std::io::Read> {
    r: R,
    len: u64,
    pos: u64,
    path: &'a Path,
}

impl<R: std::io::Read> Reader<'_, R> {
    fn left(&self) -> u64 {
        self.len - self.pos
    }

    fn bytes<const N: usize>(&mut self, what: &str) -> Result<[u8; N]> {
        if self.left() < N as u64 {
            return Err(Error::input(
                self.path,
                0,
                what,
                format!(
                    "truncated at byte {}: {what} needs {N} bytes, {} left",
                    self.pos,
                    self.left()
                ),
            ));
        }
        let mut b = [0u8; N];
        self.r
            .read_exact(&mut b)
            .map_err(|e| Error::io(self.path, e))?;
        self.pos += N as u64;
        Ok(b)
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(self.bytes::<4>(what)?))
    }

    fn vector<const N: usize>(&mut self, what: &str) -> Result<[f64; N]> {
        let at = self.pos;
        let tag = self.u32(what)?;
        if tag != N as u32 {
            return Err(Error::input(
                self.path,
                0,
                what,
                format!("dimension tag at byte {at} is {tag}, expected {N} (not an OctoMap .graph, or corrupt)"),
            ));
        }
        let mut v = [0.0; N];
        for x in v.iter_mut() {
            *x = f64::from_le_bytes(self.bytes::<8>(what)?);
        }
        Ok(v)
    }
}

impl<R: std::io::Read> Reader<'_, R> {
    /// `n` points (the caller checked they fit), read as one block.
    fn points(&mut self, n: usize) -> Result<Vec<DVec3>> {
        let at = self.pos;
        let mut block =
            crate::limits::try_filled(n * POINT_BYTES, 0u8, "scan graph node's points")?;
        self.r
            .read_exact(&mut block)
            .map_err(|e| Error::io(self.path, e))?;
        self.pos += block.len() as u64;
        let records = block.chunks_exact(POINT_BYTES);
        if let Some(k) = records.clone().position(|p| u32_at(p, 0) != 3) {
            let tag = u32_at(&block[k * POINT_BYTES..], 0);
            let at = at + (k * POINT_BYTES) as u64;
            return Err(Error::input(
                self.path,
                0,
                "point",
                format!("dimension tag at byte {at} is {tag}, expected 3 (not an OctoMap .graph, or corrupt)"),
            ));
        }
        let f = |p: &[u8], i: usize| {
            f64::from_le_bytes(p[4 + 8 * i..12 + 8 * i].try_into().unwrap()) as f32 as f64
        };
        Ok(records
            .map(|p| DVec3::new(f(p, 0), f(p, 1), f(p, 2)))
            .collect())
    }
}

/// Parses a binary scan graph held in memory.
pub fn read_graph(path: &Path, bytes: &[u8]) -> Result<Vec<PointCloud>> {
    let mut clouds = Vec::new();
    parse_graph(path, bytes, bytes.len() as u64, &mut |c| {
        clouds.push(c);
        Ok(())
    })?;
    Ok(clouds)
}

/// Reads a binary scan graph file a node at a time, handing each node's
/// cloud to `sink`: the file is never held whole. A thread of its own reads
/// and parses the next node while `sink` maps this one.
pub fn for_each_node(path: &Path, sink: &mut dyn FnMut(PointCloud) -> Result<()>) -> Result<()> {
    // A pipe's length is not known: its counts are checked against the
    // limits alone, and the edges against what follows them.
    let len = if super::stream::is_stream(path) {
        UNKNOWN_LEN
    } else {
        std::fs::metadata(path)
            .map_err(|e| Error::io(path, e))?
            .len()
    };
    let r = super::open(path)?;
    std::thread::scope(|s| {
        let (tx, rx) = std::sync::mpsc::sync_channel(1);
        let reader = s.spawn(move || {
            // A send fails only when the sink failed and its end is gone.
            parse_graph(path, r, len, &mut |c| {
                tx.send(c)
                    .map_err(|_| Error::Internal("graph reader stopped".into()))
            })
        });
        let mapped = rx.iter().try_for_each(&mut *sink);
        drop(rx);
        let read = reader
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        // The sink's error first: the reader's is then only that it stopped.
        mapped.and(read)
    })
}

/// The length of a stream that does not say it (a pipe).
const UNKNOWN_LEN: u64 = u64::MAX;

/// The parser behind [`read_graph`] and [`for_each_node`]: `len` bytes from
/// `r` ([`UNKNOWN_LEN`]: up to its end).
fn parse_graph(
    path: &Path,
    r: impl std::io::BufRead,
    len: u64,
    sink: &mut dyn FnMut(PointCloud) -> Result<()>,
) -> Result<()> {
    let mut r = Reader {
        r,
        len,
        pos: 0,
        path,
    };
    let n = r.u32("node count")? as u64;
    // Every node is at least 4 + 64 + 4 bytes: refuse counts the file cannot hold.
    if n > len / (8 + POSE_BYTES) as u64 {
        return Err(Error::input(
            path,
            0,
            "node count",
            format!("node count {n} at byte 0 is more than a {len}-byte file can hold"),
        ));
    }
    for i in 0..n {
        let at = r.pos;
        let np = r.u32("point count")? as u64;
        if np > r.left() / POINT_BYTES as u64 {
            return Err(Error::input(
                path,
                0,
                "point count",
                format!(
                    "node {i} at byte {at} declares {np} points but only {} bytes are left",
                    r.left()
                ),
            ));
        }
        let limit = crate::limits::Limit::Points;
        if np > limit.value() {
            return Err(Error::input(
                path,
                0,
                "point count",
                format!(
                    "node {i} at byte {at} declares {np} points; {}",
                    limit.hint()
                ),
            ));
        }
        let points = r.points(np as usize)?;
        let t = r.vector::<3>("pose translation")?;
        let q = r.vector::<4>("pose rotation")?;
        r.u32("node id")?;
        let translation = DVec3::from(t.map(|v| v as f32 as f64));
        let q = q.map(|v| v as f32 as f64);
        let rotation = DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
        if !(translation.is_finite() && rotation.is_finite()) || rotation.length() < 1e-9 {
            return Err(Error::input(
                path,
                0,
                "pose",
                format!("node {i} at byte {at}: pose {t:?} {q:?} is not finite or not a rotation"),
            ));
        }
        sink(PointCloud {
            points,
            sensor_origin: DVec3::ZERO,
            translation,
            rotation: rotation.normalize(),
        })?;
    }
    // Edges are optional trailing data for mapping; check they fit.
    let more = if len == UNKNOWN_LEN {
        !r.r.fill_buf().map_err(|e| Error::io(path, e))?.is_empty()
    } else {
        r.left() > 0
    };
    if more {
        let at = r.pos;
        let m = r.u32("edge count")? as u64;
        let left = if len == UNKNOWN_LEN {
            // What follows, read up to one byte past what the edges need.
            let need = m.saturating_mul(EDGE_BYTES as u64);
            std::io::copy(
                &mut std::io::Read::take(&mut r.r, need.saturating_add(1)),
                &mut std::io::sink(),
            )
            .map_err(|e| Error::io(path, e))?
        } else {
            r.left()
        };
        if m.checked_mul(EDGE_BYTES as u64) != Some(left) {
            return Err(Error::input(
                path,
                0,
                "edge count",
                format!(
                    "{m} edges at byte {at} need {} bytes but {left} follow",
                    m as u128 * EDGE_BYTES as u128
                ),
            ));
        }
    }
    Ok(())
}

/// Writes clouds as a binary scan graph OctoMap reads (`graph2tree`), with
/// no edges: each cloud's points in its sensor frame, its pose as the node's.
/// OctoMap keeps f32 coordinates; a cloud whose sensor origin is not zero is
/// refused (a node's scan is seen from its pose's translation).
pub fn encode_graph(clouds: &[PointCloud]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let vec3 = |out: &mut Vec<u8>, v: [f64; 3]| {
        out.extend_from_slice(&3u32.to_le_bytes());
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
    };
    out.extend_from_slice(&(clouds.len() as u32).to_le_bytes());
    for (id, c) in clouds.iter().enumerate() {
        if c.sensor_origin != DVec3::ZERO {
            return Err(Error::Invalid {
                what: "scan graph",
                reason: format!("cloud {id} has a sensor origin off its pose"),
            });
        }
        out.extend_from_slice(&(c.points.len() as u32).to_le_bytes());
        for p in &c.points {
            vec3(&mut out, p.to_array());
        }
        vec3(&mut out, c.translation.to_array());
        out.extend_from_slice(&4u32.to_le_bytes());
        let q = c.rotation;
        for x in [q.w, q.x, q.y, q.z] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.extend_from_slice(&(id as u32).to_le_bytes());
    }
    out.extend_from_slice(&0u32.to_le_bytes());
    Ok(out)
}

/// Writes clouds as a binary scan graph (see [`encode_graph`]).
pub fn write_graph(path: &Path, clouds: &[PointCloud]) -> Result<()> {
    super::write_atomic(path, &encode_graph(clouds)?)
}

/// Parses OctoMap's plain-text scan log. Under `skip_bad` a bad point line
/// is skipped; a bad NODE line skips its whole scan.
pub fn read_graph_log(
    path: &Path,
    text: &str,
    skip_bad: bool,
) -> Result<(Vec<PointCloud>, Vec<Error>)> {
    let mut clouds: Vec<PointCloud> = Vec::new();
    let mut skipped = Vec::new();
    // None: no NODE yet, or the current NODE line was bad (skip its points).
    let mut current: Option<bool> = None;
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let is_node = t.starts_with("NODE");
        let v = match log_numbers(path, line_no, t, is_node) {
            Ok(v) => v,
            Err(e) if skip_bad => {
                skipped.push(e);
                if is_node {
                    current = Some(false);
                }
                continue;
            }
            Err(e) => return Err(e),
        };
        if is_node {
            clouds.push(PointCloud {
                points: Vec::new(),
                sensor_origin: DVec3::ZERO,
                translation: DVec3::new(v[0], v[1], v[2]),
                // OctoMap's Quaternion(roll, pitch, yaw) is Rz(yaw) Ry(pitch) Rx(roll).
                rotation: DQuat::from_euler(EulerRot::ZYX, v[5], v[4], v[3]),
            });
            current = Some(true);
            continue;
        }
        match current {
            Some(true) => {
                let cloud = clouds.last_mut().expect("a NODE came first");
                add_log_point(path, line_no, cloud, DVec3::new(v[0], v[1], v[2]))?;
            }
            Some(false) => {}
            None => {
                let e = Error::input(
                    path,
                    line_no,
                    "NODE",
                    "a point before the first `NODE x y z roll pitch yaw` line",
                );
                if !skip_bad {
                    return Err(e);
                }
                skipped.push(e);
            }
        }
    }
    Ok((clouds, skipped))
}

/// The numbers of one log line: `x y z roll pitch yaw` after `NODE`, else
/// a point's `x y z`; each finite, and nothing after them.
fn log_numbers(path: &Path, line_no: usize, t: &str, is_node: bool) -> Result<Vec<f64>> {
    let mut toks = t.split_whitespace();
    if is_node {
        toks.next();
    }
    let names: &[&str] = if is_node {
        &["x", "y", "z", "roll", "pitch", "yaw"]
    } else {
        &["x", "y", "z"]
    };
    let v = names
        .iter()
        .map(|&f| {
            let tok = toks.next().ok_or_else(|| {
                Error::input(
                    path,
                    line_no,
                    f,
                    format!("truncated line: `{f}` is missing"),
                )
            })?;
            let v: f64 = tok.parse().map_err(|_| {
                Error::input(path, line_no, f, format!("{} is not a number", shown(tok)))
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(Error::input(path, line_no, f, format!("{v} is not finite")))
            }
        })
        .collect::<Result<Vec<f64>>>()?;
    match toks.next() {
        Some(extra) => Err(Error::input(
            path,
            line_no,
            "",
            format!("unexpected extra field {}", shown(extra)),
        )),
        None => Ok(v),
    }
}

/// Adds a point to the current NODE's cloud, within the points limit.
fn add_log_point(path: &Path, line_no: usize, cloud: &mut PointCloud, p: DVec3) -> Result<()> {
    let limit = crate::limits::Limit::Points;
    if cloud.points.len() as u64 >= limit.value() {
        return Err(Error::input(
            path,
            line_no,
            "",
            format!(
                "more points in one NODE than a cloud may hold; {}",
                limit.hint()
            ),
        ));
    }
    cloud.points.push(p);
    Ok(())
}
