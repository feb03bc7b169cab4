//! A 3D point cloud measured from a sensor origin at a 6-DoF pose.

use crate::engine::ray::{Ray, Scan};
use crate::error::{Error, Result};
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
        let frame = self.rays()?;
        // In parallel: turning a lidar turn's points into the map frame is
        // a tenth of mapping them.
        let rays: Vec<Ray> = (0..self.points.len())
            .into_par_iter()
            .with_min_len(4096)
            .filter_map(|i| frame.ray(i))
            .collect();
        let scan = Scan {
            dropped: (self.points.len() - rays.len()) as u64,
            rays,
        };
        Ok(scan)
    }

    /// The cloud's rays one at a time (as [`PointCloud::to_scan`] gives
    /// them, without the vector of them); a non-finite pose is an error.
    pub fn rays(&self) -> Result<CloudRays<'_>> {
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
        let rotation = self.rotation.normalize();
        Ok(CloudRays {
            cloud: self,
            rotation,
            origin: rotation * self.sensor_origin + self.translation,
        })
    }
}

/// A cloud's rays in the map frame (see [`PointCloud::rays`]).
pub struct CloudRays<'a> {
    cloud: &'a PointCloud,
    rotation: DQuat,
    /// The sensor origin in the map frame.
    pub origin: DVec3,
}

impl CloudRays<'_> {
    /// The ray of point `i`, None when it is dropped: a point so far out
    /// that turning it into the map frame overflows is dropped with the
    /// non-finite ones.
    #[inline]
    pub fn ray(&self, i: usize) -> Option<Ray> {
        let p = self.cloud.points[i];
        let end = self.rotation * p + self.cloud.translation;
        (p.is_finite() && end.is_finite()).then(|| Ray::hit(self.origin, end))
    }

    /// Points in the cloud, dropped ones included.
    pub fn len(&self) -> usize {
        self.cloud.points.len()
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.cloud.points.is_empty()
    }
}
