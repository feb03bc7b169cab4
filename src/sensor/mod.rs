//! Sensors turn measurements at poses into rays in the map frame.

pub mod laser2d;
pub mod cloud;

pub use cloud::PointCloud;
pub use laser2d::{LaserScan, Pose2};
