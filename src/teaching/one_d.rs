// Long: the model, its pictures and its CSV are one worked example, read top to bottom.
//! The 1-D teaching case: a range sensor at 0 looks along a line at one
//! obstacle at distance `x`; the line from 0 to `d` is cut into cells of size
//! `c`; the sensor reads z ~ N(x, σ). After each reading every cell's P(m^O)
//! is updated with Bayes' rule, and a picture of the step is drawn.
//!
//! # The forward model
//!
//! P(z | m_i^O), "the probability of reading z if the obstacle is in cell i",
//! is the Gaussian of the measurement integrated over the cell,
//!
//! ```text
//! mass_i(z) = P(a_i <= u <= b_i),  u ~ N(z, σ)      (cell i is [a_i, b_i))
//! ```
//!
//! which is also, up to the factor c, the density of reading z when the
//! obstacle lies anywhere in the cell. It is normalised by the most any
//! window of one cell width can hold, `P(|u - z| <= c/2)`, so that the cell a
//! reading falls in the middle of gets g = 1 whatever σ/c is (a wide sensor
//! would otherwise never push any cell above 1/2):
//!
//! ```text
//! g_i(z)         = mass_i(z) / P(|u - z| <= c/2)              in [0, 1]
//! P(z | m_i^O)   = ε + (1 - 2ε) g_i(z)                         ε = MODEL_FLOOR
//! P(z | m_i^E)   = 1 - P(z | m_i^O)                            (its complement)
//! P(m_i^O | z)   = P(z|m_i^O) P(m_i^O) / (P(z|m_i^O) P(m_i^O) + P(z|m_i^E) (1 - P(m_i^O)))
//! ```
//!
//! The floor ε keeps every likelihood inside (0, 1), so no single reading
//! makes a cell certain and the filter can still change its mind. A cell the
//! reading is far from gets P(z|m^O) = ε and drops; the cells around z rise.
//! This toy has no occlusion and no free-space model: cells beyond the
//! obstacle fall like those before it (the laser inverse sensor model of the
//! mapper does treat them differently).
//!
//! The cells are `ceil(d / c)` cells of size c from 0, so the last one may
//! reach a little beyond d.
//!
//! # Warnings
//!
//! Parameters that make a useless picture give a warning (also returned in
//! [`OneD::warnings`]): σ < d / [`SIGMA_WARN_RATIO`] (the bell is about a
//! pixel wide), σ > d (the bell is flat over the whole line), c < d /
//! [`CELL_WARN_RATIO`] (sub-pixel cells), or more cells than the plot has
//! pixel columns.

use crate::error::{Error, Result};
use crate::render::plot::{self, Plot, Series, SeriesKind};
use crate::teaching::prob;
use image::Rgb;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::path::{Path, PathBuf};

/// Likelihood floor ε of the forward model (see the module docs).
pub const MODEL_FLOOR: f64 = 0.05;
/// Warn when σ < d / this.
pub const SIGMA_WARN_RATIO: f64 = 500.0;
/// Warn when c < d / this.
pub const CELL_WARN_RATIO: f64 = 1000.0;
/// At most this many samples (one picture each).
pub const MAX_SAMPLES: u32 = 100;
/// At most this many cells.
pub const MAX_CELLS: usize = 100_000;
/// At most this many CSV rows (samples x cells).
pub const MAX_ROWS: usize = 2_000_000;
/// Default output folder of `occmap one-d`.
pub const DEFAULT_OUT_DIR: &str = "occmap-out/one-d";

/// The set-up; every field is a flag of `occmap one-d`.
#[derive(Clone, Debug, PartialEq)]
pub struct OneDParams {
    /// Distance x of the obstacle from the sensor (m), in [0, length].
    pub obstacle: f64,
    /// Standard deviation σ of a reading (m), > 0.
    pub sigma: f64,
    /// Cell size c (m), in (0, length].
    pub cell: f64,
    /// Covered length d (m), > 0.
    pub length: f64,
    /// Number of readings n, in [1, MAX_SAMPLES].
    pub samples: u32,
    /// Seeds the readings: same seed, same readings.
    pub seed: u64,
    /// P(m^O) of every cell before the first reading, in (0, 1).
    pub prior: f64,
}

impl Default for OneDParams {
    fn default() -> Self {
        OneDParams {
            obstacle: 5.0,
            sigma: 0.3,
            cell: 0.1,
            length: 10.0,
            samples: 8,
            seed: 1,
            prior: 0.5,
        }
    }
}

