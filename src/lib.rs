#![warn(missing_docs)]
// No function over 100 lines (clippy.toml), but the hot walk, which says why.
#![warn(clippy::too_many_lines)]
//! occmap: occupancy grid mapping with known poses, on the GPU (WGSL through
//! wgpu) and on the CPU, with bit-exact parity between the two.
//!
//! Data flow: sensor -> rays (lidar turns and depth images: the `rays`
//! stage, from raw readings) -> `bricks` (per ray, insert bricks in the
//! map's table) -> `traverse` (per ray, marks per cell) -> `update` (per cell,
//! inverse sensor model, clamp) -> map. Each stage has one WGSL file in
//! `shaders/` and a CPU twin of the same name in `engine/stages/`; `engine`
//! holds the whole pipeline: the mapper, the stage contract, the twins, the
//! twin and GPU executors, and the direct CPU backend.

// The public modules: what the command line, the Python bindings and other
// programs use besides the mapping API re-exported below. Each item has one
// public path (tests/architecture.rs checks it).
pub mod engine;
pub mod input;
pub mod io;
pub mod job;
pub mod limits;
pub mod render;
pub mod sensor;
pub mod sim;
pub mod teaching;
pub mod text;
pub mod tiles;

// The engine's inside, for the tests and benches only (the `testing` feature,
// which they turn on through this crate's dev-dependency on itself).
#[cfg(feature = "testing")]
pub mod testing;

// Private: their items are re-exported once, here or in a public module
// (`sensor` has the measurement and the poses, `text` the numbers, names and
// comparison reports).
mod choice;
mod config;
mod error;
mod geometry;
mod map;
mod measurement;
mod numbers;
mod progress;

pub use config::{Backend, Dims, MapConfig, Policy, SensorModel};
pub use engine::key::CellKey;
pub use engine::mapper::Mapper;
pub use engine::ray::{Ray, RayKind, Scan};
pub use engine::stats::{MapperStats, MapperTimes};
pub use engine::timing::StageTime;
pub use error::{Error, Result};
pub use map::compare::{compare, compare_classes, CellDifference, ClassDiff, MapDiff};
pub use map::estimate::{BetaPrior, Estimate};
pub use map::query::{Bounds, PointInfo, RayCast, RayHit};
pub use map::ray_cells::RayCells;
pub use map::{CellState, Map, MapSummary};
