//! The CPU/GPU parity check: the same scans mapped by the CPU twins and by
//! the WGSL shaders (any adapter; Mesa's lavapipe on a machine without a
//! GPU) must give the same map, bit for bit, in both directions.
//!
//! ```sh
//! cargo run --release --example parity_check [LOG]
//! ```
//!
//! Default: the Intel lab log. Exits 1 if a single cell differs.

use occmap::input::{load_input, InputOptions};
use occmap::{compare, Backend, Map, MapConfig, Mapper, Scan};
use std::path::PathBuf;

fn build(config: &MapConfig, backend: Backend, scans: &[Scan]) -> occmap::Result<(Map, String)> {
    let mut mapper = Mapper::new(config.clone(), backend)?;
    let engine = mapper.backend_name();
    mapper.insert_scans(scans)?;
    Ok((mapper.finish()?.0, engine))
}

fn main() -> occmap::Result<()> {
    let log = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/tests/data/2d/intel.gfs.log"
            ))
        });
    let config = MapConfig::new_2d(0.05);
    let scans = load_input(&log, &InputOptions::default())?
        .measurements
        .iter()
        .map(|m| m.to_scan(&config))
        .collect::<occmap::Result<Vec<Scan>>>()?;

    let (cpu, cpu_engine) = build(&config, Backend::Cpu, &scans)?;
    let (gpu, gpu_engine) = build(&config, Backend::Gpu, &scans)?;
    let (a, b) = (compare(&cpu, &gpu), compare(&gpu, &cpu));
    println!("{cpu_engine} vs {gpu_engine}: {} cells agree", a.agree);
    if a.is_exact() && b.is_exact() {
        println!("parity: exact");
        Ok(())
    } else {
        println!(
            "parity: {} differ, {} only on the CPU, {} only on the GPU; e.g. {:?}",
            a.differ, a.only_a, a.only_b, a.examples
        );
        std::process::exit(1)
    }
}
