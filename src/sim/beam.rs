//! The beam model of a range finder (Probabilistic Robotics, ch. 6.3): a
//! reading z of a beam whose true range is z* is drawn from a mixture of
//!
//! * **hit**: N(z*, σ²) truncated to [0, z_max) and renormalised,
//!   η = 1 / P(0 <= N(z*, σ²) < z_max) (σ is the laser's `sigma`);
//! * **short**: λ e^{-λz} on [0, z*], renormalised by 1 - e^{-λz*}: people,
//!   chairs and other obstacles the map does not hold, nearer ones first;
//! * **rand**: uniform on [0, z_max): unexplained readings (crosstalk, glass);
//! * **max**: exactly z_max, a point mass: the beam saw nothing (black or
//!   shiny surfaces, or nothing in range);
//!
//! with weights z_hit + z_short + z_rand + z_max = 1 (z_max is the laser's
//! `range_max`). A beam that hits nothing within z_max has z* = z_max and its
//! hit component is the point mass at z_max too (no echo).
//!
//! [`BeamModel::pdf`] is the density of the continuous part on [0, z_max)
//! and [`BeamModel::point_mass`] the probability of reading exactly z_max;
//! together they integrate to 1.

use crate::error::{Error, Result};
use crate::teaching::prob;
use rand::RngExt;

/// Mixture weights (normalised to sum 1) and the short-reading rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamModel {
    /// Weight of the Gaussian around the true range.
    pub z_hit: f64,
    /// Weight of short readings (something in the way).
    pub z_short: f64,
    /// Weight of uniform random readings.
    pub z_rand: f64,
    /// Weight of max-range readings (no return).
    pub z_max: f64,
    /// Rate λ of the exponential of short readings (1/m), > 0.
    pub lambda_short: f64,
}

/// Default λ_short when a scene gives none (1/m): half the short readings
/// come within 0.7 m.
pub const DEFAULT_LAMBDA_SHORT: f64 = 1.0;

/// Tries of the rejection sampler for the truncated Gaussian before it falls
/// back to clamping. Only a true range many σ outside [0, z_max) needs more
/// than a few, and the scene checks keep z* inside.
const HIT_TRIES: usize = 64;

impl BeamModel {
    /// The pure Gaussian: every reading is a hit.
    pub const GAUSSIAN: BeamModel = BeamModel {
        z_hit: 1.0,
        z_short: 0.0,
        z_rand: 0.0,
        z_max: 0.0,
        lambda_short: DEFAULT_LAMBDA_SHORT,
    };

    /// Checks the weights (finite, >= 0, sum > 0) and λ (finite, > 0) and
    /// normalises the weights. The error names the first bad field.
    pub fn new(
        z_hit: f64,
        z_short: f64,
        z_rand: f64,
        z_max: f64,
        lambda_short: f64,
    ) -> Result<BeamModel> {
        let w = [z_hit, z_short, z_rand, z_max];
        for (name, v) in ["z_hit", "z_short", "z_rand", "z_max"].iter().zip(w) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Invalid {
                    what: "beam model weight",
                    reason: format!("{name} = {v} must be finite and >= 0"),
                });
            }
        }
        let sum: f64 = w.iter().sum();
        if !(sum > 0.0 && sum.is_finite()) {
            return Err(Error::Invalid {
                what: "beam model weights",
                reason: format!("z_hit + z_short + z_rand + z_max = {sum} must be > 0"),
            });
        }
        if !(lambda_short.is_finite() && lambda_short > 0.0) {
            return Err(Error::Invalid {
                what: "beam model lambda_short",
                reason: format!("{lambda_short} must be finite and > 0"),
            });
        }
        Ok(BeamModel {
            z_hit: z_hit / sum,
            z_short: z_short / sum,
            z_rand: z_rand / sum,
            z_max: z_max / sum,
            lambda_short,
        })
    }

    /// Density of a reading z on [0, z_max) for a beam whose true range is
    /// `z_true` (None: nothing within `range_max`). 0 outside [0, z_max).
    /// With `sigma` = 0 the hit component is a point mass at z* and is left
    /// out of the density.
    pub fn pdf(&self, z: f64, z_true: Option<f64>, sigma: f64, range_max: f64) -> f64 {
        if !(z >= 0.0 && z < range_max) {
            return 0.0;
        }
        let mut p = self.z_rand / range_max;
        if let Some(t) = z_true.filter(|_| sigma > 0.0) {
            let eta = prob::normal_interval(0.0, range_max, t, sigma);
            if eta > 0.0 {
                p += self.z_hit * prob::normal_pdf(z, t, sigma) / eta;
            }
        }
        let bound = z_true.unwrap_or(range_max);
        if bound > 0.0 && z <= bound {
            let l = self.lambda_short;
            // 1 - e^{-l b} without cancellation for small l b.
            p += self.z_short * l * (-l * z).exp() / -(-l * bound).exp_m1();
        }
        p
    }

    /// Probability of reading exactly `range_max`: the max component, plus
    /// the hit component when the beam hits nothing.
    pub fn point_mass(&self, z_true: Option<f64>) -> f64 {
        self.z_max + if z_true.is_none() { self.z_hit } else { 0.0 }
    }

    /// Draws one reading. The number of draws from `rng` depends on the
    /// component (the hit uses rejection), so a caller that wants beams
    /// independent of each other gives each its own generator.
    pub fn sample<R: rand::Rng + ?Sized>(
        &self,
        z_true: Option<f64>,
        sigma: f64,
        range_max: f64,
        rng: &mut R,
    ) -> f64 {
        let u: f64 = rng.random();
        if u < self.z_hit {
            match z_true {
                None => range_max,
                Some(t) => sample_hit(t, sigma, range_max, rng),
            }
        } else if u < self.z_hit + self.z_short {
            let b = z_true.unwrap_or(range_max);
            if b <= 0.0 {
                return 0.0;
            }
            // Inverse CDF of the exponential truncated to [0, b].
            let l = self.lambda_short;
            let v: f64 = rng.random();
            (-(v * (-l * b).exp_m1()).ln_1p() / l).clamp(0.0, b)
        } else if u < self.z_hit + self.z_short + self.z_rand {
            rng.random::<f64>() * range_max
        } else {
            range_max
        }
    }
}

/// N(t, sigma) truncated to [0, range_max), by rejection.
fn sample_hit<R: rand::Rng + ?Sized>(t: f64, sigma: f64, range_max: f64, rng: &mut R) -> f64 {
    if sigma <= 0.0 {
        return t.clamp(0.0, range_max);
    }
    let normal = rand_distr::StandardNormal;
    for _ in 0..HIT_TRIES {
        let z = t + sigma * rng.sample::<f64, _>(normal);
        if (0.0..range_max).contains(&z) {
            return z;
        }
    }
    // Largest float below range_max, so the reading is not taken for a no-return.
    t.clamp(0.0, f64::from_bits(range_max.to_bits() - 1))
}
