//! `occmap info`: facts about a map file, or about the GPU adapters.

use super::output::print_json;
use clap::Args;
use occmap::io::bt::BtTree;
use occmap::io::ot::OtTree;
use occmap::job;
use occmap::tiles;
use occmap::MapSummary;
use occmap::{Error, Map, Result};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Map file (any format occmap reads); not needed with --gpu.
    #[arg(required_unless_present = "gpu")]
    pub map: Option<PathBuf>,
    /// Report GPU adapters, backend and limits instead.
    #[arg(long)]
    pub gpu: bool,
    /// Machine-readable output (keys documented in README.md).
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: InfoArgs) -> Result<i32> {
    let InfoArgs { map, gpu, json } = a;
    if gpu {
        return gpu_info(json);
    }
    let path = map.expect("clap requires MAP unless --gpu");
    if path.is_dir() {
        return store_info(&path, json);
    }
    let f = read(&path)?;
    let s = f.map.as_ref().map(|m| m.summary());
    if json {
        let v = match &f.ot {
            Some(t) => serde_json::json!({
                "format": "ot",
                "resolution": t.resolution,
                "nodes": t.nodes,
                "inner_nodes": t.inner_nodes,
                "leaves": t.leaves.len(),
                "map": s.as_ref().map(job::summary_json),
            }),
            None => job::info_json(f.map.as_ref(), f.bt.as_ref().map(|t| &t.info)),
        };
        print_json(&v);
        return Ok(0);
    }
    println!("{}", path.display());
    if let Some(t) = &f.bt {
        print_bt(t, s.is_some());
    }
    if let Some(t) = &f.ot {
        print_ot(t);
    }
    if let Some(s) = &s {
        print_summary(s);
    }
    Ok(0)
}

/// A map file as `info` reports it: OctoMap's own facts for a tree, and
/// the map it expands to (none for a `.bt` too large to expand).
struct Facts {
    bt: Option<BtTree>,
    ot: Option<OtTree>,
    map: Option<Map>,
}

fn read(path: &Path) -> Result<Facts> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bt = if occmap::io::bt::is_bt(&bytes) {
        Some(occmap::io::bt::decode_bt(&bytes, path)?)
    } else {
        None
    };
    let ot = if occmap::io::ot::is_ot(&bytes) {
        Some(occmap::io::ot::decode_ot(&bytes, path)?)
    } else {
        None
    };
    let map = match (&bt, &ot) {
        (Some(t), _) if !t.expands() => None,
        (Some(t), _) => Some(t.to_map(path)?),
        (_, Some(t)) => Some(t.to_map(path)?),
        _ => Some(occmap::io::read_map(path)?),
    };
    Ok(Facts { bt, ot, map })
}

fn print_bt(t: &BtTree, expanded: bool) {
    let i = &t.info;
    println!(
        "  OctoMap .bt     id {}, resolution {} m",
        i.id, i.resolution
    );
    println!("  nodes           {}", occmap::text::s_int(i.nodes));
    println!(
        "  leaves          {} occupied, {} free",
        occmap::text::s_int(i.occupied_leaves),
        occmap::text::s_int(i.free_leaves)
    );
    println!(
        "  volume          {:.6} m^3 occupied, {:.6} m^3 free",
        i.occupied_volume_m3, i.free_volume_m3
    );
    if expanded {
        println!("  as an occmap map:");
    } else {
        println!(
                "  as an occmap map: not expanded ({} cells, over {}; set OCCMAP_MAX_CELLS to expand it)",
                occmap::text::s_int(i.occupied_cells.saturating_add(i.free_cells)),
                occmap::text::s_int(occmap::limits::Limit::Cells.value())
            );
    }
}

