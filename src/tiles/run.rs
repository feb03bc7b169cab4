//! `occmap map --tiles`: the inputs mapped into a tile store, a group of
//! tiles at a time, each group in bounded memory.

use super::open::{check_plan, open_dir, store_error_plan};
use super::plan::{self, group_box};
use super::spill::{Spill, SpillWriter, SPILL};
use super::store::{self, Manifest, Plan, StoreLock, TileEntry};
use super::{size_text, split_map, TileGrid, TileKey};
use crate::config::Backend;
use crate::config::{MapConfig, Policy};
use crate::engine::mapper::Mapper;
use crate::error::{Error, Result};
use crate::input::{stream_input, InputOptions};
use crate::job::Runner;
use crate::map::Map;
use crate::measurement::Measurement;
use std::path::{Path, PathBuf};

/// How a tiled run goes.
#[derive(Clone, Debug)]
pub struct TileRunOptions {
    /// Bricks per tile edge.
    pub tile_bricks: i32,
    /// Resident memory (bytes) the run keeps under: groups of tiles are
    /// sized to it, and a group that grows past it is split and mapped again.
    pub memory_limit: Option<u64>,
    /// Map only this group of the plan (one worker's share of a run that
    /// several processes make): no lock, no manifest.
    pub group: Option<usize>,
    /// Write the plan and stop.
    pub plan_only: bool,
    /// At most this many tiles per group (None: as many as the memory
    /// limit allows).
    pub group_tiles: Option<usize>,
}

/// What a tiled run did.
#[derive(Clone, Debug)]
pub struct StoreRun {
    /// Groups in the plan.
    pub groups: usize,
    /// Tiles in the plan.
    pub tiles: usize,
    /// Tiles this run mapped (the others were there already).
    pub mapped: usize,
    /// Times a group outgrew the memory limit and was split.
    pub splits: usize,
    /// Groups mapped (with a memory limit, groups grow to what the first
    /// ones took).
    pub batches: usize,
    /// Scans in the inputs.
    pub scans: usize,
    /// The manifest written (None for a plan or one group).
    pub manifest: Option<Manifest>,
    /// The process's peak resident memory (bytes).
    pub peak_rss: Option<u64>,
    /// Its resident memory before the run (bytes): the limit is on what
    /// the run adds to it.
    pub baseline_rss: u64,
}

/// The message a group's mapping stops with when it outgrows the limit.
const OVER_LIMIT: &str = "over the memory limit";

/// Maps `inputs` into the tile store `dir` (see [`super::Manifest`]); a store
/// there from a stopped run of the same arguments is finished. `notes`
/// gets what is worth telling (the plan, the memory).
pub fn map_to_store(
    inputs: &[PathBuf],
    config: &MapConfig,
    backend: Backend,
    opts: &InputOptions,
    dir: &Path,
    o: &TileRunOptions,
    notes: &mut dyn FnMut(&str),
) -> Result<StoreRun> {
    config.validate()?;
    let baseline = current_rss();
    let grid = TileGrid::new(config, o.tile_bricks);
    check_memory_limit(config, &grid, o)?;
    let input_names: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
    let existing = open_dir(dir)?;
    if let Some(p) = &existing {
        check_plan(dir, p, config, &grid, &input_names)?;
    }
    let _lock = match o.group {
        Some(_) => None,
        None => Some(StoreLock::take(dir)?),
    };
    if o.group.is_none() {
        // One a stopped run left.
        let _ = std::fs::remove_file(dir.join(SPILL));
    }
    let (plan, spill) = match existing {
        Some(p) => (p, None),
        None => new_plan(inputs, config, opts, dir, &grid, o, &input_names)?,
    };
    let tiles: usize = plan.groups.iter().map(Vec::len).sum();
    notes(&format!(
        "tiles: {tiles} of {} m ({} bricks a side) in {} groups, {} scans",
        crate::numbers::round_to(store::tile_size(config, &grid), 6),
        grid.bricks,
        plan.groups.len(),
        plan.reaches.len()
    ));
    let mut run = StoreRun {
        groups: plan.groups.len(),
        tiles,
        mapped: 0,
        splits: 0,
        batches: 0,
        scans: plan.reaches.len(),
        manifest: None,
        peak_rss: None,
        baseline_rss: baseline,
    };
    if o.plan_only {
        return Ok(run);
    }
    let chosen = chosen_groups(&plan, o)?;
    let mapping = Mapping {
        inputs,
        config,
        backend,
        opts,
        dir,
        grid: &grid,
        plan: &plan,
        // The limit is on what the mapping adds to the process as it was
        // before (its code, the inputs' buffers): a fixed overhead. At the
        // end of a group its bricks are in memory three times at most (the
        // engine's, the map handed over, the tiles cut from it), so the
        // mapping itself is held to a third.
        limit: o.memory_limit.map(|l| (l / 3).saturating_add(baseline)),
        spill: spill.as_ref(),
    };
    map_groups(&mapping, &chosen, o, &mut run)?;
    if o.group.is_none() {
        let m = write_manifest(dir, config, &grid, &plan, tiles)?;
        notes(&format!(
            "untiled, this map would need {} in memory ({} bytes, {} bricks)",
            size_text(m.memory_bytes),
            m.memory_bytes,
            m.tiles.iter().map(|e| e.bricks).sum::<u64>()
        ));
        run.manifest = Some(m);
    }
    run.peak_rss = crate::job::peak_rss_bytes();
    Ok(run)
}

