//! The CPU mapper: the same map as the stages (`engine::twin` runs their
//! CPU twins, `gpu` their WGSL), by the shortest route a CPU has.
//!
//! The stages mark a whole batch of rays, then update every marked cell,
//! because a GPU has no cheaper way to give each cell one update per scan.
//! A CPU works scan by scan, and each policy has its own engine:
//!
//! - [`per_scan`]: a scan's evidence is two sets of cells (those it hit,
//!   those it passed). Tasks walk rays into bitsets of their own, with no
//!   locks and without reading the map; then each touched cell gets one
//!   update.
//! - [`per_ray`]: every ray adds its increments into per-cell sums, applied
//!   with one clamp at the end of the batch.
//!
//! Both split a one-sensor scan into quadrant tasks and build the stages'
//! map bit for bit on any thread count (tests/cpu_engine.rs).

mod bits;
mod lanes;
pub mod per_ray;
pub mod per_scan;
mod pool;
mod starts;
mod walkers;
mod window;

use super::Engine;
use crate::engine::contract::FixedRay;
use crate::engine::contract::{BatchInput, Params, POLICY_PER_SCAN};
use crate::engine::key::BrickKey;
use crate::engine::timing::StageTime;
use crate::error::{Error, Result};
use crate::map::MapLayers;
use per_ray::RayEngine;
use per_scan::ScanEngine;
use std::borrow::Cow;
use std::sync::atomic::{AtomicI32, AtomicU32};

/// Rays a scan needs for its tasks to run on several threads: a planar
/// laser's few hundred rays are done before another thread could start.
const PARALLEL_RAYS: usize = 4096;

/// Whether this CPU has what code compiled with
/// `#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,bmi2")]`
/// needs (the lanes' walk and the update's select at their widest).
#[cfg(target_arch = "x86_64")]
pub(crate) fn has_avx512() -> bool {
    std::is_x86_feature_detected!("avx512f")
        && std::is_x86_feature_detected!("avx512bw")
        && std::is_x86_feature_detected!("avx512vl")
        && std::is_x86_feature_detected!("avx512dq")
        && std::is_x86_feature_detected!("bmi2")
}

/// The same for `#[target_feature(enable = "avx2,bmi2")]`.
#[cfg(target_arch = "x86_64")]
pub(crate) fn has_avx2() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("bmi2")
}

/// The CPU backend: the engine of the map's policy, made at its first batch.
#[derive(Default)]
pub struct CpuEngine {
    inner: Option<Inner>,
    cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

enum Inner {
    PerScan(Box<ScanEngine>),
    PerRay(Box<RayEngine>),
}

impl Engine for CpuEngine {
    fn run(&mut self, batch: &BatchInput) -> Result<()> {
        let params = &batch.params;
        let inner = self.inner.get_or_insert_with(|| {
            if params.policy == POLICY_PER_SCAN {
                Inner::PerScan(Box::new(ScanEngine::new(params)))
            } else {
                Inner::PerRay(Box::default())
            }
        });
        match inner {
            Inner::PerRay(e) => e.run(batch),
            Inner::PerScan(e) => {
                let rays = in_scan_order(&batch.rays[..params.n_rays as usize]);
                for (i, scan) in rays.chunk_by(same_scan).enumerate() {
                    // Only a batch's first scan can stop with none of the batch in the map.
                    e.run_scan(params, scan, self.cancel.as_deref().filter(|_| i == 0))?;
                }
                Ok(())
            }
        }
    }

    fn snapshot(&mut self, _counts: bool) -> Result<(Vec<BrickKey>, MapLayers)> {
        Ok(match &mut self.inner {
            None => Default::default(),
            Some(Inner::PerScan(e)) => e.snapshot()?,
            Some(Inner::PerRay(e)) => e.snapshot(),
        })
    }

    fn into_layers(self: Box<Self>, _counts: bool) -> Result<(Vec<BrickKey>, MapLayers)> {
        match self.inner {
            None => Ok(Default::default()),
            Some(Inner::PerScan(e)) => (*e).into_layers(),
            Some(Inner::PerRay(e)) => Ok((*e).into_layers()),
        }
    }

    fn load(&mut self, params: &Params, keys: &[BrickKey], layers: MapLayers) -> Result<()> {
        self.inner = Some(if params.policy == POLICY_PER_SCAN {
            Inner::PerScan(Box::new(ScanEngine::load(params, keys, layers)?))
        } else {
            let mut e = Box::<RayEngine>::default();
            e.load(params, keys, layers)?;
            Inner::PerRay(e)
        });
        Ok(())
    }

    fn describe(&self) -> String {
        let n = rayon::current_num_threads();
        format!("cpu ({n} thread{})", if n == 1 { "" } else { "s" })
    }

    fn gains_from_batches(&self) -> bool {
        false
    }

    fn set_cancel(&mut self, flag: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>) {
        self.cancel = flag;
    }

    fn stage_seconds(&mut self) -> Result<Vec<StageTime>> {
        Ok(match &mut self.inner {
            None => Vec::new(),
            Some(Inner::PerScan(e)) => e.stage_seconds()?,
            Some(Inner::PerRay(e)) => e.stage_seconds(),
        })
    }
}

/// Grows `v` to `n` elements. Capacity grows by a quarter, not by doubling:
/// the pool is most of the process's memory, and a large realloc moves pages
/// rather than copying them.
fn grow<T: Clone>(v: &mut Vec<T>, n: usize, fill: T) -> std::result::Result<(), ()> {
    if n > v.capacity() {
        let more = (n - v.len()).max(v.len() / 4);
        v.try_reserve_exact(more).map_err(|_| ())?;
    }
    if n > v.len() {
        v.resize(n, fill);
    }
    Ok(())
}

fn out_of_memory(what: &str, bytes: usize) -> Error {
    Error::OutOfMemory(format!(
        "the {what} need {bytes} bytes of host memory, which could not be allocated"
    ))
}

/// A batch's rays in scan order (the mapper adds them in order; they are
/// sorted if a caller did not), for each scan to run on its own.
fn in_scan_order(rays: &[FixedRay]) -> Cow<'_, [FixedRay]> {
    if rays.windows(2).all(|w| w[0].scan <= w[1].scan) {
        Cow::Borrowed(rays)
    } else {
        let mut v = rays.to_vec();
        v.sort_by_key(|r| r.scan);
        Cow::Owned(v)
    }
}

/// Whether two rays belong to one scan.
fn same_scan(a: &FixedRay, b: &FixedRay) -> bool {
    a.scan == b.scan
}

/// An engine's step times, named.
fn step_times(names: &[&'static str], seconds: &[f64]) -> Vec<StageTime> {
    names
        .iter()
        .zip(seconds)
        .map(|(&stage, &seconds)| StageTime { stage, seconds })
        .collect()
}

const _: () = assert!(std::mem::align_of::<AtomicI32>() == std::mem::align_of::<i32>());
const _: () = assert!(std::mem::align_of::<AtomicU32>() == std::mem::align_of::<u32>());

/// A layer as tasks share it, each writing only its own cells.
fn atomic_i32(v: &mut [i32]) -> &[AtomicI32] {
    // SAFETY: AtomicI32 has the size, alignment (checked above) and bit
    // validity of i32, and the &mut borrow makes these views the only access.
    unsafe { &*(v as *mut [i32] as *const [AtomicI32]) }
}

fn atomic_u32(v: &mut [u32]) -> &[AtomicU32] {
    // SAFETY: as in `atomic_i32`.
    unsafe { &*(v as *mut [u32] as *const [AtomicU32]) }
}
