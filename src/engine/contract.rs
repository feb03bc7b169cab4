//! The stage contract: what the stages (`rays`, `bricks`, `traverse`,
//! `update`) and their two executors (the CPU twins in `cpu/`, the WGSL in
//! `shaders/` run by `gpu/`) share — the parameter block, the brick table's
//! layout, the constants, the Gaussian table and the WGSL sources. Every
//! struct here mirrors one in `shaders/common.wgsl`; `tests/shader_layout.rs`
//! checks the layouts through naga and the constants by value.

use crate::config::SensorModel;
use crate::config::{MapConfig, Policy};
use crate::engine::fixed::FRAC_BITS;
use crate::engine::key::{BrickKey, BrickShape};

/// A ray as the traversal stages see it: fixed-point cell coordinates
/// (`FRAC_BITS` fractional bits). Mirrors `struct Ray` in `shaders/common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FixedRay {
    /// Origin point, fixed-point cell coordinates.
    pub origin: [i32; 3],
    /// Bit 0: the end cell is a hit.
    pub flags: u32,
    /// End point, fixed-point cell coordinates.
    pub end: [i32; 3],
    /// Index of the ray's scan inside its batch (0..32).
    pub scan: u32,
    /// Traversal step (0 = origin cell) of the measured cell. Equals the last
    /// step unless the Gaussian model extends hit rays past the measurement.
    pub hit_step: u32,
    /// Mean length of one traversal step, 1/256 cell: the Gaussian model's
    /// distance from the measured cell is `steps * step_len`.
    pub step_len: u32,
    /// Weight of every increment of this ray, 1/1024 (sonar: by angle off axis).
    pub weight: u32,
    /// Angle between neighbouring rays of a fan (sonar cone), 2^-16 rad; 0 =
    /// not a fan. Increments are scaled by the fan's density where rays crowd.
    pub fan: u32,
}

/// `FixedRay::flags` bit: the end cell is a hit.
pub const FLAG_HIT: u32 = 1;
/// Largest fan spacing (2^-16 rad units) that keeps the density term in range.
pub const MAX_FAN: u32 = 1 << 15;

impl FixedRay {
    /// Whether the end cell is a hit (`FLAG_HIT` set).
    pub fn is_hit(&self) -> bool {
        self.flags & FLAG_HIT != 0
    }

    /// Number of cells the traversal visits: 1 + the face steps on each axis.
    pub fn cell_count(&self) -> u64 {
        let mut n = 1u64;
        for a in 0..3 {
            n += ((self.end[a] >> FRAC_BITS) - (self.origin[a] >> FRAC_BITS)).unsigned_abs() as u64;
        }
        n
    }
}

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
    /// under per-ray (hit count, free count, sum of increments); unused
    /// when `mark_bits` packs them.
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
    /// Per-scan marks packed into part of a word (0: not packed, else 4, 8
    /// or 16, at least `n_scans`): a cell's hit bits then its free bits,
    /// `mark_bits` each, so 32 / (2 `mark_bits`) cells share a word and a
    /// group holds that many times the bricks of two words per cell.
    pub mark_bits: u32,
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
            mark_bits: 0,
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

/// `RayParams::kind`: readings are ranges along unit directions (a lidar),
/// one `u32` each in [`RANGE_SHIFT`] units, 0 = no return.
pub const RAYS_RANGE: u32 = 0;
/// `RayParams::kind`: readings are raw `u16` depths (a depth camera), two
/// per word (the even pixel in the low half), 0 = no reading.
pub const RAYS_DEPTH: u32 = 1;
/// `RayParams::flags`: readings that saw nothing (no return, or at or past
/// the sensor's own range limit) are dropped instead of clearing free space.
pub const RAYS_IGNORE_NO_RETURN: u32 = 1;
/// Fractional bits of a cell in the `rays` stage's lengths: a length of one
/// cell is `1 << RANGE_SHIFT`. Rays are at most `MAX_RAY_CELLS` (< 2^13)
/// cells long, so every cut length is below 2^29.
pub const RANGE_SHIFT: u32 = 16;
/// Fractional bits of a unit direction's components and a rotation's entries.
pub const DIR_SHIFT: u32 = 30;
/// Fractional bits of a reading's length factor (the pixel ray's length per
/// unit depth; 1 for a lidar). Factors must be below 2^(32 - NORM_SHIFT) = 16.
pub const NORM_SHIFT: u32 = 28;
/// Counters of the `rays` stage (`ray_counters`): rays written so far in the
/// batch, and the cell updates of those rays as a 64-bit sum (low, high word).
pub const RAY_COUNTER_RAYS: usize = 0;
pub const RAY_COUNTER_CELLS_LO: usize = 1;
pub const RAY_COUNTER_CELLS_HI: usize = 2;
pub const RAY_COUNTERS: usize = 4;

