//! The map being served (a map file, or a tile store), as one immutable
//! snapshot, and the watch that replaces it when it changes.
//!
//! A snapshot is decoded from one read of the file's bytes, taken only when
//! the file's size and modification time are the same before and after the
//! read, and named by the CRC32 and length of those bytes (its version).
//! Every request clones the current snapshot once and answers from it alone;
//! a new file is swapped in whole. The page sends the version it holds with
//! every data request, and a request for another version is refused (409),
//! so the page never mixes cells of two versions. A file that changed but
//! does not read (half written, not a map) is reported in `/api/info` while
//! the last good version stays served.
//!
//! A 3D tile store is not loaded whole: its pyramids are built a tile at a
//! time and a query reads the tiles it needs (store.rs). Its version is
//! its manifest's, written last by every run and naming each tile's CRC32.

use super::lod::Pyramid;
use super::store::TiledStore;
use occmap::render::{self, world_file::Placement, RenderOptions};
use occmap::MapSummary;
use occmap::{CellState, Dims, Map, MapConfig, Result};
use serde_json::json;
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, RwLock};
use std::time::{Duration, SystemTime};

/// How often the file's size and modification time are looked at.
const POLL: Duration = Duration::from_millis(250);

/// Where a snapshot's cells are.
pub enum Source {
    /// In memory: a map file, a 2D store, or (for `export`) any store.
    Whole(Map),
    /// A 3D tile store, read a tile at a time.
    Tiles(TiledStore),
}

pub struct Snapshot {
    pub source: Source,
    /// `crc32-length` of the bytes the map was decoded from (a store's
    /// manifest's).
    pub version: String,
    /// 3D maps: the occupied cells' pyramid (empty for 2D maps).
    pub pyramid: Pyramid,
    /// 3D maps: the free cells' pyramid, built when first asked for (most
    /// views never show free space, and it often has many more cells).
    free: OnceLock<std::result::Result<Pyramid, String>>,
    /// 2D maps: the picture `occmap render --no-annotations` draws, and where it lies.
    pub image: Option<(Vec<u8>, Placement)>,
    /// Unix seconds at which this version was loaded.
    pub loaded_at: u64,
}

/// Size and modification time: what tells that a file changed.
type Stamp = (u64, Option<SystemTime>);

/// A tile store is read through its manifest, written last by every run
/// (each tile is checked against the size and CRC32 the manifest gives),
/// so the manifest's stamp and bytes stand for the whole store.
fn stamped_file(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join(occmap::tiles::MANIFEST)
    } else {
        path.to_path_buf()
    }
}

fn stamp(path: &Path) -> std::io::Result<Stamp> {
    let m = std::fs::metadata(stamped_file(path))?;
    Ok((m.len(), m.modified().ok()))
}

/// The version that names these bytes: `crc32-length`.
fn version_of(bytes: &[u8]) -> String {
    format!("{:08x}-{}", crc32fast::hash(bytes), bytes.len())
}

/// The map at `path` (a map file, or a tile store: a 3D one as tiles
/// unless `whole`), the CRC32 and length of the bytes that name its version
/// (the file's, or the manifest's), and the stamp before the read; an error
/// when it changed during the read.
fn read(path: &Path, whole: bool) -> Result<(Source, String, Stamp)> {
    if path.is_dir() {
        // A folder that is no finished store says so, not "no manifest.json".
        occmap::tiles::read_manifest(path)?;
    }
    let file = stamped_file(path);
    let io = |e| occmap::Error::io(&file, e);
    let before = stamp(path).map_err(io)?;
    let bytes = std::fs::read(&file).map_err(io)?;
    let source = if !path.is_dir() {
        Source::Whole(occmap::io::decode_map(&bytes, path)?)
    } else {
        let tiles = TiledStore::open(path)?;
        if whole || tiles.config.dims == Dims::Two {
            Source::Whole(occmap::tiles::load_store(path, None)?)
        } else {
            Source::Tiles(tiles)
        }
    };
    let after = stamp(path).map_err(io)?;
    if before != after || after.0 != bytes.len() as u64 {
        return Err(occmap::Error::input(
            &file,
            0,
            "file",
            "changed while it was read; will read it again once it stops changing",
        ));
    }
    Ok((source, version_of(&bytes), before))
}

