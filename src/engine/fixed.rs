//! The numbers that make CPU/GPU parity exact.
//!
//! * Log-odds are `i32` in units of 1/1024 nat. Increments, sums and clamps are
//!   integer operations, so every backend gets the same bits.
//! * Ray endpoints are fixed-point cell coordinates with [`FRAC_BITS`]
//!   fractional bits. The traversal only adds, subtracts and compares integers
//!   (cross-multiplication instead of division), so a GPU that fuses
//!   multiply-adds still walks the same cells as the CPU.
//!
//! The bounds below are what keeps the GPU's `i32` arithmetic from overflowing;
//! `stages::common` documents the proof.

/// Log-odds fixed-point scale: 1 nat = 1024 units.
pub const LOGODDS_SCALE: f64 = 1024.0;
/// The stored value of a cell nothing has observed yet.
pub const UNKNOWN: i32 = i32::MIN;
/// Largest |increment| a sensor model may use (8 nats, p = 0.99966).
pub const MAX_INCREMENT: i32 = 8 * 1024;
/// Fractional bits of fixed-point ray endpoints (1/256 cell).
pub const FRAC_BITS: u32 = 8;
/// Longest ray, in cells, per axis and in length. With FRAC_BITS = 8 this keeps
/// every DDA error term below 2^30 in `i32`.
pub const MAX_RAY_CELLS: i64 = 8000;
/// Endpoints must lie within this many cells of the map origin (|coordinate|),
/// so fixed-point coordinates fit `i32` with room for the ray length.
pub const MAX_COORD_CELLS: i64 = 1 << 22;
/// Scans per batch are bits of a `u32` under the per-scan policy.
pub const MAX_SCANS_PER_BATCH: u32 = 32;
/// Most rays in one per-ray batch: each ray adds at most MAX_INCREMENT to a
/// cell's sum, so the sum fits `i32` (2^17 * 2^13 = 2^30). Larger scans are
/// split into several batches (per-ray has no per-scan semantics to keep).
pub const MAX_RAYS_PER_RAY_BATCH: usize = 1 << 17;

/// Log-odds in nats of probability `p`: ln(p / (1 - p)).
pub fn logit(p: f64) -> f64 {
    (p / (1.0 - p)).ln()
}

/// The probability of log-odds `l` (nats): 1 / (1 + e^-l).
pub fn sigmoid(l: f64) -> f64 {
    1.0 / (1.0 + (-l).exp())
}

/// Nats to fixed-point units, rounded to nearest.
pub fn to_fixed(l: f64) -> i32 {
    (l * LOGODDS_SCALE).round() as i32
}

/// Fixed-point units to nats.
pub fn to_nats(l: i32) -> f64 {
    l as f64 / LOGODDS_SCALE
}

/// Probability of a stored (known) log-odds value.
pub fn probability(l: i32) -> f64 {
    sigmoid(to_nats(l))
}