/// Refuses a `--memory-limit` below what one tile can need.
fn check_memory_limit(config: &MapConfig, grid: &TileGrid, o: &TileRunOptions) -> Result<()> {
    let tile_bytes = grid.tile_bytes(config);
    if let Some(limit) = o.memory_limit {
        if tile_bytes > limit {
            return Err(Error::Invalid {
                what: "--memory-limit",
                reason: format!(
                    "one tile ({} bricks, {} m a side) needs up to {} ({tile_bytes} bytes) with every brick mapped, more than the limit of {} ({limit} bytes): raise --memory-limit or use a smaller --tile-size",
                    grid.bricks_per_tile(),
                    crate::numbers::round_to(store::tile_size(config, grid), 6),
                    size_text(tile_bytes),
                    size_text(limit),
                ),
            });
        }
    }
    Ok(())
}

/// A new store's plan, written to `dir`, and (unless only the plan is
/// made) the turns bucketed by the groups they reach.
fn new_plan(
    inputs: &[PathBuf],
    config: &MapConfig,
    opts: &InputOptions,
    dir: &Path,
    grid: &TileGrid,
    o: &TileRunOptions,
    input_names: &[String],
) -> Result<(Plan, Option<Spill>)> {
    if o.group.is_some() {
        return Err(store_error_plan(dir));
    }
    // Bucketing the turns in the first pass: each group reads back
    // the turns that reach it, not the inputs (see `spill`).
    let mut writer = match o.plan_only {
        true => None,
        false => Some(SpillWriter::create(dir)?),
    };
    let p = make_plan(inputs, config, opts, grid, o, input_names, writer.as_mut())?;
    let spill = writer.map(SpillWriter::finish).transpose()?.flatten();
    store::write_plan(dir, &p)?;
    Ok((p, spill))
}

/// The groups this run maps: `--tile-group`'s one, or all.
fn chosen_groups(plan: &Plan, o: &TileRunOptions) -> Result<Vec<usize>> {
    Ok(match o.group {
        Some(k) if k >= plan.groups.len() => {
            return Err(Error::Invalid {
                what: "--tile-group",
                reason: format!("group {k}: the plan has {} groups", plan.groups.len()),
            })
        }
        Some(k) => vec![k],
        None => (0..plan.groups.len()).collect(),
    })
}

