//! The first pass over a bag: every topic counted, and what placing the
//! sensor messages needs (tf, the pose topic, CameraInfo) gathered.

use super::message::{RawMessage, Topics};
use super::msgs::{self, CameraInfo, OdometryPose, PoseStamped, TfMessage};
use super::storage;
use super::tf::{self, Link, LookupError, Rigid, TfTree};
use super::{decode, msg_error, BagOptions};
use super::{CAMERA_INFO, ODOMETRY, POSE_STAMPED, TF_MESSAGE, TF_STATIC_TOPIC, TF_TOPIC};
use crate::error::Result;
use std::collections::HashMap;
use std::path::Path;

pub(super) fn rigid(t: &msgs::Transform) -> std::result::Result<Rigid, String> {
    let v = t.translation;
    let q = t.rotation;
    let translation = glam::DVec3::new(v.x, v.y, v.z);
    let rotation = glam::DQuat::from_xyzw(q.x, q.y, q.z, q.w);
    if !translation.is_finite() || !rotation.is_finite() || rotation.length() < 1e-6 {
        return Err(format!(
            "not a rigid transform: translation {translation:?}, rotation {rotation:?}"
        ));
    }
    // Normalized as a PCD's VIEWPOINT is, so the same pose gives the same rays.
    let rotation = rotation.normalize();
    Ok(Rigid {
        translation,
        rotation,
    })
}

pub(super) fn pose_rigid(p: &msgs::Pose) -> std::result::Result<Rigid, String> {
    rigid(&msgs::Transform {
        translation: p.position,
        rotation: p.orientation,
    })
}

/// What the first pass gathers.
#[derive(Default)]
pub struct Context {
    /// Every topic, counted.
    pub topics: Topics,
    /// The tf tree (with an Odometry pose topic's link in it).
    pub tf: TfTree,
    /// A PoseStamped pose topic: the pose of every sensor frame in the
    /// topic's frame.
    pose_link: Option<Link>,
    /// CameraInfo by topic, in stamp order.
    camera_info: HashMap<String, Vec<(i64, CameraInfo)>>,
}

/// The first pass: every topic counted; tf, the pose topic and CameraInfo read.
pub fn gather(path: &Path, opts: &BagOptions) -> Result<Context> {
    let mut cx = Context::default();
    let mut pose_links: Vec<(String, Link)> = Vec::new();
    let pose_topic = opts.pose_topic.as_deref();
    let wanted = |topic: &str, ty: &str| {
        (ty == TF_MESSAGE && (topic == TF_TOPIC || topic == TF_STATIC_TOPIC))
            || Some(topic) == pose_topic
            || ty == CAMERA_INFO
    };
    let topics = storage::read(path, &wanted, &mut |m| {
        if Some(m.topic) == pose_topic {
            return gather_pose(path, m, &mut pose_links, &mut cx.pose_link);
        }
        match m.msg_type {
            TF_MESSAGE => {
                let tfm: TfMessage = decode(path, m)?;
                let is_static = m.topic == TF_STATIC_TOPIC;
                for (i, t) in tfm.transforms.iter().enumerate() {
                    let bad = |why: String| {
                        msg_error(path, m.topic, m.index, &format!("transforms[{i}]"), &why)
                    };
                    let r = rigid(&t.transform).map_err(bad)?;
                    cx.tf
                        .add(
                            &t.header.frame_id,
                            &t.child_frame_id,
                            t.header.stamp.nanos(),
                            r,
                            is_static,
                        )
                        .map_err(bad)?;
                }
            }
            CAMERA_INFO => {
                let info: CameraInfo = decode(path, m)?;
                cx.camera_info
                    .entry(m.topic.to_string())
                    .or_default()
                    .push((info.header.stamp.nanos(), info));
            }
            _ => {}
        }
        Ok(())
    })?;
    cx.topics = topics;
    // An Odometry pose topic replaces tf's link of its child frame.
    for (child, mut link) in pose_links {
        link.samples.sort_by_key(|s| s.0);
        cx.tf.links.insert(child, link);
    }
    cx.tf.finish();
    if let Some(l) = &mut cx.pose_link {
        l.samples.sort_by_key(|s| s.0);
    }
    for v in cx.camera_info.values_mut() {
        v.sort_by_key(|s| s.0);
    }
    Ok(cx)
}

