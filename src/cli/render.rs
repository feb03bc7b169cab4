//! `occmap render`: a map (any format occmap reads) to PNG.

use super::args::{parse_slice, EstimateArg, StyleArg};
use clap::Args;
use occmap::render::{render_png, RenderOptions, Style};
use occmap::Result;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Map to draw (any format occmap reads: .occ, .bt, .ot).
    pub map: PathBuf,
    /// PNG file to write.
    #[arg(short, long, value_name = "FILE.png")]
    pub output: PathBuf,
    /// Colours of the picture.
    #[arg(long, value_enum, default_value_t = StyleArg::MapServer)]
    pub style: StyleArg,
    /// Horizontal slice of a 3D map at height H (m), e.g. `z=1.2`
    /// [default: layer 0, z from 0 to one cell].
    #[arg(long, value_parser = parse_slice, value_name = "z=H")]
    pub slice: Option<f64>,
    /// Refuse pictures with more pixels than this.
    #[arg(long, value_name = "PIXELS", default_value_t = occmap::render::DEFAULT_MAX_PIXELS)]
    pub max_pixels: u64,
    /// What to draw as each cell's probability.
    #[arg(long, value_enum, default_value_t = EstimateArg::Logodds)]
    pub estimate: EstimateArg,
    /// Beta prior alpha, > 0 (estimates map, mean).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub prior_alpha: f64,
    /// Beta prior beta, > 0 (estimates map, mean).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub prior_beta: f64,
}

pub fn run(a: RenderArgs) -> Result<i32> {
    let m = occmap::io::read_map(&a.map)?;
    let opts = RenderOptions {
        style: match a.style {
            StyleArg::MapServer => Style::MapServer,
            StyleArg::Probability => Style::Probability,
        },
        slice_z: a.slice,
        max_pixels: a.max_pixels,
        estimate: a.estimate.into(),
        prior: occmap::estimate::BetaPrior {
            alpha: a.prior_alpha,
            beta: a.prior_beta,
        },
    };
    let (w, h) = render_png(&m, &opts, &a.output)?;
    println!("wrote {} ({w} x {h} pixels)", a.output.display());
    Ok(0)
}
