// Long: the 2D scene format is one TOML table per section, each checked field by field with its
// location.
//! Scene files: a 2D world and a laser run through it, as readable TOML.
//!
//! ```toml
//! name = "floor"           # optional, default ""
//! seed = 42                # optional, default 0: seeds the range noise
//!
//! [laser]
//! beams = 720              # number of beams, >= 1
//! fov_deg = 360.0          # field of view in (0, 360], centred on the heading
//! range_min = 0.05         # optional, default 0
//! range_max = 30.0         # > range_min; no return reads exactly range_max
//! sigma = 0.01             # optional, default 0: Gaussian range noise (metres)
//!
//! [laser.beam_model]       # optional: the beam mixture of `sim::beam`
//! z_hit = 0.8              # weights, each optional (default 0), >= 0, sum > 0;
//! z_short = 0.1            # normalised to sum 1
//! z_rand = 0.05
//! z_max = 0.05
//! lambda_short = 1.0       # optional, default 1 (1/m), > 0
//!
//! [trajectory]
//! waypoints = [[2.0, 2.0], [40.0, 2.0]]   # polyline (metres), >= 2 points
//! step = 0.25              # one scan every `step` metres; heading = direction of travel
//! speed = 1.0              # optional, default 1 m/s: scan timestamps are distance / speed
//!
//! [sonar]                  # optional: the robot also carries a sonar ring;
//! count = 24               # `occmap map SCENE` then maps the ring's readings
//! radius = 0.25            # (`simulate` still writes the laser's log)
//! opening_deg = 15.0       # full cone angle, (0, 57)
//! range_max = 6.0          # no echo in the cone reads range_max
//! sigma = 0.02             # optional, default 0: range noise
//!
//! [[wall]]                 # a thin wall (line segment); repeat the table for more
//! from = [0.0, 0.0]
//! to = [48.0, 0.0]
//!
//! [[polygon]]              # a closed outline (box, pillar), >= 3 points
//! points = [[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]]
//!
//! [[circle]]               # a round pillar
//! center = [10.0, 10.0]
//! radius = 0.3
//! ```
//!
//! Every problem (TOML syntax, a missing or unknown key, a wrong type, a value
//! out of range, a non-finite number) is an [`Error::Input`] that names the
//! file, the 1-based line and the field, e.g. `circle[2].radius`.

use super::beam::{BeamModel, DEFAULT_LAMBDA_SHORT};
use super::raycast::{Circle, Obstacles, Segment};
use super::toml_location::{line_of, toml_error};
use crate::error::{Error, Result};
use serde::Deserialize;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// A parsed and checked scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The scene's name.
    pub name: String,
    /// Seeds the noise, so a scene simulates the same every time.
    pub seed: u64,
    /// The simulated scanner.
    pub laser: Laser,
    /// The path it drives.
    pub trajectory: Trajectory,
    /// Walls and polygon edges as segments, pillars as circles.
    pub obstacles: Obstacles,
    /// The `[sonar]` ring, when the scene has one.
    pub sonar: Option<Sonar>,
    /// The file it came from (for messages).
    pub path: PathBuf,
}

/// A simulated sonar ring (see `sensor::SonarRing`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sonar {
    /// The ring's geometry.
    pub ring: crate::sensor::SonarRing,
    /// Range noise (metres).
    pub sigma: f64,
}

/// The simulated scanner.
#[derive(Clone, Debug, PartialEq)]
pub struct Laser {
    /// Beams per scan.
    pub beams: u32,
    /// Field of view (degrees).
    pub fov_deg: f64,
    /// Shortest reading (metres).
    pub range_min: f64,
    /// Longest reading; farther is a no-return (metres).
    pub range_max: f64,
    /// Range noise (metres).
    pub sigma: f64,
    /// The `[laser.beam_model]` mixture; None: plain Gaussian noise as
    /// scenes without the table always had.
    pub beam_model: Option<BeamModel>,
}

impl Laser {
    /// The beam model in effect: the scene's `[laser.beam_model]`, or
    /// [`BeamModel::GAUSSIAN`] without one. (Without one the simulator keeps
    /// its original sampling: Gaussian noise clipped at range_max rather than
    /// truncated; see [`crate::sim::simulate()`].)
    pub fn beam(&self) -> BeamModel {
        self.beam_model.unwrap_or(BeamModel::GAUSSIAN)
    }

    /// Density of reading z on [0, range_max) given the true range (None:
    /// nothing within range_max); see [`BeamModel::pdf`].
    pub fn pdf(&self, z: f64, z_true: Option<f64>) -> f64 {
        self.beam().pdf(z, z_true, self.sigma, self.range_max)
    }