impl Snapshot {
    /// Reads `path` (a map file or a tile store, a 3D one as tiles); the
    /// stamp is the file's before the read.
    pub fn load(path: &Path) -> Result<(Snapshot, Stamp)> {
        Snapshot::load_as(path, false)
    }

    /// [`Snapshot::load`] with every cell in memory (`export` writes them all).
    pub fn load_whole(path: &Path) -> Result<Snapshot> {
        Snapshot::load_as(path, true).map(|(s, _)| s)
    }

    fn load_as(path: &Path, whole: bool) -> Result<(Snapshot, Stamp)> {
        let (source, version, before) = read(path, whole)?;
        let (pyramid, image) = match (&source, source_dims(&source)) {
            (Source::Whole(map), Dims::Three) => (Pyramid::build(map), None),
            (Source::Whole(map), Dims::Two) => (Pyramid::default(), Some(picture(map)?)),
            (Source::Tiles(t), _) => (
                Pyramid::from_cells(t.cells(|m, v| m.state_of_value(v) == CellState::Occupied)?),
                None,
            ),
        };
        let loaded_at = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let snap = Snapshot {
            source,
            version,
            pyramid,
            free: OnceLock::new(),
            image,
            loaded_at,
        };
        Ok((snap, before))
    }

    pub fn config(&self) -> &MapConfig {
        match &self.source {
            Source::Whole(m) => &m.config,
            Source::Tiles(t) => &t.config,
        }
    }

    pub fn summary(&self) -> MapSummary {
        match &self.source {
            Source::Whole(m) => m.summary(),
            Source::Tiles(t) => t.summary.clone(),
        }
    }

    /// The whole map, when it is in memory.
    pub fn whole(&self) -> Option<&Map> {
        match &self.source {
            Source::Whole(m) => Some(m),
            Source::Tiles(_) => None,
        }
    }

    /// What a query inside the box `lo..=hi` (metres) needs: the map, or
    /// the tiles that meet the box.
    pub fn around(&self, lo: [f64; 3], hi: [f64; 3]) -> Result<Cow<'_, Map>> {
        match &self.source {
            Source::Whole(m) => Ok(Cow::Borrowed(m)),
            Source::Tiles(t) => t.around(lo, hi).map(Cow::Owned),
        }
    }

    /// The free cells' pyramid (3D maps), built on the first call.
    pub fn free(&self) -> std::result::Result<&Pyramid, String> {
        let built = self.free.get_or_init(|| match &self.source {
            Source::Whole(m) => Ok(Pyramid::build_free(m)),
            Source::Tiles(t) => t
                .cells(|m, v| m.state_of_value(v) == CellState::Free)
                .map(Pyramid::from_cells)
                .map_err(|e| e.to_string()),
        });
        built.as_ref().map_err(Clone::clone)
    }
}

fn source_dims(s: &Source) -> Dims {
    match s {
        Source::Whole(m) => m.config.dims,
        Source::Tiles(t) => t.config.dims,
    }
}

/// The PNG of a 2D map exactly as `occmap render MAP --no-annotations` draws it.
fn picture(map: &Map) -> Result<(Vec<u8>, Placement)> {
    let opts = RenderOptions {
        annotations: false,
        ..RenderOptions::default()
    };
    let pic = render::picture(map, &opts)?;
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(pic.image)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| occmap::Error::Invalid {
            what: "picture",
            reason: format!("PNG encoding failed: {e}"),
        })?;
    Ok((png, pic.placement))
}

