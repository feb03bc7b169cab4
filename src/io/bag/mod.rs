//! ROS 2 bags (rosbag2: MCAP, SQLite3 `.db3`, or a bag directory) as scan
//! input, and occmap's scans and maps written as bags.
//!
//! Reading is two passes over the bag, each streamed message by message
//! (a bag larger than memory maps in the memory of one chunk): the first
//! gathers tf (`/tf`, `/tf_static`, or `--pose-topic`) and CameraInfo, the
//! second turns each message of the chosen topics into a measurement at
//! its frame's pose in the fixed frame at its stamp.

mod context;
mod convert;
pub mod export;
mod mcap_read;
pub(crate) mod message;
pub mod msgs;
pub mod scene;
mod sqlite;
pub mod storage;
pub mod summary;
pub mod tf;
pub mod write;

use crate::error::{Error, Result};
use crate::io::LoadReport;
use crate::measurement::Measurement;
use context::{pose_rigid, rigid};
use message::{RawMessage, Topics};
use msgs::{CameraInfo, Image, LaserScan, OdometryPose, PointCloud2, PoseStamped, TfMessage};
use std::collections::HashMap;
use std::path::Path;
use tf::{LookupError, Rigid};

pub use context::{camera_info_topic, gather, Context};
pub use message::TopicInfo;

/// A point cloud (x, y, z read; other fields skipped).
pub const POINT_CLOUD2: &str = "sensor_msgs/msg/PointCloud2";
/// A planar laser scan.
pub const LASER_SCAN: &str = "sensor_msgs/msg/LaserScan";
/// A depth image (16UC1 millimetres, 32FC1 metres).
pub const IMAGE: &str = "sensor_msgs/msg/Image";
/// A depth image's intrinsics, on the image's sibling `camera_info` topic.
pub const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
/// tf's transforms.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
/// A pose topic: the pose of `child_frame_id` in `header.frame_id`.
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";
/// A pose topic: the pose of the sensor messages' frame in `header.frame_id`.
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
/// The moving transforms' topic.
pub const TF_TOPIC: &str = "/tf";
/// The static transforms' topic (each holds for all time).
pub const TF_STATIC_TOPIC: &str = "/tf_static";

const SENSOR_TYPES: &[&str] = &[POINT_CLOUD2, LASER_SCAN, IMAGE];

/// How to read a bag (`occmap map BAG --topic ...`).
#[derive(Clone, Debug, Default)]
pub struct BagOptions {
    /// Sensor topics to map; empty: the bag's one sensor topic.
    pub topics: Vec<String>,
    /// The frame the map is in; None: the root of the sensor frame's tf tree.
    pub fixed_frame: Option<String>,
    /// Poses from this Odometry or PoseStamped topic instead of tf.
    pub pose_topic: Option<String>,
    /// A message with no transform at its stamp is an error, not skipped.
    pub strict: bool,
}

/// Whether a path is a bag: an MCAP or SQLite3 file, or a directory of them.
pub fn is_bag(path: &Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.yaml").is_file()
            || std::fs::read_dir(path).is_ok_and(|d| {
                d.flatten().any(|e| {
                    let n = e.file_name().to_string_lossy().to_ascii_lowercase();
                    n.ends_with(".mcap") || n.ends_with(".db3")
                })
            });
    }
    crate::io::read_prefix(path, 16).is_ok_and(|h| storage::kind_of_bytes(&h).is_some())
}

/// An input error about message `index` of `topic`, in `field`.
fn msg_error(path: &Path, topic: &str, index: u64, field: &str, why: &str) -> Error {
    Error::input(
        path,
        0,
        field,
        format!("topic {topic}, message index {index}: {why}"),
    )
}

fn check_encoding(path: &Path, m: &RawMessage) -> Result<()> {
    if m.encoding != "cdr" {
        return Err(msg_error(
            path,
            m.topic,
            m.index,
            "message_encoding",
            &format!(
                "unknown message encoding {}: occmap reads ROS 2 messages in CDR (`cdr`)",
                crate::error::shown(m.encoding)
            ),
        ));
    }
    Ok(())
}

fn decode<'a, T: serde::Deserialize<'a>>(path: &Path, m: &RawMessage<'a>) -> Result<T> {
    check_encoding(path, m)?;
    msgs::decode(m.data).map_err(|why| msg_error(path, m.topic, m.index, m.msg_type, &why))
}