fn gather_pose(
    path: &Path,
    m: &RawMessage,
    links: &mut Vec<(String, Link)>,
    any: &mut Option<Link>,
) -> Result<()> {
    let (header, child, pose) = match m.msg_type {
        ODOMETRY => {
            let o: OdometryPose = decode(path, m)?;
            (o.header, Some(o.child_frame_id), o.pose)
        }
        POSE_STAMPED => {
            let p: PoseStamped = decode(path, m)?;
            (p.header, None, p.pose)
        }
        t => {
            return Err(msg_error(
                path,
                m.topic,
                m.index,
                "type",
                &format!("--pose-topic takes {ODOMETRY} or {POSE_STAMPED}, not {t}"),
            ))
        }
    };
    let r = pose_rigid(&pose).map_err(|why| msg_error(path, m.topic, m.index, "pose", &why))?;
    let sample = (header.stamp.nanos(), r);
    let link = match child {
        Some(child) => match links.iter_mut().find(|(c, _)| *c == child) {
            Some((_, l)) => l,
            None => {
                links.push((
                    child,
                    Link {
                        parent: header.frame_id.clone(),
                        ..Default::default()
                    },
                ));
                &mut links.last_mut().expect("just pushed").1
            }
        },
        None => any.get_or_insert_with(|| Link {
            parent: header.frame_id.clone(),
            ..Default::default()
        }),
    };
    link.samples.push(sample);
    Ok(())
}

impl Context {
    /// The pose of `frame` in `fixed` at `t`.
    pub fn pose(
        &self,
        frame: &str,
        fixed: &str,
        t: i64,
    ) -> std::result::Result<Rigid, LookupError> {
        match &self.pose_link {
            Some(link) => {
                let body = tf::sample(link, frame, t)?;
                Ok(self.tf_or_identity(&link.parent, fixed, t)?.then(body))
            }
            None => self.tf.lookup(frame, fixed, t),
        }
    }

    fn tf_or_identity(
        &self,
        from: &str,
        to: &str,
        t: i64,
    ) -> std::result::Result<Rigid, LookupError> {
        if from == to {
            Ok(Rigid::IDENTITY)
        } else {
            self.tf.lookup(from, to, t)
        }
    }

    /// The fixed frame for a message in `frame`: the root of its tree (the
    /// pose topic's frame with a PoseStamped pose topic).
    pub fn default_fixed(&self, frame: &str) -> std::result::Result<String, LookupError> {
        match &self.pose_link {
            Some(l) if !self.tf.has_frame(&l.parent) => Ok(l.parent.clone()),
            Some(l) => self.tf.root_of(&l.parent),
            None => self.tf.root_of(frame),
        }
    }

    /// The CameraInfo for an image of `image_topic` at `t`: the sibling
    /// `camera_info` topic's latest at or before `t`, else its first.
    pub(super) fn camera_info(
        &self,
        image_topic: &str,
        t: i64,
    ) -> std::result::Result<&CameraInfo, String> {
        let topic = camera_info_topic(image_topic);
        let v = self.camera_info.get(&topic).ok_or_else(|| {
            format!(
                "a depth image needs its CameraInfo on {topic}; the bag has none there \
                 (CameraInfo topics: {})",
                tf::list(&self.camera_info.keys().cloned().collect::<Vec<_>>())
            )
        })?;
        let i = v.partition_point(|s| s.0 <= t);
        Ok(&v[i.saturating_sub(1)].1)
    }

    /// Topics of the given types.
    pub fn topics_of(&self, types: &[&str]) -> Vec<String> {
        self.topics
            .values()
            .filter(|t| types.contains(&t.msg_type.as_str()))
            .map(|t| t.name.clone())
            .collect()
    }
}

/// `/camera/depth/image_raw` → `/camera/depth/camera_info` (image_transport's
/// convention).
pub fn camera_info_topic(image_topic: &str) -> String {
    match image_topic.rfind('/') {
        Some(i) => format!("{}/camera_info", &image_topic[..i]),
        None => "camera_info".to_string(),
    }
}
