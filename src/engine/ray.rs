//! Rays: what every sensor turns its measurements into.

use crate::config::{Dims, MapConfig, SensorModel};
use crate::engine::contract::{FixedRay, FLAG_HIT, MAX_FAN, WEIGHT_ONE};
use crate::engine::fixed::{FRAC_BITS, MAX_COORD_CELLS};
use crate::error::{Error, Result};
use glam::DVec3;

mod lanes;
pub mod source;

/// What the end of a ray saw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RayKind {
    /// The end cell saw an obstacle; cells before it are free.
    Hit,
    /// No return (or beyond max range): the cells up to the end are free, the
    /// end cell itself is not updated (OctoMap's `computeRay` convention).
    Miss,
}

/// A ray in the map frame, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts: the sensor origin.
    pub origin: DVec3,
    /// Where the ray ends: the measured point (or the max-range point of a miss).
    pub end: DVec3,
    /// Whether the end cell saw an obstacle.
    pub kind: RayKind,
    /// Weight of the ray's evidence in [0, 1] (per-ray policy only; 1 for lasers).
    pub weight: f64,
    /// Angle to the neighbouring rays of the fan this ray belongs to
    /// (radians; 0 = not a fan). See `SensorModel::Sonar`.
    pub fan: f64,
}

impl Ray {
    /// A hit ray of full weight from `origin` to `end`.
    pub fn hit(origin: DVec3, end: DVec3) -> Self {
        Ray {
            origin,
            end,
            kind: RayKind::Hit,
            weight: 1.0,
            fan: 0.0,
        }
    }
    /// A miss ray of full weight from `origin` to `end`: clears the cells before `end`.
    pub fn miss(origin: DVec3, end: DVec3) -> Self {
        Ray {
            kind: RayKind::Miss,
            ..Ray::hit(origin, end)
        }
    }
}

/// One scan: the rays of one measurement at one pose. Under the per-scan
/// policy a cell is updated at most once per scan.
#[derive(Clone, Debug, Default)]
pub struct Scan {
    /// The scan's rays, all from the same pose.
    pub rays: Vec<Ray>,
    /// Readings the sensor dropped (NaN, inf, negative, below min range).
    pub dropped: u64,
}

/// The outcome of preparing one ray for the map.
#[derive(Debug, PartialEq)]
pub enum Prepared {
    /// The ray, ready for the traversal stages.
    Ray(FixedRay),
    /// Shorter than min_range: dropped.
    TooShort,
}

/// `|end - origin|`, finite for every finite pair: past about 1.3e154 m the
/// squared length overflows to infinity, so such rays are measured scaled
/// down (the plain formula, and so every ordinary ray, is unchanged).
fn length_of(end: DVec3, origin: DVec3) -> f64 {
    let plain = (end - origin).length();
    if plain.is_finite() {
        return plain;
    }
    let half = end * 0.5 - origin * 0.5;
    let m = half.abs().max_element();
    2.0 * m * (half / m).length()
}

/// The point `max_range` along the ray from `origin` towards `end`, which
/// is `length` away. A far end (whose difference to the origin overflows)
/// is cut along its scaled-down direction.
fn cut(origin: DVec3, end: DVec3, length: f64, max_range: f64) -> DVec3 {
    let d = end - origin;
    if d.is_finite() && (length * length).is_finite() {
        return origin + d * (max_range / length);
    }
    let half = end * 0.5 - origin * 0.5;
    origin + half * (max_range / (0.5 * length))
}

/// `v.round()` (half away from zero) up to the sign of a zero, which no
/// integer conversion sees. `f64::round` is a libm call on x86-64's baseline
/// (no SSE4.1), a quarter of the time it takes to prepare a ray; this is a
/// truncating conversion and a compare. `v - trunc(v)` is exact.
#[inline]
pub fn round(v: f64) -> f64 {
    if v.abs() >= (1u64 << 52) as f64 || v.is_nan() {
        return v.round();
    }
    let t = v as i64 as f64;
    let f = v - t;
    t + (f >= 0.5) as i64 as f64 - (f <= -0.5) as i64 as f64
}

/// Cuts a ray to the map's range limits and converts it to fixed point.
///
/// A ray longer than `max_range` is cut there and becomes a `Miss`. In a 2D map
/// every ray is moved to the middle of layer z = 0. Under the Gaussian model a
/// hit ray is extended 3 sigma past the measurement, where its tail ends.
pub fn prepare(ray: &Ray, config: &MapConfig, scan: u32) -> Result<Prepared> {
    let mut out = [None];
    prepare_up_to::<1>(std::slice::from_ref(ray), config, scan, &mut out)?;
    Ok(out[0].map_or(Prepared::TooShort, Prepared::Ray))
}

