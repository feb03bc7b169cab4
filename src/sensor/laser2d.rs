//! A planar laser scanner: ranges at evenly spaced angles from a 2D pose.

use crate::engine::ray::{Ray, Scan};
use crate::error::{Error, Result};
use crate::geometry::MAX_ANGLE;
use glam::DVec3;

/// A planar pose: position in metres, heading in radians.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Pose2 {
    /// Position x, metres.
    pub x: f64,
    /// Position y, metres.
    pub y: f64,
    /// Heading, radians, counter-clockwise from +x.
    pub theta: f64,
}

impl Pose2 {
    /// The pose at (`x`, `y`) with heading `theta`.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose2 { x, y, theta }
    }
    /// Whether position and heading are all finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

/// One laser scan. Beam `i` points at `pose.theta + angle_min + i * angle_increment`.
#[derive(Clone, Debug, PartialEq)]
pub struct LaserScan {
    /// The scanner's pose in the map.
    pub pose: Pose2,
    /// Angle of beam 0 relative to the heading, radians.
    pub angle_min: f64,
    /// Angle between neighbouring beams, radians.
    pub angle_increment: f64,
    /// Measured range of each beam, metres.
    pub ranges: Vec<f64>,
    /// Readings below this are dropped.
    pub range_min: f64,
    /// Readings at or past this saw nothing: they clear free space only.
    pub range_max: f64,
    /// When the scan was taken, seconds (carried along, not used in mapping).
    pub timestamp: f64,
}

impl LaserScan {
    /// The scan's rays. NaN, infinite, negative and below-min readings are
    /// dropped and counted in `Scan::dropped`; a pose that is not finite is an error.
    pub fn to_scan(&self) -> Result<Scan> {
        if !self.pose.is_finite() {
            return Err(Error::Invalid {
                what: "pose",
                reason: format!("not finite: {:?}", self.pose),
            });
        }
        if !(self.angle_min.is_finite() && self.angle_increment.is_finite()) {
            return Err(Error::Invalid {
                what: "laser geometry",
                reason: format!(
                    "angle_min {} / angle_increment {} not finite",
                    self.angle_min, self.angle_increment
                ),
            });
        }
        // Past this an f64 angle cannot tell neighbouring beams apart.
        let span = self.angle_increment.abs() * self.ranges.len().saturating_sub(1) as f64;
        if self.pose.theta.abs() > MAX_ANGLE
            || self.angle_min.abs() > MAX_ANGLE
            || span > 2.0 * std::f64::consts::PI * (1.0 + 1e-9)
        {
            return Err(Error::Invalid {
                what: "laser geometry",
                reason: format!(
                    "heading {} rad, angle_min {} rad or a fan of {} rad (angle_increment {}) is out of range: \
                     angles must be within ±{} rad and the fan at most a full turn",
                    crate::error::num(self.pose.theta),
                    crate::error::num(self.angle_min),
                    crate::error::num(span),
                    crate::error::num(self.angle_increment),
                    crate::error::num(MAX_ANGLE)
                ),
            });
        }
        if !(self.range_max.is_finite() && self.range_max > 0.0) {
            return Err(Error::Invalid {
                what: "laser range_max",
                reason: format!("{} must be finite and > 0", self.range_max),
            });
        }
        let origin = DVec3::new(self.pose.x, self.pose.y, 0.0);
        let mut scan = Scan {
            rays: Vec::with_capacity(self.ranges.len()),
            dropped: 0,
        };
        for (i, &r) in self.ranges.iter().enumerate() {
            // NaN fails every comparison, so it is dropped here too.
            if !(r.is_finite() && r >= 0.0 && r >= self.range_min) {
                scan.dropped += 1;
                continue;
            }
            let a = self.pose.theta + self.angle_min + i as f64 * self.angle_increment;
            let dir = DVec3::new(a.cos(), a.sin(), 0.0);
            scan.rays.push(if r >= self.range_max {
                Ray::miss(origin, origin + dir * self.range_max)
            } else {
                Ray::hit(origin, origin + dir * r)
            });
        }
        Ok(scan)
    }
}