/// Maps the tiles of the chosen groups not done yet. Groups of a run with a
/// memory limit grow to what the groups mapped so far took per tile (a
/// tile rarely has every brick mapped, as the plan assumes), with half the
/// room to spare; a group that still outgrows the limit is halved and
/// mapped again.
fn map_groups(
    mapping: &Mapping,
    chosen: &[usize],
    o: &TileRunOptions,
    run: &mut StoreRun,
) -> Result<()> {
    let (plan, dir) = (mapping.plan, mapping.dir);
    let adaptive = o.memory_limit.is_some() && o.group.is_none() && o.group_tiles.is_none();
    let done = store::done_tiles(dir);
    let mut todo: Vec<Vec<TileKey>> = chosen
        .iter()
        .rev()
        .map(|&k| {
            let g = plan.groups[k].iter();
            g.copied().filter(|t| !done.contains_key(t)).collect()
        })
        .collect();
    let mut per_tile = 0u64;
    while let Some(g) = todo.pop() {
        if g.is_empty() {
            continue;
        }
        match mapping.group(&g)? {
            Some(used) => {
                run.mapped += g.len();
                run.batches += 1;
                if adaptive {
                    per_tile = per_tile.max(used / g.len() as u64).max(1);
                    // `used` counts the whole group: the engine's bricks, the map
                    // handed over and the tiles cut from it.
                    let room = o.memory_limit.unwrap_or(0) / 2;
                    let rest: Vec<TileKey> = todo.drain(..).flatten().collect();
                    let cap = (room / per_tile).max(1) as usize;
                    todo = plan::groups(rest, cap).into_iter().rev().collect();
                }
            }
            None if g.len() == 1 => {
                let t = g[0];
                return Err(Error::Invalid {
                    what: "--memory-limit",
                    reason: format!(
                        "mapping tile ({}, {}, {}) alone took the process past the limit of {}: the rays that reach the tile touch more bricks than that; raise --memory-limit or use a smaller --tile-size",
                        t[0], t[1], t[2],
                        size_text(o.memory_limit.unwrap_or(0))
                    ),
                });
            }
            None => {
                run.splits += 1;
                let (a, b) = plan::halves(&g);
                todo.push(b);
                todo.push(a);
            }
        }
    }
    Ok(())
}

/// The manifest, written last, from the entries of every tile of the plan.
fn write_manifest(
    dir: &Path,
    config: &MapConfig,
    grid: &TileGrid,
    plan: &Plan,
    tiles: usize,
) -> Result<Manifest> {
    let mut entries: Vec<TileEntry> = Vec::with_capacity(tiles);
    let mut done = store::done_tiles(dir);
    for t in plan.groups.iter().flatten() {
        match done.remove(t) {
            Some(e) => entries.push(e),
            None => {
                return Err(Error::write(
                    dir.join(store::tile_file(*t)),
                    "the tile is missing after its group was mapped",
                ))
            }
        }
    }
    store::write_manifest(dir, config, grid, entries)
}

/// The first pass: every scan's reach, the tiles they touch, the groups.
fn make_plan(
    inputs: &[PathBuf],
    config: &MapConfig,
    opts: &InputOptions,
    grid: &TileGrid,
    o: &TileRunOptions,
    names: &[String],
    mut spill: Option<&mut SpillWriter>,
) -> Result<Plan> {
    use rayon::prelude::*;
    let mut reaches = Vec::new();
    let mut pending = Vec::new();
    // Reaches are found a few scans at a time in parallel (a lidar turn's
    // rays are made to find its box).
    let flush = |pending: &mut Vec<crate::measurement::Measurement>,
                 reaches: &mut Vec<Option<super::CellBox>>| {
        let r: Vec<_> = pending
            .par_iter()
            .map(|m| plan::reach_of(m, config))
            .collect();
        reaches.extend(r);
        pending.clear();
    };
    for (k, path) in inputs.iter().enumerate() {
        stream_input(path, opts, &mut |m| {
            if let Some(w) = spill.as_deref_mut() {
                w.push(&m, k)?;
            }
            pending.push(m);
            if pending.len() >= 8 {
                flush(&mut pending, &mut reaches);
            }
            Ok(())
        })?;
    }
    flush(&mut pending, &mut reaches);
    let tiles = plan::tiles_touched(grid, &reaches).map_err(|i| Error::Invalid {
        what: "--tile-size",
        reason: format!(
            "scan {i} reaches more than {} tiles: use a larger --tile-size",
            plan::MAX_TILES_PER_SCAN
        ),
    })?;
    // A group starts at a quarter of the limit in whole tiles: the rays that
    // reach a group touch bricks around it too; a group that still outgrows
    // the limit is split as it is mapped.
    let per_group = match o.memory_limit {
        Some(limit) => (limit / 4 / grid.tile_bytes(config).max(1)).max(1) as usize,
        None => usize::MAX,
    }
    .min(o.group_tiles.unwrap_or(usize::MAX));
    Ok(Plan {
        format: store::STORE_FORMAT.into(),
        format_version: store::STORE_VERSION,
        config: store::config_json(config),
        tile_bricks: grid.bricks,
        inputs: names.to_vec(),
        reaches,
        groups: plan::groups(tiles.into_iter().collect(), per_group),
    })
}

/// What mapping one group needs.
struct Mapping<'a> {
    inputs: &'a [PathBuf],
    config: &'a MapConfig,
    backend: Backend,
    opts: &'a InputOptions,
    dir: &'a Path,
    grid: &'a TileGrid,
    plan: &'a Plan,
    limit: Option<u64>,
    /// The first pass's turns (None: read the inputs again).
    spill: Option<&'a Spill>,
}

