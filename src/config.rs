//! Validated map configuration. Defaults follow OctoMap so maps are comparable:
//! p_hit 0.7, p_miss 0.4, clamping to [0.1192, 0.971], occupied above 0.5.

use crate::engine::fixed::{self, LOGODDS_SCALE, MAX_RAY_CELLS, MAX_SCANS_PER_BATCH};
use crate::engine::key::BrickShape;
use crate::error::{num, Error, Result};
use serde::{Deserialize, Serialize};

/// How one batch of rays changes a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// OctoMap's semantics: a cell is updated at most once per scan; a hit in
    /// the scan wins over a free pass. Scans are applied in order, each clamped.
    PerScan,
    /// Every ray adds its increment; the sum over a batch of scans is clamped
    /// once per batch (`batch_scans` scans per batch).
    PerRay,
}

impl Policy {
    /// The policy's name, as the command line and `.occ` headers write it.
    pub fn name(self) -> &'static str {
        match self {
            Policy::PerScan => "per-scan",
            Policy::PerRay => "per-ray",
        }
    }
}

/// The inverse sensor model: what one ray says about the cells it crosses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SensorModel {
    /// OctoMap's: `logit(p_hit)` at the measured cell, `logit(p_miss)` on the way.
    #[default]
    Constant,
    /// For a sensor with range noise `sigma`: the occupied increment spread
    /// around the measured range by a Gaussian, free before it, unknown beyond
    /// (3 sigma past the measurement). Needs the per-ray policy.
    Gaussian,
    /// Sonar cones: each reading is a fan of rays over the opening angle,
    /// free inside the cone, occupied on the arc, weighted by the angle off
    /// the axis and by how densely the fan covers each cell (per-ray policy
    /// for the weights; per-scan maps the cone unweighted).
    Sonar,
}

impl SensorModel {
    /// The model's name, as the command line and `.occ` headers write it.
    pub fn name(self) -> &'static str {
        match self {
            SensorModel::Constant => "constant",
            SensorModel::Gaussian => "gaussian",
            SensorModel::Sonar => "sonar",
        }
    }
}

/// 2D maps are 3D maps one cell thick; the only differences are the brick
/// shape and that sensors put every ray in layer z = 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dims {
    /// A grid of cells in the plane (z = 0).
    #[serde(rename = "2d")]
    Two,
    /// A grid of voxels.
    #[serde(rename = "3d")]
    Three,
}

/// What a map is and how measurements change it; `MapConfig::default()` is OctoMap's defaults
/// at 5 cm in 2D. Change fields by struct update (`MapConfig { resolution: 0.1,
/// ..MapConfig::default() }`); [`MapConfig::validate`] checks them, and every mapper validates
/// its config.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapConfig {
    /// Cell edge length in metres.
    pub resolution: f64,
    /// A 2D grid or a 3D voxel map.
    pub dims: Dims,
    /// Probability that a cell at a measured hit is occupied.
    pub p_hit: f64,
    /// Probability that a cell a beam passed through is occupied.
    pub p_miss: f64,
    /// Log-odds are clamped to [logit(clamp_min), logit(clamp_max)].
    pub clamp_min: f64,
    /// Upper clamp probability (see `clamp_min`).
    pub clamp_max: f64,
    /// A cell is occupied when its probability is above this.
    pub occupied_threshold: f64,
    /// Rays shorter than this are dropped (metres).
    pub min_range: f64,
    /// Rays longer than this are cut here and only clear free space (metres).
    pub max_range: f64,
    /// How a batch of rays changes a cell.
    pub policy: Policy,
    /// Scans per batch: the unit of GPU work, and for `per-ray` the unit of clamping.
    pub batch_scans: u32,
    /// The inverse sensor model.
    #[serde(default)]
    pub model: SensorModel,
    /// Range noise of the sensor (metres), used by the Gaussian model.
    #[serde(default = "default_sigma")]
    pub sigma: f64,
    /// Keep hit and miss counts per cell (for the counting and Beta estimators).
    #[serde(default)]
    pub counts: bool,
    /// Drop readings that saw nothing (laser no-returns, sonars without an
    /// echo) instead of letting them clear free space up to max range.
    #[serde(default)]
    pub ignore_no_return: bool,
}

