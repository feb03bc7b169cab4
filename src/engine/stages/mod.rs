//! CPU twins of the WGSL in `shaders/`: one file per shader with the
//! shader's name, the same inputs in binding order, and functions named and
//! shaped as the shader's so the two read side by side. `engine::twin` runs
//! them; nothing else lives here.

pub mod bricks;
pub mod common;
pub mod rays;
pub mod traverse;
pub mod update;
