//! ROS 2 bags: bad input is a clear error (exit 2) naming the topic, the
//! message index and the field, and no map is written: a truncated MCAP, a
//! bad chunk CRC, a PointCloud2 without x/y/z or with short data, a tf
//! cycle, a missing frame. Bags are made with occmap's own MCAP writer
//! (the `rosbags` comparisons are in python/tests/test_bags.py).

use occmap::io::bag::msgs::{
    Header, PointCloud2, PointField, Quaternion, TfMessage, Time, Transform, TransformStamped,
    Vector3, FLOAT32,
};
use occmap::io::bag::write::{write_mcap, Outgoing};
use occmap::io::bag::{POINT_CLOUD2, TF_MESSAGE, TF_STATIC_TOPIC};
use std::path::{Path, PathBuf};
use std::process::Command;

const T0: i64 = 100_000_000_000;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-bags-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn header(t: i64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(t),
        frame_id: frame.into(),
    }
}

fn link(parent: &str, child: &str, t: i64, x: f64) -> TransformStamped {
    TransformStamped {
        header: header(t, parent),
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 { x, y: 0.0, z: 0.0 },
            rotation: Quaternion::default(),
        },
    }
}

fn fields(names: &[&str]) -> Vec<PointField> {
    names
        .iter()
        .enumerate()
        .map(|(i, n)| PointField {
            name: n.to_string(),
            offset: 4 * i as u32,
            datatype: FLOAT32,
            count: 1,
        })
        .collect()
}

/// `n` points (12 bytes each: x y z float32) of `data`.
fn points(n: usize) -> Vec<u8> {
    (0..n * 3)
        .flat_map(|i| (1.0 + (i % 7) as f32 * 0.25).to_le_bytes())
        .collect()
}

struct Cloud {
    frame: &'static str,
    fields: Vec<PointField>,
    width: u32,
    data: Vec<u8>,
}

fn good_cloud(n: usize) -> Cloud {
    Cloud {
        frame: "lidar",
        fields: fields(&["x", "y", "z"]),
        width: n as u32,
        data: points(n),
    }
}

/// A bag: static tf `links`, then the clouds on /points, one per 0.1 s.
fn bag(path: &Path, links: &[TransformStamped], clouds: &[Cloud]) {
    write_mcap(path, &mut |put| {
        let tf = TfMessage {
            transforms: links.to_vec(),
        };
        put(Outgoing::new(TF_STATIC_TOPIC, TF_MESSAGE, T0, &tf))?;
        for (k, c) in clouds.iter().enumerate() {
            let t = T0 + k as i64 * 100_000_000;
            let msg = PointCloud2 {
                header: header(t, c.frame),
                height: 1,
                width: c.width,
                fields: c.fields.clone(),
                is_bigendian: false,
                point_step: 12,
                row_step: 12 * c.width,
                data: &c.data,
                is_dense: true,
            };
            put(Outgoing::new("/points", POINT_CLOUD2, t, &msg))?;
        }
        Ok(())
    })
    .unwrap();
}

fn map_lidar() -> Vec<TransformStamped> {
    vec![link("map", "lidar", T0, 1.0)]
}

/// Runs `occmap map BAG --topic /points -o OUT`; returns (status, stderr).
fn map(bag: &Path, out: &Path, extra: &[&str]) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .arg("map")
        .arg(bag)
        .args([
            "--topic",
            "/points",
            "--backend",
            "cpu",
            "--max-range",
            "20",
        ])
        .args(extra)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn assert_refused(bag: &Path, wants: &[&str]) {
    let out = bag.with_extension("occ");
    let (code, err) = map(bag, &out, &[]);
    assert_eq!(code, 2, "{err}");
    for w in wants {
        assert!(err.contains(w), "`{w}` not in: {err}");
    }
    assert!(!out.exists(), "a map was written despite: {err}");
}

