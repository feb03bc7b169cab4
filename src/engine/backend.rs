//! Which engine a [`Backend`] gets, and `--backend auto`'s way back to the
//! CPU when a GPU meets its limits before any batch reached the map.

use crate::config::Backend;
use crate::engine::contract::{BatchInput, RawScan, RayCounts};
use crate::engine::direct::CpuEngine;
use crate::engine::gpu::{say_fallback, GpuContext, GpuEngine};
use crate::engine::Engine;
use crate::error::{Error, Result};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The engine for `backend`, and whether it may still fall back to the CPU
/// (a hardware GPU chosen by `Auto`). `Gpu` fails with instructions when no
/// adapter is found; `Auto` takes the CPU when no hardware GPU is.
pub(crate) fn engine_for(backend: Backend) -> Result<(Box<dyn Engine>, bool)> {
    Ok(match backend {
        Backend::Cpu => (Box::new(CpuEngine::default()), false),
        Backend::Gpu => (
            Box::new(GpuEngine::new(Arc::new(GpuContext::new()?))?),
            false,
        ),
        Backend::Auto => match GpuContext::new_hardware().map(|c| GpuEngine::new(Arc::new(c))) {
            Some(Ok(gpu)) => (Box::new(gpu), true),
            Some(Err(e @ Error::GpuLimit(_))) => {
                say_fallback(&e);
                (Box::new(CpuEngine::default()), false)
            }
            Some(Err(e)) => return Err(e),
            None => (Box::new(CpuEngine::default()), false),
        },
    })
}

/// Runs one batch on `engine` (raw readings: the counts of their rays).
/// Under `--backend auto`, a GPU that meets its limits on the first
/// batch gives way to the CPU, which runs the batch again: the map is
/// still empty then, so the CPU's map is the one the GPU would have made.
/// Later, the GPU holds a map the CPU cannot take over exactly, so the
/// limit is an error. `cancel` is the flag the engine was given: the CPU
/// engine that takes over gets it too.
pub(crate) fn run_on_engine(
    engine: &mut Box<dyn Engine>,
    may_fall_back: &mut bool,
    first: bool,
    input: &BatchInput,
    raw: &[RawScan],
    cancel: Option<Arc<AtomicBool>>,
) -> Result<Option<RayCounts>> {
    let run = |e: &mut Box<dyn Engine>| match raw.is_empty() {
        true => e.run(input).map(|()| None),
        false => e.run_raw(input, raw).map(Some),
    };
    let result = run(engine);
    if result.is_ok() {
        *may_fall_back = false;
    }
    match result {
        Err(e @ Error::GpuLimit(_)) if first && *may_fall_back => {
            *may_fall_back = false;
            say_fallback(&e);
            *engine = Box::new(CpuEngine::default());
            engine.set_cancel(cancel);
            run(engine)
        }
        other => other,
    }
}
