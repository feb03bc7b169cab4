//! The engine: everything between a scan and the map's cells.
//!
//! Data flow: [`mapper::Mapper`] cuts scans into batches; [`ray`] prepares
//! each ray in fixed point ([`fixed`], [`key`]), [`raw`] turns lidar turns
//! and depth images into raw readings; [`pipeline::run_stages`] is the one
//! stage list (rays -> bricks -> per group: clear marks, traverse, update),
//! which [`twin`] runs on the CPU twins in [`stages`] and [`gpu`] on the
//! WGSL in `shaders/`; both follow the stage [`contract`]. [`direct`] is the
//! CPU backend: the same map, walking each ray and updating cells directly,
//! without marks. [`timing`] is what every executor reports.
//!
//! The engine imports only `config`, `error`, `limits`, `map` (its layers
//! and brick index), `sensor` and `io::pose` (the measurements and poses it
//! converts); the
//! rest of the crate imports the engine, not the other way round.

// The engine's inside: public so that the parity, layout and fuzz tests can
// drive each stage and executor directly, hidden from the API docs.
#[doc(hidden)]
pub mod contract;
#[doc(hidden)]
pub mod direct;
#[doc(hidden)]
pub mod fixed;
#[doc(hidden)]
pub mod pipeline;
#[doc(hidden)]
pub mod stages;
#[doc(hidden)]
pub mod twin;

pub mod gpu;
pub mod key;
pub mod mapper;
pub mod raw;
pub mod ray;
pub mod timing;

#[doc(hidden)]
pub use pipeline::*;
