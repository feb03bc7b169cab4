//! Analytic 3D ray casting against solid axis-aligned boxes (walls, shelves,
//! crates), solid vertical cylinders (pillars) and infinite planes (floor,
//! ceiling), in exact f64 geometry: a simulated reading is the true distance
//! to the surface up to rounding.
//!
//! Boxes and cylinders are solid: from outside a ray meets the surface where
//! it enters, from inside where it leaves (a sensor inside still reads the
//! surface). Planes are two-sided.

use super::sectors::{Footprint, Sectors};
use glam::DVec3;

/// A solid box with faces on the axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cuboid {
    /// Min corner (metres).
    pub min: DVec3,
    /// Max corner (metres).
    pub max: DVec3,
}

/// A solid cylinder standing upright (axis along z) from `z_min` to `z_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// Centre of the base (metres).
    pub center: [f64; 2],
    /// Radius (metres).
    pub radius: f64,
    /// Bottom (metres).
    pub z_min: f64,
    /// Top (metres).
    pub z_max: f64,
}

/// The plane of points p with `normal . p = offset` (normal of length 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: DVec3,
    /// The plane is `normal . p = offset`.
    pub offset: f64,
}

/// Everything a 3D beam can hit.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Solids {
    /// Axis-aligned boxes.
    pub boxes: Vec<Cuboid>,
    /// Upright cylinders.
    pub cylinders: Vec<Cylinder>,
    /// Planes.
    pub planes: Vec<Plane>,
}

/// The nearest of two crossings (`near <= far`) at a distance >= 0.
fn first_crossing(near: f64, far: f64) -> Option<f64> {
    if near >= 0.0 {
        Some(near)
    } else if far >= 0.0 {
        Some(far)
    } else {
        None
    }
}

/// Distance along `dir` (any length > 0: distances are in units of |dir|)
/// from `origin` to the box's surface, by the slab method. A ray parallel to
/// a slab and outside it misses.
pub fn ray_box(origin: DVec3, dir: DVec3, b: &Cuboid) -> Option<f64> {
    let (mut near, mut far) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let (o, d) = (origin[a], dir[a]);
        if d == 0.0 {
            if o < b.min[a] || o > b.max[a] {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((b.min[a] - o) / d, (b.max[a] - o) / d);
        near = near.max(t0.min(t1));
        far = far.min(t0.max(t1));
    }
    if near > far {
        return None;
    }
    first_crossing(near, far)
}

/// Distance along `dir` from `origin` to the cylinder's surface: its side or
/// its top and bottom discs.
pub fn ray_cylinder(origin: DVec3, dir: DVec3, c: &Cylinder) -> Option<f64> {
    // The interval of t inside the infinite cylinder (quadratic in x, y) ...
    let (wx, wy) = (origin.x - c.center[0], origin.y - c.center[1]);
    let a = dir.x * dir.x + dir.y * dir.y;
    let q = wx * wx + wy * wy - c.radius * c.radius;
    let (mut near, mut far) = if a == 0.0 {
        // Vertical ray: inside the disc or not at all.
        if q > 0.0 {
            return None;
        }
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let b = wx * dir.x + wy * dir.y;
        let disc = b * b - a * q;
        if disc < 0.0 {
            return None;
        }
        // The larger-magnitude root directly, the other from the product
        // q / a, to avoid cancellation when the ray grazes the side.
        let big = -b - b.signum() * disc.sqrt();
        if big == 0.0 {
            (0.0, 0.0)
        } else {
            let (r1, r2) = (big / a, q / big);
            (r1.min(r2), r1.max(r2))
        }
    };
    // ... cut to the slab between the discs.
    if dir.z == 0.0 {
        if origin.z < c.z_min || origin.z > c.z_max {
            return None;
        }
    } else {
        let (t0, t1) = ((c.z_min - origin.z) / dir.z, (c.z_max - origin.z) / dir.z);
        near = near.max(t0.min(t1));
        far = far.min(t0.max(t1));
    }
    if near > far {
        return None;
    }
    first_crossing(near, far)
}

/// Distance along `dir` from `origin` to the plane; a ray in or parallel to
/// the plane misses.
pub fn ray_plane(origin: DVec3, dir: DVec3, p: &Plane) -> Option<f64> {
    let denom = p.normal.dot(dir);
    if denom == 0.0 {
        return None;
    }
    let t = (p.offset - p.normal.dot(origin)) / denom;
    (t >= 0.0).then_some(t)
}

impl Solids {
    /// Distance from `origin` along the unit vector `dir` to the nearest
    /// surface, or `None` when nothing is within `max_range` metres.
    pub fn cast(&self, origin: DVec3, dir: DVec3, max_range: f64) -> Option<f64> {
        let mut best: Option<f64> = None;
        for p in &self.planes {
            keep(&mut best, ray_plane(origin, dir, p), max_range);
        }
        for b in &self.boxes {
            keep(&mut best, ray_box(origin, dir, b), max_range);
        }
        for c in &self.cylinders {
            keep(&mut best, ray_cylinder(origin, dir, c), max_range);
        }
        best
    }

    /// Distance from `p` to the nearest surface (infinite when there is none).
    pub fn distance(&self, p: DVec3) -> f64 {
        let boxes = self.boxes.iter().map(|b| box_distance(p, b));
        let cyls = self.cylinders.iter().map(|c| cylinder_distance(p, c));
        let planes = self
            .planes
            .iter()
            .map(|pl| (pl.normal.dot(p) - pl.offset).abs());
        boxes
            .chain(cyls)
            .chain(planes)
            .fold(f64::INFINITY, f64::min)
    }

    /// True when `p` is inside (or on) a box or cylinder.
    pub fn contains(&self, p: DVec3) -> bool {
        self.boxes
            .iter()
            .any(|b| p.cmpge(b.min).all() && p.cmple(b.max).all())
            || self.cylinders.iter().any(|c| {
                let (dx, dy) = (p.x - c.center[0], p.y - c.center[1]);
                dx * dx + dy * dy <= c.radius * c.radius && p.z >= c.z_min && p.z <= c.z_max
            })
    }
}

/// Keeps `t` in `best` when it is the nearest crossing so far within `max_range`.
fn keep(best: &mut Option<f64>, t: Option<f64>, max_range: f64) {
    if let Some(t) = t.filter(|&t| t <= best.unwrap_or(max_range)) {
        *best = Some(t);
    }
}

/// A solid of [`Solids`] other than a plane.
#[derive(Clone, Copy, Debug)]
enum Shape<'a> {
    Box(&'a Cuboid),
    Cylinder(&'a Cylinder),
}

impl Shape<'_> {
    fn footprint(&self) -> Footprint {
        match self {
            Shape::Box(b) => Footprint::Rect([b.min.x, b.min.y], [b.max.x, b.max.y]),
            Shape::Cylinder(c) => Footprint::Disc(c.center, c.radius),
        }
    }
}

/// The solids seen from one origin, nearest first, for the many casts of
/// one scan: a cast tests only the solids of its azimuth sector
/// ([`Sectors`]), and stops at the first solid farther away than the
/// nearest hit so far (a ray meets a solid no nearer than the solid is).
/// Gives what [`Solids::cast`] gives.
#[derive(Clone, Debug)]
pub struct SolidsFrom<'a> {
    origin: DVec3,
    planes: &'a [Plane],
    /// (distance from the origin, solid), ascending.
    order: Vec<(f64, Shape<'a>)>,
    sectors: Sectors,
}

/// Relative slack on the early stop, so that rounding in a distance never
/// skips a solid that a cast would meet first.
const STOP_SLACK: f64 = 1e-9;

impl Solids {
    /// The solids ordered by distance from `origin`, to cast many rays from there.
    pub fn from_origin(&self, origin: DVec3) -> SolidsFrom<'_> {
        let boxes = self
            .boxes
            .iter()
            .map(|b| (box_distance_outside(origin, b), Shape::Box(b)));
        let cyls = self
            .cylinders
            .iter()
            .map(|c| (cylinder_distance_outside(origin, c), Shape::Cylinder(c)));
        let mut order: Vec<_> = boxes.chain(cyls).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        SolidsFrom {
            origin,
            planes: &self.planes,
            sectors: Sectors::new(origin, order.iter().map(|(_, s)| s.footprint())),
            order,
        }
    }
}

