#![warn(missing_docs)]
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

pub mod choice;
pub mod config;
pub mod error;
pub mod geometry;
pub mod input;
pub mod io;
pub mod job;
pub mod limits;
pub mod map;
pub mod measurement;
pub mod numbers;
mod progress;
pub mod render;
pub mod sim;
pub mod teaching;
pub mod tiles;

pub mod engine;
pub mod sensor;

pub use config::{Backend, Dims, MapConfig, Policy, SensorModel};
pub use engine::mapper::{Mapper, MapperStats, MapperTimes};
pub use engine::ray::{Ray, RayKind, Scan};
pub use engine::timing::StageTime;
pub use error::{Error, Result};
pub use map::compare::{compare, compare_classes, ClassDiff, MapDiff};
pub use map::query::{Bounds, PointInfo, RayHit};
pub use map::{CellState, Map};
