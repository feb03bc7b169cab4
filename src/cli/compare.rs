//! `occmap compare`: two maps cell by cell, in both directions.

use super::output::print_json;
use clap::Args;
use occmap::job;
use occmap::Result;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct CompareArgs {
    pub a: PathBuf,
    pub b: PathBuf,
    /// Exit with status 1 if any cell differs.
    #[arg(long)]
    pub exact: bool,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: CompareArgs) -> Result<i32> {
    let CompareArgs { a, b, exact, json } = args;
    let ma = occmap::io::read_map(&a)?;
    let mb = occmap::io::read_map(&b)?;
    let d = occmap::compare(&ma, &mb);
    if json {
        print_json(&serde_json::json!({
            "agree": d.agree,
            "differ": d.differ,
            "only_a": d.only_a,
            "only_b": d.only_b,
            "agreement": d.agreement(),
            "exact": d.is_exact(),
        }));
    } else {
        println!(
            "{} cells agree, {} differ, {} only in {}, {} only in {}; {:.6} agree{}",
            job::s_int(d.agree),
            job::s_int(d.differ),
            job::s_int(d.only_a),
            a.display(),
            job::s_int(d.only_b),
            b.display(),
            d.agreement(),
            if ma.config.resolution != mb.config.resolution {
                " (different resolutions: no cell can agree)"
            } else {
                ""
            }
        );
        for (c, x, y) in &d.examples {
            println!("  cell {c:?}: {x:?} vs {y:?}");
        }
    }
    Ok(if exact && !d.is_exact() { 1 } else { 0 })
}
