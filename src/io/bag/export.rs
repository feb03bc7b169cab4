//! A map as a ROS 2 bag (MCAP), for RViz and Foxglove: a
//! `nav_msgs/msg/OccupancyGrid` on `/map` (a 2D map, or one layer of a 3D
//! map) and, for a 3D map, an `octomap_msgs/msg/Octomap` on `/octomap`
//! holding the binary tree exactly as a `.bt` file holds it after its header.

use super::msgs::{Header, MapMetaData, OccupancyGrid, Octomap, Pose, Quaternion, Time, Vector3};
use super::write::{write_mcap, Outgoing, OCCUPANCY_GRID, OCTOMAP};
use crate::config::Dims;
use crate::error::{Error, Result};
use crate::map::Map;
use std::path::Path;

/// The frame the map's messages are in.
pub const MAP_FRAME: &str = "map";
/// The occupancy grid's topic.
pub const GRID_TOPIC: &str = "/map";
/// The Octomap's topic.
pub const OCTOMAP_TOPIC: &str = "/octomap";

/// Whether `path` names an MCAP output.
pub fn is_mcap(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// What was written.
pub struct Exported {
    /// Topics written, each with its type.
    pub topics: Vec<(&'static str, &'static str)>,
    /// The grid's size (cells), when one was written.
    pub grid: Option<(u32, u32)>,
}

/// The `.bt` bytes after the text header (`data\n`): the tree's binary stream.
pub fn bt_tree_bytes(bt: &[u8]) -> Result<&[u8]> {
    let at = bt
        .windows(5)
        .position(|w| w == b"data\n")
        .ok_or_else(|| Error::Internal("a .bt without its `data` line".into()))?;
    Ok(&bt[at + 5..])
}

/// The occupancy grid of layer `layer`: 100 occupied, 0 free, -1 unknown,
/// row 0 at the smallest y (map_server's picture turned upright).
fn grid(map: &Map, layer: i32) -> Result<(MapMetaData, Vec<u8>)> {
    let m = crate::io::pgm::to_map_server(map, layer)?;
    let (w, h) = (m.width as usize, m.height as usize);
    let mut data = Vec::with_capacity(w * h);
    for row in (0..h).rev() {
        for &p in &m.pixels[row * w..(row + 1) * w] {
            data.push(match p {
                crate::io::pgm::OCCUPIED => 100u8,
                crate::io::pgm::FREE => 0,
                _ => (-1i8) as u8,
            });
        }
    }
    let z = if map.config.dims == Dims::Three {
        layer as f64 * map.config.resolution
    } else {
        0.0
    };
    let info = MapMetaData {
        map_load_time: Time::default(),
        resolution: m.resolution as f32,
        width: m.width,
        height: m.height,
        origin: Pose {
            position: Vector3 {
                x: m.origin[0],
                y: m.origin[1],
                z,
            },
            orientation: Quaternion::default(),
        },
    };
    Ok((info, data))
}

/// Writes `map` to `path` as a bag: the grid (2D map, or the layer holding
/// `slice_z` of a 3D map), and a 3D map's Octomap. Everything is made
/// before the file is written.
pub fn export_mcap(map: &Map, path: &Path, slice_z: Option<f64>) -> Result<Exported> {
    let three = map.config.dims == Dims::Three;
    let header = Header {
        stamp: Time::default(),
        frame_id: MAP_FRAME.into(),
    };
    let mut out: Vec<Outgoing> = Vec::new();
    let mut exported = Exported {
        topics: Vec::new(),
        grid: None,
    };
    if !three || slice_z.is_some() {
        let layer = crate::render::layer_of(map, slice_z)?;
        let (info, data) = grid(map, layer)?;
        exported.grid = Some((info.width, info.height));
        let msg = OccupancyGrid {
            header: header.clone(),
            info,
            data: &data,
        };
        out.push(Outgoing::new(GRID_TOPIC, OCCUPANCY_GRID, 0, &msg));
        exported.topics.push((GRID_TOPIC, OCCUPANCY_GRID));
    }
    if three {
        let bt = crate::io::bt::encode_bt(map).map_err(|e| Error::write(path, e))?;
        let msg = Octomap {
            header,
            binary: true,
            id: "OcTree".into(),
            resolution: map.config.resolution,
            data: bt_tree_bytes(&bt)?,
        };
        out.push(Outgoing::new(OCTOMAP_TOPIC, OCTOMAP, 0, &msg));
        exported.topics.push((OCTOMAP_TOPIC, OCTOMAP));
    }
    write_mcap(path, &mut |put| {
        for m in &out {
            put(Outgoing {
                topic: m.topic.clone(),
                msg_type: m.msg_type,
                log_time: m.log_time,
                data: m.data.clone(),
            })?;
        }
        Ok(())
    })?;
    Ok(exported)
}