/// Most rays [`prepare_run`] takes at once.
pub const PREPARE_RUN: usize = 64;

/// [`prepare`] for up to [`PREPARE_RUN`] rays: `out[k]` for `rays[k]`, None
/// for one too short. A ray's steps form one long chain (a square root, a
/// division or two, roundings), so the rays go through them a step at a
/// time, each step a loop over the run whose rays are independent.
/// (Ray by ray, preparing took as long as walking the ray.) The first bad
/// ray of the run, checks first, is the error.
pub fn prepare_run(
    rays: &[Ray],
    config: &MapConfig,
    scan: u32,
    out: &mut [Option<FixedRay>],
) -> Result<()> {
    if lanes::try_run(rays, config, scan, out) {
        return Ok(());
    }
    prepare_up_to::<PREPARE_RUN>(rays, config, scan, out)
}

/// [`prepare_run`] for a point cloud's run of up to [`PREPARE_RUN`] points
/// (sensor frame): the rays `Ray::hit(origin, rotation * p + translation)`
/// prepared into `out`, or false (`out` to be overwritten) where the run
/// needs the general path (a dropped point, a ray not ordinary).
pub fn prepare_cloud_run(
    points: &[DVec3],
    rotation: glam::DQuat,
    translation: DVec3,
    origin: DVec3,
    config: &MapConfig,
    scan: u32,
    out: &mut [Option<FixedRay>],
) -> bool {
    let run = lanes::CloudRun {
        points,
        rotation,
        translation,
        origin,
    };
    lanes::try_cloud(&run, config, scan, out)
}

/// [`prepare_run`] for runs of up to `N` rays.
#[inline(always)]
fn prepare_up_to<const N: usize>(
    rays: &[Ray],
    config: &MapConfig,
    scan: u32,
    out: &mut [Option<FixedRay>],
) -> Result<()> {
    let n = rays.len();
    assert!(n <= N && out.len() == n);
    for ray in rays {
        check(ray)?;
    }
    let mut origin = [DVec3::ZERO; N];
    let mut end = [DVec3::ZERO; N];
    let mut length = [0.0; N];
    for (k, ray) in rays.iter().enumerate() {
        let (mut o, mut e) = (ray.origin, ray.end);
        if config.dims == Dims::Two {
            o.z = 0.5 * config.resolution;
            e.z = o.z;
        }
        (origin[k], end[k], length[k]) = (o, e, length_of(e, o));
    }
    let scale = (1u32 << FRAC_BITS) as f64 / config.resolution;
    let to_fixed = |p: DVec3, what: &str, out: &mut [i32; 3]| to_fixed(p, scale, what, out);
    for (k, ray) in rays.iter().enumerate() {
        out[k] = None;
        if length[k] < config.min_range {
            continue;
        }
        let mut kind = ray.kind;
        if length[k] > config.max_range {
            end[k] = cut(origin[k], end[k], length[k], config.max_range);
            kind = RayKind::Miss;
        }
        let fixed = out[k].insert(FixedRay {
            origin: [0; 3],
            flags: if kind == RayKind::Hit { FLAG_HIT } else { 0 },
            end: [0; 3],
            scan,
            hit_step: 0,
            step_len: 1 << FRAC_BITS,
            weight: round(ray.weight * WEIGHT_ONE as f64) as u32,
            fan: (round(ray.fan * 65536.0) as u32).min(MAX_FAN),
        });
        to_fixed(origin[k], "origin", &mut fixed.origin)?;
        to_fixed(end[k], "end", &mut fixed.end)?;
    }
    for k in 0..n {
        let Some(fixed) = &mut out[k] else { continue };
        let steps = fixed.cell_count() - 1;
        fixed.hit_step = steps as u32;
        if steps > 0 {
            // Mean length of a step, so that `steps * step_len` measures
            // distance.
            fixed.step_len = round((length[k].min(config.max_range) * scale) / steps as f64)
                .clamp(1.0, 512.0) as u32;
        }
        if config.model == SensorModel::Gaussian && fixed.is_hit() && length[k] > 0.0 {
            let (o, e) = (origin[k], end[k]);
            to_fixed(
                e + (e - o) * (3.0 * config.sigma / length[k]),
                "end",
                &mut fixed.end,
            )?;
        }
    }
    Ok(())
}

