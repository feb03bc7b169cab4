//! Sensors turn measurements at poses into rays in the map frame.

pub mod cloud;
pub mod laser2d;
pub mod sonar;

pub use cloud::PointCloud;
pub use laser2d::{LaserScan, Pose2};
pub use sonar::{SonarReading, SonarRing};
