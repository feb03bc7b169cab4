//! A 2D laser simulator: scenes of walls, boxes and pillars (TOML files), an
//! exact ray caster, and simulated scans along a trajectory. It gives test
//! data whose ground truth is known exactly.

pub mod beam;
pub mod raycast;
pub mod scene;
pub mod simulate;
mod toml_location;

pub use beam::BeamModel;
pub use raycast::{Circle, Obstacles, Segment};
pub use scene::{Laser, Scene, Sonar, Trajectory};
pub use simulate::{simulate, simulate_sonar};

/// The built-in office floor scene (`scenes/floor.toml`).
pub const DEFAULT_SCENE: &str = include_str!("../../scenes/floor.toml");

/// The built-in floor scene, parsed.
pub fn default_scene() -> Scene {
    // The text is compiled in and parsed by the tests, so failing here is a
    // bug in the build, not bad input.
    Scene::parse(DEFAULT_SCENE, std::path::Path::new("<embedded>/floor.toml"))
        .expect("the embedded scenes/floor.toml must parse")
}
