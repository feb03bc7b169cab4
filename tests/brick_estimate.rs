//! The first brick table's estimate (`first_batch_bricks`): rays that share
//! no brick, rays that share them all and rays in between, each more than
//! the sample walks, against the bricks they cross (counted by hand).

use occmap::testing::contract::{FixedRay, Params};
use occmap::testing::first_batch_bricks;

/// Rays along +y through 64 cells (8 bricks of 8 cells), at cell
/// `(x, z)` of a `side` x `side` grid with `spacing` cells between rays.
fn rays(side: i32, spacing: i32) -> Vec<FixedRay> {
    let fixed = |cells: i32| cells * 256 + 128;
    (0..side * side)
        .map(|i| {
            let (x, z) = (i % side * spacing, i / side * spacing);
            FixedRay {
                origin: [fixed(x), fixed(0), fixed(z)],
                end: [fixed(x), fixed(63), fixed(z)],
                ..bytemuck::Zeroable::zeroed()
            }
        })
        .collect()
}

fn estimate(rays: &[FixedRay]) -> u32 {
    let params = Params {
        log2_x: 3,
        log2_y: 3,
        log2_z: 3,
        ..bytemuck::Zeroable::zeroed()
    };
    first_batch_bricks(rays, &[], &params)
}

fn assert_near(estimate: u32, bricks: u32) {
    let (lo, hi) = (bricks as f64 * 0.9, bricks as f64 * 1.1);
    assert!(
        (lo..=hi).contains(&(estimate as f64)),
        "estimated {estimate} bricks for {bricks}"
    );
}

#[test]
fn rays_that_share_no_brick() {
    // 40,000 rays a brick column each: 8 bricks a ray.
    assert_near(estimate(&rays(200, 16)), 200 * 200 * 8);
}

#[test]
fn rays_that_share_every_brick() {
    let one = rays(1, 1);
    assert_near(estimate(&vec![one[0]; 40_000]), 8);
}

#[test]
fn rays_that_share_some() {
    // One ray a cell: 25 x 25 brick columns of 8 bricks.
    assert_near(estimate(&rays(200, 1)), 25 * 25 * 8);
}

#[test]
fn no_rays_no_bricks() {
    assert_eq!(estimate(&[]), 0);
}
