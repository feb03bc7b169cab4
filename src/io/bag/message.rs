//! A bag's messages and topics as both storages (MCAP and SQLite3) hand
//! them to the readers above them.

use std::collections::BTreeMap;

/// One serialized message as a storage gives it.
pub struct RawMessage<'a> {
    /// Its topic.
    pub topic: &'a str,
    /// Its type, e.g. `sensor_msgs/msg/PointCloud2`.
    pub msg_type: &'a str,
    /// How it is serialized (`cdr` for ROS 2).
    pub encoding: &'a str,
    /// When it was recorded, nanoseconds.
    pub log_time: i64,
    /// Its index among its topic's messages, from 0, in log order.
    pub index: u64,
    /// The serialized message.
    pub data: &'a [u8],
}

/// A topic of a bag and what it holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TopicInfo {
    /// The topic.
    pub name: String,
    /// Its message type, e.g. `sensor_msgs/msg/PointCloud2`.
    pub msg_type: String,
    /// Its serialization (`cdr`).
    pub encoding: String,
    /// Messages on it.
    pub count: u64,
    /// First and last log time, nanoseconds (None: no messages).
    pub span: Option<(i64, i64)>,
}

/// The topics of a bag by name, counted as its messages are read.
pub type Topics = BTreeMap<String, TopicInfo>;

/// Counts one message of `topic` at `t`; returns its index on the topic.
pub(super) fn count(topics: &mut Topics, topic: &str, ty: &str, enc: &str, t: i64) -> u64 {
    let info = match topics.get_mut(topic) {
        Some(i) => i,
        None => topics
            .entry(topic.to_string())
            .or_insert_with(|| TopicInfo {
                name: topic.to_string(),
                msg_type: ty.to_string(),
                encoding: enc.to_string(),
                ..Default::default()
            }),
    };
    let index = info.count;
    info.count += 1;
    info.span = Some(match info.span {
        Some((a, b)) => (a.min(t), b.max(t)),
        None => (t, t),
    });
    index
}
