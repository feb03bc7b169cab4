// Long: the 3D scene format is one TOML table per section, each checked field by field with its
// location.
//! 3D scene files: solid boxes, upright cylinders and planes, a 6-DoF
//! trajectory, and one 3D sensor (a spinning lidar or a depth camera). The
//! format is in `scenes/README.md`; a file is a 3D scene when it has a
//! `[lidar]` or `[depth_camera]` table ([`is_3d_scene`]).
//!
//! Every problem is an [`Error::Input`] naming the file, the 1-based line and
//! the field, e.g. `box[3].max`.

use super::beam::BeamModel;
use super::scene::{Checker, RawBeamModel, MAX_RAYS, MAX_SCANS};
use super::solid::{Cuboid, Cylinder, Plane, Solids};
use super::toml_location::toml_error;
use crate::error::{Error, Result};
use crate::sensor::{Intrinsics, PinholeCamera, SpinningLidar};
use glam::{DQuat, DVec3, EulerRot};
use serde::Deserialize;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// At most this many readings over all scans of a 3D scene. Higher than a 2D
/// scene's [`MAX_RAYS`]: a 3D scene is simulated a scan at a time
/// ([`Scene3d::for_each_scan`]), never held whole, so the cap only stops a
/// mistyped step from running for days; the city (`scenes/city.toml`,
/// 157 M readings) is well inside it.
pub const MAX_STREAMED_RAYS: usize = 1_000_000_000;

/// The tables that make a scene 3D.
const SENSOR_TABLES: [&str; 2] = ["lidar", "depth_camera"];

/// True when the scene text names a 3D sensor (`[lidar]` or
/// `[depth_camera]`) at its top level. Text that is not TOML is not: the 2D
/// parser then reports the syntax error.
pub fn is_3d_scene(text: &str) -> bool {
    text.parse::<toml::Table>()
        .is_ok_and(|t| SENSOR_TABLES.iter().any(|k| t.contains_key(*k)))
}

/// A parsed and checked 3D scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene3d {
    /// The scene's name.
    pub name: String,
    /// Seeds the noise, so a scene simulates the same every time.
    pub seed: u64,
    /// The simulated sensor.
    pub sensor: Sensor3d,
    /// The path it moves along.
    pub trajectory: Trajectory3d,
    /// What is in the world.
    pub solids: Solids,
    /// The file it came from (for messages).
    pub path: PathBuf,
}

/// The simulated sensor of a 3D scene.
#[derive(Clone, Debug, PartialEq)]
pub enum Sensor3d {
    /// A spinning lidar.
    Lidar(SimLidar),
    /// A depth camera.
    Camera(SimCamera),
}

/// A lidar and its noise: N(0, sigma) on each range, or the beam mixture.
#[derive(Clone, Debug, PartialEq)]
pub struct SimLidar {
    /// The lidar's geometry.
    pub lidar: SpinningLidar,
    /// Range noise (metres).
    pub sigma: f64,
    /// The beam mixture instead of plain Gaussian noise.
    pub beam_model: Option<BeamModel>,
}

/// A depth camera and its noise: N(0, sigma) on each depth, or the beam
/// mixture on depths (a max reading is a 0: no reading).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimCamera {
    /// The camera's geometry.
    pub camera: PinholeCamera,
    /// Depth noise (metres).
    pub sigma: f64,
    /// The beam mixture instead of plain Gaussian noise.
    pub beam_model: Option<BeamModel>,
}

impl Sensor3d {
    /// Readings per scan (lidar beams x steps, camera pixels).
    pub fn rays_per_scan(&self) -> usize {
        match self {
            Sensor3d::Lidar(l) => l.lidar.rays_per_scan(),
            Sensor3d::Camera(c) => c.camera.pixels(),
        }
    }
}

/// A waypoint: a position and, when the file gives one, an orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// Where the sensor is (metres).
    pub position: DVec3,
    /// `None`: level, heading along the direction of travel.
    pub orientation: Option<DQuat>,
}

