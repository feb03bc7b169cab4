//! The wgpu side.
