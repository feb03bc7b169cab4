//! World-coordinate queries on a map: what a point is, the first occupied
//! cell along a ray, the cells of a kind or inside a box, and the bounds.
//!
//! Points are metres in the map frame. A 2D map is the plane of layer 0: it
//! ignores the z of points, origins and directions. Points must lie within
//! `MAX_COORD_CELLS` cells of the map origin, as every ray endpoint does.
//!
//! [`Map::cast_ray`] walks cells with the mapper's own traversal (the
//! fixed-point endpoints of [`crate::engine::ray::prepare`] and the integer DDA of
//! [`crate::engine::stages::common::Walk`]), so "the cells a ray crosses" means the
//! same thing when mapping and when querying.

use crate::config::{Dims, SensorModel};
use crate::engine::fixed::{self, FRAC_BITS, MAX_COORD_CELLS};
use crate::engine::key::{cell_center, BrickKey, CellKey};
use crate::engine::ray::{prepare, Prepared, Ray};
use crate::engine::stages::common::Walk;
use crate::error::{Error, Result};
use crate::geometry::ray_in_box;
use crate::map::brick_walk::{Segment, Stop};
use crate::map::ray_cells::{slot_of, RayCells, Stops};
use crate::map::{CellState, Map};
use glam::DVec3;

impl CellState {
    /// `unknown`, `free` or `occupied`: the names `occmap query` prints.
    pub fn name(self) -> &'static str {
        match self {
            CellState::Unknown => "unknown",
            CellState::Free => "free",
            CellState::Occupied => "occupied",
        }
    }
}

/// What a map holds at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointInfo {
    /// The cell holding the point.
    pub cell: CellKey,
    /// Centre of the cell (metres).
    pub center: [f64; 3],
    /// Unknown, free or occupied.
    pub state: CellState,
    /// Occupancy probability; None when the cell is unknown.
    pub probability: Option<f64>,
}

/// The first occupied cell a ray reaches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// The occupied cell.
    pub cell: CellKey,
    /// Centre of the cell (metres).
    pub center: [f64; 3],
    /// From the ray's origin to the cell's centre (metres; in the plane for a
    /// 2D map), as OctoMap's `castRay` reports its end point.
    pub distance: f64,
    /// Its occupancy probability.
    pub probability: f64,
}

/// The box spanned by the known cells: min and max corners in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Min corner (metres).
    pub min: [f64; 3],
    /// Max corner (metres).
    pub max: [f64; 3],
}

/// The min and max brick keys of a map.
pub(crate) type BrickBox = ([i64; 3], [i64; 3]);

/// What the rays of one batch share (see `Map::ray_setup`).
struct RaySetup<'a> {
    bricks: Option<([i64; 3], [i64; 3])>,
    config: crate::config::MapConfig,
    l_occupied: i32,
    /// The states as bits, when the caller made them.
    cells: Option<&'a RayCells>,
}

/// What one ray of a batch met ([`Map::cast_rays`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayCast {
    /// The cell that ended it: an occupied one, or an unknown one (NaN
    /// probability) where unknown cells stop rays; None when none did.
    pub hit: Option<RayHit>,
    /// The cells its walk visited, the last included: the lookups a
    /// cell-by-cell walk makes (0 for a ray that meets no brick).
    pub cells: u64,
}

fn invalid(what: &'static str, reason: String) -> Error {
    Error::Invalid { what, reason }
}

impl Map {
    /// The cell holding world point `p` (a 2D map: its layer-0 cell).
    pub fn cell_at_point(&self, p: [f64; 3]) -> Result<CellKey> {
        let r = self.config.resolution;
        let limit = MAX_COORD_CELLS as f64;
        let planar = self.config.dims == Dims::Two;
        let mut cell = [0i32; 3];
        for a in 0..3 {
            if a == 2 && planar {
                break;
            }
            let c = (p[a] / r).floor();
            if !(c.is_finite() && c.abs() < limit) {
                return Err(invalid(
                    "point",
                    format!(
                        "{p:?} must be finite and within {MAX_COORD_CELLS} cells ({} m) of the map origin",
                        limit * r
                    ),
                ));
            }
            cell[a] = c as i32;
        }
        Ok(cell)
    }

    /// State, probability and cell of the world point `p`.
    pub fn query_point(&self, p: [f64; 3]) -> Result<PointInfo> {
        let cell = self.cell_at_point(p)?;
        Ok(PointInfo {
            cell,
            center: self.center_of(cell),
            state: self.state(cell),
            probability: self.probability(cell),
        })
    }

