//! The traversal by its invariants, on seeded random and degenerate rays.

use occmap::engine::fixed::FRAC_BITS;
use occmap::testing::contract::FixedRay;
use occmap::testing::key::BrickShape;
use occmap::testing::stages::common::{ray_cells, walk};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::collections::HashSet;

const UNIT: i32 = 1 << FRAC_BITS;

fn ray(o: [i32; 3], e: [i32; 3]) -> FixedRay {
    FixedRay {
        origin: o,
        flags: 1,
        end: e,
        scan: 0,
        hit_step: 0,
        step_len: 256,
        weight: 1024,
        fan: 0,
    }
}

/// Squared distance from point p to the segment a-b (all in cells).
fn dist2_to_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let l2 = ab.iter().map(|v| v * v).sum::<f64>();
    let t = if l2 == 0.0 {
        0.0
    } else {
        (ab.iter().zip(&ap).map(|(x, y)| x * y).sum::<f64>() / l2).clamp(0.0, 1.0)
    };
    (0..3).map(|i| (a[i] + t * ab[i] - p[i]).powi(2)).sum()
}

fn check_invariants(r: &FixedRay) {
    let cells = ray_cells(r);
    let first = r.origin.map(|v| v >> FRAC_BITS);
    let last = r.end.map(|v| v >> FRAC_BITS);
    assert_eq!(cells[0], first, "does not start in the origin cell: {r:?}");
    assert_eq!(
        *cells.last().unwrap(),
        last,
        "does not end in the end cell: {r:?}"
    );
    assert_eq!(
        cells.len() as u64,
        r.cell_count(),
        "cell count formula: {r:?}"
    );
    let unique: HashSet<_> = cells.iter().collect();
    assert_eq!(unique.len(), cells.len(), "repeats a cell: {r:?}");
    for w in cells.windows(2) {
        let steps: i32 = (0..3).map(|a| (w[1][a] - w[0][a]).abs()).sum();
        assert_eq!(
            steps, 1,
            "not one face at a time: {:?} -> {:?} in {r:?}",
            w[0], w[1]
        );
    }
    let to_cells = |v: [i32; 3]| v.map(|x| x as f64 / UNIT as f64);
    let (a, b) = (to_cells(r.origin), to_cells(r.end));
    // Half a cell diagonal: sqrt(3)/2 in 3D; sqrt(2)/2 for a ray in the middle of a 2D layer.
    let dims = if r.origin[2] == UNIT / 2 && r.end[2] == UNIT / 2 {
        2.0
    } else {
        3.0
    };
    let half_diag2 = dims / 4.0 + 1e-9;
    for c in &cells {
        let centre = c.map(|v| v as f64 + 0.5);
        let d2 = dist2_to_segment(centre, a, b);
        assert!(
            d2 <= half_diag2,
            "cell {c:?} is {:.4} cells from the segment of {r:?}",
            d2.sqrt()
        );
    }
}

fn random_rays(seed: u64, n: usize, three: bool) -> Vec<FixedRay> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let span = if i % 3 == 0 { 4 * UNIT } else { 300 * UNIT };
            let mut p = || -> [i32; 3] {
                let z = if three {
                    rng.random_range(-span..span)
                } else {
                    UNIT / 2
                };
                [
                    rng.random_range(-span..span),
                    rng.random_range(-span..span),
                    z,
                ]
            };
            let o = p();
            let mut e = p();
            match i % 9 {
                0 => e = o,                  // zero length
                1 => e = [e[0], o[1], o[2]], // axis-aligned x
                2 => e = [o[0], e[1], o[2]], // axis-aligned y
                3 => {
                    // exact diagonal through corners
                    let d = rng.random_range(-40..40) * UNIT;
                    e = [o[0] + d, o[1] + d, if three { o[2] - d } else { o[2] }];
                }
                4 => {
                    // starts and ends on cell corners
                    let snap = |v: [i32; 3]| v.map(|x| x & !(UNIT - 1));
                    return ray(snap(o), snap(e));
                }
                _ => {}
            }
            ray(o, e)
        })
        .collect()
}

#[test]
fn invariants_hold_on_random_2d_rays() {
    for r in random_rays(1, 4000, false) {
        check_invariants(&r);
    }
}

#[test]
fn invariants_hold_on_random_3d_rays() {
    for r in random_rays(2, 4000, true) {
        check_invariants(&r);
    }
}

#[test]
fn degenerate_rays() {
    let h = UNIT / 2;
    // zero length, inside one cell, on a face, on a corner, negative cells
    for (o, e) in [
        ([h, h, h], [h, h, h]),
        ([1, 1, 1], [UNIT - 1, UNIT - 1, UNIT - 1]),
        ([0, 0, h], [5 * UNIT, 0, h]),
        ([0, 0, h], [-5 * UNIT, 0, h]),
        ([0, 0, 0], [-3 * UNIT, -3 * UNIT, -3 * UNIT]),
        ([-h, -h, h], [-40 * UNIT - 3, 17 * UNIT + 1, h]),
        ([i32::MAX / 2, 0, 0], [i32::MAX / 2 - 1000 * UNIT, 7, 0]),
    ] {
        check_invariants(&ray(o, e));
    }
    assert_eq!(ray_cells(&ray([h, h, h], [h, h, h])), vec![[0, 0, 0]]);
    // From a face going negative: leaves the start cell at once.
    assert_eq!(
        ray_cells(&ray([UNIT, h, h], [-UNIT + h, h, h])),
        vec![[1, 0, 0], [0, 0, 0], [-1, 0, 0]]
    );
    // An exact diagonal breaks the corner tie x first.
    assert_eq!(
        ray_cells(&ray([h, h, h], [UNIT + h, UNIT + h, h])),
        vec![[0, 0, 0], [1, 0, 0], [1, 1, 0]]
    );
}

/// The brick-level walk visits exactly the bricks of the cell-level walk,
/// which is what lets the CPU allocate bricks for the GPU cheaply.
#[test]
fn brick_walk_visits_the_bricks_of_the_cells() {
    for (shape, three) in [(BrickShape::TWO_D, false), (BrickShape::THREE_D, true)] {
        for r in random_rays(3, 3000, three) {
            let mut from_cells = Vec::new();
            for c in ray_cells(&r) {
                let b = shape.brick_of(c);
                if from_cells.last() != Some(&b) {
                    from_cells.push(b);
                }
            }
            let mut from_bricks = Vec::new();
            walk(
                r.origin,
                r.end,
                shape.log2.map(|l| FRAC_BITS + l),
                |b, _| from_bricks.push(b),
            );
            assert_eq!(from_bricks, from_cells, "{r:?}");
        }
    }
}
