//! The OctoMap row of the benchmark: builds `benches/octomap_baseline.cpp`
//! against the system's liboctomap (Debian: `liboctomap-dev`) and runs it on
//! the same rays. OctoMap is an optional comparison, so every failure here is
//! a note in the report, not an error.

use super::report::BenchRow;
use occmap::sensor::Measurement;
use occmap::MapConfig;
use occmap::RayKind;
use std::path::Path;
use std::process::Command;

const SOURCE: &str = include_str!("../../../benches/octomap_baseline.cpp");

/// The scans as the baseline reads them. OctoMap has no "miss" ray: a
/// no-return is given as a point beyond max range, which OctoMap clears up to
/// max range and does not mark, as occmap does.
fn encode(config: &MapConfig, scans: &[Measurement]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    out.extend_from_slice(&config.resolution.to_le_bytes());
    out.extend_from_slice(&config.max_range.to_le_bytes());
    let nonempty = scans
        .iter()
        .filter(|s| s.to_scan(config).is_ok_and(|s| !s.rays.is_empty()))
        .count();
    out.extend_from_slice(&(nonempty as u32).to_le_bytes());
    // occmap puts 2D rays in the middle of layer 0; so does the baseline.
    let flat = config.dims == occmap::Dims::Two;
    let z = |v: f64| if flat { 0.5 * config.resolution } else { v };
    for s in scans {
        let scan = s.to_scan(config).map_err(|e| e.to_string())?;
        let Some(first) = scan.rays.first() else {
            continue;
        };
        let o = first.origin;
        for v in [o.x, o.y, z(o.z)] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&(scan.rays.len() as u32).to_le_bytes());
        for r in &scan.rays {
            let mut end = r.end;
            if r.kind == RayKind::Miss {
                let d = (r.end - r.origin).normalize_or_zero();
                end = r.origin + d * (2.0 * config.max_range + 1.0);
            }
            for v in [end.x, end.y, z(end.z)] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    Ok(out)
}

/// `cell_updates`: occmap's count for the same rays (OctoMap walks the same cells).
pub fn measure(
    config: &MapConfig,
    scans: &[Measurement],
    cell_updates: u64,
    work_dir: &Path,
) -> Result<BenchRow, String> {
    std::fs::create_dir_all(work_dir).map_err(|e| format!("{}: {e}", work_dir.display()))?;
    let src = work_dir.join("octomap_baseline.cpp");
    let exe = work_dir.join("octomap_baseline");
    occmap::io::write_atomic(&src, SOURCE.as_bytes()).map_err(|e| e.to_string())?;
    let built = Command::new("g++")
        .args(["-O2", "-std=c++17", "-o"])
        .arg(&exe)
        .arg(&src)
        .args(["-loctomap", "-loctomath"])
        .output()
        .map_err(|e| format!("g++ not found ({e}); install g++ and liboctomap-dev"))?;
    if !built.status.success() {
        return Err(format!(
            "could not build the OctoMap baseline (install liboctomap-dev): {}",
            String::from_utf8_lossy(&built.stderr)
                .lines()
                .next()
                .unwrap_or("")
        ));
    }
    let rays = work_dir.join("rays.bin");
    occmap::io::write_atomic(&rays, &encode(config, scans)?).map_err(|e| e.to_string())?;
    let out = Command::new(&exe)
        .arg(&rays)
        .output()
        .map_err(|e| e.to_string())?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("baseline output: {e}"))?;
    let get = |k: &str| v[k].as_f64().unwrap_or(0.0);
    let secs = get("seconds").max(1e-9);
    let rays = get("rays");
    Ok(BenchRow {
        stage_seconds: Vec::new(),
        backend: "octomap".into(),
        device: "OctoMap 1.9 OcTree::insertPointCloud, 1 thread".into(),
        seconds: secs,
        prepare_seconds: 0.0,
        engine_seconds: secs,
        rays_per_second: rays / secs,
        cell_updates_per_second: cell_updates as f64 / secs,
        known_cells: get("known_cells") as u64,
        memory_bytes: get("memory_bytes") as u64,
        bytes_per_known_cell: get("memory_bytes") / get("known_cells").max(1.0),
        vs_cpu1: None,
        vs_octomap: None,
    })
}
