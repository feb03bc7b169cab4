//! [`super::prepare_run`]'s common case in vector lanes: a run's rays held
//! field by field, each step of preparing them one loop over the run, so
//! that the compiler turns it into vector instructions (square roots,
//! divisions and roundings of 4 or 8 rays at once).
//!
//! It takes a run only when every ray is ordinary: its checks pass, its
//! lengths and cut need none of the guarded formulas, its fixed-point
//! coordinates are well within range, and the model is not the Gaussian.
//! Any other run goes the general way, which gives the errors. Each step
//! is the general path's own arithmetic, operation for operation, so the
//! rays are the same bits (tested against it).

use super::{Ray, RayKind, PREPARE_RUN};
use crate::config::{Dims, MapConfig, SensorModel};
use crate::engine::contract::{FixedRay, FLAG_HIT, MAX_FAN, WEIGHT_ONE};
use crate::engine::fixed::{FRAC_BITS, MAX_COORD_CELLS};
use glam::{DQuat, DVec3};

const N: usize = PREPARE_RUN;

/// Prepares `rays` into `out` as [`super::prepare_run`] does, or returns
/// false (leaving `out` to be overwritten) when a ray of the run is not
/// ordinary.
pub fn try_run(rays: &[Ray], config: &MapConfig, scan: u32, out: &mut [Option<FixedRay>]) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::engine::direct::has_avx512() {
            // SAFETY: the CPU has the features (checked above).
            return unsafe { x86::run_avx512(rays, config, scan, out) };
        }
        if crate::engine::direct::has_avx2() {
            // SAFETY: the CPU has the features (checked above).
            return unsafe { x86::run_avx2(rays, config, scan, out) };
        }
    }
    run(rays, config, scan, out)
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,bmi2")]
    pub unsafe fn run_avx512(
        rays: &[Ray],
        config: &MapConfig,
        scan: u32,
        out: &mut [Option<FixedRay>],
    ) -> bool {
        run(rays, config, scan, out)
    }

    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,bmi2")]
    pub unsafe fn cloud_avx512(
        run: &CloudRun,
        config: &MapConfig,
        scan: u32,
        out: &mut [Option<FixedRay>],
    ) -> bool {
        cloud(run, config, scan, out)
    }

    #[target_feature(enable = "avx2,bmi2")]
    pub unsafe fn cloud_avx2(
        run: &CloudRun,
        config: &MapConfig,
        scan: u32,
        out: &mut [Option<FixedRay>],
    ) -> bool {
        cloud(run, config, scan, out)
    }

    #[target_feature(enable = "avx2,bmi2")]
    pub unsafe fn run_avx2(
        rays: &[Ray],
        config: &MapConfig,
        scan: u32,
        out: &mut [Option<FixedRay>],
    ) -> bool {
        run(rays, config, scan, out)
    }
}

/// A run of rays, field by field; past the run's rays, zeros (ordinary,
/// and never written out).
struct Fields {
    p: [[f64; N]; 6],
    weight: [f64; N],
    fan: [f64; N],
    hit: [bool; N],
}

/// `v.round()` for a finite `v` (half away from zero): `super::round`
/// with a truncation the vector units have. For |v| >= 2^52, `v` is an
/// integer and its own truncation.
#[inline(always)]
fn round(v: f64) -> f64 {
    let t = v.trunc();
    let f = v - t;
    t + (f >= 0.5) as i64 as f64 - (f <= -0.5) as i64 as f64
}

impl Fields {
    fn zeros() -> Self {
        Fields {
            p: [[0.0; N]; 6],
            weight: [0.0; N],
            fan: [0.0; N],
            hit: [false; N],
        }
    }
}

#[inline(always)]
fn run(rays: &[Ray], config: &MapConfig, scan: u32, out: &mut [Option<FixedRay>]) -> bool {
    let n = rays.len();
    if n > N || out.len() != n || config.model == SensorModel::Gaussian {
        return false;
    }
    let mut f = Fields::zeros();
    for (k, r) in rays.iter().enumerate() {
        let [ox, oy, oz, ex, ey, ez] = &mut f.p;
        (ox[k], oy[k], oz[k]) = (r.origin.x, r.origin.y, r.origin.z);
        (ex[k], ey[k], ez[k]) = (r.end.x, r.end.y, r.end.z);
        (f.weight[k], f.fan[k], f.hit[k]) = (r.weight, r.fan, r.kind == RayKind::Hit);
    }
    run_fields(f, config, scan, out)
}

/// A point cloud's run: `points` (sensor frame) taken into the map frame
/// by `rotation` (normalized) and `translation`, each a hit of weight 1
/// from `origin` (map frame), as `Ray::hit(origin, rotation * p +
/// translation)`.
pub struct CloudRun<'a> {
    pub points: &'a [DVec3],
    pub rotation: DQuat,
    pub translation: DVec3,
    pub origin: DVec3,
}

