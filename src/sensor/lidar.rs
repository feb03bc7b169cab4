//! A spinning multi-beam lidar (Velodyne / Ouster style): a column of beams
//! at fixed elevations swept through a full turn in `azimuth_steps` steps.
//!
//! Beam `b` at azimuth step `a` points along [`beam_direction`]`(elevation[b],
//! 2 pi a / azimuth_steps)` in the sensor frame (x forward, y left, z up;
//! azimuth counter-clockwise from +x seen from above). Ranges are stored
//! row-major: `ranges[b * azimuth_steps + a]`.

use crate::engine::ray::{Ray, Scan};
use crate::error::{Error, Result};
use crate::geometry::Pose3;
use crate::sensor::PointCloud;
use glam::DVec3;

/// Most beams a lidar may have (the largest sold have 128).
pub const MAX_BEAMS: usize = 1024;
/// Most azimuth steps per turn.
pub const MAX_AZIMUTH_STEPS: u32 = 1 << 16;

/// A validated lidar configuration. Build it with [`SpinningLidar::new`] or
/// [`SpinningLidar::uniform`]; the fields are read-only through accessors so
/// a config that exists is a valid one.
#[derive(Clone, Debug, PartialEq)]
pub struct SpinningLidar {
    elevations: Vec<f64>,
    azimuth_steps: u32,
    range_min: f64,
    range_max: f64,
    /// (sin, cos) of each elevation and each azimuth step: [`Self::direction`]
    /// then gives bit for bit what [`beam_direction`] would, without the trigonometry.
    elevation_sin_cos: Vec<(f64, f64)>,
    azimuth_sin_cos: Vec<(f64, f64)>,
}

/// The unit direction of a beam at `elevation` (up from the horizontal
/// plane) and `azimuth` (counter-clockwise from +x), radians, sensor frame.
/// The GPU ray generation uses this very formula; keep them in step.
pub fn beam_direction(elevation: f64, azimuth: f64) -> DVec3 {
    let (se, ce) = elevation.sin_cos();
    let (sa, ca) = azimuth.sin_cos();
    DVec3::new(ce * ca, ce * sa, se)
}

/// Azimuth of step `a` of `steps`, radians.
fn azimuth(a: u32, steps: u32) -> f64 {
    std::f64::consts::TAU * a as f64 / steps as f64
}

fn config_err(field: &'static str, reason: String) -> Error {
    Error::Config { field, reason }
}