    /// Centre of a cell in metres (a 2D map's cells are centred at z = resolution / 2).
    pub fn center_of(&self, cell: CellKey) -> [f64; 3] {
        cell_center(cell, self.config.resolution)
    }

    /// The first occupied cell along the ray from `origin` in `direction`,
    /// or None when there is none within `max_range` metres. The cell of the
    /// origin counts, and so does the cell where `max_range` ends; unknown
    /// cells are passed through. Without `max_range` the ray runs to the
    /// edge of the map's bricks (nothing beyond them is known).
    pub fn cast_ray(
        &self,
        origin: [f64; 3],
        direction: [f64; 3],
        max_range: Option<f64>,
    ) -> Result<Option<RayHit>> {
        let cast = self.cast_ray_within(&self.ray_setup(), origin, direction, max_range, false);
        cast.map(|c| c.hit)
    }

    /// [`Map::cast_ray`] of many rays at once (in parallel), each ray's own
    /// result. With `stop_at_unknown` (OctoMap's `castRay` with
    /// `ignoreUnknownCells` false) a ray also ends at the first unknown
    /// cell it reaches, which it returns with a NaN probability.
    pub fn cast_rays(
        &self,
        rays: &[([f64; 3], [f64; 3])],
        max_range: Option<f64>,
        stop_at_unknown: bool,
    ) -> Vec<Result<RayCast>> {
        self.cast_rays_with(&self.ray_setup(), rays, max_range, stop_at_unknown)
    }

    /// [`Map::cast_rays`] through `cells`, the map's [`Map::ray_cells`]:
    /// the same results, from a copy of the map a sixteenth its size, which
    /// the walks read from the caches rather than memory, crossing bricks
    /// where no cell can end a ray in one step rather than cell by cell.
    pub fn cast_rays_in(
        &self,
        cells: &RayCells,
        rays: &[([f64; 3], [f64; 3])],
        max_range: Option<f64>,
        stop_at_unknown: bool,
    ) -> Vec<Result<RayCast>> {
        let setup = RaySetup {
            cells: cells.fits(self).then_some(cells),
            ..self.ray_setup()
        };
        self.cast_rays_with(&setup, rays, max_range, stop_at_unknown)
    }

    fn cast_rays_with(
        &self,
        setup: &RaySetup,
        rays: &[([f64; 3], [f64; 3])],
        max_range: Option<f64>,
        stop_at_unknown: bool,
    ) -> Vec<Result<RayCast>> {
        use rayon::prelude::*;
        rays.par_iter()
            .with_min_len(256)
            .map(|&(o, d)| self.cast_ray_within(setup, o, d, max_range, stop_at_unknown))
            .collect()
    }

