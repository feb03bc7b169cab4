//! Writing ROS 2 bags as MCAP (rosbag2's layout: `ros2msg` schemas, `cdr`
//! messages), streamed into the output through [`crate::io::write_atomic_with`].

use super::msgs;
use crate::error::{Error, Result};
use mcap::write::NoSeek;
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::Path;

const SEP: &str =
    "================================================================================\n";

const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE: &str =
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n";

/// The `ros2msg` schema of a message type occmap writes: its definition,
/// then each type it uses.
pub fn schema(ty: &str) -> Option<String> {
    let (main, deps): (&str, Vec<&str>) = match ty {
        super::POINT_CLOUD2 => (
            "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\n\
             bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n",
            vec![
                HEADER,
                TIME,
                "MSG: sensor_msgs/PointField\nuint8 INT8 = 1\nuint8 UINT8 = 2\nuint8 INT16 = 3\n\
                 uint8 UINT16 = 4\nuint8 INT32 = 5\nuint8 UINT32 = 6\nuint8 FLOAT32 = 7\n\
                 uint8 FLOAT64 = 8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n",
            ],
        ),
        super::LASER_SCAN => (
            "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n\
             float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n\
             float32[] ranges\nfloat32[] intensities\n",
            vec![HEADER, TIME],
        ),
        super::IMAGE => (
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n\
             uint32 step\nuint8[] data\n",
            vec![HEADER, TIME],
        ),
        super::CAMERA_INFO => (
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n\
             float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n\
             uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
            vec![
                HEADER,
                TIME,
                "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n\
                 uint32 width\nbool do_rectify\n",
            ],
        ),
        super::TF_MESSAGE => (
            "geometry_msgs/TransformStamped[] transforms\n",
            vec![
                "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n\
                 geometry_msgs/Transform transform\n",
                HEADER,
                TIME,
                "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\n\
                 geometry_msgs/Quaternion rotation\n",
                VECTOR3,
                QUATERNION,
            ],
        ),
        OCCUPANCY_GRID => (
            "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
            vec![
                HEADER,
                TIME,
                "MSG: nav_msgs/MapMetaData\nbuiltin_interfaces/Time map_load_time\nfloat32 resolution\n\
                 uint32 width\nuint32 height\ngeometry_msgs/Pose origin\n",
                POSE,
                POINT,
                QUATERNION,
            ],
        ),
        OCTOMAP => (
            "std_msgs/Header header\nbool binary\nstring id\nfloat64 resolution\nint8[] data\n",
            vec![HEADER, TIME],
        ),
        _ => return None,
    };
    let mut s = main.to_string();
    for d in deps {
        s.push_str(SEP);
        s.push_str(d);
    }
    Some(s)
}

/// A 2D map (or a layer) for RViz / Foxglove / nav2.
pub const OCCUPANCY_GRID: &str = "nav_msgs/msg/OccupancyGrid";
/// An OctoMap tree (octomap_msgs), binary.
pub const OCTOMAP: &str = "octomap_msgs/msg/Octomap";

/// One message to write: topic, type, log time (ns) and serialized CDR.
pub struct Outgoing {
    /// Its topic.
    pub topic: String,
    /// Its type (one [`schema`] knows).
    pub msg_type: &'static str,
    /// When it is logged, nanoseconds.
    pub log_time: i64,
    /// The serialized message (encapsulation header and CDR).
    pub data: Vec<u8>,
}

impl Outgoing {
    /// `msg` serialized as CDR.
    pub fn new<T: serde::Serialize>(topic: &str, ty: &'static str, log_time: i64, msg: &T) -> Self {
        Outgoing {
            topic: topic.to_string(),
            msg_type: ty,
            log_time,
            data: msgs::encode(msg),
        }
    }
}

/// Where a message source puts each message.
pub type Put<'a> = &'a mut dyn FnMut(Outgoing) -> Result<()>;

/// Writes the messages `each` hands over to an MCAP bag at `path`
/// (atomically: the file appears only once the bag is complete). `each`
/// may be called twice (see [`crate::io::write_atomic_with`]).
pub fn write_mcap(path: &Path, each: &mut dyn FnMut(Put) -> Result<()>) -> Result<()> {
    let mut failure: Option<Error> = None;
    let r = crate::io::write_atomic_with(path, &mut |w: &mut dyn Write| {
        let io = |e: mcap::McapError| std::io::Error::other(e.to_string());
        let opts = mcap::WriteOptions::new()
            .disable_seeking(true)
            .profile("ros2")
            .compression(None);
        let mut writer = opts.create(NoSeek::new(w)).map_err(io)?;
        let mut channels: HashMap<String, u16> = HashMap::new();
        let mut sequence = 0u32;
        let mut put = |m: Outgoing| -> Result<()> {
            let wr = |e: mcap::McapError| Error::write(path, e);
            let id = match channels.get(&m.topic) {
                Some(&id) => id,
                None => {
                    let text = schema(m.msg_type)
                        .ok_or_else(|| Error::Internal(format!("no schema for {}", m.msg_type)))?;
                    let sid = writer
                        .add_schema(m.msg_type, "ros2msg", text.as_bytes())
                        .map_err(wr)?;
                    let id = writer
                        .add_channel(sid, &m.topic, "cdr", &BTreeMap::new())
                        .map_err(wr)?;
                    channels.insert(m.topic.clone(), id);
                    id
                }
            };
            sequence += 1;
            let t = m.log_time.max(0) as u64;
            writer
                .write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: id,
                        sequence,
                        log_time: t,
                        publish_time: t,
                    },
                    &m.data,
                )
                .map_err(wr)
        };
        if let Err(e) = each(&mut put) {
            failure = Some(e);
            return Err(std::io::Error::other("message source failed"));
        }
        writer.finish().map_err(io)?;
        Ok(())
    });
    match failure {
        Some(e) => Err(e),
        None => r,
    }
}