impl<'a> SolidsFrom<'a> {
    /// As [`Solids::cast`] from this origin.
    pub fn cast(&self, dir: DVec3, max_range: f64) -> Option<f64> {
        let mut best: Option<f64> = None;
        for p in self.planes {
            keep(&mut best, ray_plane(self.origin, dir, p), max_range);
        }
        match self.sectors.along(dir) {
            Some(sector) => {
                let solids = sector.iter().map(|&i| &self.order[i as usize]);
                self.nearest(solids, dir, max_range, best)
            }
            None => self.nearest(self.order.iter(), dir, max_range, best),
        }
    }

    /// `best` or a nearer hit among `solids` (nearest first).
    fn nearest<'s>(
        &self,
        solids: impl Iterator<Item = &'s (f64, Shape<'a>)>,
        dir: DVec3,
        max_range: f64,
        mut best: Option<f64>,
    ) -> Option<f64>
    where
        'a: 's,
    {
        let o = self.origin;
        for &(d, shape) in solids {
            let limit = best.unwrap_or(max_range);
            if d > limit * (1.0 + STOP_SLACK) + STOP_SLACK {
                break;
            }
            let t = match shape {
                Shape::Box(b) => ray_box(o, dir, b),
                Shape::Cylinder(c) => ray_cylinder(o, dir, c),
            };
            keep(&mut best, t, max_range);
        }
        best
    }
}

/// Distance from `p` to a box, 0 inside it.
fn box_distance_outside(p: DVec3, b: &Cuboid) -> f64 {
    (b.min - p).max(p - b.max).max(DVec3::ZERO).length()
}

/// Distance from `p` to an upright cylinder, 0 inside it.
fn cylinder_distance_outside(p: DVec3, c: &Cylinder) -> f64 {
    let r = (p.x - c.center[0]).hypot(p.y - c.center[1]);
    let dz = (c.z_min - p.z).max(p.z - c.z_max);
    (r - c.radius).max(0.0).hypot(dz.max(0.0))
}

/// Distance from `p` to the surface of a box (from inside: to the nearest face).
pub fn box_distance(p: DVec3, b: &Cuboid) -> f64 {
    let outside = (b.min - p).max(p - b.max).max(DVec3::ZERO);
    if outside != DVec3::ZERO {
        return outside.length();
    }
    (p - b.min).min(b.max - p).min_element()
}

/// Distance from `p` to the surface of an upright cylinder.
pub fn cylinder_distance(p: DVec3, c: &Cylinder) -> f64 {
    let r = (p.x - c.center[0]).hypot(p.y - c.center[1]);
    let dr = r - c.radius;
    let dz = (c.z_min - p.z).max(p.z - c.z_max);
    if dr <= 0.0 && dz <= 0.0 {
        return (-dr).min(-dz);
    }
    dr.max(0.0).hypot(dz.max(0.0))
}
