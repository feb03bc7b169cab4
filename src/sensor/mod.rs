//! Sensors turn measurements at poses into rays in the map frame.

pub(crate) mod cloud;
pub(crate) mod depth_camera;
pub(crate) mod laser2d;
pub(crate) mod lidar;
pub(crate) mod sonar;

pub use crate::geometry::{Pose3, Reach};
pub use crate::measurement::{dims_of, Measurement};
pub use cloud::{CloudRays, PointCloud};
pub use depth_camera::{frame_image, optical_to_body, DepthImage, Intrinsics, PinholeCamera};
pub use laser2d::{LaserScan, Pose2};
pub use lidar::{beam_direction, LidarScan, SpinningLidar};
pub use sonar::{SonarReading, SonarRing};
