//! Tile stores on the command line: `occmap map --tiles DIR` (with
//! `--tile-size` and `--memory-limit`) and `occmap merge DIR`.

use super::flags::MapFlags;
use super::output::print_json;
use clap::Args;
use occmap::input::InputOptions;
use occmap::tiles::{self, size_text, TileGrid, TileRunOptions};
use occmap::{Error, MapConfig, Result};
use std::path::{Path, PathBuf};

/// The tile flags of `occmap map`.
#[derive(Args, Debug, Clone)]
pub struct TileFlags {
    /// Write the map as a tile store in this directory (a manifest and one
    /// .occ per tile), a group of tiles at a time; a store there from a
    /// stopped run of the same arguments is finished.
    #[arg(long, value_name = "DIR")]
    pub tiles: Option<PathBuf>,
    /// Tile edge (m), rounded to whole bricks.
    #[arg(
        long,
        default_value_t = 25.6,
        value_name = "METRES",
        requires = "tiles"
    )]
    pub tile_size: f64,
    /// Resident memory the run keeps under (e.g. 2GiB, 500MB): tiles are
    /// mapped in groups that fit.
    #[arg(long, value_name = "SIZE", value_parser = tiles::parse_size, requires = "tiles")]
    pub memory_limit: Option<u64>,
    /// Write the store's plan (its groups of tiles) and stop: for runs
    /// that map the groups in several processes (`occmap.dask`).
    #[arg(long, hide = true, requires = "tiles")]
    pub tile_plan: bool,
    /// Map only this group of the plan (no manifest): one worker's share.
    #[arg(long, hide = true, value_name = "K", requires = "tiles")]
    pub tile_group: Option<usize>,
    /// Write the manifest from the groups' entries alone, reading no tile:
    /// for a store whose tiles were uploaded elsewhere (`occmap.dask` with a URL).
    #[arg(long, hide = true, requires = "tiles", conflicts_with_all = ["tile_plan", "tile_group"])]
    pub tile_manifest: bool,
    /// At most N tiles per group (tests and benchmarks of the grouping).
    #[arg(long, hide = true, value_name = "N", requires = "tiles")]
    pub group_tiles: Option<usize>,
}

/// `occmap map INPUTS --tiles DIR`.
pub fn map_tiled(
    inputs: &[PathBuf],
    config: &MapConfig,
    flags: &MapFlags,
    opts: &InputOptions,
    t: &TileFlags,
    json: bool,
) -> Result<i32> {
    let dir = t.tiles.as_ref().expect("map_tiled needs --tiles");
    if !(t.tile_size.is_finite() && t.tile_size > 0.0) {
        return Err(Error::Invalid {
            what: "--tile-size",
            reason: format!("{} m: a tile edge must be above 0", t.tile_size),
        });
    }
    let (bricks, metres) = TileGrid::bricks_for(config, t.tile_size);
    let brick = config.brick_shape().edge(0);
    if !json && (metres - t.tile_size).abs() > 1e-9 * metres {
        eprintln!(
            "occmap: tile size {} m: {bricks} bricks of {brick} cells at {} m (asked {} m)",
            occmap::text::round_to(metres, 6),
            config.resolution,
            t.tile_size
        );
    }
    let o = TileRunOptions {
        tile_bricks: bricks,
        memory_limit: t.memory_limit,
        group: t.tile_group,
        plan_only: t.tile_plan,
        group_tiles: t.group_tiles,
    };
    if t.tile_manifest {
        let names: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
        let grid = TileGrid::new(config, bricks);
        let m = tiles::manifest_from_entries(dir, &names, config, &grid)?;
        println!(
            "wrote the manifest of {} ({} tiles)",
            dir.display(),
            m.tiles.len()
        );
        return Ok(0);
    }
    let start = std::time::Instant::now();
    let mut notes = Vec::new();
    let run = tiles::map_to_store(
        inputs,
        config,
        flags.backend,
        opts,
        dir,
        &o,
        &mut |n: &str| {
            if !json {
                eprintln!("occmap: {n}");
            }
            notes.push(n.to_string());
        },
    )?;
    let secs = start.elapsed().as_secs_f64();
    if json {
        let m = run.manifest.as_ref();
        print_json(&serde_json::json!({
            "store": dir,
            "groups": run.groups,
            "tiles": run.tiles,
            "tile_bricks": bricks,
            "tile_size": occmap::text::round_to(metres, 9),
            "mapped_tiles": run.mapped,
            "splits": run.splits,
            "mapped_groups": run.batches,
            "scans": run.scans,
            "known_cells": m.map(|m| m.known_cells),
            "untiled_memory_bytes": m.map(|m| m.memory_bytes),
            "memory_limit": t.memory_limit,
            "peak_rss_bytes": run.peak_rss,
            "baseline_rss_bytes": run.baseline_rss,
            "seconds": occmap::text::round_to(secs, 3),
        }));
        return Ok(0);
    }
    println!(
        "tiles: mapped {} of {} tiles ({} groups, {} split for memory) in {:.2} s",
        run.mapped, run.tiles, run.groups, run.splits, secs
    );
    if let Some(m) = &run.manifest {
        println!(
            "untiled memory: {} ({} bytes); peak resident memory {}",
            size_text(m.memory_bytes),
            m.memory_bytes,
            run.peak_rss.map_or("unknown".into(), size_text)
        );
        println!("wrote tile store {}", dir.display());
    }
    Ok(0)
}

