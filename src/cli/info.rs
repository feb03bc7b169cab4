//! `occmap info`: facts about a map file, or about the GPU adapters.

use super::output::{json_err, print_json};
use clap::Args;
use occmap::job;
use occmap::{Error, Result};
use std::path::PathBuf;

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
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    // A .bt: OctoMap's own counts first, then the map it expands to.
    let bt = if occmap::io::bt::is_bt(&bytes) {
        Some(occmap::io::bt::decode_bt(&bytes, &path)?)
    } else {
        None
    };
    // A tree too large to expand is still reported: its own facts, no map.
    let m = match &bt {
        Some(t) if !t.expands() => None,
        Some(t) => Some(t.to_map(&path)?),
        None => Some(occmap::io::read_map(&path)?),
    };
    let s = m.as_ref().map(|m| m.summary());
    if json {
        let v = match &bt {
            Some(t) => {
                let mut v = serde_json::to_value(&t.info).map_err(json_err)?;
                v["format"] = "bt".into();
                v["map"] = serde_json::to_value(&s).map_err(json_err)?;
                v
            }
            None => serde_json::to_value(&s).map_err(json_err)?,
        };
        print_json(&v);
    } else {
        println!("{}", path.display());
        if let Some(t) = &bt {
            let i = &t.info;
            println!(
                "  OctoMap .bt     id {}, resolution {} m",
                i.id, i.resolution
            );
            println!("  nodes           {}", job::s_int(i.nodes));
            println!(
                "  leaves          {} occupied, {} free",
                job::s_int(i.occupied_leaves),
                job::s_int(i.free_leaves)
            );
            println!(
                "  volume          {:.6} m^3 occupied, {:.6} m^3 free",
                i.occupied_volume_m3, i.free_volume_m3
            );
            match &s {
                Some(_) => println!("  as an occmap map:"),
                None => println!(
                    "  as an occmap map: not expanded ({} cells, over {}; set OCCMAP_MAX_CELLS to expand it)",
                    job::s_int(i.occupied_cells.saturating_add(i.free_cells)),
                    job::s_int(occmap::limits::Limit::Cells.value())
                ),
            }
        }
        if let Some(s) = &s {
            print_summary(s);
        }
    }
    Ok(0)
}

fn print_summary(s: &occmap::map::MapSummary) {
    println!("  resolution      {} m ({:?})", s.resolution, s.dims);
    println!(
        "  bricks          {} of {} cells",
        job::s_int(s.bricks as u64),
        s.cells_per_brick
    );
    println!("  known cells     {}", job::s_int(s.known_cells));
    println!("  occupied cells  {}", job::s_int(s.occupied_cells));
    println!("  free cells      {}", job::s_int(s.free_cells));
    println!("  memory          {} bytes", job::s_int(s.memory_bytes));
    match (s.bounds_min, s.bounds_max) {
        (Some(lo), Some(hi)) => println!(
            "  bounds          [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}] m",
            lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
        ),
        _ => println!("  bounds          (empty map)"),
    }
}

fn gpu_info(json: bool) -> Result<i32> {
    let adapters = occmap::gpu::adapters();
    if json {
        print_json(&serde_json::json!({ "adapters": adapters }));
    } else if adapters.is_empty() {
        println!("{}", occmap::gpu::LAVAPIPE_HINT);
    } else {
        for a in &adapters {
            println!("adapter  {}", a.name);
            println!("  backend       {}", a.backend);
            println!("  device type   {}", a.device_type);
            println!("  driver        {}", a.driver);
            println!(
                "  limits        storage binding {} B, buffer {} B, {} workgroups per dimension, {} invocations per workgroup",
                job::s_int(a.max_storage_buffer_binding_size),
                job::s_int(a.max_buffer_size),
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
