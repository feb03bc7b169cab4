#![warn(missing_docs)]
//! occmap: occupancy grid mapping with known poses, on the GPU (WGSL through
//! wgpu) and on the CPU, with bit-exact parity between the two.
//!
//! Data flow: sensor -> rays (lidar turns and depth images: the `rays`
//! stage, from raw readings) -> `bricks` (per ray, insert bricks in the
//! map's table) -> `traverse` (per ray, marks per cell) -> `update` (per cell,
//! inverse sensor model, clamp) -> map. Each stage has one WGSL file in
//! `shaders/` and a CPU twin of the same name in `cpu/`; `engine` has the
//! pipeline and its two executors.

pub mod choice;
pub mod config;
pub mod error;
pub mod geometry;
pub mod gpu;
pub mod input;
pub mod io;
pub mod job;
pub mod key;
pub mod limits;
pub mod map;
pub mod measurement;
pub mod numbers;
mod progress;
pub mod render;
pub mod sim;
pub mod teaching;
pub mod tiles;

// The engine's inside: public so that the parity, layout and fuzz tests can
// drive each stage and executor directly, hidden from the API docs.
#[doc(hidden)]
pub mod cpu;
#[doc(hidden)]
pub mod engine;
#[doc(hidden)]
pub mod fixed;
#[doc(hidden)]
pub mod stage;

pub mod mapper;
pub mod ray;
pub mod sensor;

pub use config::{Dims, MapConfig, Policy, SensorModel};
pub use error::{Error, Result};
pub use map::compare::{compare, compare_classes, ClassDiff, MapDiff};
pub use map::query::{Bounds, PointInfo, RayHit};
pub use map::{CellState, Map};
pub use mapper::{Backend, Mapper, MapperStats, MapperTimes};
pub use ray::{Ray, RayKind, Scan};
