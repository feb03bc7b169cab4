// Long: the store's layout, its files' checks and the lock, kept together.
//! The tile store: a directory that holds one map as tiles.
//!
//! | path                    | what                                                    |
//! |-------------------------|---------------------------------------------------------|
//! | `plan.json`             | written first: the config, the tile edge, the inputs,   |
//! |                         | each scan's reach and the groups of tiles               |
//! | `tiles/t_X_Y_Z.occ.zst` | one tile: the `.occ` of the bricks of tile (X, Y, Z),   |
//! |                         | as one zstd frame ([`super::tile_io`]; a tile with no   |
//! |                         | known cell has no file)                                 |
//! | `tiles/done_X_Y_Z.json` | the entries (below) of a group of tiles mapped together |
//! |                         | (named by its first tile), written after their files    |
//! | `manifest.json`         | written last: format version, the map config, the tile  |
//! |                         | edge, and per tile its key, file, bounds, counts, bytes |
//! |                         | and CRC32 of the file as stored, and the size of the    |
//! |                         | `.occ` inside                                           |
//! | `lock`                  | while a run writes the store: its process id            |
//!
//! Every file is written atomically ([`crate::io::write_atomic`]), so a
//! killed run leaves whole tiles or none; a run started again with the same
//! arguments maps only the tiles whose entry is missing. A store is read
//! only through its manifest: a tile whose file is missing, of another size
//! or checksum, or of another config is an error naming the tile.
//!
//! Version 2 compresses the tiles. A finished version-1 store (plain `.occ`
//! tiles) is still read; one is not resumed or written into.

pub use super::tile_io::{read_tile, tile_file, write_tile, TileEntry, TILES};
use super::{store_error, CellBox, TileGrid, TileKey};
use crate::config::MapConfig;
use crate::error::{Error, Result};
use crate::io::occ;
use crate::map::Map;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A brick key as (z, y, x), the order of a `.occ`.
type BrickKeyZyx = [i32; 3];

/// The store format this build writes (and resumes).
pub const STORE_VERSION: u32 = 2;
/// The first version whose tiles are compressed; older finished stores
/// are read, not resumed.
const OLDEST_READ: u32 = 1;
/// The manifest's `format` field.
pub const STORE_FORMAT: &str = "occmap-tiles";
/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";
/// The plan's file name.
pub const PLAN: &str = "plan.json";
/// The lock's file name.
pub const LOCK: &str = "lock";

/// The store's manifest.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// Always `STORE_FORMAT`.
    pub format: String,
    /// `STORE_VERSION`.
    pub format_version: u32,
    /// The map config, as the `.occ` header holds it (exact floats).
    pub config: serde_json::Value,
    /// Bricks per tile edge.
    pub tile_bricks: i32,
    /// Tile edge in metres.
    pub tile_size: f64,
    /// Cells per brick edge (x, y, z).
    pub brick_cells: [i32; 3],
    /// Bytes the whole map takes in memory when loaded as one.
    pub memory_bytes: u64,
    /// Known cells of every tile.
    pub known_cells: u64,
    /// Every tile, in key order (z, y, x).
    pub tiles: Vec<TileEntry>,
}

/// What a run plans, written before any tile.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Plan {
    /// Always [`STORE_FORMAT`].
    pub format: String,
    /// [`STORE_VERSION`].
    pub format_version: u32,
    /// The map config, as the `.occ` header holds it.
    pub config: serde_json::Value,
    /// Bricks per tile edge.
    pub tile_bricks: i32,
    /// The inputs, as given.
    pub inputs: Vec<String>,
    /// Each scan's reach in cells, in input order (None: unknown, mapped
    /// with every group).
    pub reaches: Vec<Option<CellBox>>,
    /// The tiles, grouped as they are mapped.
    pub groups: Vec<Vec<TileKey>>,
}

/// The config as JSON, exactly as a `.occ` header holds it.
pub fn config_json(config: &MapConfig) -> serde_json::Value {
    serde_json::from_slice(&occ::encode_header(config)).expect("the header is JSON")
}