/// The path the sensor moves along.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory3d {
    /// The corners of the path.
    pub waypoints: Vec<Waypoint>,
    /// One scan every `step` metres along the polyline; `None`: one scan at
    /// each waypoint.
    pub step: Option<f64>,
}

/// The body orientation of yaw (about z), then pitch (about the new y), then
/// roll (about the new x), radians: the usual ZYX convention.
pub fn orientation(yaw: f64, pitch: f64, roll: f64) -> DQuat {
    DQuat::from_euler(EulerRot::ZYX, yaw, pitch, roll)
}

// The file as written (see `scene.rs` for why values are `Spanned`).
type Point3 = Spanned<[f64; 3]>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene3d {
    #[serde(default)]
    name: String,
    #[serde(default)]
    seed: u64,
    lidar: Option<Spanned<RawLidar>>,
    depth_camera: Option<Spanned<RawCamera>>,
    trajectory: RawTrajectory3d,
    #[serde(default, rename = "box")]
    boxes: Vec<RawBox>,
    #[serde(default, rename = "cylinder")]
    cylinders: Vec<RawCylinder>,
    #[serde(default, rename = "plane")]
    planes: Vec<RawPlane>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLidar {
    beams: Option<Spanned<u32>>,
    fov_up_deg: Option<Spanned<f64>>,
    fov_down_deg: Option<Spanned<f64>>,
    elevations_deg: Option<Spanned<Vec<f64>>>,
    azimuth_steps: Spanned<u32>,
    range_min: Option<Spanned<f64>>,
    range_max: Spanned<f64>,
    sigma: Option<Spanned<f64>>,
    beam_model: Option<Spanned<RawBeamModel>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    width: Spanned<u32>,
    height: Spanned<u32>,
    fx: Spanned<f64>,
    fy: Spanned<f64>,
    cx: Spanned<f64>,
    cy: Spanned<f64>,
    depth_scale: Option<Spanned<f64>>,
    range_max: Spanned<f64>,
    sigma: Option<Spanned<f64>>,
    beam_model: Option<Spanned<RawBeamModel>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrajectory3d {
    waypoints: Spanned<Vec<Spanned<Vec<f64>>>>,
    step: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBox {
    min: Point3,
    max: Point3,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCylinder {
    center: Spanned<[f64; 2]>,
    radius: Spanned<f64>,
    /// Bottom and top heights.
    z: Spanned<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlane {
    point: Point3,
    normal: Point3,
}

impl Scene3d {
    /// Reads and parses a 3D scene file.
    pub fn load(path: &Path) -> Result<Scene3d> {
        let text = crate::io::read_text(path)?;
        Scene3d::parse(&text, path)
    }

    /// Parses 3D scene text; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Scene3d> {
        let raw: RawScene3d = toml::from_str(text).map_err(|e| toml_error(text, path, &e))?;
        Checker { text, path }.scene3d(raw)
    }

    /// Number of scans the scene simulates.
    pub fn scan_count(&self) -> usize {
        self.trajectory.poses().len()
    }
}

impl Checker<'_> {
    fn non_negative(&self, v: &Option<Spanned<f64>>, field: &str) -> Result<f64> {
        match v {
            None => Ok(0.0),
            Some(v) => {
                let x = self.finite(v, field)?;
                if x < 0.0 {
                    return Err(self.err(v.span(), field, format!("{x} must be >= 0")));
                }
                Ok(x)
            }
        }
    }

    fn point3(&self, p: &Point3, field: &str) -> Result<DVec3> {
        let v = DVec3::from_array(*p.get_ref());
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(p.span(), field, format!("{v} is not a finite point")))
        }
    }

    /// A sensor constructor's `Error::Config { field: "lidar.x" }` as an
    /// input error at the line of that field (`spans` maps field to span).
    fn sensor_error(&self, e: Error, table: &str, spans: &[(&str, Range<usize>)]) -> Error {
        match e {
            Error::Config { field, reason } => {
                let key = field.rsplit('.').next().unwrap_or(field);
                let span = spans
                    .iter()
                    .find(|(k, _)| *k == key)
                    .map_or(0..0, |(_, s)| s.clone());
                self.err(span, format!("{table}.{key}"), reason)
            }
            e => e,
        }
    }

    fn scene3d(&self, raw: RawScene3d) -> Result<Scene3d> {
        let sensor = match (&raw.lidar, &raw.depth_camera) {
            (Some(l), None) => Sensor3d::Lidar(self.lidar(l)?),
            (None, Some(c)) => Sensor3d::Camera(self.camera(c)?),
            (Some(_), Some(c)) => {
                return Err(self.err(
                    c.span(),
                    "depth_camera",
                    "a scene has one sensor: [lidar] or [depth_camera], not both",
                ))
            }
            (None, None) => {
                return Err(self.err(0..0, "lidar", "a 3D scene needs [lidar] or [depth_camera]"))
            }
        };
        let trajectory = self.trajectory3d(&raw.trajectory)?;
        self.size_caps(&raw, &trajectory, &sensor)?;
        let solids = self.solids(&raw)?;
        Ok(Scene3d {
            name: raw.name,
            seed: raw.seed,
            sensor,
            trajectory,
            solids,
            path: self.path.to_path_buf(),
        })
    }

    /// Refuses a scene of more scans, readings per scan or rays than the
    /// simulator's caps, at the line of the field that sets them.
    fn size_caps(
        &self,
        raw: &RawScene3d,
        trajectory: &Trajectory3d,
        sensor: &Sensor3d,
    ) -> Result<()> {
        let scans = trajectory.scan_count_estimate();
        let step_span = raw
            .trajectory
            .step
            .as_ref()
            .map_or(raw.trajectory.waypoints.span(), |s| s.span());
        if scans > MAX_SCANS as f64 {
            let reason = format!("gives {scans} scans, more than {MAX_SCANS}");
            return Err(self.err(step_span, "trajectory.step", reason));
        }
        let per_scan = sensor.rays_per_scan();
        if per_scan > MAX_RAYS {
            let (span, table) = match (&raw.lidar, &raw.depth_camera) {
                (Some(l), _) => (l.span(), "lidar"),
                (_, Some(c)) => (c.span(), "depth_camera"),
                _ => (0..0, "lidar"),
            };
            let reason = format!("{per_scan} readings per scan, more than {MAX_RAYS}");
            return Err(self.err(span, table, reason));
        }
        let rays = scans * per_scan as f64;
        if rays > MAX_STREAMED_RAYS as f64 {
            let reason = format!(
                "{scans} scans x {per_scan} readings is {rays} rays, more than {MAX_STREAMED_RAYS}"
            );
            return Err(self.err(step_span, "trajectory.step", reason));
        }
        Ok(())
    }

    /// The boxes, cylinders and planes, each checked at its line.
    fn solids(&self, raw: &RawScene3d) -> Result<Solids> {
        let mut solids = Solids::default();
        for (i, b) in raw.boxes.iter().enumerate() {
            let min = self.point3(&b.min, &format!("box[{i}].min"))?;
            let max = self.point3(&b.max, &format!("box[{i}].max"))?;
            if !min.cmplt(max).all() {
                return Err(self.err(
                    b.max.span(),
                    format!("box[{i}].max"),
                    format!("{max} must be above min {min} on every axis"),
                ));
            }
            solids.boxes.push(Cuboid { min, max });
        }
        for (i, c) in raw.cylinders.iter().enumerate() {
            let [x, y] = *c.center.get_ref();
            if !(x.is_finite() && y.is_finite()) {
                return Err(self.err(
                    c.center.span(),
                    format!("cylinder[{i}].center"),
                    format!("[{x}, {y}] is not a finite point"),
                ));
            }
            let radius = self.positive(&c.radius, &format!("cylinder[{i}].radius"))?;
            let [z_min, z_max] = *c.z.get_ref();
            if !(z_min.is_finite() && z_max.is_finite() && z_min < z_max) {
                return Err(self.err(
                    c.z.span(),
                    format!("cylinder[{i}].z"),
                    format!("[{z_min}, {z_max}]: need finite bottom < top"),
                ));
            }
            solids.cylinders.push(Cylinder {
                center: [x, y],
                radius,
                z_min,
                z_max,
            });
        }
        for (i, p) in raw.planes.iter().enumerate() {
            let point = self.point3(&p.point, &format!("plane[{i}].point"))?;
            let n = self.point3(&p.normal, &format!("plane[{i}].normal"))?;
            if n.length() < 1e-9 {
                return Err(self.err(
                    p.normal.span(),
                    format!("plane[{i}].normal"),
                    "the normal is zero",
                ));
            }
            let normal = n.normalize();
            solids.planes.push(Plane {
                normal,
                offset: normal.dot(point),
            });
        }
        Ok(solids)
    }

    fn lidar(&self, l: &Spanned<RawLidar>) -> Result<SimLidar> {
        let span = l.span();
        let l = l.get_ref();
        let range_min = self.non_negative(&l.range_min, "lidar.range_min")?;
        let range_max = self.finite(&l.range_max, "lidar.range_max")?;
        let azimuth_steps = *l.azimuth_steps.get_ref();
        let sp = |v: &Option<Spanned<f64>>| v.as_ref().map_or(span.clone(), |v| v.span());
        let spans = [
            ("azimuth_steps", l.azimuth_steps.span()),
            ("range_min", sp(&l.range_min)),
            ("range_max", l.range_max.span()),
            ("fov_up", sp(&l.fov_up_deg)),
            ("fov_down", sp(&l.fov_down_deg)),
            ("beams", l.beams.as_ref().map_or(span.clone(), |v| v.span())),
            (
                "elevations",
                l.elevations_deg.as_ref().map_or(span.clone(), |v| v.span()),
            ),
        ];
        let lidar = match (&l.elevations_deg, &l.beams, &l.fov_up_deg, &l.fov_down_deg) {
            (Some(e), None, None, None) => SpinningLidar::new(
                e.get_ref().iter().map(|d| d.to_radians()).collect(),
                azimuth_steps,
                range_min,
                range_max,
            ),
            (None, Some(b), Some(up), Some(down)) => SpinningLidar::uniform(
                *b.get_ref() as usize,
                self.finite(up, "lidar.fov_up_deg")?.to_radians(),
                self.finite(down, "lidar.fov_down_deg")?.to_radians(),
                azimuth_steps,
                range_min,
                range_max,
            ),
            _ => {
                return Err(self.err(
                    span,
                    "lidar",
                    "give either elevations_deg, or beams with fov_up_deg and fov_down_deg",
                ))
            }
        }
        .map_err(|e| {
            // Degrees in the file, radians in the sensor: name the file's key.
            match self.sensor_error(e, "lidar", &spans) {
                Error::Input {
                    path,
                    line,
                    field,
                    reason,
                } if field.ends_with("fov_up")
                    || field.ends_with("fov_down")
                    || field.ends_with("elevations") =>
                {
                    Error::Input {
                        path,
                        line,
                        field: format!("{field}_deg"),
                        reason,
                    }
                }
                e => e,
            }
        })?;
        let sigma = self.non_negative(&l.sigma, "lidar.sigma")?;
        let beam_model = match &l.beam_model {
            Some(b) => Some(self.beam_model("lidar", b, sigma, l.sigma.as_ref())?),
            None => None,
        };
        Ok(SimLidar {
            lidar,
            sigma,
            beam_model,
        })
    }

    fn camera(&self, c: &Spanned<RawCamera>) -> Result<SimCamera> {
        let c = c.get_ref();
        let k = Intrinsics {
            fx: self.finite(&c.fx, "depth_camera.fx")?,
            fy: self.finite(&c.fy, "depth_camera.fy")?,
            cx: self.finite(&c.cx, "depth_camera.cx")?,
            cy: self.finite(&c.cy, "depth_camera.cy")?,
        };
        let depth_scale = match &c.depth_scale {
            Some(v) => self.finite(v, "depth_camera.depth_scale")?,
            None => 0.001,
        };
        let range_max = self.finite(&c.range_max, "depth_camera.range_max")?;
        let span = |v: &Option<Spanned<f64>>| v.as_ref().map_or(0..0, |v| v.span());
        let spans = [
            ("fx", c.fx.span()),
            ("fy", c.fy.span()),
            ("cx", c.cx.span()),
            ("cy", c.cy.span()),
            ("width", c.width.span()),
            ("height", c.height.span()),
            ("depth_scale", span(&c.depth_scale)),
            ("range_max", c.range_max.span()),
        ];
        let camera = PinholeCamera::new(
            k,
            *c.width.get_ref(),
            *c.height.get_ref(),
            depth_scale,
            Some(range_max),
        )
        .map_err(|e| self.sensor_error(e, "depth_camera", &spans))?;
        // Depths are stored in 16 bits: range_max must fit.
        if range_max / depth_scale > u16::MAX as f64 {
            return Err(self.err(
                c.range_max.span(),
                "depth_camera.range_max",
                format!(
                    "{range_max} m is more than 65535 x depth_scale ({depth_scale}): raw depths are 16-bit"
                ),
            ));
        }
        let sigma = self.non_negative(&c.sigma, "depth_camera.sigma")?;
        let beam_model = match &c.beam_model {
            Some(b) => Some(self.beam_model("depth_camera", b, sigma, c.sigma.as_ref())?),
            None => None,
        };
        Ok(SimCamera {
            camera,
            sigma,
            beam_model,
        })
    }

    fn trajectory3d(&self, t: &RawTrajectory3d) -> Result<Trajectory3d> {
        let raw = t.waypoints.get_ref();
        let step = match &t.step {
            Some(v) => Some(self.positive(v, "trajectory.step")?),
            None => None,
        };
        let need = if step.is_some() { 2 } else { 1 };
        if raw.len() < need {
            return Err(self.err(
                t.waypoints.span(),
                "trajectory.waypoints",
                format!("needs at least {need} waypoint(s)"),
            ));
        }
        let arity = raw[0].get_ref().len();
        let mut waypoints = Vec::with_capacity(raw.len());
        for (i, w) in raw.iter().enumerate() {
            let field = format!("trajectory.waypoints[{i}]");
            let v = w.get_ref();
            if !matches!(v.len(), 3 | 4 | 6) || v.len() != arity {
                return Err(self.err(
                    w.span(),
                    field,
                    format!(
                        "{} numbers: each waypoint is [x, y, z], [x, y, z, yaw_deg] or \
                         [x, y, z, yaw_deg, pitch_deg, roll_deg], all of one kind",
                        v.len()
                    ),
                ));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(self.err(w.span(), field, format!("{x} is not finite")));
            }
            let angle = |j: usize| v.get(j).map_or(0.0, |d| d.to_radians());
            waypoints.push(Waypoint {
                position: DVec3::new(v[0], v[1], v[2]),
                orientation: (v.len() > 3).then(|| orientation(angle(3), angle(4), angle(5))),
            });
        }
        if step.is_some() && waypoints.windows(2).all(|w| w[0].position == w[1].position) {
            return Err(self.err(
                t.waypoints.span(),
                "trajectory.waypoints",
                "the trajectory has zero length",
            ));
        }
        Ok(Trajectory3d { waypoints, step })
    }
}
