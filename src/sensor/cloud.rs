//! A 3D point cloud measured from a sensor origin at a 6-DoF pose.

use crate::error::{Error, Result};
use crate::ray::{Ray, Scan};
use glam::{DQuat, DVec3};
use rayon::prelude::*;

/// Points in the sensor frame; the pose takes the sensor frame to the map frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloud {
    /// The measured points, sensor frame, metres.
    pub points: Vec<DVec3>,
    /// Sensor origin in the sensor frame (usually zero).
    pub sensor_origin: DVec3,
    /// Position of the sensor frame in the map frame, metres.
    pub translation: DVec3,
    /// Rotation of the sensor frame into the map frame.
    pub rotation: DQuat,
}

impl PointCloud {
    /// Every point is a hit seen from the sensor origin (a far one is cut at
    /// max range when mapped). Non-finite points are dropped and counted; a
    /// non-finite pose is an error.
    pub fn to_scan(&self) -> Result<Scan> {
        if !(self.translation.is_finite()
            && self.rotation.is_finite()
            && self.sensor_origin.is_finite())
        {
            return Err(Error::Invalid {
                what: "pose",
                reason: format!(
                    "not finite: translation {:?}, rotation {:?}, origin {:?}",
                    self.translation, self.rotation, self.sensor_origin
                ),
            });
        }
        let q = self.rotation.normalize();
        let to_map = |p: DVec3| q * p + self.translation;
        let origin = to_map(self.sensor_origin);
        // In parallel: turning a lidar turn's points into the map frame is
        // a tenth of mapping them.
        let rays: Vec<Ray> = self
            .points
            .par_iter()
            .with_min_len(4096)
            .filter_map(|p| {
                // A point so far out that turning it into the map frame
                // overflows is dropped with the non-finite ones.
                let end = to_map(*p);
                (p.is_finite() && end.is_finite()).then(|| Ray::hit(origin, end))
            })
            .collect();
        let scan = Scan {
            dropped: (self.points.len() - rays.len()) as u64,
            rays,
        };
        Ok(scan)
    }
}
