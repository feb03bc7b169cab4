//! What a picture of a map shows: a slice across one axis, a series of
//! slices, a projection along an axis, or a height map; and how those read
//! the map's cells into a grid of pixels.
//!
//! The picture plane of each axis: a `z` slice (or projection) has +x to the
//! right and +y up, a `y` slice +x right and +z up, an `x` slice +y right and
//! +z up. Row 0 of a picture is the largest "up" coordinate, as in ROS
//! map_server images.

use crate::error::{Error, Result};
use crate::map::Map;
use std::fmt;
use std::str::FromStr;

/// An axis of the map's grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// The x axis.
    X,
    /// The y axis.
    Y,
    /// The z axis.
    Z,
}

impl Axis {
    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        self as usize
    }

    /// "x", "y" or "z".
    pub fn name(self) -> &'static str {
        ["x", "y", "z"][self.index()]
    }

    /// The picture's (right, up) axes when looking along this axis.
    pub fn plane(self) -> (Axis, Axis) {
        match self {
            Axis::X => (Axis::Y, Axis::Z),
            Axis::Y => (Axis::X, Axis::Z),
            Axis::Z => (Axis::X, Axis::Y),
        }
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The cells whose `axis` coordinate lies in the same cell layer as `at`
/// (metres): layer `floor(at / resolution)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slice {
    /// The axis the slice is across.
    pub axis: Axis,
    /// The coordinate along it (metres).
    pub at: f64,
}

fn metres(s: &str, what: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number ({what}, in metres)"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}` is not a finite {what}"))
    }
}

/// `AXIS=REST`, with the axis parsed.
fn split_axis(s: &str, example: &str) -> std::result::Result<(Axis, String), String> {
    let (a, rest) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected {example}"))?;
    let axis = crate::choice::parse_choice::<Axis>("axis", a.trim())
        .map_err(|_| format!("`{a}` is not an axis (expected x, y or z); expected {example}"))?;
    Ok((axis, rest.to_string()))
}

impl FromStr for Slice {
    type Err = String;
    /// `x=1.5`, `y=-0.2`, `z=1.2` (metres).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (axis, v) = split_axis(s, "AXIS=METRES, e.g. z=1.2")?;
        Ok(Slice {
            axis,
            at: metres(&v, "slice position")?,
        })
    }
}

/// Most pictures one `--slices` writes.
pub const MAX_SLICES: usize = 1000;

/// Slices at `start, start + step, ...` up to and including `stop`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliceRange {
    /// The axis the slices are across.
    pub axis: Axis,
    /// The first slice's coordinate (metres).
    pub start: f64,
    /// The last slice's coordinate at most (metres).
    pub stop: f64,
    /// Between slices (metres), > 0.
    pub step: f64,
}

impl FromStr for SliceRange {
    type Err = String;
    /// `z=0.2:2.0:0.2` (metres).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let example = "AXIS=START:STOP:STEP in metres, e.g. z=0.2:2.0:0.2";
        let (axis, rest) = split_axis(s, example)?;
        let parts: Vec<&str> = rest.split(':').collect();
        let [a, b, c] = parts[..] else {
            return Err(format!("`{s}`: expected {example}"));
        };
        let r = SliceRange {
            axis,
            start: metres(a, "start")?,
            stop: metres(b, "stop")?,
            step: metres(c, "step")?,
        };
        if r.step <= 0.0 {
            return Err(format!("`{s}`: the step must be above 0"));
        }
        if r.stop < r.start {
            return Err(format!("`{s}`: the stop is below the start"));
        }
        let n = ((r.stop - r.start) / r.step + 1e-9).floor() + 1.0;
        if n > MAX_SLICES as f64 {
            return Err(format!(
                "`{s}` is {n} slices, more than {MAX_SLICES}: use a larger step"
            ));
        }
        Ok(r)
    }
}

impl SliceRange {
    /// The slice positions; the stop is included when the steps reach it
    /// (up to rounding: 0.2:2.0:0.2 has ten slices).
    pub fn positions(&self) -> Vec<f64> {
        let n = ((self.stop - self.start) / self.step + 1e-9).floor() as usize + 1;
        (0..n.min(MAX_SLICES))
            .map(|k| self.start + k as f64 * self.step)
            .collect()
    }

    /// Decimals that tell the positions apart: at least two (`z1.20`).
    pub fn decimals(&self) -> usize {
        let mut d = 2;
        while d < 9 {
            let p = 10f64.powi(d as i32);
            let s = self.step * p;
            if (s - s.round()).abs() < 1e-6 * s.max(1.0) {
                break;
            }
            d += 1;
        }
        d
    }
}

/// What a picture shows.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum View {
    /// A 2D map's only layer; for a 3D map the known layer nearest the middle
    /// of the known heights (see [`super::chosen_view`]).
    #[default]
    Auto,
    /// One slice across an axis.
    Slice(Slice),
    /// Every cell along the axis folded into one pixel: the most likely
    /// occupied one wins (occupied over free over unknown).
    Project(Axis),
    /// The top occupied voxel of every vertical (z) column, coloured by its
    /// height.
    HeightMap,
}

/// The cell layer of `at` metres on a grid of `resolution`: `floor(at /
/// resolution)`, where a position on a layer boundary up to the rounding of
/// decimal metres (1e-9 of a cell) is the layer that starts there, so
/// `z=1.2` at 5 cm is layer 24 (1.20 to 1.25 m) although 1.2 / 0.05 is
/// 23.999999999999996 in floating point.
pub fn layer_at(at: f64, resolution: f64, what: &'static str) -> Result<i32> {
    let layer = (at / resolution + 1e-9).floor();
    if !layer.is_finite() || layer < i32::MIN as f64 || layer > i32::MAX as f64 {
        return Err(Error::Invalid {
            what,
            reason: format!(
                "{} m is not a position inside the map's grid",
                crate::error::num(at)
            ),
        });
    }
    Ok(layer as i32)
}

/// One known cell as a view reads it.
#[derive(Clone, Copy, Debug)]
pub struct CellRef {
    /// Cell key.
    pub c: [i32; 3],
    /// Raw log-odds.
    pub v: i32,
    /// Index in the map's slot-major layers (for the counts).
    pub i: usize,
}

/// Every known cell of the map with `c[axis] == layer` (all cells when
/// `layer` is None), reading only the bricks that can hold such cells.
pub fn cells(map: &Map, axis: Axis, layer: Option<i32>) -> impl Iterator<Item = CellRef> + '_ {
    let shape = map.shape;
    let cpb = shape.cells_per_brick();
    let a = axis.index();
    let brick_layer = layer.map(|l| l >> shape.log2[a]);
    map.bricks()
        .enumerate()
        .filter(move |(_, (key, _))| brick_layer.is_none_or(|b| key[a] == b))
        .flat_map(move |(slot, (key, cells))| {
            cells
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != crate::engine::fixed::UNKNOWN)
                .map(move |(i, v)| CellRef {
                    c: shape.cell_at(key, i),
                    v: *v,
                    i: slot * cpb + i,
                })
                .filter(move |r| layer.is_none_or(|l| r.c[a] == l))
        })
}

impl crate::choice::Choice for Axis {
    const VALUES: &'static [crate::choice::Named<Self>] = &[
        crate::choice::named(Axis::X, "x", "The x axis"),
        crate::choice::named(Axis::Y, "y", "The y axis"),
        crate::choice::named(Axis::Z, "z", "The z axis"),
    ];
}
