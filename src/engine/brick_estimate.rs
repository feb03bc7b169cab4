//! How many bricks the first batch of a map will touch, estimated on the
//! host before `bricks` runs, so that the first brick table is sized for
//! them and `bricks` need not overflow and run again (a host wait and a
//! second pass over every ray).
//!
//! A ray crosses about `cells / brick edge` bricks, but neighbouring rays
//! share most of theirs: a depth frame at 1 cm meets a new brick every 3
//! rays, at 2 cm every 23, a lidar turn nearly one per ray near its end.
//! So the estimate counts the distinct bricks of a sample of the rays
//! (every `k`-th, its bricks found at points half a brick apart) and of
//! half that sample (every `2k`-th). Where halving the sample halves the
//! bricks the rays share nothing and the whole batch has `k` times the
//! sample's; where it leaves them alone the sample already covers them;
//! in between the growth per doubling is carried on up to all the rays.
//! The estimate only sizes a table: the slots a brick gets, and so the
//! map, do not depend on it.

use crate::engine::contract::{FixedRay, Params, RawScan};
use crate::engine::fixed::FRAC_BITS;
use std::collections::HashSet;

/// Rays the sample walks, at most (a few milliseconds on the host).
const SAMPLE_RAYS: usize = 1 << 14;
/// The most bricks estimated: a table for them stays well inside one
/// binding (16 bytes an entry, four entries a brick).
const MOST_BRICKS: u64 = 1 << 20;

/// The estimated bricks of a batch of `rays` followed by the rays of `raw`
/// (made here on the host, only for the estimate), at `base`'s brick shape.
pub fn first_batch_bricks(rays: &[FixedRay], raw: &[RawScan], base: &Params) -> u32 {
    let made;
    let rays = if raw.is_empty() {
        rays
    } else {
        let mut all = rays.to_vec();
        crate::engine::stages::rays::generate(raw, &mut all);
        made = all;
        &made
    };
    let k = rays.len().div_ceil(SAMPLE_RAYS).next_power_of_two().max(2);
    let shifts = [base.log2_x, base.log2_y, base.log2_z].map(|l| l + FRAC_BITS);
    let mut sample = HashSet::new();
    let mut half = HashSet::new();
    for (i, ray) in rays.iter().enumerate().step_by(k / 2) {
        for brick in bricks_along(ray, shifts) {
            sample.insert(brick);
            if i % k == 0 {
                half.insert(brick);
            }
        }
    }
    let (sample, half) = (sample.len() as f64, half.len().max(1) as f64);
    let growth = (sample / half).clamp(1.0, 2.0);
    let doublings = (k / 2).trailing_zeros() as f64;
    let estimate = sample * growth.powf(doublings);
    (estimate as u64).min(MOST_BRICKS) as u32
}

/// The bricks of points along a ray, at most half a brick edge apart on
/// every axis (a brick it only grazes may be left out: this is an estimate).
fn bricks_along(ray: &FixedRay, shifts: [u32; 3]) -> impl Iterator<Item = [i32; 3]> + '_ {
    let d: [i64; 3] = std::array::from_fn(|a| ray.end[a] as i64 - ray.origin[a] as i64);
    let n = (0..3)
        .map(|a| d[a].unsigned_abs().div_ceil(1 << (shifts[a] - 1)))
        .max()
        .unwrap_or(0)
        .max(1) as i64;
    (0..=n).map(move |j| {
        std::array::from_fn(|a| ((ray.origin[a] as i64 + d[a] * j / n) >> shifts[a]) as i32)
    })
}
