//! What `occmap bench` reports: a row per backend (and OctoMap), as a
//! table or JSON.

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    pub backend: String,
    pub device: String,
    pub seconds: f64,
    /// Of `seconds`: host time preparing rays (for the GPU, the CPU's share
    /// of each batch) and time in the engine's batches.
    pub prepare_seconds: f64,
    pub engine_seconds: f64,
    /// Of `engine_seconds`, by stage (the CPU engine's steps).
    pub stage_seconds: Vec<occmap::StageTime>,
    pub rays_per_second: f64,
    pub cell_updates_per_second: f64,
    pub known_cells: u64,
    pub memory_bytes: u64,
    pub bytes_per_known_cell: f64,
    /// Speed relative to the one-thread CPU row (if measured).
    pub vs_cpu1: Option<f64>,
    /// Speed relative to OctoMap (if measured).
    pub vs_octomap: Option<f64>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    pub input: String,
    pub resolution: f64,
    pub policy: String,
    pub scans: u64,
    pub rays: u64,
    pub cell_updates: u64,
    pub repeats: u32,
    pub rows: Vec<BenchRow>,
    /// Why OctoMap was not measured, when asked for and not possible.
    pub octomap_note: Option<String>,
}

impl BenchReport {
    pub fn table(&self) -> String {
        let mut s = format!(
            "input {}: {} scans, {} rays, {} cell updates; resolution {} m, {}, best of {}\n",
            self.input,
            occmap::text::s_int(self.scans),
            occmap::text::s_int(self.rays),
            occmap::text::s_int(self.cell_updates),
            self.resolution,
            self.policy,
            self.repeats
        );
        s += &format!(
            "{:<8} {:>9} {:>9} {:>9} {:>12} {:>14} {:>12} {:>10} {:>9} {:>9}  device\n",
            "backend",
            "seconds",
            "prepare",
            "engine",
            "M rays/s",
            "M updates/s",
            "known cells",
            "B/cell",
            "vs cpu1",
            "vs octo"
        );
        let ratio = |r: Option<f64>| r.map(|v| format!("{v:.2}x")).unwrap_or_else(|| "-".into());
        for r in &self.rows {
            s += &format!(
                "{:<8} {:>9.4} {:>9.4} {:>9.4} {:>12.2} {:>14.1} {:>12} {:>10.2} {:>9} {:>9}  {}\n",
                r.backend,
                r.seconds,
                r.prepare_seconds,
                r.engine_seconds,
                r.rays_per_second / 1e6,
                r.cell_updates_per_second / 1e6,
                occmap::text::s_int(r.known_cells),
                r.bytes_per_known_cell,
                ratio(r.vs_cpu1),
                ratio(r.vs_octomap),
                r.device
            );
        }
        if let Some(n) = &self.octomap_note {
            s += &format!("octomap: {n}\n");
        }
        s
    }
}
