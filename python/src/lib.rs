//! Python bindings of occmap: thin wrappers over the library. Every map is
//! built by `occmap::Mapper` (or `occmap::job::map_files`, what `occmap map`
//! runs), every file read and written by `occmap::io`, so a map made here is
//! bit-equal to the CLI's of the same inputs.
//!
//! Errors: bad values raise `ValueError` (naming the field), wrong types
//! and dtypes `TypeError`, files that cannot be read `OSError`, host memory
//! `MemoryError`, GPU failures `RuntimeError`. Mapping releases the GIL.
//!
//! One module an area; this file only registers them.

// No function over 100 lines (clippy.toml).
#![warn(clippy::too_many_lines)]

mod arrays;
mod config;
mod errors;
mod io;
mod map;
mod mapper;
mod pose;
mod rays;

use occmap::CellState;
use pyo3::prelude::*;

/// On a machine with no display, Mesa's Vulkan device-select layer prints
/// "XDG_RUNTIME_DIR is invalid" twice at every adapter probe (each
/// `backend="auto"` mapper), though the probe succeeds. It only reorders
/// adapters, which occmap ranks itself: without a display it is turned off,
/// as the tests run.
fn quiet_vulkan_layers() {
    let unset = |v: &str| std::env::var_os(v).is_none_or(|s| s.is_empty());
    if unset("NODEVICE_SELECT")
        && unset("XDG_RUNTIME_DIR")
        && unset("WAYLAND_DISPLAY")
        && unset("DISPLAY")
    {
        // At import, before any GPU thread of this module starts.
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

#[pymodule]
fn _occmap(m: &Bound<'_, PyModule>) -> PyResult<()> {
    use map::state_code;
    quiet_vulkan_layers();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("UNKNOWN", state_code(CellState::Unknown))?;
    m.add("FREE", state_code(CellState::Free))?;
    m.add("OCCUPIED", state_code(CellState::Occupied))?;
    m.add_class::<config::PyMapConfig>()?;
    m.add_class::<mapper::PyMapper>()?;
    m.add_class::<map::PyMap>()?;
    m.add_class::<pose::PyPose>()?;
    m.add_function(wrap_pyfunction!(io::load, m)?)?;
    m.add_function(wrap_pyfunction!(io::compare, m)?)?;
    m.add_function(wrap_pyfunction!(io::map_files, m)?)?;
    // Pickling's constructors.
    m.add_function(wrap_pyfunction!(config::_config_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(mapper::_mapper_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(io::_map_from_occ, m)?)?;
    Ok(())
}
