//! Files beside a picture that place it in the world.
//!
//! `.yaml` is ROS map_server's: `resolution` and `origin`, the world pose
//! (x, y, yaw) of the image's lower-left corner, with the thresholds that
//! read map_server greys back. `.pgw` is the ESRI world file GIS tools read:
//! six lines, pixel width, two rotation terms (0), minus the pixel height,
//! and the world coordinates of the centre of the top-left pixel.
//!
//! Both describe the whole image, the annotation band included (it lies
//! outside the map's cells). A picture meant to be loaded as a map by
//! map_server should be drawn with annotations off: map_server reads every
//! pixel as a cell, the band's text as obstacles.
//!
//! For slices across x or y the "world" of these files is the picture's
//! plane (for a y slice, +x right and +z up); a comment line in the YAML
//! says which plane.

use crate::error::Result;
use crate::io::pgm;
use std::path::{Path, PathBuf};

use super::view::Axis;

/// Which world file to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorldFile {
    /// ROS map_server YAML (image, resolution, origin, thresholds).
    Yaml,
    /// ESRI world file (pixel size and top-left pixel centre).
    Pgw,
}

/// Where an image lies in the world (its picture plane), in metres.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// Edge of a pixel.
    pub resolution: f64,
    /// The world axes along the image's columns (to the right) and rows (up).
    pub right: Axis,
    /// The world axis up the image's rows.
    pub up: Axis,
    /// World coordinate of the image's left edge (along `right`).
    pub left: f64,
    /// World coordinate of the image's top edge (along `up`).
    pub top: f64,
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// What the picture shows, for the YAML's comment.
    pub caption: String,
    /// The picture's cells are map_server greys (not a colour map).
    pub map_server_greys: bool,
}

impl Placement {
    /// World (right, up) of the image's lower-left corner.
    pub fn lower_left(&self) -> [f64; 2] {
        [self.left, self.top - self.height as f64 * self.resolution]
    }

    /// The pixel (column, row) that holds world point (right, up), if inside.
    pub fn pixel_of(&self, p: [f64; 2]) -> Option<(u32, u32)> {
        let col = ((p[0] - self.left) / self.resolution).floor();
        let row = ((self.top - p[1]) / self.resolution).floor();
        let inside = |v: f64, n: u32| v >= 0.0 && v < n as f64;
        (inside(col, self.width) && inside(row, self.height)).then_some((col as u32, row as u32))
    }
}

/// The world file beside `png`: same name, `.yaml` or `.pgw`.
pub fn path_beside(png: &Path, kind: WorldFile) -> PathBuf {
    png.with_extension(match kind {
        WorldFile::Yaml => "yaml",
        WorldFile::Pgw => "pgw",
    })
}

/// A coordinate without the float noise of `(cell - margin) * resolution`
/// (`-6.64`, not `-6.640000000000001`).
fn tidy(v: f64) -> f64 {
    let t = (v * 1e9).round() / 1e9;
    if t == 0.0 {
        0.0
    } else {
        t
    }
}

/// The world file's text.
pub fn contents(p: &Placement, image_name: &str, kind: WorldFile) -> String {
    let r = p.resolution;
    match kind {
        WorldFile::Yaml => {
            let [x, y] = p.lower_left();
            let mut s = format!(
                "# occmap picture: {}; plane +{} right, +{} up\n",
                p.caption, p.right, p.up
            );
            if !p.map_server_greys {
                s += "# its colours are not map_server greys: this file places the picture, \
                      map_server would not read its cells\n";
            }
            s + &pgm::map_server_yaml(image_name, r, [tidy(x), tidy(y), 0.0])
        }
        WorldFile::Pgw => format!(
            "{r}\n0\n0\n{}\n{}\n{}\n",
            -r,
            tidy(p.left + 0.5 * r),
            tidy(p.top - 0.5 * r)
        ),
    }
}

/// Writes the world file beside `png` (atomically); returns its path.
pub fn write(p: &Placement, png: &Path, kind: WorldFile) -> Result<PathBuf> {
    let path = path_beside(png, kind);
    let name = png
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    crate::io::write_atomic(&path, contents(p, &name, kind).as_bytes())?;
    Ok(path)
}

impl crate::choice::Choice for WorldFile {
    const VALUES: &'static [crate::choice::Named<Self>] = &[
        crate::choice::named(
            WorldFile::Yaml,
            "yaml",
            "ROS map_server YAML (image, resolution, origin, thresholds)",
        ),
        crate::choice::named(
            WorldFile::Pgw,
            "pgw",
            "ESRI world file (pixel size and top-left pixel centre)",
        ),
    ];
}
