//! Map estimators: what to read out of a cell.
//!
//! * `LogOdds`: the binary Bayes filter, `p = 1 - 1 / (1 + exp(l))`.
//! * `Ml`: the maximum-likelihood "counting" map, `hits / (hits + misses)`.
//! * `Map` and `Mean`: the Beta posterior. With a Beta(alpha, beta) prior a
//!   cell hit `h` times and missed `m` times has the posterior
//!   Beta(alpha + h, beta + m); `Map` reads its mode
//!   `(a - 1) / (a + b - 2)`, `Mean` its mean `a / (a + b)`.
//!
//! The counting estimators need the map's hit/miss count layers
//! (`MapConfig::counts`, `occmap map --counts`).

use crate::engine::fixed::{self, UNKNOWN};
use crate::engine::key::CellKey;
use crate::error::{Error, Result};
use crate::map::Map;

/// What to read out of a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Estimate {
    /// The Bayes filter's log-odds, as the map holds them.
    #[default]
    LogOdds,
    /// Maximum likelihood: hits / (hits + misses).
    Ml,
    /// Mode of the Beta posterior.
    Map,
    /// Mean of the Beta posterior.
    Mean,
}

impl Estimate {
    /// True when the estimate needs the map's hit/miss counts.
    pub fn needs_counts(self) -> bool {
        self != Estimate::LogOdds
    }
    /// The estimate's name, as the command line writes it.
    pub fn name(self) -> &'static str {
        match self {
            Estimate::LogOdds => "logodds",
            Estimate::Ml => "ml",
            Estimate::Map => "map",
            Estimate::Mean => "mean",
        }
    }
}

/// The Beta prior (alpha, beta) of the Beta-posterior estimators.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BetaPrior {
    /// Pseudo hits, > 0.
    pub alpha: f64,
    /// Pseudo misses, > 0.
    pub beta: f64,
}

impl Default for BetaPrior {
    /// The uniform prior: its mode estimate equals the counting map.
    fn default() -> Self {
        BetaPrior {
            alpha: 1.0,
            beta: 1.0,
        }
    }
}

impl BetaPrior {
    /// Checks both are finite and > 0.
    pub fn validate(&self) -> Result<()> {
        for (what, v) in [("prior alpha", self.alpha), ("prior beta", self.beta)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Invalid {
                    what,
                    reason: format!("{v} must be finite and > 0"),
                });
            }
        }
        Ok(())
    }
}

/// The maximum-likelihood occupancy `h / (h + m)`; None with no observations.
pub fn ml(hits: u32, misses: u32) -> Option<f64> {
    let n = hits as f64 + misses as f64;
    (n > 0.0).then(|| hits as f64 / n)
}

/// Mode of Beta(alpha + h, beta + m). On the boundary (a or b below 1) the
/// mode is 0 or 1; when both are at most 1 with a + b <= 2 it is not unique:
/// None.
pub fn beta_mode(hits: u32, misses: u32, prior: BetaPrior) -> Option<f64> {
    let a = prior.alpha + hits as f64;
    let b = prior.beta + misses as f64;
    if a >= 1.0 && b >= 1.0 && a + b > 2.0 {
        Some((a - 1.0) / (a + b - 2.0))
    } else if a < 1.0 && b >= 1.0 {
        Some(0.0)
    } else if a >= 1.0 && b < 1.0 {
        Some(1.0)
    } else {
        None
    }
}

/// Mean of Beta(alpha + h, beta + m).
pub fn beta_mean(hits: u32, misses: u32, prior: BetaPrior) -> f64 {
    let a = prior.alpha + hits as f64;
    let b = prior.beta + misses as f64;
    a / (a + b)
}

/// The estimate of one cell from its stored value and counts; None for a
/// cell nothing observed (or whose estimate is undefined).
pub fn of_cell(value: i32, hits: u32, misses: u32, est: Estimate, prior: BetaPrior) -> Option<f64> {
    if value == UNKNOWN {
        return None;
    }
    match est {
        Estimate::LogOdds => Some(fixed::probability(value)),
        Estimate::Ml => ml(hits, misses),
        Estimate::Map => beta_mode(hits, misses, prior),
        Estimate::Mean => Some(beta_mean(hits, misses, prior)),
    }
}

/// Checks that `map` can give `est`.
pub fn check(map: &Map, est: Estimate, prior: BetaPrior) -> Result<()> {
    prior.validate()?;
    if est.needs_counts() && !map.config.counts {
        return Err(Error::Invalid {
            what: "estimate",
            reason: format!(
                "`{}` needs hit/miss counts, which this map does not keep: build it with `occmap map --counts`",
                est.name()
            ),
        });
    }
    Ok(())
}

/// The estimate of a cell of `map` (see [`of_cell`]); the tests' way in
/// (`occmap::testing::estimate`).
#[cfg_attr(not(feature = "testing"), allow(dead_code))]
pub fn at(map: &Map, cell: CellKey, est: Estimate, prior: BetaPrior) -> Option<f64> {
    let v = map.get(cell)?;
    let (h, m) = map.counts(cell).unwrap_or((0, 0));
    of_cell(v, h, m, est, prior)
}
