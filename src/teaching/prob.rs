//! The probability the mapper rests on, as small functions a reader can check
//! by hand: normal distributions, the fusion of two Gaussian readings, Bayes'
//! rule, and the binary Bayes filter of one cell in its three equivalent forms
//! (Bayes' rule on P(z|m), log-odds sums, and the "direct ratio" form).
//!
//! The normal CDF uses `libm::erf`/`erfc` (musl's implementations, accurate
//! to about one unit in the last place), not a short polynomial such as
//! Abramowitz-Stegun 7.1.26 (error 1.5e-7): the tails matter for the beam
//! model's normalisation and cost nothing extra here.
//!
//! Nothing here panics; impossible inputs (a standard deviation <= 0, a
//! probability outside [0, 1]) give NaN or infinities as IEEE arithmetic
//! does, except where a constructor returns an error.

use crate::error::{Error, Result};

/// 1 / sqrt(2 pi).
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// The error function erf(x) = 2/sqrt(pi) * integral_0^x exp(-t^2) dt.
pub fn erf(x: f64) -> f64 {
    libm::erf(x)
}

/// The complementary error function 1 - erf(x), accurate also where erf(x)
/// is close to 1.
pub fn erfc(x: f64) -> f64 {
    libm::erfc(x)
}

/// Density of N(mean, sd^2) at x.
pub fn normal_pdf(x: f64, mean: f64, sd: f64) -> f64 {
    let z = (x - mean) / sd;
    INV_SQRT_2PI / sd * (-0.5 * z * z).exp()
}

/// Standard normal CDF Phi(z) = P(Z <= z). Written with erfc so the lower
/// tail keeps its relative accuracy (Phi(-8) = 6.2e-16, not 0).
pub fn std_normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// P(X <= x) for X ~ N(mean, sd^2).
pub fn normal_cdf(x: f64, mean: f64, sd: f64) -> f64 {
    std_normal_cdf((x - mean) / sd)
}

/// P(a <= X <= b) for X ~ N(mean, sd^2). Computed in the tail nearer to the
/// interval, so a narrow interval far from the mean is not 1 - 1 = 0.
pub fn normal_interval(a: f64, b: f64, mean: f64, sd: f64) -> f64 {
    let (za, zb) = ((a - mean) / sd, (b - mean) / sd);
    if za > 0.0 {
        // Both in the upper tail: use the survival function 1 - Phi(z) = Phi(-z).
        std_normal_cdf(-za) - std_normal_cdf(-zb)
    } else {
        std_normal_cdf(zb) - std_normal_cdf(za)
    }
}

/// A normal distribution N(mean, sd^2), given by its standard deviation.
///
/// `a + b` and `a - b` are the distributions of the sum and the difference of
/// two *independent* normal variables: means add (subtract), variances add.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normal {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (not the variance).
    pub sd: f64,
}

impl Normal {
    /// Checks that both are finite and `sd > 0`.
    pub fn new(mean: f64, sd: f64) -> Result<Normal> {
        if !mean.is_finite() {
            return Err(Error::Invalid {
                what: "normal mean",
                reason: format!("{mean} is not a finite number"),
            });
        }
        if !(sd.is_finite() && sd > 0.0) {
            return Err(Error::Invalid {
                what: "normal standard deviation",
                reason: format!("{sd} must be finite and > 0"),
            });
        }
        Ok(Normal { mean, sd })
    }

    /// From a mean and a variance (sd = sqrt(variance)).
    pub fn from_variance(mean: f64, variance: f64) -> Result<Normal> {
        Normal::new(mean, variance.sqrt())
    }

    /// σ².
    pub fn variance(&self) -> f64 {
        self.sd * self.sd
    }

    /// Density at `x`.
    pub fn pdf(&self, x: f64) -> f64 {
        normal_pdf(x, self.mean, self.sd)
    }

    /// P(X <= x).
    pub fn cdf(&self, x: f64) -> f64 {
        normal_cdf(x, self.mean, self.sd)
    }

    /// P(X > x), accurate in the upper tail.
    pub fn sf(&self, x: f64) -> f64 {
        std_normal_cdf(-self.z_score(x))
    }

    /// How many standard deviations x is above the mean.
    pub fn z_score(&self, x: f64) -> f64 {
        (x - self.mean) / self.sd
    }

