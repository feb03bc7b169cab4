//! The engine's inside, for the parity, layout, fuzz and speed tests and the
//! benches: each stage's CPU twin, the stage contract the WGSL shares, the
//! executors and the batch preparation, to drive them one by one and compare
//! them. Built only with the `testing` feature (the tests and benches turn
//! it on through the crate's dev-dependency on itself); with it,
//! [`Mapper::with_engine`](crate::Mapper::with_engine) and
//! [`Mapper::from_map_with_engine`](crate::Mapper::from_map_with_engine)
//! run a mapper on an executor made here. Not part of the API: nothing
//! here is kept stable.
//!
//! The modules mirror `src/engine/`; items that are public elsewhere (the
//! mapping API at the crate root, `engine::fixed`) are not repeated here.

pub use crate::engine::pipeline::*;

/// The stage contract: the ray and parameter layouts and the constants the
/// WGSL shares (`engine/contract.rs`).
pub mod contract {
    pub use crate::engine::contract::*;
}

/// The direct CPU backend (`engine/direct/`).
pub mod direct {
    pub use crate::engine::direct::*;
}

/// The GPU executor (`engine/gpu/`); the device handles are in
/// [`crate::engine`].
pub mod gpu {
    pub use crate::engine::gpu::GpuEngine;
}

/// Cell and brick keys (`engine/key.rs`); [`CellKey`](crate::CellKey) is at
/// the crate root.
pub mod key {
    pub use crate::engine::key::{cell_center, cell_of, BrickKey, BrickShape};
}

/// Raw readings (lidar turns, depth images) for the `rays` stage
/// (`engine/raw.rs`).
pub mod raw {
    pub use crate::engine::raw::*;
}

/// Batch preparation: rays to the stages' fixed-point rays
/// (`engine/ray.rs`); [`Ray`](crate::Ray) and [`Scan`](crate::Scan) are at
/// the crate root.
pub mod ray {
    pub use crate::engine::ray::{prepare, prepare_run, round, Prepared, PREPARE_RUN};
}

/// Each stage's CPU twin, named as its WGSL file (`engine/stages/`).
pub mod stages {
    pub use crate::engine::stages::*;
}

/// The twin executor: the stage list on the CPU twins (`engine/twin.rs`).
pub mod twin {
    pub use crate::engine::twin::*;
}

/// The estimates' formulas, cell by cell (`map/estimate.rs`);
/// [`Estimate`](crate::Estimate) and [`BetaPrior`](crate::BetaPrior) are at
/// the crate root.
pub mod estimate {
    pub use crate::map::estimate::{at, beta_mean, beta_mode, check, ml, of_cell};
}
