//! One tile's file: the `.occ` of its bricks, compressed as one zstd frame
//! (`t_X_Y_Z.occ.zst`; `zstd -d` gives the plain `.occ`).
//!
//! Tiles are mostly free cells held as `i32` log-odds, a few distinct
//! values repeated, so they shrink many times over; this is what lets a
//! city at 0.1 m fit on one disk. The manifest's `bytes` and `crc32` are
//! those of the file as stored, checked before anything is decompressed;
//! `occ_bytes` is the size of the `.occ` inside, which bounds the
//! decompression (a damaged frame cannot claim more memory than that) and
//! must match. The `.occ` inside carries its own CRC32 too. Tiles of a
//! version-1 store (plain `.occ`, no `occ_bytes`) are read as they are.

use super::store_error;
use super::{TileGrid, TileKey};
use crate::config::MapConfig;
use crate::error::Result;
use crate::io::occ;
use crate::map::Map;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The folder of the tiles.
pub const TILES: &str = "tiles";

/// zstd's level for tiles: on the warehouse and city tiles, level 3 is
/// 6-8 % smaller and about 1.3x slower to write, lz4 half as small, gzip
/// slower at the same size (README, "Compressed tiles").
const LEVEL: i32 = 1;

/// One tile as the manifest lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TileEntry {
    /// The tile's key (its bricks' keys divided by the tile edge in bricks).
    pub key: TileKey,
    /// Its file, relative to the store.
    pub file: String,
    /// Min corner of the tile (metres).
    pub bounds_min: [f64; 3],
    /// Max corner of the tile (metres).
    pub bounds_max: [f64; 3],
    /// Bricks with a known cell.
    pub bricks: u64,
    /// Cells a measurement reached.
    pub known_cells: u64,
    /// Known cells above the occupancy threshold.
    pub occupied_cells: u64,
    /// Known cells at or below it.
    pub free_cells: u64,
    /// The file's size in bytes.
    pub bytes: u64,
    /// CRC32 (crc32fast) of the whole file as stored, 8 hex digits.
    pub crc32: String,
    /// Size of the `.occ` inside the compressed file (absent in a
    /// version-1 store, whose tiles are plain `.occ`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub occ_bytes: Option<u64>,
    /// Min corner of its known cells (metres).
    pub known_min: Option<[f64; 3]>,
    /// Max corner of its known cells (metres).
    pub known_max: Option<[f64; 3]>,
}

/// The file of tile `t`, relative to the store.
pub fn tile_file(t: TileKey) -> String {
    format!("{}/t_{}_{}_{}.occ.zst", TILES, t[0], t[1], t[2])
}

/// Writes tile `t` (the bricks of `map` in it; no file when it has none)
/// and returns its entry.
pub fn write_tile(dir: &Path, grid: &TileGrid, t: TileKey, map: &Map) -> Result<TileEntry> {
    let (lo, hi) = grid.bounds(t, map.config.resolution);
    let s = map.summary();
    let mut entry = TileEntry {
        key: t,
        file: String::new(),
        bounds_min: lo,
        bounds_max: hi,
        bricks: 0,
        known_cells: 0,
        occupied_cells: 0,
        free_cells: 0,
        bytes: 0,
        crc32: String::new(),
        occ_bytes: None,
        known_min: None,
        known_max: None,
    };
    if s.known_cells == 0 {
        return Ok(entry);
    }
    let file = tile_file(t);
    let path = dir.join(&file);
    let (bytes, occ_bytes) =
        pack(map).map_err(|e| crate::error::Error::write(&path, format!("zstd: {e}")))?;
    entry.file = file;
    entry.known_min = s.bounds_min;
    entry.known_max = s.bounds_max;
    entry.bricks = map.bricks().count() as u64;
    entry.known_cells = s.known_cells;
    entry.occupied_cells = s.occupied_cells;
    entry.free_cells = s.free_cells;
    entry.bytes = bytes.len() as u64;
    entry.crc32 = format!("{:08x}", crc32fast::hash(&bytes));
    entry.occ_bytes = Some(occ_bytes);
    crate::io::write_atomic(&path, &bytes)?;
    Ok(entry)
}

/// Reads one tile of a store and checks it against its entry: size,
/// checksum, the `.occ` inside, config, and that its bricks lie in the tile.
pub fn read_tile(dir: &Path, e: &TileEntry, config: &MapConfig, grid: &TileGrid) -> Result<Map> {
    if e.file.is_empty() {
        return Ok(Map::new(config.clone()));
    }
    let path = dir.join(&e.file);
    let name = format!("tile ({}, {}, {})", e.key[0], e.key[1], e.key[2]);
    let bytes = std::fs::read(&path).map_err(|err| {
        let what = if err.kind() == std::io::ErrorKind::NotFound {
            "is missing".to_string()
        } else {
            format!("cannot be read ({err})")
        };
        store_error(
            &path,
            "tile",
            format!("{name} {what}: the store is incomplete or damaged"),
        )
    })?;
    let crc = format!("{:08x}", crc32fast::hash(&bytes));
    if bytes.len() as u64 != e.bytes || crc != e.crc32 {
        return Err(store_error(
            &path,
            "tile",
            format!(
                "{name} is damaged: {} bytes with CRC32 {crc}, the manifest says {} bytes with CRC32 {}",
                bytes.len(),
                e.bytes,
                e.crc32
            ),
        ));
    }
    let plain = match e.occ_bytes {
        Some(n) => unpack(&bytes, n, &path, &name)?,
        None => bytes,
    };
    let map = occ::decode_occ(&plain, &path)?;
    if occ::encode_header(&map.config) != occ::encode_header(config) {
        return Err(store_error(
            &path,
            "header",
            format!("{name} was made with another map config than the store's manifest"),
        ));
    }
    if let Some((k, _)) = map.bricks().find(|(k, _)| grid.tile_of_brick(*k) != e.key) {
        return Err(store_error(
            &path,
            "tile",
            format!("{name} holds brick {k:?}, which is not in the tile"),
        ));
    }
    Ok(map)
}

/// The `.occ` of `map` as one zstd frame, and the `.occ`'s size: the
/// `.occ` is streamed into the encoder, never held whole.
fn pack(map: &Map) -> std::io::Result<(Vec<u8>, u64)> {
    let mut z = Counted(zstd::stream::Encoder::new(Vec::new(), LEVEL)?, 0);
    occ::write_occ_to(map, &mut z)?;
    Ok((z.0.finish()?, z.1))
}

/// A writer that counts the bytes written through it.
struct Counted<W>(W, u64);

impl<W: std::io::Write> std::io::Write for Counted<W> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        let n = self.0.write(b)?;
        self.1 += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// The `.occ` inside a tile's zstd frame, which must be exactly `n` bytes:
/// decoding stops past `n`, so memory follows what the frame really holds,
/// not what the manifest claims.
fn unpack(bytes: &[u8], n: u64, path: &Path, name: &str) -> Result<Vec<u8>> {
    use std::io::Read;
    let damaged = |why: String| store_error(path, "tile", format!("{name} is damaged: {why}"));
    let mut plain = Vec::new();
    zstd::stream::read::Decoder::with_buffer(bytes)
        .and_then(|z| z.take(n.saturating_add(1)).read_to_end(&mut plain))
        .map_err(|e| damaged(format!("its zstd frame does not decompress ({e})")))?;
    if plain.len() as u64 != n {
        return Err(damaged(format!(
            "it holds {}{} bytes, the manifest says {n}",
            plain.len(),
            if plain.len() as u64 > n {
                " or more"
            } else {
                ""
            }
        )));
    }
    Ok(plain)
}
