//! `occmap compare`: two maps cell by cell, in both directions, by class
//! (the default) or bit for bit (`--exact`).

use super::output::print_json;
use clap::Args;
use occmap::text::s_int;
use occmap::text::{class_name, CLASSES};
use occmap::CellDifference;
use occmap::{Dims, Error, Map, Result};
use std::path::{Path, PathBuf};

/// A 2D map compares with a 3D map only when the 3D map holds nothing
/// above or below layer 0, as a 2D map written to .bt or .ot and read back
/// does; otherwise the 2D map's one layer would be set against a building.
fn same_kind(a: &Path, ma: &Map, b: &Path, mb: &Map) -> Result<()> {
    let (flat, solid, solid_path) = match (ma.config.dims, mb.config.dims) {
        (Dims::Two, Dims::Three) => (a, mb, b),
        (Dims::Three, Dims::Two) => (b, ma, a),
        _ => return Ok(()),
    };
    if solid.known_cells().all(|(c, _)| c[2] == 0) {
        return Ok(());
    }
    Err(Error::Invalid {
        what: "maps",
        reason: format!(
            "{} is a 2D map and {} a 3D map with cells above or below layer 0: compare maps of the same kind",
            flat.display(),
            solid_path.display()
        ),
    })
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// First map (any format occmap reads: .occ, .bt, .ot).
    pub a: PathBuf,
    /// Second map, of the same resolution.
    pub b: PathBuf,
    /// Compare the stored log-odds (and counts) bit for bit instead of the
    /// classes, and exit with status 1 if any cell differs.
    #[arg(long)]
    pub exact: bool,
    /// Print the comparison as JSON (keys in README.md: `confusion`,
    /// `agreement`, `agree`, `known_in_either`, `exact`, `examples`, ...).
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: CompareArgs) -> Result<i32> {
    let CompareArgs { a, b, exact, json } = args;
    let ma = occmap::io::read_map(&a)?;
    let mb = occmap::io::read_map(&b)?;
    same_kind(&a, &ma, &b, &mb)?;
    let classes = occmap::compare_classes(&ma, &mb)?;
    let bits = occmap::compare(&ma, &mb);
    if json {
        let v = occmap::text::comparison_json(ma.config.resolution, &classes, &bits, exact);
        print_json(&v);
    } else if exact {
        println!(
            "{} vs {}, bit for bit: {} cells agree, {} differ, {} known only in the first, {} only in the second ({})",
            a.display(),
            b.display(),
            s_int(bits.agree),
            s_int(bits.differ),
            s_int(bits.only_a),
            s_int(bits.only_b),
            if bits.is_exact() { "identical".to_string() } else { percent(bits.agreement()) + " agree" }
        );
        print_examples(&bits.examples);
    } else {
        println!(
            "{} vs {} at {} m: {} of {} cells known in either agree by class ({}){}",
            a.display(),
            b.display(),
            ma.config.resolution,
            s_int(classes.agree()),
            s_int(classes.known_in_either()),
            percent(classes.agreement()),
            if bits.is_exact() {
                "; the maps are identical"
            } else {
                ""
            }
        );
        let head: Vec<String> = CLASSES
            .iter()
            .map(|&c| format!("{:>12}", class_name(c)))
            .collect();
        println!("  {:<22}{}", "first \\ second", head.join(""));
        for (i, &c) in CLASSES.iter().enumerate() {
            let row: Vec<String> = (0..3)
                .map(|j| {
                    if i == 2 && j == 2 {
                        format!("{:>12}", "-")
                    } else {
                        format!("{:>12}", s_int(classes.confusion[i][j]))
                    }
                })
                .collect();
            println!("  {:<22}{}", class_name(c), row.join(""));
        }
        print_examples(&classes.examples);
    }
    Ok(if exact && !bits.is_exact() { 1 } else { 0 })
}

/// 0.99971 -> "99.97 %"; never rounds a difference away to 100 %.
fn percent(share: f64) -> String {
    let p = share * 100.0;
    if share < 1.0 && p >= 99.995 {
        "99.99+ %".into()
    } else {
        format!("{p:.2} %")
    }
}

fn print_examples(examples: &[CellDifference]) {
    if examples.is_empty() {
        return;
    }
    println!("  first differences:");
    let side = |p: Option<f64>, class: &str| match p {
        Some(p) => format!("{class} (p = {p:.3})"),
        None => class.to_string(),
    };
    for e in examples {
        println!(
            "    cell [{}, {}, {}] at ({:.3}, {:.3}, {:.3}) m: {} vs {}",
            e.cell[0],
            e.cell[1],
            e.cell[2],
            e.centre[0],
            e.centre[1],
            e.centre[2],
            side(e.a, e.a_class),
            side(e.b, e.b_class)
        );
    }
}
