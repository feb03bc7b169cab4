//! Where an insert's rays come from, and one chunk of them prepared
//! straight into the batch (`Mapper::insert_each` runs the chunks in
//! parallel).

use super::{prepare_run, Ray, PREPARE_RUN};
use crate::config::MapConfig;
use crate::engine::contract::FixedRay;
use crate::error::Result;
use glam::DVec3;

/// The scan number a prepared ray shorter than min_range (or a dropped
/// reading) is left with, to be dropped.
pub const TOO_SHORT: u32 = u32::MAX;

/// An insert's rays, by index.
pub trait RaySource: Sync {
    /// Ray `i`, None for a reading that is dropped.
    fn ray(&self, i: usize) -> Option<Ray>;

    /// Rays `first..first + out.len()` (at most [`PREPARE_RUN`]) prepared
    /// into `out` as [`prepare_run`] prepares [`RaySource::ray`]'s, in a
    /// faster way of the source's own; false (`out` to be overwritten) where
    /// it has none for these rays.
    fn prepare_fast(
        &self,
        _first: usize,
        _config: &MapConfig,
        _scan: u32,
        _out: &mut [Option<FixedRay>],
    ) -> bool {
        false
    }
}

impl RaySource for [Ray] {
    fn ray(&self, i: usize) -> Option<Ray> {
        Some(self[i])
    }
}

/// Rays `first..first + out.len()` of `source` prepared into `out` (a
/// dropped or too short one gets scan [`TOO_SHORT`]), a run at a time;
/// the rays kept and their cell updates.
pub fn prepare_chunk(
    source: &(impl RaySource + ?Sized),
    first: usize,
    config: &MapConfig,
    scan: u32,
    out: &mut [FixedRay],
) -> Result<(u64, u64)> {
    let (mut kept, mut cells) = (0u64, 0u64);
    let mut rays = [Ray::hit(DVec3::ZERO, DVec3::ZERO); PREPARE_RUN];
    let mut at = [0usize; PREPARE_RUN];
    let mut prepared = [None; PREPARE_RUN];
    let identity: [usize; PREPARE_RUN] = std::array::from_fn(|j| j);
    for (r, out) in out.chunks_mut(PREPARE_RUN).enumerate() {
        let first = first + r * PREPARE_RUN;
        for slot in out.iter_mut() {
            slot.scan = TOO_SHORT;
        }
        let mut m = out.len();
        if source.prepare_fast(first, config, scan, &mut prepared[..m]) {
            at[..m].copy_from_slice(&identity[..m]);
        } else {
            // The run's rays that were not dropped, and where they go.
            m = 0;
            for j in 0..out.len() {
                if let Some(ray) = source.ray(first + j) {
                    (rays[m], at[m]) = (ray, j);
                    m += 1;
                }
            }
            prepare_run(&rays[..m], config, scan, &mut prepared[..m])?;
        }
        for (&j, p) in at[..m].iter().zip(&prepared[..m]) {
            if let Some(ray) = p {
                out[j] = *ray;
                kept += 1;
                cells += ray.cell_count() - (!ray.is_hit()) as u64;
            }
        }
    }
    Ok((kept, cells))
}
