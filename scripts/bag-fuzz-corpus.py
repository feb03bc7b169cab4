#!/usr/bin/env python3
"""Writes the seed corpus of the `bag` and `cdr` fuzz targets
(fuzz/corpus/bag, fuzz/corpus/cdr) with the `rosbags` package: a small MCAP
bag and a small SQLite3 bag (tf, a PointCloud2 with padding), and one CDR
message of each type occmap decodes (the first byte picks the type, in the
order of occmap::io::bag::DECODED_TYPES).

    target/pyenv/bin/python scripts/bag-fuzz-corpus.py
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python" / "tests"))
import test_bags as tb  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    import shutil
    import tempfile

    rng = np.random.default_rng(1)
    ns = tb.T0
    cloud = tb.cloud2(ns, "lidar", tb.random_points(rng, 6), tb.F32_PADDED)
    msgs = [
        ("/tf_static", "tf2_msgs/msg/TFMessage", ns, tb.tf_message([("map", "base_link", ns, (1, 0, 0), (0, 0, 0, 1))])),
        ("/tf", "tf2_msgs/msg/TFMessage", ns, tb.tf_message([("base_link", "lidar", ns, (0, 0, 1), tb.yaw_q(0.5))])),
        ("/points", "sensor_msgs/msg/PointCloud2", ns, cloud),
    ]
    out = ROOT / "fuzz" / "corpus" / "bag"
    with tempfile.TemporaryDirectory() as tmp:
        for storage, ext in [("mcap", "mcap"), ("sqlite3", "db3")]:
            d = Path(tmp) / storage
            tb.write_bag(d, storage, msgs)
            (f,) = d.glob(f"*.{ext}")
            shutil.copy(f, out / f"small.{ext}")
    T = tb.T
    scan = T["sensor_msgs/msg/LaserScan"](
        header=tb.header(ns, "laser"), angle_min=-1.0, angle_max=1.0, angle_increment=0.5,
        time_increment=0.0, scan_time=0.0, range_min=0.1, range_max=5.0,
        ranges=np.array([1.0, np.inf, 2.0, np.nan, 0.05], dtype=np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )
    depth = np.array([[1000, 0], [2000, 3000]], dtype="<u2").tobytes()
    image = T["sensor_msgs/msg/Image"](
        header=tb.header(ns, "cam"), height=2, width=2, encoding="16UC1", is_bigendian=0,
        step=4, data=np.frombuffer(depth, dtype=np.uint8),
    )
    P, Q = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    pose = T["geometry_msgs/msg/Pose"](position=P(x=1.0, y=2.0, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0))
    cov = np.zeros(36)
    odom = T["nav_msgs/msg/Odometry"](
        header=tb.header(ns, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            ),
            covariance=cov,
        ),
    )
    samples = [
        ("pointcloud2", "sensor_msgs/msg/PointCloud2", cloud),
        ("laserscan", "sensor_msgs/msg/LaserScan", scan),
        ("image", "sensor_msgs/msg/Image", image),
        ("camerainfo", "sensor_msgs/msg/CameraInfo", tb.camera_info(ns, "cam", 2, 2, 1.0, 1.0, 0.5, 0.5)),
        ("tf", "tf2_msgs/msg/TFMessage", msgs[1][3]),
        ("odometry", "nav_msgs/msg/Odometry", odom),
        ("posestamped", "geometry_msgs/msg/PoseStamped", T["geometry_msgs/msg/PoseStamped"](header=tb.header(ns, "map"), pose=pose)),
    ]
    for i, (name, ty, msg) in enumerate(samples):
        data = bytes(tb.TS.serialize_cdr(msg, ty))
        (ROOT / "fuzz" / "corpus" / "cdr" / f"{i}-{name}.cdr").write_bytes(bytes([i]) + data)


if __name__ == "__main__":
    main()
