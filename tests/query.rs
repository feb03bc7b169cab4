//! Map queries in world coordinates (src/map/query.rs) and `occmap query`, on
//! the Intel lab (tests/data/2d/intel.gfs.log at 5 cm, no-returns ignored)
//! and on small maps built by hand.

use occmap::input::InputOptions;
use occmap::job;
use occmap::testing::ray::{prepare, Prepared};
use occmap::testing::stages::common::ray_cells;
use occmap::Ray;
use occmap::{Backend, CellState, Map, MapConfig};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const INTEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/2d/intel.gfs.log");
/// The south wall of the lab's south corridor, and a point in the corridor 0.8 m south of it.
const WALL: [f64; 3] = [-7.625, -16.175, 0.0];
const CORRIDOR: [f64; 3] = [-7.625, -16.975, 0.0];

fn intel() -> &'static Map {
    static MAP: OnceLock<Map> = OnceLock::new();
    MAP.get_or_init(|| {
        let config = MapConfig {
            ignore_no_return: true,
            ..MapConfig::new_2d(0.05)
        };
        let paths = [PathBuf::from(INTEL)];
        let run = job::map_files(&paths, &config, Backend::Cpu, &InputOptions::default()).unwrap();
        run.run.map
    })
}

fn intel_file() -> &'static Path {
    static FILE: OnceLock<PathBuf> = OnceLock::new();
    FILE.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("occmap-query-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("intel.occ");
        occmap::io::occ::write_occ(intel(), &p).unwrap();
        p
    })
}

