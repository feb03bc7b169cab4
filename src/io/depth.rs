//! Depth image sequences (the 3DMatch / SUN3D layout): `frame-*.depth.png`
//! 16-bit greyscale depth, `frame-*.pose.txt` 4x4 camera-to-world matrices
//! beside them, and `camera-intrinsics.txt` (3x3 K) in the directory or the
//! folder above it: 3DMatch ships a scene folder holding the intrinsics and
//! `seq-01/`, `seq-02/`, … of frames, read in that order.
//!
//! A pixel (u, v) with raw depth d > 0 is the camera-frame point (x right,
//! y down, z forward) `z = d * scale, x = (u - cx) z / fx, y = (v - cy) z / fy`,
//! as the dataset's own fusion code back-projects (the camera sensor's
//! [`Intrinsics::backproject`], the one formula). Raw 0 is "no reading"; depths past `trunc` are dropped.

use super::pose::{pose_file_beside, read_pose_matrix};
use crate::error::{Error, Result};
use crate::sensor::Intrinsics;
use crate::sensor::PointCloud;
use glam::DVec3;
use std::path::{Path, PathBuf};

/// How depth images become points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthOptions {
    /// Metres per raw depth unit (3DMatch: millimetres, 0.001).
    pub scale: f64,
    /// Depths beyond this (metres) are dropped; None keeps all.
    pub trunc: Option<f64>,
    /// Use every `stride`-th pixel in each direction.
    pub stride: u32,
}

impl Default for DepthOptions {
    fn default() -> Self {
        DepthOptions {
            scale: 0.001,
            trunc: None,
            stride: 1,
        }
    }
}

/// The camera intrinsics file a depth directory holds.
pub const INTRINSICS_FILE: &str = "camera-intrinsics.txt";

/// Reads a 3x3 camera matrix (the intrinsics file).
pub fn read_intrinsics(path: &Path) -> Result<Intrinsics> {
    let text = super::read_text(path)?;
    let mut k = Vec::new();
    for (i, line) in text.lines().enumerate() {
        for t in line.split_whitespace() {
            let v: f64 = t
                .parse()
                .map_err(|_| Error::input(path, i + 1, "K", format!("`{t}` is not a number")))?;
            k.push(v);
        }
    }
    if k.len() != 9 {
        return Err(Error::input(
            path,
            0,
            "K",
            format!(
                "intrinsics hold a 3x3 matrix (9 numbers), this file {}",
                k.len()
            ),
        ));
    }
    let ki = Intrinsics {
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
    };
    ki.validate()
        .map_err(|e| Error::input(path, 0, "K", e.to_string()))?;
    Ok(ki)
}

impl DepthOptions {
    /// Scale finite and > 0, trunc (if any) > 0, stride >= 1.
    pub fn check(&self) -> Result<()> {
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return Err(Error::Invalid {
                what: "depth scale",
                reason: format!("{} must be finite and > 0", crate::error::num(self.scale)),
            });
        }
        if let Some(t) = self.trunc.filter(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(Error::Invalid {
                what: "depth truncation",
                reason: format!("{} m must be finite and > 0", crate::error::num(t)),
            });
        }
        if self.stride == 0 {
            return Err(Error::Invalid {
                what: "depth stride",
                reason: "0 must be at least 1 (1 uses every pixel)".into(),
            });
        }
        Ok(())
    }
}

/// Where a depth input's frames and camera intrinsics are.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthSource {
    /// The intrinsics file the frames share.
    pub intrinsics: PathBuf,
    /// The frames' PNGs, in order.
    pub frames: Vec<PathBuf>,
}

fn is_frame(p: &Path) -> bool {
    p.to_string_lossy().ends_with(".depth.png")
}

/// A directory's entries that `keep` takes, in natural order (`2` before
/// `10`).
fn entries(dir: &Path, keep: impl Fn(&Path) -> bool) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| keep(p))
        .collect();
    v.sort_by(|a, b| super::natural_order(a, b));
    Ok(v)
}

/// The `seq-*` folders of a 3DMatch scene folder, in order.
fn sequences(dir: &Path) -> Result<Vec<PathBuf>> {
    entries(dir, |p| {
        p.is_dir()
            && p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("seq-"))
    })
}

/// The frames of a directory: its own `*.depth.png`, or else those of each
/// of its `seq-*` folders in turn (a 3DMatch scene folder as it ships).
fn frames_of_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    let own = entries(dir, is_frame)?;
    if !own.is_empty() {
        return Ok(own);
    }
    let mut all = Vec::new();
    for seq in sequences(dir)? {
        all.extend(entries(&seq, is_frame)?);
    }
    if all.is_empty() {
        return Err(Error::input(
            dir,
            0,
            "",
            "directory holds no *.depth.png frames, nor seq-* folders of them",
        ));
    }
    Ok(all)
}

/// The intrinsics file beside the frames of `dir`, or in the folder above
/// (3DMatch keeps it in the scene folder, its frames in `seq-01/`).
fn find_intrinsics(dir: &Path) -> Option<PathBuf> {
    let here = dir.join(INTRINSICS_FILE);
    if here.is_file() {
        return Some(here);
    }
    let up = dir.parent()?.join(INTRINSICS_FILE);
    up.is_file().then_some(up)
}

