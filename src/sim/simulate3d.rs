//! Turns a 3D scene into lidar scans or depth images: poses along the
//! trajectory, exact ranges from the solid ray caster, seeded noise.
//!
//! Every row of a scan (a lidar beam's turn, a camera image row) draws from
//! a generator of its own, seeded from the scene's seed, the scan and the
//! row, so rows are simulated in parallel and the result does not depend on
//! the number of threads.

use super::scene3d::{Scene3d, Sensor3d, SimCamera, SimLidar, Trajectory3d};
use super::simulate::stations;
use crate::error::{Error, Result};
use crate::geometry::Pose3;
use crate::measurement::Measurement;
use crate::sensor::depth_camera::optical_to_body;
use crate::sensor::{DepthImage, LidarScan};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

impl Trajectory3d {
    /// The sensor poses: without a step, one at each waypoint; with one,
    /// every `step` metres along the polyline from the first waypoint
    /// (zero-length segments skipped). Orientation: the waypoints' own,
    /// spherically interpolated along each segment, or, when the file gives
    /// none, level and heading along the segment (straight up or down: +x).
    pub fn poses(&self) -> Vec<Pose3> {
        let own = |w: &super::scene3d::Waypoint, heading: glam::DVec3| {
            w.orientation.unwrap_or_else(|| {
                super::scene3d::orientation(heading.y.atan2(heading.x), 0.0, 0.0)
            })
        };
        let Some(step) = self.step else {
            return self
                .waypoints
                .iter()
                .enumerate()
                .map(|(i, w)| {
                    // The heading toward the next waypoint (the last: from the previous).
                    let j = if i + 1 < self.waypoints.len() {
                        i + 1
                    } else {
                        i
                    };
                    let i0 = j.saturating_sub(1).min(i);
                    let d = self.waypoints[j].position - self.waypoints[i0].position;
                    Pose3 {
                        translation: w.position,
                        rotation: own(w, d),
                    }
                })
                .collect();
        };
        let segs: Vec<_> = self
            .waypoints
            .windows(2)
            .filter(|w| w[0].position != w[1].position)
            .collect();
        let lengths: Vec<f64> = segs
            .iter()
            .map(|w| w[0].position.distance(w[1].position))
            .collect();
        stations(&lengths, step)
            .into_iter()
            .map(|(s, u)| {
                let (a, b) = (&segs[s][0], &segs[s][1]);
                let d = b.position - a.position;
                let rotation = own(a, d).slerp(own(b, d), u).normalize();
                Pose3 {
                    translation: a.position + u * d,
                    rotation,
                }
            })
            .collect()
    }

    /// Scans the trajectory gives, for the caps on a scene's size (counted
    /// without building the poses).
    pub fn scan_count_estimate(&self) -> f64 {
        match self.step {
            None => self.waypoints.len() as f64,
            Some(step) => {
                let length: f64 = self
                    .waypoints
                    .windows(2)
                    .map(|w| w[0].position.distance(w[1].position))
                    .sum();
                (length / step).floor() + 1.0
            }
        }
    }
}

/// splitmix64: spreads nearby seeds (scan 3, row 7) over unrelated streams.
fn mix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator of row `row` of scan `scan`.
fn row_rng(seed: u64, scan: usize, row: usize) -> StdRng {
    StdRng::seed_from_u64(mix(mix(mix(seed) ^ scan as u64) ^ row as u64))
}

impl Scene3d {
    /// Simulates every scan. For long scenes prefer [`Scene3d::for_each_scan`].
    pub fn simulate(&self) -> Result<Vec<Measurement>> {
        let mut out = Vec::new();
        self.for_each_scan(|m| {
            out.push(m);
            Ok(())
        })?;
        Ok(out)
    }

    /// Simulates the scans one at a time (each in parallel over its rows)
    /// and hands each to `f`; an error from `f` ends the run.
    pub fn for_each_scan(&self, mut f: impl FnMut(Measurement) -> Result<()>) -> Result<()> {
        for (k, pose) in self.trajectory.poses().into_iter().enumerate() {
            f(self.scan_at(k, pose)?)?;
        }
        Ok(())
    }