/// The config a manifest or plan at `path` holds.
pub fn config_of(v: &serde_json::Value, path: &Path) -> Result<MapConfig> {
    let bytes = serde_json::to_vec(v).expect("JSON encodes");
    occ::decode_header(&bytes, path)
}

/// True when `path` is a tile store (a directory with a manifest).
pub fn is_store(path: &Path) -> bool {
    path.is_dir() && path.join(MANIFEST).is_file()
}

fn entries_path(dir: &Path, first: TileKey) -> PathBuf {
    dir.join(format!(
        "{TILES}/done_{}_{}_{}.json",
        first[0], first[1], first[2]
    ))
}

/// Reads a JSON file of the store.
fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_slice(&bytes).map_err(|e| {
        Error::input(
            path,
            e.line(),
            "json",
            format!("not a tile store file: {e}"),
        )
    })
}

/// Checks the format and that `version` is one of `oldest..=STORE_VERSION`.
fn check_format(path: &Path, format: &str, version: u32, oldest: u32) -> Result<()> {
    if format != STORE_FORMAT {
        return Err(store_error(
            path,
            "format",
            format!("`{format}` is not an occmap tile store (expected `{STORE_FORMAT}`)"),
        ));
    }
    if version < oldest && version >= OLDEST_READ {
        return Err(store_error(
            path,
            "format_version",
            format!(
                "tile store version {version} was written by an older occmap; this build reads \
                 it once finished but resumes only version {STORE_VERSION}: map into a new directory"
            ),
        ));
    }
    if !(oldest..=STORE_VERSION).contains(&version) {
        return Err(store_error(
            path,
            "format_version",
            format!(
                "tile store version {version}; this build reads versions {OLDEST_READ} to {STORE_VERSION}"
            ),
        ));
    }
    Ok(())
}

/// Reads and checks the plan of store `dir`, if there is one.
pub fn read_plan(dir: &Path) -> Result<Option<Plan>> {
    let path = dir.join(PLAN);
    if !path.exists() {
        return Ok(None);
    }
    let plan: Plan = read_json(&path)?;
    check_format(&path, &plan.format, plan.format_version, STORE_VERSION)?;
    Ok(Some(plan))
}

/// Writes the plan (atomically).
pub fn write_plan(dir: &Path, plan: &Plan) -> Result<()> {
    let bytes = serde_json::to_vec(plan).expect("JSON encodes");
    crate::io::write_atomic(&dir.join(PLAN), &bytes)
}

/// Reads and checks the manifest of store `dir`, and its config.
pub fn read_manifest(dir: &Path) -> Result<(Manifest, MapConfig)> {
    let path = dir.join(MANIFEST);
    if !path.is_file() {
        return Err(store_error(
            dir,
            MANIFEST,
            format!(
                "not a finished tile store: {} is missing (a run that was stopped: run it again to finish it)",
                path.display()
            ),
        ));
    }
    let m: Manifest = read_json(&path)?;
    check_format(&path, &m.format, m.format_version, OLDEST_READ)?;
    let compressed = m.format_version >= 2;
    if let Some(e) = m
        .tiles
        .iter()
        .find(|e| !e.file.is_empty() && e.occ_bytes.is_some() != compressed)
    {
        return Err(store_error(
            &path,
            "occ_bytes",
            format!(
                "tile ({}, {}, {}): `occ_bytes` is {} in a version-{} store",
                e.key[0],
                e.key[1],
                e.key[2],
                if compressed { "missing" } else { "given" },
                m.format_version
            ),
        ));
    }
    let config = config_of(&m.config, &path)?;
    let shape = config.brick_shape();
    let cells = [0, 1, 2].map(|a| shape.edge(a));
    if m.brick_cells != cells || m.tile_bricks < 1 {
        return Err(store_error(
            &path,
            "tile_bricks",
            format!(
                "tiles of {} bricks of {:?} cells do not fit the config's bricks ({cells:?} cells)",
                m.tile_bricks, m.brick_cells
            ),
        ));
    }
    Ok((m, config))
}

