//! What the stages share: the parameter block, the brick table entry, and the
//! WGSL sources. Every struct here mirrors one in `shaders/common.wgsl`;
//! `tests/shader_layout.rs` checks the layouts through naga.

use crate::config::SensorModel;
use crate::config::{MapConfig, Policy};
use crate::fixed::FRAC_BITS;
use crate::key::BrickShape;

pub const POLICY_PER_SCAN: u32 = 0;
pub const POLICY_PER_RAY: u32 = 1;
pub const MODEL_CONSTANT: u32 = 0;
pub const MODEL_GAUSSIAN: u32 = 1;
/// Fixed-point one for weights and table values.
pub const WEIGHT_ONE: u32 = 1024;
/// log2 of the Gaussian table's step in 1/256 cell: 1/16 cell.
pub const TABLE_SHIFT: u32 = 4;
/// Marks an empty slot of the brick table.
pub const EMPTY: u32 = u32::MAX;
/// Invocations per workgroup in every stage.
pub const WORKGROUP: u32 = 64;

/// The uniform block of both stages.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    pub n_rays: u32,
    /// Cells of the batch's bricks: bricks * cells_per_brick.
    pub n_cells: u32,
    pub table_mask: u32,
    pub policy: u32,
    pub log2_x: u32,
    pub log2_y: u32,
    pub log2_z: u32,
    /// Scans in this batch (per-scan: bits 0..n_scans of a mark).
    pub n_scans: u32,
    pub l_hit: i32,
    pub l_miss: i32,
    pub l_min: i32,
    pub l_max: i32,
    pub frac_bits: u32,
    /// Words of marks per cell: 2 under per-scan (hit bits, free bits), 3
    /// under per-ray (hit count, free count, sum of increments).
    pub mark_words: u32,
    /// MODEL_CONSTANT or MODEL_GAUSSIAN: how a ray's base increments are made.
    pub model: u32,
    /// Entries of the Gaussian table (0 for other models).
    pub table_len: u32,
    /// 1: keep hit/miss count layers (for the counting and Beta estimators).
    pub counts: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

impl Params {
    /// The batch-independent part, from a validated configuration.
    pub fn new(config: &MapConfig) -> Self {
        let f = config.fixed();
        let BrickShape { log2 } = config.brick_shape();
        Params {
            n_rays: 0,
            n_cells: 0,
            table_mask: 0,
            policy: match config.policy {
                Policy::PerScan => POLICY_PER_SCAN,
                Policy::PerRay => POLICY_PER_RAY,
            },
            log2_x: log2[0],
            log2_y: log2[1],
            log2_z: log2[2],
            n_scans: 0,
            l_hit: f.l_hit,
            l_miss: f.l_miss,
            l_min: f.l_min,
            l_max: f.l_max,
            frac_bits: FRAC_BITS,
            mark_words: match config.policy {
                Policy::PerScan => 2,
                Policy::PerRay => 3,
            },
            model: match config.model {
                SensorModel::Gaussian => MODEL_GAUSSIAN,
                SensorModel::Constant | SensorModel::Sonar => MODEL_CONSTANT,
            },
            table_len: 0,
            counts: config.counts as u32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        }
    }

    pub fn shape(&self) -> BrickShape {
        BrickShape {
            log2: [self.log2_x, self.log2_y, self.log2_z],
        }
    }

    pub fn cells_log2(&self) -> u32 {
        self.log2_x + self.log2_y + self.log2_z
    }
}

/// One slot of the per-batch brick hash table.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BrickEntry {
    pub key: [i32; 3],
    /// Batch-local brick index, or EMPTY.
    pub index: u32,
}

pub const COMMON_WGSL: &str = include_str!("../shaders/common.wgsl");
pub const TRAVERSE_WGSL: &str = include_str!("../shaders/traverse.wgsl");
pub const UPDATE_WGSL: &str = include_str!("../shaders/update.wgsl");

/// A stage's full source: the shared definitions, then the stage.
pub fn stage_source(stage: &str) -> String {
    format!("{COMMON_WGSL}\n{stage}")
}

/// (name, full source) of every stage, for pipeline creation and validation.
pub fn stages() -> [(&'static str, String); 2] {
    [
        ("traverse", stage_source(TRAVERSE_WGSL)),
        ("update", stage_source(UPDATE_WGSL)),
    ]
}