/// Whether `dir` is a depth sequence: frames or `seq-*` folders of them,
/// with intrinsics found as [`depth_source`] finds them (or a bare
/// intrinsics file, which reading then reports on).
pub fn is_depth_dir(dir: &Path) -> bool {
    dir.join(INTRINSICS_FILE).is_file()
        || (find_intrinsics(dir).is_some() && frames_of_dir(dir).is_ok())
}

/// The frames and intrinsics of a depth input: a folder of frames, a
/// 3DMatch scene folder (its `seq-*` folders in order), or one frame's PNG.
/// The intrinsics are `intrinsics` when given, else found beside the
/// frames or in the folder above.
pub fn depth_source(path: &Path, intrinsics: Option<&Path>) -> Result<DepthSource> {
    let (dir, frames) = if path.is_dir() {
        (path.to_path_buf(), frames_of_dir(path)?)
    } else {
        if !path.is_file() {
            return Err(Error::io(
                path,
                std::io::Error::from(std::io::ErrorKind::NotFound),
            ));
        }
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        (dir.to_path_buf(), vec![path.to_path_buf()])
    };
    let intrinsics = match intrinsics {
        Some(k) => k.to_path_buf(),
        None => find_intrinsics(&dir).ok_or_else(|| {
            Error::input(
                path,
                0,
                "intrinsics",
                format!(
                    "no {INTRINSICS_FILE} in {} or the folder above it: give the camera \
                     matrix with --intrinsics FILE",
                    dir.display()
                ),
            )
        })?,
    };
    Ok(DepthSource { intrinsics, frames })
}

/// Reads a directory of frames (or one frame's PNG). Under `skip_bad`, a
/// frame that fails (bad PNG, wrong bit depth, bad pose) is skipped.
pub fn load_depth(
    path: &Path,
    opts: &DepthOptions,
    skip_bad: bool,
) -> Result<(Vec<PointCloud>, Vec<Error>)> {
    let mut clouds = Vec::new();
    let source = depth_source(path, None)?;
    let skipped = for_each_frame(&source, opts, skip_bad, |c| {
        clouds.push(c);
        Ok(())
    })?;
    Ok((clouds, skipped))
}

/// Like [`load_depth`], but hands each frame's cloud to `f` as soon as it is
/// read, so a long sequence never has to fit in memory at once. Returns the
/// frames skipped under `skip_bad`.
pub fn for_each_frame(
    source: &DepthSource,
    opts: &DepthOptions,
    skip_bad: bool,
    mut f: impl FnMut(PointCloud) -> Result<()>,
) -> Result<Vec<Error>> {
    opts.check()?;
    let k = read_intrinsics(&source.intrinsics)?;
    let mut skipped = Vec::new();
    for png in &source.frames {
        match load_frame(png, &k, opts) {
            Ok(c) => f(c)?,
            Err(e) if skip_bad => skipped.push(e),
            Err(e) => return Err(e),
        }
    }
    Ok(skipped)
}

/// The camera-frame points of a `w` x `h` depth image: `depth(u, v)` is a
/// pixel's depth in metres, None where it has no reading. Every
/// `opts.stride`-th pixel is used; depths past `opts.trunc` are dropped.
pub fn depth_points(
    w: u32,
    h: u32,
    k: &Intrinsics,
    opts: &DepthOptions,
    depth: impl Fn(u32, u32) -> Option<f64>,
) -> Vec<DVec3> {
    let stride = opts.stride.max(1) as usize;
    let mut points = Vec::with_capacity((w as usize * h as usize) / stride.pow(2));
    for v in (0..h).step_by(stride) {
        for u in (0..w).step_by(stride) {
            let Some(z) = depth(u, v) else {
                continue;
            };
            if opts.trunc.is_some_and(|t| z > t) {
                continue;
            }
            points.push(k.backproject(u, v, z));
        }
    }
    points
}

/// One frame: its PNG (must be 16-bit greyscale) and its pose file.
pub fn load_frame(png: &Path, k: &Intrinsics, opts: &DepthOptions) -> Result<PointCloud> {
    let bytes = std::fs::read(png).map_err(|e| Error::io(png, e))?;
    let reader =
        image::ImageReader::with_format(std::io::Cursor::new(&bytes), image::ImageFormat::Png);
    let img = reader
        .decode()
        .map_err(|e| Error::input(png, 0, "png", format!("not a readable PNG: {e}")))?;
    let color = img.color();
    let Some(depth) = img.as_luma16() else {
        return Err(Error::input(
            png,
            0,
            "png",
            format!("depth images must be 16-bit greyscale (L16), this one is {color:?}"),
        ));
    };
    let pose = read_pose_matrix(&pose_file_beside(png))?;
    let (w, h) = depth.dimensions();
    let points = depth_points(w, h, k, opts, |u, v| {
        let d = depth.get_pixel(u, v).0[0];
        (d != 0).then_some(d as f64 * opts.scale)
    });
    Ok(PointCloud {
        points,
        sensor_origin: DVec3::ZERO,
        translation: pose.translation,
        rotation: pose.rotation,
    })
}
