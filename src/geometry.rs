//! Rigid poses and the angle limit shared by sensors and file readers: the
//! geometry every other module may import, and which imports nothing of
//! the crate.

use glam::{DMat3, DQuat, DVec3};

/// A rigid pose: `p_map = rotation * p_sensor + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose3 {
    /// Where the sensor frame's origin is in the map (metres).
    pub translation: DVec3,
    /// How the sensor frame is turned.
    pub rotation: DQuat,
}

/// Largest pose heading or start angle (radians) taken as real: past it an
/// f64 angle has lost the precision that tells one beam from the next
/// (at 1e6 rad one ulp is 1e-10 rad).
pub const MAX_ANGLE: f64 = 1e6;

/// The rigid pose of a row-major 4x4 matrix. The rotation block must be a
/// rotation (to 1e-3), and the last row `0 0 0 1`; otherwise the error gives
/// the offending row (1-based, 0 = the rotation block) and why.
pub fn pose_from_matrix(m: &[f64]) -> std::result::Result<Pose3, (usize, String)> {
    if m.len() != 16 || m.iter().any(|v| !v.is_finite()) {
        return Err((0, "a pose is a 4x4 matrix of finite numbers".to_string()));
    }
    let r = DMat3::from_cols_array(&[m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]]);
    let ortho = (r.transpose() * r - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .all(|e| e.abs() < 1e-3);
    if !ortho || r.determinant() < 0.0 {
        return Err((0, "the 3x3 block is not a rotation matrix".to_string()));
    }
    if (m[12], m[13], m[14], m[15]) != (0.0, 0.0, 0.0, 1.0) {
        return Err((4, "the last row must be `0 0 0 1`".to_string()));
    }
    Ok(Pose3 {
        translation: DVec3::new(m[3], m[7], m[11]),
        rotation: DQuat::from_mat3(&r).normalize(),
    })
}

/// How far from the map origin (metres, per axis) a sensor may stand for
/// its rays, cut at max range, to fit the map's fixed-point coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    /// The map's extent less the rays' tail (the Gaussian model's) and one
    /// cell: the reach of a sensor whose rays have no length.
    pub room: f64,
    /// The longest ray the map takes (its max range).
    pub max_range: f64,
}

impl Reach {
    /// The reach of a sensor whose longest ray is `longest` metres (cut at
    /// max range; NaN counts as max range).
    pub fn with_rays(&self, longest: f64) -> f64 {
        let ray = if longest.is_nan() {
            self.max_range
        } else {
            longest.clamp(0.0, self.max_range)
        };
        (self.room - ray).max(0.0)
    }

    /// The reach of a sensor whose rays may all be max range long.
    pub fn full(&self) -> f64 {
        self.with_rays(self.max_range)
    }
}

/// The longest of `ranges` (metres) that is a real reading: finite and
/// positive; 0 when there is none.
pub fn longest_reading(ranges: &[f64]) -> f64 {
    ranges
        .iter()
        .filter(|r| r.is_finite() && **r > 0.0)
        .fold(0.0, |a: f64, &r| a.max(r))
}

/// The part `[t0, t1]` of the ray `o + t d`, `0 <= t <= t_max`, inside the
/// box `[lo, hi]` (the slab test; `planar`: the box has no bound in z), or
/// None when the ray misses it.
pub fn ray_in_box(
    o: DVec3,
    d: DVec3,
    (lo, hi): (DVec3, DVec3),
    planar: bool,
    t_max: f64,
) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, t_max);
    for a in 0..if planar { 2 } else { 3 } {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return None;
            }
            continue;
        }
        let (ta, tb) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    (t0 <= t1).then_some((t0, t1))
}
