//! `occmap one-d`: the 1-D teaching case.

use super::args::OneDArgs;
use occmap::Result;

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