fn query(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .arg("query")
        .arg(intel_file())
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn json(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = query(args);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap()
}

#[test]
fn a_wall_is_occupied_and_a_corridor_free() {
    let m = intel();
    let wall = m.query_point(WALL).unwrap();
    assert_eq!(wall.state, CellState::Occupied);
    assert!(wall.probability.unwrap() > 0.5);
    assert_eq!(wall.cell, [-153, -324, 0]);
    assert_eq!(wall.center, [-7.625, -16.175, 0.025]);
    let corridor = m.query_point(CORRIDOR).unwrap();
    assert_eq!(corridor.state, CellState::Free);
    assert!(corridor.probability.unwrap() <= 0.5);
    let far = m.query_point([500.0, 500.0, 0.0]).unwrap();
    assert_eq!((far.state, far.probability), (CellState::Unknown, None));
    // A 2D map is a plane: z does not matter.
    assert_eq!(m.query_point([WALL[0], WALL[1], -3.0]).unwrap(), wall);
}

#[test]
fn a_ray_from_the_corridor_hits_the_wall() {
    let m = intel();
    let hit = m
        .cast_ray(CORRIDOR, [0.0, 1.0, 0.0], None)
        .unwrap()
        .unwrap();
    assert_eq!(hit.cell, m.cell_at_point(WALL).unwrap());
    assert!((hit.distance - 0.8).abs() < 1e-9, "{hit:?}");
    assert_eq!(m.state(hit.cell), CellState::Occupied);
    // Every cell before the hit (the mapper's walk) is not occupied.
    let cfg = MapConfig {
        max_range: f64::INFINITY,
        ..m.config.clone()
    };
    let end = [CORRIDOR[0], CORRIDOR[1] + 0.8, 0.0];
    let Prepared::Ray(r) = prepare(&Ray::miss(CORRIDOR.into(), end.into()), &cfg, 0).unwrap()
    else {
        panic!("ray dropped")
    };
    let cells = ray_cells(&r);
    assert_eq!(*cells.last().unwrap(), hit.cell);
    assert!(cells[..cells.len() - 1]
        .iter()
        .all(|c| m.state(*c) != CellState::Occupied));
    // Too short to reach it; any length of direction vector is the same ray.
    assert_eq!(
        m.cast_ray(CORRIDOR, [0.0, 1.0, 0.0], Some(0.5)).unwrap(),
        None
    );
    assert_eq!(
        m.cast_ray(CORRIDOR, [0.0, 7.0, 0.0], Some(0.85)).unwrap(),
        Some(hit)
    );
    // Outside the map, pointing away from it: nothing.
    assert_eq!(
        m.cast_ray([500.0, 500.0, 0.0], [1.0, 1.0, 0.0], None)
            .unwrap(),
        None
    );
}

#[test]
fn cast_ray_walks_the_mappers_cells_in_3d() {
    // One occupied cell on the diagonal; rays that pass it and rays that miss it.
    let mut m = Map::new(MapConfig::new_3d(0.1));
    let l_hit = m.config.fixed().l_max;
    m.set([5, 5, 5], l_hit);
    m.set([2, 2, 2], -100); // free, passed through
    let hit = m
        .cast_ray([0.05, 0.05, 0.05], [1.0, 1.0, 1.0], None)
        .unwrap()
        .unwrap();
    assert_eq!(hit.cell, [5, 5, 5]);
    assert!((hit.distance - 0.5 * 3f64.sqrt()).abs() < 1e-12);
    assert_eq!(
        m.cast_ray([0.05, 0.05, 0.05], [1.0, 0.0, 0.0], None)
            .unwrap(),
        None
    );
    // From inside the occupied cell: the origin's cell counts.
    let inside = m
        .cast_ray([0.55, 0.55, 0.55], [-1.0, 0.0, 0.0], Some(0.01))
        .unwrap();
    assert_eq!(inside.map(|h| h.cell), Some([5, 5, 5]));
    // An empty map has nothing to hit.
    let empty = Map::new(MapConfig::new_3d(0.1));
    assert_eq!(
        empty.cast_ray([0.0; 3], [1.0, 0.0, 0.0], None).unwrap(),
        None
    );
}

#[test]
fn bad_queries_are_errors() {
    let m = intel();
    for p in [
        [f64::NAN, 0.0, 0.0],
        [1e9, 0.0, 0.0],
        [0.0, f64::INFINITY, 0.0],
    ] {
        let e = m.query_point(p).unwrap_err().to_string();
        assert!(e.contains("invalid point"), "{e}");
    }
    let e = m
        .cast_ray([0.0; 3], [0.0, 0.0, 1.0], None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("direction") && e.contains("plane"), "{e}");
    let e = m
        .cast_ray([0.0; 3], [1.0, 0.0, 0.0], Some(-2.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("max_range"), "{e}");
    assert!(m.cells_in_box([1.0, 1.0, 0.0], [0.0, 0.0, 0.0]).is_err());
}

#[test]
fn cells_by_kind_box_and_bounds() {
    let m = intel();
    let s = m.summary();
    assert_eq!(m.occupied_cells().count() as u64, s.occupied_cells);
    assert_eq!(m.free_cells().count() as u64, s.free_cells);
    assert!(m
        .occupied_cells()
        .all(|(c, _)| m.state(c) == CellState::Occupied));
    let b = m.bounds().unwrap();
    assert_eq!((Some(b.min), Some(b.max)), (s.bounds_min, s.bounds_max));
    // The box holds exactly the known cells between its corners' cells.
    let (lo, hi) = ([-8.0, -17.0, 0.0], [-7.0, -16.0, 0.0]);
    let (clo, chi) = (m.cell_at_point(lo).unwrap(), m.cell_at_point(hi).unwrap());
    let mut inside: Vec<_> = m.cells_in_box(lo, hi).unwrap().collect();
    let mut expect: Vec<_> = m
        .known_cells()
        .filter(|(c, _)| (0..3).all(|a| clo[a] <= c[a] && c[a] <= chi[a]))
        .collect();
    inside.sort();
    expect.sort();
    assert!(inside.len() > 300);
    assert_eq!(inside, expect);
    assert!(Map::new(MapConfig::new_2d(0.1)).bounds().is_none());
}

#[test]
fn cli_point_prints_state_probability_and_cell() {
    let (code, out, err) = query(&["--point", "-7.625,-16.175,0"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("occupied: probability 0."), "{out}");
    assert!(out.contains("cell [-153, -324, 0]"), "{out}");
    let v = json(&["--point", "-7.625,-16.975", "--json"]);
    assert_eq!(v["state"], "free");
    assert_eq!(v["cell"], serde_json::json!([-153, -340, 0]));
    assert!(v["probability"].as_f64().unwrap() <= 0.5);
    let v = json(&["--point", "500,500,0", "--json"]);
    assert_eq!(v["state"], "unknown");
    assert!(v["probability"].is_null());
}

#[test]
fn cli_ray_prints_the_hit_or_that_there_is_none() {
    let (code, out, err) = query(&["--ray", "-7.625,-16.975,0", "0,1,0"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("hit: cell [-153, -324, 0]"), "{out}");
    assert!(out.contains("distance 0.800 m"), "{out}");
    let v = json(&["--ray", "-7.625,-16.975,0", "0,1,0", "--json"]);
    assert_eq!(v["hit"], true);
    assert!((v["distance"].as_f64().unwrap() - 0.8).abs() < 1e-9);
    let (code, out, _) = query(&["--ray", "-7.625,-16.975,0", "0,1,0", "--max-range", "0.5"]);
    assert_eq!(code, 0);
    assert_eq!(out.trim(), "no occupied cell within 0.5 m");
    let v = json(&[
        "--ray",
        "-7.625,-16.975",
        "0,1",
        "--max-range",
        "0.5",
        "--json",
    ]);
    assert_eq!(v["hit"], false);
    assert!(v.get("cell").is_none());
}

#[test]
fn cli_bad_queries_exit_2_with_a_message() {
    for (args, says) in [
        (vec!["--point", "a,0"], "`a` is not a number"),
        (vec!["--point", "1,2,3,4"], "expected X,Y,Z"),
        (vec!["--point", "1e9,0"], "invalid point"),
        (vec!["--ray", "0,0", "0,0"], "invalid ray direction"),
        (
            vec!["--ray", "0,0", "1,0", "--max-range", "-1"],
            "--max-range",
        ),
        (vec![], "--point"),
    ] {
        let (code, _, err) = query(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    // A 3D map needs Z.
    let dir = std::env::temp_dir().join(format!("occmap-query3d-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("m3.occ");
    let mut m = Map::new(MapConfig::new_3d(0.1));
    m.set([0, 0, 0], 100);
    occmap::io::occ::write_occ(&m, &p).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args(["query", p.to_str().unwrap(), "--point", "0.05,0.05"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("a 3D map needs X,Y,Z"));
}

/// A small seeded generator (xorshift64*), so the rays are the same each run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A 3D map: known free everywhere in a block (so whole bricks are known),
/// one cell in `sparse` occupied in part of it, an unknown hole and a
/// cluster of bricks far away when `far`.
fn block_map(seed: u64, sparse: u64, far: bool) -> Map {
    let mut m = Map::new(MapConfig::new_3d(0.1));
    let l_hit = m.config.fixed().l_max;
    let mut rng = Rng(seed);
    for x in -20..44 {
        for y in -8..40 {
            for z in 0..40 {
                let hole = (4..14).contains(&x) && (10..22).contains(&y) && (5..13).contains(&z);
                if hole {
                    continue;
                }
                let occupied = z < 24 && rng.next().is_multiple_of(sparse);
                m.set([x, y, z], if occupied { l_hit } else { -100 });
            }
        }
    }
    if far {
        for i in 0..30 {
            m.set(
                [3000 + i, -2900, 3100 - i],
                if i % 7 == 0 { l_hit } else { -50 },
            );
        }
    }
    m
}

/// Every field of a cast's answer, NaN probabilities compared by bits.
fn answer(r: &occmap::Result<occmap::RayCast>) -> String {
    match r {
        Ok(occmap::RayCast {
            hit: Some(h),
            cells,
        }) => format!(
            "{:?} {:?} {:x} {:x}, {cells} cells",
            h.cell,
            h.center.map(f64::to_bits),
            h.distance.to_bits(),
            h.probability.to_bits()
        ),
        Ok(occmap::RayCast { hit: None, cells }) => format!("none, {cells} cells"),
        Err(e) => format!("error {e}"),
    }
}

/// Seeded rays about `centre`: random, axis-aligned and in-plane diagonal
/// directions, origins inside and far outside the bricks, zero and
/// non-finite directions.
fn some_rays(rng: &mut Rng, n: usize, centre: [f64; 3], spread: f64) -> Vec<([f64; 3], [f64; 3])> {
    let axes: [[f64; 3]; 12] = [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
        [1.0, 1.0, 0.0],
        [-1.0, 0.0, 1.0],
        [0.0, 1.0, -1.0],
        [1.0, -1.0, 1.0],
        [0.0, 0.0, 0.0],
        [f64::NAN, 1.0, 0.0],
    ];
    (0..n)
        .map(|i| {
            let mut o = centre.map(|c| c + rng.uniform(-spread, spread));
            if i.is_multiple_of(5) {
                // On a cell face or corner: the walk's ties.
                o = o.map(|v| (v * 10.0).round() / 10.0);
            }
            if i.is_multiple_of(7) {
                // On a brick face or corner (bricks of 8 cells of 0.1 m).
                o = o.map(|v| (v / 0.8).round() * 0.8);
            }
            if i.is_multiple_of(11) {
                o = centre.map(|c| c + rng.uniform(-12.0 * spread, 12.0 * spread));
            }
            let d = if i.is_multiple_of(4) {
                axes[(rng.next() % 12) as usize]
            } else if i.is_multiple_of(3) {
                // Small whole ratios: crossings of several axes at once.
                [0; 3].map(|_| (rng.next() % 7) as f64 - 3.0)
            } else {
                [0; 3].map(|_| rng.uniform(-1.0, 1.0))
            };
            (o, d)
        })
        .collect()
}

/// Batched casts through the map's bits, which jump over whole bricks where
/// nothing can end a ray, answer exactly what the cell-by-cell walk
/// (`Map::cast_rays`, the reference) answers: cell, centre, distance and
/// probability, with and without stopping at unknown cells, with and without
/// a max range, on maps whose brick slots are in a dense array and in a hash.
#[test]
fn batched_casts_jump_bricks_and_answer_as_the_cell_walk() {
    let maps = [
        (block_map(7, 80, false), [1.2f64, 1.6, 2.0], 3.0),
        (block_map(8, 80, true), [1.2, 1.6, 2.0], 3.0),
        // Bricks that pass and bricks that don't, side by side.
        (block_map(9, 600, false), [1.2, 1.6, 2.0], 3.0),
        (intel().clone(), CORRIDOR, 10.0),
    ];
    let mut rng = Rng(0x5eed);
    for (m, centre, spread) in &maps {
        let cells = m.ray_cells();
        let rays = some_rays(&mut rng, 6000, *centre, *spread);
        let mut hits = 0;
        for max_range in [None, Some(0.35), Some(2.5), Some(1e4)] {
            for stop_at_unknown in [false, true] {
                let want = m.cast_rays(&rays, max_range, stop_at_unknown);
                let got = m.cast_rays_in(&cells, &rays, max_range, stop_at_unknown);
                for (i, (w, g)) in want.iter().zip(&got).enumerate() {
                    assert_eq!(answer(g), answer(w), "ray {i} {:?} {max_range:?}", rays[i]);
                    hits += matches!(w, Ok(occmap::RayCast { hit: Some(h), .. }) if !h.probability.is_nan())
                        as usize;
                }
            }
        }
        assert!(hits > 400, "{hits} hits: the rays must meet occupied cells");
    }
}