/// The tiles written whole so far, by key: those of every group's entries
/// whose files are there at the size the entry names (entries are written
/// after their tiles' files).
pub fn done_tiles(dir: &Path) -> std::collections::HashMap<TileKey, TileEntry> {
    let mut out = std::collections::HashMap::new();
    let Ok(rd) = std::fs::read_dir(dir.join(TILES)) else {
        return out;
    };
    for f in rd.filter_map(|e| e.ok()) {
        let name = f.file_name().to_string_lossy().into_owned();
        if !(name.starts_with("done_") && name.ends_with(".json")) {
            continue;
        }
        let Ok(entries) = read_json::<Vec<TileEntry>>(&f.path()) else {
            continue;
        };
        for e in entries {
            let whole = e.file.is_empty()
                || std::fs::metadata(dir.join(&e.file)).is_ok_and(|m| m.len() == e.bytes);
            if whole {
                out.insert(e.key, e);
            }
        }
    }
    out
}

/// Writes the entries of tiles mapped together (after their files).
pub fn write_entries(dir: &Path, entries: &[TileEntry]) -> Result<()> {
    let Some(first) = entries.first() else {
        return Ok(());
    };
    let json = serde_json::to_vec(entries).expect("JSON encodes");
    crate::io::write_atomic(&entries_path(dir, first.key), &json)
}

/// Writes the manifest (atomically), from the tiles' entries.
pub fn write_manifest(
    dir: &Path,
    config: &MapConfig,
    grid: &TileGrid,
    mut tiles: Vec<TileEntry>,
) -> Result<Manifest> {
    tiles.sort_by_key(|e| (e.key[2], e.key[1], e.key[0]));
    let shape = config.brick_shape();
    let m = Manifest {
        format: STORE_FORMAT.into(),
        format_version: STORE_VERSION,
        config: config_json(config),
        tile_bricks: grid.bricks,
        tile_size: tile_size(config, grid),
        brick_cells: [0, 1, 2].map(|a| shape.edge(a)),
        memory_bytes: tiles.iter().map(|e| e.bricks).sum::<u64>() * super::brick_bytes(config),
        known_cells: tiles.iter().map(|e| e.known_cells).sum(),
        tiles,
    };
    let bytes = serde_json::to_vec_pretty(&m).expect("JSON encodes");
    crate::io::write_atomic(&dir.join(MANIFEST), &bytes)?;
    Ok(m)
}

/// The tile grid of a store's manifest.
pub fn grid_of(m: &Manifest, config: &MapConfig) -> TileGrid {
    TileGrid::new(config, m.tile_bricks)
}

/// The whole map a store holds, or (`region`, min and max corner in metres,
/// z ignored in 2D) the tiles that overlap that box, read and joined.
pub fn load_store(dir: &Path, region: Option<([f64; 3], [f64; 3])>) -> Result<Map> {
    let dims = |config: &MapConfig| match config.dims {
        crate::Dims::Two => 2,
        crate::Dims::Three => 3,
    };
    load_tiles(dir, |e, config, _| match region {
        Some((lo, hi)) => {
            !(0..dims(config)).any(|a| e.bounds_max[a] <= lo[a] || e.bounds_min[a] > hi[a])
        }
        None => true,
    })
}

/// The tiles of a store that hold the points `points` (metres), read and
/// joined: a point query reads one tile, not the store. A point no map
/// can hold (not finite, too far out) loads nothing; the query on the
/// map says why.
pub fn load_store_at(dir: &Path, points: &[[f64; 3]]) -> Result<Map> {
    load_tiles(dir, |e, config, grid| {
        let probe = Map::new(config.clone());
        points.iter().any(|&p| {
            probe
                .cell_at_point(p)
                .is_ok_and(|c| grid.tile_of_brick(probe.shape.brick_of(c)) == e.key)
        })
    })
}

