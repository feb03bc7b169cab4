//! What a mapper reports: its counts, which do not change from run to run,
//! and where its time went.

use crate::engine::timing::StageTime;

/// Counts of what went into the map.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct MapperStats {
    /// Scans inserted.
    pub scans: u64,
    /// Rays that went into the map.
    pub rays: u64,
    /// Readings the sensors dropped plus rays shorter than min_range.
    pub dropped: u64,
    /// Cell visits of all rays (each is one mark; the end cell of a miss ray excluded).
    pub cell_updates: u64,
    /// Batches run on the engine.
    pub batches: u64,
}

/// Where a mapper's time went (apart from `MapperStats`, which holds only
/// what does not change from run to run).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct MapperTimes {
    /// Host time spent turning rays into the stages' fixed-point rays.
    pub prepare_seconds: f64,
    /// Time spent in the engine's batches (for the GPU: uploads, dispatches
    /// and the wait for each batch's brick counters).
    pub engine_seconds: f64,
    /// Of `engine_seconds`, by the engine's own stages, in pipeline order.
    pub stages: Vec<StageTime>,
    /// Times the host waited for the device (GPU engine only).
    pub host_waits: Option<u64>,
}