fn default_sigma() -> f64 {
    0.05
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            resolution: 0.05,
            dims: Dims::Two,
            p_hit: 0.7,
            p_miss: 0.4,
            clamp_min: 0.1192,
            clamp_max: 0.971,
            occupied_threshold: 0.5,
            min_range: 0.0,
            max_range: 30.0,
            policy: Policy::PerScan,
            batch_scans: MAX_SCANS_PER_BATCH,
            model: SensorModel::Constant,
            sigma: default_sigma(),
            counts: false,
            ignore_no_return: false,
        }
    }
}

/// The integer form of a configuration: what both backends actually use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FixedParams {
    /// Log-odds increment of a hit (fixed point).
    pub l_hit: i32,
    /// Log-odds increment of a free pass (fixed point, negative).
    pub l_miss: i32,
    /// Lower clamp (fixed point).
    pub l_min: i32,
    /// Upper clamp (fixed point).
    pub l_max: i32,
    /// Cells above this log-odds (fixed point) are occupied.
    pub l_occupied: i32,
}

fn check(ok: bool, field: &'static str, reason: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::Config {
            field,
            reason: reason(),
        })
    }
}

fn open_unit(p: f64) -> bool {
    p.is_finite() && p > 0.0 && p < 1.0
}

impl MapConfig {
    /// The default configuration for a 2D map at `resolution` metres.
    pub fn new_2d(resolution: f64) -> Self {
        MapConfig {
            resolution,
            ..Default::default()
        }
    }

    /// The default configuration for a 3D map at `resolution` metres.
    pub fn new_3d(resolution: f64) -> Self {
        MapConfig {
            resolution,
            dims: Dims::Three,
            ..Default::default()
        }
    }

    /// The brick shape maps of these dimensions are stored in.
    pub fn brick_shape(&self) -> BrickShape {
        match self.dims {
            Dims::Two => BrickShape::TWO_D,
            Dims::Three => BrickShape::THREE_D,
        }
    }

    /// Checks every field; the error names the field and the allowed range.
    pub fn validate(&self) -> Result<()> {
        let r = self.resolution;
        check(
            r.is_finite() && (1e-4..=100.0).contains(&r),
            "resolution",
            || format!("{} m is not in [0.0001, 100] m", num(r)),
        )?;
        self.validate_probabilities()?;
        self.validate_ranges()?;
        self.validate_model()
    }

    /// The sensor model's probabilities, the clamping bounds and the
    /// occupied threshold.
    fn validate_probabilities(&self) -> Result<()> {
        let max_l = fixed::MAX_INCREMENT as f64 / LOGODDS_SCALE;
        check(
            open_unit(self.p_hit) && self.p_hit > 0.5 && fixed::logit(self.p_hit) <= max_l,
            "p_hit",
            || {
                format!(
                    "{} is not in (0.5, {:.5}]",
                    num(self.p_hit),
                    fixed::sigmoid(max_l)
                )
            },
        )?;
        check(
            open_unit(self.p_miss) && self.p_miss < 0.5 && -fixed::logit(self.p_miss) <= max_l,
            "p_miss",
            || {
                format!(
                    "{} is not in [{:.5}, 0.5)",
                    num(self.p_miss),
                    fixed::sigmoid(-max_l)
                )
            },
        )?;
        check(
            open_unit(self.clamp_min) && self.clamp_min <= 0.5,
            "clamp_min",
            || format!("{} is not in (0, 0.5]", num(self.clamp_min)),
        )?;
        check(
            open_unit(self.clamp_max) && self.clamp_max >= 0.5,
            "clamp_max",
            || format!("{} is not in [0.5, 1)", num(self.clamp_max)),
        )?;
        check(
            fixed::logit(self.clamp_max) - fixed::logit(self.clamp_min) < 60.0,
            "clamp_max",
            || {
                "the clamping range (from the lower to the upper clamp) is wider than 60 nats"
                    .into()
            },
        )?;
        check(
            open_unit(self.occupied_threshold),
            "occupied_threshold",
            || format!("{} is not in (0, 1)", num(self.occupied_threshold)),
        )?;
        Ok(())
    }

