//! A pinhole depth camera (Kinect, RealSense, the 3DMatch / SUN3D frames):
//! a `width x height` image of raw depths, `depth_scale` metres per unit,
//! raw 0 = no reading.
//!
//! Camera frame: x right, y down, z forward (the optical frame). Pixel
//! (u, v) at depth z is the point [`Intrinsics::backproject`]: `x = (u - cx)
//! z / fx, y = (v - cy) z / fy`, the formula of 3DMatch's own TSDF fusion.

use crate::engine::ray::{Ray, Scan};
use crate::error::{Error, Result};
use crate::geometry::Pose3;
use crate::sensor::PointCloud;
use glam::{DMat3, DQuat, DVec3};

/// Most pixels on a side.
pub const MAX_SIDE: u32 = 16384;

/// Pinhole intrinsics: focal lengths and principal point, pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl Intrinsics {
    /// The camera-frame point of pixel (u, v) at depth z (metres). The one
    /// back-projection of the project: depth files and simulated cameras both use it.
    pub fn backproject(&self, u: u32, v: u32, z: f64) -> DVec3 {
        DVec3::new(
            (u as f64 - self.cx) * z / self.fx,
            (v as f64 - self.cy) * z / self.fy,
            z,
        )
    }

    /// Focal lengths finite and > 0, principal point finite; the error names
    /// the first bad one.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [("camera.fx", self.fx), ("camera.fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Config {
                    field,
                    reason: format!("{v} must be finite and > 0"),
                });
            }
        }
        for (field, v) in [("camera.cx", self.cx), ("camera.cy", self.cy)] {
            if !v.is_finite() {
                return Err(Error::Config {
                    field,
                    reason: format!("{v} is not finite"),
                });
            }
        }
        Ok(())
    }
}

/// A validated depth camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    k: Intrinsics,
    width: u32,
    height: u32,
    depth_scale: f64,
    range_max: Option<f64>,
}

/// The rotation from the optical frame (x right, y down, z forward) to a body
/// frame (x forward, y left, z up): a camera looking along the body's +x.
pub fn optical_to_body() -> DQuat {
    DQuat::from_mat3(&DMat3::from_cols(
        DVec3::new(0.0, -1.0, 0.0),
        DVec3::new(0.0, 0.0, -1.0),
        DVec3::new(1.0, 0.0, 0.0),
    ))
}

impl PinholeCamera {
    /// Checks every field: intrinsics as [`Intrinsics::validate`], width and
    /// height in [1, MAX_SIDE], depth_scale finite and > 0, range_max (a
    /// depth, metres, when given) finite and > 0.
    pub fn new(
        k: Intrinsics,
        width: u32,
        height: u32,
        depth_scale: f64,
        range_max: Option<f64>,
    ) -> Result<Self> {
        k.validate()?;
        for (field, v) in [("camera.width", width), ("camera.height", height)] {
            if !(1..=MAX_SIDE).contains(&v) {
                return Err(Error::Config {
                    field,
                    reason: format!("{v} is not in [1, {MAX_SIDE}]"),
                });
            }
        }
        if !(depth_scale.is_finite() && depth_scale > 0.0) {
            return Err(Error::Config {
                field: "camera.depth_scale",
                reason: format!("{depth_scale} must be finite and > 0"),
            });
        }
        if let Some(r) = range_max.filter(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(Error::Config {
                field: "camera.range_max",
                reason: format!("{r} must be finite and > 0"),
            });
        }
        Ok(PinholeCamera {
            k,
            width,
            height,
            depth_scale,
            range_max,
        })
    }

    /// The focal lengths and principal point.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.k
    }
    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Metres per raw depth unit.
    pub fn depth_scale(&self) -> f64 {
        self.depth_scale
    }
    /// Depth (metres) at or past which a reading only clears free space;
    /// `None`: every reading is a hit.
    pub fn range_max(&self) -> Option<f64> {
        self.range_max
    }
    /// Pixels per image: width x height.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Unit direction of pixel (u, v)'s ray in the optical frame.
    pub fn pixel_direction(&self, u: u32, v: u32) -> DVec3 {
        self.k.backproject(u, v, 1.0).normalize()
    }
}

