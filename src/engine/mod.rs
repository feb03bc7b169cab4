//! The engine: everything between a scan and the map's cells.
//!
//! Data flow: [`Mapper`](crate::Mapper) cuts scans into batches; `ray` prepares
//! each ray in fixed point ([`fixed`], `key`), `raw` turns lidar turns
//! and depth images into raw readings; `pipeline::run_stages` is the one
//! stage list (rays -> bricks -> per group: clear marks, traverse, update),
//! which `twin` runs on the CPU twins in `stages` and `gpu` on the
//! WGSL in `shaders/`; both follow the stage `contract`. `direct` is the
//! CPU backend: the same map, walking each ray and updating cells directly,
//! without marks. `timing` is what every executor reports, `stats` what the
//! mapper does (its counts and times); `backend` picks the engine a
//! `Backend` names.
//!
//! The engine imports only `config`, `error`, `limits`, `map` (its layers
//! and brick index), `sensor` and `io::pose` (the measurements and poses it
//! converts); the
//! rest of the crate imports the engine, not the other way round.
//!
//! Public here: the GPU devices a mapper can run on ([`GpuContext`],
//! [`adapters`]) and the fixed-point log-odds that map cells hold
//! ([`fixed`]). The rest is the crate's own; tests reach it through
//! `occmap::testing` (the `testing` feature).

pub mod fixed;

// The inside below is the crate's own. `occmap::testing` (the `testing`
// feature) opens it to the tests, which is not API, so it carries no doc
// requirement; and the stage twins, the twin executor and some knobs (a
// smaller binding cap or mark budget, one stage run alone) serve only the
// tests: without the feature nothing calls them.
pub(crate) mod backend;
pub(crate) mod brick_estimate;
#[cfg_attr(not(feature = "testing"), allow(dead_code))]
#[cfg_attr(feature = "testing", allow(missing_docs))]
pub(crate) mod contract;
#[cfg_attr(feature = "testing", allow(missing_docs))]
pub(crate) mod direct;
#[cfg_attr(not(feature = "testing"), allow(dead_code))]
pub(crate) mod gpu;
#[cfg_attr(not(feature = "testing"), allow(dead_code))]
pub(crate) mod key;
pub(crate) mod mapper;
#[cfg_attr(feature = "testing", allow(missing_docs))]
pub(crate) mod pipeline;
pub(crate) mod raw;
pub(crate) mod ray;
#[cfg_attr(not(feature = "testing"), allow(dead_code))]
#[cfg_attr(feature = "testing", allow(missing_docs))]
pub(crate) mod stages;
pub(crate) mod stats;
pub(crate) mod timing;
#[cfg_attr(not(feature = "testing"), allow(dead_code))]
#[cfg_attr(feature = "testing", allow(missing_docs))]
pub(crate) mod twin;

pub use gpu::{adapters, check_fault_var, AdapterReport, GpuContext, FAULT_VAR, LAVAPIPE_HINT};
pub(crate) use pipeline::*;
