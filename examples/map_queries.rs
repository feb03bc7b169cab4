//! Reading a map in world coordinates: what it holds at a point, where a
//! ray first meets an occupied cell (OctoMap's `castRay`), the occupied
//! cells in a box, and the map's bounds. Also shows taking a snapshot of
//! the map while mapping goes on.
//!
//! ```sh
//! cargo run --release --example map_queries
//! ```
//!
//! On the Intel lab at 5 cm: a point on the south corridor's wall, one in
//! the corridor 0.8 m from it, and a ray from there towards the wall.

use occmap::input::{load_input, InputOptions};
use occmap::{Backend, MapConfig, Mapper};

const INTEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/2d/intel.gfs.log");

fn main() -> occmap::Result<()> {
    let config = MapConfig {
        ignore_no_return: true,
        ..MapConfig::new_2d(0.05)
    };
    let mut mapper = Mapper::new(config.clone(), Backend::Cpu)?;
    let scans = load_input(INTEL.as_ref(), &InputOptions::default())?.measurements;
    let (first_half, second_half) = scans.split_at(scans.len() / 2);
    for m in first_half {
        mapper.insert_scan(&m.to_scan(&config)?)?;
    }
    // The map so far, without ending the run.
    let half = mapper.snapshot()?;
    for m in second_half {
        mapper.insert_scan(&m.to_scan(&config)?)?;
    }
    let (map, _) = mapper.finish()?;
    println!(
        "known cells: {} after half the scans, {} after all",
        half.summary().known_cells,
        map.summary().known_cells
    );

    let wall = [-7.625, -16.175, 0.0];
    let corridor = [-7.625, -16.975, 0.0];
    for (name, p) in [("wall", wall), ("corridor", corridor)] {
        let q = map.query_point(p)?;
        println!(
            "{name} {p:?}: {} (probability {:?}), cell {:?}",
            q.state.name(),
            q.probability,
            q.cell
        );
    }

    // North from the corridor, at most 5 m.
    match map.cast_ray(corridor, [0.0, 1.0, 0.0], Some(5.0))? {
        Some(hit) => println!(
            "ray north from the corridor hits cell {:?} at {:.3} m (probability {:.3})",
            hit.cell, hit.distance, hit.probability
        ),
        None => println!("ray north from the corridor hits nothing within 5 m"),
    }

    // Occupied cells within a metre of the wall point.
    let lo = [wall[0] - 1.0, wall[1] - 1.0, -1.0];
    let hi = [wall[0] + 1.0, wall[1] + 1.0, 1.0];
    let near = map
        .cells_in_box(lo, hi)?
        .filter(|&(cell, _)| map.state(cell) == occmap::CellState::Occupied)
        .count();
    println!("occupied cells within 1 m of the wall point: {near}");
    if let Some(b) = map.bounds() {
        println!("bounds: {:?} to {:?} (m)", b.min, b.max);
    }
    Ok(())
}