    /// The fused estimate of two independent readings of the same quantity;
    /// see [`fuse_with_sds`].
    pub fn fuse(&self, other: &Normal) -> Normal {
        fuse_with_variances(self.mean, self.variance(), other.mean, other.variance())
    }
}

impl std::ops::Add for Normal {
    type Output = Normal;
    /// X + Y for independent X, Y: N(mx + my, sx^2 + sy^2).
    fn add(self, o: Normal) -> Normal {
        Normal {
            mean: self.mean + o.mean,
            sd: self.sd.hypot(o.sd),
        }
    }
}

impl std::ops::Sub for Normal {
    type Output = Normal;
    /// X - Y for independent X, Y: N(mx - my, sx^2 + sy^2) (variances add).
    fn sub(self, o: Normal) -> Normal {
        Normal {
            mean: self.mean - o.mean,
            sd: self.sd.hypot(o.sd),
        }
    }
}

/// Fuses two Gaussian readings given by their **variances** `var1`, `var2`:
/// mean = (mu1 var2 + mu2 var1) / (var1 + var2), variance = var1 var2 / (var1 + var2).
/// The result is a [`Normal`], so its spread is a standard deviation again.
///
/// The more certain reading weighs more; the fused variance is below both.
pub fn fuse_with_variances(mu1: f64, var1: f64, mu2: f64, var2: f64) -> Normal {
    let sum = var1 + var2;
    Normal {
        mean: (mu1 * var2 + mu2 * var1) / sum,
        sd: (var1 * var2 / sum).sqrt(),
    }
}

/// Fuses two Gaussian readings given by their **standard deviations** `sd1`,
/// `sd2` (squared, then as [`fuse_with_variances`]).
pub fn fuse_with_sds(mu1: f64, sd1: f64, mu2: f64, sd2: f64) -> Normal {
    fuse_with_variances(mu1, sd1 * sd1, mu2, sd2 * sd2)
}

/// Bayes' rule for a hypothesis H and evidence E:
/// P(H|E) = P(E|H) P(H) / (P(E|H) P(H) + P(E|not H) (1 - P(H))).
///
/// When the evidence is impossible under both (a zero denominator) there is
/// nothing to learn and the prior is returned.
pub fn posterior(prior: f64, p_e_given_h: f64, p_e_given_not_h: f64) -> f64 {
    let num = p_e_given_h * prior;
    let den = num + p_e_given_not_h * (1.0 - prior);
    if den > 0.0 {
        num / den
    } else {
        prior
    }
}

/// Log-odds l = ln(p / (1 - p)) of a probability.
pub fn log_odds(p: f64) -> f64 {
    crate::engine::fixed::logit(p)
}

/// Probability p = 1 - 1 / (1 + exp(l)) of a log-odds value.
pub fn from_log_odds(l: f64) -> f64 {
    crate::engine::fixed::sigmoid(l)
}

/// One Bayes update of a cell's occupancy from the forward model of a
/// measurement z: P(m^O | z) from P(m^O) = `prior_cell`, P(z | m^O) and
/// P(z | m^E). It is [`posterior`] with H = "the cell is occupied".
pub fn update_cell(prior_cell: f64, p_z_given_occ: f64, p_z_given_empty: f64) -> f64 {
    posterior(prior_cell, p_z_given_occ, p_z_given_empty)
}

/// The binary Bayes filter in log-odds: l_t = l_{t-1} + logit(P(m|z_t)) - logit(p0),
/// where `p_occ_given_z` is the inverse sensor model P(m^O | z_t) and `p0`
/// the prior every cell started from. This is what the mapper sums.
pub fn update_log_odds(l_prev: f64, p_occ_given_z: f64, p0: f64) -> f64 {
    l_prev + log_odds(p_occ_given_z) - log_odds(p0)
}

/// The same update in the "direct ratio" form:
/// P(m | z_1..t) = [1 + (1 - p_z)/p_z * (1 - p_prev)/p_prev * p0/(1 - p0)]^-1,
/// with `p_z` = P(m^O | z_t) (inverse sensor model), `p_prev` = P(m | z_1..t-1)
/// and `p0` the prior. It equals `from_log_odds(update_log_odds(...))`.
pub fn direct_ratio_update(p_prev: f64, p_z: f64, p0: f64) -> f64 {
    1.0 / (1.0 + (1.0 - p_z) / p_z * (1.0 - p_prev) / p_prev * p0 / (1.0 - p0))
}