fn invalid(field: &'static str, reason: String) -> Error {
    Error::Config { field, reason }
}

fn finite_positive(v: f64, field: &'static str) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("{v} must be a finite number > 0")))
    }
}

impl OneDParams {
    /// Number of cells, ceil(d / c). The tiny slack keeps 10 / 0.1 at 100
    /// cells although 10 / 0.1 is 100.00000000000001 in floating point.
    pub fn cell_count(&self) -> usize {
        ((self.length / self.cell) - 1e-9).ceil().max(1.0) as usize
    }

    /// Checks every field; the error names the flag and the allowed range.
    pub fn validate(&self) -> Result<()> {
        finite_positive(self.length, "length")?;
        finite_positive(self.sigma, "sigma")?;
        finite_positive(self.cell, "cell")?;
        if self.cell > self.length {
            return Err(invalid(
                "cell",
                format!(
                    "{} m is larger than the length {} m",
                    self.cell, self.length
                ),
            ));
        }
        if !(self.obstacle.is_finite() && (0.0..=self.length).contains(&self.obstacle)) {
            return Err(invalid(
                "obstacle",
                format!(
                    "{} m is not in [0, length = {} m]",
                    self.obstacle, self.length
                ),
            ));
        }
        if !(1..=MAX_SAMPLES).contains(&self.samples) {
            return Err(invalid(
                "samples",
                format!("{} is not in [1, {MAX_SAMPLES}]", self.samples),
            ));
        }
        if !(self.prior.is_finite() && self.prior > 0.0 && self.prior < 1.0) {
            return Err(invalid("prior", format!("{} is not in (0, 1)", self.prior)));
        }
        // Compare in floating point first: d / c may not fit usize.
        let cells = self.length / self.cell;
        if cells > MAX_CELLS as f64 {
            return Err(invalid(
                "cell",
                format!(
                    "{} m over {} m gives {cells:.0} cells, more than {MAX_CELLS}",
                    self.cell, self.length
                ),
            ));
        }
        let rows = self.cell_count() * self.samples as usize;
        if rows > MAX_ROWS {
            return Err(invalid(
                "samples",
                format!(
                    "{} samples x {} cells is {rows} rows of output, more than {MAX_ROWS}",
                    self.samples,
                    self.cell_count()
                ),
            ));
        }
        Ok(())
    }

    /// What makes the picture useless (see the module docs); empty if nothing.
    pub fn warnings(&self, plot_columns: u32) -> Vec<String> {
        let (d, s, c) = (self.length, self.sigma, self.cell);
        let mut w = Vec::new();
        if s < d / SIGMA_WARN_RATIO {
            w.push(format!(
                "sigma {s} m is below length/{SIGMA_WARN_RATIO} = {} m: the forward model is \
                 about a pixel wide in the pictures",
                d / SIGMA_WARN_RATIO
            ));
        }
        if s > d {
            w.push(format!(
                "sigma {s} m is above the length {d} m: the forward model is nearly flat and \
                 the readings often fall outside the picture"
            ));
        }
        if c < d / CELL_WARN_RATIO {
            w.push(format!(
                "cell {c} m is below length/{CELL_WARN_RATIO} = {} m: cells are far below a pixel",
                d / CELL_WARN_RATIO
            ));
        }
        let n = self.cell_count();
        if n > plot_columns as usize {
            w.push(format!(
                "{n} cells are more than the {plot_columns} pixel columns of the plot: \
                 neighbouring cells share a pixel"
            ));
        }
        w
    }

    /// Cell i covers [i c, (i + 1) c).
    pub fn cell_edges(&self, i: usize) -> (f64, f64) {
        (i as f64 * self.cell, (i + 1) as f64 * self.cell)
    }

    /// Centres of the cells along the line (metres).
    pub fn cell_centres(&self) -> Vec<f64> {
        (0..self.cell_count())
            .map(|i| (i as f64 + 0.5) * self.cell)
            .collect()
    }
}

/// P(z | m_i^O) for every cell, as in the module docs. P(z | m_i^E) is one
/// minus each value.
pub fn forward_model(params: &OneDParams, z: f64) -> Vec<f64> {
    let (s, c) = (params.sigma, params.cell);
    let best = prob::normal_interval(z - c / 2.0, z + c / 2.0, z, s);
    (0..params.cell_count())
        .map(|i| {
            let (a, b) = params.cell_edges(i);
            let g = if best > 0.0 {
                (prob::normal_interval(a, b, z, s) / best).clamp(0.0, 1.0)
            } else {
                0.0
            };
            MODEL_FLOOR + (1.0 - 2.0 * MODEL_FLOOR) * g
        })
        .collect()
}