    /// Probability of reading exactly range_max; see [`BeamModel::point_mass`].
    pub fn point_mass(&self, z_true: Option<f64>) -> f64 {
        self.beam().point_mass(z_true)
    }
}

/// The path the scanner drives along.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The corners of the path (metres).
    pub waypoints: Vec<[f64; 2]>,
    /// Distance between scans (metres).
    pub step: f64,
    /// Speed (m/s), for the scans' timestamps.
    pub speed: f64,
}

/// At most this many scans per scene.
pub const MAX_SCANS: usize = 1_000_000;
/// At most this many beams over all scans of a scene.
pub const MAX_RAYS: usize = 50_000_000;

impl Trajectory {
    /// Length of the waypoint polyline in metres.
    pub fn length(&self) -> f64 {
        self.waypoints.windows(2).map(|w| dist(w[0], w[1])).sum()
    }
}

pub(crate) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

// The file as written. `Spanned` keeps each value's byte range so that checks
// made after deserializing can still name the line.
type Point = Spanned<[f64; 2]>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    #[serde(default)]
    name: String,
    #[serde(default)]
    seed: u64,
    laser: RawLaser,
    trajectory: RawTrajectory,
    #[serde(default)]
    wall: Vec<RawWall>,
    #[serde(default)]
    polygon: Vec<RawPolygon>,
    #[serde(default)]
    circle: Vec<RawCircle>,
    sonar: Option<RawSonar>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSonar {
    count: Spanned<u32>,
    radius: Spanned<f64>,
    opening_deg: Spanned<f64>,
    range_max: Spanned<f64>,
    sigma: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLaser {
    beams: Spanned<u32>,
    fov_deg: Spanned<f64>,
    range_min: Option<Spanned<f64>>,
    range_max: Spanned<f64>,
    sigma: Option<Spanned<f64>>,
    beam_model: Option<Spanned<RawBeamModel>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBeamModel {
    z_hit: Option<Spanned<f64>>,
    z_short: Option<Spanned<f64>>,
    z_rand: Option<Spanned<f64>>,
    z_max: Option<Spanned<f64>>,
    lambda_short: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrajectory {
    waypoints: Spanned<Vec<Point>>,
    step: Spanned<f64>,
    speed: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWall {
    from: Point,
    to: Point,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPolygon {
    points: Spanned<Vec<Point>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCircle {
    center: Point,
    radius: Spanned<f64>,
}

impl Scene {
    /// Reads and parses a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = crate::io::read_text(path)?;
        Scene::parse(&text, path)
    }

    /// Parses scene text; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Scene> {
        let raw: RawScene = toml::from_str(text).map_err(|e| toml_error(text, path, &e))?;
        Checker { text, path }.scene(raw)
    }

    /// The bounding box of the obstacles and the trajectory: (min, max) corners.
    pub fn extent(&self) -> ([f64; 2], [f64; 2]) {
        let o = &self.obstacles;
        let points = o
            .segments
            .iter()
            .flat_map(|s| [s.a, s.b])
            .chain(o.circles.iter().flat_map(|c| {
                let [x, y] = c.center;
                [[x - c.radius, y - c.radius], [x + c.radius, y + c.radius]]
            }))
            .chain(self.trajectory.waypoints.iter().copied());
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in points {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        (lo, hi)
    }
}

/// The semantic checks, with the text at hand to turn spans into lines
/// (also used by the 3D scenes of [`super::scene3d`]).
pub(super) struct Checker<'a> {
    pub(super) text: &'a str,
    pub(super) path: &'a Path,
}

impl Checker<'_> {
    pub(super) fn err(
        &self,
        span: Range<usize>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Error {
        Error::input(self.path, line_of(self.text, span.start), field, reason)
    }

    pub(super) fn finite(&self, v: &Spanned<f64>, field: &str) -> Result<f64> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(v.span(), field, format!("{x} is not a finite number")))
        }
    }

    pub(super) fn positive(&self, v: &Spanned<f64>, field: &str) -> Result<f64> {
        let x = self.finite(v, field)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(v.span(), field, format!("{x} must be > 0")))
        }
    }

    fn point(&self, p: &Point, field: &str) -> Result<[f64; 2]> {
        let [x, y] = *p.get_ref();
        if x.is_finite() && y.is_finite() {
            Ok([x, y])
        } else {
            Err(self.err(p.span(), field, format!("[{x}, {y}] is not a finite point")))
        }
    }

    fn scene(&self, raw: RawScene) -> Result<Scene> {
        let laser = self.laser(&raw.laser)?;
        let trajectory = self.trajectory(&raw.trajectory)?;
        // Caps that keep a typo (step = 0.0001) from asking for gigabytes.
        let scans = (trajectory.length() / trajectory.step).floor() + 1.0;
        if scans > MAX_SCANS as f64 {
            let span = raw.trajectory.step.span();
            let reason = format!("gives {scans} scans, more than {MAX_SCANS}");
            return Err(self.err(span, "trajectory.step", reason));
        }
        if scans * laser.beams as f64 > MAX_RAYS as f64 {
            let span = raw.laser.beams.span();
            let reason = format!(
                "{scans} scans x {} beams is more than {MAX_RAYS} rays",
                laser.beams
            );
            return Err(self.err(span, "laser.beams", reason));
        }
        let mut obstacles = Obstacles::default();
        for (i, w) in raw.wall.iter().enumerate() {
            let a = self.point(&w.from, &format!("wall[{i}].from"))?;
            let b = self.point(&w.to, &format!("wall[{i}].to"))?;
            if a == b {
                return Err(self.err(w.to.span(), format!("wall[{i}].to"), "wall has zero length"));
            }
            obstacles.segments.push(Segment { a, b });
        }
        for (i, p) in raw.polygon.iter().enumerate() {
            let field = format!("polygon[{i}].points");
            if p.points.get_ref().len() < 3 {
                return Err(self.err(p.points.span(), field, "a polygon needs at least 3 points"));
            }
            let pts = p
                .points
                .get_ref()
                .iter()
                .enumerate()
                .map(|(j, q)| self.point(q, &format!("{field}[{j}]")))
                .collect::<Result<Vec<_>>>()?;
            // Closed outline: the last point connects back to the first.
            for (j, &a) in pts.iter().enumerate() {
                let b = pts[(j + 1) % pts.len()];
                if a != b {
                    obstacles.segments.push(Segment { a, b });
                }
            }
        }
        for (i, c) in raw.circle.iter().enumerate() {
            let center = self.point(&c.center, &format!("circle[{i}].center"))?;
            let radius = self.positive(&c.radius, &format!("circle[{i}].radius"))?;
            obstacles.circles.push(Circle { center, radius });
        }
        let sonar = match &raw.sonar {
            Some(s) => Some(self.sonar(s)?),
            None => None,
        };
        Ok(Scene {
            name: raw.name,
            seed: raw.seed,
            laser,
            trajectory,
            obstacles,
            sonar,
            path: self.path.to_path_buf(),
        })
    }

    fn sonar(&self, s: &RawSonar) -> Result<Sonar> {
        let count = *s.count.get_ref();
        if !(1..=256).contains(&count) {
            return Err(self.err(
                s.count.span(),
                "sonar.count",
                format!("{count} is not in [1, 256]"),
            ));
        }
        let radius = self.finite(&s.radius, "sonar.radius")?;
        if radius < 0.0 {
            return Err(self.err(
                s.radius.span(),
                "sonar.radius",
                format!("{radius} must be >= 0"),
            ));
        }
        let opening = self.positive(&s.opening_deg, "sonar.opening_deg")?;
        if opening >= 57.0 {
            return Err(self.err(
                s.opening_deg.span(),
                "sonar.opening_deg",
                format!("{opening} must be below 57 degrees (1 rad)"),
            ));
        }
        let range_max = self.positive(&s.range_max, "sonar.range_max")?;
        let sigma = match &s.sigma {
            Some(v) => {
                let x = self.finite(v, "sonar.sigma")?;
                if x < 0.0 {
                    return Err(self.err(v.span(), "sonar.sigma", format!("{x} must be >= 0")));
                }
                x
            }
            None => 0.0,
        };
        Ok(Sonar {
            ring: crate::sensor::SonarRing {
                count: count as usize,
                radius,
                opening: opening.to_radians(),
                range_max,
            },
            sigma,
        })
    }

    fn laser(&self, l: &RawLaser) -> Result<Laser> {
        let beams = *l.beams.get_ref();
        if beams == 0 {
            return Err(self.err(l.beams.span(), "laser.beams", "must be at least 1"));
        }
        let fov_deg = self.finite(&l.fov_deg, "laser.fov_deg")?;
        if !(fov_deg > 0.0 && fov_deg <= 360.0) {
            return Err(self.err(
                l.fov_deg.span(),
                "laser.fov_deg",
                format!("{fov_deg} is not in (0, 360]"),
            ));
        }
        let range_min = match &l.range_min {
            Some(v) => self.finite(v, "laser.range_min")?,
            None => 0.0,
        };
        if range_min < 0.0 {
            let span = l.range_min.as_ref().map_or(0..0, |v| v.span());
            return Err(self.err(span, "laser.range_min", format!("{range_min} must be >= 0")));
        }
        let range_max = self.finite(&l.range_max, "laser.range_max")?;
        if range_max <= range_min {
            return Err(self.err(
                l.range_max.span(),
                "laser.range_max",
                format!("{range_max} must be above range_min ({range_min})"),
            ));
        }
        let sigma = match &l.sigma {
            Some(v) => {
                let s = self.finite(v, "laser.sigma")?;
                if s < 0.0 {
                    return Err(self.err(v.span(), "laser.sigma", format!("{s} must be >= 0")));
                }
                s
            }
            None => 0.0,
        };
        let beam_model = match &l.beam_model {
            Some(b) => Some(self.beam_model("laser", b, sigma, l.sigma.as_ref())?),
            None => None,
        };
        Ok(Laser {
            beams,
            fov_deg,
            range_min,
            range_max,
            sigma,
            beam_model,
        })
    }

    /// The `[SENSOR.beam_model]` table of a sensor with range noise `sigma`.
    pub(super) fn beam_model(
        &self,
        sensor: &str,
        b: &Spanned<RawBeamModel>,
        sigma: f64,
        sigma_raw: Option<&Spanned<f64>>,
    ) -> Result<BeamModel> {
        let raw = b.get_ref();
        let weight = |v: &Option<Spanned<f64>>, name: &str| -> Result<f64> {
            let field = format!("{sensor}.beam_model.{name}");
            match v {
                None => Ok(0.0),
                Some(v) => {
                    let x = self.finite(v, &field)?;
                    if x < 0.0 {
                        Err(self.err(v.span(), field, format!("{x} must be >= 0")))
                    } else {
                        Ok(x)
                    }
                }
            }
        };
        let z_hit = weight(&raw.z_hit, "z_hit")?;
        let z_short = weight(&raw.z_short, "z_short")?;
        let z_rand = weight(&raw.z_rand, "z_rand")?;
        let z_max = weight(&raw.z_max, "z_max")?;
        let lambda_short = match &raw.lambda_short {
            Some(v) => self.positive(v, &format!("{sensor}.beam_model.lambda_short"))?,
            None => DEFAULT_LAMBDA_SHORT,
        };
        let sum = z_hit + z_short + z_rand + z_max;
        if !(sum > 0.0 && sum.is_finite()) {
            return Err(self.err(
                b.span(),
                format!("{sensor}.beam_model"),
                format!("the weights z_hit + z_short + z_rand + z_max sum to {sum}: need > 0"),
            ));
        }
        // The hit component is a Gaussian of width sigma; with sigma = 0 it
        // would be a point mass that the mixture's density cannot describe.
        if z_hit > 0.0 && sigma <= 0.0 {
            let span = sigma_raw.map_or(b.span(), |v| v.span());
            return Err(self.err(
                span,
                format!("{sensor}.sigma"),
                format!("{sigma} must be > 0 when {sensor}.beam_model.z_hit > 0"),
            ));
        }
        BeamModel::new(z_hit, z_short, z_rand, z_max, lambda_short)
            .map_err(|e| self.err(b.span(), format!("{sensor}.beam_model"), e.to_string()))
    }

    fn trajectory(&self, t: &RawTrajectory) -> Result<Trajectory> {
        let raw_points = t.waypoints.get_ref();
        if raw_points.len() < 2 {
            return Err(self.err(
                t.waypoints.span(),
                "trajectory.waypoints",
                "needs at least 2 waypoints",
            ));
        }
        let waypoints = raw_points
            .iter()
            .enumerate()
            .map(|(i, p)| self.point(p, &format!("trajectory.waypoints[{i}]")))
            .collect::<Result<Vec<_>>>()?;
        if waypoints.windows(2).all(|w| w[0] == w[1]) {
            return Err(self.err(
                t.waypoints.span(),
                "trajectory.waypoints",
                "the trajectory has zero length",
            ));
        }
        let step = self.positive(&t.step, "trajectory.step")?;
        let speed = match &t.speed {
            Some(v) => self.positive(v, "trajectory.speed")?,
            None => 1.0,
        };
        Ok(Trajectory {
            waypoints,
            step,
            speed,
        })
    }
}