/// `occmap merge DIR -o FILE`: a tile store joined into one map file.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The tile store (a directory `occmap map --tiles` wrote).
    pub store: PathBuf,
    /// The map to write; its extension picks the format (as `occmap export`).
    #[arg(short, long, value_name = "FILE", required_unless_present_any = ["bt", "ot"])]
    pub output: Option<PathBuf>,
    /// Also write the map as an OctoMap .bt.
    #[arg(long, value_name = "FILE.bt")]
    pub bt: Option<PathBuf>,
    /// Also write the map as an OctoMap .ot.
    #[arg(long, value_name = "FILE.ot")]
    pub ot: Option<PathBuf>,
}

pub fn merge(a: MergeArgs) -> Result<i32> {
    let outs: Vec<&PathBuf> = [&a.output, &a.bt, &a.ot].into_iter().flatten().collect();
    refuse_store_files(&a.store, &outs)?;
    let map = tiles::merge_store(&a.store)?;
    for p in outs {
        occmap::job::save_map(&map, p, &Default::default())?;
        println!("wrote {}", p.display());
    }
    Ok(0)
}

/// An output that is a file of the store (a tile, its manifest) is refused
/// before anything is read.
fn refuse_store_files(store: &Path, outs: &[&PathBuf]) -> Result<()> {
    let files = tiles::store_files(store);
    let dir = std::fs::canonicalize(store).ok();
    for p in outs {
        let canon = std::fs::canonicalize(p).ok().or_else(|| {
            let parent = p.parent().filter(|d| !d.as_os_str().is_empty());
            let parent = std::fs::canonicalize(parent.unwrap_or(Path::new("."))).ok()?;
            Some(parent.join(p.file_name()?))
        });
        let inside = match (&canon, &dir) {
            (Some(c), Some(d)) => c.starts_with(d),
            _ => false,
        };
        if canon.as_ref().is_some_and(|c| files.contains(c)) || inside {
            return Err(Error::input(
                p.as_path(),
                0,
                "--output",
                format!(
                    "is inside the tile store {} being merged (a tile or its manifest): write the merged map elsewhere",
                    store.display()
                ),
            ));
        }
    }
    Ok(())
}

/// A box in x and y (metres): min and max corner.
pub type Region = ([f64; 2], [f64; 2]);

/// Parses `X0,Y0:X1,Y1`.
pub fn parse_region(s: &str) -> std::result::Result<Region, String> {
    let corner = |c: &str| -> std::result::Result<[f64; 2], String> {
        let v: Vec<f64> = c
            .split(',')
            .map(|t| t.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| format!("`{c}` is not X,Y in metres"))?;
        match v.as_slice() {
            [x, y] if x.is_finite() && y.is_finite() => Ok([*x, *y]),
            _ => Err(format!("`{c}` is not X,Y in metres")),
        }
    };
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: expected X0,Y0:X1,Y1, e.g. 0,0:100,50"))?;
    let (lo, hi) = (corner(a)?, corner(b)?);
    if lo[0] >= hi[0] || lo[1] >= hi[1] {
        return Err(format!("`{s}`: X0 must be below X1 and Y0 below Y1"));
    }
    Ok((lo, hi))
}

/// A map (file or tile store), or with `region` its part in that box: of
/// a store, only the tiles the box overlaps are read.
pub fn read_region(path: &Path, region: Option<Region>) -> Result<occmap::Map> {
    let Some((lo, hi)) = region else {
        return occmap::io::read_map(path);
    };
    let map = if path.is_dir() {
        let b = (
            [lo[0], lo[1], f64::NEG_INFINITY],
            [hi[0], hi[1], f64::INFINITY],
        );
        tiles::load_store(path, Some(b))?
    } else {
        occmap::io::read_map(path)?
    };
    Ok(tiles::crop(&map, lo, hi))
}