/// One reading and what it did.
#[derive(Clone, Debug, PartialEq)]
pub struct OneDStep {
    /// The reading z (m).
    pub z: f64,
    /// P(z | m_i^O) per cell.
    pub p_z_occ: Vec<f64>,
    /// P(m_i^O | z_1..z_k) per cell after this reading.
    pub posterior: Vec<f64>,
}

/// A whole run: the readings and every cell's probabilities after each.
#[derive(Clone, Debug, PartialEq)]
pub struct OneD {
    /// The parameters it ran with.
    pub params: OneDParams,
    /// Cell centres (metres).
    pub centres: Vec<f64>,
    /// The map after each reading.
    pub steps: Vec<OneDStep>,
    /// What was odd about the parameters (a cell wider than σ, ...).
    pub warnings: Vec<String>,
}

/// Draws the readings and runs the Bayes updates (no files).
pub fn simulate(params: &OneDParams) -> Result<OneD> {
    params.validate()?;
    let columns = Plot::new("", "", "").area_width();
    let warnings = params.warnings(columns);
    let noise = Normal::new(params.obstacle, params.sigma)
        .map_err(|e| invalid("sigma", format!("{}: {e}", params.sigma)))?;
    let mut rng = StdRng::seed_from_u64(params.seed);
    let mut belief = vec![params.prior; params.cell_count()];
    let mut steps = Vec::with_capacity(params.samples as usize);
    for _ in 0..params.samples {
        let z = noise.sample(&mut rng);
        let p_z_occ = forward_model(params, z);
        for (p, &q) in belief.iter_mut().zip(&p_z_occ) {
            *p = prob::update_cell(*p, q, 1.0 - q);
        }
        steps.push(OneDStep {
            z,
            p_z_occ,
            posterior: belief.clone(),
        });
    }
    Ok(OneD {
        params: params.clone(),
        centres: params.cell_centres(),
        steps,
        warnings,
    })
}

const GREY: Rgb<u8> = Rgb([150, 150, 150]);
const BLUE: Rgb<u8> = Rgb([31, 90, 180]);
const ORANGE: Rgb<u8> = Rgb([230, 130, 20]);
const RED: Rgb<u8> = Rgb([210, 30, 30]);

impl OneD {
    /// P(m^O) of every cell before step `k` (0-based): the prior for k = 0.
    pub fn before(&self, k: usize) -> Vec<f64> {
        match k.checked_sub(1).and_then(|j| self.steps.get(j)) {
            Some(s) => s.posterior.clone(),
            None => vec![self.params.prior; self.centres.len()],
        }
    }

    /// P(m^O) of every cell after the last reading.
    pub fn final_posterior(&self) -> &[f64] {
        self.steps.last().map_or(&[], |s| &s.posterior)
    }

    /// The cell the obstacle is in.
    pub fn obstacle_cell(&self) -> usize {
        let i = (self.params.obstacle / self.params.cell).floor() as usize;
        i.min(self.centres.len().saturating_sub(1))
    }

    /// Final log-odds of every cell: logit(prior) + sum over readings of
    /// ln(P(z|m^O) / P(z|m^E)). Unlike the probabilities, these do not round
    /// to exactly 1 for several cells, so they rank cells the belief cannot.
    pub fn final_log_odds(&self) -> Vec<f64> {
        let mut l = vec![prob::log_odds(self.params.prior); self.centres.len()];
        for s in &self.steps {
            for (li, &q) in l.iter_mut().zip(&s.p_z_occ) {
                *li += (q / (1.0 - q)).ln();
            }
        }
        l
    }

    /// The cell with the highest final P(m^O), ranked by [`Self::final_log_odds`]
    /// (the first of equals).
    pub fn peak_cell(&self) -> usize {
        let l = self.final_log_odds();
        (0..l.len()).fold(0, |best, i| if l[i] > l[best] { i } else { best })
    }

    /// The numbers as CSV: one row per step and cell, with a header.
    pub fn csv(&self) -> String {
        let mut out = String::from("step,cell_centre,p_z_given_occ,p_z_given_empty,posterior\n");
        for (k, s) in self.steps.iter().enumerate() {
            for (i, &x) in self.centres.iter().enumerate() {
                let q = s.p_z_occ[i];
                out.push_str(&format!(
                    "{},{x},{q},{},{}\n",
                    k + 1,
                    1.0 - q,
                    s.posterior[i]
                ));
            }
        }
        out
    }

