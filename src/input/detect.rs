//! Which format a scan input is, and so which map (2D or 3D) it belongs in.

use super::InputOptions;
use crate::config::Dims;
use crate::error::{Error, Result};
use crate::sim;
use std::path::Path;

/// Where a scan set came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputFormat {
    /// A scene file, simulated on the fly.
    Scene,
    /// A CARMEN log (FLASER / ROBOTLASER1), plain or bzip2.
    Carmen,
    /// An OctoMap binary scan graph (`.graph`).
    Graph,
    /// OctoMap's plain-text scan log (`NODE x y z roll pitch yaw`, then points).
    GraphLog,
    /// A PCD point cloud (ascii or binary).
    Pcd,
    /// A PLY point cloud (ascii or binary little/big endian).
    Ply,
    /// 16-bit depth PNGs with 4x4 pose files and camera intrinsics (a
    /// directory, or one frame's PNG).
    Depth,
    /// A ROS 2 bag: MCAP, SQLite3 (`.db3`), or a rosbag2 directory.
    Bag,
}

const CARMEN_TAGS: &[&str] = &[
    "FLASER",
    "RLASER",
    "ROBOTLASER1",
    "ODOM",
    "PARAM",
    "SYNC",
    "NEFF",
    "TRUEPOS",
];

/// Guesses the format from a file's (decompressed) bytes first and its name
/// second: the content is what the readers depend on, and `.log` alone is
/// both a CARMEN log and an OctoMap scan log.
pub fn detect_format(path: &Path, bytes: &[u8]) -> Result<InputFormat> {
    if path.is_dir() {
        return Ok(InputFormat::Depth);
    }
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref() == Some("toml") {
        return Ok(InputFormat::Scene);
    }
    if bytes.is_empty() {
        return Err(Error::input(path, 0, "", "file is empty"));
    }
    if crate::io::bag::storage::kind_of_bytes(bytes).is_some() {
        return Ok(InputFormat::Bag);
    }
    // Text formats may start with a byte order mark.
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    if bytes.starts_with(b"\x89PNG") {
        return depth_png(path, bytes);
    }
    if bytes.starts_with(b"ply") {
        return Ok(InputFormat::Ply);
    }
    if crate::io::bt::is_bt(bytes) || crate::io::ot::is_ot(bytes) || crate::io::occ::is_occ(bytes) {
        return Err(Error::input(
            path,
            0,
            "format",
            "this is a map, not scans: read it with `occmap info`, `render` or `export`",
        ));
    }
    if crate::io::graph::looks_like_graph(bytes) || ext.as_deref() == Some("graph") {
        return Ok(InputFormat::Graph);
    }
    // Text formats: look at the first data line.
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(64 * 1024)]);
    let first = head
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && (!l.starts_with('#') || l.starts_with("# .PCD")));
    let word = first.and_then(|l| l.split_whitespace().next());
    match word {
        // "# .PCD v0.7" is the only comment line kept above.
        Some("#" | "VERSION" | "FIELDS") => return Ok(InputFormat::Pcd),
        Some("NODE") => return Ok(InputFormat::GraphLog),
        Some(w) if CARMEN_TAGS.contains(&w) => return Ok(InputFormat::Carmen),
        _ => {}
    }
    if ext.as_deref() == Some("pcd") {
        return Ok(InputFormat::Pcd);
    }
    match word {
        None => Err(Error::input(path, 0, "", "file is empty")),
        Some(_) => Err(Error::input(
            path,
            0,
            "format",
            format!(
                "unknown scan format (supported: {}); use --format to force one",
                crate::choice::names::<InputFormat>()
            ),
        )),
    }
}

/// What one input path is: a directory of cloud files, or one format (a
/// depth sequence, whether a directory or one frame, is `Depth`). The one
/// place an input's format is decided: `--format`, then the directory's
/// contents, then the file's bytes and name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Source {
    CloudDir,
    File(InputFormat),
}

pub(super) fn source_of(path: &Path, opts: &InputOptions) -> Result<Source> {
    if let Some(f) = opts.format {
        return Ok(Source::File(f));
    }
    if path.is_dir() && crate::io::bag::is_bag(path) {
        return Ok(Source::File(InputFormat::Bag));
    }
    if path.is_dir() {
        return Ok(if crate::io::depth::is_depth_dir(path) {
            Source::File(InputFormat::Depth)
        } else {
            Source::CloudDir
        });
    }
    let head = crate::io::read_prefix(path, 64 * 1024)?;
    detect_format(path, &head).map(Source::File)
}

