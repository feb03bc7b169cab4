//! Cell colours for the two render styles.

use crate::map::CellState;
use image::Rgb;

/// ROS map_server / map_saver trinary values, so tools that read those PGMs
/// read the same grey levels here.
pub const MAP_SERVER_OCCUPIED: Rgb<u8> = Rgb([0, 0, 0]);
/// map_server's free colour.
pub const MAP_SERVER_FREE: Rgb<u8> = Rgb([254, 254, 254]);
/// map_server's unknown colour.
pub const MAP_SERVER_UNKNOWN: Rgb<u8> = Rgb([205, 205, 205]);

/// Unknown cells in the probability style: a neutral dark grey, which no
/// point of the (purple-to-yellow) viridis ramp comes close to.
pub const PROBABILITY_UNKNOWN: Rgb<u8> = Rgb([40, 40, 40]);

/// map_server's colour of a cell state.
pub fn map_server(state: CellState) -> Rgb<u8> {
    match state {
        CellState::Occupied => MAP_SERVER_OCCUPIED,
        CellState::Free => MAP_SERVER_FREE,
        CellState::Unknown => MAP_SERVER_UNKNOWN,
    }
}

/// Matplotlib's viridis at p = 0, 1/8, ..., 1. Its lightness rises
/// monotonically, so darker always means less likely occupied, also in grey
/// print and for colour-blind readers.
const VIRIDIS: [[u8; 3]; 9] = [
    [0x44, 0x01, 0x54],
    [0x47, 0x2c, 0x7a],
    [0x3b, 0x51, 0x8b],
    [0x2c, 0x71, 0x8e],
    [0x21, 0x90, 0x8d],
    [0x27, 0xad, 0x81],
    [0x5c, 0xc8, 0x63],
    [0xaa, 0xdc, 0x32],
    [0xfd, 0xe7, 0x25],
];

/// Viridis colour of a probability, linearly interpolated between anchors;
/// p outside [0, 1] (or NaN) is clamped.
pub fn viridis(p: f64) -> Rgb<u8> {
    let p = if p.is_nan() { 0.0 } else { p.clamp(0.0, 1.0) };
    let t = p * (VIRIDIS.len() - 1) as f64;
    let i = (t.floor() as usize).min(VIRIDIS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    Rgb(std::array::from_fn(|c| {
        (a[c] as f64 + (b[c] as f64 - a[c] as f64) * f).round() as u8
    }))
}

/// Height map columns that are known but hold no occupied voxel: a light
/// grey, apart from both the ramp and the unknown grey.
pub const HEIGHT_FREE: Rgb<u8> = Rgb([230, 230, 230]);
