//! One measurement at one pose, of any sensor (what readers and the
//! simulator produce), and its rays.

use crate::config::{Dims, MapConfig};
use crate::engine::ray::{RayKind, Scan};
use crate::error::Result;
use crate::sensor::{DepthImage, LaserScan, LidarScan, PointCloud, SonarReading};

/// One measurement at one pose, as the readers produce them.
#[derive(Clone, Debug, PartialEq)]
pub enum Measurement {
    /// One planar laser scan.
    Laser(LaserScan),
    /// A point cloud with its sensor pose.
    Cloud(PointCloud),
    /// One measurement of a sonar ring: a reading per sonar.
    Sonar(Vec<SonarReading>),
    /// One turn of a spinning lidar.
    Lidar(LidarScan),
    /// One depth camera image.
    Depth(DepthImage),
}

impl Measurement {
    /// The rays of the measurement for a map with `config` (the sonar cone
    /// depends on the model and the resolution). With
    /// `config.ignore_no_return`, readings that saw nothing are dropped (and
    /// counted) instead of clearing free space.
    pub fn to_scan(&self, config: &MapConfig) -> Result<Scan> {
        let mut scan = match self {
            Measurement::Laser(l) => l.to_scan()?,
            Measurement::Cloud(c) => c.to_scan()?,
            Measurement::Lidar(l) => l.to_scan()?,
            Measurement::Depth(d) => d.to_scan()?,
            Measurement::Sonar(readings) => {
                let mut scan = Scan::default();
                for r in readings {
                    let s = r.to_scan(config.model, config.resolution)?;
                    scan.rays.extend(s.rays);
                    scan.dropped += s.dropped;
                }
                scan
            }
        };
        if config.ignore_no_return {
            let before = scan.rays.len();
            scan.rays.retain(|r| r.kind == RayKind::Hit);
            scan.dropped += (before - scan.rays.len()) as u64;
        }
        Ok(scan)
    }

    /// The end points of a 3D measurement as a cloud in its sensor frame,
    /// for formats that hold end points only; None for planar ones.
    pub fn to_cloud(&self) -> Option<PointCloud> {
        match self {
            Measurement::Cloud(c) => Some(c.clone()),
            Measurement::Lidar(l) => Some(l.to_cloud()),
            Measurement::Depth(d) => Some(d.to_cloud()),
            Measurement::Laser(_) | Measurement::Sonar(_) => None,
        }
    }

    /// Readings in the measurement (hits, no-returns and dropped ones alike).
    pub fn readings(&self) -> usize {
        match self {
            Measurement::Laser(l) => l.ranges.len(),
            Measurement::Cloud(c) => c.points.len(),
            Measurement::Sonar(s) => s.len(),
            Measurement::Lidar(l) => l.ranges.len(),
            Measurement::Depth(d) => d.depth.len(),
        }
    }

    /// The map a measurement belongs in: lasers and sonars are planar,
    /// clouds, lidar scans and depth images 3D.
    pub fn dims(&self) -> Dims {
        match self {
            Measurement::Laser(_) | Measurement::Sonar(_) => Dims::Two,
            Measurement::Cloud(_) | Measurement::Lidar(_) | Measurement::Depth(_) => Dims::Three,
        }
    }
}

impl From<LaserScan> for Measurement {
    fn from(l: LaserScan) -> Self {
        Measurement::Laser(l)
    }
}

/// The dimensionality of a map for these measurements: 3D if any is 3D.
pub fn dims_of(ms: &[Measurement]) -> Dims {
    if ms.iter().any(|m| m.dims() == Dims::Three) {
        Dims::Three
    } else {
        Dims::Two
    }
}
