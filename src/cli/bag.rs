//! `occmap bag`: what a ROS 2 bag holds (`info`), and where its sensor
//! messages are placed (`poses`); the bag flags of `occmap map`.

use super::output::print_json;
use clap::{Args, Subcommand};
use occmap::io::bag::{self, tf::TfTree, BagOptions};
use occmap::Result;
use std::path::PathBuf;

/// How `occmap map` reads a ROS 2 bag.
#[derive(Args, Debug, Clone, Default)]
pub struct BagFlags {
    /// ROS 2 bags: a sensor topic to map (PointCloud2, LaserScan, or a
    /// depth Image with its camera_info); may be given more than once
    /// [default: the bag's one sensor topic].
    #[arg(long = "topic", value_name = "TOPIC")]
    pub topics: Vec<String>,
    /// ROS 2 bags: the frame the map is in [default: the root of the tf tree].
    #[arg(long, value_name = "FRAME")]
    pub fixed_frame: Option<String>,
    /// ROS 2 bags: poses from this nav_msgs/Odometry or
    /// geometry_msgs/PoseStamped topic instead of /tf.
    #[arg(long, value_name = "TOPIC")]
    pub pose_topic: Option<String>,
    /// ROS 2 bags: a message with no transform at its stamp stops the run
    /// (default: it is skipped and counted).
    #[arg(long)]
    pub strict: bool,
}

impl BagFlags {
    pub fn options(&self) -> BagOptions {
        BagOptions {
            topics: self.topics.clone(),
            fixed_frame: self.fixed_frame.clone(),
            pose_topic: self.pose_topic.clone(),
            strict: self.strict,
        }
    }
}

#[derive(Args, Debug)]
pub struct BagArgs {
    #[command(subcommand)]
    pub command: BagCommand,
}

