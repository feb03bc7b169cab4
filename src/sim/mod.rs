//! Simulators: 2D scenes of walls, boxes and pillars with a planar laser or
//! sonar ring, and 3D scenes of solid boxes, cylinders and planes with a
//! spinning lidar or depth camera (TOML files); exact ray casters, and
//! simulated scans along a trajectory. They give test data whose ground
//! truth is known exactly.

pub(crate) mod beam;
pub(crate) mod raycast;
pub(crate) mod scene;
pub(crate) mod scene3d;
mod sectors;
pub(crate) mod simulate;
mod simulate3d;
pub(crate) mod solid;
mod toml_location;

pub use beam::BeamModel;
pub use raycast::{ray_circle, ray_segment, Circle, Obstacles, Segment};
pub use scene::{Laser, Scene, Sonar, Trajectory, MAX_RAYS};
pub use scene3d::{is_3d_scene, Scene3d, Sensor3d, Trajectory3d, MAX_STREAMED_RAYS};
pub use simulate::{simulate, simulate_sonar};
pub use solid::{
    box_distance, cylinder_distance, ray_box, ray_cylinder, ray_plane, Cuboid, Cylinder, Plane,
    Solids,
};

/// The built-in office floor scene (`scenes/floor.toml`).
pub const DEFAULT_SCENE: &str = include_str!("../../scenes/floor.toml");

/// The built-in floor scene, parsed.
pub fn default_scene() -> Scene {
    // The text is compiled in and parsed by the tests, so failing here is a
    // bug in the build, not bad input.
    Scene::parse(DEFAULT_SCENE, std::path::Path::new("<embedded>/floor.toml"))
        .expect("the embedded scenes/floor.toml must parse")
}