/// A `w` x `h` frame of raw depths (row-major, 0 = no reading) as the depth
/// reader takes it: every `stride`-th pixel in each direction, depths past
/// `trunc` (metres) left out. As a [`DepthImage`] it is the subsampled image
/// (its camera's focal lengths and principal point divided by the stride)
/// with those depths set to 0, so its hits are the reader's points, and the
/// `rays` stage can make its rays from the raw values. Errors name the
/// camera field that is out of range.
pub fn frame_image(
    k: Intrinsics,
    (w, h): (u32, u32),
    raw: &[u16],
    depth_scale: f64,
    trunc: Option<f64>,
    stride: u32,
    pose: Pose3,
) -> Result<DepthImage> {
    let s = stride.max(1);
    if raw.len() != w as usize * h as usize {
        return Err(Error::Invalid {
            what: "depth image",
            reason: format!("{} pixels, but the frame is {w} x {h}", raw.len()),
        });
    }
    let k = Intrinsics {
        fx: k.fx / s as f64,
        fy: k.fy / s as f64,
        cx: k.cx / s as f64,
        cy: k.cy / s as f64,
    };
    let camera = PinholeCamera::new(k, w.div_ceil(s), h.div_ceil(s), depth_scale, None)?;
    let mut depth = Vec::with_capacity(camera.pixels());
    for v in (0..h).step_by(s as usize) {
        for u in (0..w).step_by(s as usize) {
            let d = raw[v as usize * w as usize + u as usize];
            let far = trunc.is_some_and(|t| d as f64 * depth_scale > t);
            depth.push(if far { 0 } else { d });
        }
    }
    Ok(DepthImage {
        camera,
        depth,
        pose,
    })
}

/// One depth image at one pose (the pose takes the optical frame to the map).
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    /// The camera that took the image.
    pub camera: PinholeCamera,
    /// Raw depths, row-major `depth[v * width + u]`; 0 = no reading.
    pub depth: Vec<u16>,
    /// The camera's pose: optical frame to map frame.
    pub pose: Pose3,
}

impl DepthImage {
    /// The image's rays in the map frame: each reading is a hit at its
    /// back-projected point; raw 0 is dropped and counted; with a range_max,
    /// a depth at or past it clears free space up to depth range_max along
    /// its pixel's ray (a miss). A non-finite pose or a wrong number of
    /// pixels is an error.
    pub fn to_scan(&self) -> Result<Scan> {
        self.check()?;
        let c = &self.camera;
        let q = self.pose.rotation.normalize();
        let origin = self.pose.translation;
        let mut scan = Scan {
            rays: Vec::with_capacity(self.depth.len()),
            dropped: 0,
        };
        for (i, &d) in self.depth.iter().enumerate() {
            if d == 0 {
                scan.dropped += 1;
                continue;
            }
            let (u, v) = ((i % c.width as usize) as u32, (i / c.width as usize) as u32);
            let z = d as f64 * c.depth_scale;
            scan.rays.push(match c.range_max {
                Some(m) if z >= m => Ray::miss(origin, origin + q * c.k.backproject(u, v, m)),
                _ => Ray::hit(origin, origin + q * c.k.backproject(u, v, z)),
            });
        }
        Ok(scan)
    }

    /// The number of pixels is the camera's, the pose finite with a
    /// non-zero rotation.
    pub fn check(&self) -> Result<()> {
        let c = &self.camera;
        if self.depth.len() != c.pixels() {
            return Err(Error::Invalid {
                what: "depth image",
                reason: format!(
                    "{} pixels, but the camera is {} x {}",
                    self.depth.len(),
                    c.width,
                    c.height
                ),
            });
        }
        let Pose3 {
            translation: origin,
            rotation,
        } = self.pose;
        if !(origin.is_finite() && rotation.is_finite() && rotation.length() > 1e-9) {
            return Err(Error::Invalid {
                what: "pose",
                reason: format!("not finite: translation {origin:?}, rotation {rotation:?}"),
            });
        }
        Ok(())
    }

    /// The readings as a point cloud in the optical frame at the image's
    /// pose (0 and, with a range_max, depths at or past it left out).
    pub fn to_cloud(&self) -> PointCloud {
        let c = &self.camera;
        let w = c.width as usize;
        let points = self
            .depth
            .iter()
            .enumerate()
            .filter(|(_, &d)| d != 0)
            .map(|(i, &d)| ((i % w) as u32, (i / w) as u32, d as f64 * c.depth_scale))
            .filter(|&(_, _, z)| c.range_max.is_none_or(|m| z < m))
            .map(|(u, v, z)| c.k.backproject(u, v, z))
            .collect();
        PointCloud {
            points,
            sensor_origin: DVec3::ZERO,
            translation: self.pose.translation,
            rotation: self.pose.rotation,
        }
    }
}