    /// What every ray of a batch shares: the bricks' box, the walk's
    /// configuration and the occupancy threshold (worked out from the
    /// probabilities, which costs more than a short walk).
    fn ray_setup(&self) -> RaySetup<'static> {
        RaySetup {
            bricks: self.brick_box(),
            // The mapper's fixed-point endpoints (and its 2D layer), uncut.
            config: crate::config::MapConfig {
                min_range: 0.0,
                max_range: f64::INFINITY,
                model: SensorModel::Constant,
                ..self.config.clone()
            },
            l_occupied: self.config.fixed().l_occupied,
            cells: None,
        }
    }

    fn cast_ray_within(
        &self,
        setup: &RaySetup,
        origin: [f64; 3],
        direction: [f64; 3],
        max_range: Option<f64>,
        stop_at_unknown: bool,
    ) -> Result<RayCast> {
        let planar = self.config.dims == Dims::Two;
        let flat = |v: [f64; 3]| {
            let mut v = DVec3::from_array(v);
            if planar {
                v.z = 0.0;
            }
            v
        };
        let Some((o, d, length)) = self.ray_segment(setup.bricks, origin, direction, max_range)?
        else {
            return Ok(RayCast {
                hit: None,
                cells: 0,
            });
        };
        let ray = match prepare(&Ray::miss(o, o + d * length), &setup.config, 0)? {
            Prepared::Ray(r) => r,
            Prepared::TooShort => unreachable!("min_range is 0"),
        };
        let (stop, cells) = match setup.cells {
            Some(cells) => {
                let segment = Segment::new(ray.origin, ray.end, self.shape);
                let stop = segment.first_stop(cells, &self.index, Stops::new(stop_at_unknown));
                // The map's own cell (a read from memory) for its
                // probability only where it is known.
                let value = |s: &Stop| match (s.occupied, slot_of(s.entry)) {
                    (true, Some(slot)) => self.cells[slot * self.shape.cells_per_brick() + s.index],
                    _ => fixed::UNKNOWN,
                };
                // A walk's steps move one cell along one axis, in one
                // direction per axis.
                let last = stop.map_or(ray.end.map(|v| v >> FRAC_BITS), |s| s.cell);
                let start = ray.origin.map(|v| v >> FRAC_BITS);
                let walked = (0..3)
                    .map(|a| last[a].abs_diff(start[a]) as u64)
                    .sum::<u64>();
                (stop.map(|s| (s.cell, value(&s))), walked + 1)
            }
            None => {
                let mut walk = Walk::start(ray.origin, ray.end, [FRAC_BITS; 3]);
                self.first_stop(setup, &mut walk, stop_at_unknown)
            }
        };
        let hit = stop.map(|(cell, value)| {
            let center = self.center_of(cell);
            RayHit {
                cell,
                center,
                distance: (flat(center) - o).length(),
                probability: match value {
                    fixed::UNKNOWN => f64::NAN,
                    v => fixed::probability(v),
                },
            }
        });
        Ok(RayCast { hit, cells })
    }

    /// The first cell of `walk` that ends it (an occupied one or, with
    /// `stop_at_unknown`, an unknown one) with its value, and the cells
    /// walked. Reads the map's cells one by one: the reference the brick
    /// walk ([`Segment::first_stop`]) agrees with.
    fn first_stop(
        &self,
        setup: &RaySetup,
        walk: &mut Walk,
        stop_at_unknown: bool,
    ) -> (Option<(CellKey, i32)>, u64) {
        let shape = self.shape;
        let per_brick = shape.cells_per_brick();
        // The brick's slot is looked up when the walk enters it, not at
        // every cell.
        let mut brick: Option<(BrickKey, Option<usize>)> = None;
        let mut walked = 0;
        loop {
            walked += 1;
            let c = walk.cell();
            let key = shape.brick_of(c);
            let slot = match brick {
                Some((k, slot)) if k == key => slot,
                _ => {
                    let slot = self.index.get(&key).map(|s| s as usize);
                    brick = Some((key, slot));
                    slot
                }
            };
            let v = slot.map_or(fixed::UNKNOWN, |s| {
                self.cells[s * per_brick + shape.index_in_brick(c)]
            });
            if (v != fixed::UNKNOWN && v > setup.l_occupied)
                || (v == fixed::UNKNOWN && stop_at_unknown)
            {
                return (Some((c, v)), walked);
            }
            if walk.done() {
                return (None, walked);
            }
            walk.step();
        }
    }

    /// The segment a ray's walk covers on a map whose bricks span `bricks`
    /// (this map's, or a larger one's this map is a part of): its start, unit
    /// direction and length (z dropped in 2D); None when it meets no brick.
    /// The walk visits only cells within one cell of it.
    pub(crate) fn ray_segment(
        &self,
        bricks: Option<BrickBox>,
        origin: [f64; 3],
        direction: [f64; 3],
        max_range: Option<f64>,
    ) -> Result<Option<(DVec3, DVec3, f64)>> {
        let planar = self.config.dims == Dims::Two;
        let flat = |v: [f64; 3]| {
            let mut v = DVec3::from_array(v);
            if planar {
                v.z = 0.0;
            }
            v
        };
        self.cell_at_point(origin)?;
        let (o, d) = (flat(origin), flat(direction));
        if !(d.is_finite() && d.length() > 0.0) {
            return Err(invalid(
                "ray direction",
                format!(
                    "{direction:?} must be finite and not zero{}",
                    if planar { " in the plane (x, y)" } else { "" }
                ),
            ));
        }
        if let Some(r) = max_range {
            if !(r.is_finite() && r > 0.0) {
                return Err(invalid("max_range", format!("{r} must be finite and > 0")));
            }
        }
        let d = d.normalize();
        // Past the bricks every cell is unknown: the walk can stop where the
        // ray leaves them.
        let Some(exit) = bricks.and_then(|b| self.brick_exit(b, o, d)) else {
            return Ok(None);
        };
        let length = max_range.map_or(exit, |r| r.min(exit));
        Ok(Some((o, d, length)))
    }

    /// [`Map::cast_ray`] on this map as a part (some tiles) of a larger map
    /// whose bricks span `bricks`: the larger map's answer when this part
    /// holds every brick of it within one cell of the ray's
    /// [`Map::ray_segment`] (the walk's length, and so its cells, depends on
    /// the larger map's bricks).
    pub(crate) fn cast_ray_part(
        &self,
        bricks: Option<BrickBox>,
        origin: [f64; 3],
        direction: [f64; 3],
        max_range: Option<f64>,
    ) -> Result<Option<RayHit>> {
        let setup = RaySetup {
            bricks,
            ..self.ray_setup()
        };
        let cast = self.cast_ray_within(&setup, origin, direction, max_range, false);
        cast.map(|c| c.hit)
    }

    /// Distance along the ray `o + t d` (`d` a unit vector) at which it
    /// leaves the box of the map's bricks; None when it never meets it or
    /// the map is empty. A walk that starts outside the box still starts at
    /// `o`: its cells are the mapper's.
    fn brick_exit(&self, (lo, hi): ([i64; 3], [i64; 3]), o: DVec3, d: DVec3) -> Option<f64> {
        let r = self.config.resolution;
        let edge = |a: usize| self.shape.edge(a) as f64 * r;
        let min = DVec3::from_array([0, 1, 2].map(|a| lo[a] as f64 * edge(a)));
        let max = DVec3::from_array([0, 1, 2].map(|a| (hi[a] + 1) as f64 * edge(a)));
        let planar = self.config.dims == Dims::Two;
        // A hair past the edge, so the last cell inside is walked.
        ray_in_box(o, d, (min, max), planar, f64::INFINITY).map(|(_, t1)| t1 + 0.5 * r)
    }

    /// The min and max brick keys of the map; None when it has no bricks.
    pub(crate) fn brick_box(&self) -> Option<BrickBox> {
        let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
        for k in self.index().keys() {
            for a in 0..3 {
                lo[a] = lo[a].min(k[a] as i64);
                hi[a] = hi[a].max(k[a] as i64);
            }
        }
        (lo[0] <= hi[0]).then_some((lo, hi))
    }

    /// Every occupied cell with its raw log-odds, in slot order.
    pub fn occupied_cells(&self) -> impl Iterator<Item = (CellKey, i32)> + '_ {
        let l_occ = self.config.fixed().l_occupied;
        self.known_cells().filter(move |(_, v)| *v > l_occ)
    }

    /// Every free cell with its raw log-odds, in slot order.
    pub fn free_cells(&self) -> impl Iterator<Item = (CellKey, i32)> + '_ {
        let l_occ = self.config.fixed().l_occupied;
        self.known_cells().filter(move |(_, v)| *v <= l_occ)
    }

    /// Every known cell whose cell lies in the box from `min` to `max`
    /// (metres, corners included: the cells of both corner points are in),
    /// reading only the bricks that meet the box.
    pub fn cells_in_box(
        &self,
        min: [f64; 3],
        max: [f64; 3],
    ) -> Result<impl Iterator<Item = (CellKey, i32)> + '_> {
        let (lo, hi) = (self.cell_at_point(min)?, self.cell_at_point(max)?);
        if (0..3).any(|a| lo[a] > hi[a]) {
            return Err(invalid(
                "box",
                format!("min {min:?} must not be above max {max:?} on any axis"),
            ));
        }
        let shape = self.shape;
        let (blo, bhi) = (shape.brick_of(lo), shape.brick_of(hi));
        let inside = move |c: &CellKey, lo: &CellKey, hi: &CellKey| {
            (0..3).all(|a| lo[a] <= c[a] && c[a] <= hi[a])
        };
        Ok(self
            .bricks()
            .filter(move |(k, _)| inside(k, &blo, &bhi))
            .flat_map(move |(key, cells)| {
                cells
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| **v != fixed::UNKNOWN)
                    .map(move |(i, v)| (shape.cell_at(key, i), *v))
            })
            .filter(move |(c, _)| inside(c, &lo, &hi)))
    }

    /// The corners of the box spanned by the known cells; None for an empty map.
    pub fn bounds(&self) -> Option<Bounds> {
        let s = self.summary();
        Some(Bounds {
            min: s.bounds_min?,
            max: s.bounds_max?,
        })
    }
}