/// `p` in fixed point (`scale` fixed units a metre), into the ray's own
/// fields one coordinate at a time (an array made and then copied would be
/// read back before its parts are stored). Inlined whole: a call per point
/// cost as much as the rest of preparing a ray.
#[inline(always)]
fn to_fixed(p: DVec3, scale: f64, what: &str, out: &mut [i32; 3]) -> Result<()> {
    let limit = (MAX_COORD_CELLS << FRAC_BITS) as f64;
    let q = [p.x, p.y, p.z].map(|v| round(v * scale));
    if q.iter().any(|q| q.abs() >= limit) {
        return Err(too_far(p, what));
    }
    for (o, q) in out.iter_mut().zip(q) {
        *o = q as i32;
    }
    Ok(())
}

#[cold]
fn too_far(p: DVec3, what: &str) -> Error {
    Error::Invalid {
        what: "ray",
        reason: format!("{what} {p:?} is more than {MAX_COORD_CELLS} cells from the map origin"),
    }
}

/// A ray's finite coordinates, weight and fan angle.
fn check(ray: &Ray) -> Result<()> {
    if !ray.origin.is_finite() || !ray.end.is_finite() {
        return Err(Error::Invalid {
            what: "ray",
            reason: format!(
                "non-finite coordinates (origin {:?}, end {:?})",
                ray.origin, ray.end
            ),
        });
    }
    let weight_ok = (0.0..=1.0).contains(&ray.weight);
    let fan_ok = (0.0..=0.5).contains(&ray.fan);
    if !(weight_ok && fan_ok) {
        return Err(Error::Invalid {
            what: "ray",
            reason: format!(
                "weight {} must be in [0, 1] and fan {} rad in [0, 0.5]",
                ray.weight, ray.fan
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run of rays gives what each ray gives alone: too short, cut at max
    /// range, Gaussian tails, 2D, weights and fans; and a bad ray anywhere
    /// in a run fails the run.
    #[test]
    fn a_run_prepares_each_ray_as_alone() {
        let mut x: u64 = 0x2545f4914f6cdd1d;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for (dims, model) in [
            (Dims::Three, SensorModel::Constant),
            (Dims::Three, SensorModel::Gaussian),
            (Dims::Two, SensorModel::Constant),
        ] {
            let config = MapConfig {
                dims,
                model,
                min_range: 0.3,
                max_range: 6.0,
                resolution: 0.1,
                ..MapConfig::default()
            };
            let rays: Vec<Ray> = (0..PREPARE_RUN)
                .map(|i| {
                    let o = DVec3::new(next() * 4.0 - 2.0, next() * 4.0 - 2.0, next());
                    let d = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5);
                    let end = o + d.normalize() * (next() * 9.0);
                    let mut r = if i % 3 == 0 {
                        Ray::miss(o, end)
                    } else {
                        Ray::hit(o, end)
                    };
                    r.weight = next();
                    r.fan = next() * 0.5;
                    r
                })
                .collect();
            let mut run = vec![None; rays.len()];
            prepare_run(&rays, &config, 7, &mut run).unwrap();
            let alone: Vec<Option<FixedRay>> = rays
                .iter()
                .map(|r| match prepare(r, &config, 7).unwrap() {
                    Prepared::Ray(f) => Some(f),
                    Prepared::TooShort => None,
                })
                .collect();
            assert_eq!(run, alone, "{dims:?} {model:?}");
            let short = run.iter().filter(|r| r.is_none()).count();
            let cut = run.iter().flatten().filter(|r| !r.is_hit()).count();
            assert!(
                short > 0 && cut > rays.len() / 3,
                "{short} short, {cut} misses"
            );
            let mut bad = rays.clone();
            bad[40].end.x = f64::NAN;
            assert!(prepare_run(&bad, &config, 7, &mut run).is_err());
        }
    }

    #[test]
    fn round_is_f64_round() {
        let mut values = vec![
            0.5,
            1.5,
            2.5,
            -0.5,
            -1.5,
            0.49999999999999994,
            4503599627370495.5,
        ];
        values.extend([
            1e15 + 0.5,
            2f64.powi(52),
            2f64.powi(53) + 2.0,
            1e300,
            f64::MAX,
            0.0,
        ]);
        let mut x: u64 = 0x9e3779b97f4a7c15;
        for _ in 0..1_000_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let scale = [1.0, 256.0, 1e6, 1e12][(x % 4) as usize];
            values.push(((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * scale);
            // Halves and their neighbours.
            let h = (x % 100_000) as f64 + 0.5;
            values.extend([
                h,
                f64::from_bits(h.to_bits() - 1),
                f64::from_bits(h.to_bits() + 1),
            ]);
        }
        for v in values {
            for v in [v, -v] {
                assert_eq!(round(v) as i64, v.round() as i64, "{v:e}");
                assert_eq!(round(v) == 0.0, v.round() == 0.0, "{v:e}");
                if v.round() != 0.0 {
                    assert_eq!(round(v).to_bits(), v.round().to_bits(), "{v:e}");
                }
            }
        }
    }
}
