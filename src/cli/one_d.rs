//! `occmap one-d`: the 1-D teaching case.

use clap::Args;
use occmap::Result;
use std::path::PathBuf;

/// `occmap one-d`: warnings go to stderr before anything is written.
pub fn run(a: OneDArgs) -> Result<i32> {
    let params = occmap::teaching::one_d::OneDParams {
        obstacle: a.obstacle,
        sigma: a.sigma,
        cell: a.cell,
        length: a.length,
        samples: a.samples,
        seed: a.seed,
        prior: a.prior,
    };
    let run = occmap::teaching::one_d::simulate(&params)?;
    for w in &run.warnings {
        eprintln!("occmap: warning: {w}");
    }
    let files = run.write(&a.out_dir)?;
    let zs: Vec<String> = run.steps.iter().map(|s| format!("{:.3}", s.z)).collect();
    let peak = run.peak_cell();
    println!(
        "one-d: {} cells of {} m; readings z = [{}] m",
        run.centres.len(),
        params.cell,
        zs.join(", ")
    );
    println!(
        "final P(m^O) peaks at cell {peak} (centre {:.3} m, P = {:.4}); the obstacle is in cell {}",
        run.centres[peak],
        run.final_posterior()[peak],
        run.obstacle_cell()
    );
    println!("wrote {} files to {}", files.len(), a.out_dir.display());
    Ok(0)
}

/// Flags of `occmap one-d` (see occmap::teaching::one_d for the model). Numbers may be
/// negative on the command line so that `--sigma -1` reaches the library's
/// check and its message, instead of being taken for a flag.
#[derive(Args, Debug)]
pub struct OneDArgs {
    /// Distance x of the obstacle from the sensor (m), in [0, length].
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub obstacle: f64,
    /// Standard deviation σ of a reading (m), > 0.
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true)]
    pub sigma: f64,
    /// Cell size c (m), in (0, length].
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub cell: f64,
    /// Covered length d (m), > 0.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pub length: f64,
    /// Number of readings (one picture each), 1 to 100.
    #[arg(long, short = 'n', default_value_t = 8)]
    pub samples: u32,
    /// Seeds the readings.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// P(m^O) of every cell before the first reading, in (0, 1).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub prior: f64,
    /// Output folder.
    #[arg(long, default_value = occmap::teaching::one_d::DEFAULT_OUT_DIR)]
    pub out_dir: PathBuf,
}