    /// Per-cell values as a staircase over the cell edges, so coarse cells
    /// look like the piecewise-constant belief they are.
    fn staircase(&self, values: &[f64]) -> Vec<[f64; 2]> {
        (0..values.len())
            .flat_map(|i| {
                let (a, b) = self.params.cell_edges(i);
                [[a, values[i]], [b, values[i]]]
            })
            .collect()
    }

    fn plot(&self, title: String) -> Plot {
        let mut p = Plot::new(&title, "distance from the sensor (m)", "probability");
        let right = self
            .params
            .cell_edges(self.centres.len().saturating_sub(1))
            .1;
        p.x_range = [0.0, right.max(self.params.length)];
        p.y_range = [0.0, 1.0];
        p
    }

    fn obstacle_series(&self) -> Series {
        Series {
            label: format!("obstacle x = {} m", self.params.obstacle),
            colour: plot::BLACK,
            kind: SeriesKind::DashedVerticalLines,
            points: vec![[self.params.obstacle, 0.0]],
        }
    }

    /// The picture of step `k` (0-based): belief before and after, the
    /// forward model of the reading, the reading and the obstacle.
    /// A `k` past the last step draws the last one; a run without steps
    /// (only possible when built by hand) gives an empty plot.
    pub fn step_plot(&self, k: usize) -> Plot {
        let k = k.min(self.steps.len().saturating_sub(1));
        let Some(s) = self.steps.get(k) else {
            return self.plot("no readings".into());
        };
        let mut p = self.plot(format!(
            "Step {} of {}: z = {:.3} m",
            k + 1,
            self.steps.len(),
            s.z
        ));
        p.series = vec![
            Series {
                label: "P(m^O) before".into(),
                colour: GREY,
                kind: SeriesKind::Dashed,
                points: self.staircase(&self.before(k)),
            },
            Series {
                label: "P(m^O) after".into(),
                colour: BLUE,
                kind: SeriesKind::Line,
                points: self.staircase(&s.posterior),
            },
            // Dashed and on top: from a prior of 1/2 the first posterior
            // equals P(z|m^O), and both must stay visible.
            Series {
                label: "P(z|m^O)".into(),
                colour: ORANGE,
                kind: SeriesKind::Dashed,
                points: self.staircase(&s.p_z_occ),
            },
            Series {
                label: format!("measurement z = {:.3} m", s.z),
                colour: RED,
                kind: SeriesKind::VerticalLines,
                points: vec![[s.z, 0.0]],
            },
            self.obstacle_series(),
        ];
        p
    }

    /// The picture after the last step: prior, final belief, all readings.
    pub fn final_plot(&self) -> Plot {
        let q = &self.params;
        let mut p = self.plot(format!(
            "After {} readings: σ = {} m, c = {} m",
            self.steps.len(),
            q.sigma,
            q.cell
        ));
        p.series = vec![
            Series {
                label: "P(m^O) prior".into(),
                colour: GREY,
                kind: SeriesKind::Dashed,
                points: self.staircase(&self.before(0)),
            },
            Series {
                label: "P(m^O) final".into(),
                colour: BLUE,
                kind: SeriesKind::Line,
                points: self.staircase(self.final_posterior()),
            },
            Series {
                label: "measurements z".into(),
                colour: RED,
                kind: SeriesKind::VerticalLines,
                points: self.steps.iter().map(|s| [s.z, 0.0]).collect(),
            },
            self.obstacle_series(),
        ];
        p
    }

    /// Writes `step-01.png`..., `final.png` and `one-d.csv` into `dir`
    /// (created if missing), each atomically; returns the paths in that order.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let digits = self.steps.len().to_string().len().max(2);
        let mut files = Vec::new();
        for k in 0..self.steps.len() {
            let path = dir.join(format!("step-{:0digits$}.png", k + 1));
            plot::write_png(&self.step_plot(k).draw(), &path)?;
            files.push(path);
        }
        let path = dir.join("final.png");
        plot::write_png(&self.final_plot().draw(), &path)?;
        files.push(path);
        let path = dir.join("one-d.csv");
        crate::io::write_atomic(&path, self.csv().as_bytes())?;
        files.push(path);
        Ok(files)
    }
}

/// [`simulate`] then [`OneD::write`]: the whole `occmap one-d`.
pub fn run(params: &OneDParams, dir: &Path) -> Result<(OneD, Vec<PathBuf>)> {
    let r = simulate(params)?;
    let files = r.write(dir)?;
    Ok((r, files))
}
