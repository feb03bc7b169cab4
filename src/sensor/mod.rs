//! Sensors turn measurements at poses into rays in the map frame.

pub mod cloud;
pub mod depth_camera;
pub mod laser2d;
pub mod lidar;
pub mod sonar;

pub use crate::geometry::Pose3;
pub use cloud::{CloudRays, PointCloud};
pub use depth_camera::{frame_image, DepthImage, Intrinsics, PinholeCamera};
pub use laser2d::{LaserScan, Pose2};
pub use lidar::{beam_direction, LidarScan, SpinningLidar};
pub use sonar::{SonarReading, SonarRing};
