//! Lidar scans and depth images as raw readings for the `rays` stage
//! (`shaders/rays.wgsl`, `cpu/rays.rs`): the sensor's directions once per
//! configuration, per scan the pose in fixed point and the readings as
//! they came (lidar ranges as lengths in 2^-16 cell, depth images as their
//! `u16` values), never end points.
//!
//! What the stage cannot represent goes the host's f64 way instead
//! (`to_scan`, then `ray::prepare`): a 2D map (rays are flattened onto
//! layer 0 there), a camera whose pixel rays are 16 or more times longer
//! than their depth, a raw depth unit of 2^15 cells or more, a pose so far
//! out that an end point could leave the map's reach.

use crate::config::{Dims, MapConfig, SensorModel};
use crate::engine::contract::{
    RawScan, RayParams, SensorRays, DIR_SHIFT, NORM_SHIFT, RANGE_SHIFT, RAYS_DEPTH,
    RAYS_IGNORE_NO_RETURN, RAYS_RANGE,
};
use crate::engine::fixed::{FRAC_BITS, MAX_COORD_CELLS};
use crate::error::Result;
use crate::geometry::Pose3;
use crate::sensor::{DepthImage, LidarScan, PinholeCamera, SpinningLidar};
use glam::{DMat3, DVec3};
use std::sync::Arc;

/// A sensor configuration, as a mapper caches its directions.
#[derive(Clone, Debug, PartialEq)]
pub enum SensorKey {
    /// A spinning lidar.
    Lidar(SpinningLidar),
    /// A depth camera.
    Camera(PinholeCamera),
}

fn dir_word(v: f64) -> i32 {
    (v * (1u64 << DIR_SHIFT) as f64).round() as i32
}

fn unit_dir(d: DVec3, factor: u32) -> [i32; 4] {
    [dir_word(d.x), dir_word(d.y), dir_word(d.z), factor as i32]
}

/// The lidar's reading directions (row-major, as its ranges), factor 1.
pub fn lidar_rays(lidar: &SpinningLidar) -> SensorRays {
    let one = 1u32 << NORM_SHIFT;
    SensorRays::new(
        (0..lidar.rays_per_scan())
            .map(|i| unit_dir(lidar.direction(i), one))
            .collect(),
    )
}

/// The camera's pixel directions (row-major), each with its ray's length
/// per unit depth; None when one is 16 or more (a field of view past
/// about 172 degrees across the diagonal).
pub fn camera_rays(camera: &PinholeCamera) -> Option<SensorRays> {
    let k = camera.intrinsics();
    let mut dirs = Vec::with_capacity(camera.pixels());
    for v in 0..camera.height() {
        for u in 0..camera.width() {
            let b = k.backproject(u, v, 1.0);
            let n = b.length();
            let factor = (n * (1u64 << NORM_SHIFT) as f64).round();
            if factor >= u32::MAX as f64 {
                return None;
            }
            dirs.push(unit_dir(b / n, factor as u32));
        }
    }
    Some(SensorRays::new(dirs))
}

/// The sensor directions of a configuration (None: the stage cannot take it).
pub fn sensor_rays(key: &SensorKey) -> Option<SensorRays> {
    match key {
        SensorKey::Lidar(l) => Some(lidar_rays(l)),
        SensorKey::Camera(c) => camera_rays(c),
    }
}

/// Metres as `RANGE_SHIFT` units of `config`'s cells, saturated.
fn units(metres: f64, config: &MapConfig) -> u32 {
    (metres / config.resolution * (1u64 << RANGE_SHIFT) as f64)
        .round()
        .clamp(0.0, u32::MAX as f64) as u32
}