/// The served file: its current snapshot and what the last reload found.
pub struct Served {
    pub path: PathBuf,
    current: RwLock<Arc<Snapshot>>,
    /// Why the file's newest contents are not served, when they are not.
    problem: Mutex<Option<String>>,
}

impl Served {
    pub fn open(path: &Path) -> Result<(Arc<Served>, Stamp)> {
        let (snap, st) = Snapshot::load(path)?;
        let served = Served {
            path: path.to_path_buf(),
            current: RwLock::new(Arc::new(snap)),
            problem: Mutex::new(None),
        };
        Ok((Arc::new(served), st))
    }

    pub fn current(&self) -> Arc<Snapshot> {
        self.current
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    pub fn problem(&self) -> Option<String> {
        self.problem
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Looks at the file every `POLL`; reloads it when its stamp changed.
    /// A failed read is retried at the next change of the stamp.
    pub fn watch(self: Arc<Served>, mut seen: Stamp) {
        std::thread::spawn(move || loop {
            std::thread::sleep(POLL);
            let now = match stamp(&self.path) {
                Ok(s) => s,
                Err(e) => {
                    self.report(format!(
                        "{} cannot be read now ({e}); showing the version loaded before",
                        self.path.display()
                    ));
                    continue;
                }
            };
            if now == seen {
                continue;
            }
            match Snapshot::load(&self.path) {
                Ok((snap, st)) => {
                    seen = st;
                    eprintln!(
                        "occmap view: {} changed; serving version {}",
                        self.path.display(),
                        snap.version
                    );
                    *self.current.write().unwrap_or_else(|e| e.into_inner()) = Arc::new(snap);
                    *self.problem.lock().unwrap_or_else(|e| e.into_inner()) = None;
                }
                Err(e) => {
                    seen = now;
                    self.report(format!(
                        "the file changed but does not read: {e}; showing the version loaded before"
                    ));
                }
            }
        });
    }

    /// True when the file (a store's manifest) no longer holds `snap`'s
    /// version, or cannot be read.
    pub fn changed_since(&self, snap: &Snapshot) -> bool {
        std::fs::read(stamped_file(&self.path)).map_or(true, |b| version_of(&b) != snap.version)
    }

    fn report(&self, msg: String) {
        let mut p = self.problem.lock().unwrap_or_else(|e| e.into_inner());
        if p.as_deref() != Some(msg.as_str()) {
            eprintln!("occmap view: {msg}");
            *p = Some(msg);
        }
    }
}

/// The map's facts the page needs, and the served version.
pub fn info_of(snap: &Snapshot, name: &str, budget: usize) -> serde_json::Value {
    let s = snap.summary();
    let config = snap.config();
    let l0 = snap.pyramid.levels.first();
    let (zlo, zhi) = l0.map_or((0, 0), |l| {
        l.keys
            .iter()
            .fold((i32::MAX, i32::MIN), |(a, b), k| (a.min(k[2]), b.max(k[2])))
    });
    let r = config.resolution;
    json!({
        "name": name,
        "version": snap.version,
        "loaded_at": snap.loaded_at,
        "dims": if config.dims == occmap::Dims::Three { 3 } else { 2 },
        "resolution": r,
        "occupied_threshold": config.occupied_threshold,
        "bounds_min": s.bounds_min,
        "bounds_max": s.bounds_max,
        "known_cells": s.known_cells,
        "occupied_cells": s.occupied_cells,
        "free_cells": s.free_cells,
        "occupied_z": (zlo <= zhi).then(|| [zlo as f64 * r, (zhi + 1) as f64 * r]),
        "levels": snap.pyramid.levels.iter().map(|l| l.keys.len()).collect::<Vec<_>>(),
        "budget": budget,
        "image": snap.image.as_ref().map(|(_, pl)| json!({
            "width": pl.width,
            "height": pl.height,
            "left": pl.left,
            "top": pl.top,
            "resolution": pl.resolution,
        })),
    })
}