/// The map an input belongs in, told from its format without reading it
/// whole: CARMEN logs and scenes without a 3D sensor are planar, everything
/// else is 3D. An input whose format cannot be told counts as planar;
/// reading it reports why.
pub fn input_dims(path: &Path, opts: &InputOptions) -> Dims {
    told_dims(path, opts).unwrap_or(Dims::Two)
}

/// [`input_dims`], None when the format cannot be told.
fn told_dims(path: &Path, opts: &InputOptions) -> Option<Dims> {
    let scene_3d = || crate::io::read_text(path).is_ok_and(|t| sim::is_3d_scene(&t));
    match source_of(path, opts) {
        Err(_) => None,
        Ok(Source::File(InputFormat::Scene)) if scene_3d() => Some(Dims::Three),
        Ok(Source::File(InputFormat::Bag)) => Some(crate::io::bag::dims(path, &opts.bag)),
        Ok(Source::File(InputFormat::Scene | InputFormat::Carmen)) => Some(Dims::Two),
        Ok(_) => Some(Dims::Three),
    }
}

/// The map a set of inputs makes: planar inputs a 2D map, 3D inputs a 3D
/// map. Planar and 3D inputs together are refused: a planar scan has no
/// height to stand at in a 3D map (it would be drawn into one layer).
pub fn map_dims(paths: &[impl AsRef<Path>], opts: &InputOptions) -> Result<Dims> {
    let (mut planar, mut solid) = (None, None);
    for p in paths {
        match told_dims(p.as_ref(), opts) {
            Some(Dims::Two) => planar = planar.or(Some(p.as_ref())),
            Some(Dims::Three) => solid = solid.or(Some(p.as_ref())),
            None => {}
        }
    }
    match (planar, solid) {
        (Some(two), Some(three)) => Err(Error::input(
            two,
            0,
            "input",
            format!(
                "a planar (2D) input, but {} is 3D: map 2D and 3D inputs separately",
                three.display()
            ),
        )),
        (_, Some(_)) => Ok(Dims::Three),
        _ => Ok(Dims::Two),
    }
}

/// A PNG is a depth frame only if it is 16-bit greyscale (its IHDR says so
/// at bytes 24 and 25): an 8-bit picture, such as an occupancy image, is
/// refused for what it is rather than asked for camera intrinsics.
fn depth_png(path: &Path, bytes: &[u8]) -> Result<InputFormat> {
    let (depth, colour) = (bytes.get(24).copied(), bytes.get(25).copied());
    if depth == Some(16) && colour == Some(0) {
        return Ok(InputFormat::Depth);
    }
    let kind = match colour {
        Some(0) => "greyscale",
        Some(2) => "RGB",
        Some(3) => "palette",
        Some(4) => "greyscale with alpha",
        Some(6) => "RGBA",
        _ => "unreadable",
    };
    let bits = depth.map_or(String::new(), |d| format!("{d}-bit "));
    Err(Error::input(
        path,
        0,
        "format",
        format!(
            "not a depth image: this PNG is {bits}{kind}, depth frames are 16-bit greyscale \
             (an occupancy picture is not a scan input)"
        ),
    ))
}

impl crate::choice::Choice for InputFormat {
    const VALUES: &'static [crate::choice::Named<Self>] = &[
        crate::choice::named(
            InputFormat::Scene,
            "scene",
            "A scene file, simulated on the fly",
        ),
        crate::choice::named(
            InputFormat::Carmen,
            "carmen",
            "A CARMEN log (FLASER / ROBOTLASER1), plain or bzip2",
        ),
        crate::choice::named(
            InputFormat::Graph,
            "graph",
            "An OctoMap binary scan graph (`.graph`)",
        ),
        crate::choice::named(
            InputFormat::GraphLog,
            "graph-log",
            "OctoMap's plain-text scan log (`NODE x y z roll pitch yaw`, then points)",
        ),
        crate::choice::named(
            InputFormat::Pcd,
            "pcd",
            "A PCD point cloud (ascii or binary)",
        ),
        crate::choice::named(
            InputFormat::Ply,
            "ply",
            "A PLY point cloud (ascii or binary little/big endian)",
        ),
        crate::choice::named(
            InputFormat::Depth,
            "depth",
            "16-bit depth PNGs with 4x4 pose files and camera intrinsics (a directory, or one \
             frame's PNG)",
        ),
        crate::choice::named(
            InputFormat::Bag,
            "bag",
            "A ROS 2 bag: MCAP, SQLite3 (`.db3`), or a rosbag2 directory",
        ),
    ];
}