fn print_ot(t: &OtTree) {
    println!("  OctoMap .ot     id OcTree, resolution {} m", t.resolution);
    println!(
        "  nodes           {} ({} inner, {} leaves)",
        occmap::text::s_int(t.nodes),
        occmap::text::s_int(t.inner_nodes),
        occmap::text::s_int(t.leaves.len() as u64)
    );
    println!("  as an occmap map:");
}

/// `occmap info DIR`: a store's facts from its manifest (no tile is read;
/// each tile's file is checked to be there at its size).
pub fn store_info(dir: &Path, json: bool) -> Result<i32> {
    let (s, m) = tiles::store_summary(dir)?;
    for e in m.tiles.iter().filter(|e| !e.file.is_empty()) {
        let p = dir.join(&e.file);
        let len = std::fs::metadata(&p).map(|m| m.len()).ok();
        if len != Some(e.bytes) {
            let what = match len {
                None => "is missing".to_string(),
                Some(n) => format!("is {n} bytes, the manifest says {}", e.bytes),
            };
            return Err(Error::input(
                &p,
                0,
                "tile",
                format!(
                    "tile ({}, {}, {}) {what}: the store is damaged",
                    e.key[0], e.key[1], e.key[2]
                ),
            ));
        }
    }
    if json {
        let mut v = occmap::job::summary_json(&s);
        v["format"] = "tiles".into();
        v["tiles"] = m.tiles.len().into();
        v["tile_size"] = occmap::text::round_to(m.tile_size, 9).into();
        v["tile_bricks"] = m.tile_bricks.into();
        print_json(&v);
        return Ok(0);
    }
    println!("{}", dir.display());
    println!(
        "  tile store      {} tiles of {} m ({} bricks a side)",
        m.tiles.len(),
        occmap::text::round_to(m.tile_size, 6),
        m.tile_bricks
    );
    print_summary(&s);
    Ok(0)
}

pub fn print_summary(s: &MapSummary) {
    let dims = match s.dims {
        occmap::Dims::Two => "2D",
        occmap::Dims::Three => "3D",
    };
    println!("  resolution      {} m, {dims}", s.resolution);
    println!(
        "  bricks          {} of {} cells each",
        occmap::text::s_int(s.bricks as u64),
        occmap::text::s_int(s.cells_per_brick as u64)
    );
    println!("  known cells     {}", occmap::text::s_int(s.known_cells));
    println!(
        "  occupied cells  {}",
        occmap::text::s_int(s.occupied_cells)
    );
    println!("  free cells      {}", occmap::text::s_int(s.free_cells));
    println!(
        "  memory          {} bytes",
        occmap::text::s_int(s.memory_bytes)
    );
    match (s.bounds_min, s.bounds_max) {
        (Some(lo), Some(hi)) => println!(
            "  bounds          [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}] m",
            lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
        ),
        _ => println!("  bounds          (empty map)"),
    }
}

fn gpu_info(json: bool) -> Result<i32> {
    let adapters = occmap::engine::adapters();
    if json {
        print_json(&serde_json::json!({ "adapters": adapters }));
    } else if adapters.is_empty() {
        println!("{}", occmap::engine::LAVAPIPE_HINT);
    } else {
        for a in &adapters {
            println!("adapter  {}", a.name);
            println!("  backend       {}", a.backend);
            println!("  device type   {}", a.device_type);
            println!("  driver        {}", a.driver);
            println!(
                "  limits        storage binding {} B, buffer {} B, {} workgroups per dimension, {} invocations per workgroup",
                occmap::text::s_int(a.max_storage_buffer_binding_size),
                occmap::text::s_int(a.max_buffer_size),
                a.max_compute_workgroups_per_dimension,
                a.max_compute_invocations_per_workgroup
            );
        }
        let auto = if adapters.iter().any(|a| a.device_type != "Cpu") {
            "gpu"
        } else {
            "cpu (only software adapters; `--backend gpu` uses them)"
        };
        println!("auto backend picks: {auto}");
    }
    Ok(if adapters.is_empty() { 1 } else { 0 })
}