    /// The range limits and sigma, in metres and in cells.
    fn validate_ranges(&self) -> Result<()> {
        let r = self.resolution;
        check(
            self.min_range.is_finite() && self.min_range >= 0.0,
            "min_range",
            || format!("{} m must be finite and >= 0", num(self.min_range)),
        )?;
        let max_cells = self.max_range / r;
        check(
            self.max_range.is_finite()
                && self.max_range > self.min_range
                && max_cells <= MAX_RAY_CELLS as f64,
            "max_range",
            || {
                format!(
                    "{} m must be above the min range ({} m) and at most {} cells ({} m at {} m resolution)",
                    num(self.max_range),
                    num(self.min_range),
                    MAX_RAY_CELLS,
                    num((MAX_RAY_CELLS as f64 * r * 10.0).round() / 10.0),
                    num(r)
                )
            },
        )?;
        // Only the gaussian model reads sigma: the constant one takes any
        // resolution with the default sigma.
        check(
            self.sigma.is_finite()
                && self.sigma > 0.0
                && (self.model != SensorModel::Gaussian || self.sigma / r <= 80.0),
            "sigma",
            || {
                format!(
                    "{} m must be > 0 and at most 80 cells ({} m at {} m resolution) with the gaussian model",
                    num(self.sigma),
                    num(80.0 * r),
                    num(r)
                )
            },
        )?;
        Ok(())
    }

    /// The sensor model against the policy and the ray length, and the batch size.
    fn validate_model(&self) -> Result<()> {
        let r = self.resolution;
        check(
            self.model != SensorModel::Gaussian || self.policy == Policy::PerRay,
            "model",
            || {
                "the gaussian model gives every ray its own increments; it needs the per-ray policy \
                 (per-scan updates each cell once per scan with the constant model)"
                    .into()
            },
        )?;
        check(
            self.model != SensorModel::Gaussian
                || (self.max_range + 3.0 * self.sigma) / r <= MAX_RAY_CELLS as f64,
            "max_range",
            || {
                format!(
                    "the max range and 3 sigma ({} m) are more than {MAX_RAY_CELLS} cells",
                    num(self.max_range + 3.0 * self.sigma)
                )
            },
        )?;
        check(
            (1..=MAX_SCANS_PER_BATCH).contains(&self.batch_scans),
            "batch_scans",
            || format!("{} is not in [1, {MAX_SCANS_PER_BATCH}]", self.batch_scans),
        )?;
        Ok(())
    }

    /// The fixed-point parameters (units of 1/1024 nat).
    pub fn fixed(&self) -> FixedParams {
        FixedParams {
            l_hit: fixed::to_fixed(fixed::logit(self.p_hit)),
            l_miss: fixed::to_fixed(fixed::logit(self.p_miss)),
            l_min: fixed::to_fixed(fixed::logit(self.clamp_min)),
            l_max: fixed::to_fixed(fixed::logit(self.clamp_max)),
            l_occupied: fixed::to_fixed(fixed::logit(self.occupied_threshold)),
        }
    }
}

/// Which engine runs the stages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The CPU engine (`engine::direct`: the same map as the stages), on every core.
    Cpu,
    /// The WGSL stages on any adapter, software (lavapipe) included.
    Gpu,
    /// A hardware GPU if there is one, otherwise the CPU.
    Auto,
}
