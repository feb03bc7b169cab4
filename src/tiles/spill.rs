//! The inputs bucketed in the first pass: every lidar turn written once to a
//! spill file in the store, with its offset, so that each group of tiles
//! reads back only the turns that reach it instead of reading (for a scene,
//! simulating) the inputs again. Ranges are kept as their f64 bits, so a
//! turn read back is the turn that was read.
//!
//! Only lidar turns are spilled (the scenes and large scan sets); inputs
//! with any other kind of measurement are read again for each group.

use crate::error::{Error, Result};
use crate::measurement::Measurement;
use crate::sensor::{LidarScan, Pose3, SpinningLidar};
use glam::{DQuat, DVec3};
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The spill file's name in the store (removed when the run ends).
pub const SPILL: &str = "spill.tmp";

/// Writes the first pass's turns.
pub struct SpillWriter {
    file: Option<BufWriter<File>>,
    spill: Spill,
    pos: u64,
}

impl SpillWriter {
    /// A new spill file in `dir` (one a stopped run left there is replaced).
    pub fn create(dir: &Path) -> Result<Self> {
        let path = dir.join(SPILL);
        let file = File::create(&path).map_err(|e| Error::write(&path, e))?;
        Ok(SpillWriter {
            file: Some(BufWriter::with_capacity(1 << 20, file)),
            spill: Spill {
                path,
                offsets: Vec::new(),
                lidars: Vec::new(),
            },
            pos: 0,
        })
    }

    /// Adds the next measurement; one that is not a lidar turn ends the
    /// spill (the groups read the inputs again).
    /// `input`: the index of the input it was read from.
    pub fn push(&mut self, m: &Measurement, input: usize) -> Result<()> {
        let Some(w) = self.file.as_mut() else {
            return Ok(());
        };
        let Measurement::Lidar(l) = m else {
            self.file = None;
            return Ok(());
        };
        let lidars = &mut self.spill.lidars;
        let idx = match lidars.iter().rposition(|x| *x == l.lidar) {
            Some(i) => i,
            None => {
                lidars.push(l.lidar.clone());
                lidars.len() - 1
            }
        };
        let t = l.pose.translation;
        let q = l.pose.rotation;
        let mut head = Vec::with_capacity(72);
        head.extend((idx as u64 | (input as u64) << 32).to_le_bytes());
        for v in [t.x, t.y, t.z, q.x, q.y, q.z, q.w] {
            head.extend(v.to_le_bytes());
        }
        head.extend((l.ranges.len() as u64).to_le_bytes());
        let path = &self.spill.path;
        w.write_all(&head).map_err(|e| Error::write(path, e))?;
        w.write_all(bytemuck::cast_slice(&l.ranges))
            .map_err(|e| Error::write(path, e))?;
        self.spill.offsets.push(self.pos);
        self.pos += head.len() as u64 + 8 * l.ranges.len() as u64;
        Ok(())
    }

    /// The spill, or None when the inputs held more than lidar turns (the
    /// file is removed).
    pub fn finish(mut self) -> Result<Option<Spill>> {
        let Some(w) = self.file.take() else {
            return Ok(None);
        };
        let path = self.spill.path.clone();
        w.into_inner()
            .map_err(|e| Error::write(&path, e.into_error()))?
            .sync_data()
            .map_err(|e| Error::write(&path, e))?;
        Ok(Some(std::mem::replace(
            &mut self.spill,
            Spill {
                path: PathBuf::new(),
                offsets: Vec::new(),
                lidars: Vec::new(),
            },
        )))
    }
}

impl Drop for SpillWriter {
    fn drop(&mut self) {
        if !self.spill.path.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.spill.path);
        }
    }
}

/// The spilled turns: where each starts in the file, and the lidars.
pub struct Spill {
    path: PathBuf,
    offsets: Vec<u64>,
    lidars: Vec<SpinningLidar>,
}

impl Spill {
    /// Opens the file for reading turns back.
    pub fn open(&self) -> Result<File> {
        File::open(&self.path).map_err(|e| Error::io(&self.path, e))
    }

    /// Turn `i`, read from `file` (from [`Spill::open`]), and the index of
    /// the input it came from.
    pub fn read(&self, file: &mut File, i: usize) -> Result<(LidarScan, usize)> {
        let bad = |e: std::io::Error| Error::io(&self.path, e);
        file.seek(SeekFrom::Start(self.offsets[i])).map_err(bad)?;
        let mut head = [0u8; 72];
        file.read_exact(&mut head).map_err(bad)?;
        let word = |k: usize| u64::from_le_bytes(head[8 * k..8 * k + 8].try_into().unwrap());
        let f = |k: usize| f64::from_bits(word(k));
        let lidar = self.lidars[(word(0) & 0xffff_ffff) as usize].clone();
        let mut ranges = vec![0f64; word(8) as usize];
        file.read_exact(bytemuck::cast_slice_mut(&mut ranges))
            .map_err(bad)?;
        let turn = LidarScan {
            lidar,
            ranges,
            pose: Pose3 {
                translation: DVec3::new(f(1), f(2), f(3)),
                rotation: DQuat::from_xyzw(f(4), f(5), f(6), f(7)),
            },
        };
        Ok((turn, (word(0) >> 32) as usize))
    }
}

impl Drop for Spill {
    fn drop(&mut self) {
        if !self.path.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}
