//! A simulated scene written as a ROS 2 bag (MCAP): each scan as a
//! `PointCloud2` (a lidar turn, organized beams × azimuth steps, float32,
//! NaN for a beam with no return), a `LaserScan` (a planar scene; +inf for
//! no return) or a depth `Image` (32FC1 metres) with its `CameraInfo`; and
//! tf: `odom → base_link` (moving, one transform per scan at its stamp) and
//! `base_link → SENSOR` (static: the sensor's mounting, the first pose's
//! height).

use super::msgs::{
    self, CameraInfo, Header, Image, LaserScan, PointCloud2, PointField, RegionOfInterest,
    TfMessage, Time, Transform, TransformStamped,
};
use super::tf::Rigid;
use super::write::{write_mcap, Outgoing, Put};
use super::{CAMERA_INFO, IMAGE, LASER_SCAN, POINT_CLOUD2, TF_MESSAGE, TF_STATIC_TOPIC, TF_TOPIC};
use crate::error::Result;
use crate::measurement::Measurement;
use crate::sensor::PinholeCamera;
use glam::{DQuat, DVec3};
use std::path::Path;

/// The stamp of scan 0 (s) and the time between scans (ns).
pub const START_SEC: i32 = 100;
/// Scans are 0.1 s apart (10 Hz).
pub const PERIOD_NS: i64 = 100_000_000;

/// The fixed frame of a simulated bag.
pub const ODOM: &str = "odom";
/// The moving robot's frame.
pub const BASE: &str = "base_link";

/// A lidar's clouds.
pub const CLOUD_TOPIC: &str = "/points";
/// A planar scene's scans.
pub const SCAN_TOPIC: &str = "/scan";
/// A depth camera's images (its CameraInfo beside, on `camera_info`).
pub const DEPTH_TOPIC: &str = "/camera/depth/image";

/// What was written.
#[derive(Debug, Default)]
pub struct Written {
    /// Scans written.
    pub scans: u64,
    /// Their readings (no-returns included).
    pub readings: u64,
    /// The sensor topic.
    pub topic: &'static str,
}

fn stamp(k: u64) -> i64 {
    START_SEC as i64 * 1_000_000_000 + k as i64 * PERIOD_NS
}

fn transform(r: Rigid) -> Transform {
    let (t, q) = (r.translation, r.rotation);
    Transform {
        translation: msgs::Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        rotation: msgs::Quaternion {
            x: q.x,
            y: q.y,
            z: q.z,
            w: q.w,
        },
    }
}

fn tf_msg(parent: &str, child: &str, t: i64, r: Rigid) -> TfMessage {
    TfMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: Time::from_nanos(t),
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: transform(r),
        }],
    }
}

fn xyz_fields() -> Vec<PointField> {
    ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, n)| PointField {
            name: n.to_string(),
            offset: 4 * i as u32,
            datatype: msgs::FLOAT32,
            count: 1,
        })
        .collect()
}

/// A sensor pose as the tf chain: `base_link` in `odom`, given the static
/// mounting `base_link → sensor`.
fn base_pose(sensor: Rigid, mount: Rigid) -> Rigid {
    sensor.then(mount.inverse())
}

/// Where a scan source hands each measurement.
pub type Scans<'a> = &'a mut dyn FnMut(Measurement) -> Result<()>;

/// Writes the 3D scene's (or, with `planar`, the 2D scene's) scans to `out`.
/// `scans` hands each measurement over in order (it may be called twice).
pub fn write_scene_bag(out: &Path, scans: &mut dyn FnMut(Scans) -> Result<()>) -> Result<Written> {
    let mut written = Written::default();
    write_mcap(out, &mut |put| {
        written = Written::default();
        let mut mounting: Option<Rigid> = None;
        let mut k = 0u64;
        scans(&mut |m| {
            let t = stamp(k);
            let (frame, sensor): (&str, Rigid) = match &m {
                Measurement::Lidar(l) => ("lidar", rigid(l.pose.translation, l.pose.rotation)),
                Measurement::Depth(d) => {
                    ("camera_optical", rigid(d.pose.translation, d.pose.rotation))
                }
                Measurement::Laser(l) => (
                    "laser",
                    rigid(
                        DVec3::new(l.pose.x, l.pose.y, 0.0),
                        DQuat::from_rotation_z(l.pose.theta),
                    ),
                ),
                Measurement::Cloud(c) => ("sensor", rigid(c.translation, c.rotation)),
                Measurement::Sonar(_) => {
                    return Err(crate::error::Error::Invalid {
                        what: "bag output",
                        reason: "a sonar scene has no ROS message occmap writes".into(),
                    })
                }
            };
            let mount = match mounting {
                Some(m) => m,
                None => {
                    let m = Rigid {
                        translation: DVec3::new(0.0, 0.0, sensor.translation.z),
                        rotation: DQuat::IDENTITY,
                    };
                    put(Outgoing::new(
                        TF_STATIC_TOPIC,
                        TF_MESSAGE,
                        t,
                        &tf_msg(BASE, frame, t, m),
                    ))?;
                    *mounting.insert(m)
                }
            };
            put(Outgoing::new(
                TF_TOPIC,
                TF_MESSAGE,
                t,
                &tf_msg(ODOM, BASE, t, base_pose(sensor, mount)),
            ))?;
            written.readings += m.readings() as u64;
            written.topic = put_sensor(&mut *put, &m, frame, t)?;
            written.scans += 1;
            k += 1;
            Ok(())
        })
    })?;
    Ok(written)
}