fn topic_list(topics: &Topics) -> String {
    topics
        .values()
        .map(|t| format!("{} ({})", t.name, t.msg_type))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The sensor topics to map: those asked for (each must be in the bag,
/// of a type occmap reads), or the bag's one sensor topic.
pub fn sensor_topics(path: &Path, opts: &BagOptions, topics: &Topics) -> Result<Vec<String>> {
    if opts.topics.is_empty() {
        let found: Vec<String> = topics
            .values()
            .filter(|t| SENSOR_TYPES.contains(&t.msg_type.as_str()))
            .map(|t| t.name.clone())
            .collect();
        return match found.as_slice() {
            [one] => Ok(vec![one.clone()]),
            _ => Err(Error::input(
                path,
                0,
                "--topic",
                format!(
                    "which topic? give --topic (the bag's sensor topics: {}; all its topics: {})",
                    tf::list(&found),
                    topic_list(topics)
                ),
            )),
        };
    }
    let mut wanted = opts.topics.clone();
    if let Some(p) = &opts.pose_topic {
        wanted.push(p.clone());
    }
    for (i, t) in wanted.iter().enumerate() {
        let Some(info) = topics.get(t) else {
            return Err(Error::input(
                path,
                0,
                if i < opts.topics.len() {
                    "--topic"
                } else {
                    "--pose-topic"
                },
                format!(
                    "topic {t} is not in the bag; its topics are: {}",
                    topic_list(topics)
                ),
            ));
        };
        let ok: &[&str] = if i < opts.topics.len() {
            SENSOR_TYPES
        } else {
            &[ODOMETRY, POSE_STAMPED]
        };
        if !ok.contains(&info.msg_type.as_str()) {
            return Err(Error::input(
                path,
                0,
                "type",
                format!(
                    "topic {t} is {}; occmap maps {}",
                    info.msg_type,
                    ok.join(", ")
                ),
            ));
        }
    }
    Ok(opts.topics.clone())
}

/// A message's pose, or why it is skipped; a tree error (or, strict, a
/// gap) is an input error.
struct Poser<'a> {
    cx: &'a Context,
    opts: &'a BagOptions,
    path: &'a Path,
    fixed: Option<String>,
    skipped: u64,
    first_skip: Option<String>,
    notes: Vec<String>,
}

impl Poser<'_> {
    fn pose(&mut self, m: &RawMessage, frame: &str, t: i64) -> Result<Option<Rigid>> {
        let tree_err =
            |why: String| msg_error(self.path, m.topic, m.index, "header.frame_id", &why);
        let fixed = match &self.fixed {
            Some(f) => f.clone(),
            None => {
                let f = self.cx.default_fixed(frame).map_err(|e| match e {
                    LookupError::Gap(s) | LookupError::Tree(s) => tree_err(s),
                })?;
                self.notes.push(format!(
                    "fixed frame `{f}` (the root of the tf tree; --fixed-frame picks another)"
                ));
                self.fixed = Some(f.clone());
                f
            }
        };
        match self.cx.pose(frame, &fixed, t) {
            Ok(r) => Ok(Some(r)),
            Err(LookupError::Tree(why)) => Err(tree_err(why)),
            Err(LookupError::Gap(why)) if self.opts.strict => Err(msg_error(
                self.path,
                m.topic,
                m.index,
                "header.stamp",
                &format!("from `{frame}` to `{fixed}`: {why} (--strict)"),
            )),
            Err(LookupError::Gap(why)) => {
                self.skipped += 1;
                self.first_skip.get_or_insert_with(|| {
                    format!("topic {}, message index {}: {why}", m.topic, m.index)
                });
                Ok(None)
            }
        }
    }
}