/// Prepares a cloud's run into `out` as [`super::prepare_run`] prepares its
/// rays, or returns false (leaving `out` to be overwritten) when a point is
/// dropped or a ray is not ordinary.
pub fn try_cloud(
    run: &CloudRun,
    config: &MapConfig,
    scan: u32,
    out: &mut [Option<FixedRay>],
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::engine::direct::has_avx512() {
            // SAFETY: the CPU has the features (checked above).
            return unsafe { x86::cloud_avx512(run, config, scan, out) };
        }
        if crate::engine::direct::has_avx2() {
            // SAFETY: the CPU has the features (checked above).
            return unsafe { x86::cloud_avx2(run, config, scan, out) };
        }
    }
    cloud(run, config, scan, out)
}

/// The points in the map frame, glam's `DQuat * DVec3` (`mul_vec3`)
/// operation for operation, then the translation: the same bits.
#[inline(always)]
fn cloud(c: &CloudRun, config: &MapConfig, scan: u32, out: &mut [Option<FixedRay>]) -> bool {
    let n = c.points.len();
    if n > N || out.len() != n || config.model == SensorModel::Gaussian {
        return false;
    }
    let mut f = Fields::zeros();
    let q = c.rotation;
    let (w, b) = (q.w, [q.x, q.y, q.z]);
    let b2 = (b[0] * b[0]) + (b[1] * b[1]) + (b[2] * b[2]);
    let (s, w2) = (w * w - b2, w * 2.0);
    let t = [c.translation.x, c.translation.y, c.translation.z];
    let mut p = [[0.0; N]; 3];
    for (k, v) in c.points.iter().enumerate() {
        (p[0][k], p[1][k], p[2][k]) = (v.x, v.y, v.z);
    }
    let mut finite = true;
    let [px, py, pz] = &p;
    for (k, ((&x, &y), &z)) in px.iter().zip(py).zip(pz).enumerate() {
        let dot2 = ((x * b[0]) + (y * b[1]) + (z * b[2])) * 2.0;
        let cross = [
            b[1] * z - y * b[2],
            b[2] * x - z * b[0],
            b[0] * y - x * b[1],
        ];
        for (a, v) in [x, y, z].into_iter().enumerate() {
            let e = v * s + b[a] * dot2 + cross[a] * w2 + t[a];
            f.p[3 + a][k] = e;
            finite &= v.is_finite() & e.is_finite();
        }
    }
    if !finite {
        return false;
    }
    let o = [c.origin.x, c.origin.y, c.origin.z];
    for (p, o) in f.p.iter_mut().zip(o) {
        *p = [o; N];
    }
    f.weight = [1.0; N];
    f.hit = [true; N];
    run_fields(f, config, scan, out)
}

