//! A comparison as JSON: what `occmap compare --json` prints and Python's
//! `occmap.compare` returns, made in one place so the two never drift.

use crate::map::compare::{class_name, compare, compare_classes, ClassDiff, MapDiff, CLASSES};
use crate::map::Map;
use crate::Result;
use serde_json::{json, Map as Object, Value};

/// The JSON of two maps' comparison: resolution, confusion (first map's
/// class -> second map's class -> cells), agree, known_in_either,
/// agreement (by class), exact, examples; with `exact`, also
/// `exact_cells` (the bit-for-bit counts). Maps of different resolutions
/// are an error.
pub fn compare_json(a: &Map, b: &Map, exact: bool) -> Result<Value> {
    let classes = compare_classes(a, b)?;
    let bits = compare(a, b);
    Ok(to_json(a.config.resolution, &classes, &bits, exact))
}

/// [`compare_json`] of comparisons already made.
pub fn to_json(resolution: f64, classes: &ClassDiff, bits: &MapDiff, exact: bool) -> Value {
    let confusion: Object<String, Value> = CLASSES
        .iter()
        .enumerate()
        .map(|(i, &ca)| {
            let row: Object<String, Value> = CLASSES
                .iter()
                .enumerate()
                .map(|(j, &cb)| (class_name(cb).to_string(), classes.confusion[i][j].into()))
                .collect();
            (class_name(ca).to_string(), row.into())
        })
        .collect();
    let mut v = json!({
        "resolution": resolution,
        "confusion": confusion,
        "agree": classes.agree(),
        "known_in_either": classes.known_in_either(),
        "agreement": classes.agreement(),
        "exact": bits.is_exact(),
        "examples": classes.examples,
    });
    if exact {
        v["exact_cells"] = json!({
            "agree": bits.agree,
            "differ": bits.differ,
            "only_a": bits.only_a,
            "only_b": bits.only_b,
            "agreement": bits.agreement(),
            "examples": bits.examples,
        });
    }
    v
}
