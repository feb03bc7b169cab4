//! How long each stage of an engine took: what [`super::Engine::stage_seconds`]
//! reports and `MapperTimes::stages` holds. It sits apart so the executors
//! and the mapper both import it without importing each other.

/// Seconds one stage of an engine took.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StageTime {
    /// The stage's name.
    pub stage: &'static str,
    /// Seconds it took.
    pub seconds: f64,
}
