//! `occmap info`: facts about a map file, or about the GPU adapters.

use super::output::print_json;
use clap::Args;
use occmap::job;
use occmap::Result;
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
    let file = job::MapFile::read(&path)?;
    let (m, bt) = (&file.map, &file.bt);
    let s = m.summary();
    if json {
        print_json(&file.info_json());
    } else {
        println!("{}", path.display());
        if let Some(t) = &bt {
            let i = t;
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
            println!("  as an occmap map:");
        }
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
    Ok(0)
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