/// Every message of the chosen topics, as a measurement at its pose, in
/// log order, into `sink`.
pub fn read_bag(
    path: &Path,
    opts: &BagOptions,
    depth_trunc: Option<f64>,
    sink: &mut dyn FnMut(Measurement) -> Result<()>,
) -> Result<LoadReport> {
    let cx = gather(path, opts)?;
    let topics = sensor_topics(path, opts, &cx.topics)?;
    let mut poser = Poser {
        cx: &cx,
        opts,
        path,
        fixed: opts.fixed_frame.clone(),
        skipped: 0,
        first_skip: None,
        notes: Vec::new(),
    };
    let mut mapped: HashMap<String, u64> = HashMap::new();
    let wanted = |topic: &str, _: &str| topics.iter().any(|t| t == topic);
    storage::read(path, &wanted, &mut |m| {
        let Some(measurement) = measure(path, &mut poser, m, depth_trunc)? else {
            return Ok(());
        };
        *mapped.entry(m.topic.to_string()).or_default() += 1;
        sink(measurement)
    })?;
    let mut report = LoadReport::default();
    report.notes.append(&mut poser.notes);
    for t in &topics {
        report.details.push(format!(
            "{}: {} from {t}",
            path.display(),
            crate::numbers::count(mapped.get(t).copied().unwrap_or(0), "message")
        ));
    }
    if poser.skipped > 0 {
        report.notes.push(format!(
            "{}: skipped {} with no transform at their stamp (the first: {})",
            path.display(),
            crate::numbers::count(poser.skipped, "message"),
            poser.first_skip.unwrap_or_default()
        ));
    }
    Ok(report)
}

/// One sensor message as a measurement (None: skipped, no pose).
fn measure(
    path: &Path,
    poser: &mut Poser,
    m: &RawMessage,
    depth_trunc: Option<f64>,
) -> Result<Option<Measurement>> {
    let bad = |(field, why): convert::FieldError| msg_error(path, m.topic, m.index, field, &why);
    Ok(Some(match m.msg_type {
        POINT_CLOUD2 => {
            let c: PointCloud2 = decode(path, m)?;
            let Some(pose) = poser.pose(m, &c.header.frame_id, c.header.stamp.nanos())? else {
                return Ok(None);
            };
            Measurement::Cloud(convert::cloud2(&c, pose).map_err(bad)?)
        }
        LASER_SCAN => {
            let s: LaserScan = decode(path, m)?;
            let Some(pose) = poser.pose(m, &s.header.frame_id, s.header.stamp.nanos())? else {
                return Ok(None);
            };
            Measurement::Laser(convert::laser(&s, pose).map_err(bad)?)
        }
        IMAGE => {
            let img: Image = decode(path, m)?;
            let t = img.header.stamp.nanos();
            let info = poser
                .cx
                .camera_info(m.topic, t)
                .map_err(|why| msg_error(path, m.topic, m.index, "camera_info", &why))?;
            let Some(pose) = poser.pose(m, &img.header.frame_id, t)? else {
                return Ok(None);
            };
            Measurement::Cloud(convert::depth(&img, info, depth_trunc, pose).map_err(bad)?)
        }
        t => {
            return Err(msg_error(
                path,
                m.topic,
                m.index,
                "type",
                &format!("occmap maps {}, not {t}", SENSOR_TYPES.join(", ")),
            ))
        }
    }))
}

/// The map a bag makes: 2D when every chosen topic is a LaserScan.
pub fn dims(path: &Path, opts: &BagOptions) -> crate::config::Dims {
    let Some(topics) = summary::topics(path) else {
        return crate::config::Dims::Three;
    };
    let chosen = sensor_topics(path, opts, &topics).unwrap_or_default();
    let planar = !chosen.is_empty()
        && chosen
            .iter()
            .all(|t| topics.get(t).is_some_and(|i| i.msg_type == LASER_SCAN));
    if planar {
        crate::config::Dims::Two
    } else {
        crate::config::Dims::Three
    }
}

/// How many messages the chosen topics hold, when the bag says so without
/// being read (an MCAP summary, SQLite counts); else 0.
pub fn count(path: &Path, opts: &BagOptions) -> u64 {
    let Some(topics) = summary::topics(path) else {
        return 0;
    };
    let chosen = sensor_topics(path, opts, &topics).unwrap_or_default();
    chosen
        .iter()
        .filter_map(|t| topics.get(t))
        .map(|i| i.count)
        .sum()
}

/// The pose of one sensor message (`occmap bag poses`).
#[derive(Clone, Debug)]
pub struct PoseRow {
    /// The message's topic.
    pub topic: String,
    /// Its index on the topic, from 0.
    pub index: u64,
    /// The message's header stamp, nanoseconds.
    pub stamp: i64,
    /// Its header's frame.
    pub frame: String,
    /// The fixed frame its pose is in.
    pub fixed: String,
    /// Its frame's pose in the fixed frame, or why there is none.
    pub pose: std::result::Result<Rigid, String>,
}