/// The part of a scan's params that does not depend on the sensor kind, or
/// None when the map or the pose is out of the stage's reach.
fn base_params(pose: &Pose3, config: &MapConfig, n: usize) -> Option<RayParams> {
    if config.dims != Dims::Three || n > u32::MAX as usize {
        return None;
    }
    // The very rounding of `ray::prepare`, so origins agree with its rays;
    // what rounding left out goes with the rotation's rows, so end points
    // are rounded once, as `prepare` rounds them.
    let scale = (1u32 << FRAC_BITS) as f64 / config.resolution;
    let t = pose.translation;
    let exact = [t.x * scale, t.y * scale, t.z * scale];
    let origin = exact.map(|v| v.round());
    let fine = (1u32 << (RANGE_SHIFT - FRAC_BITS)) as f64;
    let m = DMat3::from_quat(pose.rotation.normalize());
    let row = |r: usize| {
        let v = m.row(r);
        let rest = ((exact[r] - origin[r]) * fine).round() as i32;
        [dir_word(v.x), dir_word(v.y), dir_word(v.z), rest]
    };
    let tail = if config.model == SensorModel::Gaussian {
        3.0 * config.sigma
    } else {
        0.0
    };
    let reach = ((config.max_range + tail) * scale).ceil() + 2.0;
    let limit = (MAX_COORD_CELLS << FRAC_BITS) as f64;
    if origin.iter().any(|o| o.abs() + reach >= limit) {
        return None;
    }
    Some(RayParams {
        rot: [row(0), row(1), row(2)],
        origin: origin.map(|v| v as i32),
        n_readings: n as u32,
        kind: RAYS_RANGE,
        scan: 0,
        first: 0,
        word_offset: 0,
        group_first: 0,
        sensor_min: 0,
        sensor_max: 0,
        sensor_far: 0,
        depth_mul: 0,
        depth_shift: 1,
        min_range: units(config.min_range, config),
        max_range: units(config.max_range, config),
        tail: units(tail, config),
        flags: if config.ignore_no_return {
            RAYS_IGNORE_NO_RETURN
        } else {
            0
        },
        _pad0: 0,
        _pad1: 0,
    })
}

impl LidarScan {
    /// The scan as raw readings on `sensor` (from `lidar_rays` of this
    /// scan's lidar), checked as [`LidarScan::to_scan`] checks it; Ok(None)
    /// when the stage cannot take it (use `to_scan`).
    pub fn to_raw(&self, sensor: Arc<SensorRays>, config: &MapConfig) -> Result<Option<RawScan>> {
        self.check()?;
        let l = &self.lidar;
        let Some(mut params) = base_params(&self.pose, config, self.ranges.len()) else {
            return Ok(None);
        };
        params.sensor_min = units(l.range_min(), config);
        params.sensor_max = units(l.range_max(), config);
        params.sensor_far = params.sensor_max;
        let words = self
            .ranges
            .iter()
            .map(|&r| {
                if r.is_finite() && r > 0.0 {
                    units(r, config).max(1)
                } else {
                    0
                }
            })
            .collect();
        Ok(Some(RawScan {
            sensor,
            words: Arc::new(words),
            params,
        }))
    }
}

/// The smallest raw depth whose metres reach `m` as `DepthImage::to_scan`
/// compares them (`d * scale >= m`), 65536 if no `u16` does.
fn first_raw_at(m: f64, scale: f64) -> u32 {
    let reaches = |d: u32| d as f64 * scale >= m;
    let mut d = (m / scale).ceil().clamp(1.0, 65536.0) as u32;
    while d > 1 && reaches(d - 1) {
        d -= 1;
    }
    while d <= 65535 && !reaches(d) {
        d += 1;
    }
    d
}

impl DepthImage {
    /// The image as raw readings on `sensor` (from `camera_rays` of this
    /// image's camera), checked as [`DepthImage::to_scan`] checks it;
    /// Ok(None) when the stage cannot take it (use `to_scan`).
    pub fn to_raw(&self, sensor: Arc<SensorRays>, config: &MapConfig) -> Result<Option<RawScan>> {
        self.check()?;
        let c = &self.camera;
        let Some(mut params) = base_params(&self.pose, config, self.depth.len()) else {
            return Ok(None);
        };
        // Units per raw step, with as many fractional bits as fit 31 bits.
        let per_raw = c.depth_scale() / config.resolution * (1u64 << RANGE_SHIFT) as f64;
        let Some(shift) = (1..=47u32)
            .rev()
            .find(|&s| (per_raw * (1u64 << s) as f64).round() < (1u64 << 31) as f64)
        else {
            return Ok(None);
        };
        params.kind = RAYS_DEPTH;
        params.depth_shift = shift;
        params.depth_mul = (per_raw * (1u64 << shift) as f64).round() as u32;
        params.sensor_max = c
            .range_max()
            .map_or(65536, |m| first_raw_at(m, c.depth_scale()));
        params.sensor_far = c.range_max().map_or(0, |m| units(m, config));
        let words = self
            .depth
            .chunks(2)
            .map(|p| p[0] as u32 | (p.get(1).copied().unwrap_or(0) as u32) << 16)
            .collect();
        Ok(Some(RawScan {
            sensor,
            words: Arc::new(words),
            params,
        }))
    }
}
