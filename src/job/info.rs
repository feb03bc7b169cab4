//! The info job: a map file's facts, as `occmap info` and Python read them.

use crate::error::{Error, Result};
use crate::map::Map;
use crate::numbers::round_to;
use std::path::Path;

/// A map file as `occmap info` reads it: the map, and OctoMap's own facts
/// when the file is a `.bt`.
#[derive(Clone, Debug)]
pub struct MapFile {
    /// The map.
    pub map: Map,
    /// OctoMap's own facts, for a `.bt`.
    pub bt: Option<crate::io::bt::BtInfo>,
}

impl MapFile {
    /// Reads any map format occmap reads (told by content, not name).
    pub fn read(path: &Path) -> Result<MapFile> {
        use crate::io::bt;
        if path.is_dir() {
            return Ok(MapFile {
                map: crate::io::read_map(path)?,
                bt: None,
            });
        }
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        if bt::is_bt(&bytes) {
            let tree = bt::decode_bt(&bytes, path)?;
            let map = tree.to_map(path)?;
            return Ok(MapFile {
                map,
                bt: Some(tree.info),
            });
        }
        Ok(MapFile {
            map: crate::io::read_map(path)?,
            bt: None,
        })
    }

    /// What `occmap info --json` prints (keys in README.md): the map's
    /// summary, or for a `.bt` OctoMap's facts with the summary under `map`.
    pub fn info_json(&self) -> serde_json::Value {
        info_json(Some(&self.map), self.bt.as_ref())
    }
}

/// `occmap info --json` of a map (keys in README.md), with OctoMap's facts
/// first when it came from a `.bt`; numbers rounded to what they mean. No
/// map (a `.bt` too large to expand): `"map": null`.
pub fn info_json(map: Option<&Map>, bt: Option<&crate::io::bt::BtInfo>) -> serde_json::Value {
    let summary = map.map_or(serde_json::Value::Null, |m| summary_json(&m.summary()));
    match bt {
        Some(info) => {
            let mut v = serde_json::to_value(info).unwrap_or_default();
            v["format"] = "bt".into();
            v["map"] = summary;
            for k in ["bounds_min", "bounds_max"] {
                v[k] = rounded(&v[k], 9);
            }
            // Sums of leaf volumes: float noise below a cubic millimetre.
            for k in ["occupied_volume_m3", "free_volume_m3"] {
                v[k] = rounded(&v[k], 6);
            }
            v
        }
        None => summary,
    }
}

/// A map summary as JSON, bounds rounded to a nanometre (float noise off).
pub fn summary_json(s: &crate::map::MapSummary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap_or_default();
    for k in ["bounds_min", "bounds_max"] {
        v[k] = rounded(&v[k], 9);
    }
    v
}

/// Numbers (or arrays of them) rounded to `digits` decimals; anything else as is.
pub fn rounded(v: &serde_json::Value, digits: i32) -> serde_json::Value {
    match v {
        serde_json::Value::Array(a) => a.iter().map(|x| rounded(x, digits)).collect(),
        serde_json::Value::Number(n) => {
            n.as_f64().map_or(v.clone(), |f| round_to(f, digits).into())
        }
        _ => v.clone(),
    }
}
