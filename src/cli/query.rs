//! `occmap query`: what a map says at a world point, or where a ray from a
//! point first meets an occupied cell.

use super::output::print_json;
use clap::Args;
use occmap::text::num;
use occmap::{Dims, Error, Map, RayHit, Result};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct QueryArgs {
    /// Map file (any format occmap reads).
    pub map: PathBuf,
    /// A world point X,Y,Z in metres (a 2D map ignores Z, which may be left out).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point, allow_hyphen_values = true,
          required_unless_present = "ray", conflicts_with = "ray")]
    pub point: Option<Coords>,
    /// A ray: its origin and its direction (need not be unit length), each X,Y,Z.
    #[arg(long, num_args = 2, value_names = ["OX,OY,OZ", "DX,DY,DZ"],
          value_parser = parse_point, allow_hyphen_values = true)]
    pub ray: Option<Vec<Coords>>,
    /// How far the ray looks (metres); default: to the edge of the map.
    #[arg(long, requires = "ray", allow_negative_numbers = true)]
    pub max_range: Option<f64>,
    /// Print the answer as JSON (keys in the README).
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: QueryArgs) -> Result<i32> {
    let store = a.map.is_dir();
    let map = match (&a.point, store) {
        // A tile store: only the tile that holds the point; for a ray, no
        // tile yet (the map's configuration), then the tiles it crosses.
        (Some(p), true) => occmap::tiles::load_store_at(&a.map, &[p.xyz])?,
        (None, true) => occmap::tiles::load_store_at(&a.map, &[])?,
        _ => occmap::io::read_map(&a.map)?,
    };
    match &a.ray {
        Some(ray) => {
            let (o, d) = (ray[0].xyz(&map)?, ray[1].xyz(&map)?);
            let unit = direction(&map, d, a.max_range)?;
            let hit = match store {
                true => occmap::tiles::cast_ray_in_store(&a.map, o, unit, a.max_range)?.hit,
                false => map.cast_ray(o, unit, a.max_range)?,
            };
            cast(o, d, a.max_range, hit, a.json)
        }
        None => {
            let p = a.point.expect("clap requires --point or --ray");
            point(&map, p.xyz(&map)?, a.json)
        }
    }
}

/// What `--point --json` prints; `occmap view` answers a click with it too.
pub fn point_json(map: &Map, p: [f64; 3]) -> Result<serde_json::Value> {
    let q = map.query_point(p)?;
    Ok(serde_json::json!({
        "point": p,
        "state": q.state.name(),
        "probability": q.probability,
        "cell": q.cell,
        // `centre`, as `compare --json` spells it; `center` is the older key.
        "centre": q.center,
        "center": q.center,
    }))
}

/// What `--ray --json` prints; `occmap view` asks it where a click's ray
/// enters a coarse box.
pub fn ray_json(
    map: &Map,
    o: [f64; 3],
    d: [f64; 3],
    max_range: Option<f64>,
) -> Result<serde_json::Value> {
    let hit = map.cast_ray(o, direction(map, d, max_range)?, max_range)?;
    Ok(hit_json(o, d, max_range, &hit))
}

/// The `--ray --json` answer for the hit found.
fn hit_json(
    o: [f64; 3],
    d: [f64; 3],
    max_range: Option<f64>,
    hit: &Option<RayHit>,
) -> serde_json::Value {
    let mut v = serde_json::json!({
        "origin": o,
        "direction": d,
        "max_range": max_range,
        "hit": hit.is_some(),
    });
    if let Some(h) = &hit {
        v["cell"] = serde_json::json!(h.cell);
        v["centre"] = serde_json::json!(h.center);
        v["center"] = serde_json::json!(h.center);
        v["distance"] = h.distance.into();
        v["probability"] = h.probability.into();
    }
    v
}

fn point(map: &Map, p: [f64; 3], json: bool) -> Result<i32> {
    if json {
        print_json(&point_json(map, p)?);
        return Ok(0);
    }
    let q = map.query_point(p)?;
    let prob = q
        .probability
        .map_or("none (unknown)".to_string(), |v| format!("{v:.4}"));
    println!(
        "{}: probability {prob}, cell {:?}, centre {}",
        q.state.name(),
        q.cell,
        metres(q.center)
    );
    Ok(0)
}

fn cast(
    o: [f64; 3],
    d: [f64; 3],
    max_range: Option<f64>,
    hit: Option<RayHit>,
    json: bool,
) -> Result<i32> {
    if json {
        print_json(&hit_json(o, d, max_range, &hit));
        return Ok(0);
    }
    match hit {
        Some(h) => println!(
            "hit: cell {:?}, centre {}, distance {:.3} m, probability {:.4}",
            h.cell,
            metres(h.center),
            h.distance,
            h.probability
        ),
        None => match max_range {
            Some(r) => println!("no occupied cell within {} m", num(r)),
            None => println!("no occupied cell before the edge of the map"),
        },
    }
    Ok(0)
}

/// The ray's direction `d` scaled so its largest part is ±1 (a direction
/// of 1e200 or 1e-200 is a direction; its length would overflow or vanish),
/// after `--ray`'s direction and `--max-range` are checked.
fn direction(map: &Map, d: [f64; 3], max_range: Option<f64>) -> Result<[f64; 3]> {
    if let Some(r) = max_range.filter(|r| !(r.is_finite() && *r > 0.0)) {
        return Err(Error::Invalid {
            what: "--max-range",
            reason: format!("{} m must be finite and > 0", num(r)),
        });
    }
    let planar = map.config.dims == Dims::Two;
    let used = if planar { &d[..2] } else { &d[..] };
    let big = used.iter().fold(0.0, |a: f64, v| a.max(v.abs()));
    if !(d.iter().all(|v| v.is_finite()) && big > 0.0) {
        return Err(Error::Invalid {
            what: "ray direction",
            reason: format!(
                "({}, {}, {}) must be finite and not zero{}",
                num(d[0]),
                num(d[1]),
                num(d[2]),
                if planar {
                    " in the plane (x, y) of a 2D map"
                } else {
                    ""
                }
            ),
        });
    }
    Ok(d.map(|v| v / big))
}

fn metres(p: [f64; 3]) -> String {
    format!("({:.3}, {:.3}, {:.3}) m", p[0], p[1], p[2])
}

/// Coordinates from the command line: X,Y,Z, or X,Y for a 2D map.
#[derive(Clone, Copy, Debug)]
pub struct Coords {
    xyz: [f64; 3],
    has_z: bool,
}

impl Coords {
    fn xyz(&self, map: &Map) -> Result<[f64; 3]> {
        if !self.has_z && map.config.dims == Dims::Three {
            return Err(Error::Invalid {
                what: "coordinates",
                reason: format!(
                    "{},{} has no Z: a 3D map needs X,Y,Z",
                    self.xyz[0], self.xyz[1]
                ),
            });
        }
        Ok(self.xyz)
    }
}

/// `X,Y,Z` or `X,Y` in metres.
fn parse_point(s: &str) -> std::result::Result<Coords, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if !(2..=3).contains(&parts.len()) {
        return Err(format!("`{s}`: expected X,Y,Z (or X,Y), e.g. 1.5,-2,0"));
    }
    let mut p = [0.0f64; 3];
    for (v, t) in p.iter_mut().zip(&parts) {
        *v = t
            .parse()
            .map_err(|_| format!("`{t}` is not a number (in `{s}`)"))?;
        if !v.is_finite() {
            return Err(format!("`{t}` is not a finite number (in `{s}`)"));
        }
    }
    Ok(Coords {
        xyz: p,
        has_z: parts.len() == 3,
    })
}
