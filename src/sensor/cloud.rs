//! A 3D point cloud measured from a sensor origin at a 6-DoF pose.

use crate::config::MapConfig;
use crate::engine::contract::FixedRay;
use crate::engine::ray::source::RaySource;
use crate::engine::ray::{prepare_cloud_run, Ray, Scan};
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

impl RaySource for CloudRays<'_> {
    #[inline]
    fn ray(&self, i: usize) -> Option<Ray> {
        CloudRays::ray(self, i)
    }

    /// Turning points into the map frame is as much work as preparing
    /// their rays, so the two go together, a run at a time in vector lanes.
    fn prepare_fast(
        &self,
        first: usize,
        config: &MapConfig,
        scan: u32,
        out: &mut [Option<FixedRay>],
    ) -> bool {
        let points = &self.cloud.points[first..first + out.len()];
        prepare_cloud_run(
            points,
            self.rotation,
            self.cloud.translation,
            self.origin,
            config,
            scan,
            out,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Dims;
    use crate::engine::ray::{prepare_run, PREPARE_RUN};

    /// A cloud's runs prepared the fast way are its rays prepared one run
    /// at a time, bit for bit; a run with a dropped point goes the general
    /// way.
    #[test]
    fn fast_runs_are_the_rays_prepared() {
        let mut x: u64 = 0x2545f4914f6cdd1d;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut fast = 0;
        for i in 0..60 {
            let config = MapConfig {
                dims: [Dims::Three, Dims::Two][i % 2],
                min_range: [0.0, 0.5][i % 2],
                max_range: [6.0, 30.0, 100.0][i % 3],
                resolution: [0.05, 0.1, 0.2][i % 3],
                ..MapConfig::default()
            };
            let mut points: Vec<DVec3> = (0..PREPARE_RUN)
                .map(|_| DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 40.0)
                .collect();
            if i % 5 == 4 {
                points[7].y = f64::NAN;
            }
            let cloud = PointCloud {
                points,
                sensor_origin: DVec3::new(0.01, -0.02, 0.1) * (i % 3) as f64,
                translation: DVec3::new(next() * 20.0, next() * 20.0, next()),
                rotation: DQuat::from_euler(glam::EulerRot::ZYX, next() * 6.3, next(), next())
                    * (1.0 + next() * 0.01),
            };
            let rays = cloud.rays().unwrap();
            let n = rays.len();
            let mut got = vec![None; n];
            if !rays.prepare_fast(0, &config, 3, &mut got) {
                assert_eq!(
                    i % 5,
                    4,
                    "run {i}: only a dropped point goes the general way"
                );
                continue;
            }
            fast += 1;
            let each: Vec<Ray> = (0..n).map(|j| rays.ray(j).unwrap()).collect();
            let mut want = vec![None; n];
            prepare_run(&each, &config, 3, &mut want).unwrap();
            assert_eq!(got, want, "run {i}");
        }
        assert_eq!(fast, 48);
    }
}
