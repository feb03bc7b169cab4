//! The stage contract: what the three stages (`bricks`, `traverse`,
//! `update`) and their two executors (the CPU twins in `cpu/`, the WGSL in
//! `shaders/` run by `gpu/`) share — the parameter block, the brick table's
//! layout, the constants, the Gaussian table and the WGSL sources. Every
//! struct here mirrors one in `shaders/common.wgsl`; `tests/shader_layout.rs`
//! checks the layouts through naga and the constants by value.

use crate::config::SensorModel;
use crate::config::{MapConfig, Policy};
use crate::fixed::FRAC_BITS;
use crate::key::{BrickKey, BrickShape};

pub const POLICY_PER_SCAN: u32 = 0;
pub const POLICY_PER_RAY: u32 = 1;
pub const MODEL_CONSTANT: u32 = 0;
pub const MODEL_GAUSSIAN: u32 = 1;
/// Fixed-point one for weights and table values: 10 fractional bits.
pub const WEIGHT_SHIFT: u32 = 10;
pub const WEIGHT_ONE: u32 = 1 << WEIGHT_SHIFT;
/// log2 of the Gaussian table's step in 1/256 cell: 1/16 cell.
pub const TABLE_SHIFT: u32 = 4;
/// Fractional bits of a fan's angle (2^-16 rad) less those of a density
/// weight (2^-10): the shift that turns angle x distance into a weight.
pub const FAN_SHIFT: u32 = 6;
/// Marks an empty word of the brick table, an unassigned slot, a slot no
/// batch has touched yet.
pub const EMPTY: u32 = u32::MAX;
/// Invocations per workgroup in every stage.
pub const WORKGROUP: u32 = 64;

/// Words per entry of the brick table: three key words, then the slot.
pub const ENTRY_WORDS: usize = 4;
/// Longest probe an insertion makes before it reports the table full. A
/// table at most half full rarely needs more than a few.
pub const MAX_PROBES: u32 = 64;
/// Added to each brick coordinate to make a key word: brick coordinates are
/// within ±2^22 (cells are, see `fixed::MAX_COORD_CELLS`), so a key word lies
/// in (2^22, 3 * 2^22) and can never be EMPTY.
pub const KEY_BIAS: i32 = 1 << 23;

/// Counters the stages keep on the device (one `u32` each).
pub const COUNTER_SLOTS: usize = 0;
/// Bricks this batch touches (length of the batch's brick list).
pub const COUNTER_BATCH_BRICKS: usize = 1;
/// Set when a brick could not be inserted: the table or the slot arrays are
/// full. The executor grows them and runs `bricks` again.
pub const COUNTER_OVERFLOW: usize = 2;
/// Cells `traverse` found no brick for: an internal error, must stay 0.
pub const COUNTER_MISSING: usize = 3;
pub const COUNTERS: usize = 4;

/// The uniform block of every stage.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params {
    pub n_rays: u32,
    /// `bricks`: the batch's number, stamped on the slots it touches.
    pub batch: u32,
    /// The brick table has `table_mask + 1` entries (a power of two).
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
    /// `bricks`: slots the slot arrays hold; inserting past it overflows.
    pub max_slots: u32,
    /// Words of marks per cell: 2 under per-scan (hit bits, free bits), 3
    /// under per-ray (hit count, free count, sum of increments).
    pub mark_words: u32,
    /// MODEL_CONSTANT or MODEL_GAUSSIAN: how a ray's base increments are made.
    pub model: u32,
    /// Entries of the Gaussian table (0 for other models).
    pub table_len: u32,
    /// 1: keep hit/miss count layers (for the counting and Beta estimators).
    pub counts: u32,
    /// `traverse`/`update`: the group of batch bricks this pass marks and
    /// updates, `[group_first, group_first + group_bricks)` in batch order.
    /// A batch whose marks do not fit one binding runs in several groups.
    pub group_first: u32,
    pub group_bricks: u32,
    /// `update`: the pool page bound as `cells`, holding slots
    /// `[page_first, page_first + page_slots)`.
    pub page_first: u32,
    pub page_slots: u32,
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
            batch: 0,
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
            max_slots: 0,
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
            group_first: 0,
            group_bricks: 0,
            page_first: 0,
            page_slots: 0,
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

/// The three key words of a brick in the table.
pub fn key_words(b: BrickKey) -> [u32; 3] {
    b.map(|v| (v + KEY_BIAS) as u32)
}

/// The brick of three key words (inverse of [`key_words`]).
pub fn key_of_words(w: [u32; 3]) -> BrickKey {
    w.map(|v| v as i32 - KEY_BIAS)
}

/// The hash both executors use for the brick table (`brick_hash` in
/// `shaders/common.wgsl`). Wrapping u32 arithmetic on the key words.
pub fn brick_hash(w: [u32; 3]) -> u32 {
    let mut h = w[0].wrapping_mul(73_856_093)
        ^ w[1].wrapping_mul(19_349_663)
        ^ w[2].wrapping_mul(83_492_791);
    // Neighbouring bricks differ in their low bits only: mix the high bits
    // into the low ones the table mask keeps, or probe runs grow long.
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^= h >> 16;
    h
}

/// One batch, the same for every executor: whole scans (up to 32, bits of a
/// per-scan mark), their rays in fixed point, the Gaussian table.
pub struct BatchInput<'a> {
    pub params: Params,
    pub rays: &'a [crate::ray::FixedRay],
    /// The Gaussian model's table (at least one entry, unused otherwise).
    pub gauss: &'a [i32],
}

/// The Gaussian model's table: `exp(-d^2 / 2 sigma^2)` in 1/1024 at
/// d = i / 16 cell, out to 3 sigma. Computed once in f64 and shared by both
/// executors, so they agree bit for bit.
pub fn gauss_table(config: &MapConfig) -> Vec<i32> {
    if config.model != SensorModel::Gaussian {
        return vec![0];
    }
    let sigma_cells = config.sigma / config.resolution;
    let step = (1u32 << TABLE_SHIFT) as f64 / (1u32 << FRAC_BITS) as f64;
    let len = (3.0 * sigma_cells / step).ceil() as usize + 1;
    (0..len)
        .map(|i| {
            let d = i as f64 * step;
            (WEIGHT_ONE as f64 * (-d * d / (2.0 * sigma_cells * sigma_cells)).exp()).round() as i32
        })
        .collect()
}

pub const COMMON_WGSL: &str = include_str!("../shaders/common.wgsl");
pub const BRICKS_WGSL: &str = include_str!("../shaders/bricks.wgsl");
pub const TRAVERSE_WGSL: &str = include_str!("../shaders/traverse.wgsl");
pub const UPDATE_WGSL: &str = include_str!("../shaders/update.wgsl");

/// A stage's full source: the shared definitions, then the stage.
pub fn stage_source(stage: &str) -> String {
    format!("{COMMON_WGSL}\n{stage}")
}

/// (name, full source) of every stage, in pipeline order.
pub fn stages() -> [(&'static str, String); 3] {
    [
        ("bricks", stage_source(BRICKS_WGSL)),
        ("traverse", stage_source(TRAVERSE_WGSL)),
        ("update", stage_source(UPDATE_WGSL)),
    ]
}