    /// Scan `k` of the scene, taken at `pose`.
    pub fn scan_at(&self, k: usize, pose: Pose3) -> Result<Measurement> {
        let noise = |sigma: f64, field: &str| {
            Normal::new(0.0, sigma)
                .map_err(|e| Error::input(&self.path, 0, field, format!("{sigma}: {e}")))
        };
        Ok(match &self.sensor {
            Sensor3d::Lidar(l) => {
                let n = noise(l.sigma, "lidar.sigma")?;
                Measurement::Lidar(self.lidar_scan(l, k, pose, n))
            }
            Sensor3d::Camera(c) => {
                let n = noise(c.sigma, "depth_camera.sigma")?;
                Measurement::Depth(self.depth_image(c, k, pose, n))
            }
        })
    }

    /// One lidar turn. Each reading is the exact distance to the nearest
    /// surface plus N(0, sigma), one draw per reading in azimuth order; a beam
    /// that sees nothing within range_max, or whose noisy reading reaches
    /// it, reads exactly range_max. With a beam model, each reading is drawn
    /// from the mixture by a generator of its own, seeded by one draw from
    /// the row's (as the 2D simulator does).
    fn lidar_scan(&self, l: &SimLidar, k: usize, pose: Pose3, noise: Normal<f64>) -> LidarScan {
        let lidar = &l.lidar;
        let steps = lidar.azimuth_steps() as usize;
        let range_max = lidar.range_max();
        let q = pose.rotation;
        let solids = self.solids.from_origin(pose.translation);
        let mut ranges = vec![0.0; lidar.rays_per_scan()];
        ranges
            .par_chunks_mut(steps)
            .enumerate()
            .for_each(|(b, row)| {
                let mut rng = row_rng(self.seed, k, b);
                for (a, r) in row.iter_mut().enumerate() {
                    let dir = q * lidar.direction(b * steps + a);
                    let truth = solids.cast(dir, range_max);
                    *r = if let Some(model) = &l.beam_model {
                        let mut beam_rng = StdRng::seed_from_u64(rng.next_u64());
                        model.sample(truth, l.sigma, range_max, &mut beam_rng)
                    } else {
                        let z = truth.unwrap_or(range_max) + noise.sample(&mut rng);
                        if truth.is_none() || z >= range_max {
                            range_max
                        } else {
                            z
                        }
                    };
                }
            });
        LidarScan {
            lidar: lidar.clone(),
            ranges,
            pose,
        }
    }

    /// One depth image: the camera looks along the pose's +x (its optical
    /// frame turned by [`optical_to_body`]). Each pixel's depth is the exact
    /// depth of the nearest surface plus N(0, sigma) (one draw per pixel in
    /// row order), or with a beam model a draw from the mixture on depths
    /// (by a generator of its own per pixel), rounded to the raw unit;
    /// nothing seen before depth range_max, or a depth outside (0,
    /// range_max), reads 0 (no reading), as real depth cameras report.
    fn depth_image(&self, c: &SimCamera, k: usize, pose: Pose3, noise: Normal<f64>) -> DepthImage {
        let cam = c.camera;
        let scale = cam.depth_scale();
        let range_max = cam.range_max().unwrap_or(f64::INFINITY);
        let optical = Pose3 {
            translation: pose.translation,
            rotation: (pose.rotation * optical_to_body()).normalize(),
        };
        let width = cam.width() as usize;
        let solids = self.solids.from_origin(optical.translation);
        let mut depth = vec![0u16; cam.pixels()];
        depth
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| {
                let mut rng = row_rng(self.seed, k, v);
                for (u, d) in row.iter_mut().enumerate() {
                    let ray = cam.pixel_direction(u as u32, v as u32);
                    let dir = optical.rotation * ray;
                    let truth = solids.cast(dir, range_max / ray.z);
                    let depth = truth.map(|t| t * ray.z);
                    let z = match &c.beam_model {
                        Some(model) => {
                            let mut pixel_rng = StdRng::seed_from_u64(rng.next_u64());
                            model.sample(depth, c.sigma, range_max, &mut pixel_rng)
                        }
                        None => depth.unwrap_or(f64::NAN) + noise.sample(&mut rng),
                    };
                    *d = if z > 0.0 && z < range_max {
                        (z / scale).round().min(u16::MAX as f64) as u16
                    } else {
                        0
                    };
                }
            });
        DepthImage {
            camera: cam,
            depth,
            pose: optical,
        }
    }
}
