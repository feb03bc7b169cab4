//! occmap: occupancy grid mapping with known poses, on the GPU (WGSL through
//! wgpu) and on the CPU, with bit-exact parity between the two.
//!
//! Data flow: sensor -> rays -> `bricks` (per ray, insert bricks in the
//! map's table) -> `traverse` (per ray, marks per cell) -> `update` (per cell,
//! inverse sensor model, clamp) -> map. Each stage has one WGSL file in
//! `shaders/` and a CPU twin of the same name in `cpu/`; `engine` has the
//! pipeline and its two executors.

pub mod bench;
mod bench_octomap;
pub mod choice;
pub mod compare;
pub mod config;
pub mod cpu;
pub mod engine;
pub mod error;
pub mod estimate;
pub mod fixed;
pub mod gpu;
pub mod input;
pub mod io;
pub mod job;
pub mod key;
pub mod limits;
pub mod map;
pub mod mapper;
pub mod one_d;
pub mod prob;
pub mod progress;
pub mod query;
pub mod ray;
pub mod render;
pub mod sensor;
pub mod sim;
pub mod stage;

pub use compare::{compare, compare_classes, ClassDiff, MapDiff};
pub use config::{Dims, MapConfig, Policy, SensorModel};
pub use error::{Error, Result};
pub use map::{CellState, Map};
pub use mapper::{Backend, Mapper, MapperStats, MapperTimes};
pub use query::{Bounds, PointInfo, RayHit};
pub use ray::{Ray, RayKind, Scan};