/// The `rays` stage's uniform block, one per scan (or part of a scan):
/// the pose in fixed point, the reading encoding and the range limits.
/// Mirrors `struct RayParams` in `shaders/rays.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RayParams {
    /// Rows of the rotation sensor -> map, `DIR_SHIFT` fractional bits; the
    /// fourth word of row `a` is what rounding `origin[a]` left out, in
    /// `RANGE_SHIFT` units of a cell (within ±128).
    pub rot: [[i32; 4]; 3],
    /// The sensor's position, fixed-point cells (`FRAC_BITS`), exactly as
    /// `ray::prepare` rounds a ray's origin.
    pub origin: [i32; 3],
    /// Readings of this part: `first..first + n_readings` of the scan.
    pub n_readings: u32,
    /// RAYS_RANGE or RAYS_DEPTH.
    pub kind: u32,
    /// The scan's index in its batch (`FixedRay::scan`).
    pub scan: u32,
    pub first: u32,
    /// Where the scan's reading words start in the batch's reading buffer.
    pub word_offset: u32,
    /// This part's first entry in the per-workgroup count buffer.
    pub group_first: u32,
    /// RAYS_RANGE: the lidar's range_min (`RANGE_SHIFT` units); readings
    /// below it are dropped.
    pub sensor_min: u32,
    /// A reading at or past this is a no-return (RAYS_RANGE: the lidar's
    /// range_max in `RANGE_SHIFT` units; RAYS_DEPTH: the smallest raw depth
    /// at or past the camera's range_max, 65536 if it has none).
    pub sensor_max: u32,
    /// The length before the factor (`RANGE_SHIFT` units) a no-return
    /// clears: the lidar's range_max, or the camera's range_max depth.
    pub sensor_far: u32,
    /// RAYS_DEPTH: a raw depth is `(d * depth_mul) >> depth_shift` in
    /// `RANGE_SHIFT` units, rounded (`depth_mul < 2^31`, so the product
    /// of a `u16` fits 47 bits; `depth_shift` in 1..=47).
    pub depth_mul: u32,
    pub depth_shift: u32,
    /// The map's min_range and max_range, `RANGE_SHIFT` units.
    pub min_range: u32,
    pub max_range: u32,
    /// Gaussian model: 3 sigma (`RANGE_SHIFT` units) a hit ray is extended
    /// past its measurement; 0 otherwise.
    pub tail: u32,
    /// RAYS_IGNORE_NO_RETURN.
    pub flags: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// One sensor configuration's reading directions, uploaded once per
/// configuration: per reading `[x, y, z, factor]`, a unit direction in the
/// sensor frame (`DIR_SHIFT` fractional bits) and the length of the
/// reading's ray per unit of reading (`NORM_SHIFT` fractional bits, as a
/// `u32` bit pattern; `1 << NORM_SHIFT` for a lidar, whose readings are lengths).
#[derive(Debug)]
pub struct SensorRays {
    /// Tells configurations apart in an executor's cache (unique per process).
    pub id: u64,
    pub dirs: Vec<[i32; 4]>,
}

impl SensorRays {
    pub fn new(dirs: Vec<[i32; 4]>) -> Self {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        SensorRays {
            id: NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            dirs,
        }
    }
}

/// Raw readings of one scan (or part of one) for the `rays` stage.
#[derive(Clone, Debug)]
pub struct RawScan {
    pub sensor: std::sync::Arc<SensorRays>,
    /// The scan's reading words (all of them, also for a part).
    pub words: std::sync::Arc<Vec<u32>>,
    /// `word_offset` and `group_first` are set by the executor.
    pub params: RayParams,
}

/// What the `rays` stage made of a batch's raw scans.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    pub rays: u64,
    pub readings: u64,
    /// Cell visits of the rays (the end cell of a miss ray excluded).
    pub cell_updates: u64,
}

/// One batch, the same for every executor: whole scans (up to 32, bits of a
/// per-scan mark), their rays in fixed point, the Gaussian table.
pub struct BatchInput<'a> {
    pub params: Params,
    pub rays: &'a [FixedRay],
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

pub const COMMON_WGSL: &str = include_str!("../../shaders/common.wgsl");
pub const BRICKS_WGSL: &str = include_str!("../../shaders/bricks.wgsl");
pub const TRAVERSE_WGSL: &str = include_str!("../../shaders/traverse.wgsl");
pub const UPDATE_WGSL: &str = include_str!("../../shaders/update.wgsl");
pub const RAYS_WGSL: &str = include_str!("../../shaders/rays.wgsl");

/// A stage's full source: the shared definitions, then the stage.
pub fn stage_source(stage: &str) -> String {
    format!("{COMMON_WGSL}\n{stage}")
}

/// (name, full source) of every stage, in pipeline order.
pub fn stages() -> [(&'static str, String); 4] {
    [
        ("rays", stage_source(RAYS_WGSL)),
        ("bricks", stage_source(BRICKS_WGSL)),
        ("traverse", stage_source(TRAVERSE_WGSL)),
        ("update", stage_source(UPDATE_WGSL)),
    ]
}