#[test]
fn a_good_bag_maps() {
    let d = dir("good");
    let b = d.join("run.mcap");
    bag(&b, &map_lidar(), &[good_cloud(100), good_cloud(100)]);
    let out = d.join("m.occ");
    let (code, err) = map(&b, &out, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(out.exists());
}

/// A bag large enough for several chunks (the writer's chunks are 1 MiB).
fn big_bag(path: &Path) -> u64 {
    let clouds: Vec<Cloud> = (0..6).map(|_| good_cloud(40_000)).collect();
    bag(path, &map_lidar(), &clouds);
    std::fs::metadata(path).unwrap().len()
}

#[test]
fn a_truncated_mcap_is_refused_naming_the_last_message_read() {
    let d = dir("truncated");
    let b = d.join("run.mcap");
    let len = big_bag(&b);
    // Cut in the middle of the second chunk's records.
    let bytes = std::fs::read(&b).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..(len as usize * 6 / 10)]).unwrap();
    assert_refused(
        &cut,
        &[
            "cut.mcap",
            "truncated",
            "topic /points message index",
            "record",
        ],
    );
}

#[test]
fn a_bad_chunk_crc_is_refused() {
    let d = dir("crc");
    let b = d.join("run.mcap");
    let len = big_bag(&b);
    let mut bytes = std::fs::read(&b).unwrap();
    // A byte of point data in the middle of the file (inside a chunk).
    bytes[len as usize / 2] ^= 0x40;
    let bad = d.join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    assert_refused(
        &bad,
        &["bad.mcap", "Chunk CRC failed", "`chunk`", "topic /points"],
    );
}

#[test]
fn a_cloud_without_z_is_refused() {
    let d = dir("noz");
    let b = d.join("run.mcap");
    let mut c = good_cloud(10);
    c.fields = fields(&["x", "y", "intensity"]);
    bag(&b, &map_lidar(), &[good_cloud(10), c]);
    assert_refused(
        &b,
        &[
            "topic /points, message index 1",
            "`fields`",
            "no `z` field",
            "x, y, intensity",
        ],
    );
}

#[test]
fn a_cloud_with_short_data_is_refused() {
    let d = dir("short");
    let b = d.join("run.mcap");
    let mut c = good_cloud(10);
    c.data.truncate(12 * 10 - 5);
    bag(&b, &map_lidar(), &[c]);
    assert_refused(
        &b,
        &[
            "topic /points, message index 0",
            "`data`",
            "115 bytes",
            "needs 120",
        ],
    );
}

#[test]
fn a_tf_cycle_is_refused() {
    let d = dir("cycle");
    let b = d.join("run.mcap");
    let links = vec![
        link("a", "lidar", T0, 1.0),
        link("lidar", "b", T0, 1.0),
        link("b", "a", T0, 1.0),
    ];
    bag(&b, &links, &[good_cloud(10)]);
    assert_refused(
        &b,
        &[
            "topic /points, message index 0",
            "`header.frame_id`",
            "cycle",
            "lidar → a",
        ],
    );
}

#[test]
fn a_missing_frame_is_refused() {
    let d = dir("missing");
    let b = d.join("run.mcap");
    let mut c = good_cloud(10);
    c.frame = "camera";
    bag(&b, &map_lidar(), &[c]);
    assert_refused(
        &b,
        &[
            "topic /points, message index 0",
            "frame `camera` is not in the tf tree",
            "`lidar`, `map`",
        ],
    );
    // And a fixed frame that is not there.
    let out = d.join("f.occ");
    let (code, err) = map(&b, &out, &["--fixed-frame", "world"]);
    assert_eq!(code, 2, "{err}");
    assert!(!out.exists());
}

#[test]
fn a_topic_that_is_not_in_the_bag_lists_those_that_are() {
    let d = dir("topic");
    let b = d.join("run.mcap");
    bag(&b, &map_lidar(), &[good_cloud(10)]);
    let out = d.join("m.occ");
    let o = Command::new(env!("CARGO_BIN_EXE_occmap"))
        .arg("map")
        .arg(&b)
        .args(["--topic", "/scan", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("/scan is not in the bag")
            && err.contains("/points (sensor_msgs/msg/PointCloud2)")
            && err.contains("/tf_static (tf2_msgs/msg/TFMessage)"),
        "{err}"
    );
    assert!(!out.exists());
}
