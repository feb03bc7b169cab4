//! The map being served (a map file, or a tile store read whole), as one
//! immutable snapshot, and the watch that replaces it when it changes.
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

use super::lod::Pyramid;
use occmap::render::{self, world_file::Placement, RenderOptions};
use occmap::{Dims, Map, Result};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock, RwLock};
use std::time::{Duration, SystemTime};

/// How often the file's size and modification time are looked at.
const POLL: Duration = Duration::from_millis(250);

pub struct Snapshot {
    pub map: Map,
    /// `crc32-length` of the bytes the map was decoded from.
    pub version: String,
    /// 3D maps: the occupied cells' pyramid (empty for 2D maps).
    pub pyramid: Pyramid,
    /// 3D maps: the free cells' pyramid, built when first asked for (most
    /// views never show free space, and it often has many more cells).
    free: OnceLock<Pyramid>,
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
        path.join(occmap::tiles::store::MANIFEST)
    } else {
        path.to_path_buf()
    }
}

fn stamp(path: &Path) -> std::io::Result<Stamp> {
    let m = std::fs::metadata(stamped_file(path))?;
    Ok((m.len(), m.modified().ok()))
}

/// The map at `path` (a map file, or a tile store), the CRC32 and length
/// of the bytes that name its version (the file's, or the manifest's), and
/// the stamp before the read; an error when it changed during the read.
fn read_whole(path: &Path) -> Result<(Map, String, Stamp)> {
    if path.is_dir() {
        // A folder that is no finished store says so, not "no manifest.json".
        occmap::tiles::store::read_manifest(path)?;
    }
    let file = stamped_file(path);
    let io = |e| occmap::Error::io(&file, e);
    let before = stamp(path).map_err(io)?;
    let bytes = std::fs::read(&file).map_err(io)?;
    let map = if path.is_dir() {
        occmap::tiles::load_store(path, None)?
    } else {
        occmap::io::decode_map(&bytes, path)?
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
    let version = format!("{:08x}-{}", crc32fast::hash(&bytes), bytes.len());
    Ok((map, version, before))
}

impl Snapshot {
    /// Reads and decodes `path` (a map file or a tile store); the stamp is
    /// the file's before the read.
    pub fn load(path: &Path) -> Result<(Snapshot, Stamp)> {
        let (map, version, before) = read_whole(path)?;
        let (pyramid, image) = match map.config.dims {
            Dims::Three => (Pyramid::build(&map), None),
            Dims::Two => (Pyramid::default(), Some(picture(&map)?)),
        };
        let loaded_at = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let snap = Snapshot {
            map,
            version,
            pyramid,
            free: OnceLock::new(),
            image,
            loaded_at,
        };
        Ok((snap, before))
    }

    /// The free cells' pyramid (3D maps), built on the first call.
    pub fn free(&self) -> &Pyramid {
        self.free.get_or_init(|| Pyramid::build_free(&self.map))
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

    fn report(&self, msg: String) {
        let mut p = self.problem.lock().unwrap_or_else(|e| e.into_inner());
        if p.as_deref() != Some(msg.as_str()) {
            eprintln!("occmap view: {msg}");
            *p = Some(msg);
        }
    }
}
