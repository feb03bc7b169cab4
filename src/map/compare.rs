//! Comparing two maps cell by cell, in both directions: by class
//! (occupied / free / unknown, each map read with its own threshold) for
//! maps from different tools, or bit for bit for maps that must be equal
//! (CPU vs GPU).

use crate::engine::fixed::UNKNOWN;
use crate::engine::key::{cell_center, CellKey};
use crate::map::{CellState, Map};
use crate::{Error, Result};

/// The classes of the confusion matrix, in its row and column order.
pub const CLASSES: [CellState; 3] = [CellState::Occupied, CellState::Free, CellState::Unknown];

/// The name of a class as the CLI and JSON spell it.
pub fn class_name(c: CellState) -> &'static str {
    match c {
        CellState::Occupied => "occupied",
        CellState::Free => "free",
        CellState::Unknown => "unknown",
    }
}

fn class_index(c: CellState) -> usize {
    match c {
        CellState::Occupied => 0,
        CellState::Free => 1,
        CellState::Unknown => 2,
    }
}

/// One cell where two maps disagree, for messages.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CellDifference {
    /// The cell.
    pub cell: CellKey,
    /// Centre of the cell (m).
    pub centre: [f64; 3],
    /// Occupancy probability in each map; None where the map does not know it.
    pub a: Option<f64>,
    /// Its probability in the second map (None: unknown there).
    pub b: Option<f64>,
    /// Its class in the first map.
    pub a_class: &'static str,
    /// Its class in the second map.
    pub b_class: &'static str,
}

fn difference(a: &Map, b: &Map, cell: CellKey) -> CellDifference {
    CellDifference {
        cell,
        centre: cell_center(cell, a.config.resolution),
        a: a.probability(cell),
        b: b.probability(cell),
        a_class: class_name(a.state(cell)),
        b_class: class_name(b.state(cell)),
    }
}

const EXAMPLES: usize = 8;

/// How two maps' classes compare over the cells known in either.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ClassDiff {
    /// `confusion[i][j]`: cells of class `CLASSES[i]` in the first map and
    /// `CLASSES[j]` in the second. Cells unknown in both are not counted.
    pub confusion: [[u64; 3]; 3],
    /// The first few cells whose classes differ.
    pub examples: Vec<CellDifference>,
}

impl ClassDiff {
    /// Cells of the same class in both (occupied or free).
    pub fn agree(&self) -> u64 {
        self.confusion[0][0] + self.confusion[1][1]
    }

    /// Cells known in at least one of the maps.
    pub fn known_in_either(&self) -> u64 {
        self.confusion.iter().flatten().sum()
    }

    /// Share of the cells known in either map whose classes agree (1 for
    /// two empty maps).
    pub fn agreement(&self) -> f64 {
        match self.known_in_either() {
            0 => 1.0,
            n => self.agree() as f64 / n as f64,
        }
    }
}

/// Both maps' resolution, or an error when they differ: cells of different
/// grids are not the same places.
fn same_resolution(a: &Map, b: &Map) -> Result<f64> {
    let (ra, rb) = (a.config.resolution, b.config.resolution);
    // Text headers (.bt, .ot) round the resolution to a few digits.
    if (ra - rb).abs() <= 1e-9 * ra.max(rb) {
        Ok(ra)
    } else {
        Err(Error::Invalid {
            what: "maps to compare",
            reason: format!(
                "the maps have different resolutions ({ra} m and {rb} m): their cells are not the same places"
            ),
        })
    }
}

/// The confusion matrix of two maps of the same resolution, every known
/// cell of each looked up in the other.
pub fn compare_classes(a: &Map, b: &Map) -> Result<ClassDiff> {
    same_resolution(a, b)?;
    let mut d = ClassDiff::default();
    let tally = |d: &mut ClassDiff, c: CellKey, ca: CellState, cb: CellState| {
        d.confusion[class_index(ca)][class_index(cb)] += 1;
        if ca != cb && d.examples.len() < EXAMPLES {
            d.examples.push(difference(a, b, c));
        }
    };
    let (sa, sb) = (a.states(), b.states());
    for (c, va) in a.known_cells() {
        tally(&mut d, c, sa.of(va), sb.of(b.get(c).unwrap_or(UNKNOWN)));
    }
    for (c, vb) in b.known_cells() {
        if a.get(c).is_none() {
            tally(&mut d, c, CellState::Unknown, sb.of(vb));
        }
    }
    Ok(d)
}

/// How two maps differ, cell by cell, in both directions.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct MapDiff {
    /// Cells known in both with the same value.
    pub agree: u64,
    /// Cells known in both with different values.
    pub differ: u64,
    /// Cells known only in the first map.
    pub only_a: u64,
    /// Cells known only in the second map.
    pub only_b: u64,
    /// The first few differing cells, for messages.
    pub examples: Vec<CellDifference>,
}

impl MapDiff {
    /// True when no cell differs and no cell is known in one map only.
    pub fn is_exact(&self) -> bool {
        self.differ == 0 && self.only_a == 0 && self.only_b == 0
    }

    /// Share of the cells known in either map that agree.
    pub fn agreement(&self) -> f64 {
        let total = self.agree + self.differ + self.only_a + self.only_b;
        if total == 0 {
            1.0
        } else {
            self.agree as f64 / total as f64
        }
    }
}

/// Compares two maps cell by cell: every known cell of `a` is looked up in `b`
/// and every known cell of `b` in `a`, so no cell missing and none extra goes
/// unnoticed. Maps of different resolution never agree.
pub fn compare(a: &Map, b: &Map) -> MapDiff {
    let mut d = MapDiff::default();
    let note = |d: &mut MapDiff, c| {
        if d.examples.len() < EXAMPLES {
            d.examples.push(difference(a, b, c));
        }
    };
    let same_grid = a.config.resolution == b.config.resolution;
    for (c, va) in a.known_cells() {
        match b.get(c).filter(|_| same_grid) {
            // Counts take part when both maps keep them.
            Some(vb)
                if vb == va
                    && (a.counts(c).is_none()
                        || b.counts(c).is_none()
                        || a.counts(c) == b.counts(c)) =>
            {
                d.agree += 1
            }
            Some(_) => {
                d.differ += 1;
                note(&mut d, c);
            }
            None => {
                d.only_a += 1;
                note(&mut d, c);
            }
        }
    }
    for (c, _) in b.known_cells() {
        if a.get(c).filter(|_| same_grid).is_none() {
            d.only_b += 1;
            note(&mut d, c);
        }
    }
    d
}