/// The lanes' steps for a run held field by field (its first `out.len()`
/// rays; zeros past them).
#[inline(always)]
fn run_fields(mut f: Fields, config: &MapConfig, scan: u32, out: &mut [Option<FixedRay>]) -> bool {
    // `check`: finite points, weight in [0, 1], fan in [0, 0.5].
    let mut bad = false;
    for k in 0..N {
        let finite = f.p.iter().fold(true, |ok, c| ok & c[k].is_finite());
        let w = (f.weight[k] >= 0.0) & (f.weight[k] <= 1.0);
        let fan = (f.fan[k] >= 0.0) & (f.fan[k] <= 0.5);
        bad |= !(finite & w & fan);
    }
    if bad {
        return false;
    }
    if config.dims == Dims::Two {
        let z = 0.5 * config.resolution;
        f.p[2] = [z; N];
        f.p[5] = [z; N];
    }
    // `length_of` and `cut`, their plain formulas: a length whose square
    // is finite has a finite difference too.
    let mut length = [0.0; N];
    let mut cut = [false; N];
    let (min_range, max_range) = (config.min_range, config.max_range);
    {
        let [ox, oy, oz, ex, ey, ez] = &mut f.p;
        for k in 0..N {
            let d = [ex[k] - ox[k], ey[k] - oy[k], ez[k] - oz[k]];
            let l = ((d[0] * d[0]) + (d[1] * d[1]) + (d[2] * d[2])).sqrt();
            bad |= !(l * l).is_finite();
            length[k] = l;
            cut[k] = l > max_range;
            let s = max_range / l;
            let e = [ox[k] + d[0] * s, oy[k] + d[1] * s, oz[k] + d[2] * s];
            let pick = |cut: f64, keep: f64| if l > max_range { cut } else { keep };
            (ex[k], ey[k], ez[k]) = (pick(e[0], ex[k]), pick(e[1], ey[k]), pick(e[2], ez[k]));
        }
    }
    // `to_fixed`, for coordinates short of the limit by more than a
    // rounding (the general path errs at the limit).
    let scale = (1u32 << FRAC_BITS) as f64 / config.resolution;
    let limit = (MAX_COORD_CELLS << FRAC_BITS) as f64 - 1.0;
    let mut q = [[0i32; N]; 6];
    for (q, p) in q.iter_mut().zip(&f.p) {
        for k in 0..N {
            let s = p[k] * scale;
            // Also true for an infinite product.
            let near = s.abs() < limit;
            bad |= !near;
            q[k] = round(s) as i32;
        }
    }
    if bad {
        return false;
    }
    // `cell_count() - 1`, and the mean step length.
    let mut steps = [0u32; N];
    let mut step_len = [0u32; N];
    for k in 0..N {
        let cells = |a: usize| ((q[a + 3][k] >> FRAC_BITS) - (q[a][k] >> FRAC_BITS)).unsigned_abs();
        steps[k] = cells(0) + cells(1) + cells(2);
        let len = round((length[k].min(max_range) * scale) / steps[k] as f64).clamp(1.0, 512.0);
        step_len[k] = if steps[k] > 0 {
            len as u32
        } else {
            1 << FRAC_BITS
        };
    }
    for (k, o) in out.iter_mut().enumerate() {
        *o = (length[k] >= min_range).then(|| FixedRay {
            origin: [q[0][k], q[1][k], q[2][k]],
            flags: if f.hit[k] && !cut[k] { FLAG_HIT } else { 0 },
            end: [q[3][k], q[4][k], q[5][k]],
            scan,
            hit_step: steps[k],
            step_len: step_len[k],
            weight: round(f.weight[k] * WEIGHT_ONE as f64) as u32,
            fan: (round(f.fan[k] * 65536.0) as u32).min(MAX_FAN),
        });
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// The lanes give the general path's rays bit for bit: runs of every
    /// length, 2D and 3D, rays cut at max range or too short, of no length,
    /// and end points on halves of a fixed unit (where rounding decides).
    #[test]
    fn lanes_prepare_what_the_general_path_does() {
        let mut x: u64 = 0x9e3779b97f4a7c15;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut taken = 0;
        for (i, dims) in (0..400).zip([Dims::Three, Dims::Two].iter().cycle()) {
            let config = MapConfig {
                dims: *dims,
                min_range: [0.0, 0.3][i % 2],
                max_range: [6.0, 100.0, 30.0][i % 3],
                resolution: [0.1, 0.05, 0.2][i % 3],
                ..MapConfig::default()
            };
            let half = config.resolution / 512.0;
            let rays: Vec<Ray> = (0..1 + i % N)
                .map(|j| {
                    let mut o = DVec3::new(next() * 40.0 - 20.0, next() * 40.0 - 20.0, next());
                    let d = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5);
                    let mut end = o + d.normalize() * (next() * 12.0);
                    match j % 5 {
                        0 => end = o,
                        1 => {
                            end = (end / half).round() * half;
                            o = (o / half).round() * half;
                        }
                        _ => {}
                    }
                    let mut r = if j % 3 == 0 {
                        Ray::miss(o, end)
                    } else {
                        Ray::hit(o, end)
                    };
                    (r.weight, r.fan) = (next(), next() * 0.5);
                    r
                })
                .collect();
            let mut lanes = vec![None; rays.len()];
            let mut general = vec![None; rays.len()];
            super::super::prepare_up_to::<N>(&rays, &config, 3, &mut general).unwrap();
            if try_run(&rays, &config, 3, &mut lanes) {
                taken += 1;
                assert_eq!(lanes, general, "run {i}");
            }
            // Plain, compiled for no vector extension.
            if run(&rays, &config, 3, &mut lanes) {
                assert_eq!(lanes, general, "run {i}, plain");
            }
        }
        assert_eq!(taken, 400, "every run here is ordinary");
    }

    /// A run with a bad ray, a far one or the Gaussian model goes the
    /// general way.
    #[test]
    fn unordinary_runs_go_the_general_way() {
        let ray = Ray::hit(DVec3::ZERO, DVec3::new(1.0, 2.0, 0.5));
        let config = MapConfig::default();
        let mut out = vec![None; 3];
        assert!(try_run(&[ray; 3], &config, 0, &mut out));
        let mut nan = ray;
        nan.end.y = f64::NAN;
        let mut far = ray;
        far.origin.x = 1e9;
        far.end.x = 1e9 + 1.0;
        let mut heavy = ray;
        heavy.weight = 1.5;
        for bad in [nan, far, heavy] {
            assert!(!try_run(&[ray, bad, ray], &config, 0, &mut out));
        }
        let gaussian = MapConfig {
            model: SensorModel::Gaussian,
            ..MapConfig::default()
        };
        assert!(!try_run(&[ray; 3], &gaussian, 0, &mut out));
    }
}
