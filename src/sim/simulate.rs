//! Turns a scene into laser scans: poses along the trajectory, exact ranges
//! from the ray caster, noise (Gaussian, or the beam mixture) from a seeded
//! generator.

use super::scene::{dist, Laser, Scene, Trajectory};
use crate::error::{Error, Result};
use crate::sensor::{LaserScan, Pose2, SonarReading};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// Slack when deciding whether the path end is one more step away, so that
/// a length that is a whole number of steps keeps its last pose despite rounding.
const STEP_EPS: f64 = 1e-9;

impl Trajectory {
    /// Poses every `step` metres along the polyline, starting at the first
    /// waypoint, each heading along the segment it lies on (at a waypoint, the
    /// segment that starts there; at the very end, the last one).
    pub fn poses(&self) -> Vec<Pose2> {
        // Zero-length segments (repeated waypoints) have no heading: skip them.
        let segs: Vec<([f64; 2], [f64; 2], f64)> = self
            .waypoints
            .windows(2)
            .map(|w| (w[0], w[1], dist(w[0], w[1])))
            .filter(|s| s.2 > 0.0)
            .collect();
        let lengths: Vec<f64> = segs.iter().map(|s| s.2).collect();
        stations(&lengths, self.step)
            .into_iter()
            .map(|(seg, u)| {
                let (a, b, _) = segs[seg];
                Pose2::new(
                    a[0] + u * (b[0] - a[0]),
                    a[1] + u * (b[1] - a[1]),
                    (b[1] - a[1]).atan2(b[0] - a[0]),
                )
            })
            .collect()
    }
}

/// The places every `step` metres along a path of segments of `lengths`
/// (each > 0), from its start: per place, the segment it lies on and the
/// fraction of that segment in [0, 1] (at a joint, the segment that starts
/// there; at the very end, the last one).
pub(super) fn stations(lengths: &[f64], step: f64) -> Vec<(usize, f64)> {
    let total: f64 = lengths.iter().sum();
    let mut out = Vec::new();
    let (mut seg, mut seg_start) = (0usize, 0.0f64);
    for k in 0usize.. {
        let d = k as f64 * step;
        if lengths.is_empty() || d > total + STEP_EPS {
            break;
        }
        while seg + 1 < lengths.len() && d >= seg_start + lengths[seg] {
            seg_start += lengths[seg];
            seg += 1;
        }
        out.push((seg, ((d - seg_start) / lengths[seg]).clamp(0.0, 1.0)));
    }
    out
}

impl Laser {
    /// (angle_min, angle_increment) in radians, relative to the heading. A full
    /// circle spreads the beams over fov / beams so the first and last beam do
    /// not coincide; a partial fov puts beams on both of its edges.
    pub fn angles(&self) -> (f64, f64) {
        let fov = self.fov_deg.to_radians();
        if self.beams <= 1 {
            (0.0, 0.0)
        } else if self.fov_deg >= 360.0 {
            (-fov / 2.0, fov / self.beams as f64)
        } else {
            (-fov / 2.0, fov / (self.beams - 1) as f64)
        }
    }
}

/// Simulates the scene's laser run: one scan per trajectory pose.
///
/// With a `[laser.beam_model]` each reading is drawn from that mixture (see
/// [`super::BeamModel`]), from a generator of its own per beam seeded by one
/// `u64` drawn in beam order from the scene's `StdRng`. Without one (below),
/// the original pure-Gaussian sampling, bit for bit as before:
///
/// Each reading is the exact distance to the nearest obstacle plus N(0, sigma)
/// noise, drawn from a `StdRng` seeded with the scene's seed, one draw per beam
/// in order (also for beams that see nothing, so the noise of one beam does not
/// depend on the others). A beam with no obstacle within `range_max`, or whose
/// noisy reading reaches `range_max`, reads exactly `range_max` (a no-return).
/// Noisy readings below `range_min` (or even below 0) are kept as they are: a
/// real sensor reports them and [`LaserScan::to_scan`] drops them.
/// Timestamps are distance travelled / `trajectory.speed`.
pub fn simulate(scene: &Scene) -> Result<Vec<LaserScan>> {
    let laser = &scene.laser;
    let noise = Normal::new(0.0, laser.sigma).map_err(|e| {
        Error::input(
            &scene.path,
            0,
            "laser.sigma",
            format!("{}: {e}", laser.sigma),
        )
    })?;
    let mut rng = StdRng::seed_from_u64(scene.seed);
    let (angle_min, angle_increment) = laser.angles();
    let t = &scene.trajectory;
    let scans = t
        .poses()
        .into_iter()
        .enumerate()
        .map(|(k, pose)| {
            let ranges = (0..laser.beams)
                .map(|i| {
                    let a = pose.theta + angle_min + i as f64 * angle_increment;
                    let truth = scene.obstacles.cast([pose.x, pose.y], a, laser.range_max);
                    if let Some(model) = &laser.beam_model {
                        // The mixture draws a varying number of numbers per
                        // beam, so each beam gets its own generator, seeded by
                        // one draw from the scene's.
                        let mut beam_rng = StdRng::seed_from_u64(rng.next_u64());
                        return model.sample(truth, laser.sigma, laser.range_max, &mut beam_rng);
                    }
                    let r = truth.unwrap_or(laser.range_max) + noise.sample(&mut rng);
                    if truth.is_none() || r >= laser.range_max {
                        laser.range_max
                    } else {
                        r
                    }
                })
                .collect();
            LaserScan {
                pose,
                angle_min,
                angle_increment,
                ranges,
                range_min: laser.range_min,
                range_max: laser.range_max,
                timestamp: k as f64 * t.step / t.speed,
            }
        })
        .collect();
    Ok(scans)
}

/// Rays cast across one sonar cone to find its nearest echo.
const SONAR_PROBES: usize = 31;

/// Simulates the scene's sonar ring along the trajectory: per pose, one
/// reading per sonar, the nearest obstacle anywhere in its cone (a sonar
/// hears the first echo) plus N(0, sigma) noise; no echo reads range_max.
/// None when the scene has no `[sonar]`.
pub fn simulate_sonar(scene: &Scene) -> Result<Option<Vec<Vec<SonarReading>>>> {
    let Some(sonar) = &scene.sonar else {
        return Ok(None);
    };
    let ring = sonar.ring;
    let noise = Normal::new(0.0, sonar.sigma).map_err(|e| {
        Error::input(
            &scene.path,
            0,
            "sonar.sigma",
            format!("{}: {e}", sonar.sigma),
        )
    })?;
    // A stream of its own, so adding a ring does not change the laser's noise.
    let mut rng = StdRng::seed_from_u64(scene.seed ^ 0x5012_A125);
    let readings = scene
        .trajectory
        .poses()
        .into_iter()
        .map(|robot| {
            let ranges: Vec<f64> = (0..ring.count)
                .map(|i| {
                    let p = ring.sensor_pose(robot, i);
                    let nearest = (0..SONAR_PROBES)
                        .filter_map(|j| {
                            let u = j as f64 / (SONAR_PROBES - 1) as f64 - 0.5;
                            let a = p.theta + u * ring.opening;
                            scene.obstacles.cast([p.x, p.y], a, ring.range_max)
                        })
                        .fold(f64::INFINITY, f64::min);
                    let r = nearest + noise.sample(&mut rng);
                    if nearest.is_finite() && r < ring.range_max {
                        r.max(0.0)
                    } else {
                        ring.range_max
                    }
                })
                .collect();
            ring.readings(robot, &ranges)
        })
        .collect();
    Ok(Some(readings))
}
