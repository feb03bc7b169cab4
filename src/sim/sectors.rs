//! Azimuth sectors around one origin: for each slice of directions (seen
//! from above), the solids a ray in it can meet, nearest first. A ray meets
//! a box or an upright cylinder only where its path seen from above crosses
//! the solid's footprint, so a solid seen under the angles [lo, hi] from the
//! origin goes into the sectors covering them (padded well beyond rounding),
//! and a cast tests only its own sector's list: the same solids it could
//! hit, so the same nearest distance, bit for bit.

use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// Sectors in a turn: a few solids each for a lidar turn in a large scene,
/// built in microseconds per scan.
const SECTORS: usize = 1024;

/// Angle added on each side of a solid's interval: far more than the
/// rounding in a hit test or in `atan2` could move a ray (about 1e-15 rad).
const ANGLE_PAD: f64 = 1e-7;

/// A footprint closer than this to the origin (metres) is in every sector:
/// its angles are ill-conditioned there.
const NEAR: f64 = 1e-6;

/// A solid seen from above: a box's rectangle or an upright cylinder's disc.
#[derive(Clone, Copy, Debug)]
pub(super) enum Footprint {
    /// Min and max corners (x, y).
    Rect([f64; 2], [f64; 2]),
    /// Centre (x, y) and radius.
    Disc([f64; 2], f64),
}

/// The solids of each sector, as indices into the origin's solids ordered
/// nearest first, ascending (compressed rows).
#[derive(Clone, Debug)]
pub(super) struct Sectors {
    /// `items[starts[s]..starts[s + 1]]` is sector `s`.
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl Sectors {
    /// Sectors around `origin` of the solids of `footprints` (ordered
    /// nearest first).
    pub(super) fn new(origin: DVec3, footprints: impl Iterator<Item = Footprint>) -> Self {
        let spans: Vec<_> = footprints.map(|f| span(origin, f)).collect();
        let mut counts = vec![0u32; SECTORS + 1];
        for &(first, last) in &spans {
            for s in first..=last {
                counts[sector_of(s)] += 1;
            }
        }
        let mut starts = vec![0u32; SECTORS + 1];
        for s in 0..SECTORS {
            starts[s + 1] = starts[s] + counts[s];
        }
        let mut fill: Vec<u32> = starts[..SECTORS].to_vec();
        let mut items = vec![0u32; starts[SECTORS] as usize];
        for (i, &(first, last)) in spans.iter().enumerate() {
            for s in first..=last {
                let at = &mut fill[sector_of(s)];
                items[*at as usize] = i as u32;
                *at += 1;
            }
        }
        Sectors { starts, items }
    }

    /// The solids a ray along `dir` can meet, nearest first; None for a
    /// vertical ray (it has no azimuth: every solid).
    pub(super) fn along(&self, dir: DVec3) -> Option<&[u32]> {
        if dir.x == 0.0 && dir.y == 0.0 {
            return None;
        }
        // At a turn's end (pseudo-angle 4) the sector is the first.
        let s = ((pseudo_angle(dir.x, dir.y) * PER_UNIT) as usize) % SECTORS;
        Some(&self.items[self.starts[s] as usize..self.starts[s + 1] as usize])
    }
}

/// Sectors per unit of pseudo-angle.
const PER_UNIT: f64 = SECTORS as f64 / 4.0;

/// A direction's angle in the plane, from -pi to pi, as a pseudo-angle from
/// 0 to 4: not the angle itself (that needs `atan2`, a fifth of a cast),
/// but increasing with it, so the sectors are slices of directions all the
/// same. (0 and 4 are both the direction -x.)
fn pseudo_angle(x: f64, y: f64) -> f64 {
    let r = y / (x.abs() + y.abs());
    if x >= 0.0 {
        2.0 + r
    } else if y < 0.0 {
        -r
    } else {
        4.0 - r
    }
}

/// An unwrapped sector index as a sector.
fn sector_of(s: i64) -> usize {
    s.rem_euclid(SECTORS as i64) as usize
}

/// The sectors (unwrapped, first..=last) that a solid's footprint covers
/// from `origin`: every sector when the origin is on or near it.
fn span(origin: DVec3, footprint: Footprint) -> (i64, i64) {
    const ALL: (i64, i64) = (0, SECTORS as i64 - 1);
    let (lo, hi) = match footprint {
        Footprint::Rect(min, max) => {
            let (x0, y0) = (min[0] - origin.x, min[1] - origin.y);
            let (x1, y1) = (max[0] - origin.x, max[1] - origin.y);
            if x0 <= NEAR && x1 >= -NEAR && y0 <= NEAR && y1 >= -NEAR {
                return ALL;
            }
            // A convex footprint away from the origin spans less than pi
            // around its centre's direction.
            let centre = (0.5 * (y0 + y1)).atan2(0.5 * (x0 + x1));
            let (mut lo, mut hi) = (0.0f64, 0.0f64);
            for (x, y) in [(x0, y0), (x1, y0), (x0, y1), (x1, y1)] {
                let d = wrap(y.atan2(x) - centre);
                lo = lo.min(d);
                hi = hi.max(d);
            }
            (centre + lo, centre + hi)
        }
        Footprint::Disc(center, radius) => {
            let (x, y) = (center[0] - origin.x, center[1] - origin.y);
            let d = x.hypot(y);
            if d <= radius + NEAR {
                return ALL;
            }
            // Rounding in a grazing hit grows with distance over radius.
            let half = (radius / d).asin() + 1e-13 * d / radius;
            let centre = y.atan2(x);
            (centre - half, centre + half)
        }
    };
    if hi - lo >= PI {
        return ALL;
    }
    let (lo, hi) = (lo - ANGLE_PAD, hi + ANGLE_PAD);
    let p_lo = pseudo_angle(lo.cos(), lo.sin());
    let mut p_hi = pseudo_angle(hi.cos(), hi.sin());
    if p_hi < p_lo {
        // The interval crosses the direction -x: go on past 4.
        p_hi += 4.0;
    }
    // One more sector each side: rounding at a sector's edge and at the
    // wrap from 4 to 0.
    let (first, last) = ((p_lo * PER_UNIT) as i64 - 1, (p_hi * PER_UNIT) as i64 + 1);
    if last - first >= SECTORS as i64 {
        return ALL;
    }
    (first, last)
}

/// An angle difference in [-pi, pi].
fn wrap(a: f64) -> f64 {
    if a > PI {
        a - TAU
    } else if a < -PI {
        a + TAU
    } else {
        a
    }
}
