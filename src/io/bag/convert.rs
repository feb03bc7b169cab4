//! Sensor messages into occmap's measurements, at a pose from tf: a
//! PointCloud2's x, y, z (float32 or float64, any offsets, any padding,
//! organized or not), a LaserScan as a planar scan, a depth Image with its
//! CameraInfo as a cloud in the optical frame. An error is (field, why).

use super::msgs::{self, CameraInfo, Image, LaserScan, PointCloud2};
use super::tf::Rigid;
use crate::sensor::{self, Intrinsics, PointCloud, Pose2};
use glam::DVec3;

pub type FieldError = (&'static str, String);

fn check_points(n: u64) -> Result<(), FieldError> {
    let limit = crate::limits::Limit::Points;
    if n > limit.value() {
        return Err(("width", format!("{n} points: {}", limit.hint())));
    }
    Ok(())
}

/// A cloud in the sensor frame at `pose`.
fn cloud_at(points: Vec<DVec3>, pose: Rigid) -> PointCloud {
    PointCloud {
        points,
        sensor_origin: DVec3::ZERO,
        translation: pose.translation,
        rotation: pose.rotation,
    }
}

/// Where one coordinate is in each point, and how to read it.
#[derive(Clone, Copy)]
struct Coord {
    offset: usize,
    float64: bool,
}

fn coord(msg: &PointCloud2, name: &'static str) -> Result<Coord, FieldError> {
    let names = || {
        msg.fields
            .iter()
            .map(|f| f.name.clone())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let f = msg.fields.iter().find(|f| f.name == name).ok_or_else(|| {
        (
            "fields",
            format!("no `{name}` field (the cloud has: {})", names()),
        )
    })?;
    let float64 = match f.datatype {
        msgs::FLOAT32 => false,
        msgs::FLOAT64 => true,
        d => {
            return Err((
                "fields",
                format!("field `{name}` has datatype {d}; occmap reads float32 (7) or float64 (8)"),
            ))
        }
    };
    let size = if float64 { 8 } else { 4 };
    if f.offset as u64 + size > msg.point_step as u64 {
        return Err((
            "fields",
            format!(
                "field `{name}` at offset {} ({size} bytes) does not fit in point_step {}",
                f.offset, msg.point_step
            ),
        ));
    }
    Ok(Coord {
        offset: f.offset as usize,
        float64,
    })
}

/// The points of a PointCloud2; NaN points stay (the mapper drops them,
/// as it drops a PCD's).
pub fn cloud2(msg: &PointCloud2, pose: Rigid) -> Result<PointCloud, FieldError> {
    let xyz = [coord(msg, "x")?, coord(msg, "y")?, coord(msg, "z")?];
    let (w, h) = (msg.width as u64, msg.height as u64);
    let step = msg.point_step as u64;
    check_points(w * h)?;
    let row = if h > 1 { msg.row_step as u64 } else { w * step };
    if h > 1 && row < w * step {
        return Err((
            "row_step",
            format!("{row} is less than width × point_step = {}", w * step),
        ));
    }
    let need = if w * h == 0 {
        0
    } else {
        (h - 1) * row + w * step
    };
    if (msg.data.len() as u64) < need {
        return Err((
            "data",
            format!(
                "{} bytes, but width × height × point_step ({w} × {h} × {step}) needs {need}",
                msg.data.len()
            ),
        ));
    }
    let big = msg.is_bigendian;
    let read = |at: usize, c: Coord| -> f64 {
        let d = &msg.data[at + c.offset..];
        if c.float64 {
            let b: [u8; 8] = d[..8].try_into().expect("8 bytes");
            if big {
                f64::from_be_bytes(b)
            } else {
                f64::from_le_bytes(b)
            }
        } else {
            let b: [u8; 4] = d[..4].try_into().expect("4 bytes");
            (if big {
                f32::from_be_bytes(b)
            } else {
                f32::from_le_bytes(b)
            }) as f64
        }
    };
    let mut points = Vec::with_capacity((w * h) as usize);
    for r in 0..h {
        for c in 0..w {
            let at = (r * row + c * step) as usize;
            points.push(DVec3::new(
                read(at, xyz[0]),
                read(at, xyz[1]),
                read(at, xyz[2]),
            ));
        }
    }
    Ok(cloud_at(points, pose))
}

/// The heading of a pose's x axis in the plane, and whether its z axis
/// points down (a laser mounted upside down sweeps the other way).
pub fn planar(pose: Rigid) -> (Pose2, bool) {
    let q = pose.rotation;
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    let down = 1.0 - 2.0 * (x * x + y * y) < 0.0;
    (
        Pose2::new(pose.translation.x, pose.translation.y, yaw),
        down,
    )
}

/// A LaserScan as a planar scan: readings below range_min are dropped, at
/// or past range_max (and +inf, ROS's "no return") clear free space only,
/// NaN and -inf are dropped.
pub fn laser(msg: &LaserScan, pose: Rigid) -> Result<sensor::LaserScan, FieldError> {
    let beams = crate::limits::Limit::Beams;
    if msg.ranges.len() as u64 > beams.value() {
        return Err((
            "ranges",
            format!("{} beams: {}", msg.ranges.len(), beams.hint()),
        ));
    }
    if !(msg.range_max.is_finite() && msg.range_max > 0.0) {
        return Err((
            "range_max",
            format!("{} must be finite and > 0", msg.range_max),
        ));
    }
    if !msg.range_min.is_finite() {
        return Err(("range_min", format!("{} is not finite", msg.range_min)));
    }
    let range_max = msg.range_max as f64;
    let (pose2, down) = planar(pose);
    let sign = if down { -1.0 } else { 1.0 };
    Ok(sensor::LaserScan {
        pose: pose2,
        angle_min: sign * msg.angle_min as f64,
        angle_increment: sign * msg.angle_increment as f64,
        ranges: msg
            .ranges
            .iter()
            .map(|&r| {
                if r == f32::INFINITY {
                    range_max
                } else {
                    r as f64
                }
            })
            .collect(),
        range_min: msg.range_min as f64,
        range_max,
        timestamp: msg.header.stamp.nanos() as f64 * 1e-9,
    })
}

/// A depth image (16UC1 millimetres, 32FC1 metres) as the cloud of its
/// readings in the optical frame; 0, NaN and inf are no reading; depths
/// past `trunc` (metres) are left out.
pub fn depth(
    img: &Image,
    info: &CameraInfo,
    trunc: Option<f64>,
    pose: Rigid,
) -> Result<PointCloud, FieldError> {
    let (bytes, float) = match img.encoding.as_str() {
        "16UC1" | "mono16" => (2usize, false),
        "32FC1" => (4, true),
        e => {
            return Err((
                "encoding",
                format!(
                    "`{e}`: occmap reads depth images in 16UC1 (millimetres) or 32FC1 (metres)"
                ),
            ))
        }
    };
    if (img.width, img.height) != (info.width, info.height) {
        return Err((
            "width",
            format!(
                "the image is {} x {}, its CameraInfo {} x {}",
                img.width, img.height, info.width, info.height
            ),
        ));
    }
    let (w, h) = (img.width as u64, img.height as u64);
    check_points(w * h)?;
    let step = img.step as u64;
    if step < w * bytes as u64 {
        return Err(("step", format!("{step} is less than width × {bytes} bytes")));
    }
    if (img.data.len() as u64) < step * h {
        return Err((
            "data",
            format!(
                "{} bytes, but step × height is {}",
                img.data.len(),
                step * h
            ),
        ));
    }
    let k = Intrinsics {
        fx: info.k[0],
        fy: info.k[4],
        cx: info.k[2],
        cy: info.k[5],
    };
    k.validate()
        .map_err(|e| ("k", format!("CameraInfo: {e}")))?;
    let big = img.is_bigendian != 0;
    let mut points = Vec::new();
    for v in 0..h {
        for u in 0..w {
            let at = (v * step + u * bytes as u64) as usize;
            let d = &img.data[at..at + bytes];
            let z = if float {
                let b: [u8; 4] = d.try_into().expect("4 bytes");
                (if big {
                    f32::from_be_bytes(b)
                } else {
                    f32::from_le_bytes(b)
                }) as f64
            } else {
                let b: [u8; 2] = d.try_into().expect("2 bytes");
                let raw = if big {
                    u16::from_be_bytes(b)
                } else {
                    u16::from_le_bytes(b)
                };
                raw as f64 * 0.001
            };
            if !(z.is_finite() && z > 0.0) || trunc.is_some_and(|t| z > t) {
                continue;
            }
            points.push(k.backproject(u as u32, v as u32, z));
        }
    }
    Ok(cloud_at(points, pose))
}