/// The tiles of a store that `wanted` picks, read and joined.
fn load_tiles(
    dir: &Path,
    wanted: impl Fn(&TileEntry, &MapConfig, &TileGrid) -> bool,
) -> Result<Map> {
    let (m, config) = read_manifest(dir)?;
    let grid = grid_of(&m, &config);
    let mut out = Map::new(config.clone());
    let cpb = out.shape.cells_per_brick();
    let mut tiles = Vec::new();
    for e in &m.tiles {
        if e.file.is_empty() || !wanted(e, &config, &grid) {
            continue;
        }
        tiles.push(read_tile(dir, e, &config, &grid)?);
    }
    // Bricks in the order a `.occ` holds them (z, y, x), as a map read from
    // the merged file has them: what walks bricks in slot order (exports)
    // writes the same bytes.
    let mut order: Vec<(BrickKeyZyx, usize, usize)> = Vec::new();
    for (i, t) in tiles.iter().enumerate() {
        for (slot, (k, _)) in t.bricks().enumerate() {
            order.push(([k[2], k[1], k[0]], i, slot));
        }
    }
    order.sort_unstable();
    for (k, i, slot) in order {
        super::copy_brick(&mut out, &tiles[i], [k[2], k[1], k[0]], slot, cpb);
    }
    Ok(out)
}

/// A store's facts from its manifest alone (no tile read): the summary a
/// map loaded whole would have.
pub fn store_summary(dir: &Path) -> Result<(crate::map::MapSummary, Manifest)> {
    let (m, config) = read_manifest(dir)?;
    let bricks: u64 = m.tiles.iter().map(|e| e.bricks).sum();
    let occ: u64 = m.tiles.iter().map(|e| e.occupied_cells).sum();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for e in &m.tiles {
        if let (Some(a), Some(b)) = (e.known_min, e.known_max) {
            for i in 0..3 {
                lo[i] = lo[i].min(a[i]);
                hi[i] = hi[i].max(b[i]);
            }
        }
    }
    let known = m.known_cells;
    let s = crate::map::MapSummary {
        resolution: config.resolution,
        dims: config.dims,
        bricks: bricks as usize,
        cells_per_brick: config.brick_shape().cells_per_brick(),
        known_cells: known,
        occupied_cells: occ,
        free_cells: known - occ.min(known),
        memory_bytes: m.memory_bytes,
        bytes_per_known_cell: if known == 0 {
            0.0
        } else {
            m.memory_bytes as f64 / known as f64
        },
        bounds_min: (known > 0).then_some(lo),
        bounds_max: (known > 0).then_some(hi),
    };
    Ok((s, m))
}

/// The whole map of a store (every tile read and checked).
pub fn merge_store(dir: &Path) -> Result<Map> {
    load_store(dir, None)
}

/// The files of a store a merge must not write over: the manifest, the
/// plan and every tile (and its entry), as canonical paths.
pub fn store_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for name in [MANIFEST, PLAN, LOCK] {
        out.push(dir.join(name));
    }
    if let Ok(rd) = std::fs::read_dir(dir.join(TILES)) {
        out.extend(rd.filter_map(|e| e.ok()).map(|e| e.path()));
    }
    out.into_iter()
        .filter_map(|p| std::fs::canonicalize(&p).ok())
        .collect()
}

/// The store's lock, held while a run writes it; removed when dropped.
pub struct StoreLock {
    path: PathBuf,
}

impl StoreLock {
    /// Takes the lock of `dir`. A lock left by a process that is gone (a
    /// killed run) is taken over; one held by a live process is refused.
    pub fn take(dir: &Path) -> Result<StoreLock> {
        use std::io::Write;
        let path = dir.join(LOCK);
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id()).map_err(|e| Error::io(&path, e))?;
                    return Ok(StoreLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    let pid: Option<i32> = text.trim().parse().ok();
                    if pid.is_some_and(alive) {
                        return Err(store_error(
                            &path,
                            "lock",
                            format!(
                                "another run (process {}) is writing this tile store; wait for it to end",
                                pid.unwrap_or(0)
                            ),
                        ));
                    }
                    // Its run is gone: the lock is stale.
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(Error::io(&path, e)),
            }
        }
        Err(store_error(
            &path,
            "lock",
            "another run took the tile store's lock at the same time",
        ))
    }
}

impl Drop for StoreLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// True when process `pid` exists (on this machine).
fn alive(pid: i32) -> bool {
    if pid <= 0 {
        return false;
    }
    // SAFETY: kill with signal 0 only checks that the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// A tile's edge in metres.
pub fn tile_size(config: &MapConfig, grid: &TileGrid) -> f64 {
    grid.bricks as f64 * config.brick_shape().edge(0) as f64 * config.resolution
}