impl Mapping<'_> {
    /// Maps the tiles `tiles` and writes them: Some(the most resident
    /// memory the mapping added, bytes), or None when the process outgrew
    /// the memory limit (nothing written).
    fn group(&self, tiles: &[TileKey]) -> Result<Option<u64>> {
        let b = group_box(self.grid, tiles);
        let before = current_rss();
        let mut peak = before;
        let mut runner = Runner::new(Mapper::new(self.config.clone(), self.backend)?, Some(0));
        let mut skipped = Vec::new();
        let reaches = &self.plan.reaches;
        let per_ray = self.config.policy == Policy::PerRay;
        let mut over = false;
        let mut feed = |idx: usize, m: &Measurement, path: &Path| -> Result<()> {
            let Some(&reach) = reaches.get(idx) else {
                return Err(changed(path));
            };
            if reach.is_none_or(|r| r.intersects(&b)) {
                let kept = match m {
                    Measurement::Lidar(l) if !per_ray => {
                        plan::readings_reaching(l, self.config, &b)
                    }
                    _ => None,
                };
                match kept {
                    Some(l) => runner.insert_checked(
                        &Measurement::Lidar(l),
                        path,
                        self.opts.skip_bad,
                        &mut skipped,
                    )?,
                    None => runner.insert_checked(m, path, self.opts.skip_bad, &mut skipped)?,
                }
            } else if per_ray {
                // Its place in its batch is kept: per-ray clamps once per batch.
                runner.set_passing(true);
                let r = runner.insert_checked(m, path, self.opts.skip_bad, &mut skipped);
                runner.set_passing(false);
                r?;
            }
            if let Some(limit) = self.limit {
                let now = current_rss();
                peak = peak.max(now);
                if now > limit {
                    over = true;
                    return Err(Error::Invalid {
                        what: "memory",
                        reason: OVER_LIMIT.into(),
                    });
                }
            }
            Ok(())
        };
        let read = match self.spill {
            // The spilled turns that reach the group (per-ray: every turn,
            // the others passed).
            Some(spill) => (|| {
                let mut file = spill.open()?;
                for (idx, reach) in reaches.iter().enumerate() {
                    if per_ray || reach.is_none_or(|r| r.intersects(&b)) {
                        let (turn, k) = spill.read(&mut file, idx)?;
                        feed(idx, &Measurement::Lidar(turn), &self.inputs[k])?;
                    }
                }
                Ok(())
            })(),
            None => (|| {
                let mut i = 0usize;
                for path in self.inputs {
                    stream_input(path, self.opts, &mut |m| {
                        i += 1;
                        feed(i - 1, &m, path)
                    })?;
                }
                if i != reaches.len() {
                    return Err(changed(&self.inputs[self.inputs.len() - 1]));
                }
                Ok(())
            })(),
        };
        match read {
            Err(_) if over => {
                drop(runner);
                trim();
                return Ok(None);
            }
            Err(e) => return Err(e),
            Ok(()) => {}
        }
        let run = runner.finish()?;
        let parts = split_map(&run.map, self.grid);
        peak = peak.max(current_rss());
        drop(run);
        let empty = Map::new(self.config.clone());
        // Tiles are written in parallel (each file is synced), then their
        // entries, which make them count as done.
        use rayon::prelude::*;
        let entries = tiles
            .par_iter()
            .map(|t| store::write_tile(self.dir, self.grid, *t, parts.get(t).unwrap_or(&empty)))
            .collect::<Result<Vec<_>>>()?;
        store::write_entries(self.dir, &entries)?;
        drop(parts);
        trim();
        Ok(Some(peak.saturating_sub(before)))
    }
}

fn changed(path: &Path) -> Error {
    Error::input(
        path,
        0,
        "inputs",
        "the inputs hold another number of scans than when the tile store was planned: they changed; use a new directory",
    )
}

/// The process's resident memory now (Linux), in bytes; 0 when unknown.
pub fn current_rss() -> u64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/statm") else {
        return 0;
    };
    let pages: u64 = s
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    // SAFETY: sysconf has no preconditions.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    pages * page.max(4096) as u64
}

/// Hands freed memory back to the system, so the next group starts from
/// the resident memory of the last one's leftovers, not its peak.
fn trim() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only releases free heap memory.
    unsafe {
        libc::malloc_trim(0);
    }
}
