//! The frames 3D inputs come in: what a cloud's pose means, and which axis
//! of the input's world points up.

use crate::sensor::PointCloud;

/// The frame the points of a PCD or PLY file are in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CloudFrame {
    /// PCL's meaning: the points are in the sensor frame, and the pose
    /// (`VIEWPOINT`, or a pose file) takes them to the world.
    #[default]
    Sensor,
    /// The points are already in the world frame; the pose gives only the
    /// sensor's origin, where every ray starts.
    World,
}

impl CloudFrame {
    /// The cloud as a sensor-frame cloud the mapper can use.
    pub fn apply(self, c: PointCloud) -> PointCloud {
        match self {
            CloudFrame::Sensor => c,
            CloudFrame::World => PointCloud {
                sensor_origin: c.rotation * c.sensor_origin + c.translation,
                translation: glam::DVec3::ZERO,
                rotation: glam::DQuat::IDENTITY,
                points: c.points,
            },
        }
    }
}

/// An axis of the input's world frame that points up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Up {
    /// +x is up.
    X,
    /// +y is up (SUN3D, 3DMatch).
    Y,
    /// +z is up (the map's own frame).
    #[default]
    Z,
    /// -x is up.
    NegX,
    /// -y is up.
    NegY,
    /// -z is up.
    NegZ,
}

impl Up {
    /// The rotation that takes this axis to +z (shortest arc).
    pub fn to_z(self) -> glam::DQuat {
        use glam::DVec3;
        let from = match self {
            Up::X => DVec3::X,
            Up::NegX => -DVec3::X,
            Up::Y => DVec3::Y,
            Up::NegY => -DVec3::Y,
            Up::Z => DVec3::Z,
            Up::NegZ => -DVec3::Z,
        };
        if self == Up::NegZ {
            // Opposite vectors: any half turn about a horizontal axis.
            return glam::DQuat::from_rotation_x(std::f64::consts::PI);
        }
        glam::DQuat::from_rotation_arc(from, DVec3::Z)
    }
}

/// A cloud turned so that the input's up axis becomes the map's +z.
pub(super) fn upright(mut c: PointCloud, up: Up) -> PointCloud {
    if up != Up::Z {
        let turn = up.to_z();
        c.translation = turn * c.translation;
        c.rotation = (turn * c.rotation).normalize();
    }
    c
}
