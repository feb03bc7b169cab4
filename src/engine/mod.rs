//! The engine: everything between a scan and the map's cells.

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
