//! Sonar: a range reading that stands for the nearest echo anywhere in a cone.
//!
//! Under `SensorModel::Sonar` a reading becomes a fan of rays over the cone's
//! opening: every ray clears the cone up to the range and ends in a hit on the
//! arc, weighted by its angle off the axis (echoes near the axis are likelier),
//! and, through `Ray::fan`, by how densely the fan covers each cell, so the
//! cells near the apex that every ray crosses are not counted many times over.
//! Under any other model the reading is the single ray along the axis.

use crate::config::SensorModel;
use crate::engine::ray::{Ray, Scan};
use crate::error::{Error, Result};
use crate::sensor::Pose2;
use glam::DVec3;

/// Neighbouring fan rays are at most this many cells apart on the arc.
const ARC_SPACING_CELLS: f64 = 0.7;
/// Most rays one sonar reading becomes.
const MAX_FAN_RAYS: usize = 512;
/// Weight at the cone's edge (1 on the axis, falling as the square of the angle).
const EDGE_WEIGHT: f64 = 0.25;

/// One sonar reading: the sensor's pose in the map, its range and cone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SonarReading {
    /// The sonar's pose in the map; it looks along the heading.
    pub pose: Pose2,
    /// Measured range, metres.
    pub range: f64,
    /// Full opening angle of the cone, radians.
    pub opening: f64,
    /// Readings at or past this saw nothing: they clear the cone only.
    pub range_max: f64,
}

/// A ring of sonars around a robot, as on the classic Pioneer / B21 robots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SonarRing {
    /// Number of sonars, evenly spaced around the ring.
    pub count: usize,
    /// Distance of each sonar from the robot's centre, metres.
    pub radius: f64,
    /// Full opening angle of each sonar's cone, radians.
    pub opening: f64,
    /// Readings at or past this (metres) saw nothing: they clear the cone only.
    pub range_max: f64,
}

impl SonarRing {
    /// The classic 24-sonar ring: 15° cones, 0.25 m radius, 6 m range.
    pub const CLASSIC: SonarRing = SonarRing {
        count: 24,
        radius: 0.25,
        opening: 15.0 * std::f64::consts::PI / 180.0,
        range_max: 6.0,
    };

    /// Pose of sonar `i` (facing outwards at angle 2 pi i / count) for a robot pose.
    pub fn sensor_pose(&self, robot: Pose2, i: usize) -> Pose2 {
        let a = robot.theta + std::f64::consts::TAU * i as f64 / self.count as f64;
        Pose2::new(
            robot.x + self.radius * a.cos(),
            robot.y + self.radius * a.sin(),
            a,
        )
    }

    /// The readings of one ring measurement (`ranges[i]` for sonar i).
    pub fn readings(&self, robot: Pose2, ranges: &[f64]) -> Vec<SonarReading> {
        ranges
            .iter()
            .enumerate()
            .map(|(i, &range)| SonarReading {
                pose: self.sensor_pose(robot, i),
                range,
                opening: self.opening,
                range_max: self.range_max,
            })
            .collect()
    }
}

impl SonarReading {
    /// The reading's rays for `model` in a map of `resolution`. A NaN,
    /// infinite or negative range is dropped and counted; a bad pose or cone
    /// is an error.
    pub fn to_scan(&self, model: SensorModel, resolution: f64) -> Result<Scan> {
        if !self.pose.is_finite() {
            return Err(Error::Invalid {
                what: "pose",
                reason: format!("not finite: {:?}", self.pose),
            });
        }
        if !(self.opening.is_finite() && self.opening > 0.0 && self.opening < 1.0) {
            return Err(Error::Invalid {
                what: "sonar opening",
                reason: format!("{} rad is not in (0, 1)", self.opening),
            });
        }
        if !(self.range_max.is_finite() && self.range_max > 0.0) {
            return Err(Error::Invalid {
                what: "sonar range_max",
                reason: format!("{} must be finite and > 0", self.range_max),
            });
        }
        let mut scan = Scan::default();
        if !(self.range.is_finite() && self.range >= 0.0) {
            scan.dropped = 1;
            return Ok(scan);
        }
        let miss = self.range >= self.range_max;
        let r = self.range.min(self.range_max);
        let origin = DVec3::new(self.pose.x, self.pose.y, 0.0);
        let ray = |angle: f64| {
            let end = origin + DVec3::new(angle.cos(), angle.sin(), 0.0) * r;
            if miss {
                Ray::miss(origin, end)
            } else {
                Ray::hit(origin, end)
            }
        };
        if model != SensorModel::Sonar {
            scan.rays.push(ray(self.pose.theta));
            return Ok(scan);
        }
        let arc_cells = self.opening * r / resolution;
        let n = ((arc_cells / ARC_SPACING_CELLS).ceil() as usize + 1).clamp(3, MAX_FAN_RAYS);
        let spacing = self.opening / (n - 1) as f64;
        for j in 0..n {
            let off = -self.opening / 2.0 + j as f64 * spacing;
            let u = 2.0 * off / self.opening;
            scan.rays.push(Ray {
                weight: 1.0 - (1.0 - EDGE_WEIGHT) * u * u,
                fan: spacing,
                ..ray(self.pose.theta + off)
            });
        }
        Ok(scan)
    }
}
