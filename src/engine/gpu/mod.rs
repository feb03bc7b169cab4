//! The wgpu side: a headless device ([`GpuContext`]) and the engine that runs
//! the stages on it ([`GpuEngine`]). Device creation is separate from the work
//! so tests and tools can share one device.

mod batch;
mod buffers;
mod context;
mod device_map;
mod engine;
mod raygen;
mod timer;

pub(crate) use context::say_fallback;
pub use context::{adapters, check_fault_var, AdapterReport, GpuContext, FAULT_VAR, LAVAPIPE_HINT};
pub use engine::GpuEngine;
