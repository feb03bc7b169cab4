//! The jobs the CLI and Python share, as library functions, one file each:
//! mapping inputs ([`map_files`], the one loop both use, and maps of
//! measurements in memory), a map file's facts ([`MapFile`]), and saving a
//! map in any format ([`save_map`]). [`Runner`] is a mapping run fed one
//! measurement at a time. Reading inputs is [`crate::input`].

mod info;
mod map;
mod produce;
mod runner;
mod save;

pub use info::{info_json, rounded, summary_json, MapFile};
pub use map::{
    map_files, map_inputs, map_inputs_with, map_laser_scans, map_measurements, run_mapper, FilesRun,
};
pub use runner::{peak_rss_bytes, MapRun, Runner};
pub use save::{layer_text, save_map, SaveOptions, Saved, SAVE_FORMATS};