/// Puts the messages of one measurement of `frame` at stamp `t`: its sensor
/// message (and a depth image's CameraInfo). Gives the sensor topic.
fn put_sensor(put: Put, m: &Measurement, frame: &str, t: i64) -> Result<&'static str> {
    let header = |frame: &str| Header {
        stamp: Time::from_nanos(t),
        frame_id: frame.into(),
    };
    let topic = match m {
        Measurement::Lidar(l) => {
            let lidar = &l.lidar;
            let w = lidar.azimuth_steps();
            let h = lidar.beams() as u32;
            let mut data = Vec::with_capacity(l.ranges.len() * 12);
            for (i, &r) in l.ranges.iter().enumerate() {
                let hit = r.is_finite() && r >= lidar.range_min() && r < lidar.range_max();
                let p = lidar.direction(i) * r;
                for v in [p.x, p.y, p.z] {
                    let v = if hit { v as f32 } else { f32::NAN };
                    data.extend_from_slice(&v.to_le_bytes());
                }
            }
            let msg = xyz_cloud(header(frame), h, w, &data);
            put(Outgoing::new(CLOUD_TOPIC, POINT_CLOUD2, t, &msg))?;
            CLOUD_TOPIC
        }
        Measurement::Cloud(c) => {
            let mut data = Vec::with_capacity(c.points.len() * 12);
            for p in &c.points {
                for v in [p.x, p.y, p.z] {
                    data.extend_from_slice(&(v as f32).to_le_bytes());
                }
            }
            let msg = xyz_cloud(header(frame), 1, c.points.len() as u32, &data);
            put(Outgoing::new(CLOUD_TOPIC, POINT_CLOUD2, t, &msg))?;
            CLOUD_TOPIC
        }
        Measurement::Depth(d) => {
            let c = &d.camera;
            let scale = c.depth_scale();
            let mut data = Vec::with_capacity(d.depth.len() * 4);
            for &raw in &d.depth {
                let z = if raw == 0 {
                    f32::NAN
                } else {
                    (raw as f64 * scale) as f32
                };
                data.extend_from_slice(&z.to_le_bytes());
            }
            let info = camera_info(header(frame), c);
            let img = Image {
                header: header(frame),
                height: c.height(),
                width: c.width(),
                encoding: "32FC1".into(),
                is_bigendian: 0,
                step: 4 * c.width(),
                data: &data,
            };
            let info_topic = super::camera_info_topic(DEPTH_TOPIC);
            put(Outgoing::new(&info_topic, CAMERA_INFO, t, &info))?;
            put(Outgoing::new(DEPTH_TOPIC, IMAGE, t, &img))?;
            DEPTH_TOPIC
        }
        Measurement::Laser(l) => {
            let range_max = l.range_max as f32;
            let msg = LaserScan {
                header: header(frame),
                angle_min: l.angle_min as f32,
                angle_max: (l.angle_min
                    + l.angle_increment * l.ranges.len().saturating_sub(1) as f64)
                    as f32,
                angle_increment: l.angle_increment as f32,
                time_increment: 0.0,
                scan_time: 0.0,
                range_min: l.range_min as f32,
                range_max,
                ranges: l
                    .ranges
                    .iter()
                    .map(|&r| {
                        if r >= l.range_max {
                            f32::INFINITY
                        } else {
                            r as f32
                        }
                    })
                    .collect(),
                intensities: Vec::new(),
            };
            put(Outgoing::new(SCAN_TOPIC, LASER_SCAN, t, &msg))?;
            SCAN_TOPIC
        }
        Measurement::Sonar(_) => unreachable!("refused above"),
    };
    Ok(topic)
}

/// An unorganized (`height` 1) or organized cloud of float32 x, y, z.
fn xyz_cloud(header: Header, height: u32, width: u32, data: &[u8]) -> PointCloud2<'_> {
    PointCloud2 {
        header,
        height,
        width,
        fields: xyz_fields(),
        is_bigendian: false,
        point_step: 12,
        row_step: 12 * width,
        data,
        is_dense: false,
    }
}

/// The CameraInfo of a pinhole camera with no distortion.
fn camera_info(header: Header, c: &PinholeCamera) -> CameraInfo {
    let k = c.intrinsics();
    CameraInfo {
        header,
        height: c.height(),
        width: c.width(),
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        binning_x: 0,
        binning_y: 0,
        roi: RegionOfInterest::default(),
    }
}

fn rigid(translation: DVec3, rotation: DQuat) -> Rigid {
    Rigid {
        translation,
        rotation: rotation.normalize(),
    }
}