impl SpinningLidar {
    /// A lidar with explicit beam elevations (radians, each in [-pi/2, pi/2]).
    pub fn new(
        elevations: Vec<f64>,
        azimuth_steps: u32,
        range_min: f64,
        range_max: f64,
    ) -> Result<Self> {
        if elevations.is_empty() || elevations.len() > MAX_BEAMS {
            return Err(config_err(
                "lidar.elevations",
                format!("{} beams: need 1 to {MAX_BEAMS}", elevations.len()),
            ));
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        if let Some((i, e)) = elevations
            .iter()
            .enumerate()
            .find(|(_, e)| !(e.is_finite() && e.abs() <= half_pi))
        {
            return Err(config_err(
                "lidar.elevations",
                format!("beam {i}: {e} rad is not a finite angle in [-pi/2, pi/2]"),
            ));
        }
        if !(1..=MAX_AZIMUTH_STEPS).contains(&azimuth_steps) {
            return Err(config_err(
                "lidar.azimuth_steps",
                format!("{azimuth_steps} is not in [1, {MAX_AZIMUTH_STEPS}]"),
            ));
        }
        if !(range_min.is_finite() && range_min >= 0.0) {
            return Err(config_err(
                "lidar.range_min",
                format!("{range_min} must be finite and >= 0"),
            ));
        }
        if !(range_max.is_finite() && range_max > range_min) {
            return Err(config_err(
                "lidar.range_max",
                format!("{range_max} must be finite and above range_min ({range_min})"),
            ));
        }
        let elevation_sin_cos = elevations.iter().map(|e| e.sin_cos()).collect();
        let azimuth_sin_cos = (0..azimuth_steps)
            .map(|a| azimuth(a, azimuth_steps).sin_cos())
            .collect();
        Ok(SpinningLidar {
            elevations,
            azimuth_steps,
            range_min,
            range_max,
            elevation_sin_cos,
            azimuth_sin_cos,
        })
    }

    /// `beams` elevations evenly spread from `fov_up` (beam 0, the top) down
    /// to `fov_down` (the last beam), radians; one beam sits at `fov_up`.
    pub fn uniform(
        beams: usize,
        fov_up: f64,
        fov_down: f64,
        azimuth_steps: u32,
        range_min: f64,
        range_max: f64,
    ) -> Result<Self> {
        if beams == 0 || beams > MAX_BEAMS {
            return Err(config_err(
                "lidar.beams",
                format!("{beams} is not in [1, {MAX_BEAMS}]"),
            ));
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        for (field, v) in [("lidar.fov_up", fov_up), ("lidar.fov_down", fov_down)] {
            if !(v.is_finite() && v.abs() <= half_pi) {
                return Err(config_err(
                    field,
                    format!("{v} rad is not a finite angle in [-pi/2, pi/2]"),
                ));
            }
        }
        if fov_down > fov_up {
            return Err(config_err(
                "lidar.fov_down",
                format!("{fov_down} rad is above fov_up ({fov_up} rad)"),
            ));
        }
        let step = if beams > 1 {
            (fov_up - fov_down) / (beams - 1) as f64
        } else {
            0.0
        };
        let elevations = (0..beams).map(|b| fov_up - b as f64 * step).collect();
        SpinningLidar::new(elevations, azimuth_steps, range_min, range_max)
    }

    /// Number of beams (rows of a scan).
    pub fn beams(&self) -> usize {
        self.elevations.len()
    }
    /// Beam elevations, radians, one per beam in row order.
    pub fn elevations(&self) -> &[f64] {
        &self.elevations
    }
    /// Azimuth steps per turn (columns of a scan).
    pub fn azimuth_steps(&self) -> u32 {
        self.azimuth_steps
    }
    /// Readings below this (metres) are dropped.
    pub fn range_min(&self) -> f64 {
        self.range_min
    }
    /// Readings at or past this (metres) saw nothing: they clear free space only.
    pub fn range_max(&self) -> f64 {
        self.range_max
    }
    /// Readings per scan: beams x azimuth steps.
    pub fn rays_per_scan(&self) -> usize {
        self.beams() * self.azimuth_steps as usize
    }

    /// Azimuth of step `a`, radians: 2 pi a / azimuth_steps.
    pub fn azimuth(&self, a: u32) -> f64 {
        azimuth(a, self.azimuth_steps)
    }

    /// Sensor-frame direction of reading `i` (row-major: beam i / steps,
    /// azimuth step i % steps): `beam_direction(elevation, azimuth)`.
    pub fn direction(&self, i: usize) -> DVec3 {
        let steps = self.azimuth_steps as usize;
        let (se, ce) = self.elevation_sin_cos[i / steps];
        let (sa, ca) = self.azimuth_sin_cos[i % steps];
        DVec3::new(ce * ca, ce * sa, se)
    }
}

/// One turn of a lidar at one pose (the pose takes sensor to map frame).
#[derive(Clone, Debug, PartialEq)]
pub struct LidarScan {
    /// The lidar that took the scan.
    pub lidar: SpinningLidar,
    /// Metres, row-major `ranges[beam * azimuth_steps + step]`. NaN,
    /// infinite, zero or negative: no return.
    pub ranges: Vec<f64>,
    /// The lidar's pose: sensor frame to map frame.
    pub pose: Pose3,
}

impl LidarScan {
    /// The scan's rays in the map frame: a reading in [range_min, range_max)
    /// is a hit; a no-return or a reading at or past range_max clears free
    /// space up to range_max (a miss); a reading in (0, range_min) is dropped
    /// and counted. A non-finite pose or a wrong number of ranges is an error.
    pub fn to_scan(&self) -> Result<Scan> {
        self.check()?;
        let l = &self.lidar;
        let q = self.pose.rotation.normalize();
        let origin = self.pose.translation;
        let mut scan = Scan {
            rays: Vec::with_capacity(self.ranges.len()),
            dropped: 0,
        };
        for (i, &r) in self.ranges.iter().enumerate() {
            let no_return = !(r.is_finite() && r > 0.0);
            if !no_return && r < l.range_min {
                scan.dropped += 1;
                continue;
            }
            let dir = q * l.direction(i);
            scan.rays.push(if no_return || r >= l.range_max {
                Ray::miss(origin, origin + dir * l.range_max)
            } else {
                Ray::hit(origin, origin + dir * r)
            });
        }
        Ok(scan)
    }

    /// The number of ranges is the lidar's, the pose finite with a
    /// non-zero rotation.
    pub fn check(&self) -> Result<()> {
        let l = &self.lidar;
        if self.ranges.len() != l.rays_per_scan() {
            return Err(Error::Invalid {
                what: "lidar scan",
                reason: format!(
                    "{} ranges, but {} beams x {} azimuth steps = {}",
                    self.ranges.len(),
                    l.beams(),
                    l.azimuth_steps,
                    l.rays_per_scan()
                ),
            });
        }
        let Pose3 {
            translation: origin,
            rotation,
        } = self.pose;
        if !(origin.is_finite() && rotation.is_finite() && rotation.length() > 1e-9) {
            return Err(Error::Invalid {
                what: "pose",
                reason: format!("not finite: translation {origin:?}, rotation {rotation:?}"),
            });
        }
        Ok(())
    }

    /// The hits as a point cloud in the sensor frame at the scan's pose, for
    /// formats that hold end points only (OctoMap `.graph`, PCD): no-returns,
    /// over-range and below-min readings are left out.
    pub fn to_cloud(&self) -> PointCloud {
        let l = &self.lidar;
        let points = self
            .ranges
            .iter()
            .enumerate()
            .filter(|(_, r)| (l.range_min..l.range_max).contains(*r))
            .map(|(i, &r)| l.direction(i) * r)
            .collect();
        PointCloud {
            points,
            sensor_origin: DVec3::ZERO,
            translation: self.pose.translation,
            rotation: self.pose.rotation,
        }
    }
}
