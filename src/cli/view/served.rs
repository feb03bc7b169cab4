//! The map being served, as one immutable snapshot, and the watch that
//! replaces it when its file changes.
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
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, SystemTime};

/// How often the file's size and modification time are looked at.
const POLL: Duration = Duration::from_millis(250);

pub struct Snapshot {
    pub map: Map,
    /// `crc32-length` of the bytes the map was decoded from.
    pub version: String,
    /// 3D maps: the occupied cells' pyramid (empty for 2D maps).
    pub pyramid: Pyramid,
    /// 2D maps: the picture `occmap render --no-annotations` draws, and where it lies.
    pub image: Option<(Vec<u8>, Placement)>,
    /// Unix seconds at which this version was loaded.
    pub loaded_at: u64,
}

/// Size and modification time: what tells that a file changed.
type Stamp = (u64, Option<SystemTime>);

fn stamp(path: &Path) -> std::io::Result<Stamp> {
    let m = std::fs::metadata(path)?;
    Ok((m.len(), m.modified().ok()))
}

impl Snapshot {
    /// Reads and decodes `path`; the stamp is the file's before the read.
    pub fn load(path: &Path) -> Result<(Snapshot, Stamp)> {
        let io = |e| occmap::Error::io(path, e);
        let before = stamp(path).map_err(io)?;
        let bytes = std::fs::read(path).map_err(io)?;
        let after = stamp(path).map_err(io)?;
        if before != after || after.0 != bytes.len() as u64 {
            return Err(occmap::Error::input(
                path,
                0,
                "file",
                "changed while it was read; will read it again once it stops changing",
            ));
        }
        let map = occmap::io::decode_map(&bytes, path)?;
        let version = format!("{:08x}-{}", crc32fast::hash(&bytes), bytes.len());
        // Before the pyramid is built, which for a large map needs as much again.
        drop(bytes);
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
            image,
            loaded_at,
        };
        Ok((snap, before))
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