/// Every sensor message's pose, as mapping would place it (only each
/// message's header is decoded).
pub fn poses(path: &Path, opts: &BagOptions) -> Result<Vec<PoseRow>> {
    #[derive(serde::Deserialize)]
    struct HeaderOnly {
        header: msgs::Header,
    }
    let cx = gather(path, opts)?;
    let topics = sensor_topics(path, opts, &cx.topics)?;
    let mut rows = Vec::new();
    let wanted = |topic: &str, _: &str| topics.iter().any(|t| t == topic);
    storage::read(path, &wanted, &mut |m| {
        let h: HeaderOnly = decode(path, m)?;
        let (frame, stamp) = (h.header.frame_id, h.header.stamp.nanos());
        let tree = |e: LookupError| match e {
            LookupError::Gap(s) => Ok(s),
            LookupError::Tree(s) => Err(msg_error(path, m.topic, m.index, "header.frame_id", &s)),
        };
        let fixed = match &opts.fixed_frame {
            Some(f) => f.clone(),
            None => match cx.default_fixed(&frame) {
                Ok(f) => f,
                Err(e) => {
                    return Err(msg_error(
                        path,
                        m.topic,
                        m.index,
                        "header.frame_id",
                        &tree(e).unwrap_or_else(|e| e.to_string()),
                    ))
                }
            },
        };
        let pose = match cx.pose(&frame, &fixed, stamp) {
            Ok(r) => Ok(r),
            Err(e) => Err(tree(e)?),
        };
        rows.push(PoseRow {
            topic: m.topic.to_string(),
            index: m.index,
            stamp,
            frame,
            fixed,
            pose,
        });
        Ok(())
    })?;
    Ok(rows)
}

/// The message types [`decode_at_identity`] decodes.
pub const DECODED_TYPES: &[&str] = &[
    POINT_CLOUD2,
    LASER_SCAN,
    IMAGE,
    CAMERA_INFO,
    TF_MESSAGE,
    ODOMETRY,
    POSE_STAMPED,
];

/// Decodes one serialized message of type `ty`; a sensor message becomes
/// its measurement at the identity pose (a depth image with a 1 x 1
/// camera's CameraInfo scaled to its size). For the fuzz driver and tests:
/// the error is why the message is bad.
pub fn decode_at_identity(
    ty: &str,
    data: &[u8],
) -> std::result::Result<Option<Measurement>, String> {
    let field = |(f, why): convert::FieldError| format!("{f}: {why}");
    Ok(match ty {
        POINT_CLOUD2 => {
            let c: PointCloud2 = msgs::decode(data)?;
            Some(Measurement::Cloud(
                convert::cloud2(&c, Rigid::IDENTITY).map_err(field)?,
            ))
        }
        LASER_SCAN => {
            let s: LaserScan = msgs::decode(data)?;
            Some(Measurement::Laser(
                convert::laser(&s, Rigid::IDENTITY).map_err(field)?,
            ))
        }
        IMAGE => {
            let img: Image = msgs::decode(data)?;
            let info = CameraInfo {
                header: img.header.clone(),
                height: img.height,
                width: img.width,
                distortion_model: String::new(),
                d: Vec::new(),
                k: [1.0, 0.0, 0.5, 0.0, 1.0, 0.5, 0.0, 0.0, 1.0],
                r: [0.0; 9],
                p: [0.0; 12],
                binning_x: 0,
                binning_y: 0,
                roi: msgs::RegionOfInterest::default(),
            };
            Some(Measurement::Cloud(
                convert::depth(&img, &info, None, Rigid::IDENTITY).map_err(field)?,
            ))
        }
        CAMERA_INFO => {
            let _: CameraInfo = msgs::decode(data)?;
            None
        }
        TF_MESSAGE => {
            let m: TfMessage = msgs::decode(data)?;
            for t in &m.transforms {
                rigid(&t.transform)?;
            }
            None
        }
        ODOMETRY => {
            let o: OdometryPose = msgs::decode(data)?;
            pose_rigid(&o.pose)?;
            None
        }
        POSE_STAMPED => {
            let p: PoseStamped = msgs::decode(data)?;
            pose_rigid(&p.pose)?;
            None
        }
        t => return Err(format!("occmap does not decode {t}")),
    })
}
