//! Analytic 2D ray casting against thin walls (segments) and round pillars
//! (circles), in exact f64 geometry: no grid, so a simulated reading is the
//! true distance to the surface up to rounding.

/// A thin wall from `a` to `b` (metres). Polygon outlines become one segment per edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// One end (metres).
    pub a: [f64; 2],
    /// The other end (metres).
    pub b: [f64; 2],
}

/// A solid round obstacle (a pillar).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Centre (metres).
    pub center: [f64; 2],
    /// Radius (metres).
    pub radius: f64,
}

/// Everything a beam can hit.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Obstacles {
    /// Walls and polygon edges.
    pub segments: Vec<Segment>,
    /// Pillars.
    pub circles: Vec<Circle>,
}

fn cross(u: [f64; 2], v: [f64; 2]) -> f64 {
    u[0] * v[1] - u[1] * v[0]
}

fn sub(u: [f64; 2], v: [f64; 2]) -> [f64; 2] {
    [u[0] - v[0], u[1] - v[1]]
}

/// Distance along the unit direction `dir` from `origin` to `seg`, if the ray
/// meets it at a distance >= 0. A ray parallel to the segment (also one lying
/// on it) counts as a miss: a laser grazing a wall edge-on sees nothing of it.
pub fn ray_segment(origin: [f64; 2], dir: [f64; 2], seg: &Segment) -> Option<f64> {
    let e = sub(seg.b, seg.a);
    let denom = cross(dir, e);
    if denom == 0.0 {
        return None;
    }
    let w = sub(seg.a, origin);
    let t = cross(w, e) / denom;
    let s = cross(w, dir) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
}

/// Distance along the unit direction `dir` from `origin` to the circle's
/// boundary: the nearest crossing at a distance >= 0. From inside the circle
/// that is the way out, so a sensor inside a pillar still reads its surface.
pub fn ray_circle(origin: [f64; 2], dir: [f64; 2], c: &Circle) -> Option<f64> {
    // |origin + t dir - center|^2 = r^2 with |dir| = 1: t^2 + 2 b t + q = 0.
    let w = sub(origin, c.center);
    let b = w[0] * dir[0] + w[1] * dir[1];
    let q = w[0] * w[0] + w[1] * w[1] - c.radius * c.radius;
    let disc = b * b - q;
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    // The roots multiply to q; computing the larger-magnitude one directly and
    // the other as q / it avoids cancellation when the ray grazes the circle.
    let (near, far) = if b > 0.0 {
        let near = -b - root;
        (near, q / near)
    } else {
        let far = -b + root;
        (if far != 0.0 { q / far } else { 0.0 }, far)
    };
    if near >= 0.0 {
        Some(near)
    } else if far >= 0.0 {
        Some(far)
    } else {
        None
    }
}

impl Obstacles {
    /// Distance from `origin` along heading `angle` (radians) to the nearest
    /// obstacle, or `None` when nothing is within `max_range` metres.
    pub fn cast(&self, origin: [f64; 2], angle: f64, max_range: f64) -> Option<f64> {
        let dir = [angle.cos(), angle.sin()];
        let segments = self
            .segments
            .iter()
            .filter_map(|s| ray_segment(origin, dir, s));
        let circles = self
            .circles
            .iter()
            .filter_map(|c| ray_circle(origin, dir, c));
        segments
            .chain(circles)
            .filter(|&t| t <= max_range)
            .min_by(f64::total_cmp)
    }

    /// Distance from `p` to the nearest obstacle surface (infinite when there
    /// are none). Used to check that a trajectory keeps clear of the walls.
    pub fn clearance(&self, p: [f64; 2]) -> f64 {
        let seg = self.segments.iter().map(|s| point_segment_distance(p, s));
        let circ = self.circles.iter().map(|c| {
            let d = sub(p, c.center);
            ((d[0] * d[0] + d[1] * d[1]).sqrt() - c.radius).abs()
        });
        seg.chain(circ).fold(f64::INFINITY, f64::min)
    }

    /// True when the straight path from `p` to `q` crosses or touches an obstacle.
    pub fn blocks(&self, p: [f64; 2], q: [f64; 2]) -> bool {
        let d = sub(q, p);
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if len == 0.0 {
            return self.clearance(p) == 0.0;
        }
        self.cast(p, d[1].atan2(d[0]), len).is_some()
    }
}

/// Euclidean distance from `p` to the closest point of `s`.
pub fn point_segment_distance(p: [f64; 2], s: &Segment) -> f64 {
    let e = sub(s.b, s.a);
    let w = sub(p, s.a);
    let len2 = e[0] * e[0] + e[1] * e[1];
    let u = if len2 > 0.0 {
        ((w[0] * e[0] + w[1] * e[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let d = [w[0] - u * e[0], w[1] - u * e[1]];
    (d[0] * d[0] + d[1] * d[1]).sqrt()
}