#[derive(Subcommand, Debug)]
pub enum BagCommand {
    /// Topics, types, message counts, the time range and the tf tree.
    Info {
        /// The bag: .mcap, .db3, or a rosbag2 directory.
        bag: PathBuf,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Each sensor message's stamp and its frame's pose in the fixed frame
    /// (as `occmap map` places it), or why it has none.
    Poses {
        /// The bag: .mcap, .db3, or a rosbag2 directory.
        bag: PathBuf,
        #[command(flatten)]
        flags: BagFlags,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(a: BagArgs) -> Result<i32> {
    match a.command {
        BagCommand::Info { bag, json } => info(&bag, json),
        BagCommand::Poses { bag, flags, json } => poses(&bag, &flags.options(), json),
    }
}

fn secs(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

fn info(path: &std::path::Path, json: bool) -> Result<i32> {
    let cx = bag::gather(path, &BagOptions::default())?;
    let span = cx
        .topics
        .values()
        .filter_map(|t| t.span)
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)));
    let total: u64 = cx.topics.values().map(|t| t.count).sum();
    let frames = tf_frames(&cx.tf);
    if json {
        print_json(&serde_json::json!({
            "path": path.display().to_string(),
            "messages": total,
            "start_ns": span.map(|s| s.0),
            "end_ns": span.map(|s| s.1),
            "duration_s": span.map(|(a, b)| secs(b - a)),
            "topics": cx.topics.values().map(|t| serde_json::json!({
                "name": t.name,
                "type": t.msg_type,
                "encoding": t.encoding,
                "count": t.count,
                "start_ns": t.span.map(|s| s.0),
                "end_ns": t.span.map(|s| s.1),
            })).collect::<Vec<_>>(),
            "tf": frames.iter().map(|f| serde_json::json!({
                "frame": f.frame,
                "parent": f.parent,
                "static": f.is_static,
                "transforms": f.transforms,
            })).collect::<Vec<_>>(),
        }));
        return Ok(0);
    }
    println!(
        "{}: {}, {}",
        path.display(),
        occmap::text::count(cx.topics.len() as u64, "topic"),
        occmap::text::count(total, "message")
    );
    if let Some((a, b)) = span {
        println!(
            "time: {:.9} s to {:.9} s ({:.3} s)",
            secs(a),
            secs(b),
            secs(b - a)
        );
    }
    let w = cx.topics.keys().map(|k| k.len()).max().unwrap_or(5).max(5);
    let tw = cx
        .topics
        .values()
        .map(|t| t.msg_type.len())
        .max()
        .unwrap_or(4)
        .max(4);
    println!("{:<w$}  {:<tw$}  {:>9}", "topic", "type", "messages");
    for t in cx.topics.values() {
        println!("{:<w$}  {:<tw$}  {:>9}", t.name, t.msg_type, t.count);
    }
    if frames.is_empty() {
        println!("tf: none");
    } else {
        println!("tf tree:");
        print_tree(&frames, None, 1, &mut Vec::new());
    }
    Ok(0)
}

struct FrameRow {
    frame: String,
    parent: Option<String>,
    is_static: bool,
    transforms: usize,
}

fn tf_frames(tf: &TfTree) -> Vec<FrameRow> {
    tf.frames()
        .into_iter()
        .map(|f| {
            let link = tf.links.get(&f);
            FrameRow {
                parent: link.map(|l| l.parent.clone()),
                is_static: link.is_some_and(|l| l.is_static),
                transforms: link.map_or(0, |l| l.samples.len()),
                frame: f,
            }
        })
        .collect()
}

/// The tree, each frame under its parent (a cycle, which has no root, is
/// listed flat after).
fn print_tree(rows: &[FrameRow], parent: Option<&str>, depth: usize, seen: &mut Vec<String>) {
    for r in rows.iter().filter(|r| r.parent.as_deref() == parent) {
        if seen.contains(&r.frame) {
            continue;
        }
        seen.push(r.frame.clone());
        let what = match (&r.parent, r.is_static) {
            (None, _) => String::new(),
            (Some(_), true) => " (static)".into(),
            (Some(_), false) => format!(" ({} transforms)", r.transforms),
        };
        println!("{}{}{what}", "  ".repeat(depth), r.frame);
        print_tree(rows, Some(&r.frame), depth + 1, seen);
    }
    if depth == 1 {
        for r in rows.iter().filter(|r| !seen.contains(&r.frame)) {
            println!(
                "  {} (parent {}, in a cycle)",
                r.frame,
                r.parent.as_deref().unwrap_or("?")
            );
        }
    }
}

fn poses(path: &std::path::Path, opts: &BagOptions, json: bool) -> Result<i32> {
    let rows = bag::poses(path, opts)?;
    if json {
        print_json(&serde_json::Value::Array(
            rows.iter()
                .map(|r| {
                    let mut o = serde_json::json!({
                        "topic": r.topic,
                        "index": r.index,
                        "stamp_ns": r.stamp,
                        "frame": r.frame,
                        "fixed_frame": r.fixed,
                    });
                    match &r.pose {
                        Ok(p) => {
                            let (t, q) = (p.translation, p.rotation);
                            o["translation"] = serde_json::json!([t.x, t.y, t.z]);
                            o["rotation_xyzw"] = serde_json::json!([q.x, q.y, q.z, q.w]);
                        }
                        Err(why) => o["skipped"] = why.clone().into(),
                    }
                    o
                })
                .collect(),
        ));
        return Ok(0);
    }
    for r in &rows {
        match &r.pose {
            Ok(p) => {
                let (t, q) = (p.translation, p.rotation);
                println!(
                    "{} {} {:.9} {} in {}: t {} {} {} q {} {} {} {}",
                    r.topic,
                    r.index,
                    secs(r.stamp),
                    r.frame,
                    r.fixed,
                    t.x,
                    t.y,
                    t.z,
                    q.x,
                    q.y,
                    q.z,
                    q.w
                );
            }
            Err(why) => println!(
                "{} {} {:.9} {}: skipped: {why}",
                r.topic,
                r.index,
                secs(r.stamp),
                r.frame
            ),
        }
    }
    Ok(0)
}

/// `occmap simulate SCENE -o run.mcap`: the scene's scans as a bag.
pub fn simulate(scene: &std::path::Path, out: &std::path::Path) -> Result<i32> {
    let text = occmap::io::read_text(scene)?;
    let written = if occmap::sim::is_3d_scene(&text) {
        let s = occmap::sim::Scene3d::parse(&text, scene)?;
        bag::scene::write_scene_bag(out, &mut |f| s.for_each_scan(&mut *f))?
    } else {
        let s = occmap::sim::Scene::parse(&text, scene)?;
        let scans = occmap::sim::simulate(&s)?;
        bag::scene::write_scene_bag(out, &mut |f| {
            for l in &scans {
                f(occmap::sensor::Measurement::Laser(l.clone()))?;
            }
            Ok(())
        })?
    };
    println!(
        "simulated {} on {}, {} -> {}",
        occmap::text::count(written.scans, "scan"),
        written.topic,
        occmap::text::count(written.readings, "reading"),
        out.display()
    );
    Ok(0)
}

/// `occmap export MAP map.mcap`: the map as ROS messages.
pub fn export(map: &std::path::Path, out: &std::path::Path, slice_z: Option<f64>) -> Result<i32> {
    let m = occmap::io::read_map(map)?;
    let e = bag::export::export_mcap(&m, out, slice_z)?;
    let topics: Vec<String> = e
        .topics
        .iter()
        .map(|(t, ty)| format!("{t} ({ty})"))
        .collect();
    println!("wrote {}: {}", out.display(), topics.join(", "));
    if let Some((w, h)) = e.grid {
        println!("occupancy grid: {w} x {h} cells");
    }
    Ok(0)
}
